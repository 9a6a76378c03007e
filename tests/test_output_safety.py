"""Output directories never cost a user's file (issue 11, "Data loss").

A run replaces its ``--out`` as a whole; before this it deleted the input file when ``--out`` held
it, deleted a user's own directory, turned a file into a directory (leaving ``.NAME.old-*``), and
crashed on ``--out .`` (leaving ``..tmp-*``). Now ``--out`` is replaced only if sail_nlp wrote it
(the marker lists its files, unchanged); anything else is refused up front with one line, exit 2,
and every byte under the test's directory is as it was, with no hidden leftovers.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest

from sail_nlp.app import io
from sail_nlp.app.cli import main
from sail_nlp.inputs.errors import InputError
from tests.conftest import PROBE_FILE, ROOT

KELLEY_FILE = ROOT / "problems" / "exact_kelley_earth_mars.toml"
SWEEP_FILE = ROOT / "problems" / "sweep_beta_stages.toml"
TRAJECTORY_FILE = ROOT / "docs" / "examples" / "trajectory_example.json"
MARKER = ".sail_nlp-output"


def snapshot(root: Path) -> dict[str, str]:
    """Every entry under ``root`` (hidden ones too): files by SHA-256, links by target."""
    out = {}
    for path in sorted(root.rglob("*")):
        rel = path.relative_to(root).as_posix()
        if path.is_symlink():
            out[rel] = "link:" + os.readlink(path)
        elif path.is_dir():
            out[rel] = "dir"
        else:
            out[rel] = hashlib.sha256(path.read_bytes()).hexdigest()
    return out


def write_results(out: Path, files: dict[str, str]) -> None:
    """A result directory as a run writes it (through the staged replacement)."""
    with io.staged_directory(out) as tmp:
        for name, text in files.items():
            io.write_text(tmp / name, text)


# --- the situations of the issue: (tmp_path, input file) -> (the --out argument, cwd or None) ---


def _input_dir(tmp: Path, inp: Path) -> tuple[str, Path | None]:
    (tmp / "proj").mkdir()
    shutil.move(inp, tmp / "proj" / inp.name)
    return str(tmp / "proj"), None


def _ancestor_of_input(tmp: Path, inp: Path) -> tuple[str, Path | None]:
    (tmp / "top" / "proj").mkdir(parents=True)
    shutil.move(inp, tmp / "top" / "proj" / inp.name)
    return str(tmp / "top"), None


def _user_dir(tmp: Path, inp: Path) -> tuple[str, Path | None]:
    (tmp / "mydata" / "sub").mkdir(parents=True)
    (tmp / "mydata" / "notes.txt").write_text("my notes\n")
    (tmp / "mydata" / "sub" / "data.bin").write_bytes(bytes(range(256)))
    return str(tmp / "mydata"), None


def _file(tmp: Path, inp: Path) -> tuple[str, Path | None]:
    (tmp / "precious.txt").write_text("precious\n")
    return str(tmp / "precious.txt"), None


def _under_file(tmp: Path, inp: Path) -> tuple[str, Path | None]:
    (tmp / "precious.txt").write_text("precious\n")
    return str(tmp / "precious.txt" / "sub"), None


def _cwd(tmp: Path, inp: Path) -> tuple[str, Path | None]:
    (tmp / "here").mkdir()
    (tmp / "here" / "notes.txt").write_text("my notes\n")
    return ".", tmp / "here"


def _proc(tmp: Path, inp: Path) -> tuple[str, Path | None]:
    return "/proc/sail_nlp_test_out", None


def _results_plus_user_file(tmp: Path, inp: Path) -> tuple[str, Path | None]:
    write_results(tmp / "old", {"solution.json": "{}\n"})
    (tmp / "old" / "notes.txt").write_text("added by the user\n")
    return str(tmp / "old"), None


CASES: dict[str, Callable[[Path, Path], tuple[str, Path | None]]] = {
    "input_dir": _input_dir,
    "ancestor_of_input": _ancestor_of_input,
    "user_dir": _user_dir,
    "file": _file,
    "under_file": _under_file,
    "cwd": _cwd,
    "proc": _proc,
    "results_plus_user_file": _results_plus_user_file,
}


def _refused_by_cli(
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
    case: str,
    source: Path,
    argv: Callable[[str, str], list[str]],
) -> str:
    """Set up ``case``, run the command, check exit 2, one line, nothing changed; the line."""
    inp = tmp_path / "inputs" / source.name
    inp.parent.mkdir()
    shutil.copy(source, inp)
    out, cwd = CASES[case](tmp_path, inp)
    inp = next(tmp_path.rglob(source.name))  # moved by some cases
    if cwd is not None:
        monkeypatch.chdir(cwd)
    before = snapshot(tmp_path)
    capsys.readouterr()
    assert main(argv(str(inp), out)) == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and err.startswith(f"error: {out}: --out: "), err
    assert snapshot(tmp_path) == before  # byte-identical, nothing new, nothing hidden left
    assert not os.path.lexists("/proc/sail_nlp_test_out")
    return err


def _must_not_run(what: str) -> Callable[..., None]:
    def run(*args: object, **kwargs: object) -> None:
        raise AssertionError(f"{what} ran although --out must be refused first")

    return run


# --- the commands that replace --out through io.staged_directory today: solve, run, ocp ----------


@pytest.mark.parametrize("case", CASES)
def test_solve_refuses_and_keeps_every_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], case: str
) -> None:
    # cmd_solve enters the staged directory after its solve (until check_output_dir is wired in
    # up front), so this one really solves: the probe without verification, about 0.5 s
    _refused_by_cli(
        tmp_path,
        monkeypatch,
        capsys,
        case,
        PROBE_FILE,
        lambda inp, out: ["solve", inp, "--out", out, "--no-verify"],
    )


@pytest.mark.parametrize("case", CASES)
def test_run_refuses_before_running_and_keeps_every_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], case: str
) -> None:
    monkeypatch.setattr("sail_nlp.app.run.execute", _must_not_run("run's execute"))
    _refused_by_cli(
        tmp_path,
        monkeypatch,
        capsys,
        case,
        PROBE_FILE,
        lambda inp, out: ["run", inp, "--quick", "--out", out],
    )


@pytest.mark.parametrize("case", CASES)
def test_ocp_refuses_before_solving_and_keeps_every_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], case: str
) -> None:
    monkeypatch.setattr("sail_nlp.exact.solve_exact", _must_not_run("solve_exact"))
    _refused_by_cli(
        tmp_path,
        monkeypatch,
        capsys,
        case,
        KELLEY_FILE,
        lambda inp, out: ["ocp", inp, "--out", out, "--no-verify"],
    )


def test_solve_reruns_into_its_own_directory(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "runs" / "probe"
    argv = ["solve", str(PROBE_FILE), "--out", str(out), "--no-verify"]
    assert main(argv) == 0
    marker = json.loads((out / MARKER).read_text())
    assert marker["tool"] == "sail_nlp" and marker["command"] and marker["time"]
    assert marker["files"] == {
        "solution.json": hashlib.sha256((out / "solution.json").read_bytes()).hexdigest()
    }
    assert main(argv) == 0  # a directory sail_nlp wrote, unchanged: replaced
    assert sorted(p.name for p in (tmp_path / "runs").iterdir()) == ["probe"]
    assert sorted(p.name for p in out.iterdir()) == [MARKER, "solution.json"]
    (out / "solution.json").write_text("{}\n")  # edited by the user: no longer replaceable
    capsys.readouterr()
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "solution.json, changed since sail_nlp wrote it" in err
    assert (out / "solution.json").read_text() == "{}\n"


# --- solve up front, verify and sweep ---------------------------------------------------------


def test_solve_refuses_before_solving_and_names_the_input(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setattr("sail_nlp.surface.solve.solve", _must_not_run("solve"))
    err = _refused_by_cli(
        tmp_path,
        monkeypatch,
        capsys,
        "input_dir",
        PROBE_FILE,
        lambda inp, out: ["solve", inp, "--out", out],
    )
    assert "contains the input file" in err


@pytest.mark.parametrize("case", CASES)
def test_verify_refuses_before_verifying_and_keeps_every_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], case: str
) -> None:
    monkeypatch.setattr("sail_nlp.verify.verify_trajectory", _must_not_run("verify_trajectory"))
    _refused_by_cli(
        tmp_path,
        monkeypatch,
        capsys,
        case,
        TRAJECTORY_FILE,
        lambda inp, out: ["verify", inp, "--out", out],
    )


@pytest.mark.parametrize("case", CASES)
def test_sweep_refuses_before_sweeping_and_keeps_every_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], case: str
) -> None:
    monkeypatch.setattr("sail_nlp.app.sweep.command.run_sweep", _must_not_run("run_sweep"))
    _refused_by_cli(
        tmp_path,
        monkeypatch,
        capsys,
        case,
        SWEEP_FILE,
        lambda inp, out: ["sweep", inp, "--out", out],
    )


def test_sweep_into_a_directory_in_use_is_refused(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    # two sweeps into one --out wrote 72 rows for 36 points (issue 11): the second must stop
    monkeypatch.setattr("sail_nlp.app.sweep.command.run_sweep", _must_not_run("run_sweep"))
    out = tmp_path / "sweep"
    proc = _holder(out)
    try:
        before = snapshot(tmp_path)
        capsys.readouterr()
        assert main(["sweep", str(SWEEP_FILE), "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert len(err.splitlines()) == 1
        assert f"in use by another sail-nlp run (pid {proc.pid} since " in err
        assert snapshot(tmp_path) == before
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()


def test_verify_beside_a_users_file_keeps_their_files(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # without --out verify writes beside FILE: there it may add its files, never overwrite others
    (tmp_path / "mine").mkdir()
    shutil.copy(TRAJECTORY_FILE, tmp_path / "mine" / "traj.json")
    (tmp_path / "mine" / "verification.md").write_text("my own notes\n")
    before = snapshot(tmp_path)
    assert main(["verify", str(tmp_path / "mine" / "traj.json")]) == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and "verification.md, which sail_nlp did not write" in err
    assert snapshot(tmp_path) == before


# --- io.check_output_dir -----------------------------------------------------------------------


@pytest.mark.parametrize(
    ("case", "reason"),
    [
        ("input_dir", "contains the input file"),
        ("ancestor_of_input", "contains the input file"),
        ("user_dir", f"is a directory sail_nlp did not write (no {MARKER})"),
        ("file", "is an existing file, not a directory"),
        ("under_file", "precious.txt, an existing file"),
        ("cwd", "is the current directory"),
        ("proc", "is under /proc, a kernel file system"),
        ("results_plus_user_file", "holds notes.txt, which sail_nlp did not write"),
    ],
)
def test_check_output_dir_refuses(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, case: str, reason: str
) -> None:
    inp = tmp_path / "p.toml"
    inp.write_text("[mission]\n")
    out, cwd = CASES[case](tmp_path, inp)
    inp = next(tmp_path.rglob("p.toml"))
    if cwd is not None:
        monkeypatch.chdir(cwd)
    before = snapshot(tmp_path)
    with pytest.raises(InputError) as info:
        io.check_output_dir(out, inputs=[inp, None])
    assert info.value.source == out and info.value.key == "--out"
    assert reason in info.value.message and "\n" not in str(info.value)
    assert snapshot(tmp_path) == before


def test_check_output_dir_refuses_links_parents_and_the_input_itself(tmp_path: Path) -> None:
    inp = tmp_path / "p.toml"
    inp.write_text("[mission]\n")
    (tmp_path / "real").mkdir()
    (tmp_path / "link").symlink_to(tmp_path / "real")
    for out, reason in [
        (tmp_path / "link", "is a symbolic link"),
        (tmp_path / "p.toml", "is the input file"),
        (tmp_path / "real" / "..", "does not end in a directory name"),
        (Path("/"), "contains the current directory"),
    ]:
        with pytest.raises(InputError, match=reason):
            io.check_output_dir(out, inputs=[inp])
    # an input reached through a link into --out counts as inside it
    (tmp_path / "real" / "q.toml").write_text("[mission]\n")
    (tmp_path / "q.toml").symlink_to(tmp_path / "real" / "q.toml")
    with pytest.raises(InputError, match="contains the input file"):
        io.check_output_dir(tmp_path / "real", inputs=[tmp_path / "q.toml"])


def test_check_output_dir_accepts_new_empty_and_own(tmp_path: Path) -> None:
    (tmp_path / "empty").mkdir()
    write_results(tmp_path / "own", {"a.json": "{}\n", "figures/b.png": "png"})
    before = snapshot(tmp_path)
    for out in ("new/deeper/still", "empty", "own"):
        io.check_output_dir(tmp_path / out, inputs=[PROBE_FILE])
    assert snapshot(tmp_path) == before  # a check writes nothing


# --- io.staged_directory --------------------------------------------------------------------------


def test_staged_directory_refuses_before_the_block(tmp_path: Path) -> None:
    (tmp_path / "mydata").mkdir()
    (tmp_path / "mydata" / "notes.txt").write_text("mine\n")
    before = snapshot(tmp_path)
    entered = []
    with pytest.raises(InputError, match="did not write"):
        with io.staged_directory(tmp_path / "mydata"):
            entered.append(True)
    with pytest.raises(InputError, match="contains the input file"):
        with io.staged_directory(tmp_path / "new" / "out", inputs=[tmp_path / "new/out/p.toml"]):
            entered.append(True)
    assert not entered and snapshot(tmp_path) == before


def test_staged_directory_checks_again_before_replacing(tmp_path: Path) -> None:
    out = tmp_path / "out"
    with pytest.raises(InputError, match="did not write"):
        with io.staged_directory(out) as tmp:
            io.write_text(tmp / "solution.json", "{}\n")
            out.mkdir()  # meanwhile someone puts their file where the results were going
            (out / "notes.txt").write_text("mine\n")
    assert snapshot(tmp_path) == {"out": "dir", "out/notes.txt": snapshot(out)["notes.txt"]}


def test_staged_directory_failure_leaves_nothing(tmp_path: Path) -> None:
    write_results(tmp_path / "own", {"a.json": "{}\n"})
    before = snapshot(tmp_path)
    for out in (tmp_path / "own", tmp_path / "new" / "deeper"):
        with pytest.raises(KeyboardInterrupt):
            with io.staged_directory(out) as tmp:
                io.write_text(tmp / "a.json", "[]\n")
                raise KeyboardInterrupt
        assert snapshot(tmp_path) == before  # the old results, no temp dir, no new parents


def test_staged_directory_replaces_its_own_with_no_leftovers(tmp_path: Path) -> None:
    out = tmp_path / "own"
    write_results(out, {"a.json": "1\n", "figures/b.png": "png", "members/01/c.csv": "x\n"})
    write_results(out, {"a.json": "2\n"})
    assert snapshot(tmp_path).keys() == {"own", f"own/{MARKER}", "own/a.json"}
    assert (out / "a.json").read_text() == "2\n"
    assert json.loads((out / MARKER).read_text())["files"] == {
        "a.json": hashlib.sha256(b"2\n").hexdigest()
    }


# --- io.claim_output_dir (a sweep's directory, written in place) ----------------------------------


def test_sweep_directories_and_result_directories_do_not_mix(tmp_path: Path) -> None:
    sweep = io.claim_output_dir(tmp_path / "sweep", inputs=[PROBE_FILE])
    assert json.loads((sweep / MARKER).read_text())["files"] is None
    (sweep / "results.csv").write_text("point_key\nabc\n")
    io.check_output_dir(sweep, in_place=True)  # --resume may add to it
    assert io.claim_output_dir(sweep) == sweep
    with pytest.raises(InputError, match="holds a sweep"):
        io.check_output_dir(sweep)  # but no solve may replace it
    write_results(tmp_path / "own", {"a.json": "{}\n"})
    with pytest.raises(InputError, match="not a sweep"):
        io.claim_output_dir(tmp_path / "own")
    (tmp_path / "mydata").mkdir()
    (tmp_path / "mydata" / "notes.txt").write_text("mine\n")
    with pytest.raises(InputError, match="did not write"):
        io.claim_output_dir(tmp_path / "mydata")
    assert (sweep / "results.csv").read_text() == "point_key\nabc\n"


# --- io.staged_update (verify beside its file) ------------------------------------------------


def test_staged_update_adds_files_and_overwrites_only_its_own(tmp_path: Path) -> None:
    d = tmp_path / "mine"
    d.mkdir()
    (d / "traj.json").write_text("{}\n")
    names = ["verification.json", "verification.md"]
    for text in ("first\n", "second\n"):
        with io.staged_update(d, names, inputs=[d / "traj.json"]) as tmp:
            for name in names:
                io.write_text(tmp / name, text)
        assert (d / "verification.md").read_text() == text
    assert sorted(p.name for p in d.iterdir()) == [MARKER, "traj.json", *names]
    assert (d / "traj.json").read_text() == "{}\n"
    with pytest.raises(InputError, match=r"holds traj\.json, which sail_nlp did not write"):
        io.check_output_dir(d)  # the marker lists sail_nlp's files only: d is not replaceable
    (d / "verification.md").write_text("edited\n")
    before = snapshot(tmp_path)
    with pytest.raises(InputError, match=r"verification\.md, changed since sail_nlp wrote it"):
        with io.staged_update(d, names):
            pass
    with pytest.raises(InputError, match="would overwrite the input file"):
        with io.staged_update(d, ["traj.json"], inputs=[d / "traj.json"]):
            pass
    with pytest.raises(ValueError, match="not in names"):
        with io.staged_update(d, ["verification.json"]) as tmp:
            io.write_text(tmp / "other.png", "png")
    assert snapshot(tmp_path) == before


def test_staged_update_makes_a_solve_directory_replaceable_again(tmp_path: Path) -> None:
    out = tmp_path / "run"
    write_results(out, {"solution.json": "{}\n"})
    with io.staged_update(out, ["verification_3d.png"], inputs=[out / "solution.json"]) as tmp:
        io.write_text(tmp / "verification_3d.png", "png")
    io.check_output_dir(out)  # every file is listed in the marker: a re-solve may replace it
    write_results(out, {"solution.json": "[]\n"})
    assert sorted(p.name for p in out.iterdir()) == [MARKER, "solution.json"]


# --- io.exclusive_lock --------------------------------------------------------------------------

HOLD = """
import sys, time
from sail_nlp.app import io
with io.exclusive_lock(sys.argv[1]):
    print("locked", flush=True)
    time.sleep(60)
