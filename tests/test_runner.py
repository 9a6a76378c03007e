"""sail-nlp validate / run (sail_nlp.app.run): bad input, reports, re-runs, helpers (issue 4)."""

from __future__ import annotations

import base64
import json
import re
from pathlib import Path

import numpy as np
import pytest

from sail_nlp.app import plots
from sail_nlp.app.cli import main
from sail_nlp.app.outcome import CSV_HEADER, legend_label
from sail_nlp.app.progress import ProgressLine
from sail_nlp.inputs.locate import key_line_numbers, line_of_key

ROOT = Path(__file__).resolve().parents[1]
FIG3 = ROOT / "problems" / "fig3_constant_clock.toml"
PROBE = ROOT / "problems" / "solar_probe.toml"

SMALL_FAMILY = """
[mission]
name = "small_family"

[sail]
beta = 0.15
cone_angle_deg = -35.26

[surface]
type = "sphere"    # a comment with [brackets]
a_au = 1.0
radius_au = 1.5

[trajectory]
theta_start_deg = 0.0
theta_end_deg = 120.0

[control]
law = "periodic"
k_min = 0.1
k_max = 3.0
k_guess = 1.0

[run]
mode = "family"
find_existence_limit = true

[family]
parameter = "control.k_guess"
values = [0.5, 2.0]
label = "k"
"""


def _write(tmp_path: Path, text: str, name: str = "p.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def _error(capsys: pytest.CaptureFixture[str]) -> str:
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    return err


# --- validate: bad files -------------------------------------------------------------------------


def test_unknown_key_has_suggestion_and_line(tmp_path: Path, capsys) -> None:
    text = SMALL_FAMILY.replace("a_au = 1.0", "a_au = 1.0\nradius_a = 1.0")
    path = _write(tmp_path, text)
    assert main(["validate", str(path)]) == 2
    err = _error(capsys)
    line = text.splitlines().index("radius_a = 1.0") + 1
    assert f"{path}:{line}: surface.radius_a: unknown key (did you mean 'radius_au'?)" in err


def test_misspelt_required_key_points_at_the_misspelling(tmp_path: Path, capsys) -> None:
    text = SMALL_FAMILY.replace("beta = 0.15", "betta = 0.15")
    path = _write(tmp_path, text)
    assert main(["validate", str(path)]) == 2
    err = _error(capsys)
    line = text.splitlines().index("betta = 0.15") + 1
    assert f"{path}:{line}: sail.betta: unknown key (did you mean 'beta'?)" in err


def test_unknown_verification_key_gets_a_suggestion(tmp_path: Path, capsys) -> None:
    text = SMALL_FAMILY + "\n[verification]\neom_residal_max = 1e-3\n"
    path = _write(tmp_path, text)
    assert main(["validate", str(path)]) == 2
    err = _error(capsys)
    assert "verification.eom_residal_max: unknown key (did you mean 'eom_residual_max'?)" in err
    assert f"{path}:{len(text.splitlines())}:" in err


@pytest.mark.parametrize(
    ("old", "new", "key", "message"),
    [
        ('mode = "family"', 'mode = "famly"', "run.mode", "did you mean 'family'?"),
        (
            'parameter = "control.k_guess"',
            'parameter = "control.k_gues"',
            "family.parameter",
            "did you mean 'control.k_guess'?",
        ),
        (
            'parameter = "control.k_guess"',
            'parameter = "contrl.k_guess"',
            "family.parameter",
            "did you mean 'control'?",
        ),
        ("values = [0.5, 2.0]", "values = [0.5, 5.0]", "family.values[1]", "outside the bounds"),
        ("values = [0.5, 2.0]", "values = []", "family.values", "must not be empty"),
        ('label = "k"', 'label = "k"\nstart = 0.5', "family.start", "not both"),
        (
            "find_existence_limit = true",
            "find_existence = true",
            "run.find_existence",
            "did you mean",
        ),
    ],
)
def test_bad_run_and_family_tables(tmp_path: Path, capsys, old, new, key, message) -> None:
    text = SMALL_FAMILY.replace(old, new)
    assert text != SMALL_FAMILY
    path = _write(tmp_path, text)
    assert main(["validate", str(path)]) == 2
    err = _error(capsys)
    assert f" {key}:" in err and message in err
    assert re.match(rf"error: {re.escape(str(path))}:\d+: ", err), err


def test_family_table_without_family_mode(tmp_path: Path, capsys) -> None:
    path = _write(tmp_path, SMALL_FAMILY.replace('mode = "family"', 'mode = "evaluate"'))
    assert main(["validate", str(path)]) == 2
    assert "run.mode" in _error(capsys)


def test_exact_file_errors_go_through_the_exact_validator(tmp_path: Path, capsys) -> None:
    text = (ROOT / "problems" / "exact_solar_probe.toml").read_text()
    text = text.replace("beta = 0.15", "beta = 1.5", 1)
    path = _write(tmp_path, text)
    assert main(["validate", str(path)]) == 2
    assert "exact.beta" in _error(capsys)


def test_run_with_bad_input_writes_nothing(tmp_path: Path, capsys) -> None:
    path = _write(tmp_path, SMALL_FAMILY.replace("beta = 0.15", "beta = -1"))
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out)]) == 2
    assert "sail.beta" in _error(capsys)
    assert not out.exists()
    assert [p.name for p in tmp_path.iterdir()] == ["p.toml"]


