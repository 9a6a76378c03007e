"""``sail-nlp sweep``: validate the file's sweep, run it, write the report, print a summary."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from sail_nlp.app.sweep.backends import import_dask
from sail_nlp.app.sweep.definition import validate_sweep
from sail_nlp.app.sweep.execute import run_sweep
from sail_nlp.app.sweep.report import write_report
from sail_nlp.app.sweep.rows import RESULTS_FILE
from sail_nlp.inputs.errors import InputError
from sail_nlp.inputs.locate import error_line

EXIT_OK, EXIT_BAD_INPUT, EXIT_INTERRUPTED = 0, 2, 130


def cmd_sweep(args: argparse.Namespace) -> int:
    """``sail-nlp sweep FILE [--workers N] [--scheduler ADDRESS] [--out DIR] [--resume]``.

    Returns 0 when every point ran (points that did not converge are rows with their status),
    2 for bad input (one line on stderr, the same :func:`~sail_nlp.inputs.locate.error_line`
    as ``sail-nlp validate``: file, line, key path, "did you mean"), 130 if interrupted.
    """
    path = str(args.problem)
    try:
        return _sweep(args, path)
    except InputError as exc:
        print(f"error: {error_line(path, exc)}", file=sys.stderr)
        return EXIT_BAD_INPUT


def _sweep(args: argparse.Namespace, path: str) -> int:
    from sail_nlp.app import io

    definition = validate_sweep(io.read_toml(path), path)
    out = Path(args.out) if args.out else Path("runs") / f"{definition.name}-sweep"
    io.check_output_dir(out, inputs=[path], in_place=True)
    if args.scheduler is not None:
        import_dask()
    print(
        f"sweep {definition.name}: {len(definition.points)} points, "
        f"{definition.structures} structures -> {out}",
        flush=True,
    )
    with io.exclusive_lock(out):  # run_sweep takes it too; here it also covers the report
        summary = run_sweep(
            definition,
            out,
            workers=args.workers,
            scheduler=args.scheduler,
            resume=args.resume,
            echo=lambda line: print(line, flush=True),
        )
        report = write_report(definition, summary, out)
    print(
        f"{'interrupted' if summary.interrupted else 'done'}: ran {summary.ran}, skipped "
        f"{summary.skipped}, failed {summary.failed} ({summary.exceptions} exceptions); "
        f"{summary.solves_per_second:.2f} solves/s; {summary.builds} structure builds; "
        f"wrote {out / RESULTS_FILE} and {report}"
    )
    return EXIT_INTERRUPTED if summary.interrupted else EXIT_OK
