"""Trade-study sweeps: many solves of one problem file, on a local process pool or a Dask cluster.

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
anything runs. :func:`run_sweep` solves the points (workers build each CasADi structure once and
reuse it: beta, mu and the theta range are NLP parameters, see
:func:`~sail_nlp.surface.transcription.get_transcription`),
appends one CSV row per point as it finishes
(flushed and fsynced) and resumes an interrupted sweep without repeating or losing a row.
A point that fails (solver failure, an exception, even a crashed worker) is a row with its
status, never a crash of the sweep. :func:`cmd_sweep` is ``sail-nlp sweep``.

The parent process only reads the file, schedules and writes; the solves run in worker processes
(``spawn`` context: CasADi and IPOPT are not fork-safe).
"""

from __future__ import annotations

import argparse
import copy
import difflib
import hashlib
import itertools
import json
import math
import os
import socket
import sys
import time
import traceback
import uuid
from collections import deque
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from sail_nlp.inputs.errors import InputError
from sail_nlp.surface.spec import fit_stage_count

SWEEP_SCHEMA = "sail_nlp.sweep/1"
RESULTS_FILE = "results.csv"
SWEEP_FILE = "sweep.json"
REPORT_FILE = "report.md"
EXIT_OK, EXIT_BAD_INPUT, EXIT_INTERRUPTED = 0, 2, 130

_SWEEP_KEYS = ("grid", "list", "seeds", "verify")
_RANGE_KEYS = frozenset({"start", "stop", "count"})
#: Keys a sweep may not vary: strings, the sweep itself, and the seed (use ``sweep.seeds``).
_FORBIDDEN = {"sweep": "the sweep cannot sweep itself", "mission": "mission holds no numbers"}
_SEED_PATH = "optimization.seed"

#: Statuses of rows the solver never produced.
STATUS_EXCEPTION = "Worker_Exception"
STATUS_CRASHED = "Worker_Crashed"

Number = int | float


# --- the sweep definition ------------------------------------------------------------------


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
        return [*_LEAD_COLUMNS, *self.parameters, *_RESULT_COLUMNS]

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


_LEAD_COLUMNS = ("point_key", "point_index")
_RESULT_COLUMNS = (
    "seed",
    "success",
    "status",
    "flight_time_days",
    "quadrature_error_days",
    "iterations",
    "starts_converged",
    "n_stages",
    "control_name",
    "cone_angle_deg",
    "controls",
    "transitions_deg",
    "stage_times_days",
    "verification_passed",
    "verification_failed",
    "message",
    "wall_time_s",
    "worker",
    "builds",
)
#: Columns that depend on the scheduling, not on the inputs.
SCHEDULING_COLUMNS = ("wall_time_s", "worker", "builds")
_JSON_COLUMNS = ("controls", "transitions_deg", "stage_times_days", "verification_failed")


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
    table = raw.get("sweep")
    if table is None:
        raise InputError(
            source, "sweep", "missing table: a sweep needs [sweep.grid] or [sweep.list]"
        )
    if not isinstance(table, Mapping):
        raise InputError(source, "sweep", "must be a table")
    for name in table:
        if name not in _SWEEP_KEYS:
            hint = difflib.get_close_matches(str(name), _SWEEP_KEYS, n=1)
            extra = f" (did you mean {hint[0]!r}?)" if hint else ""
            if "." in str(name):
                extra = " (swept keys go under [sweep.grid] or [sweep.list])"
            raise InputError(source, f"sweep.{name}", f"unknown key{extra}")

    axes: list[Axis] = []
    seen: set[str] = set()
    for mode in ("grid", "list"):
        sub = table.get(mode)
        if sub is None:
            continue
        if not isinstance(sub, Mapping) or not sub:
            raise InputError(source, f"sweep.{mode}", "must be a non-empty table of key paths")
        for path, spec in _flatten(sub):
            key = f"sweep.{mode}.{path}"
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
        raise InputError(source, "sweep.list", f"list axes must have equal lengths ({lengths})")

    seeds_swept = "seeds" in table
    if seeds_swept:
        seeds_raw = table["seeds"]
        if isinstance(seeds_raw, int) and not isinstance(seeds_raw, bool):
            if seeds_raw < 1:
                raise InputError(source, "sweep.seeds", f"must be >= 1, got {seeds_raw}")
            seeds = tuple(range(seeds_raw))
        else:
            values = _number_list(seeds_raw, "sweep.seeds", source)
            if any(not isinstance(s, int) or s < 0 for s in values):
                raise InputError(source, "sweep.seeds", f"must be integers >= 0, got {values}")
            seeds = tuple(int(s) for s in values)
    else:
        seeds = (base.optimization.seed,)
    verify = table.get("verify", False)
    if not isinstance(verify, bool):
        raise InputError(source, "sweep.verify", f"must be true or false, got {verify!r}")

    grid = [a for a in axes if a.mode == "grid"]
    grid_values = [a.values for a in grid]
    list_values = list(zip(*(a.values for a in zipped))) if zipped else [()]
    ordered = [*grid, *zipped]
    base_raw = {k: copy.deepcopy(v) for k, v in raw.items() if k != "sweep"}
    points = []
    for index, (g, z, seed) in enumerate(
        itertools.product(itertools.product(*grid_values), list_values, seeds)
    ):
        inputs = dict(zip((a.path for a in ordered), (*g, *z)))
        point_raw = copy.deepcopy(base_raw)
        for path, value in inputs.items():
            _set_path(point_raw, path, value)
        if "control.stages" in inputs:
            fit_stage_count(point_raw)
        if seeds_swept:
            _set_path(point_raw, _SEED_PATH, seed)
        problem = _parse_point(point_raw, source, inputs, seed, ordered)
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
    return SweepDefinition(
        source=source,
        name=base.name,
        table=copy.deepcopy(dict(table)),
        axes=tuple(ordered),
        seeds=seeds,
        seeds_swept=seeds_swept,
        verify=verify,
        points=tuple(points),
        base_hash=_hash(base_raw)[:16],
    )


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


