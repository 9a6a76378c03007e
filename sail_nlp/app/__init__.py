"""The application edge: the ``sail-nlp`` command, problem-file runs, sweeps, reports, plots.

Only :mod:`sail_nlp.app.plots` imports matplotlib and only :mod:`sail_nlp.app.io` writes files.
"""
