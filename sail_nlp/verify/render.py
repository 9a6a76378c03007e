"""``verification.md``: the verdict, the table of checks and the figures, as Markdown text.

The verdict says PASSED / FAILED and the physical words of sail_nlp.app.verdict (``flies`` /
``does not fly``); stage numbers are 1-based, as the command line prints them (the JSON keeps
the trajectory schema's 0-based ``stage`` values).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

from sail_nlp.verify.report import VerificationReport


def _fmt(x: float) -> str:
    if math.isnan(x):
        return "NaN"
    if math.isinf(x):
        return "+inf" if x > 0 else "-inf"
    return f"{x:.3e}"


def render_markdown(report: VerificationReport, figure_names: Mapping[str, str]) -> str:
    """Text of ``verification.md``: the verdict first, a table of checks, then the figures.

    ``figure_names`` maps a caption to a file name relative to the Markdown file.
    """
    lines = ["# Verification against Eq 1", ""]
    if report.passed:
        lines.append(
            f"**Verdict: PASSED** - flies (Eq 1 satisfied): all "
            f"{sum(c.decides for c in report.checks)} deciding checks pass."
        )
    else:
        names = ", ".join(f"`{c.name}`" for c in report.failed)
        lines.append(
            f"**Verdict: FAILED** - does not fly (Eq 1 not satisfied): {len(report.failed)} "
            f"check(s) fail: {names}."
        )
    lines += [
        "",
        "Eq 1 with the ideal-sail force along the sail normal (NOTES item 1): "
        "`a = -mu/r^2 r_hat + beta mu/r^2 (n.r_hat)^2 n`.",
        f"Trajectory: `{report.origin}`"
        + (f" (source `{report.source}`)" if report.source else "")
        + f", {len(report.time)} samples, {int(report.stage[-1]) + 1} stage(s).",
        "",
        "| check | value | threshold | unit | result | detail |",
        "|---|---|---|---|---|---|",
    ]
    for c in report.checks:
        verdict = ("pass" if c.passed else "**FAIL**") + ("" if c.decides else " (reported only)")
        detail = c.detail.replace("|", "\\|")
        lines.append(
            f"| `{c.name}` | {_fmt(c.value)} | {_fmt(c.threshold)} | {c.unit} | {verdict} "
            f"| {detail} |"
        )
    if report.skipped:
        lines += ["", "Not applicable:", ""]
        lines += [f"- `{n}`: {r}" for n, r in report.skipped]
    measured = [d for d in report.transitions if d.get("repeated_sample")]
    if measured:
        lines += [
            "",
            "| stage start | t (d) | theta (deg) | abs Delta v (AU/d) | Delta v / v |",
            "|---|---|---|---|---|",
        ]
        for d in measured:
            lines.append(
                f"| {d['stage'] + 1} | {d['time']:.6g} | {math.degrees(d['theta_rad']):.6g} | "
                f"{_fmt(d['delta_v_au_per_day'])} | {_fmt(d['delta_v_rel'])} |"
            )
    if figure_names:
        lines += ["", "## Figures", ""]
        lines += [f"![{caption}]({name})" for caption, name in figure_names.items()]
    else:
        lines += [
            "",
            "No figures here: `sail-nlp verify solution.json` (in this folder) draws them.",
        ]
    return "\n".join(lines) + "\n"
