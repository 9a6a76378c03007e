"""A sweep on a real Dask cluster, with one worker killed mid-sweep (issue 11).

Starts a ``dask scheduler`` and two ``dask worker`` processes on 127.0.0.1 (separate OS
processes, each in its own session, talking TCP; one thread per worker as docs/sweeps.md asks),
runs ``sail-nlp sweep FILE --scheduler tcp://127.0.0.1:PORT`` in a subprocess, SIGKILLs one whole
``dask worker`` (its nanny and its worker process: a lost machine) once a few rows are written,
lets the sweep finish on the other worker, and compares the rows with a local run of the same
file (``--workers 1``): the same points, none lost, none duplicated, every result column equal
(floats are written with ``repr``, so equal means bit-identical).

The sweep is a reduced copy of problems/sweep_beta_stages.toml (full resolution; 3 betas x
stages 3-6 = 12 points, 4 structures). ``tests/test_sweep_distributed.py`` (marked slow) runs
the same experiment through :func:`experiment` and asserts on it.

Usage::

    .venv/bin/python scripts/dask_cluster_run.py [--kill-after 3] [--keep DIR] [--process-only]

``--process-only`` kills only the worker process and leaves its nanny, which starts a fresh
worker process (a new address) that joins the rest of the sweep.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import io
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "problems" / "sweep_beta_stages.toml"
BIN = Path(sys.executable).parent
#: Replaces the example's [sweep.grid]: 3 x 4 = 12 points, 4 structures (beta is an NLP
#: parameter). Many stages so that a point lasts long enough to be killed mid-solve.
GRID = '[sweep.grid]\n"sail.beta" = [0.05, 0.15, 0.3]\n"control.stages" = [3, 4, 5, 6]\n'
#: One BLAS/OpenMP thread per process: the parallelism is across points (docs/sweeps.md).
THREADS = {k: "1" for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")}
#: Columns that describe the scheduling (docs/sweeps.md); every other column must match.
SCHEDULING = ("wall_time_s", "worker", "builds")


def tool(name: str) -> str:
    """The console script ``name`` of this interpreter's environment (the .venv's)."""
    path = BIN / name
    found = str(path) if path.exists() else shutil.which(name)
    if found is None:
        raise SystemExit(f"error: {name} not found next to {sys.executable} nor on PATH")
    return found


def reduced_problem(dest: Path) -> Path:
    """Write the example sweep with its grid replaced by :data:`GRID`."""
    text = EXAMPLE.read_text()
    head, sep, _ = text.partition("[sweep.grid]")
    if not sep:
        raise SystemExit(f"error: {EXAMPLE} has no [sweep.grid] table")
    dest.write_text(head + GRID)
    return dest


def point_count(problem: Path) -> int:
    from sail_nlp.app.sweep import validate_sweep
    from sail_nlp.inputs.files import read_toml

    return len(validate_sweep(read_toml(problem), str(problem)).points)


def read_rows(out: Path) -> list[dict[str, str]]:
    """The complete rows of ``out/results.csv`` (not a line being appended right now)."""
    data = (out / "results.csv").read_bytes()
    text = data[: data.rfind(b"\n") + 1].decode()
    return list(csv.DictReader(io.StringIO(text, newline="")))


def complete_rows(csv_path: Path) -> int:
    """Finished rows in a results.csv being appended to (whole lines after the header)."""
    try:
        return max(csv_path.read_bytes().count(b"\n") - 1, 0)
    except FileNotFoundError:
        return 0


def _spawn(cmd: Sequence[str], log: Path, cwd: Path) -> subprocess.Popen[bytes]:
    """Start ``cmd`` in its own session (so its whole process group can be killed)."""
    with log.open("wb") as fh:
        return subprocess.Popen(
            list(cmd),
            cwd=cwd,
            env={**os.environ, **THREADS},
            stdin=subprocess.DEVNULL,
            stdout=fh,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )


def group_members(pgid: int) -> list[int]:
    """Live (not zombie) processes of the process group ``pgid``, from /proc."""
    members = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except (OSError, IndexError):
            continue  # gone meanwhile
        if int(fields[2]) == pgid and fields[0] != "Z":
            members.append(int(stat.parent.name))
    return members


def kill_group(proc: subprocess.Popen[bytes], grace: float = 5.0) -> None:
    """Stop the process group that ``proc`` leads (a session leader): SIGTERM, then SIGKILL
    whatever is left after ``grace`` s; return once no member is alive (or after another
    ``grace`` s)."""
    for sig in (signal.SIGTERM, signal.SIGKILL):
        deadline = time.monotonic() + grace
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            pass
        while time.monotonic() < deadline:
            if proc.poll() is not None and not group_members(proc.pid):
                return
            time.sleep(0.1)


@dataclasses.dataclass
class Cluster:
    """A scheduler and its workers, each a ``dask`` CLI process leading its own session."""

    address: str
    scheduler: subprocess.Popen[bytes]
    workers: list[subprocess.Popen[bytes]]
    logs: Path

    def processes(self) -> list[subprocess.Popen[bytes]]:
        return [*self.workers, self.scheduler]

    def stop(self) -> None:
        for proc in self.processes():
            kill_group(proc)


def _wait_for_scheduler(proc: subprocess.Popen[bytes], info: Path, deadline: float) -> str:
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise RuntimeError(f"dask scheduler exited with {proc.returncode}")
        try:
            address = json.loads(info.read_text())["address"]
        except (OSError, ValueError, KeyError):
            time.sleep(0.2)
            continue
        if not address.startswith("tcp://127.0.0.1:"):
            raise RuntimeError(f"the scheduler listens on {address}, not on 127.0.0.1")
        return address
    raise TimeoutError("dask scheduler did not write its address in time")


def _wait_for_workers(address: str, n: int, deadline: float) -> None:
    from distributed import Client

    with Client(address, timeout="10s") as client:
        client.wait_for_workers(n, timeout=max(deadline - time.monotonic(), 1.0))
        threads = {w["nthreads"] for w in client.scheduler_info()["workers"].values()}
    if threads != {1}:
        raise RuntimeError(f"workers have {threads} threads, expected 1 each")


def start_cluster(workdir: Path, n_workers: int = 2, timeout: float = 120.0) -> Cluster:
    """Start ``dask scheduler`` on 127.0.0.1 at a port the OS picks, and ``n_workers``
    one-thread ``dask worker`` processes; return once all have registered.

    The caller must :meth:`Cluster.stop` it (here too if starting fails).
    """
    deadline = time.monotonic() + timeout
    logs = workdir / "logs"
    logs.mkdir(parents=True, exist_ok=True)
    info = workdir / "scheduler.json"
    dask = tool("dask")
    # --port 0: the OS picks a free port; the scheduler file tells us which
    opts = ["--host", "127.0.0.1", "--port", "0", "--no-dashboard", "--scheduler-file", str(info)]
    scheduler = _spawn([dask, "scheduler", *opts], logs / "scheduler.log", workdir)
    cluster = Cluster("", scheduler, [], logs)
    try:
        cluster.address = _wait_for_scheduler(scheduler, info, deadline)
        for i in range(n_workers):
            opts = ["--host", "127.0.0.1", "--nthreads", "1", "--nworkers", "1"]
            opts += ["--no-dashboard", "--name", f"w{i}", "--death-timeout", "60"]
            opts += ["--local-directory", str(workdir / f"w{i}")]
            cmd = [dask, "worker", cluster.address, *opts]
            cluster.workers.append(_spawn(cmd, logs / f"worker{i}.log", workdir))
        _wait_for_workers(cluster.address, n_workers, deadline)
    except BaseException:
        cluster.stop()
        raise
    return cluster


def run_local(problem: Path, out: Path, timeout: float = 300.0) -> float:
    """``sail-nlp sweep FILE --workers 1 --out OUT``; returns the wall time (s)."""
    cmd = [tool("sail-nlp"), "sweep", str(problem), "--workers", "1", "--out", str(out)]
    t0 = time.monotonic()
    sweep = _spawn(cmd, out.parent / f"{out.name}.log", out.parent)
    try:
        code = sweep.wait(timeout=timeout)
    finally:
        kill_group(sweep)
    if code != 0:
        raise RuntimeError(f"the local sweep exited with {code}: see {out.name}.log")
    return time.monotonic() - t0


@dataclasses.dataclass
class Kill:
    """What :func:`run_with_kill` did."""

    exit_code: int | None  # of the sweep; None if it did not finish within the timeout
    wall_s: float  # sweep start to exit (or to the timeout)
    kill_at_s: float  # sweep start to the SIGKILL
    rows_at_kill: int  # complete rows in results.csv just after the kill
    killed: int  # pid of the killed `dask worker` (its session: nanny + worker process)
    whole: bool  # the whole `dask worker` session was killed, not only its worker process
    killed_worker_pid: int  # pid of its worker process (the `worker` column's pid)
    running: list[str]  # point keys the killed worker was executing just before the kill
    held: list[str]  # point keys the scheduler had given it (executing or queued there)


def _victim(out: Path, cluster: Cluster) -> tuple[int, int]:
    """The `dask worker` that wrote the last row (it went straight on to its next queued
    point, so it dies mid-solve) and that row's worker-process pid."""
    last = read_rows(out)[-1]
    pid = int(last["worker"].rsplit(":", 1)[1])
    group = os.getpgid(pid)  # the worker process is in its `dask worker` command's session
    if group not in {w.pid for w in cluster.workers}:
        raise RuntimeError(f"row worker {last['worker']} belongs to no worker of this cluster")
    return group, pid


