"""What a user reads (issue 13, items 1, 2, 5 and 6): two verdicts, active bounds, docs, rescaling.

1. The solver outcome (converged / failed) and the physical verdict (flies / does not fly / not
   checked) are separate words on the command line, in solution.json and in the reports; one
   exit-code rule (sail_nlp.app.verdict) for solve, run and verify.
2. The bounds active at an optimum are listed with dT/d(bound) from IPOPT's multipliers.
5. Documentation agrees with the tool; stage numbers a person reads are 1-based; the cone sign a
   surface needs; ``Problem.with_values``.
6. A sweep axis that only rescales the flight time (beta; the cylinder's rho) is named in the
   sweep report.
"""

from __future__ import annotations

import contextlib
import io as stdio
import json
import math
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from sail_nlp.app import verdict
from sail_nlp.app.cli import build_parser, main
from sail_nlp.inputs.errors import InputError
from sail_nlp.surface.spec import Problem, parse_problem
from tests.conftest import PROBE_FILE, ROOT

README = (ROOT / "README.md").read_text()
PROBLEM_FILES_DOC = (ROOT / "docs" / "problem-files.md").read_text()

# A cylinder mission built for these tests (issue 13 item 2 has one with no problem file): on
# r sin(theta) = 1 AU from 15 to 80 deg in 2 stages, the first k sits at the default k_max = 3.
# (Not to 90 deg: G = -cot(theta) vanishes there, and Eq 9's theta_dot with it diverges.)
CYLINDER = """
[mission]
name = "cylinder"

[sail]
beta = 0.15
cone_angle_deg = -35.26

[surface]
type = "cylinder"
rho_au = 1.0

[trajectory]
theta_start_deg = 15.0
theta_end_deg = 80.0

[control]
law = "periodic"
stages = 2
k_min = 0.1
k_max = 3.0
k_guess = 1.0

[optimization]
random_starts = 3
"""


def _cli(argv: list[str]) -> tuple[int, str]:
    """``sail-nlp ARGV`` in this process: exit code and stdout."""
    buf = stdio.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = main(argv)
    return rc, buf.getvalue()


def _cylinder(tmp_path: Path, text: str = CYLINDER) -> Path:
    path = tmp_path / "cylinder.toml"
    path.write_text(text)
    return path


def _problem(text: str, source: str = "cylinder.toml") -> Problem:
    import tomllib

    return parse_problem(tomllib.loads(text), source)


@pytest.fixture(scope="module")
def probe2(tmp_path_factory: pytest.TempPathFactory) -> tuple[int, str, Path]:
    """``sail-nlp solve`` of the 2-stage probe, verified (the issue's case)."""
    out = tmp_path_factory.mktemp("probe2") / "run"
    rc, text = _cli(["solve", str(PROBE_FILE), "--stages", "2", "--out", str(out)])
    return rc, text, out


@pytest.fixture(scope="module")
def probe2_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[int, str, Path]:
    """``sail-nlp run --quick`` of the 2-stage probe (its report)."""
    out = tmp_path_factory.mktemp("probe2run") / "run"
    rc, text = _cli(["run", str(PROBE_FILE), "--quick", "--stages", "2", "--out", str(out)])
    return rc, text, out


# --- 1. two verdicts, one exit-code rule ------------------------------------------------------


def test_exit_code_rule() -> None:
    v = verdict
    assert v.exit_code(True, True) == v.EXIT_OK == 0
    assert v.exit_code(True, None) == 0  # converged, not checked (--no-verify)
    assert v.exit_code(True, False) == v.EXIT_DOES_NOT_FLY == 3
    assert v.exit_code(False, None) == v.exit_code(False, False) == v.EXIT_SOLVER_FAILED == 1
    # a family exits with its worst member: a failed solve before one that does not fly
    assert v.worst_exit_code([0, 3, 1, 0]) == 1
    assert v.worst_exit_code([0, 3, 0]) == 3
    assert v.worst_exit_code([0, 0]) == 0 and v.worst_exit_code([]) == 0
    assert v.both_words(True, False) == "converged, does not fly"
    assert v.both_words(True, True) == "converged, flies"
    assert v.both_words(True, None, evaluated=True) == "evaluated, not checked"
    assert v.both_words(False, False) == "failed, not checked"  # no trajectory to judge


