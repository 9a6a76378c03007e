"""``python -m sail_nlp``: the ``sail-nlp`` command."""

import sys

from sail_nlp.app.cli import main

sys.exit(main())