# --- the worker side -----------------------------------------------------------------------


def worker_id() -> str:
    """``host:pid`` of this process (the same form for the local pool and Dask workers)."""
    return f"{socket.gethostname()}:{os.getpid()}"


def _builds_so_far() -> int:
    """Expensive CasADi objects this process has built (NLP graphs, IPOPT solvers, ...).

    From :data:`sail_nlp.surface.transcription.BUILD_COUNTS`, without ``"map"``: mapped
    Functions are made per sample count of a dense trajectory, so they vary from point to point
    even when the structure is reused.
    """
    from sail_nlp.surface import transcription

    counts = getattr(transcription, "BUILD_COUNTS", None)
    if counts is None:  # pragma: no cover - a transcription without counters
        return len(getattr(transcription, "_CACHE", {}))
    return sum(v for k, v in counts.items() if k != "map")


def _one_line(text: str, limit: int = 400) -> str:
    text = " ".join(str(text).split())
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _exception_result(task: Mapping[str, Any], exc: BaseException, status: str) -> dict[str, Any]:
    frames = traceback.extract_tb(exc.__traceback__)
    where = f" (at {Path(frames[-1].filename).name}:{frames[-1].lineno})" if frames else ""
    return {
        "key": task["key"],
        "success": False,
        "status": status,
        "message": _one_line(f"{type(exc).__name__}: {exc}{where}"),
    }


def run_point(task: Mapping[str, Any]) -> dict[str, Any]:
    """Solve one sweep point; runs in a worker process and never raises.

    Parameters
    ----------
    task
        From :meth:`SweepPoint.task`: the point's problem mapping, its key and inputs.

    Returns
    -------
    dict
        The result fields of a results.csv row (``status`` ``Worker_Exception`` with the
        exception in ``message`` if anything raised). ``builds`` counts the CasADi structures
        this call had to build (0 when the worker's cache already held them).
    """
    t0 = time.perf_counter()
    builds0 = _builds_so_far()
    try:
        out = _solve_point(task)
    except Exception as exc:  # a failed point is a row, not a crash of the sweep
        out = _exception_result(task, exc, STATUS_EXCEPTION)
    out["wall_time_s"] = time.perf_counter() - t0
    out["worker"] = worker_id()
    out["builds"] = _builds_so_far() - builds0
    return out


def _solve_point(task: Mapping[str, Any]) -> dict[str, Any]:
    from sail_nlp.surface.solve import solve
    from sail_nlp.surface.spec import parse_problem

    problem = parse_problem(task["raw"], task["source"])
    result, trajectory = solve(problem)
    ev = result.evaluation
    out: dict[str, Any] = {
        "key": task["key"],
        "success": result.success,
        "status": result.status,
        "message": _one_line(result.message),
        "flight_time_days": result.flight_time_days,
        "quadrature_error_days": ev.quadrature_error_days if ev else None,
        "iterations": result.iterations,
        "starts_converged": sum(1 for s in result.starts if s.success),
        "n_stages": problem.control.stages,
        "control_name": problem.control.parameter_name,
        "cone_angle_deg": ev.cone_angle_deg if ev else None,
        "controls": [s.control for s in ev.stages] if ev else [],
        "transitions_deg": [s.theta_start_deg for s in ev.stages[1:]] if ev else [],
        "stage_times_days": [s.flight_time_days for s in ev.stages] if ev else [],
        "verification_passed": None,
        "verification_failed": None,
    }
    if task.get("verify") and trajectory is not None:
        from sail_nlp import verify

        thresholds = verify.VerificationThresholds.from_mapping(
            problem.verification, problem.source
        )
        report = verify.verify_trajectory(
            verify.parse_trajectory(trajectory, problem.source), thresholds
        )
        out["verification_passed"] = bool(report.passed)
        out["verification_failed"] = [c.name for c in report.failed]
    return out


