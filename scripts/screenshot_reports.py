"""Screenshot the HTML reports of ``sail-nlp run`` and ``sail-nlp ocp`` in headless Chromium.

Issue 13's "Done when": the report of ``sail-nlp run problems/fig5_6_probe_optima.toml`` and of
one ``ocp`` result (problems/exact_kelley_earth_mars.toml), rendered as a reader sees them.
Writes into ``--out``: ``run/`` and ``ocp/`` (the two output directories) and
``run_report.png`` and ``ocp_report.png``. Needs Debian's ``chromium`` package
(``apt-get install chromium``).

Usage::

    .venv/bin/python scripts/screenshot_reports.py --out DIR [--quick] [--height 2400]

``run`` exits 1 on the probe optima (they fail the independent verification of Eq 1:
docs/figures.md): that is a result, not an error of this script; exit code 2 or a missing
report.html is.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RUN_FILE = ROOT / "problems" / "fig5_6_probe_optima.toml"
OCP_FILE = ROOT / "problems" / "exact_kelley_earth_mars.toml"


def _sail_nlp(args: list[str]) -> None:
    """Run ``python -m sail_nlp ARGS``; a result (exit 0 or 1) is fine, bad input (2) is not."""
    done = subprocess.run([sys.executable, "-m", "sail_nlp", *args], cwd=ROOT, check=False)
    if done.returncode not in (0, 1):
        raise SystemExit(f"sail-nlp {' '.join(args)} exited {done.returncode}")


def chromium_binary() -> str | None:
    """Path of the Chromium executable, or None."""
    return shutil.which("chromium") or shutil.which("chromium-browser")


def screenshot(html: Path, png: Path, width: int, height: int) -> None:
    """Render ``html`` in headless Chromium and save a ``width`` x ``height`` PNG."""
    browser = chromium_binary()
    if browser is None:
        raise SystemExit("no chromium on PATH (Debian: apt-get install chromium)")
    with tempfile.TemporaryDirectory(prefix="chromium-profile-") as profile:
        cmd = [
            browser,
            "--headless",
            "--no-sandbox",  # runs as root in the container
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--hide-scrollbars",
            f"--user-data-dir={profile}",
            f"--screenshot={png}",
            f"--window-size={width},{height}",
            html.resolve().as_uri(),
        ]
        subprocess.run(cmd, check=True, capture_output=True, timeout=300)
    if not png.is_file():
        raise SystemExit(f"chromium wrote no {png}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", required=True, help="directory for the runs and the PNGs")
    parser.add_argument("--quick", action="store_true", help="`run --quick` (smoke run)")
    parser.add_argument("--width", type=int, default=1280)
    parser.add_argument("--height", type=int, default=2400)
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    _sail_nlp(["run", str(RUN_FILE), "--out", str(out / "run"), *(["--quick"] * args.quick)])
    _sail_nlp(["ocp", str(OCP_FILE), "--out", str(out / "ocp")])
    for name in ("run", "ocp"):
        html = out / name / "report.html"
        if not html.is_file():
            raise SystemExit(f"no {html}")
        png = out / f"{name}_report.png"
        screenshot(html, png, args.width, args.height)
        print(f"wrote {png}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