def _point_key(task_key: object) -> str:
    # task keys are sail-sweep-TOKEN-POINTKEY-NONCE (sail_nlp.app.sweep.backends.DaskBackend.submit)
    return str(task_key).split("-")[3]


def _tasks_of(client: Any, pid: int) -> tuple[list[str], list[str]]:
    """Point keys executing on the worker process ``pid`` and all the points assigned to it."""
    pids = client.run(os.getpid)  # {worker address: pid}, run in each worker's event loop
    addr = next(a for a, p in pids.items() if p == pid)
    executing = client.call_stack().get(addr, {})
    held = {*executing, *client.processing(workers=[addr]).get(addr, ())}
    return sorted(map(_point_key, executing)), sorted(map(_point_key, held))


def run_with_kill(
    problem: Path,
    out: Path,
    cluster: Cluster,
    kill_after: int,
    timeout: float = 300.0,
    whole: bool = True,
) -> Kill:
    """Run the sweep on ``cluster`` and SIGKILL one ``dask worker`` (``whole``: its session,
    else only its worker process) once ``kill_after`` rows are written; wait (at most
    ``timeout`` s in all) for the sweep to finish."""
    from distributed import Client

    cmd = [tool("sail-nlp"), "sweep", str(problem), "--scheduler", cluster.address]
    observer = Client(cluster.address, timeout="10s")  # to see what the victim is running
    t0 = time.monotonic()
    deadline = t0 + timeout
    sweep = _spawn([*cmd, "--out", str(out)], out.parent / f"{out.name}.log", out.parent)
    try:
        while complete_rows(out / "results.csv") < kill_after:
            if sweep.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError(f"the sweep ended (exit {sweep.returncode}) before the kill")
            time.sleep(0.05)
        group, pid = _victim(out, cluster)
        running, held = _tasks_of(observer, pid)
        if whole:
            os.killpg(group, signal.SIGKILL)
        else:
            os.kill(pid, signal.SIGKILL)
        kill_at = time.monotonic() - t0
        rows_at_kill = complete_rows(out / "results.csv")
        try:
            code: int | None = sweep.wait(timeout=max(deadline - time.monotonic(), 1.0))
        except subprocess.TimeoutExpired:
            code = None  # a hang: the caller reports it
        wall = time.monotonic() - t0
        return Kill(code, wall, kill_at, rows_at_kill, group, whole, pid, running, held)
    finally:
        kill_group(sweep)
        observer.close(timeout=10)