def _init_worker() -> None:
    """One BLAS/OpenMP thread per worker process: the parallelism is across points."""
    for name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(name, "1")


# --- rows ----------------------------------------------------------------------------------


def _cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else ""
    if isinstance(value, (list, tuple)):
        return json.dumps(
            [v if not isinstance(v, float) or math.isfinite(v) else None for v in value]
        )
    return str(value)


def make_row(
    definition: SweepDefinition, point: SweepPoint, result: Mapping[str, Any]
) -> list[str]:
    """The results.csv row of a point (cells as text; floats exactly, by ``repr``)."""
    values = {
        "point_key": point.key,
        "point_index": point.index,
        **point.inputs,
        "seed": point.seed,
        **{k: v for k, v in result.items() if k != "key"},
    }
    return [_cell(values.get(c)) for c in definition.columns()]


def parse_row(row: Mapping[str, str], parameters: Sequence[str]) -> dict[str, Any]:
    """A results.csv row (text cells) as typed values, for reports and tests."""
    out: dict[str, Any] = {}
    for name, text in row.items():
        if text == "":
            out[name] = None
        elif name in _JSON_COLUMNS:
            out[name] = json.loads(text)
        elif name in ("success", "verification_passed"):
            out[name] = text == "true"
        elif name in (
            "point_index",
            "iterations",
            "starts_converged",
            "n_stages",
            "seed",
            "builds",
        ):
            out[name] = int(text)
        elif name in parameters or name.endswith(("_days", "_deg", "_s")):
            out[name] = float(text)
        else:
            out[name] = text
    return out


# --- the scheduler side --------------------------------------------------------------------


@dataclass(frozen=True)
class SweepSummary:
    """What a :func:`run_sweep` call did (also written to sweep.json)."""

    points: int
    skipped: int
    ran: int
    succeeded: int
    failed: int
    exceptions: int
    torn_bytes_dropped: int
    wall_time_s: float
    executor: Mapping[str, Any]
    builds: int
    workers_seen: int
    interrupted: bool = False
    per_worker: Mapping[str, Mapping[str, int]] = field(default_factory=dict)

    @property
    def solves_per_second(self) -> float:
        """Points solved this session per second of wall time (pool start-up included)."""
        return self.ran / self.wall_time_s if self.wall_time_s > 0 else float("nan")

    def to_dict(self) -> dict[str, Any]:
        return {
            "points": self.points,
            "skipped_already_done": self.skipped,
            "ran": self.ran,
            "succeeded": self.succeeded,
            "failed": self.failed,
            "exceptions_or_crashes": self.exceptions,
            "torn_bytes_dropped": self.torn_bytes_dropped,
            "wall_time_s": self.wall_time_s,
            "solves_per_second": self.solves_per_second,
            "executor": dict(self.executor),
            "structure_builds": self.builds,
            "workers_seen": self.workers_seen,
            "per_worker": {k: dict(v) for k, v in self.per_worker.items()},
            "interrupted": self.interrupted,
        }


def default_workers() -> int:
    """The cores this process may use (affinity mask where available)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not on Linux
        return max(1, os.cpu_count() or 1)


Runner = Callable[[Mapping[str, Any]], Mapping[str, Any]]
Record = Callable[[dict[str, Any], Mapping[str, Any]], None]


def _schedule_order(points: Sequence[SweepPoint]) -> list[SweepPoint]:
    """Most expensive structures first (a short tail), each structure's points together."""
    return sorted(points, key=lambda p: (-p.cost, p.structure, p.index))


