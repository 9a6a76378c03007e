"""Checks of what an interrupted or concurrent run left behind: nothing half-written."""

from __future__ import annotations

import csv
import hashlib
import io
import json
import os
from collections.abc import Callable
from pathlib import Path

from fuzzcli.model import MARKER, OK, OWN_ENTRIES, VERIFY_FIGURES, Result

Check = Callable[[Path, list[Result]], list[str]]


def _sha256(path: str | os.PathLike[str]) -> str:
    with open(path, "rb") as fh:
        return hashlib.sha256(fh.read()).hexdigest()


def marker_mismatch(directory: Path) -> str | None:
    """None if ``directory`` is absent or holds exactly the files its marker lists."""
    if not os.path.lexists(directory):
        return None
    try:
        files = json.loads((directory / MARKER).read_text()).get("files")
    except (OSError, ValueError, AttributeError):
        return f"half-written: {directory.name}/ has no readable {MARKER}"
    if files is None:
        return None  # a sweep's directory, written in place
    actual = {}
    for dirpath, _, names in os.walk(directory):
        for name in names:
            rel = os.path.relpath(os.path.join(dirpath, name), directory)
            if rel not in OWN_ENTRIES:
                actual[rel] = _sha256(os.path.join(dirpath, name))
    odd = sorted(k for k in set(files) | set(actual) if files.get(k) != actual.get(k))
    return f"half-written: {directory.name}/ differs from its marker: {odd[:4]}" if odd else None


def sweep_rows(directory: Path) -> tuple[list[str], str | None]:
    """The point keys of ``directory``/results.csv, and what is wrong with the file if anything."""
    path = directory / "results.csv"
    if not path.exists():
        return [], None
    text = path.read_text()
    if text and not text.endswith("\n"):
        return [], "half-written: results.csv ends in a torn row"
    keys = [row["point_key"] for row in csv.DictReader(io.StringIO(text))]
    dup = len(keys) - len(set(keys))
    return keys, f"half-written: results.csv has {dup} duplicated rows" if dup else None


def check_result_dirs(*names: str) -> Check:
    def check(work: Path, results: list[Result]) -> list[str]:
        return [m for n in names if (m := marker_mismatch(work / n))]

    return check


def check_sweep(name: str, points: int | None, status: str | None = None) -> Check:
    """The sweep in ``name`` is whole: rows unique, ``points`` of them, ``status`` recorded."""

    def check(work: Path, results: list[Result]) -> list[str]:
        out = work / name
        keys, problem = sweep_rows(out)
        found = [problem] if problem else []
        if points is not None and len(set(keys)) != points:
            found.append(f"rows: {len(set(keys))} of {points} points in results.csv")
        if status is not None and (out / "sweep.json").exists():
            got = json.loads((out / "sweep.json").read_text()).get("status")
            if got != status:
                found.append(f"half-written: sweep.json status {got!r}, not {status!r}")
        return found

    return check


def check_one_winner(name: str, points: int) -> Check:
    """Two sweeps into one directory: one ran (exit 0), the other was refused (exit 2)."""
    whole = check_sweep(name, points, "complete")

    def check(work: Path, results: list[Result]) -> list[str]:
        codes = sorted(r.rc for r in results)
        found = [] if codes == [0, 2] else [f"lock: exit codes {codes}, expected one 0 and one 2"]
        return found + whole(work, results)

    return check


def check_verify_beside(name: str) -> Check:
    """Verify beside its file: the verification files are the old set or a whole new one."""

    def check(work: Path, results: list[Result]) -> list[str]:
        d = work / name
        found = [m] if (m := marker_mismatch(d)) else []
        figures = [f for f in VERIFY_FIGURES if (d / f).exists()]
        if figures and len(figures) != len(VERIFY_FIGURES):
            found.append(f"half-written: {name}/ has {figures} without the other figure")
        return found

    return check


def check_any_success(name: str) -> Check:
    """Two runs into one directory: at least one succeeded, and the directory is whole."""

    def check(work: Path, results: list[Result]) -> list[str]:
        found = [m] if (m := marker_mismatch(work / name)) else []
        if not any(r.rc in OK for r in results):
            found.append(f"lock: no run succeeded (exit codes {[r.rc for r in results]})")
        if not (work / name / MARKER).exists():
            found.append(f"half-written: {name}/ missing after the runs")
        return found

    return check
