"""Where in a file an input error is: line numbers of TOML keys, "did you mean", one error line.

Every command that reads a file reports bad input through :func:`error_line`, so the same typo
gets the same line (``file:line: key: message``) whichever command read it.
"""

from __future__ import annotations

import difflib
import re
from collections.abc import Mapping
from typing import Any

from sail_nlp.inputs.errors import InputError
from sail_nlp.inputs.files import read_text, read_toml


def lookup(raw: Mapping[str, Any], path: str) -> tuple[bool, Any]:
    """``(True, value)`` at dotted ``path`` of nested mappings, else ``(False, None)``."""
    node: Any = raw
    for part in path.split("."):
        if not isinstance(node, Mapping) or part not in node:
            return False, None
        node = node[part]
    return True, node


# --- error lines with line numbers ------------------------------------------------------------

_HEADER = re.compile(r"^\s*(\[\[?)\s*([^\]]+?)\s*\]\]?\s*(?:#.*)?$")
_KEY = re.compile(
    r"""^\s*((?:"[^"]*"|'[^']*'|[A-Za-z0-9_\-]+)(?:\s*\.\s*(?:"[^"]*"|'[^']*'|[A-Za-z0-9_\-]+))*)\s*="""
)


def _code_part(line: str) -> str:
    """The line without its comment, with string contents blanked (so brackets in strings or
    comments do not count)."""
    out = []
    quote = ""
    for ch in line:
        if quote:
            if ch == quote:
                quote = ""
                out.append(ch)
            else:
                out.append(" ")
        elif ch in "\"'":
            quote = ch
            out.append(ch)
        elif ch == "#":
            break
        else:
            out.append(ch)
    return "".join(out)


def _split_key(text: str) -> list[str]:
    parts = re.findall(r"""\"([^\"]*)\"|'([^']*)'|([A-Za-z0-9_\-]+)""", text)
    return [a or b or c for a, b, c in parts]


def key_line_numbers(text: str) -> dict[str, int]:
    """Line number (1-based) of every table header and key of a TOML text, by dotted path.

    Arrays of tables are indexed like the error messages (``optimization.start[0].k``). Keys
    inside multi-line strings or arrays are not tracked (their first line is).
    """
    lines: dict[str, int] = {}
    prefix: list[str] = []
    counts: dict[str, int] = {}
    depth = 0  # open brackets of a multi-line array
    for number, line in enumerate(text.splitlines(), start=1):
        stripped = _code_part(line)
        if depth > 0:
            depth += stripped.count("[") - stripped.count("]")
            continue
        m = _HEADER.match(line)
        if m:
            parts = _split_key(m.group(2))
            dotted = ".".join(parts)
            if m.group(1) == "[[":
                index = counts.get(dotted, -1) + 1
                counts[dotted] = index
                lines.setdefault(dotted, number)
                prefix = [*parts[:-1], f"{parts[-1]}[{index}]"]
            else:
                # a sub-table of the latest array element: [a.b] after [[a]]
                resolved = _resolve_array_prefix(parts, counts)
                prefix = resolved
            lines.setdefault(".".join(prefix), number)
            continue
        m = _KEY.match(line)
        if m:
            path = ".".join([*prefix, *_split_key(m.group(1))])
            lines.setdefault(path, number)
            rest = stripped[m.end() :]
            depth = max(0, rest.count("[") - rest.count("]"))
    return lines


def _resolve_array_prefix(parts: list[str], counts: dict[str, int]) -> list[str]:
    out: list[str] = []
    for i, part in enumerate(parts):
        dotted = ".".join(parts[: i + 1])
        if dotted in counts and i < len(parts) - 1:
            out.append(f"{part}[{counts[dotted]}]")
        else:
            out.append(part)
    return out


def line_of_key(text: str, key: str) -> int | None:
    """Line of ``key`` (dotted path), else of its nearest enclosing table that the text has."""
    if not key or key.startswith("-"):
        return None
    table = key_line_numbers(text)
    parts = key.split(".")
    for n in range(len(parts), 0, -1):
        candidate = ".".join(parts[:n])
        if candidate in table:
            return table[candidate]
        plain = re.sub(r"\[\d+\]$", "", candidate)
        if plain in table:
            return table[plain]
    return None


def _with_suggestion(exc: InputError) -> str:
    """The error's message, adding a "did you mean" to an "unknown key (known: ...)" message."""
    message = exc.message
    if "unknown key" in message and "did you mean" not in message:
        m = re.search(r"\(known: ([^)]*)\)", message)
        if m:
            known = [k.strip(" '\"[]") for k in m.group(1).split(",")]
            leaf = exc.key.rsplit(".", 1)[-1]
            hint = difflib.get_close_matches(leaf, known, n=1, cutoff=0.6)
            if hint:
                message = f"unknown key (did you mean {hint[0]!r}?)"
    return message


def _misspelt_key(exc: InputError, raw: Mapping[str, Any] | None) -> str | None:
    """For a "missing" key, the key of the same table that is probably its misspelling."""
    if raw is None or not exc.message.startswith("missing") or "." not in exc.key:
        return None
    parent, leaf = exc.key.rsplit(".", 1)
    found, table = lookup(raw, parent)
    if not found or not isinstance(table, Mapping):
        return None
    hint = difflib.get_close_matches(leaf, [k for k in table if k != leaf], n=1, cutoff=0.6)
    return f"{parent}.{hint[0]}" if hint else None


def describe_input_error(
    exc: InputError, text: str | None, raw: Mapping[str, Any] | None = None
) -> str:
    """One line: ``file:line: key: message`` (line omitted when it cannot be found).

    A missing key whose table holds a near spelling (``betta`` for ``beta``) points at that
    line and says so; an "unknown key (known: ...)" message gets a "did you mean".
    """
    message = _with_suggestion(exc)
    key = exc.key
    misspelt = _misspelt_key(exc, raw)
    if misspelt is not None:
        message += f" (the file has {misspelt.rsplit('.', 1)[1]!r}: a misspelling?)"
        key = misspelt
    line = line_of_key(text, key) if text is not None else None
    where = f"{exc.source}:{line}" if line is not None else exc.source
    return f"{where}:{f' {exc.key}:' if exc.key else ''} {message}"


def error_line(path: str, exc: InputError) -> str:
    """:func:`describe_input_error` for an error raised while reading ``path`` (re-reads it)."""
    text = raw = None
    if exc.source == path:
        try:
            text = read_text(path)
            raw = read_toml(path)
        except InputError:
            pass
    return describe_input_error(exc, text, raw)