class _Dispatcher:
    """Structure-affine assignment of points to workers, so that CasADi rebuilds stay rare.

    A worker first gets more points of a structure it has already built; else a structure no
    worker has claimed yet (most expensive first, for a short tail); else it helps with another
    worker's structure, but only when that pays for the build: when the measured (or, before
    any measurement, guessed as 3 solves) time of a first point is less than the owners' time
    to finish the structure's remaining points.
    """

    def __init__(
        self,
        tasks: Sequence[dict[str, Any]],
        structure_of: Mapping[str, str],
        affinity: bool = True,
    ) -> None:
        self.structure_of = structure_of
        self.affinity = affinity
        self.queues: dict[str, deque[dict[str, Any]]] = {}
        for t in tasks:  # already in schedule order: the first group is the most expensive
            self.queues.setdefault(structure_of[t["key"]], deque()).append(t)
        self.built: dict[Any, set[str]] = {}
        self.times: dict[str, dict[str, list[float]]] = {}

    def remaining(self) -> int:
        return sum(len(q) for q in self.queues.values())

    def _mean(self, structure: str, kind: str) -> float | None:
        values = self.times.get(structure, {}).get(kind)
        return sum(values) / len(values) if values else None

    def next_for(self, slot: Any) -> dict[str, Any] | None:
        mine = self.built.setdefault(slot, set())
        if not self.affinity:  # plain schedule order (for measuring what affinity saves)
            for s, q in self.queues.items():
                if q:
                    mine.add(s)
                    return q.popleft()
            return None
        for s, q in self.queues.items():
            if q and s in mine:
                return q.popleft()
        owners = {s: sum(1 for b in self.built.values() if s in b) for s in self.queues}
        for s, q in self.queues.items():
            if q and owners[s] == 0:
                mine.add(s)
                return q.popleft()
        best, gain = None, 0.0
        for s, q in self.queues.items():
            if not q:
                continue
            solve_t, first_t = self._mean(s, "reuse"), self._mean(s, "build")
            if solve_t is None:
                # nothing measured yet: help only with a structure that has plenty left
                g = float(len(q) - 2 * owners[s])
            else:
                first = first_t if first_t is not None else 3.0 * solve_t
                g = len(q) * solve_t / owners[s] - first
            if g > gain:
                best, gain = s, g
        if best is None:
            return None
        mine.add(best)
        return self.queues[best].popleft()

    def observe(self, task: Mapping[str, Any], result: Mapping[str, Any]) -> None:
        wall = result.get("wall_time_s")
        if isinstance(wall, float) and result.get("status") not in (
            STATUS_EXCEPTION,
            STATUS_CRASHED,
        ):
            kind = "build" if result.get("builds") else "reuse"
            s = self.structure_of[task["key"]]
            self.times.setdefault(s, {}).setdefault(kind, []).append(wall)

    def requeue(self, tasks: Sequence[dict[str, Any]]) -> None:
        """Put tasks that never ran back at the front of their structure's queue."""
        for t in reversed(tasks):
            self.queues[self.structure_of[t["key"]]].appendleft(t)

    def forget(self, slot: Any) -> None:
        """A worker left (died, or a Dask worker was removed): its cache is gone."""
        self.built.pop(slot, None)


def _worker_loop(slot: int, conn: Any, runner: Runner, parent: int) -> None:
    """Body of a local worker process: solve the tasks received on ``conn`` until ``None``.

    Results go back on the same pipe with a synchronous ``send``, so a result is in the pipe
    before the next task starts (a crash in that task cannot lose it). The worker exits by
    itself when the parent process is gone (e.g. killed), so none outlives it.
    """
    _init_worker()
    conn.send((slot, None, None))  # ready: a death from now on is a point's fault
    while True:
        if not conn.poll(1.0):
            if os.getppid() != parent:
                return
            continue
        try:
            task = conn.recv()
        except EOFError:  # the parent closed the pipe
            return
        if task is None:
            return
        try:
            result = dict(runner(task))
        except Exception as exc:  # a runner other than run_point may raise
            result = _exception_result(task, exc, STATUS_EXCEPTION)
            result.update(wall_time_s=None, worker=worker_id(), builds=None)
        conn.send((slot, task["key"], result))


class _LocalBackend:
    """Worker processes of the ``spawn`` context, one pipe each (so work can be targeted)."""

    def __init__(self, workers: int, runner: Runner) -> None:
        import multiprocessing

        self.ctx = multiprocessing.get_context("spawn")
        self.runner = runner
        self.procs: dict[int, Any] = {}
        self.conns: dict[int, Any] = {}
        self.next_slot = 0
        self.restarts = 0
        self.ready: set[int] = set()
        for _ in range(workers):
            self._start()

    def _start(self) -> None:
        slot, self.next_slot = self.next_slot, self.next_slot + 1
        mine, theirs = self.ctx.Pipe(duplex=True)
        proc = self.ctx.Process(
            target=_worker_loop,
            args=(slot, theirs, self.runner, os.getpid()),
            name=f"sail-nlp-sweep-{slot}",
            daemon=True,
        )
        proc.start()
        theirs.close()
        self.procs[slot], self.conns[slot] = proc, mine

    def slots(self) -> list[int]:
        return list(self.procs)

    def depth(self, slot: int) -> int:
        """Tasks to keep queued at ``slot``: a local worker runs them one after the other."""
        return _DEPTH

    def submit(self, slot: int, task: dict[str, Any]) -> None:
        try:
            self.conns[slot].send(task)
        except OSError:  # the worker just died: dead() blames its running task, requeues this
            pass

    def _drain(self, slot: int) -> list[tuple[int, str, Any]]:
        out = []
        conn = self.conns[slot]
        try:
            while conn.poll():
                item = conn.recv()
                if item[1] is None:
                    self.ready.add(slot)
                else:
                    out.append(item)
        except (EOFError, OSError):
            pass  # the worker died after its last complete message
        return out

    def results(self, timeout: float) -> list[tuple[int, str, Any]]:
        from multiprocessing.connection import wait

        by_conn = {id(c): s for s, c in self.conns.items()}
        sentinels = [p.sentinel for p in self.procs.values()]
        ready = wait([*self.conns.values(), *sentinels], timeout)
        out = []
        for conn in ready:
            if id(conn) in by_conn:  # (a sentinel: a worker died, dead() handles it)
                out += self._drain(by_conn[id(conn)])
        return out

    def dead(self) -> list[tuple[int, list[tuple[int, str, Any]]]]:
        """Slots whose process died, each with the results it sent before dying; every dead
        worker is replaced by a fresh one under a new slot.

        Raises
        ------
        RuntimeError
            A worker died while starting, before it could take any point: that is no point's
            fault (typically a script that calls :func:`run_sweep` without a main guard).
        """
        gone = [s for s, p in self.procs.items() if not p.is_alive()]
        out = []
        for s in gone:
            leftovers = self._drain(s)
            proc = self.procs.pop(s)
            proc.join()
            self.conns.pop(s).close()
            if s not in self.ready:
                raise RuntimeError(
                    f"a sweep worker process died while starting (exit code {proc.exitcode}), "
                    "before taking any point. If run_sweep is called from a script, guard the "
                    "call with `if __name__ == '__main__':` (workers are spawned processes)."
                )
            self.restarts += 1
            self._start()
            out.append((s, leftovers))
        return out

    def close(self, *, cancel: bool = False) -> None:
        for slot, proc in self.procs.items():
            if cancel:
                proc.terminate()
            else:
                try:
                    self.conns[slot].send(None)
                except OSError:
                    pass
        for slot, proc in self.procs.items():
            proc.join(timeout=10)
            if proc.is_alive():  # pragma: no cover - a worker stuck in a solve
                proc.terminate()
                proc.join()
            self.conns[slot].close()

    def describe(self) -> dict[str, Any]:
        return {
            "kind": "process_pool",
            "context": "spawn",
            "workers": len(self.procs),
            "restarts": self.restarts,
        }


