"""The problem files of problems/: every one validates; the paper's cases run (issue 4).

Quick runs (``--quick``: 16 nodes, 40 samples per stage, no multi-start) keep the default run
short; the full-resolution numbers are in docs/figures.md (scripts/make_figures.py).
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from sail_nlp.app.cli import main

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = sorted((ROOT / "problems").glob("*.toml"))
PAPER_FILES = ["fig3_constant_clock", "fig4_periodic", "fig5_6_probe_optima"]


@pytest.mark.parametrize("path", PROBLEMS, ids=[p.name for p in PROBLEMS])
def test_every_problem_file_validates(path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["validate", str(path)]) == 0, capsys.readouterr().err
    assert capsys.readouterr().out.startswith(f"ok: {path}")


def test_the_paper_files_exist() -> None:
    names = {p.stem for p in PROBLEMS}
    assert set(PAPER_FILES) <= names


@pytest.fixture(scope="module")
def quick_runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[int, Path]]:
    out = {}
    base = tmp_path_factory.mktemp("paper")
    for name in PAPER_FILES:
        target = base / name
        rc = main(["run", str(ROOT / "problems" / f"{name}.toml"), "--quick", "--out", str(target)])
        out[name] = (rc, target)
    return out


@pytest.mark.parametrize("name", PAPER_FILES)
def test_quick_run_of_each_paper_file(name: str, quick_runs: dict[str, tuple[int, Path]]) -> None:
    rc, out = quick_runs[name]
    # 3 (converged, does not fly; sail_nlp.app.verdict), not 0: the semi-analytic trajectories
    # fail the independent Eq 1 check (docs/verification.md)
    assert rc == 3
    family = json.loads((out / "family.json").read_text())
    assert family["success"] is True
    for member in family["members"]:
        assert member["success"], member
        assert member["flight_time_days"] > 0
        folder = out / member["folder"]
        assert (folder / "solution.json").is_file()
        assert (folder / "trajectory.csv").is_file()
        assert (folder / "verification.json").is_file()
    assert rc == (0 if family["verification_passed"] else 3)


def test_fig3_constant_clock_exists_to_the_end(quick_runs: dict[str, tuple[int, Path]]) -> None:
    # q = (2 n_theta + B)/G carries the factor cos(delta_0) (Eqs 7, 9 with n_theta constant), so
    # where theta_dot^2 > 0 does not depend on delta_0: every member reaches theta_end = 179 deg.
    family = json.loads((quick_runs["fig3_constant_clock"][1] / "family.json").read_text())
    times = [m["flight_time_days"] for m in family["members"]]
    for m in family["members"]:
        assert m["theta_exists_deg"] == pytest.approx(179.0)
        assert m["theta_drawn_deg"] == pytest.approx(179.0)
    # a larger clock angle spends more of the thrust azimuthally: slower in theta
    assert times == sorted(times)


def test_fig4_periodic_k2_becomes_ill_defined_near_the_papers_angle(
    quick_runs: dict[str, tuple[int, Path]],
) -> None:
    # Paper Section 3.3: "this upper limit of delta is reached at about theta = 82.5 deg for k = 2".
    # Here theta_dot^2 -> 0 (Eq 9) at 83.94 deg (checked on and between the quadrature nodes).
    family = json.loads((quick_runs["fig4_periodic"][1] / "family.json").read_text())
    by_k = {m["value"]: m for m in family["members"]}
    k2 = by_k[2.0]
    assert 83.5 < k2["theta_exists_deg"] < 84.5
    assert k2["theta_drawn_deg"] < k2["theta_exists_deg"]
    # k < 1 (and k = 1) exist on the whole range; k = 1.5 ends before the clock-angle limit 120 deg
    for k in (0.25, 0.5, 0.75, 1.0):
        assert by_k[k]["theta_exists_deg"] == pytest.approx(179.0)
    assert 100.0 < by_k[1.5]["theta_exists_deg"] < 120.0


def test_fig5_6_probe_flight_time_decreases_with_stages(
    quick_runs: dict[str, tuple[int, Path]],
) -> None:
    family = json.loads((quick_runs["fig5_6_probe_optima"][1] / "family.json").read_text())
    times = [m["flight_time_days"] for m in family["members"]]
    assert [len(m["stages"]) for m in family["members"]] == [1, 2, 3, 4]
    assert times == sorted(times, reverse=True)
    # Table 1: 157.83, 144.34, 142.18, 140.95 d; the quick run (no multi-start) within 3 %
    for t, paper in zip(times, (157.83, 144.34, 142.18, 140.95)):
        assert abs(t / paper - 1) < 0.03
    assert (
        quick_runs["fig5_6_probe_optima"][1] / family["members"][1]["folder"] / "ipopt.log"
    ).stat().st_size > 0


def test_velocity_figures_for_figs_7_and_8(quick_runs: dict[str, tuple[int, Path]]) -> None:
    out = quick_runs["fig5_6_probe_optima"][1]
    md = (out / "report.md").read_text()
    assert "figures/velocity_profiles.png" in md
    assert "figures/velocity_components.png" in md
    assert re.search(r"Fig 7", md) and re.search(r"Fig 8", md)
