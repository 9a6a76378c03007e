"""Names with units for the problem-file keys that figures put on their axes.

A sweep or a family varies a key such as ``surface.rho_au``; its axis says "cylinder radius rho
[AU]". Known keys have a name and a symbol; any other key keeps its last part and takes the unit
its suffix states (``_au``, ``_deg``, ``_days``), as docs/problem-files.md names them.
"""

from __future__ import annotations

import re

#: key -> (what it is, symbol, unit); "-" is a dimensionless number (docs/problem-files.md).
PARAMETERS: dict[str, tuple[str, str, str]] = {
    "sail.beta": ("lightness number", "beta", "-"),
    "sail.cone_angle_deg": ("cone angle", "alpha", "deg"),
    "surface.rho_au": ("cylinder radius", "rho", "AU"),
    "surface.a_au": ("sphere centre height", "a", "AU"),
    "surface.radius_au": ("sphere radius", "R", "AU"),
    "trajectory.theta_start_deg": ("start polar angle", "theta_0", "deg"),
    "trajectory.theta_end_deg": ("end polar angle", "theta_f", "deg"),
    "control.stages": ("number of stages", "stages", "-"),
    "control.k_guess": ("periodic-law k", "k", "-"),
    "control.k_min": ("lower bound on k", "k_min", "-"),
    "control.k_max": ("upper bound on k", "k_max", "-"),
    "control.clock_angle_guess_deg": ("clock angle", "delta_0", "deg"),
    "quadrature.nodes_per_stage": ("Gauss-Legendre nodes per stage", "N", "-"),
    "optimization.min_stage_width_deg": ("minimum stage width", "", "deg"),
}
_SUFFIX_UNITS = {"_au": "AU", "_deg": "deg", "_days": "days"}
_HAS_UNIT = re.compile(r"[\[(][^\[\]()]+[\])]\s*$")


def _describe(path: str) -> tuple[str, str, str]:
    if path in PARAMETERS:
        return PARAMETERS[path]
    name = path.rsplit(".", 1)[-1]
    for suffix, unit in _SUFFIX_UNITS.items():
        if name.endswith(suffix):
            return "", name[: -len(suffix)], unit
    return "", name, "as in the problem file"


def parameter_label(path: str) -> str:
    """Axis label of a problem-file key: ``"surface.rho_au"`` -> ``"cylinder radius rho [AU]"``."""
    what, symbol, unit = _describe(path)
    name = " ".join(x for x in (what, symbol) if x)
    return f"{name} [{unit}]"


def parameter_value(path: str, value: float) -> str:
    """Legend text of one value: ``"sail.beta"``, 0.1 -> ``"beta = 0.1"``; with its unit."""
    what, symbol, unit = _describe(path)
    unit_text = "" if unit in ("-", "as in the problem file") else f" {unit}"
    return f"{symbol or what} = {value:g}{unit_text}"


def axis_label(label: str, path: str | None = None) -> str:
    """``label`` if it states a unit; else the name of ``path`` (the key it stands for).

    A family's label defaults to its key (docs/problem-files.md, ``[family] label``): that key
    becomes :func:`parameter_label`; a label of its own without a unit takes the key's unit.
    """
    if _HAS_UNIT.search(label) or path is None:
        return label
    if label == path:
        return parameter_label(path)
    return f"{label} [{_describe(path)[2]}]"


__all__ = ["PARAMETERS", "axis_label", "parameter_label", "parameter_value"]