def _import_dask() -> Any:
    try:
        import distributed
    except ImportError:
        raise InputError(
            "command line",
            "--scheduler",
            "needs dask.distributed, which is not installed: pip install -e '.[dask]'",
        ) from None
    return distributed


class _DaskBackend:
    """A dask.distributed Client: each task is pinned to the worker the dispatcher chose
    (``allow_other_workers`` so that a lost worker's task still runs elsewhere)."""

    def __init__(self, scheduler: str, workers: int, runner: Runner) -> None:
        import logging

        self.distributed = _import_dask()
        self.scheduler = scheduler
        self.runner = runner
        self.cluster = None
        try:
            if scheduler == "local":
                self.cluster = self.distributed.LocalCluster(
                    n_workers=workers,
                    threads_per_worker=1,
                    processes=True,
                    dashboard_address=None,
                    silence_logs=logging.ERROR,
                )
                self.client = self.distributed.Client(self.cluster)
            else:
                self.client = self.distributed.Client(scheduler, timeout="10s")
        except (OSError, TimeoutError) as exc:
            if self.cluster is not None:
                self.cluster.close()
            raise InputError(
                "command line", "--scheduler", f"cannot connect to {scheduler!r}: {exc}"
            ) from None
        self.token = uuid.uuid4().hex[:8]
        self.futures: dict[Any, Any] = {}
        self.seen: set[str] = set()
        self.info: dict[str, Any] = {}

    def slots(self) -> list[str]:
        self.info = self.client.scheduler_info().get("workers", {})
        self.seen.update(self.info)
        return list(self.info)

    def depth(self, slot: str) -> int:
        """Tasks to keep queued at ``slot``: two on a one-thread worker; one on a worker with
        more threads, which would otherwise run two points at once in one process (CasADi
        functions and IPOPT solvers are not shared across threads)."""
        return _DEPTH if self.info.get(slot, {}).get("nthreads", 1) == 1 else 1

    def submit(self, slot: str, task: dict[str, Any]) -> None:
        fut = self.client.submit(
            self.runner,
            task,
            key=f"sail-sweep-{self.token}-{task['key']}-{uuid.uuid4().hex[:6]}",
            workers=[slot],
            allow_other_workers=True,
            pure=False,
        )
        self.futures[fut] = (slot, task)

    def results(self, timeout: float) -> list[tuple[str, str, Any]]:
        if not self.futures:
            time.sleep(timeout)
            return []
        try:
            done = self.distributed.wait(
                list(self.futures), timeout=timeout, return_when="FIRST_COMPLETED"
            ).done
        except TimeoutError:
            return []
        out = []
        for fut in done:
            slot, task = self.futures.pop(fut)
            if fut.status == "finished":
                out.append((slot, task["key"], fut.result()))
            else:
                exc = fut.exception()
                killed = type(exc).__name__ == "KilledWorker"
                res = _exception_result(task, exc, STATUS_CRASHED if killed else STATUS_EXCEPTION)
                res.update(wall_time_s=None, worker=slot, builds=None)
                out.append((slot, task["key"], res))
            fut.release()
        return out

    def dead(self) -> list[tuple[str, list[tuple[str, str, Any]]]]:
        return []  # Dask reschedules a lost worker's task (KilledWorker after repeated losses)

    def close(self, *, cancel: bool = False) -> None:
        if cancel and self.futures:
            self.client.cancel(list(self.futures))
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()

    def describe(self) -> dict[str, Any]:
        return {
            "kind": "dask",
            "scheduler": self.scheduler,
            "workers": len(self.seen),
            "dask": getattr(self.distributed, "__version__", "unknown"),
        }


