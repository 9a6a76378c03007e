"""Shared fixtures."""

from __future__ import annotations

from pathlib import Path

import pytest

from sail_nlp.app.io import read_toml
from sail_nlp.surface.spec import Problem, parse_problem

ROOT = Path(__file__).resolve().parents[1]
PROBE_FILE = ROOT / "problems" / "solar_probe.toml"


@pytest.fixture(scope="session")
def probe_raw() -> dict:
    return read_toml(PROBE_FILE)


@pytest.fixture(scope="session")
def probe(probe_raw: dict) -> Problem:
    return parse_problem(probe_raw, str(PROBE_FILE))
