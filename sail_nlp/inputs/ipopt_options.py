"""IPOPT's own option list, and a value checked against it (name, type, range, choices).

Problem files may pass any IPOPT option (``[solver]``); casadi rejects a wrong one only when the
solver is built, as a traceback. :func:`ipopt_value` checks a value up front against the
installed IPOPT's documentation (:func:`ipopt_options`) and raises :class:`InputError` naming
the key, with a "did you mean" for a misspelt option.
"""

from __future__ import annotations

import contextlib
import ctypes
import difflib
import functools
import io
import math
import os
import re
import sys
import threading
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from sail_nlp.inputs.errors import InputError
from sail_nlp.inputs.fields import as_float, show

#: IPOPT's integer options are C ints.
_INT32 = (-(2**31), 2**31 - 1)


@dataclass(frozen=True)
class IpoptOption:
    """One IPOPT option as IPOPT documents it: type, range (bound, strict) and string choices."""

    kind: str  # "real", "integer" or "string"
    lower: tuple[float, bool] | None = None
    upper: tuple[float, bool] | None = None
    #: Allowed strings (lower case); empty: any string.
    choices: tuple[str, ...] = ()


def _doc_number(text: str) -> float:
    return float(re.sub(r"10<sup>([-+]?\d+)</sup>", r"1e\1", text))


def _parse_option_block(block: str) -> tuple[str, IpoptOption] | None:
    """One ``\\anchor OPT_name`` entry of IPOPT's doxygen option documentation."""
    name = block.split(None, 1)[0]
    kind = re.search(r"this (real|integer|string) option", block)
    if kind is None:
        return None
    lower = upper = None
    rng = re.search(r"The valid range for this \w+ option is (.*?) and its default", block, re.S)
    if rng and rng.group(1).strip() != "unrestricted":
        op = r"(<|&le;)"
        m = re.fullmatch(
            rf"(?:(\S+) {op} )?{re.escape(name)}(?: {op} (\S+))?", rng.group(1).strip()
        )
        if m is None:
            return None
        lower = (_doc_number(m.group(1)), m.group(2) == "<") if m.group(1) else None
        upper = (_doc_number(m.group(4)), m.group(3) == "<") if m.group(4) else None
    choices: tuple[str, ...] = ()
    if "Possible values:" in block:
        rest = block.split("Possible values:", 1)[1].split("</blockquote>")[0]
        inline, _, items = rest.partition("\n")
        found = inline.split(",") if inline.strip() else re.findall(r"^ - ([^:]+):", items, re.M)
        choices = tuple(c.strip().lower() for c in found)
        if "*" in choices:
            choices = ()
    return name, IpoptOption(kind.group(1), lower, upper, choices)


@functools.cache
def ipopt_options() -> Mapping[str, IpoptOption]:
    """The installed IPOPT's options (name -> :class:`IpoptOption`), read once per process.

    IPOPT prints its documented options (``print_options_documentation``) when it solves; a
    one-variable NLP is solved with IPOPT's output (C-level stdout, file descriptor 1) captured
    in a pipe, so nothing reaches the terminal and no file is written. Empty if the list cannot
    be obtained (then IPOPT's own checks remain).
    """
    import casadi as ca

    x = ca.SX.sym("x")
    opts = {
        "ipopt.print_options_documentation": "yes",
        "ipopt.print_options_mode": "doxygen",
        "ipopt.print_advanced_options": "yes",
        "ipopt.print_level": 3,  # the documentation is printed from level 3 on
        "ipopt.max_iter": 0,
        "ipopt.sb": "yes",
        "print_time": False,
    }
    try:
        # IPOPT prints the documentation while the solver is built (its Initialize), to the
        # C-level stdout or, depending on casadi's output routing, through Python's sys.stdout:
        # capture both streams
        python_stream = io.StringIO()

        def build_and_solve() -> None:
            with contextlib.redirect_stdout(python_stream):
                ca.nlpsol("options", "ipopt", {"x": x, "f": x**2}, opts)(x0=1.0)

        text = _captured_stdout(build_and_solve) + python_stream.getvalue()
    except (OSError, RuntimeError):  # pragma: no cover - no IPOPT: IPOPT's own checks remain
        return {}
    entries = (_parse_option_block(b) for b in text.split("\\anchor OPT_")[1:])
    return dict(e for e in entries if e is not None)