#: Tasks queued per worker: one running, one waiting, so no worker idles during a round trip.
_DEPTH = 2


def _dispatch(
    backend: _LocalBackend | _DaskBackend,
    tasks: Sequence[dict[str, Any]],
    structure_of: Mapping[str, str],
    record: Record,
    affinity: bool = True,
) -> None:
    """Keep ``backend.depth(slot)`` tasks queued per worker until every task has a row.

    A local worker runs its queue in order, so when it dies the first of its tasks is the one
    that killed it (a ``Worker_Crashed`` row); the others go back to the queue.
    """
    dispatcher = _Dispatcher(tasks, structure_of, affinity)
    in_flight: dict[Any, list[dict[str, Any]]] = {}
    while dispatcher.remaining() or any(in_flight.values()):
        slots = backend.slots()
        for slot in list(dispatcher.built):
            if slot not in slots and not in_flight.get(slot):
                dispatcher.forget(slot)
        for slot in slots:
            queued = in_flight.setdefault(slot, [])
            while len(queued) < backend.depth(slot):
                task = dispatcher.next_for(slot)
                if task is None:
                    break
                backend.submit(slot, task)
                queued.append(task)
        finished = [(item[0], [item]) for item in backend.results(timeout=0.5)]
        dead = backend.dead()
        for slot, items in [*finished, *dead]:
            for _, key, result in items:
                queued = in_flight[slot]
                task = next(t for t in queued if t["key"] == key)
                queued.remove(task)
                record(task, result)
                dispatcher.observe(task, result)
        for slot, _ in dead:
            dispatcher.forget(slot)
            queued = in_flight.pop(slot, [])
            if queued:
                task = queued[0]
                exc = RuntimeError("the worker process died while solving this point")
                res = _exception_result(task, exc, STATUS_CRASHED)
                res.update(wall_time_s=None, worker=f"slot {slot}", builds=None)
                record(task, res)
                dispatcher.requeue(queued[1:])


