"""The input layer: reading problem, run, sweep and trajectory files, and reporting bad input.

Every parser of the package raises :class:`InputError` (file, key path, plain message); the CLI
turns it into one line ``file:line: key: message`` with a "did you mean" where a key is
misspelt (:func:`describe_input_error`).
"""

from sail_nlp.inputs.errors import InputError

__all__ = ["InputError"]
