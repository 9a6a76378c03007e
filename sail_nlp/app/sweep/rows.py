"""The output directory of a sweep: results.csv (one row per point), sweep.json, and resuming.

results.csv is append-only (each row flushed and fsynced as its point finishes, by
:func:`sail_nlp.app.io.append_csv_row`), so an interrupted sweep is resumed by skipping the points
whose rows are there (:func:`resume_state`); sweep.json holds the definition and the hash of the
problem without ``[sweep]`` that a resume checks.
"""

from __future__ import annotations

import json
import math
import os
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from sail_nlp.inputs.errors import InputError

if TYPE_CHECKING:
    from sail_nlp.app.sweep.definition import SweepDefinition, SweepPoint

SWEEP_SCHEMA = "sail_nlp.sweep/1"
RESULTS_FILE = "results.csv"
SWEEP_FILE = "sweep.json"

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
    "active_bounds",
    "verification_passed",
    "verification_failed",
    "message",
    "wall_time_s",
    "worker",
    "builds",
)
#: Columns that depend on the scheduling, not on the inputs.
SCHEDULING_COLUMNS = ("wall_time_s", "worker", "builds")
#: ``active_bounds``: the labels of the bounds active at the optimum ([] none; empty cell: the
#: point did not converge), e.g. ``["k1 = k_max 3 (dT/dk_max = -28 d)"]``.
_JSON_COLUMNS = (
    "controls",
    "transitions_deg",
    "stage_times_days",
    "active_bounds",
    "verification_failed",
)


def csv_columns(parameters: Sequence[str]) -> list[str]:
    """The header of results.csv for these swept paths."""
    return [*_LEAD_COLUMNS, *parameters, *_RESULT_COLUMNS]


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


def resume_state(definition: SweepDefinition, out: Path, resume: bool) -> tuple[set[str], int]:
    """The keys of the points already in ``out/results.csv``, and the bytes of a torn last row
    dropped from it (nothing when there is no results.csv yet).

    Raises
    ------
    InputError
        ``out`` holds results but ``resume`` is false; or sweep.json's hash of the problem (the
        file without ``[sweep]``) or results.csv's columns (the swept keys) changed.
    """
    from sail_nlp.app import io

    results = out / RESULTS_FILE
    if not results.exists():
        return set(), 0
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
    if old_header and old_header != definition.columns():
        raise InputError(
            str(results),
            "",
            "has the columns of a different sweep (swept keys changed); use another --out",
        )
    return {r["point_key"] for r in rows}, torn_dropped


def write_sweep_json(
    out: Path,
    status: str,
    definition: SweepDefinition,
    versions: Mapping[str, Any],
    totals: Mapping[str, Any] | None,
) -> None:
    """sweep.json: the definition, the columns, versions, the command, status and totals."""
    from sail_nlp.app import io

    io.write_json(
        out / SWEEP_FILE,
        {
            "schema": SWEEP_SCHEMA,
            "status": status,
            "definition": definition.describe(),
            "columns": definition.columns(),
            "versions": versions,
            "command": list(sys.argv),
            "totals": totals,
        },
    )
