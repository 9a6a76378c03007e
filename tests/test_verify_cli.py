"""`sail-nlp verify`: exit codes, reports, bad trajectory files (issue 3, items 4 and Bad input)."""

from __future__ import annotations

import copy
import json
import re
from pathlib import Path

import pytest

from sail_nlp.app.cli import main
from sail_nlp.inputs.json_lines import key_line_numbers, line_of_key, parent_key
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


def test_semi_analytic_solution_fails_and_exits_3(tmp_path: Path) -> None:
    run = tmp_path / "run"
    main(["solve", str(PROBE_FILE), "--out", str(run), "--no-verify"])
    # 3: does not fly (Eq 1 not satisfied), the exit code of sail_nlp.app.verdict
    assert main(["verify", str(run / "solution.json"), "--out", str(tmp_path / "v")]) == 3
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


# ---------------------------------------------------------------- line numbers of JSON keys

# the string holds JSON's own delimiters, which must not count; NaN and -Infinity as Python's
# json module writes them
JSON_TEXT = """{
  "a": 1,
  "b": {"c": [10,
              20],
        "d": [{"e": 1}, {"e": 2,
                         "f": 3}]},
  "g": "x, \\"y\\": {[",
  "h": [NaN, -Infinity, 1.5e-3, true, null]
}
"""
# counted by hand from JSON_TEXT: a member's line is its key's, an element's its first character's
JSON_LINES = {
    "a": 2,
    "b": 3,
    "b.c": 3,
    "b.c[0]": 3,
    "b.c[1]": 4,
    "b.d": 5,
    "b.d[0]": 5,
    "b.d[0].e": 5,
    "b.d[1]": 5,
    "b.d[1].e": 5,
    "b.d[1].f": 6,
    "g": 7,
    "h": 8,
    **{f"h[{i}]": 8 for i in range(5)},
}


def test_json_key_line_numbers() -> None:
    assert json.loads(JSON_TEXT)["g"] == 'x, "y": {['
    assert key_line_numbers(JSON_TEXT) == JSON_LINES


def test_json_line_of_a_missing_key_is_that_of_its_nearest_parent() -> None:
    assert line_of_key(JSON_TEXT, "b.d[1].f") == 6
    assert line_of_key(JSON_TEXT, "b.d[1].zz") == 5
    assert line_of_key(JSON_TEXT, "b.c[7]") == 3
    assert line_of_key(JSON_TEXT, "zz") is None
    assert line_of_key(JSON_TEXT, "") is None
    assert [parent_key(k) for k in ("a.b[2]", "a.b", "a")] == ["a.b", "a", ""]


def _count(node) -> int:
    """Members and elements of a parsed JSON value, at every depth."""
    items = node.values() if isinstance(node, dict) else node if isinstance(node, list) else ()
    return sum(1 + _count(v) for v in items)


def test_json_key_lines_cover_a_trajectory_file() -> None:
    data = {
        "trajectory": sun_facing_kepler_trajectory(
            n_samples=12, theta_perihelion_deg=40.0, t_end=100.0
        )
    }
    text = json.dumps(data, indent=1)
    lines = key_line_numbers(text)
    assert len(lines) == _count(data)
    rows = text.splitlines()
    for path, line in lines.items():
        leaf = re.sub(r"\[\d+\]$", "", path).rsplit(".", 1)[-1]
        if not path.endswith("]"):
            assert rows[line - 1].lstrip().startswith(f'"{leaf}":'), path


# ---------------------------------------------------------------- unknown and misspelt keys

#: the one-line error of every command that reads a file (sail_nlp.inputs.locate.error_line)
ERROR_LINE = re.compile(
    r"^error: (.+):(\d+): ([\w.\[\]]+): unknown key( \(did you mean '\w+'\?\))?$"
)


def _line_of(text: str, token: str) -> int:
    hits = [i for i, row in enumerate(text.splitlines(), start=1) if token in row]
    assert len(hits) == 1, token
    return hits[0]