def run_sweep(
    definition: SweepDefinition,
    out: str | os.PathLike[str],
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    resume: bool = False,
    runner: Runner = run_point,
    echo: Callable[[str], None] | None = None,
    affinity: bool = True,
) -> SweepSummary:
    """Solve every point of a sweep, appending one row per point to ``out/results.csv``.

    Parameters
    ----------
    definition
        From :func:`validate_sweep`.
    out
        Output directory (results.csv, sweep.json).
    workers
        Local worker processes, or the LocalCluster size with ``scheduler="local"``
        (default: the core count).
    scheduler
        None for the local process pool; ``"local"`` for a dask LocalCluster; otherwise the
        address of a dask.distributed scheduler (its workers need sail_nlp installed).
    resume
        Skip the points whose rows are already in ``out/results.csv`` (a torn last line is
        dropped first). Without it an existing results.csv is an error (nothing is overwritten).
    runner
        The function run per point (picklable, module level); :func:`run_point` unless testing.
    echo
        Called with one progress line per finished point.
    affinity
        Send each worker the points of the structures it has built (default); False hands out
        points in plain schedule order, only to measure what the affinity saves.

    Raises
    ------
    InputError
        ``--out`` holds another sweep's results, or ``--resume`` meets a changed problem file.
    """
    from sail_nlp.app import io
    from sail_nlp.app.report import package_versions

    out = Path(out)
    workers = default_workers() if workers is None else workers
    if workers < 1:
        raise InputError("command line", "--workers", f"must be >= 1, got {workers}")
    results = out / RESULTS_FILE
    header = definition.columns()
    torn_dropped = 0
    done: set[str] = set()
    if results.exists():
        if not resume:
            raise InputError(
                str(out),
                "--out",
                "already holds a sweep (results.csv): pass --resume to "
                "continue it, or choose another --out",
            )
        previous = io.read_json(out / SWEEP_FILE) if (out / SWEEP_FILE).exists() else {}
        old_hash = (previous.get("definition") or {}).get("base_hash")
        if old_hash is not None and old_hash != definition.base_hash:
            raise InputError(
                definition.source,
                "",
                f"changed since the sweep in {out} started (only the "
                "[sweep] table may change on --resume); use another --out",
            )
        torn_dropped = io.drop_torn_csv_tail(results)
        old_header, rows, _ = io.read_csv_rows(results)
        if old_header and old_header != header:
            raise InputError(
                str(results),
                "",
                "has the columns of a different sweep (swept keys changed); use another --out",
            )
        done = {r["point_key"] for r in rows}
    todo = [p for p in definition.points if p.key not in done]
    skipped = len(definition.points) - len(todo)
    tasks = [p.task(definition.source, definition.verify) for p in _schedule_order(todo)]
    by_key = {p.key: p for p in definition.points}

    executor: dict[str, Any] = (
        {"kind": "process_pool", "workers": workers}
        if scheduler is None
        else {"kind": "dask", "scheduler": scheduler}
    )
    versions = package_versions()

    def write_meta(status: str, summary: SweepSummary | None) -> None:
        io.write_json(
            out / SWEEP_FILE,
            {
                "schema": SWEEP_SCHEMA,
                "status": status,
                "definition": definition.describe(),
                "columns": header,
                "versions": versions,
                "command": list(sys.argv),
                "totals": summary.to_dict() if summary else None,
            },
        )

    out.mkdir(parents=True, exist_ok=True)
    write_meta("running", None)
    counts = {"ran": 0, "succeeded": 0, "failed": 0, "exceptions": 0, "builds": 0}
    per_worker: dict[str, dict[str, int]] = {}
    t0 = time.perf_counter()

    def record(task: dict[str, Any], result: Mapping[str, Any]) -> None:
        point = by_key[task["key"]]
        io.append_csv_row(results, header, make_row(definition, point, result))
        counts["ran"] += 1
        counts["succeeded" if result.get("success") else "failed"] += 1
        if result.get("status") in (STATUS_EXCEPTION, STATUS_CRASHED):
            counts["exceptions"] += 1
        builds = int(result.get("builds") or 0)
        counts["builds"] += builds
        w = per_worker.setdefault(str(result.get("worker", "?")), {"points": 0, "builds": 0})
        w["points"] += 1
        w["builds"] += builds
        if echo is not None:
            ft = result.get("flight_time_days")
            what = ", ".join(f"{k}={v:g}" for k, v in point.inputs.items())
            echo(
                f"[{skipped + counts['ran']}/{len(definition.points)}] {what} seed={point.seed}: "
                f"{result.get('status')}" + (f", {ft:.4f} d" if ft is not None else "")
            )

    def summary(interrupted: bool) -> SweepSummary:
        return SweepSummary(
            points=len(definition.points),
            skipped=skipped,
            ran=counts["ran"],
            succeeded=counts["succeeded"],
            failed=counts["failed"],
            exceptions=counts["exceptions"],
            torn_bytes_dropped=torn_dropped,
            wall_time_s=time.perf_counter() - t0,
            executor=executor,
            builds=counts["builds"],
            workers_seen=len(per_worker),
            interrupted=interrupted,
            per_worker=per_worker,
        )

    backend: _LocalBackend | _DaskBackend | None = None
    try:
        if tasks:
            backend = (
                _LocalBackend(workers, runner)
                if scheduler is None
                else _DaskBackend(scheduler, workers, runner)
            )
            structure_of = {p.key: p.structure for p in definition.points}
            _dispatch(backend, tasks, structure_of, record, affinity)
            executor = backend.describe()
            backend.close()
    except KeyboardInterrupt:
        if backend is not None:
            executor = backend.describe()
            backend.close(cancel=True)
        result = summary(True)
        write_meta("interrupted", result)
        return result
    except BaseException:
        if backend is not None:
            backend.close(cancel=True)
        raise
    result = summary(False)
    write_meta("complete", result)
    return result


# --- the report ----------------------------------------------------------------------------


def load_rows(definition: SweepDefinition, out: str | os.PathLike[str]) -> list[dict[str, Any]]:
    """The typed rows of ``out/results.csv`` that belong to this sweep, in point order."""
    from sail_nlp.app import io

    _, rows, _ = io.read_csv_rows(Path(out) / RESULTS_FILE)
    keys = {p.key: p.index for p in definition.points}
    typed = {}
    for row in rows:
        if row.get("point_key") in keys and row["point_key"] not in typed:
            typed[row["point_key"]] = parse_row(row, definition.parameters)
    return sorted(typed.values(), key=lambda r: keys[r["point_key"]])


def best_rows(rows: Sequence[Mapping[str, Any]], parameters: Sequence[str]) -> list[dict[str, Any]]:
    """Per combination of swept inputs, the row with the shortest flight time over the seeds."""
    best: dict[tuple[Any, ...], dict[str, Any]] = {}
    for row in rows:
        key = tuple(row.get(p) for p in parameters)
        cur = best.get(key)
        ft = row.get("flight_time_days") if row.get("success") else None
        cur_ft = cur.get("flight_time_days") if cur and cur.get("success") else None
        if cur is None or (ft is not None and (cur_ft is None or ft < cur_ft)):
            best[key] = dict(row)
    return list(best.values())