def test_solve_line_and_solution_json_carry_both_verdicts(probe2: tuple[int, str, Path]) -> None:
    rc, text, out = probe2
    # converged but does not fly: the semi-analytic trajectories fail Eq 1 (docs/verification.md)
    assert rc == verdict.EXIT_DOES_NOT_FLY
    lines = text.splitlines()
    assert lines[0].startswith("converged, does not fly: Solve_Succeeded: ")
    assert lines[1].startswith("physical verdict: does not fly (Eq 1 not satisfied): ")
    assert not any(line.startswith("ok") for line in lines)
    doc = json.loads((out / "solution.json").read_text())
    assert doc["solver"]["outcome"] == "converged" and doc["solver"]["status"] == "Solve_Succeeded"
    assert doc["physical_verdict"] == "does not fly (Eq 1 not satisfied)"
    assert doc["flies"] is False
    # the fields a program read before are still there, meaning what they meant
    assert doc["success"] is True and doc["verification"]["passed"] is False


def test_solve_without_verification_says_not_checked_and_exits_0(tmp_path: Path) -> None:
    out = tmp_path / "run"
    rc, text = _cli(["solve", str(PROBE_FILE), "--out", str(out), "--no-verify"])
    assert rc == 0
    assert text.startswith("converged, not checked: ")
    doc = json.loads((out / "solution.json").read_text())
    assert doc["flies"] is None and doc["physical_verdict"].startswith("not checked")


def test_failed_solve_says_failed_and_exits_1(tmp_path: Path) -> None:
    # +35.26 deg cannot leave the pole on the probe's sphere (docs/problem-files.md, cone sign)
    text = PROBE_FILE.read_text().replace("cone_angle_deg = -35.26", "cone_angle_deg = 35.26")
    path = tmp_path / "p.toml"
    path.write_text(text)
    rc, printed = _cli(["solve", str(path), "--out", str(tmp_path / "run")])
    assert rc == verdict.EXIT_SOLVER_FAILED
    assert printed.startswith("failed, not checked: ")
    assert "physical verdict: not checked (no trajectory)" in printed
    assert "active bounds" not in printed  # no optimum, so no bound is active at it
    doc = json.loads((tmp_path / "run" / "solution.json").read_text())
    assert doc["solver"]["outcome"] == "failed" and doc["flies"] is None
    assert doc["active_bounds"] == []


def test_run_line_and_report_heading_carry_both_words(probe2_run: tuple[int, str, Path]) -> None:
    rc, text, out = probe2_run
    assert rc == verdict.EXIT_DOES_NOT_FLY
    member = text.splitlines()[0]
    assert member.startswith("converged, does not fly: solar_probe: Solve_Succeeded")
    md = (out / "report.md").read_text()
    assert "**OK**" not in md and "ok:" not in md
    assert "\n## Verdict: converged, does not fly\n" in md
    assert md.index("## Verdict") < md.index("| case |")  # before the results table
    assert "## Verification: does not fly" in md
    assert "**does not fly (Eq 1 not satisfied)**" in md
    page = (out / "report.html").read_text()
    assert "<h2>Verdict: converged, does not fly</h2>" in page and "<strong>OK</strong>" not in page
    header = next(line for line in md.splitlines() if line.startswith("| case |"))
    assert "| solver |" in header and "| physical verdict |" in header
    family = json.loads((out / "solution.json").read_text())
    assert family["solver"]["outcome"] == "converged" and family["flies"] is False


def test_every_result_command_documents_the_exit_codes_in_help() -> None:
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    for name in ("solve", "run", "ocp", "verify"):
        text = " ".join(sub.choices[name].format_help().split())
        assert "3 converged but does not fly" in text, name
        assert "1 the solver failed" in text, name
    section = README.split("## Command line", 1)[1].split("\n## ", 1)[0]
    for code, words in ((0, "flies"), (1, "solver failed"), (2, "bad input"), (3, "does not fly")):
        row = next(line for line in section.splitlines() if line.startswith(f"| **{code}** |"))
        assert words in row, row


# --- 2. active bounds -------------------------------------------------------------------------


