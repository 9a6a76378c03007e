"""Reading the files a user gives: TOML problem files, JSON trajectories, text.

Reading is here (the lowest layer, so any parser may use it); writing is only in
:mod:`sail_nlp.app.io`. A missing, unreadable, malformed or absurd file is an
:class:`InputError`, never a traceback: bytes that are not UTF-8, nesting deeper than
:data:`MAX_NESTING`, a JSON integer beyond the range of a float, a file larger than its limit.
"""

from __future__ import annotations

import json
import os
import re
import sys
from pathlib import Path
from typing import Any

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]

from sail_nlp.inputs.errors import InputError

#: Deepest nesting of arrays/tables accepted in an input file (a solution.json that sail_nlp
#: writes nests 5 deep); deeper is refused, well before Python's recursion limit.
MAX_NESTING = 64
#: Largest problem (TOML) file, bytes: problem files are a few kB.
MAX_TOML_BYTES = 16 * 2**20
#: Largest trajectory (JSON) or other text file, bytes (a dense trajectory of 10^6 samples is
#: ~0.5 GB).
MAX_TEXT_BYTES = 2**30
#: Longest integer literal in a JSON file: beyond ~309 digits it does not fit a float.
_MAX_INT_DIGITS = len(str(int(sys.float_info.max)))


class _TooLarge(ValueError):
    """A JSON integer beyond the range of a float (raised from the decoder's hook)."""


def _read_bytes(p: Path, limit: int) -> bytes:
    try:
        size = p.stat().st_size
        if size > limit:
            raise InputError(str(p), "", f"file too large ({size} bytes; the limit is {limit})")
        return p.read_bytes()
    except FileNotFoundError:
        raise InputError(str(p), "", "file not found") from None
    except OSError as exc:
        raise InputError(str(p), "", f"cannot be read ({exc.strerror or exc})") from None


def _decode(p: Path, data: bytes) -> str:
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        byte = data[exc.start]
        raise InputError(
            str(p), "", f"not UTF-8 text (byte 0x{byte:02x} at offset {exc.start})"
        ) from None


_SCALARS = frozenset({str, int, float, bool, type(None)})


def _nesting_error(p: Path, data: Any) -> InputError | None:
    """An error if ``data`` nests deeper than :data:`MAX_NESTING` (walked without recursion)."""
    if not isinstance(data, (dict, list)):
        return None
    stack: list[tuple[Any, int]] = [(data, 0)]
    while stack:
        item, depth = stack.pop()
        if depth >= MAX_NESTING:
            return InputError(str(p), "", f"nested too deeply (the limit is {MAX_NESTING} levels)")
        children = item.values() if isinstance(item, dict) else item
        # a list of numbers (most of a trajectory) is passed over in C, element by element
        if not _SCALARS.issuperset(map(type, children)):
            stack.extend((c, depth + 1) for c in children if isinstance(c, (dict, list)))
    return None


_STRUCTURE = b'[]{}"'
_NOT_STRUCTURE = bytes(b for b in range(256) if b not in _STRUCTURE)
_BRACES_AS_BRACKETS = bytes.maketrans(b"{}", b"[]")


def _json_too_deep(data: bytes) -> bool:
    """Whether valid JSON ``data`` nests deeper than :data:`MAX_NESTING`, from its text alone.

    Only C-speed byte operations (a trajectory can be hundreds of MB): drop escaped backslashes
    and quotes, keep only brackets and quotes, drop the strings, then strip the innermost
    ``[]`` pairs once per level.
    """
    if b"\\" in data:  # pairs left to right, as the JSON lexer reads them
        data = data.replace(b"\\\\", b"").replace(b'\\"', b"")
    skeleton = re.sub(rb'"[^"]*"', b"", data.translate(None, _NOT_STRUCTURE))
    skeleton = skeleton.translate(_BRACES_AS_BRACKETS)
    for _ in range(MAX_NESTING):
        if not skeleton:
            return False
        skeleton = skeleton.replace(b"[]", b"")
    return bool(skeleton)


def read_toml(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Read a TOML file; a missing, malformed or absurd file is an :class:`InputError`."""
    p = Path(path)
    text = _decode(p, _read_bytes(p, MAX_TOML_BYTES))
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(str(p), "", f"not valid TOML ({exc})") from None
    except RecursionError:
        raise InputError(
            str(p), "", f"nested too deeply (the limit is {MAX_NESTING} levels)"
        ) from None
    except ValueError as exc:  # an integer of more than sys.get_int_max_str_digits() digits
        raise InputError(str(p), "", f"not valid TOML ({exc})") from None
    error = _nesting_error(p, data)
    if error is not None:
        raise error
    return data


def _json_int(text: str) -> int:
    if len(text.lstrip("-")) > _MAX_INT_DIGITS or abs(int(text)) > sys.float_info.max:
        raise _TooLarge(f"integer of {len(text.lstrip('-'))} digits")
    return int(text)


def read_json(path: str | os.PathLike[str]) -> Any:
    """Read a JSON file; a missing, malformed or absurd file is an :class:`InputError`.

    Integers beyond the range of a float (about 1.8e308) are refused: every number of a
    trajectory is used as a float.
    """
    p = Path(path)
    raw = _read_bytes(p, MAX_TEXT_BYTES)
    text = _decode(p, raw)
    try:
        data = json.loads(text, parse_int=_json_int)
    except json.JSONDecodeError as exc:
        raise InputError(str(p), "", f"not valid JSON ({exc})") from None
    except _TooLarge as exc:
        raise InputError(
            str(p), "", f"number too large ({exc}; beyond the range of a float)"
        ) from None
    except RecursionError:
        raise InputError(
            str(p), "", f"nested too deeply (the limit is {MAX_NESTING} levels)"
        ) from None
    if _json_too_deep(raw):
        raise InputError(str(p), "", f"nested too deeply (the limit is {MAX_NESTING} levels)")
    return data


def read_text(path: str | os.PathLike[str]) -> str:
    """Read a UTF-8 text file; a missing, unreadable or non-UTF-8 file is an :class:`InputError`."""
    p = Path(path)
    return _decode(p, _read_bytes(p, MAX_TEXT_BYTES))