# --- line numbers ------------------------------------------------------------------------------


def test_key_line_numbers_tables_arrays_and_comments() -> None:
    text = "\n".join(
        [
            "[a]",  # 1
            'x = "[not an array" # ] [',  # 2
            "y = [1,",  # 3
            "  2]",  # 4
            "z = 3",  # 5
            "[[a.start]]",  # 6
            "k = 1",  # 7
            "[[a.start]]",  # 8
            "k = 2",  # 9
            "[b.c]",  # 10
            "'q' = 1",  # 11
        ]
    )
    lines = key_line_numbers(text)
    assert lines["a"] == 1 and lines["a.x"] == 2 and lines["a.y"] == 3 and lines["a.z"] == 5
    assert lines["a.start[0].k"] == 7 and lines["a.start[1].k"] == 9
    assert lines["b.c.q"] == 11
    assert line_of_key(text, "a.start[1].k") == 9
    assert line_of_key(text, "a.missing") == 1  # the enclosing table
    assert line_of_key(text, "--stages") is None


# --- run: report files --------------------------------------------------------------------------


@pytest.fixture(scope="module")
def small_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[int, Path]:
    base = tmp_path_factory.mktemp("small")
    path = base / "small.toml"
    path.write_text(SMALL_FAMILY)
    out = base / "out"
    rc = main(["run", str(path), "--quick", "--out", str(out)])
    return rc, out


def test_report_links_and_images_exist(small_run: tuple[int, Path]) -> None:
    rc, out = small_run
    # 3 = converged, does not fly (sail_nlp.app.verdict): the semi-analytic trajectories fail
    # the Eq 1 check (docs/verification.md)
    assert rc == 3
    md = (out / "report.md").read_text()
    links = re.findall(r"\]\(([^)]+)\)", md)
    assert any(link.endswith(".png") for link in links)
    for link in links:
        assert (out / link).is_file(), link
    page = (out / "report.html").read_text()
    images = re.findall(r'<img [^>]*src="([^"]+)"', page)
    assert len(images) == md.count("![")
    for src in images:
        assert src.startswith("data:image/png;base64,")
        assert base64.b64decode(src.split(",", 1)[1])[:8] == b"\x89PNG\r\n\x1a\n"
    for href in re.findall(r'<a href="([^"]+)"', page):
        assert (out / href).is_file(), href
    # the verdict and the results table come before the figures
    assert page.index("verification against Eq 1") < page.index("<table") < page.index("<img")


def test_family_members_and_existence_limit(small_run: tuple[int, Path]) -> None:
    rc, out = small_run
    family = json.loads((out / "family.json").read_text())
    assert [m["value"] for m in family["members"]] == [0.5, 2.0]
    k05, k2 = family["members"]
    assert k05["theta_exists_deg"] == pytest.approx(120.0) and k05["theta_drawn_deg"] == 120.0
    assert 83.5 < k2["theta_exists_deg"] < 84.5  # theta_dot^2 -> 0 (Eq 9)
    assert k2["theta_drawn_deg"] == pytest.approx(k2["theta_exists_deg"] - 0.5)
    sol = json.loads((out / k2["folder"] / "solution.json").read_text())
    assert sol["trajectory"]["theta_end"] == pytest.approx(np.radians(k2["theta_drawn_deg"]))
    assert rc == (0 if family["verification_passed"] else 3)