def test_cylinder_k_at_k_max_is_listed_with_its_sensitivity(tmp_path: Path) -> None:
    from sail_nlp.surface.solve import solve

    rc, text = _cli(["solve", str(_cylinder(tmp_path)), "--out", str(tmp_path / "run")])
    assert rc == verdict.EXIT_DOES_NOT_FLY, text
    line = next(s for s in text.splitlines() if s.startswith("active bounds: "))
    assert line.startswith("active bounds: k1 = k_max 3 (dT/dk_max = -"), line
    assert "k2" not in line
    doc = json.loads((tmp_path / "run" / "solution.json").read_text())
    (bound,) = doc["active_bounds"]
    assert bound["bound"] == "control.k_max" and bound["side"] == "upper"
    assert bound["stage_index"] == 0 and bound["value"] == 3.0
    # CasADi's sign: lam_x > 0 at an active upper bound; raising k_max shortens the flight
    assert bound["multiplier"] > 0 and bound["sensitivity"] == -bound["multiplier"]
    assert doc["stages"][0]["k"] == pytest.approx(3.0, abs=1e-9)
    # the sensitivity is the slope of the optimum in k_max: the trapezoid of the slopes at both
    # ends matches the finite difference to O(h^2)
    problem = _problem(CYLINDER)
    h = 0.05
    raised, _ = solve(problem.with_values({"control.k_max": 3.0 + h}))
    (b2,) = raised.active_bounds
    slope = (raised.flight_time_days - doc["flight_time_days"]) / h
    mean = 0.5 * (bound["sensitivity"] + b2.sensitivity)
    assert slope < 0 and abs(slope / mean - 1) < 1e-2, (slope, bound["sensitivity"], mean)


def test_interior_optimum_lists_no_bound(probe2: tuple[int, str, Path], tmp_path: Path) -> None:
    # the single-stage probe: k = 1.6241 inside [0.5, 1.72659908] (docs/table1.md)
    rc, text = _cli(["solve", str(PROBE_FILE), "--out", str(tmp_path / "one"), "--no-verify"])
    assert rc == 0 and "active bounds: none" in text.splitlines()
    assert json.loads((tmp_path / "one" / "solution.json").read_text())["active_bounds"] == []
    # two stages: the first k at the paper's bound (Table 1, NOTES item 5)
    _, text2, _ = probe2
    assert "active bounds: k1 = k_max 1.72659908 (dT/dk_max = -" in text2.splitlines()[-2]


def test_stage_width_and_free_cone_bounds(probe: Problem) -> None:
    from sail_nlp.surface.solve import solve

    wide = probe.with_values({"control.stages": 3, "optimization.min_stage_width_deg": 26.0})
    result, _ = solve(wide)
    widths = [b for b in result.active_bounds if b.quantity == "stage_width"]
    assert widths and all(b.side == "lower" and b.unit == "deg" for b in widths)
    # at a lower bound lam < 0 and a wider minimum lengthens the flight
    assert all(b.multiplier < 0 < b.sensitivity for b in widths)
    assert all(b.label().startswith(f"stage {b.stage_index + 1} width = ") for b in widths)
    slope = (
        solve(wide.with_values({"optimization.min_stage_width_deg": 26.5}))[0].flight_time_days
        - result.flight_time_days
    ) / 0.5
    assert slope > 0
    # the cylinder's best cone is near -35.26 deg; capped at -30 deg the cone sits at that bound
    free = _problem(CYLINDER).with_values(
        {
            "sail.cone_angle_free": True,
            "sail.cone_angle_min_deg": -30.0,
            "sail.cone_angle_deg": -20.0,
        }
    )
    result, _ = solve(free)
    (cone,) = [b for b in result.active_bounds if b.quantity == "cone"]
    assert cone.bound == "sail.cone_angle_min_deg" and cone.value == pytest.approx(-30.0)
    assert cone.stage_index is None and cone.sensitivity > 0  # a lower cap would be faster


def test_q_floor_and_free_law_bounds_are_grouped_per_stage(probe: Problem) -> None:
    from sail_nlp.surface.active_bounds import active_bounds
    from sail_nlp.surface.solve import _bounds, layout_of

    problem = probe.with_values({"control.stages": 2, "control.law": "free"})
    layout = layout_of(problem)
    bounds = _bounds(problem, layout)
    n = layout.nodes
    x = np.full(layout.n_x, 0.5)
    x[layout.sl_controls][:n] = 1.0  # stage 1: n_theta/sin(alpha) at +1 everywhere
    x[layout.n_controls] = math.radians(40.0)  # the transition
    x[layout.i_cone] = math.radians(problem.sail.cone_angle_deg)
    lifted = x[layout.sl_lifted]
    lifted[n + 3 : n + 5] = problem.optimization.min_d_over_g  # 2 nodes of stage 2 at the floor
    lam_x = np.zeros(layout.n_x)
    lam_x[layout.sl_controls][:n] = 0.25
    lam_x[layout.sl_lifted][n + 3 : n + 5] = [-2.0, -3.0]
    g = np.full(layout.n_g, 1.0)
    found = active_bounds(
        problem, layout, bounds, {"x": x, "g": g, "lam_x": lam_x, "lam_g": np.zeros(layout.n_g)}
    )
    by = {b.quantity: b for b in found}
    assert set(by) == {"n_theta", "q"}, found
    assert by["n_theta"].entries == n and by["n_theta"].side == "upper"
    assert by["n_theta"].sensitivity == pytest.approx(-0.25 * n)
    q = by["q"]
    assert (q.stage_index, q.entries, q.of_entries, q.side) == (1, 2, n, "lower")
    assert q.multiplier == -5.0 and q.sensitivity == 5.0
    assert q.label().startswith("q = min_d_over_g 1e-06 at 2 of 40 nodes of stage 2")


