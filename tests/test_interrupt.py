"""Ctrl-C during a multi-start solve stops it (issue 11, "Interrupts").

CasADi catches a KeyboardInterrupt raised inside IPOPT's callbacks and returns normally with
``NonIpopt_Exception_Thrown``, so the multi-start recorded the interrupted start as a failure
and went on to ``Solve_Succeeded`` and exit 0. :func:`sail_nlp.surface.solve.solve` must raise
KeyboardInterrupt instead, promptly, without recording the interrupted start.
"""

from __future__ import annotations

import copy
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import pytest

from sail_nlp.surface.spec import Problem, parse_problem
from sail_nlp.surface.transcription import FlightTimeTranscription
from tests.conftest import PROBE_FILE, ROOT

#: Issue 11's case: 6 stages, 40 random starts (each start is ~0.1 s of IPOPT here).
STAGES, RANDOM_STARTS = 6, 40

#: Seconds from SIGINT to KeyboardInterrupt out of solve(): IPOPT stops at the end of the
#: iteration it is in (milliseconds here); the bound leaves room for a loaded machine.
IN_PROCESS_BOUND_S = 1.0

#: Seconds from SIGINT to the end of the `sail-nlp solve` process (the brief of issue 11's fix:
#: "ends within ~2 s of SIGINT"; before the fix it ran on for 5-7 s and exited 0).
PROCESS_BOUND_S = 2.0

#: CasADi's stderr line when it swallows a KeyboardInterrupt inside IPOPT.
CASADI_WARNING = "KeyboardInterruptException"


def _many_starts(probe_raw: dict[str, Any]) -> Problem:
    raw = copy.deepcopy(probe_raw)
    raw["optimization"]["random_starts"] = RANDOM_STARTS
    return parse_problem(raw, str(PROBE_FILE)).with_stages(STAGES)


class _Announcing:
    """An IPOPT solver that reports when its ``call``-th call is running (then delegates)."""

    def __init__(self, solver: Any, call: int, started: threading.Event) -> None:
        self.solver, self.call, self.started = solver, call, started
        self.calls = 0
        self.running = False

    def __call__(self, **kwargs: Any) -> Any:
        self.calls += 1
        if self.calls == self.call:
            self.started.set()
        self.running = True
        try:
            return self.solver(**kwargs)
        finally:
            self.running = False

    def __getattr__(self, name: str) -> Any:
        return getattr(self.solver, name)


def test_ctrl_c_inside_ipopt_raises_keyboard_interrupt(
    probe_raw: dict[str, Any],
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    from sail_nlp.surface.solve import solve

    problem = _many_starts(probe_raw)
    interrupted_start = 3  # 1-based: two starts finish, the third is interrupted inside IPOPT
    started = threading.Event()
    wrappers: list[_Announcing] = []
    build = FlightTimeTranscription.solver

    def announcing_solver(self: FlightTimeTranscription, options: Any) -> _Announcing:
        wrappers.append(_Announcing(build(self, options), interrupted_start, started))
        return wrappers[-1]

    monkeypatch.setattr(FlightTimeTranscription, "solver", announcing_solver)
    sent: dict[str, Any] = {}

    def interrupt_inside_ipopt() -> None:
        if started.wait(60.0):
            time.sleep(0.01)  # well inside the start's ~0.1 s of IPOPT
            sent["running"] = wrappers[-1].running
            sent["t"] = time.perf_counter()
            os.kill(os.getpid(), signal.SIGINT)

    recorded: list[int] = []
    handler_before = signal.getsignal(signal.SIGINT)
    thread = threading.Thread(target=interrupt_inside_ipopt, daemon=True)
    thread.start()
    with pytest.raises(KeyboardInterrupt):
        solve(problem, progress=lambda done, total, best: recorded.append(done))
    raised = time.perf_counter()
    thread.join(5.0)

    assert sent.get("running"), "the SIGINT was not sent while IPOPT ran (test premise)"
    assert raised - sent["t"] < IN_PROCESS_BOUND_S
    # the starts before it are recorded, the interrupted one is not (no outcome for it)
    assert recorded == list(range(1, interrupted_start))
    assert signal.getsignal(signal.SIGINT) is handler_before
    assert CASADI_WARNING not in capsys.readouterr().err


def _problem_file(tmp_path: Path, ipopt_log: Path) -> Path:
    text = (ROOT / "problems" / "solar_probe.toml").read_text()
    text = text.replace("random_starts = 3 ", f"random_starts = {RANDOM_STARTS} ")
    assert f"random_starts = {RANDOM_STARTS}" in text
    # IPOPT's log file shows when the multi-start is running
    text += f'\n[solver.ipopt]\noutput_file = "{ipopt_log}"\nfile_print_level = 3\n'
    path = tmp_path / "many_starts.toml"
    path.write_text(text)
    return path


def test_ctrl_c_ends_sail_nlp_solve_without_a_result(tmp_path: Path) -> None:
    log, out = tmp_path / "ipopt.log", tmp_path / "out"
    problem = _problem_file(tmp_path, log)
    cmd = [sys.executable, "-m", "sail_nlp", "solve", str(problem), "--stages", str(STAGES)]
    proc = subprocess.Popen(
        [*cmd, "--out", str(out), "--no-verify"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=tmp_path,
    )
    try:
        deadline = time.monotonic() + 120.0
        while not (log.exists() and log.stat().st_size > 0) and time.monotonic() < deadline:
            assert proc.poll() is None, proc.communicate()
            time.sleep(0.05)
        time.sleep(1.0)  # a few starts in: "2-4 s in" of issue 11
        assert proc.poll() is None, "the solve ended before the interrupt (test premise)"
        sent = time.monotonic()
        proc.send_signal(signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=60.0)
        ended = time.monotonic()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()

    assert proc.returncode != 0, stdout
    assert ended - sent < PROCESS_BOUND_S
    assert not out.exists()
    assert "Solve_Succeeded" not in stdout
    assert CASADI_WARNING not in stderr


def test_ctrl_c_ends_sail_nlp_ocp_without_a_result(tmp_path: Path) -> None:
    """The exact-dynamics solver has the same guard: before it, an interrupted `sail-nlp ocp`
    of the probe wrote a failed solution.json (NonIpopt_Exception_Thrown) and exited 1."""
    out = tmp_path / "out"
    problem = ROOT / "problems" / "exact_solar_probe.toml"
    proc = subprocess.Popen(
        [sys.executable, "-m", "sail_nlp", "ocp", str(problem), "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=tmp_path,
    )
    try:
        deadline = time.monotonic() + 120.0
        while not _loaded(proc.pid, "libcasadi_nlpsol_ipopt") and time.monotonic() < deadline:
            assert proc.poll() is None, proc.communicate()
            time.sleep(0.05)
        time.sleep(1.5)  # inside the first IPOPT solves (the probe takes ~10 s)
        assert proc.poll() is None, "the solve ended before the interrupt (test premise)"
        sent = time.monotonic()
        proc.send_signal(signal.SIGINT)
        _, stderr = proc.communicate(timeout=60.0)
        ended = time.monotonic()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()

    assert proc.returncode == 130, (proc.returncode, stderr)
    assert stderr.strip() == "interrupted"
    assert ended - sent < PROCESS_BOUND_S
    assert not out.exists()
    assert [p.name for p in tmp_path.iterdir()] == []  # no staged leftovers


def _loaded(pid: int, library: str) -> bool:
    """Whether process ``pid`` has mapped a shared library whose name contains ``library``."""
    try:
        return library in Path(f"/proc/{pid}/maps").read_text()
    except OSError:
        return False
