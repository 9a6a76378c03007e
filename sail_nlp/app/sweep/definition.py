"""The sweep definition: the ``[sweep]`` table of a problem file, validated, and its points.

A problem file with a ``[sweep]`` table names the keys to vary by their dotted path into the
file::

    [sweep]
    seeds = [0, 1]            # optimization.seed of the multi-start (optional)
    verify = false            # independent Eq 1 verification per point (optional)

    [sweep.grid]              # cartesian product
    "sail.beta" = { start = 0.05, stop = 0.3, count = 6 }
    "control.stages" = [1, 2, 3, 4, 5, 6]

    [sweep.list]              # zipped (equal lengths), crossed with the grid
    "surface.a_au" = [0.5, 0.6]
    "surface.radius_au" = [0.5, 0.6]

Every point is built by editing a deep copy of the file's mapping and calling
:func:`~sail_nlp.surface.spec.parse_problem`, so :func:`validate_sweep` rejects a bad point before
anything runs. Each point carries its structure (what decides the CasADi graph: beta, mu and the
theta range are NLP parameters, see :func:`~sail_nlp.surface.transcription.get_transcription`)
and a cost guess, for the scheduling.
"""

from __future__ import annotations

import copy
import difflib
import hashlib
import itertools
import json
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from sail_nlp.app.sweep.rows import csv_columns
from sail_nlp.inputs.errors import InputError
from sail_nlp.inputs.fields import Table
from sail_nlp.surface.spec import fit_stage_count

_SWEEP_KEYS = ("grid", "list", "seeds", "verify")
_RANGE_KEYS = frozenset({"start", "stop", "count"})
#: Keys a sweep may not vary: strings, the sweep itself, and the seed (use ``sweep.seeds``).
_FORBIDDEN = {"sweep": "the sweep cannot sweep itself", "mission": "mission holds no numbers"}
_SEED_PATH = "optimization.seed"
#: At most this many points in a sweep (each is built and parsed up front, about 1 ms a point,
#: before any solve), so a ``count`` typed with extra zeros is refused before anything is built.
MAX_SWEEP_POINTS = 10_000

Number = int | float


@dataclass(frozen=True)
class Axis:
    """One swept key: its dotted path into the problem file and its values."""

    path: str
    values: tuple[Number, ...]
    mode: str  # "grid" (cartesian product) or "list" (zipped with the other list axes)

    @property
    def key(self) -> str:
        """The key of this axis in the file, for error messages (``sweep.grid.<path>``)."""
        return f"sweep.{self.mode}.{self.path}"


@dataclass(frozen=True)
class SweepPoint:
    """One point of a sweep: the swept inputs, the seed and the problem mapping to solve."""

    index: int
    key: str
    inputs: Mapping[str, Number]
    seed: int
    raw: Mapping[str, Any]
    structure: str
    cost: float

    def task(self, source: str, verify: bool) -> dict[str, Any]:
        """The picklable work item shipped to a worker (plain data: the worker parses it)."""
        return {
            "key": self.key,
            "index": self.index,
            "inputs": dict(self.inputs),
            "seed": self.seed,
            "raw": copy.deepcopy(dict(self.raw)),
            "source": source,
            "verify": verify,
        }


@dataclass(frozen=True)
class SweepDefinition:
    """A validated ``[sweep]`` table with every point already built and parsed."""

    source: str
    name: str
    table: Mapping[str, Any]
    axes: tuple[Axis, ...]
    seeds: tuple[int, ...]
    seeds_swept: bool
    verify: bool
    points: tuple[SweepPoint, ...]
    base_hash: str

    @property
    def parameters(self) -> tuple[str, ...]:
        """The swept paths, in file order (grid axes first, then list axes)."""
        return tuple(a.path for a in self.axes)

    @property
    def structures(self) -> int:
        """Distinct CasADi structures (surface, law, stages, nodes, solver options)."""
        return len({p.structure for p in self.points})

    def columns(self) -> list[str]:
        """The header of results.csv."""
        return csv_columns(self.parameters)

    def describe(self) -> dict[str, Any]:
        """JSON-ready description for sweep.json."""
        return {
            "source": self.source,
            "name": self.name,
            "table": self.table,
            "axes": [{"path": a.path, "mode": a.mode, "values": list(a.values)} for a in self.axes],
            "seeds": list(self.seeds),
            "verify": self.verify,
            "points": len(self.points),
            "structures": self.structures,
            "base_hash": self.base_hash,
        }