# --- 5. docs that agree with the tool -------------------------------------------------------


def test_solve_writes_verification_md_without_figures_and_says_so(
    probe2: tuple[int, str, Path],
) -> None:
    _, _, out = probe2
    md = (out / "verification.md").read_text()
    assert "![" not in md and "`sail-nlp verify solution.json`" in md
    quickstart = README.split("## Quickstart", 1)[1].split("\n## ", 1)[0]
    assert "with figures" not in quickstart and "adds the figures" in quickstart


def test_verification_md_numbers_stages_from_1(probe2: tuple[int, str, Path]) -> None:
    _, _, out = probe2
    md = (out / "verification.md").read_text()
    verdict_line = next(line for line in md.splitlines() if line.startswith("**Verdict"))
    assert verdict_line.startswith("**Verdict: FAILED** - does not fly (Eq 1 not satisfied)")
    assert "2 stage(s)" in md
    table = md.split("| stage start |", 1)[1].splitlines()
    # the one transition of a 2-stage trajectory starts stage 2 (stages[1] in the JSON)
    assert table[2].startswith("| 2 | "), table[:3]
    data = json.loads((out / "verification.json").read_text())
    assert [d["stage"] for d in data["transitions"]] == [1]  # JSON keeps 0-based indices


def test_evaluation_message_numbers_stages_from_1() -> None:
    from sail_nlp.surface.solve import evaluate

    flipped = _problem(CYLINDER.replace("-35.26", "35.26")).with_values({"control.stages": 1})
    result, _ = evaluate(flipped, [1.0])
    assert not result.success and "stage(s) 1 (Eq 9)" in result.message


def test_cone_sign_explained_and_true_on_the_cylinder() -> None:
    from sail_nlp.surface.solve import evaluate

    section = PROBLEM_FILES_DOC.split("### Which cone sign a surface needs", 1)[1]
    section = section.split("\n## ", 1)[0]
    assert "n_theta at the stage start has the sign of G" in section
    assert "+35.26 deg makes theta_dot^2 < 0" in section
    inward = _problem(CYLINDER).with_values({"control.stages": 1})  # G = -cot(theta) < 0
    outward = inward.with_values(
        {"trajectory.theta_start_deg": 100.0, "trajectory.theta_end_deg": 150.0}  # G > 0
    )
    # Eq 9 at the stage start: theta_dot^2 = 2 beta mu n_r^2 n_theta / (r^3 G), n_theta =
    # sin(alpha) sin(k theta_0): +35.26 deg is infeasible for every k in [0.1, 3] from 15 deg
    for k in np.linspace(0.1, 3.0, 8):
        result, _ = evaluate(inward, [k], cone_angle_deg=35.26)
        assert not result.success and result.stages[0].min_d_over_g < 0, k
    assert evaluate(inward, [1.0], cone_angle_deg=-35.26)[0].success
    # moving outward the sign flips (while k theta_0 < 180 deg)
    for k in (0.5, 1.0):
        assert evaluate(outward, [k], cone_angle_deg=35.26)[0].success, k
        assert not evaluate(outward, [k], cone_angle_deg=-35.26)[0].success, k


def test_with_values_changes_one_parameter_and_validates(probe: Problem) -> None:
    lighter = probe.with_values({"sail.beta": 0.1})
    assert lighter.sail.beta == 0.1 and probe.sail.beta == 0.15  # the original is unchanged
    assert lighter.raw["sail"]["beta"] == 0.1 and lighter.control == probe.control
    three = probe.with_values({"control.stages": 3})
    assert three.control.stages == 3 and len(three.control.parameter_guess) == 3
    with pytest.raises(InputError, match=r"sail\.betta: unknown key \(did you mean 'beta'\?\)"):
        probe.with_values({"sail.betta": 0.1})
    with pytest.raises(InputError, match=r"sail\.beta: must be > 0"):
        probe.with_values({"sail.beta": -1.0})
    with pytest.raises(InputError, match="not a dotted key path"):
        probe.with_values({"beta": 0.1})
    section = README.split("## From Python", 1)[1].split("\n## ", 1)[0]
    assert 'problem.with_values({"sail.beta": 0.1})' in section  # run by tests/test_readme.py