def write_report(
    definition: SweepDefinition, summary: SweepSummary, out: str | os.PathLike[str]
) -> Path:
    """report.md with a results table and figures (flight time per swept key, heat map of two)."""
    from sail_nlp.app import io, plots

    out = Path(out)
    rows = load_rows(definition, out)
    params = list(definition.parameters)
    best = best_rows(rows, params)
    figures = []
    for i, p in enumerate(params):
        group = next((q for q in params if q != p), None)
        name = f"sweep_{p.replace('.', '_')}.png"
        io.save_figure(plots.plot_sweep_flight_time(best, p, group_by=group), out / name)
        figures.append((f"Flight time against {p}", name))
        if i == 0 and len(params) >= 2:
            name = f"sweep_heatmap_{params[0].replace('.', '_')}_{params[1].replace('.', '_')}.png"
            io.save_figure(plots.plot_sweep_heatmap(best, params[0], params[1]), out / name)
            figures.append((f"Flight time over {params[0]} and {params[1]}", name))

    ok = [r for r in rows if r.get("success")]
    lines = [
        f"# Sweep: {definition.name}",
        "",
        f"Problem file `{definition.source}`; {len(definition.points)} points "
        f"({', '.join(f'{a.path} x{len(a.values)} ({a.mode})' for a in definition.axes)}; "
        f"seeds {list(definition.seeds)}), {definition.structures} CasADi structures.",
        "",
        f"- rows: {len(rows)} of {len(definition.points)}; converged {len(ok)}, "
        f"not converged {len(rows) - len(ok)}",
        f"- this session: ran {summary.ran}, skipped {summary.skipped} already done, "
        f"{summary.wall_time_s:.1f} s wall, {summary.solves_per_second:.2f} solves/s "
        f"({summary.executor.get('kind')}, {summary.executor.get('workers')} workers)",
        f"- structure builds this session: {summary.builds} for {summary.ran} points on "
        f"{summary.workers_seen} workers (CasADi objects; each structure is built on as few "
        "workers as the load balance allows)",
    ]
    if summary.interrupted:
        lines.append("- **interrupted**: run again with `--resume` to finish")
    lines += ["", "## Results (best seed per point)", ""]
    head = [*params, "status", "flight time (d)", "controls", "transitions (deg)"]
    if definition.verify:
        head.append("verified")
    lines.append("| " + " | ".join(head) + " |")
    lines.append("|" + "---|" * len(head))
    for r in sorted(best, key=lambda r: tuple(r.get(p) or 0 for p in params)):
        ft = r.get("flight_time_days")
        cells = [f"{r.get(p):g}" for p in params]
        cells += [
            str(r.get("status")),
            f"{ft:.4f}" if ft is not None and r.get("success") else "—",
            ", ".join(f"{c:.5f}" for c in (r.get("controls") or []) if c is not None),
            ", ".join(f"{c:.3f}" for c in (r.get("transitions_deg") or [])),
        ]
        if definition.verify:
            v = r.get("verification_passed")
            cells.append("—" if v is None else ("passed" if v else "FAILED"))
        lines.append("| " + " | ".join(cells) + " |")
    lines += ["", "## Figures", ""]
    for title, name in figures:
        lines += [f"### {title}", "", f"![{title}]({name})", ""]
    return io.write_text(out / REPORT_FILE, "\n".join(lines) + "\n")


# --- the command line ----------------------------------------------------------------------


def cmd_sweep(args: argparse.Namespace) -> int:
    """``sail-nlp sweep FILE [--workers N] [--scheduler ADDRESS] [--out DIR] [--resume]``.

    Returns 0 when every point ran (points that did not converge are rows with their status),
    2 for bad input (raised as :class:`InputError` to the CLI), 130 if interrupted.
    """
    from sail_nlp.app.io import read_toml

    definition = validate_sweep(read_toml(args.problem), args.problem)
    out = Path(args.out) if args.out else Path("runs") / f"{definition.name}-sweep"
    if args.scheduler is not None:
        _import_dask()
    print(
        f"sweep {definition.name}: {len(definition.points)} points, "
        f"{definition.structures} structures -> {out}",
        flush=True,
    )
    summary = run_sweep(
        definition,
        out,
        workers=args.workers,
        scheduler=args.scheduler,
        resume=args.resume,
        echo=lambda line: print(line, flush=True),
    )
    report = write_report(definition, summary, out)
    print(
        f"{'interrupted' if summary.interrupted else 'done'}: ran {summary.ran}, skipped "
        f"{summary.skipped}, failed {summary.failed} ({summary.exceptions} exceptions); "
        f"{summary.solves_per_second:.2f} solves/s; {summary.builds} structure builds; "
        f"wrote {out / RESULTS_FILE} and {report}"
    )
    return EXIT_INTERRUPTED if summary.interrupted else EXIT_OK


__all__ = [
    "Axis",
    "SweepDefinition",
    "SweepPoint",
    "SweepSummary",
    "best_rows",
    "cmd_sweep",
    "default_workers",
    "load_rows",
    "make_row",
    "parse_row",
    "point_key",
    "run_point",
    "run_sweep",
    "validate_sweep",
    "write_report",
]
