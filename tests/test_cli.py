"""The sail-nlp command line: results, exit codes, bad input (issue 2, items 6 and "Bad input")."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from sail_nlp.app.cli import main
from tests.conftest import PROBE_FILE

# Paper, Table 1, single stage: k = 1.50968650 gives 157.83 d.
PAPER_T_SINGLE_DAYS = 157.83


def _write(tmp_path: Path, text: str, name: str = "p.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_evaluate_prints_the_flight_time(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["evaluate", str(PROBE_FILE), "--k", "1.50968650"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["success"] is True
    assert abs(doc["flight_time_days"] / PAPER_T_SINGLE_DAYS - 1) < 5e-3
    assert doc["stages"][0]["flight_time_days"] == doc["flight_time_days"]
    assert doc["quadrature_error_days"] < 1e-8


def test_evaluate_multistage_with_transitions(capsys: pytest.CaptureFixture[str]) -> None:
    # Table 1, two stages: k = 1.72659908, 1.24968798, transition at 58.556 deg
    rc = main(
        ["evaluate", str(PROBE_FILE), "--k", "1.72659908,1.24968798", "--transitions", "58.556"]
    )
    assert rc == 0
    doc = json.loads(capsys.readouterr().out)
    assert len(doc["stages"]) == 2
    assert doc["stages"][1]["theta_start_deg"] == pytest.approx(58.556)
    assert sum(s["flight_time_days"] for s in doc["stages"]) == pytest.approx(
        doc["flight_time_days"]
    )


def test_solve_writes_a_complete_solution(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "run"
    # 3: converged but does not fly (sail_nlp.app.verdict); the semi-analytic trajectories fail
    # the Eq 1 check (docs/verification.md)
    assert main(["solve", str(PROBE_FILE), "--stages", "2", "--out", str(out)]) == 3
    doc = json.loads((out / "solution.json").read_text())
    assert doc["success"] is True
    for key in (
        "status",
        "message",
        "flight_time_days",
        "stages",
        "quadrature_error_days",
        "problem",
        "solver",
        "versions",
        "wall_time_s",
        "ipopt_time_s",
        "trajectory",
        "verification",
    ):
        assert key in doc, key
    assert doc["problem"]["as_loaded"]["sail"]["beta"] == 0.15
    assert doc["solver"]["options"]["ipopt.linear_solver"] == "mumps"
    assert doc["solver"]["multistart"]["seed"] == 0
    assert {"casadi", "numpy", "scipy", "python"} <= set(doc["versions"])
    stage = doc["stages"][1]
    for key in ("k", "theta_start_deg", "theta_end_deg", "flight_time_days"):
        assert key in stage
    traj = doc["trajectory"]
    assert traj["schema"] == "sail_nlp.trajectory/1"
    n = len(traj["time"])
    assert (
        n > 100 and len(traj["position"]) == len(traj["velocity"]) == len(traj["sail_normal"]) == n
    )
    assert traj["time"][-1] == pytest.approx(doc["flight_time_days"], rel=1e-12)
    assert (out / "verification.json").exists()


def test_no_verify_skips_the_verification(tmp_path: Path) -> None:
    out = tmp_path / "run"
    assert main(["solve", str(PROBE_FILE), "--out", str(out), "--no-verify"]) == 0
    doc = json.loads((out / "solution.json").read_text())
    assert doc["verification"] is None
    assert not (out / "verification.json").exists()


def test_infeasible_problem_exits_1_with_an_explanation(tmp_path: Path) -> None:
    text = PROBE_FILE.read_text().replace("cone_angle_deg = -35.26", "cone_angle_deg = 35.26")
    out = tmp_path / "run"
    assert main(["solve", str(_write(tmp_path, text)), "--out", str(out)]) == 1
    doc = json.loads((out / "solution.json").read_text())
    assert doc["success"] is False
    assert doc["status"] in ("Infeasible_Problem_Detected", "Restoration_Failed")
    assert "theta_dot^2" in doc["message"]


BAD_FILES = [
    # (replace this, with this, the key the error must name)
    ("beta = 0.15", "beta = 0.15\nbetta = 1", "sail.betta"),
    ("beta = 0.15", "betta = 0.15", "sail.betta"),  # a misspelt required key is named as such
    ("beta = 0.15 ", "", "sail.beta"),
    ("beta = 0.15", "beta = -0.15", "sail.beta"),
    ("beta = 0.15", "beta = 0", "sail.beta"),
    ("a_au = 0.5", "a_au = 1.0", "surface"),  # R^2 < a^2 sin^2(theta) past 30 deg
    ("theta_end_deg = 80.0", "theta_end_deg = 95.0", "trajectory.theta_end_deg"),  # r <= 0 past 90
    ("k_min = 0.5", "k_min = 2.5", "control.k_min"),  # inverted bounds
    ("theta_start_deg = 0.0", "theta_start_deg = 85.0", "trajectory.theta_end_deg"),
    ("k_guess = 1.5", 'k_guess = "fast"', "control.k_guess"),
    ('law = "periodic"', 'law = "periodik"', "control.law"),
    ("[quadrature]", "[quadratur]", "quadratur"),
]


@pytest.mark.parametrize(("old", "new", "key"), BAD_FILES)
def test_bad_problem_files_exit_2_naming_the_key(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], old: str, new: str, key: str
) -> None:
    text = PROBE_FILE.read_text()
    assert old in text
    path = _write(tmp_path, text.replace(old, new, 1))
    out = tmp_path / "run"
    assert main(["solve", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert str(path) in err and key in err
    assert not out.exists()


def test_non_numeric_k_on_the_command_line(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["evaluate", str(PROBE_FILE), "--k", "1.5,abc"]) == 2
    err = capsys.readouterr().err
    assert "--k" in err and "abc" in err


def test_missing_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["solve", str(tmp_path / "nope.toml")]) == 2
    assert "file not found" in capsys.readouterr().err


def test_malformed_toml(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["solve", str(_write(tmp_path, "[sail\nbeta = 1"))]) == 2
    assert "not valid TOML" in capsys.readouterr().err


def test_console_script_has_no_traceback_on_bad_input(tmp_path: Path) -> None:
    path = _write(tmp_path, PROBE_FILE.read_text().replace("beta = 0.15", "beta = -1"))
    proc = subprocess.run(
        [sys.executable, "-m", "sail_nlp.app.cli", "solve", str(path)],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        check=False,
    )
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert proc.stderr.count("\n") == 1


#: The extra arguments each file-reading command needs ("{out}" becomes an output directory).
TYPO_COMMANDS = {
    "solve": ["--out", "{out}"],
    "evaluate": ["--k", "1.5"],
    "run": ["--out", "{out}"],
    "validate": [],
}


def _typo_line(path: Path, typo: str) -> int:
    return next(
        n for n, line in enumerate(path.read_text().splitlines(), 1) if line.startswith(typo)
    )


@pytest.mark.parametrize("command", sorted(TYPO_COMMANDS))
def test_the_same_typo_gives_the_same_line_from_every_command(
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
    command: str,
) -> None:
    text = PROBE_FILE.read_text()
    assert "beta = 0.15" in text
    path = _write(tmp_path, text.replace("beta = 0.15", "betta = 0.15", 1))
    monkeypatch.chdir(tmp_path)  # a default output directory (runs/...) would appear here
    args = [a.replace("{out}", str(tmp_path / "out")) for a in TYPO_COMMANDS[command]]
    assert main([command, str(path), *args]) == 2
    captured = capsys.readouterr()
    # one format for every command (sail_nlp.inputs.locate.error_line): file:line: key: message
    line = _typo_line(path, "betta")
    assert captured.err == f"error: {path}:{line}: sail.betta: unknown key (did you mean 'beta'?)\n"
    assert captured.out == ""
    assert [p.name for p in tmp_path.iterdir()] == [path.name]


def test_sweep_reports_a_typo_like_validate(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    text = (PROBE_FILE.parent / "sweep_beta_stages.toml").read_text()
    assert "\nbeta = " in text
    path = _write(tmp_path, text.replace("\nbeta = ", "\nbetta = ", 1))
    monkeypatch.chdir(tmp_path)
    errors = []
    for command in ("sweep", "validate"):
        assert main([command, str(path)]) == 2
        errors.append(capsys.readouterr().err)
    line = _typo_line(path, "betta")
    assert errors[0] == errors[1]
    assert errors[0] == f"error: {path}:{line}: sail.betta: unknown key (did you mean 'beta'?)\n"
    assert [p.name for p in tmp_path.iterdir()] == [path.name]