def test_trajectory_csv_long_format(small_run: tuple[int, Path]) -> None:
    _, out = small_run
    family = json.loads((out / "family.json").read_text())
    folder = out / family["members"][0]["folder"]
    lines = (folder / "trajectory.csv").read_text().splitlines()
    assert lines[0].split(",") == CSV_HEADER
    sol = json.loads((folder / "solution.json").read_text())
    assert len(lines) - 1 == len(sol["trajectory"]["time"])
    row = np.array(lines[-1].split(","), dtype=float)
    r, theta = row[4], np.radians(row[2])
    assert r == pytest.approx(np.linalg.norm(row[5:8]), rel=1e-10)
    assert row[7] == pytest.approx(r * np.cos(theta), rel=1e-9)


def test_solve_mode_writes_ipopt_log_and_verification(tmp_path: Path) -> None:
    out = tmp_path / "probe"
    rc = main(["run", str(PROBE), "--quick", "--stages", "2", "--out", str(out)])
    # 3 = converged, does not fly (sail_nlp.app.verdict): the semi-analytic trajectories fail
    # the Eq 1 check (docs/verification.md)
    assert rc == 3
    names = {p.name for p in out.iterdir()}
    expected = {"solution.json", "verification.json", "verification.md", "ipopt.log"}
    assert expected | {"trajectory.csv", "report.md", "report.html", "figures"} <= names
    assert "Ipopt" in (out / "ipopt.log").read_text()
    sol = json.loads((out / "solution.json").read_text())
    assert sol["success"] and len(sol["stages"]) == 2
    assert rc == (0 if sol["verification"]["passed"] else 3)
    for fig in ("trajectories_3d.png", "coordinates.png", "velocity_profiles.png"):
        assert (out / "figures" / fig).stat().st_size > 10_000


def test_rerun_leaves_no_stale_files(tmp_path: Path) -> None:
    # two family members, then one: the re-run replaces the whole directory sail_nlp wrote
    one = _write(
        tmp_path, SMALL_FAMILY.replace("values = [0.5, 2.0]", "values = [0.5]"), "one.toml"
    )
    fresh, out = tmp_path / "fresh", tmp_path / "out"
    main(["run", str(one), "--quick", "--out", str(fresh)])
    main(["run", str(_write(tmp_path, SMALL_FAMILY)), "--quick", "--out", str(out)])
    two = {p.relative_to(out) for p in out.rglob("*")}
    main(["run", str(one), "--quick", "--out", str(out)])
    after = {p.relative_to(out) for p in out.rglob("*")}
    assert after == {p.relative_to(fresh) for p in fresh.rglob("*")} and after < two
    assert not any(p.name.startswith(".") for p in tmp_path.iterdir())
    # a file the user added is not sail_nlp's to delete: the re-run is refused (issue 11)
    (out / "notes.txt").write_text("mine")
    assert main(["run", str(one), "--quick", "--out", str(out)]) == 2
    assert (out / "notes.txt").read_text() == "mine"


# --- helpers --------------------------------------------------------------------------------------


def test_spherical_velocity_components() -> None:
    # at theta = 90 deg, phi = 90 deg: r_hat = +y, theta_hat = -z, phi_hat = -x
    pos = np.array([[0.0, 2.0, 0.0]])
    vel = np.array([[-3.0, 1.0, -2.0]])
    r_dot, r_theta_dot, r_phi_dot_sin = plots.spherical_velocity(pos, vel)
    assert r_dot[0] == pytest.approx(1.0)
    assert r_theta_dot[0] == pytest.approx(2.0)
    assert r_phi_dot_sin[0] == pytest.approx(3.0)


def test_legend_label() -> None:
    assert legend_label("delta_0 [deg]", 15.0) == "delta_0 = 15 deg"
    assert legend_label("k", 2.0) == "k = 2"


def test_progress_line_only_on_a_terminal(capsys) -> None:
    quiet = ProgressLine("family", enabled=False)
    quiet(1, 3, 12.5)
    quiet.close()
    assert capsys.readouterr().err == ""
    shown = ProgressLine("family", enabled=True)
    shown(2, 3, 12.5)
    shown.close()
    err = capsys.readouterr().err
    assert "family: 2/3" in err and "best 12.5000 d" in err and err.endswith("\n")
