"""What a sweep did and found: :class:`SweepSummary` (sweep.json's totals) and report.md.

The figures are drawn by :mod:`sail_nlp.app.plots` (flight time against each swept key, a heat
map over the first two) from the best row per combination of swept inputs.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from sail_nlp.app.sweep.rows import load_rows

if TYPE_CHECKING:
    from sail_nlp.app.sweep.definition import SweepDefinition

REPORT_FILE = "report.md"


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
    from sail_nlp.app import io

    out = Path(out)
    rows = load_rows(definition, out)
    params = list(definition.parameters)
    best = best_rows(rows, params)
    figures = _figures(best, params, out)
    lines = _summary_lines(definition, summary, rows)
    lines += _active_bound_lines(rows)
    lines += [f"- {note}" for note in rescaling_notes(definition, best)]
    lines += ["", "## Results (best seed per point)", ""]
    lines += _results_table(definition, best, params)
    lines += ["", "## Figures", ""]
    for title, name in figures:
        lines += [f"### {title}", "", f"![{title}]({name})", ""]
    return io.write_text(out / REPORT_FILE, "\n".join(lines) + "\n")


def _figures(best: list[dict[str, Any]], params: list[str], out: Path) -> list[tuple[str, str]]:
    """Save the figures in ``out``; ``(title, file name)`` of each, in report order."""
    from sail_nlp.app import io, plots

    label = plots.parameter_label  # "surface.rho_au" -> "cylinder radius rho [AU]"
    figures = []
    for i, p in enumerate(params):
        group = next((q for q in params if q != p), None)
        name = f"sweep_{p.replace('.', '_')}.png"
        io.save_figure(plots.plot_sweep_flight_time(best, p, group_by=group), out / name)
        figures.append((f"Flight time against {label(p)}", name))
        if i == 0 and len(params) >= 2:
            name = f"sweep_heatmap_{params[0].replace('.', '_')}_{params[1].replace('.', '_')}.png"
            io.save_figure(plots.plot_sweep_heatmap(best, params[0], params[1]), out / name)
            figures.append((f"Flight time over {label(params[0])} and {label(params[1])}", name))
    return figures


def _summary_lines(
    definition: SweepDefinition, summary: SweepSummary, rows: list[dict[str, Any]]
) -> list[str]:
    """The title and the bullet list: points, rows, this session's throughput and builds."""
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
    return lines


def _results_table(
    definition: SweepDefinition, best: list[dict[str, Any]], params: list[str]
) -> list[str]:
    """The Markdown table of the best row per point, sorted by the swept values."""
    head = [*params, "status", "flight time (d)", "controls", "transitions (deg)", "active bounds"]
    if definition.verify:
        head.append("verified")
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in sorted(best, key=lambda r: tuple(r.get(p) or 0 for p in params)):
        ft = r.get("flight_time_days")
        cells = [f"{r.get(p):g}" for p in params]
        cells += [
            str(r.get("status")),
            f"{ft:.4f}" if ft is not None and r.get("success") else "—",
            ", ".join(f"{c:.5f}" for c in (r.get("controls") or []) if c is not None),
            ", ".join(f"{c:.3f}" for c in (r.get("transitions_deg") or [])),
            _bounds_cell(r),
        ]
        if definition.verify:
            v = r.get("verification_passed")
            cells.append("—" if v is None else ("passed" if v else "FAILED"))
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def _bounds_cell(row: Mapping[str, Any]) -> str:
    """The active bounds of a row for the table (``—`` not converged, ``none``)."""
    bounds = row.get("active_bounds")
    if not row.get("success") or bounds is None:
        return "—"
    return "; ".join(str(b).replace("|", "\\|") for b in bounds) or "none"