"""


def _holder(directory: Path) -> subprocess.Popen[str]:
    proc = subprocess.Popen(
        [sys.executable, "-c", HOLD, str(directory)], stdout=subprocess.PIPE, text=True
    )
    assert proc.stdout is not None and proc.stdout.readline() == "locked\n"
    return proc


def test_exclusive_lock_refuses_a_second_run_and_frees_on_death(tmp_path: Path) -> None:
    out = tmp_path / "sweep"
    proc = _holder(out)
    try:
        with pytest.raises(InputError, match=rf"in use by another sail-nlp run \(pid {proc.pid} "):
            with io.exclusive_lock(out):
                pass
    finally:
        proc.send_signal(signal.SIGKILL)  # no clean-up: the lock file stays behind
        proc.wait()
    assert (out / ".sail_nlp-lock").exists()
    with io.exclusive_lock(out) as lock:  # the kernel released the dead holder's lock
        info = json.loads(lock.read_text())
        assert info["pid"] == os.getpid()
        with io.exclusive_lock(out):  # re-entrant: run_sweep inside cmd_sweep
            pass
        (out / "results.csv").write_text("point_key\n")
    assert sorted(p.name for p in out.iterdir()) == ["results.csv"]


def test_exclusive_lock_leaves_no_directory_it_did_not_fill(tmp_path: Path) -> None:
    with pytest.raises(RuntimeError):
        with io.exclusive_lock(tmp_path / "a" / "b"):
            raise RuntimeError("the sweep failed before writing")
    assert list(tmp_path.iterdir()) == []
    out = tmp_path / "sweep"
    with io.exclusive_lock(out):
        io.claim_output_dir(out, inputs=[PROBE_FILE])  # its own lock file does not count
    assert sorted(p.name for p in out.iterdir()) == [MARKER]


# --- the commit is not torn by Ctrl-C ----------------------------------------------------------


def test_interrupt_during_the_commit_waits_for_it() -> None:
    from sail_nlp.app.io.outdir import _uninterrupted

    done = []
    with pytest.raises(KeyboardInterrupt):
        with _uninterrupted():
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.05)  # a Python-level signal would have raised by now
            done.append(True)
    assert done
    seen: list[int] = []
    previous = signal.signal(signal.SIGTERM, lambda signum, frame: seen.append(signum))
    try:
        with _uninterrupted():
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(0.05)
            assert not seen
        assert seen == [signal.SIGTERM]  # handed to the handler that was there before
    finally:
        signal.signal(signal.SIGTERM, previous)
