"""Trade-study sweeps (``sail-nlp sweep``); being split by job into the modules of this package."""

from sail_nlp.app.sweep.definition import *  # noqa: F403
from sail_nlp.app.sweep.definition import (  # noqa: F401
    EXIT_BAD_INPUT,
    EXIT_INTERRUPTED,
    EXIT_OK,
    REPORT_FILE,
    RESULTS_FILE,
    SCHEDULING_COLUMNS,
    STATUS_CRASHED,
    STATUS_EXCEPTION,
    SWEEP_FILE,
    SWEEP_SCHEMA,
)
