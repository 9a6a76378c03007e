"""The verifier's result: every check with its verdict, and the arrays the plots draw."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from sail_nlp.verify.dynamics import FloatArray
from sail_nlp.verify.propagation import Propagation
from sail_nlp.verify.thresholds import VerificationThresholds

REPORT_SCHEMA = "sail_nlp.verification/1"


@dataclass(frozen=True)
class Check:
    """One verification check: ``passed`` means ``value`` is on the right side of ``threshold``.

    ``decides`` is False for checks reported without deciding the verdict (Eq 8).
    """

    name: str
    value: float
    threshold: float
    passed: bool
    unit: str
    detail: str
    decides: bool = True


@dataclass(frozen=True, eq=False)
class VerificationReport:
    """Result of :func:`verify_trajectory`.

    ``passed`` is True when every deciding check passed. The arrays (per sample unless noted)
    serve the plots: ``eom_residual`` and ``position_velocity_residual`` (relative),
    ``propagation`` / ``stage_propagation`` (time-interpolated control) and ``law_propagation``
    / ``law_stage_propagation`` (control law fed back; None without a law).
    """

    passed: bool
    checks: tuple[Check, ...]
    skipped: tuple[tuple[str, str], ...]
    thresholds: VerificationThresholds
    time: FloatArray
    stage: np.ndarray
    position: FloatArray
    theta: FloatArray
    eom_residual: FloatArray
    position_velocity_residual: FloatArray
    theta_dot_squared: FloatArray
    propagation: Propagation
    stage_propagation: Propagation
    law_propagation: Propagation | None
    law_stage_propagation: Propagation | None
    transitions: tuple[dict[str, float], ...]
    lrl_j: tuple[dict[str, Any], ...]
    theta_end_times: dict[str, float] = field(default_factory=dict)
    source: str | None = None
    origin: str = ""

    @property
    def failed(self) -> tuple[Check, ...]:
        """Deciding checks that failed."""
        return tuple(c for c in self.checks if c.decides and not c.passed)

    def summary(self) -> dict[str, Any]:
        """Small JSON-ready dict for embedding in ``solution.json``."""
        return {
            "schema": REPORT_SCHEMA,
            "passed": self.passed,
            "failed_checks": [c.name for c in self.failed],
            "checks": {
                c.name: {"value": c.value, "threshold": c.threshold, "passed": c.passed}
                for c in self.checks
            },
        }

    def to_dict(self) -> dict[str, Any]:
        """Every number of the report, JSON-ready (lists and floats; inf/NaN left to the writer)."""

        def prop(p: Propagation | None) -> dict[str, Any] | None:
            if p is None:
                return None
            return {
                "success": p.success,
                "message": p.message,
                "theta_end_time": p.theta_end_time,
                "position": p.position.tolist(),
                "deviation_au": p.deviation.tolist(),
            }

        return {
            "schema": REPORT_SCHEMA,
            "passed": self.passed,
            "source": self.source,
            "origin": self.origin,
            "checks": [asdict(c) for c in self.checks],
            "skipped": [{"name": n, "reason": r} for n, r in self.skipped],
            "thresholds": asdict(self.thresholds),
            "transitions": list(self.transitions),
            "lrl_j": list(self.lrl_j),
            "theta_end_times": dict(self.theta_end_times),
            "samples": {
                "time": self.time.tolist(),
                "stage": self.stage.tolist(),
                "theta": self.theta.tolist(),
                "eom_residual": self.eom_residual.tolist(),
                "position_velocity_residual": self.position_velocity_residual.tolist(),
                "theta_dot_squared": self.theta_dot_squared.tolist(),
            },
            "propagation": prop(self.propagation),
            "stage_propagation": prop(self.stage_propagation),
            "law_propagation": prop(self.law_propagation),
            "law_stage_propagation": prop(self.law_stage_propagation),
        }
