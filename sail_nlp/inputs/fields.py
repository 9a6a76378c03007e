"""Typed field readers shared by every parser: numbers, lists of numbers, integers, booleans,
enums (strings with choices), each with range checks and key-path errors.

Problem files (:mod:`sail_nlp.surface.spec`), run files, sweep definitions and ``[exact]``
files read their tables through :class:`Table`, so a wrong type, a value out of range or an
unknown key reads the same in every command.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Mapping
from typing import Any

from sail_nlp.inputs.errors import InputError

#: Integers with more digits than this are shown abbreviated in messages (one readable line).
_SHOWN_DIGITS = 20


def show(value: Any) -> str:
    """``repr(value)``, with a huge integer abbreviated (``a 400-digit integer``)."""
    if isinstance(value, int) and not isinstance(value, bool) and value.bit_length() > 64:
        try:
            digits = str(len(str(abs(value))))
        except ValueError:  # more digits than sys.get_int_max_str_digits() allows to print
            digits = f"~{int(value.bit_length() * math.log10(2)) + 1}"
        if not digits.isdigit() or int(digits) > _SHOWN_DIGITS:
            return f"a {digits}-digit integer"
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def as_float(value: Any) -> float | None:
    """``float(value)`` for a real number, None if it is beyond the range of a float.

    A TOML integer can be arbitrarily long (``beta = 1000...0``), so ``float()`` of it may raise
    OverflowError; this reports it instead.
    """
    try:
        return float(value)
    except OverflowError:
        return None


class Table:
    """Typed, key-checked access to one table of an input file.

    Every read marks its key as used; :meth:`done` rejects the rest as unknown keys with a
    "did you mean". Errors are :class:`InputError` with the dotted key path.
    """

    def __init__(self, raw: Any, path: str, source: str, *, required: bool = False) -> None:
        if raw is None:
            if required:
                raise InputError(source, path, "missing table")
            raw = {}
        if not isinstance(raw, Mapping):
            raise InputError(source, path, f"must be a table, got {type(raw).__name__}")
        self.raw = raw
        self.path = path
        self.source = source
        self.used: set[str] = set()

    def key(self, name: str) -> str:
        return f"{self.path}.{name}" if self.path else name

    def error(self, name: str, message: str) -> InputError:
        return InputError(self.source, self.key(name), message)

    def missing(self, name: str, what: str) -> InputError:
        """A required key is absent: blame a likely misspelling of it if there is one."""
        typo = difflib.get_close_matches(name, [k for k in self.raw if k != name], n=1, cutoff=0.75)
        if typo:
            return self.error(typo[0], f"unknown key (did you mean {name!r}?)")
        return self.error(name, f"missing ({what} is required)")

    def has(self, name: str) -> bool:
        return name in self.raw

    def get(self, name: str, default: Any = None) -> Any:
        self.used.add(name)
        return self.raw.get(name, default)

    def number(
        self,
        name: str,
        default: float | None = None,
        *,
        gt: float | None = None,
        ge: float | None = None,
        lt: float | None = None,
        le: float | None = None,
    ) -> float:
        self.used.add(name)
        if name not in self.raw:
            if default is None:
                raise self.missing(name, "a number")
            return float(default)
        return self._check_number(name, self.raw[name], gt=gt, ge=ge, lt=lt, le=le)

    def _check_number(self, name: str, value: Any, **limits: float | None) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.error(name, f"must be a number, got {show(value)}")
        v = as_float(value)
        if v is None:
            raise self.error(name, f"too large: {show(value)} is beyond the range of a float")
        if not math.isfinite(v):
            raise self.error(name, f"must be finite, got {show(value)}")
        gt, ge, lt, le = limits.get("gt"), limits.get("ge"), limits.get("lt"), limits.get("le")
        if gt is not None and not v > gt:
            raise self.error(name, f"must be > {gt:g}, got {show(value)}")
        if ge is not None and not v >= ge:
            raise self.error(name, f"must be >= {ge:g}, got {show(value)}")
        if lt is not None and not v < lt:
            raise self.error(name, f"must be < {lt:g}, got {show(value)}")
        if le is not None and not v <= le:
            raise self.error(name, f"must be <= {le:g}, got {show(value)}")
        return v

    def numbers(self, name: str, default: tuple[float, ...] | None = None) -> tuple[float, ...]:
        """A number or a list of numbers."""
        self.used.add(name)
        if name not in self.raw:
            if default is None:
                raise self.missing(name, "a number or a list of numbers")
            return default
        value = self.raw[name]
        items = value if isinstance(value, list) else [value]
        out = []
        for i, item in enumerate(items):
            if isinstance(item, bool) or not isinstance(item, (int, float)):
                raise self.error(name, f"item {i} must be a number, got {show(item)}")
            v = as_float(item)
            if v is None:
                raise self.error(name, f"item {i} too large: {show(item)} is beyond a float")
            if not math.isfinite(v):
                raise self.error(name, f"item {i} must be finite, got {show(item)}")
            out.append(v)
        return tuple(out)

    def integer(
        self,
        name: str,
        default: int,
        *,
        ge: int | None = None,
        le: int | None = None,
        limit: str = "",
    ) -> int:
        """An integer in ``[ge, le]``; ``limit`` says why ``le`` (appended to its message)."""
        self.used.add(name)
        value = self.raw.get(name, default)
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.error(name, f"must be an integer, got {show(value)}")
        if ge is not None and value < ge:
            raise self.error(name, f"must be >= {ge}, got {show(value)}")
        if le is not None and value > le:
            why = f" ({limit})" if limit else ""
            raise self.error(name, f"must be <= {le}{why}, got {show(value)}")
        return int(value)

    def boolean(self, name: str, default: bool) -> bool:
        self.used.add(name)
        value = self.raw.get(name, default)
        if not isinstance(value, bool):
            raise self.error(name, f"must be true or false, got {show(value)}")
        return value

    def string(self, name: str, default: str | None = None, choices: tuple[str, ...] = ()) -> str:
        self.used.add(name)
        if name not in self.raw:
            if default is None:
                raise self.missing(name, "a string")
            return default
        value = self.raw[name]
        if not isinstance(value, str):
            raise self.error(name, f"must be a string, got {show(value)}")
        if choices and value not in choices:
            hint = difflib.get_close_matches(value, choices, n=1)
            extra = f" (did you mean {hint[0]!r}?)" if hint else ""
            raise self.error(name, f"must be one of {', '.join(choices)}; got {show(value)}{extra}")
        return value

    def done(self, allowed_extra: tuple[str, ...] = ()) -> None:
        """Reject keys that were never read (unknown keys), suggesting a likely typo."""
        known = self.used | set(allowed_extra)
        for name in self.raw:
            if name not in known:
                hint = difflib.get_close_matches(name, sorted(known), n=1, cutoff=0.6)
                extra = f" (did you mean {hint[0]!r}?)" if hint else ""
                raise self.error(name, f"unknown key{extra}")
