"""Where in a JSON file an input error is: line numbers of key paths, and the one error line.

The JSON counterpart of :mod:`sail_nlp.inputs.locate` (which does this for TOML): a trajectory
file with a bad or misspelt key is reported as ``file:line: key: message (did you mean 'x'?)``,
the same line the TOML commands print. Key paths are those of the error messages: members
joined by ``.``, array elements as ``[i]`` (``trajectory.control_law.stages[0].k``).
"""

from __future__ import annotations

import bisect
import re
from json.decoder import scanstring

from sail_nlp.inputs.errors import InputError
from sail_nlp.inputs.files import read_text
from sail_nlp.inputs.locate import describe_input_error

_SPACE = re.compile(r"[ \t\n\r]*")
# numbers and literals, with the NaN and +/-Infinity that Python's json module reads and writes
_SCALAR = re.compile(
    r"-?(?:Infinity|(?:0|[1-9]\d*)(?:\.\d+)?(?:[eE][-+]?\d+)?)|NaN|true|false|null"
)
_LAST_PART = re.compile(r"(?:\.[^.\[\]]*|\[\d+\])$")


class _Scanner:
    """One pass over a JSON text recording the line of every member key and array element."""

    def __init__(self, text: str) -> None:
        self.text = text
        self.newlines = [m.start() for m in re.finditer("\n", text)]
        self.lines: dict[str, int] = {}

    def line(self, pos: int) -> int:
        return bisect.bisect_left(self.newlines, pos) + 1

    def skip(self, pos: int) -> int:
        return _SPACE.match(self.text, pos).end()  # type: ignore[union-attr]

    def value(self, pos: int, path: str) -> int:
        """Scan the value starting at (or after blanks from) ``pos``; return the end offset."""
        pos = self.skip(pos)
        ch = self.text[pos]
        if ch == "{":
            return self.members(pos + 1, path)
        if ch == "[":
            return self.elements(pos + 1, path)
        if ch == '"':
            return scanstring(self.text, pos + 1)[1]
        m = _SCALAR.match(self.text, pos)
        if m is None:
            raise ValueError(f"unexpected {ch!r} at offset {pos}")
        return m.end()

    def members(self, pos: int, path: str) -> int:
        pos = self.skip(pos)
        if self.text[pos] == "}":
            return pos + 1
        while True:
            pos = self.skip(pos)
            if self.text[pos] != '"':
                raise ValueError(f"expected a key at offset {pos}")
            name, end = scanstring(self.text, pos + 1)
            child = f"{path}.{name}" if path else name
            self.lines[child] = self.line(pos)  # the last duplicate wins, as in json.loads
            end = self.skip(end)
            if self.text[end] != ":":
                raise ValueError(f"expected ':' at offset {end}")
            pos = self.skip(self.value(end + 1, child))
            if self.text[pos] == "}":
                return pos + 1
            if self.text[pos] != ",":
                raise ValueError(f"expected ',' or '}}' at offset {pos}")
            pos += 1

    def elements(self, pos: int, path: str) -> int:
        pos = self.skip(pos)
        if self.text[pos] == "]":
            return pos + 1
        index = 0
        while True:
            pos = self.skip(pos)
            child = f"{path}[{index}]"
            self.lines[child] = self.line(pos)
            pos = self.skip(self.value(pos, child))
            if self.text[pos] == "]":
                return pos + 1
            if self.text[pos] != ",":
                raise ValueError(f"expected ',' or ']' at offset {pos}")
            pos, index = pos + 1, index + 1


def key_line_numbers(text: str) -> dict[str, int]:
    """Line number (1-based) of every member key and array element of a JSON text, by path.

    A member's line is that of its key, an element's that of its first character. A text that
    is not valid JSON gives the lines found before the first error.
    """
    scanner = _Scanner(text)
    try:
        scanner.value(0, "")
    except (ValueError, IndexError):
        pass
    return scanner.lines


def parent_key(key: str) -> str:
    """The key path one level up (``a.b[2]`` -> ``a.b`` -> ``a`` -> ``""``)."""
    return _LAST_PART.sub("", key) if _LAST_PART.search(key) else ""


def line_of_key(text: str, key: str) -> int | None:
    """Line of ``key`` (dotted path), else of its nearest enclosing member the text has."""
    if not key or key.startswith("-"):
        return None
    lines = key_line_numbers(text)
    while key:
        if key in lines:
            return lines[key]
        key = parent_key(key)
    return None


def describe_json_error(exc: InputError, text: str | None, within: str = "") -> str:
    """One line, ``file:line: key: message`` (line omitted when it cannot be found).

    The message, with its "did you mean" for an ``unknown key (known: ...)``, is that of
    :func:`sail_nlp.inputs.locate.describe_input_error`; only the line comes from the JSON text.
    ``within`` is the key path in the file of the object ``exc.key`` is relative to (e.g.
    ``problem.as_loaded`` for the problem tables that a ``solution.json`` carries).
    """
    plain = describe_input_error(exc, None)
    if text is None or not exc.key:
        return plain
    line = line_of_key(text, f"{within}.{exc.key}" if within else exc.key)
    if line is None:
        return plain
    return f"{exc.source}:{line}{plain[len(exc.source) :]}"


def error_line(path: str, exc: InputError, within: str = "") -> str:
    """:func:`describe_json_error` for an error raised while reading ``path`` (re-reads it)."""
    text = None
    if exc.source == path:
        try:
            text = read_text(path)
        except InputError:
            pass
    return describe_json_error(exc, text, within)