# --- 6. sweep axes that only rescale ----------------------------------------------------------


def test_beta_and_rho_only_rescale_the_optimum(probe: Problem) -> None:
    from sail_nlp.surface.solve import solve

    # Eq 12: dt/dtheta = sqrt(r^3 / (beta mu n_r^2 q)) with q = D/G independent of beta and, on
    # the cylinder (r = rho / sin(theta), G = -cot(theta)), of rho
    a, _ = solve(probe.with_values({"sail.beta": 0.15}))
    b, _ = solve(probe.with_values({"sail.beta": 0.3}))
    assert b.flight_time_days * math.sqrt(0.3) == pytest.approx(
        a.flight_time_days * math.sqrt(0.15), rel=1e-9
    )
    np.testing.assert_allclose(b.design, a.design, atol=1e-7)
    cylinder = _problem(CYLINDER)
    c, _ = solve(cylinder)
    d, _ = solve(cylinder.with_values({"surface.rho_au": 2.0}))
    assert d.flight_time_days / c.flight_time_days == pytest.approx(2.0**1.5, rel=1e-9)
    np.testing.assert_allclose(d.design, c.design, atol=1e-7)


def _sweep_report(tmp_path: Path, raw: dict[str, Any]) -> tuple[str, list[dict[str, Any]]]:
    """Solve every point in this process (no pool) and write the sweep's report.md."""
    from sail_nlp.app import io
    from sail_nlp.app.sweep import load_rows, run_point, validate_sweep, write_report
    from sail_nlp.app.sweep.report import SweepSummary
    from sail_nlp.app.sweep.rows import RESULTS_FILE, make_row

    definition = validate_sweep(raw, "sweep.toml")
    for point in definition.points:
        row = make_row(definition, point, run_point(point.task("sweep.toml", False)))
        io.append_csv_row(tmp_path / RESULTS_FILE, definition.columns(), row)
    n = len(definition.points)
    summary = SweepSummary(n, 0, n, n, 0, 0, 0, 1.0, {"kind": "test", "workers": 1}, 0, 1)
    report = write_report(definition, summary, tmp_path).read_text()
    return report, load_rows(definition, tmp_path)


def test_sweep_report_names_an_axis_that_only_rescales(probe_raw: dict, tmp_path: Path) -> None:
    import copy

    raw = copy.deepcopy(probe_raw)
    raw["quadrature"] = {"nodes_per_stage": 12}
    raw["optimization"]["random_starts"] = 0
    raw["sweep"] = {"grid": {"sail.beta": [0.15, 0.3], "control.stages": [1, 2]}}
    report, _ = _sweep_report(tmp_path / "beta", raw)
    (line,) = [s for s in report.splitlines() if "only rescales" in s]
    assert line.startswith("- **`sail.beta` only rescales the flight time**")
    assert "t sqrt(beta) is constant" in line
    spread = float(re.search(r"constant to ([0-9.e+-]+) relative", line).group(1))
    assert spread < 1e-8  # the rows themselves keep t sqrt(beta) (Eq 12)
    assert "control.stages" not in line  # the stage count changes the problem
    # Eq 8 depends on beta: imposed, beta is no longer a pure rescaling
    from sail_nlp.app.sweep import validate_sweep
    from sail_nlp.app.sweep.report import rescaling_notes

    raw["optimization"]["require_lrl_nonnegative"] = True
    assert rescaling_notes(validate_sweep(raw, "sweep.toml")) == []


def test_sweep_marks_rows_where_a_bound_is_active(tmp_path: Path) -> None:
    import tomllib

    raw = tomllib.loads(CYLINDER)
    raw["quadrature"] = {"nodes_per_stage": 16}
    raw["optimization"]["random_starts"] = 0
    raw["sweep"] = {"grid": {"control.k_max": [3.0, 10.0], "surface.rho_au": [1.0, 2.0]}}
    report, rows = _sweep_report(tmp_path, raw)
    for row in rows:
        assert row["success"], row
        at_bound = row["controls"][0] == pytest.approx(row["control.k_max"], abs=1e-9)
        assert bool(row["active_bounds"]) == at_bound, row
        if at_bound:
            assert row["active_bounds"][0].startswith(f"k1 = k_max {row['control.k_max']:g} ")
    assert any(r["active_bounds"] for r in rows) and not all(r["active_bounds"] for r in rows)
    assert "**active bounds decide 2 of 4 converged optima**" in report
    assert "| active bounds |" in report
    (line,) = [s for s in report.splitlines() if "only rescales" in s]
    assert "`surface.rho_au`" in line and "t / rho^1.5 is constant" in line
