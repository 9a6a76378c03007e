"""Exceptions for bad input.

Bad input (a problem file or trajectory file that cannot be used) is reported as one line naming
the file and the key, and the CLI exits with code 2. Solver failure is *not* an exception: it is a
result with ``success=False`` (see :mod:`sail_nlp.surface.results`).
"""

from __future__ import annotations


class InputError(ValueError):
    """A problem or trajectory file that cannot be used.

    Parameters
    ----------
    source
        The file (or other origin) the input came from, e.g. ``"problems/solar_probe.toml"``.
    key
        Dotted path of the offending key or field, e.g. ``"sail.beta"``; empty if none applies.
    message
        What is wrong, in plain words.
    """

    def __init__(self, source: str, key: str, message: str) -> None:
        self.source = source
        self.key = key
        self.message = message
        where = f"{source}: {key}: " if key else f"{source}: "
        super().__init__(where + message)