def experiment(
    workdir: Path, kill_after: int = 3, timeout: float = 300.0, whole: bool = True
) -> dict[str, Any]:
    """The whole run: a local sweep, then the cluster sweep with a worker killed.

    Returns the counts and times, the two output directories and the :class:`Kill`.
    """
    problem = reduced_problem(workdir / "sweep_small.toml")
    local_out, dist_out = workdir / "local", workdir / "distributed"
    local_wall = run_local(problem, local_out, timeout)
    t0 = time.monotonic()
    cluster = start_cluster(workdir)
    try:
        startup = time.monotonic() - t0
        kill = run_with_kill(problem, dist_out, cluster, kill_after, timeout, whole)
        survivors = [w.pid for w in cluster.workers if w.poll() is None]
    finally:
        cluster.stop()
    return {
        "problem": problem,
        "points": point_count(problem),
        "local_out": local_out,
        "local_wall_s": local_wall,
        "cluster_startup_s": startup,
        "distributed_out": dist_out,
        "kill": kill,
        "surviving_workers": survivors,
        "logs": cluster.logs,
        "session_leaders": [p.pid for p in cluster.processes()],
    }


def compare(local: list[dict[str, str]], dist: list[dict[str, str]]) -> dict[str, Any]:
    """Points and rows of the two runs, and the points whose result columns differ."""
    keys_l = [r["point_key"] for r in local]
    keys_d = [r["point_key"] for r in dist]
    by_l = {r["point_key"]: r for r in local}
    pairs = [(by_l[r["point_key"]], r) for r in dist if r["point_key"] in by_l]  # every row
    differ: dict[str, set[str]] = {}
    for a, b in pairs:
        cols = {c for c in a.keys() | b.keys() if c not in SCHEDULING and a.get(c) != b.get(c)}
        if cols:
            differ.setdefault(a["point_key"], set()).update(cols)
    worst = max(
        (
            abs(float(a["flight_time_days"]) - float(b["flight_time_days"]))
            / abs(float(a["flight_time_days"]))
            for a, b in pairs
            if a["flight_time_days"] and b["flight_time_days"]
        ),
        default=float("nan"),
    )
    return {
        "rows_local": len(local),
        "rows_distributed": len(dist),
        "duplicated": len(keys_d) - len(set(keys_d)),
        "lost": sorted(set(keys_l) - set(keys_d)),
        "extra": sorted(set(keys_d) - set(keys_l)),
        "differ": {k: sorted(v) for k, v in differ.items()},
        "max_rel_flight_time_diff": worst,
    }


