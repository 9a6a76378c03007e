"""A one-line progress indicator on stderr for long runs (multi-starts, families)."""

from __future__ import annotations

import sys
import time


class ProgressLine:
    """A one-line progress indicator on stderr (only when stderr is a terminal)."""

    def __init__(self, what: str, *, enabled: bool | None = None) -> None:
        self.what = what
        self.enabled = sys.stderr.isatty() if enabled is None else enabled
        self.t0 = time.perf_counter()
        self.shown = False

    def __call__(self, done: int, total: int, best_days: float | None) -> None:
        if not self.enabled:
            return
        best = "-" if best_days is None else f"{best_days:.4f} d"
        elapsed = time.perf_counter() - self.t0
        sys.stderr.write(f"\r{self.what}: {done}/{total}, {elapsed:6.1f} s, best {best}   ")
        sys.stderr.flush()
        self.shown = True

    def close(self) -> None:
        if self.enabled and self.shown:
            sys.stderr.write("\n")
            sys.stderr.flush()


__all__ = ["ProgressLine"]