def _captured_stdout(call: Callable[[], Any]) -> str:
    """What ``call`` writes to file descriptor 1 (C code included), read through a pipe.

    A reader thread drains the pipe while ``call`` runs (a full pipe would block the writer);
    C's stdio buffers are flushed before descriptor 1 is restored.
    """
    sys.stdout.flush()
    libc = ctypes.CDLL(None)
    read_fd, write_fd = os.pipe()
    saved = os.dup(1)
    chunks: list[bytes] = []

    def drain() -> None:
        while data := os.read(read_fd, 65536):
            chunks.append(data)

    reader = threading.Thread(target=drain, daemon=True)
    reader.start()
    try:
        os.dup2(write_fd, 1)
        os.close(write_fd)
        try:
            call()
        finally:
            libc.fflush(None)
            os.dup2(saved, 1)  # closes the pipe's last write end: the reader sees EOF
    finally:
        os.close(saved)
        reader.join(timeout=10)
        os.close(read_fd)
    return b"".join(chunks).decode("utf-8", errors="replace")


@functools.lru_cache(maxsize=64)
def _ipopt_rejects(name: str, value: Any) -> str | None:
    """For an undocumented name: None if IPOPT accepts the option, else casadi's reason."""
    import casadi as ca

    x = ca.SX.sym("x")
    try:
        ca.nlpsol(
            "probe", "ipopt", {"x": x, "f": x**2}, {f"ipopt.{name}": value, "ipopt.sb": "yes"}
        )
    except RuntimeError as exc:
        return str(exc).strip().splitlines()[-1]
    return None


def ipopt_value(source: str, key: str, name: str, value: Any) -> Any:
    """``value`` checked against IPOPT's option ``name`` (an :class:`InputError` at ``key``)."""
    catalogue = ipopt_options()
    option = catalogue.get(name)
    if option is None:
        reason = _ipopt_rejects(name, value) if catalogue else None
        if reason is None:
            return value  # no list to check against, or an undocumented option IPOPT accepts
        if "No such IPOPT option" not in reason:
            raise InputError(source, key, f"rejected by IPOPT ({reason})")
        hint = difflib.get_close_matches(name, list(catalogue), n=1)
        extra = f" (did you mean {hint[0]!r}?)" if hint else ""
        raise InputError(source, key, f"unknown IPOPT option{extra}")
    if option.kind == "string":
        if not isinstance(value, str):
            raise InputError(source, key, f"must be a string (IPOPT option), got {show(value)}")
        if option.choices and value.lower() not in option.choices:
            hint = difflib.get_close_matches(value.lower(), option.choices, n=1)
            extra = f" (did you mean {hint[0]!r}?)" if hint else ""
            allowed = ", ".join(option.choices)
            raise InputError(source, key, f"must be one of {allowed}; got {value!r}{extra}")
        return value
    if option.kind == "integer":
        if isinstance(value, bool) or not isinstance(value, int):
            raise InputError(source, key, f"must be an integer (IPOPT option), got {show(value)}")
        lo, hi = option.lower, option.upper
        lower = (max(lo[0], _INT32[0]), lo[1]) if lo else (_INT32[0], False)
        upper = (min(hi[0], _INT32[1]), hi[1]) if hi else (_INT32[1], False)
        _check_ipopt_range(source, key, value, float(value), lower, upper)
        return int(value)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(source, key, f"must be a number (IPOPT option), got {show(value)}")
    v = as_float(value)
    if v is None or not math.isfinite(v):
        raise InputError(source, key, f"must be a finite number, got {show(value)}")
    _check_ipopt_range(source, key, value, v, option.lower, option.upper)
    return v


def _check_ipopt_range(
    source: str,
    key: str,
    value: Any,
    v: float,
    lower: tuple[float, bool] | None,
    upper: tuple[float, bool] | None,
) -> None:
    def bound(b: float) -> str:
        return str(int(b)) if float(b).is_integer() and abs(b) < 1e15 else f"{b:g}"

    if lower is not None and not (v > lower[0] if lower[1] else v >= lower[0]):
        op = ">" if lower[1] else ">="
        raise InputError(source, key, f"must be {op} {bound(lower[0])} (IPOPT), got {show(value)}")
    if upper is not None and not (v < upper[0] if upper[1] else v <= upper[0]):
        op = "<" if upper[1] else "<="
        raise InputError(source, key, f"must be {op} {bound(upper[0])} (IPOPT), got {show(value)}")
