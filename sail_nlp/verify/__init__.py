"""Independent verification of a trajectory against the equation of motion (Eq 1).

The paper derives its trajectories from a generalized Laplace-Runge-Lenz vector and never
integrates Eq 1 itself. This module checks, with NumPy/SciPy only and no code shared with the
CasADi model, whether a trajectory in the ``sail_nlp.trajectory/1`` schema
(docs/trajectory-schema.md) satisfies Eq 1 with the ideal-sail force along the sail normal
(NOTES item 1)::

    a = -mu/r^2 r_hat + beta mu/r^2 (n . r_hat)^2 n        (inertial Cartesian)

Checks (see :class:`VerificationThresholds` for the defaults):

a. *Equation-of-motion residual*: the acceleration implied by the samples' own velocities
   (a high-order finite-difference derivative inside each stage) against Eq 1 at the same points,
   relative to the local solar gravity ``mu/r^2``; and position-velocity consistency.
b. *Re-propagation* with ``solve_ivp`` (DOP853) from the initial state, with the control either
   interpolated in time from the samples or fed back from the propagated state through the
   ``control_law``; whole trajectory and restarted at every stage.
c. *Conditions of the surface constraint approach*: Eq 8 (J >= 0) at each stage start,
   theta-dot^2 > 0 along the path, and the velocity/position jumps at stage transitions.

Only checks that test Eq 1 (or the physical continuity of the motion) decide the verdict; Eq 8 is
the paper's own condition and is reported without deciding it (an exact solution of Eq 1, the
logarithmic spiral, violates it; see tests/test_verify.py).

Modules, in the order the data flows:

- :mod:`~sail_nlp.verify.schema`: the trajectory file (``parse_trajectory``, ``Trajectory``);
- :mod:`~sail_nlp.verify.laws`: its control law and constraint surface (Eqs 2, 3, 8, 20);
- :mod:`~sail_nlp.verify.thresholds`: the ``[verification]`` table;
- :mod:`~sail_nlp.verify.dynamics` and :mod:`~sail_nlp.verify.differences`: Eq 1, the polar
  angle, and finite-difference derivatives of the samples;
- :mod:`~sail_nlp.verify.propagation`: re-propagation with ``solve_ivp``;
- :mod:`~sail_nlp.verify.checks`: the checks and ``verify_trajectory``;
- :mod:`~sail_nlp.verify.report` and :mod:`~sail_nlp.verify.render`: the result and its Markdown;
- :mod:`~sail_nlp.verify.reference`: exact solutions of Eq 1 that validate the verifier.
"""

from sail_nlp.verify.checks import verify_trajectory
from sail_nlp.verify.differences import (
    fornberg_weights,
    stage_derivative,
)
from sail_nlp.verify.dynamics import (
    eq1_acceleration,
    polar_angle,
    theta_dot,
)
from sail_nlp.verify.laws import (
    ControlLaw,
    LawStage,
    Surface,
    law_normal,
    lrl_j,
)
from sail_nlp.verify.propagation import (
    Propagation,
    given_theta_time,
    propagate_control_law,
    propagate_time_control,
)
from sail_nlp.verify.reference import (
    log_spiral_parameters,
    log_spiral_trajectory,
    solve_kepler,
    sun_facing_kepler_trajectory,
)
from sail_nlp.verify.render import render_markdown
from sail_nlp.verify.report import (
    REPORT_SCHEMA,
    Check,
    VerificationReport,
)
from sail_nlp.verify.schema import (
    NORMAL_TOL,
    SCHEMA,
    THETA_TOL,
    Trajectory,
    parse_trajectory,
)
from sail_nlp.verify.thresholds import VerificationThresholds

__all__ = [
    "NORMAL_TOL",
    "REPORT_SCHEMA",
    "SCHEMA",
    "THETA_TOL",
    "Check",
    "ControlLaw",
    "LawStage",
    "Propagation",
    "Surface",
    "Trajectory",
    "VerificationReport",
    "VerificationThresholds",
    "eq1_acceleration",
    "fornberg_weights",
    "given_theta_time",
    "law_normal",
    "log_spiral_parameters",
    "log_spiral_trajectory",
    "lrl_j",
    "parse_trajectory",
    "polar_angle",
    "propagate_control_law",
    "propagate_time_control",
    "render_markdown",
    "solve_kepler",
    "stage_derivative",
    "sun_facing_kepler_trajectory",
    "theta_dot",
    "verify_trajectory",
]
