"""Trade-study sweeps: many solves of one problem file, on a local process pool or a Dask cluster.

A ``[sweep]`` table in a problem file names the keys to vary (docs/sweeps.md). The modules, by job:

- :mod:`.definition`: the ``[sweep]`` table parsed and validated (:func:`validate_sweep`), every
  point built and checked by :func:`~sail_nlp.surface.spec.parse_problem` before anything runs;
- :mod:`.worker`: :func:`run_point`, the solve of one point in a worker process (never raises);
- :mod:`.backends`: where points run: local ``spawn`` processes (CasADi and IPOPT are not
  fork-safe) or a dask.distributed cluster;
- :mod:`.execute`: :func:`run_sweep`, the structure-affine dispatch (workers build each CasADi
  structure once and reuse it) and one row per finished point;
- :mod:`.rows`: results.csv (appended, flushed and fsynced per point) and sweep.json, and the
  bookkeeping that resumes an interrupted sweep without repeating or losing a row;
- :mod:`.report`: :class:`SweepSummary` and report.md with its figures;
- :mod:`.command`: :func:`cmd_sweep`, which is ``sail-nlp sweep``.

The parent process only reads the file, schedules and writes; the solves run in the workers.
"""

from sail_nlp.app.sweep.backends import default_workers
from sail_nlp.app.sweep.command import EXIT_BAD_INPUT, EXIT_INTERRUPTED, EXIT_OK, cmd_sweep
from sail_nlp.app.sweep.definition import (
    Axis,
    Number,
    SweepDefinition,
    SweepPoint,
    point_key,
    validate_sweep,
)
from sail_nlp.app.sweep.execute import Record, run_sweep
from sail_nlp.app.sweep.report import REPORT_FILE, SweepSummary, best_rows, write_report
from sail_nlp.app.sweep.rows import (
    RESULTS_FILE,
    SCHEDULING_COLUMNS,
    SWEEP_FILE,
    SWEEP_SCHEMA,
    load_rows,
    make_row,
    parse_row,
)
from sail_nlp.app.sweep.worker import (
    STATUS_CRASHED,
    STATUS_EXCEPTION,
    Runner,
    run_point,
    worker_id,
)

__all__ = [
    "EXIT_BAD_INPUT",
    "EXIT_INTERRUPTED",
    "EXIT_OK",
    "REPORT_FILE",
    "RESULTS_FILE",
    "SCHEDULING_COLUMNS",
    "STATUS_CRASHED",
    "STATUS_EXCEPTION",
    "SWEEP_FILE",
    "SWEEP_SCHEMA",
    "Axis",
    "Number",
    "Record",
    "Runner",
    "SweepDefinition",
    "SweepPoint",
    "SweepSummary",
    "best_rows",
    "cmd_sweep",
    "default_workers",
    "load_rows",
    "make_row",
    "parse_row",
    "point_key",
    "run_point",
    "run_sweep",
    "validate_sweep",
    "worker_id",
    "write_report",
]
