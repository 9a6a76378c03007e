"""The fuzz battery of the ``sail-nlp`` command line (issue 11); run it with scripts/fuzz_cli.py."""