def _number_list(value: Any, key: str, source: str) -> tuple[Number, ...]:
    """A list of numbers, or ``{start, stop, count}`` (linspace, rounded to 12 digits)."""
    if isinstance(value, Mapping):
        extra = set(value) - _RANGE_KEYS
        missing = _RANGE_KEYS - set(value)
        if extra or missing:
            what = f"unknown {sorted(extra)}" if extra else f"missing {sorted(missing)}"
            raise InputError(source, key, f"a range needs exactly start, stop, count ({what})")
        start, stop, count = value["start"], value["stop"], value["count"]
        for name, v in (("start", start), ("stop", stop)):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise InputError(source, f"{key}.{name}", f"must be a finite number, got {v!r}")
        if isinstance(count, bool) or not isinstance(count, int) or count < 1:
            raise InputError(source, f"{key}.count", f"must be an integer >= 1, got {count!r}")
        if count > MAX_SWEEP_POINTS:
            raise InputError(
                source, f"{key}.count", f"at most {MAX_SWEEP_POINTS:,} points, got {count}"
            )
        if count == 1:
            if start != stop:
                raise InputError(source, f"{key}.count", "count = 1 needs start == stop")
            return (start,)
        if isinstance(start, int) and isinstance(stop, int) and (stop - start) % (count - 1) == 0:
            step = (stop - start) // (count - 1)
            return tuple(start + i * step for i in range(count))
        # rounded so that 0.05 + 2 * 0.05 is 0.15 in the CSV and in the point key
        return tuple(
            float(f"{start + (stop - start) * i / (count - 1):.12g}") for i in range(count)
        )
    if not isinstance(value, list) or not value:
        raise InputError(
            source,
            key,
            f"must be a non-empty list of numbers or {{start, stop, count}}; got {value!r}",
        )
    for i, v in enumerate(value):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise InputError(source, key, f"item {i} must be a finite number, got {v!r}")
    if len(set(value)) != len(value):
        raise InputError(source, key, f"repeated values in {value!r} (points would coincide)")
    return tuple(value)


def _flatten(table: Mapping[str, Any], prefix: str = "") -> Iterable[tuple[str, Any]]:
    """``(dotted path, value spec)`` pairs; unquoted TOML dotted keys arrive as nested tables."""
    for name, value in table.items():
        path = f"{prefix}.{name}" if prefix else str(name)
        if isinstance(value, Mapping) and value and not (_RANGE_KEYS & set(value)):
            yield from _flatten(value, path)
        else:
            yield path, value


def _check_path(raw: Mapping[str, Any], path: str, key: str, source: str) -> None:
    """Reject paths that cannot name a numeric key of the file (before any parse)."""
    parts = path.split(".")
    if any(not p for p in parts) or len(parts) < 2:
        raise InputError(source, key, f"{path!r} is not a dotted path like 'sail.beta'")
    top = parts[0]
    if top in _FORBIDDEN:
        raise InputError(source, key, f"cannot be swept: {_FORBIDDEN[top]}")
    if path == _SEED_PATH:
        raise InputError(source, key, "sweep the multi-start seed with sweep.seeds")
    node: Any = raw
    for i, part in enumerate(parts):
        if not isinstance(node, Mapping):
            where = ".".join(parts[:i])
            raise InputError(source, key, f"unknown key path {path!r}: {where!r} is not a table")
        if part not in node:
            return  # absent keys are checked by parse_problem (with a "did you mean")
        node = node[part]
    if isinstance(node, bool) or not isinstance(node, (int, float)):
        raise InputError(
            source, key, f"{path!r} is not a numeric key (the file holds {type(node).__name__})"
        )


def _set_path(raw: dict[str, Any], path: str, value: Number) -> None:
    parts = path.split(".")
    node = raw
    for part in parts[:-1]:
        node = node.setdefault(part, {})
    node[parts[-1]] = value