def _meridian() -> dict:
    return sun_facing_kepler_trajectory(n_samples=50, theta_perihelion_deg=40.0, t_end=100.0)


@pytest.mark.parametrize("wrapped", [False, True])
@pytest.mark.parametrize(
    ("key", "hint"),
    [
        ("sail_normals", "sail_normal"),
        ("control_law.stages[0].clock_angle", "clock_angle_deg"),
        ("colour", None),
    ],
)
def test_unknown_trajectory_key_is_one_line_with_its_line_number(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], wrapped: bool, key: str, hint: str | None
) -> None:
    data = _meridian()
    leaf = key.rsplit(".", 1)[-1]
    obj = data["control_law"]["stages"][0] if key.startswith("control_law") else data
    obj[leaf] = obj.pop(hint) if hint else "red"
    path = tmp_path / "t.json"
    path.write_text(json.dumps({"status": "ok", "trajectory": data} if wrapped else data, indent=1))
    out = tmp_path / "out"
    assert main(["verify", str(path), "--out", str(out)]) == 2
    line = _line_of(path.read_text(), f'"{leaf}":')
    suggestion = f" (did you mean {hint!r}?)" if hint else ""
    prefix = "trajectory." if wrapped else ""
    err = capsys.readouterr().err
    assert err == f"error: {path}:{line}: {prefix}{key}: unknown key{suggestion}\n"
    assert ERROR_LINE.match(err.strip())
    assert not out.exists()


def test_a_typo_reads_the_same_in_verify_as_in_validate(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    toml = tmp_path / "p.toml"
    toml.write_text(PROBE_FILE.read_text().replace("\nbeta = ", "\nbetta = ", 1))
    assert main(["validate", str(toml)]) == 2
    from_toml = ERROR_LINE.match(capsys.readouterr().err.strip())
    data = _meridian()
    data["betta"] = data.pop("beta")
    path = tmp_path / "t.json"
    path.write_text(json.dumps(data, indent=1))
    assert main(["verify", str(path), "--out", str(tmp_path / "out")]) == 2
    from_json = ERROR_LINE.match(capsys.readouterr().err.strip())
    assert from_toml and from_json
    assert from_toml.group(3) == "sail.betta" and from_json.group(3) == "betta"
    assert from_toml.group(4) == from_json.group(4) == " (did you mean 'beta'?)"


def test_threshold_typo_in_a_solution_json_points_at_its_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    doc = {
        "problem": {"as_loaded": {"verification": {"eom_residual_maxx": 1e-6}}},
        "trajectory": _meridian(),
    }
    path = tmp_path / "solution.json"
    path.write_text(json.dumps(doc, indent=1))
    assert main(["verify", str(path), "--out", str(tmp_path / "out")]) == 2
    line = _line_of(path.read_text(), '"eom_residual_maxx":')
    assert capsys.readouterr().err == (
        f"error: {path}:{line}: verification.eom_residual_maxx: unknown key "
        "(did you mean 'eom_residual_max'?)\n"
    )
    assert not (tmp_path / "out").exists()


def test_threshold_typo_in_the_problem_file_reads_as_in_validate(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    toml = tmp_path / "p.toml"
    text = PROBE_FILE.read_text().replace(
        "[verification]\n", "[verification]\neom_residual_maxx = 1e-6\n"
    )
    toml.write_text(text)
    assert main(["validate", str(toml)]) == 2
    from_validate = capsys.readouterr().err
    out = tmp_path / "out"
    assert main(["verify", str(EXAMPLE), "--problem", str(toml), "--out", str(out)]) == 2
    from_verify = capsys.readouterr().err
    line = _line_of(text, "eom_residual_maxx")
    assert from_verify == from_validate
    assert from_verify.startswith(f"error: {toml}:{line}: verification.eom_residual_maxx: ")
    assert not out.exists()
