"""Where the points of a sweep run: a local pool of ``spawn`` processes, or a Dask cluster.

Both backends offer the same small interface to the dispatcher (:mod:`.execute`): ``slots()``
(the workers now), ``depth(slot)`` (tasks to keep queued there), ``submit(slot, task)``,
``results(timeout)``, ``dead()`` (local workers that died, with what they sent first),
``close(cancel=...)`` and ``describe()`` (for sweep.json). Tasks are pinned to a worker so that
each CasADi structure is built on as few workers as possible.
"""

from __future__ import annotations

import os
import signal
import time
import uuid
from typing import Any

from sail_nlp.app.sweep.worker import (
    STATUS_CRASHED,
    STATUS_EXCEPTION,
    Runner,
    exception_result,
    worker_id,
)
from sail_nlp.inputs.errors import InputError

#: Tasks queued per worker: one running, one waiting, so no worker idles during a round trip.
_DEPTH = 2
#: ``--workers`` may ask for at most this many local worker processes per core: a solve is
#: CPU-bound, so more only compete for the cores (and each holds its own CasADi build in memory).
WORKERS_PER_CORE = 4
#: Seconds to wait for a dask.distributed scheduler to answer before giving up.
CONNECT_TIMEOUT_S = 10.0


def default_workers() -> int:
    """The cores this process may use (affinity mask where available)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not on Linux
        return max(1, os.cpu_count() or 1)


def check_workers(workers: int) -> int:
    """``--workers``, checked: from 1 to :data:`WORKERS_PER_CORE` per core of this process.

    Raises
    ------
    InputError
        Naming ``--workers``, the number asked for and the limit.
    """
    cores = default_workers()
    limit = WORKERS_PER_CORE * cores
    if workers < 1:
        raise InputError("command line", "--workers", f"must be >= 1, got {workers}")
    if workers > limit:
        raise InputError(
            "command line",
            "--workers",
            f"at most {limit} ({WORKERS_PER_CORE} per core, {cores} core(s) here), got {workers}",
        )
    return workers


def _init_worker() -> None:
    """One BLAS/OpenMP thread per worker process: the parallelism is across points."""
    for name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(name, "1")


def _worker_loop(slot: int, conn: Any, runner: Runner, parent: int) -> None:
    """Body of a local worker process: solve the tasks received on ``conn`` until ``None``.

    Results go back on the same pipe with a synchronous ``send``, so a result is in the pipe
    before the next task starts (a crash in that task cannot lose it). The worker exits by
    itself when the parent process is gone (e.g. killed), so none outlives it.
    """
    _init_worker()
    # the parent handles Ctrl-C (it stops the sweep and terminates the workers); a worker
    # interrupted by the terminal's SIGINT would only print a traceback mid-point
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    conn.send((slot, None, None))  # ready: a death from now on is a point's fault
    while True:
        if not conn.poll(1.0):
            if os.getppid() != parent:
                return
            continue
        try:
            task = conn.recv()
        except EOFError:  # the parent closed the pipe
            return
        if task is None:
            return
        try:
            result = dict(runner(task))
        except Exception as exc:  # a runner other than run_point may raise
            result = exception_result(task, exc, STATUS_EXCEPTION)
            result.update(wall_time_s=None, worker=worker_id(), builds=None)
        conn.send((slot, task["key"], result))


class LocalBackend:
    """Worker processes of the ``spawn`` context, one pipe each (so work can be targeted)."""

    def __init__(self, workers: int, runner: Runner) -> None:
        import multiprocessing

        self.ctx = multiprocessing.get_context("spawn")
        self.runner = runner
        self.procs: dict[int, Any] = {}
        self.conns: dict[int, Any] = {}
        self.next_slot = 0
        self.restarts = 0
        self.ready: set[int] = set()
        for _ in range(workers):
            self._start()

    def _start(self) -> None:
        slot, self.next_slot = self.next_slot, self.next_slot + 1
        mine, theirs = self.ctx.Pipe(duplex=True)
        proc = self.ctx.Process(
            target=_worker_loop,
            args=(slot, theirs, self.runner, os.getpid()),
            name=f"sail-nlp-sweep-{slot}",
            daemon=True,
        )
        proc.start()
        theirs.close()
        self.procs[slot], self.conns[slot] = proc, mine

    def slots(self) -> list[int]:
        return list(self.procs)

    def depth(self, slot: int) -> int:
        """Tasks to keep queued at ``slot``: a local worker runs them one after the other."""
        return _DEPTH

    def submit(self, slot: int, task: dict[str, Any]) -> None:
        try:
            self.conns[slot].send(task)
        except OSError:  # the worker just died: dead() blames its running task, requeues this
            pass

    def _drain(self, slot: int) -> list[tuple[int, str, Any]]:
        out = []
        conn = self.conns[slot]
        try:
            while conn.poll():
                item = conn.recv()
                if item[1] is None:
                    self.ready.add(slot)
                else:
                    out.append(item)
        except (EOFError, OSError):
            pass  # the worker died after its last complete message
        return out

    def results(self, timeout: float) -> list[tuple[int, str, Any]]:
        from multiprocessing.connection import wait

        by_conn = {id(c): s for s, c in self.conns.items()}
        sentinels = [p.sentinel for p in self.procs.values()]
        ready = wait([*self.conns.values(), *sentinels], timeout)
        out = []
        for conn in ready:
            if id(conn) in by_conn:  # (a sentinel: a worker died, dead() handles it)
                out += self._drain(by_conn[id(conn)])
        return out

    def dead(self) -> list[tuple[int, list[tuple[int, str, Any]]]]:
        """Slots whose process died, each with the results it sent before dying; every dead
        worker is replaced by a fresh one under a new slot.

        Raises
        ------
        RuntimeError
            A worker died while starting, before it could take any point: that is no point's
            fault (typically a script that calls :func:`run_sweep` without a main guard).
        """
        gone = [s for s, p in self.procs.items() if not p.is_alive()]
        out = []
        for s in gone:
            leftovers = self._drain(s)
            proc = self.procs.pop(s)
            proc.join()
            self.conns.pop(s).close()
            if s not in self.ready:
                raise RuntimeError(
                    f"a sweep worker process died while starting (exit code {proc.exitcode}), "
                    "before taking any point. If run_sweep is called from a script, guard the "
                    "call with `if __name__ == '__main__':` (workers are spawned processes)."
                )
            self.restarts += 1
            self._start()
            out.append((s, leftovers))
        return out

    def close(self, *, cancel: bool = False) -> None:
        for slot, proc in self.procs.items():
            if cancel:
                proc.terminate()
            else:
                try:
                    self.conns[slot].send(None)
                except OSError:
                    pass
        for slot, proc in self.procs.items():
            proc.join(timeout=10)
            if proc.is_alive():  # pragma: no cover - a worker stuck in a solve
                proc.terminate()
                proc.join()
            self.conns[slot].close()

    def describe(self) -> dict[str, Any]:
        return {
            "kind": "process_pool",
            "context": "spawn",
            "workers": len(self.procs),
            "restarts": self.restarts,
        }


def import_dask() -> Any:
    try:
        import distributed
    except ImportError:
        raise InputError(
            "command line",
            "--scheduler",
            "needs dask.distributed, which is not installed: pip install -e '.[dask]'",
        ) from None
    return distributed


class DaskBackend:
    """A dask.distributed Client: each task is pinned to the worker the dispatcher chose
    (``allow_other_workers`` so that a lost worker's task still runs elsewhere)."""

    def __init__(self, scheduler: str, workers: int, runner: Runner) -> None:
        import logging

        self.distributed = import_dask()
        self.scheduler = scheduler
        self.runner = runner
        self.cluster = None
        try:
            if scheduler == "local":
                self.cluster = self.distributed.LocalCluster(
                    n_workers=workers,
                    threads_per_worker=1,
                    processes=True,
                    dashboard_address=None,
                    silence_logs=logging.ERROR,
                )
                self.client = self.distributed.Client(self.cluster)
            else:
                self.client = self.distributed.Client(scheduler, timeout=CONNECT_TIMEOUT_S)
        except (OSError, TimeoutError, ValueError) as exc:  # ValueError: a malformed address
            if self.cluster is not None:
                self.cluster.close()
            # Exit 2 (bad input), not 1: the address on the command line is what could not be
            # used, and nothing has run or been written (run_sweep connects before it writes);
            # exit 1 means a solve or a verification failed. A cluster that is down is
            # reported the same way: from here it cannot be told from a mistyped address.
            raise InputError(
                "command line", "--scheduler", f"cannot connect to {scheduler!r}: {exc}"
            ) from None
        self.token = uuid.uuid4().hex[:8]
        self.futures: dict[Any, Any] = {}
        self.seen: set[str] = set()
        self.info: dict[str, Any] = {}

    def slots(self) -> list[str]:
        self.info = self.client.scheduler_info().get("workers", {})
        self.seen.update(self.info)
        return list(self.info)

    def depth(self, slot: str) -> int:
        """Tasks to keep queued at ``slot``: two on a one-thread worker; one on a worker with
        more threads, which would otherwise run two points at once in one process (CasADi
        functions and IPOPT solvers are not shared across threads)."""
        return _DEPTH if self.info.get(slot, {}).get("nthreads", 1) == 1 else 1

    def submit(self, slot: str, task: dict[str, Any]) -> None:
        fut = self.client.submit(
            self.runner,
            task,
            key=f"sail-sweep-{self.token}-{task['key']}-{uuid.uuid4().hex[:6]}",
            workers=[slot],
            allow_other_workers=True,
            pure=False,
        )
        self.futures[fut] = (slot, task)

    def results(self, timeout: float) -> list[tuple[str, str, Any]]:
        if not self.futures:
            time.sleep(timeout)
            return []
        try:
            done = self.distributed.wait(
                list(self.futures), timeout=timeout, return_when="FIRST_COMPLETED"
            ).done
        except TimeoutError:
            return []
        out = []
        for fut in done:
            slot, task = self.futures.pop(fut)
            if fut.status == "finished":
                out.append((slot, task["key"], fut.result()))
            else:
                exc = fut.exception()
                killed = type(exc).__name__ == "KilledWorker"
                res = exception_result(task, exc, STATUS_CRASHED if killed else STATUS_EXCEPTION)
                res.update(wall_time_s=None, worker=slot, builds=None)
                out.append((slot, task["key"], res))
            fut.release()
        return out

    def dead(self) -> list[tuple[str, list[tuple[str, str, Any]]]]:
        return []  # Dask reschedules a lost worker's task (KilledWorker after repeated losses)

    def close(self, *, cancel: bool = False) -> None:
        if cancel and self.futures:
            self.client.cancel(list(self.futures))
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()

    def describe(self) -> dict[str, Any]:
        return {
            "kind": "dask",
            "scheduler": self.scheduler,
            "workers": len(self.seen),
            "dask": getattr(self.distributed, "__version__", "unknown"),
        }


Backend = LocalBackend | DaskBackend
