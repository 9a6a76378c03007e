"""`sail-nlp verify`: exit codes, reports, bad trajectory files (issue 3, items 4 and Bad input)."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import pytest

from sail_nlp.app.cli import main
from sail_nlp.verify import sun_facing_kepler_trajectory
from tests.conftest import PROBE_FILE, ROOT

EXAMPLE = ROOT / "docs" / "examples" / "trajectory_example.json"


def test_example_trajectory_passes(tmp_path: Path) -> None:
    assert main(["verify", str(EXAMPLE), "--out", str(tmp_path)]) == 0
    report = json.loads((tmp_path / "verification.json").read_text())
    assert report["passed"] is True
    md = (tmp_path / "verification.md").read_text()
    assert "**Verdict: PASSED**" in md
    for name in ("verification_3d.png", "verification_residuals.png"):
        assert (tmp_path / name).stat().st_size > 10_000
        assert name in md


def test_semi_analytic_solution_fails_and_exits_1(tmp_path: Path) -> None:
    run = tmp_path / "run"
    main(["solve", str(PROBE_FILE), "--out", str(run), "--no-verify"])
    assert main(["verify", str(run / "solution.json"), "--out", str(tmp_path / "v")]) == 1
    report = json.loads((tmp_path / "v" / "verification.json").read_text())
    assert report["passed"] is False
    names = {c["name"] for c in report["checks"] if not c["passed"]}
    assert "eom_residual_max" in names


def test_solve_embeds_the_verification_summary(tmp_path: Path) -> None:
    run = tmp_path / "run"
    main(["solve", str(PROBE_FILE), "--out", str(run)])
    doc = json.loads((run / "solution.json").read_text())
    assert doc["verification"]["passed"] is False
    assert "eom_residual_max" in doc["verification"]["failed_checks"]
    assert (run / "verification.md").exists()


def _bad(data: dict, field: str):
    d = copy.deepcopy(data)
    if field == "missing":
        del d["velocity"]
    elif field == "lengths":
        d["time"] = d["time"][:-1]
    elif field == "normal":
        d["sail_normal"][3] = [2.0, 0.0, 0.0]
    elif field == "nan":
        d["position"][5][0] = float("nan")
    elif field == "time":
        d["time"][7] = d["time"][6]
    elif field == "schema":
        d["schema"] = "sail_nlp.trajectory/99"
    return d


@pytest.mark.parametrize(
    ("case", "key"),
    [
        ("missing", "velocity"),
        ("lengths", "time"),
        ("normal", "sail_normal"),
        ("nan", "position"),
        ("time", "time"),
        ("schema", "schema"),
    ],
)
def test_bad_trajectory_files_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], case: str, key: str
) -> None:
    data = sun_facing_kepler_trajectory(beta=0.15, n_samples=50)
    path = tmp_path / "t.json"
    # NaN is not valid JSON for strict readers, but Python's json writes and reads it
    path.write_text(json.dumps(_bad(data, case)))
    out = tmp_path / "out"
    assert main(["verify", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert str(path) in err and key in err
    assert not out.exists()