def _table(res: dict[str, Any], cmp: dict[str, Any], dist: list[dict[str, str]]) -> str:
    kill: Kill = res["kill"]
    after = dist[kill.rows_at_kill :]
    by_worker = sorted({r["worker"] for r in after})
    lines = [
        "| quantity | value |",
        "|---|---|",
        f"| points | {res['points']} |",
        f"| rows: local (--workers 1) / distributed | {cmp['rows_local']} / "
        f"{cmp['rows_distributed']} |",
        f"| lost / duplicated / extra points | {len(cmp['lost'])} / {cmp['duplicated']} / "
        f"{len(cmp['extra'])} |",
        f"| points with a differing result column | {len(cmp['differ'])} |",
        f"| max relative flight-time difference | {cmp['max_rel_flight_time_diff']:.3g} |",
        f"| worker killed (SIGKILL, {'nanny + worker' if kill.whole else 'worker process'}) "
        f"after row | {kill.rows_at_kill} "
        f"(at {kill.kill_at_s:.1f} s) |",
        f"| killed worker was executing / held | {', '.join(kill.running) or 'nothing'} / "
        f"{len(kill.held)} points |",
        f"| rows after the kill, by | {len(after)}, {', '.join(by_worker) or '-'} |",
        f"| statuses | {sorted({r['status'] for r in dist})} |",
        f"| sweep exit code | {kill.exit_code} |",
        f"| wall: local / cluster start / distributed sweep (s) | {res['local_wall_s']:.1f} / "
        f"{res['cluster_startup_s']:.1f} / {kill.wall_s:.1f} |",
    ]
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--kill-after", type=int, default=3, help="rows before the kill")
    parser.add_argument("--timeout", type=float, default=300.0, help="per sweep (s)")
    parser.add_argument("--keep", type=Path, help="work in DIR (kept) instead of a temp dir")
    parser.add_argument(
        "--process-only", action="store_true", help="kill the worker process, not its nanny"
    )
    args = parser.parse_args(argv)
    print(f"host {socket.gethostname()}, load average {os.getloadavg()[0]:.2f}")
    with tempfile.TemporaryDirectory(prefix="dask-cluster-run-") as tmp:
        workdir = args.keep or Path(tmp)
        workdir.mkdir(parents=True, exist_ok=True)
        res = experiment(workdir, args.kill_after, args.timeout, not args.process_only)
        local, dist = read_rows(res["local_out"]), read_rows(res["distributed_out"])
        cmp = compare(local, dist)
        print(_table(res, cmp, dist))
        ok = (
            res["kill"].exit_code == 0
            and cmp["rows_distributed"] == cmp["rows_local"] == res["points"]
            and not (cmp["lost"] or cmp["extra"] or cmp["duplicated"] or cmp["differ"])
        )
        print("rows equal the local run's" if ok else f"MISMATCH: {cmp}; logs in {res['logs']}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