def _active_bound_lines(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """A bullet that says how many optima a bound decides (their rows are marked in the table)."""
    ok = [r for r in rows if r.get("success") and r.get("active_bounds") is not None]
    hit = [r for r in ok if r.get("active_bounds")]
    if not hit:
        return [f"- active bounds: none at the {len(ok)} converged optima"] if ok else []
    keys = sorted({str(b).split(" (", 1)[0] for r in hit for b in r["active_bounds"]})
    shown = ", ".join(keys[:4]) + (f" and {len(keys) - 4} more" if len(keys) > 4 else "")
    return [
        f"- **active bounds decide {len(hit)} of {len(ok)} converged optima** ({shown}): "
        "relaxing the bound changes the answer; see the `active_bounds` column"
    ]


# --- sweep axes that only rescale the flight time ---------------------------------------------

#: Why each key only rescales t (Eq 12: dt/dtheta = sqrt(r^3 / (beta mu n_r^2 q)), and q = D/G of
#: Eq 9 depends on the controls and G(theta) only): the power of the key that t * key^power
#: keeps constant, the invariant in words, and why.
_RESCALING: dict[str, tuple[float, str, str]] = {
    "sail.beta": (
        0.5,
        "t sqrt(beta)",
        "q = D/G (Eq 9) does not depend on beta, so Eq 12 scales as beta^(-1/2) and the optimum "
        "controls are the same at every beta",
    ),
    "constants.mu_au3_per_day2": (
        0.5,
        "t sqrt(mu)",
        "q = D/G (Eq 9) and J/mu (Eq 8) do not depend on mu, so Eq 12 scales as mu^(-1/2) and "
        "the optimum controls are the same at every mu",
    ),
    "surface.rho_au": (
        -1.5,
        "t / rho^1.5",
        "on the cylinder r = rho / sin(theta) and G = -cot(theta) does not depend on rho, so "
        "Eq 12 scales as rho^(3/2) and the optimum controls are the same at every rho",
    ),
}


def _rescales(definition: SweepDefinition, path: str) -> bool:
    """Whether the axis ``path`` changes nothing but the scale of t at every point."""
    if path not in _RESCALING:
        return False
    axis = next(a for a in definition.axes if a.path == path)
    if axis.mode == "list" and sum(a.mode == "list" for a in definition.axes) > 1:
        return False  # zipped with another key: that key changes too
    for point in definition.points:
        raw = point.raw
        if path == "surface.rho_au" and (raw.get("surface") or {}).get("type") != "cylinder":
            return False
        optimization = raw.get("optimization") or {}
        if path == "sail.beta" and optimization.get("require_lrl_nonnegative", False):
            return False  # Eq 8: J/mu = -1 + beta n_r^3 + ... depends on beta
    return True


def _measured_spread(
    best: Sequence[Mapping[str, Any]], params: Sequence[str], path: str, power: float
) -> float | None:
    """Largest relative spread of ``t * value^power`` over the rows that differ only in ``path``."""
    groups: dict[tuple[Any, ...], list[float]] = {}
    for r in best:
        ft, value = r.get("flight_time_days"), r.get(path)
        if r.get("success") and ft is not None and value:
            key = tuple(r.get(p) for p in params if p != path)
            groups.setdefault(key, []).append(ft * float(value) ** power)
    spreads = [(max(g) - min(g)) / max(g) for g in groups.values() if len(g) > 1]
    return max(spreads) if spreads else None


def rescaling_notes(
    definition: SweepDefinition, best: Sequence[Mapping[str, Any]] = ()
) -> list[str]:
    """One line per swept axis that only rescales the flight time (the model's scaling, Eq 12).

    Such an axis spends a grid on one problem: t(beta) = t(beta_0) sqrt(beta_0 / beta) and, on
    the cylinder, t(rho) = t(rho_0) (rho / rho_0)^(3/2). With ``best`` rows, the line also says
    how well the solved points keep the invariant.
    """
    notes = []
    params = list(definition.parameters)
    for path in params:
        if not _rescales(definition, path):
            continue
        power, invariant, why = _RESCALING[path]
        spread = _measured_spread(best, params, path, power)
        measured = "" if spread is None else f" (these rows: constant to {spread:.1e} relative)"
        notes.append(
            f"**`{path}` only rescales the flight time**: {why}; {invariant} is constant"
            f"{measured}, so one point gives the others"
        )
    return notes