def _hash(data: Any) -> str:
    text = json.dumps(data, sort_keys=True, default=str, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def point_key(inputs: Mapping[str, Number], seed: int) -> str:
    """Stable identity of a point: a hash of its swept input values and its seed.

    Integers and integral floats hash alike (``2`` and ``2.0``), so a resumed sweep recognizes
    its rows whatever way the values were written.
    """
    norm = {k: (int(v) if float(v).is_integer() else float(v)) for k, v in inputs.items()}
    return _hash({"inputs": norm, "seed": int(seed)})[:16]


def _structure_and_cost(problem: Any) -> tuple[str, float]:
    """What decides the CasADi graph (so grouping by it keeps rebuilds rare) and a cost guess."""
    from sail_nlp.surface.solve import layout_of
    from sail_nlp.surface.transcription import surface_key

    structure = _hash(
        [
            surface_key(problem.surface),
            repr(layout_of(problem)),
            sorted((k, repr(v)) for k, v in problem.solver_options.items()),
        ]
    )[:12]
    starts = 1 + len(problem.optimization.starts) + problem.optimization.random_starts
    cost = float(problem.control.stages * problem.quadrature.nodes_per_stage * starts)
    return structure, cost


def validate_sweep(raw: Mapping[str, Any], source: str) -> SweepDefinition:
    """Validate the ``[sweep]`` table of a problem mapping and build every point.

    Parameters
    ----------
    raw
        The problem file's mapping (as read by :func:`sail_nlp.app.io.read_toml`).
    source
        The file name, for error messages.

    Returns
    -------
    SweepDefinition
        The axes, seeds and the parsed points, in file order (first grid axis slowest).

    Raises
    ------
    InputError
        Naming ``sweep.<key>`` for a missing or malformed table, an unknown or non-numeric key
        path, a bad value list, list axes of unequal length, or a point that
        :func:`~sail_nlp.surface.spec.parse_problem` rejects (the message names the point).
    """
    from sail_nlp.surface.spec import parse_problem

    base = parse_problem(raw, source)  # the file itself must be valid first
    table = _sweep_table(raw, source)
    axes = _read_axes(table, raw)
    seeds_swept = table.has("seeds")
    seeds = _read_seeds(table) if seeds_swept else (base.optimization.seed,)
    verify = table.boolean("verify", False)
    _check_size(table, axes, seeds)
    base_raw = {k: copy.deepcopy(v) for k, v in raw.items() if k != "sweep"}
    return SweepDefinition(
        source=source,
        name=base.name,
        table=copy.deepcopy(dict(table.raw)),
        axes=axes,
        seeds=seeds,
        seeds_swept=seeds_swept,
        verify=verify,
        points=_build_points(base_raw, source, axes, seeds, seeds_swept, verify),
        base_hash=_hash(base_raw)[:16],
    )


def _sweep_table(raw: Mapping[str, Any], source: str) -> Table:
    """The ``[sweep]`` table, its unknown keys rejected first (before any axis is read, with a
    hint for a swept key path written directly under ``[sweep]``)."""
    table = raw.get("sweep")
    if table is None:
        raise InputError(
            source, "sweep", "missing table: a sweep needs [sweep.grid] or [sweep.list]"
        )
    if not isinstance(table, Mapping):
        raise InputError(source, "sweep", "must be a table")
    reader = Table(table, "sweep", source)
    for name in table:
        if name not in _SWEEP_KEYS:
            hint = difflib.get_close_matches(str(name), _SWEEP_KEYS, n=1)
            extra = f" (did you mean {hint[0]!r}?)" if hint else ""
            if "." in str(name):
                extra = " (swept keys go under [sweep.grid] or [sweep.list])"
            raise reader.error(name, f"unknown key{extra}")
    return reader


def _read_axes(table: Table, raw: Mapping[str, Any]) -> tuple[Axis, ...]:
    """The swept keys of ``[sweep.grid]`` then ``[sweep.list]``, in file order."""
    source = table.source
    axes: list[Axis] = []
    seen: set[str] = set()
    for mode in ("grid", "list"):
        sub = table.get(mode)
        if sub is None:
            continue
        if not isinstance(sub, Mapping) or not sub:
            raise table.error(mode, "must be a non-empty table of key paths")
        for path, spec in _flatten(sub):
            key = table.key(f"{mode}.{path}")
            if path in seen:
                raise InputError(source, key, f"{path!r} is swept twice")
            seen.add(path)
            _check_path(raw, path, key, source)
            axes.append(Axis(path, _number_list(spec, key, source), mode))
    if not axes:
        raise InputError(source, "sweep", "needs [sweep.grid] or [sweep.list] with key paths")
    zipped = [a for a in axes if a.mode == "list"]
    if zipped and len({len(a.values) for a in zipped}) > 1:
        lengths = ", ".join(f"{a.path}: {len(a.values)}" for a in zipped)
        raise table.error("list", f"list axes must have equal lengths ({lengths})")
    return tuple(axes)


def _check_size(table: Table, axes: Sequence[Axis], seeds: tuple[int, ...]) -> None:
    """Refuse a sweep of more than :data:`MAX_SWEEP_POINTS` points before building any."""
    factors = [len(a.values) for a in axes if a.mode == "grid"]
    zipped = [len(a.values) for a in axes if a.mode == "list"]
    if zipped:
        factors.append(zipped[0])
    points = math.prod(factors) * len(seeds)
    if points > MAX_SWEEP_POINTS:
        shape = " x ".join(map(str, factors)) + f" x {len(seeds)} seed(s)"
        raise table.error(
            "grid" if any(a.mode == "grid" for a in axes) else "list",
            f"{shape} = {points:,} points, at most {MAX_SWEEP_POINTS:,}",
        )


def _read_seeds(table: Table) -> tuple[int, ...]:
    """``sweep.seeds``: a count n (seeds 0..n-1) or a list of seeds."""
    value = table.get("seeds")
    if isinstance(value, int) and not isinstance(value, bool):
        if value < 1:
            raise table.error("seeds", f"must be >= 1, got {value}")
        if value > MAX_SWEEP_POINTS:
            raise table.error("seeds", f"at most {MAX_SWEEP_POINTS:,} points, got {value}")
        return tuple(range(value))
    values = _number_list(value, table.key("seeds"), table.source)
    if any(not isinstance(s, int) or s < 0 for s in values):
        raise table.error("seeds", f"must be integers >= 0, got {values}")
    return tuple(int(s) for s in values)


def _build_points(
    base_raw: Mapping[str, Any],
    source: str,
    axes: Sequence[Axis],
    seeds: tuple[int, ...],
    seeds_swept: bool,
    verify: bool,
) -> tuple[SweepPoint, ...]:
    """Every point: the grid axes crossed (first slowest), the list axes zipped, the seeds."""
    grid_values = [a.values for a in axes if a.mode == "grid"]
    zipped = [a.values for a in axes if a.mode == "list"]
    list_values = list(zip(*zipped)) if zipped else [()]
    points = []
    for index, (g, z, seed) in enumerate(
        itertools.product(itertools.product(*grid_values), list_values, seeds)
    ):
        inputs = dict(zip((a.path for a in axes), (*g, *z)))
        point_raw = copy.deepcopy(base_raw)
        for path, value in inputs.items():
            _set_path(point_raw, path, value)
        if "control.stages" in inputs:
            fit_stage_count(point_raw)
        if seeds_swept:
            _set_path(point_raw, _SEED_PATH, seed)
        problem = _parse_point(point_raw, source, inputs, seed, axes)
        if seeds_swept and len(seeds) > 1 and problem.optimization.random_starts == 0:
            raise InputError(
                source,
                "sweep.seeds",
                f"seeds only change the random starts, and point {index} has "
                "optimization.random_starts = 0",
            )
        if verify:
            from sail_nlp.verify import VerificationThresholds

            VerificationThresholds.from_mapping(problem.verification, source)
        structure, cost = _structure_and_cost(problem)
        points.append(
            SweepPoint(index, point_key(inputs, seed), inputs, seed, point_raw, structure, cost)
        )
    return tuple(points)


def _parse_point(
    point_raw: dict[str, Any],
    source: str,
    inputs: Mapping[str, Number],
    seed: int,
    axes: Sequence[Axis],
) -> Any:
    from sail_nlp.surface.spec import parse_problem

    try:
        return parse_problem(point_raw, source)
    except InputError as exc:
        # blame the swept key the error is about (itself, a table above it, or a key below it)
        culprit = next(
            (
                a
                for a in axes
                if exc.key == a.path
                or a.path.startswith(exc.key + ".")
                or exc.key.startswith(a.path + ".")
            ),
            None,
        )
        what = ", ".join(f"{k} = {v!r}" for k, v in inputs.items())
        if culprit is not None and "unknown" in exc.message:
            raise InputError(
                source, culprit.key, f"unknown key path {culprit.path!r}: {exc.key}: {exc.message}"
            ) from None
        raise InputError(
            source,
            culprit.key if culprit else "sweep",
            f"point ({what}, seed {seed}) is invalid: {exc.key}: {exc.message}",
        ) from None
