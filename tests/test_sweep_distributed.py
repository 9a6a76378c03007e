"""A sweep on a real Dask cluster loses and duplicates no row when a worker dies (issue 11).

``scripts/dask_cluster_run.py`` starts a ``dask scheduler`` and two one-thread ``dask worker``
processes on 127.0.0.1 (separate OS processes, TCP), runs ``sail-nlp sweep --scheduler`` in a
subprocess, SIGKILLs one whole ``dask worker`` (nanny and worker process) while it is solving a
point, and lets the sweep finish on the other one. Its rows must equal a ``--workers 1`` run of
the same file. Slow (about 45 s on two busy cores): run with ``make test-slow``.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType
from typing import Any

import pytest

from sail_nlp.app import io

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]
#: 3 betas x 4 stage counts (dask_cluster_run.GRID)
POINTS = 12


def _script() -> ModuleType:
    path = ROOT / "scripts" / "dask_cluster_run.py"
    spec = importlib.util.spec_from_file_location("dask_cluster_run", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up by name
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> tuple[ModuleType, dict[str, Any]]:
    pytest.importorskip("distributed")
    dcr = _script()
    res = dcr.experiment(tmp_path_factory.mktemp("dask-cluster"), kill_after=3, timeout=240.0)
    return dcr, res


def test_sweep_finished_after_the_kill(run: tuple[ModuleType, dict[str, Any]]) -> None:
    dcr, res = run
    kill = res["kill"]
    assert kill.exit_code is not None, f"the sweep hung after the kill; logs in {res['logs']}"
    assert kill.exit_code == 0
    assert res["points"] == POINTS
    status = io.read_json(res["distributed_out"] / "sweep.json")
    assert status["status"] == "complete"
    assert status["totals"]["ran"] == POINTS and status["totals"]["workers_seen"] == 2
    # everything this run started is gone, the killed worker's session included
    assert not [pid for pid in res["session_leaders"] if dcr.group_members(pid)]


def test_the_kill_landed_mid_sweep_and_mid_point(run: tuple[ModuleType, dict[str, Any]]) -> None:
    dcr, res = run
    kill = res["kill"]
    rows = dcr.read_rows(res["distributed_out"])
    assert 3 <= kill.rows_at_kill < POINTS, "the kill came after the end: make the sweep longer"
    assert kill.running, "the killed worker was not solving a point when it was killed"
    assert res["surviving_workers"] and kill.killed not in res["surviving_workers"]
    victim = f":{kill.killed_worker_pid}"
    before, after = rows[: kill.rows_at_kill], rows[kill.rows_at_kill :]
    assert any(r["worker"].endswith(victim) for r in before)  # it had done work
    assert after and not any(r["worker"].endswith(victim) for r in after)
    # the points it held (solving or queued) and had not finished were solved by the survivor
    # (one of them may have finished in the milliseconds between the look and the kill)
    by_key = {r["point_key"]: r for r in rows}
    moved = [k for k in kill.held if not by_key[k]["worker"].endswith(victim)]
    assert moved and all(by_key[k]["status"] == "Solve_Succeeded" for k in kill.held)
    assert all(by_key[k] in before for k in kill.held if k not in moved)


def test_rows_equal_the_local_run(run: tuple[ModuleType, dict[str, Any]]) -> None:
    dcr, res = run
    local = dcr.read_rows(res["local_out"])
    dist = dcr.read_rows(res["distributed_out"])
    cmp = dcr.compare(local, dist)
    assert cmp["rows_local"] == cmp["rows_distributed"] == POINTS
    assert cmp["duplicated"] == 0 and cmp["lost"] == [] and cmp["extra"] == []
    assert all(r["status"] == "Solve_Succeeded" for r in local)
    # Floats are written with repr (docs/sweeps.md, round-trip exact) and each point's solve is
    # deterministic (seeded starts), so the rows are compared exactly: every column but the
    # scheduling ones (wall time, worker, builds) must be the same string.
    strip = [{k: v for k, v in r.items() if k not in dcr.SCHEDULING} for r in local]
    by_key = {r["point_key"]: {k: v for k, v in r.items() if k not in dcr.SCHEDULING} for r in dist}
    assert {r["point_key"]: r for r in strip} == by_key
    assert cmp["differ"] == {} and cmp["max_rel_flight_time_diff"] == 0.0
