"""The paper's semi-analytic trajectory on the displaced sphere (Eqs 9-11, 17, 20), in NumPy.

The exact-dynamics solver uses it for its ``semi_analytic_sphere`` start and its
``semi_analytic`` guess; it is a self-contained NumPy re-implementation (the surface model's
CasADi code is not used), so the two models can be compared.
"""

from __future__ import annotations

import math

import numpy as np


def semi_analytic_sphere_periodic(
    theta_start_deg: float,
    theta_end_deg: float,
    k: float,
    cone_deg: float,
    beta: float,
    mu: float,
    a: float = 0.5,
    R: float = 0.5,
    n_grid: int = 40001,
) -> dict[str, np.ndarray]:
    """The paper's single-stage periodic-law trajectory (law started at the pole) on a sphere.

    Upper root r(theta) of Eq 14 (Eq 17) with G(theta) of Eq 16; control Eq 20 with the sign of
    sin(alpha) (NOTES: n_theta = sin(alpha) sin(k theta), n_phi = sin(alpha) cos(k theta),
    n_r = cos(alpha)); theta-dot from Eq 9, r-dot = r G theta-dot (Eq 3), phi-dot from Eq 11. The
    inner integrals run from the pole (theta_0 = 0) and are cumulative (NOTES, O(N) structure).

    Returns ``theta`` (rad), ``time`` (days, 0 at ``theta_start_deg``), ``position``,
    ``velocity`` (AU, AU/day, phi = 0 at the start), ``sail_normal``, and ``time_from_pole``
    (days from theta = 0 to each sample, Eq 12).
    """
    al = math.radians(cone_deg)
    nr, sa = math.cos(al), math.sin(al)
    th_s, th_e = math.radians(theta_start_deg), math.radians(theta_end_deg)
    th = np.linspace(0.0, th_e, n_grid)
    sq = np.sqrt(R**2 - a**2 * np.sin(th) ** 2)
    r = a * np.cos(th) + sq
    G = -a * np.sin(th) / sq
    n_th = sa * np.sin(k * th)
    n_ph = sa * np.cos(k * th)

    def cum(y: np.ndarray) -> np.ndarray:
        return np.concatenate([[0.0], np.cumsum(0.5 * (y[1:] + y[:-1]) * np.diff(th))])

    C = cum(n_th * G * np.cos(th))
    S = cum(n_th * G * np.sin(th))
    A = cum(n_ph * G)
    D = 2 * n_th + np.cos(th) * C + np.sin(th) * S
    with np.errstate(divide="ignore", invalid="ignore"):
        thdot = np.sqrt(beta * mu * nr**2 * D / (r**3 * G))
        # pole limit of Eq 9: D/G -> -2 sin(alpha) k / a * R ... take the first interior value
        thdot[0] = thdot[1]
        phdot = thdot * (2 * n_ph + A) / (np.sin(th) * D)
    dt = 1.0 / thdot
    t_pole = cum(dt)
    sel = th >= th_s
    # exact start sample by linear interpolation of everything at th_s
    thq = np.concatenate([[th_s], th[sel][th[sel] > th_s]])

    def at(y: np.ndarray) -> np.ndarray:
        return np.interp(thq, th, y)

    rq, Gq, tdq, pdq = at(r), at(G), at(thdot), at(phdot)
    nthq, nphq = sa * np.sin(k * thq), sa * np.cos(k * thq)
    tq = at(t_pole)
    # phi by trapezoid of phi' = phidot / thetadot from the start
    dphi = pdq / tdq
    phi = np.concatenate([[0.0], np.cumsum(0.5 * (dphi[1:] + dphi[:-1]) * np.diff(thq))])
    st, ct, sp, cp = np.sin(thq), np.cos(thq), np.sin(phi), np.cos(phi)
    rh = np.column_stack([st * cp, st * sp, ct])
    thh = np.column_stack([ct * cp, ct * sp, -st])
    phh = np.column_stack([-sp, cp, np.zeros_like(sp)])
    pos = rq[:, None] * rh
    vel = (rq * Gq * tdq)[:, None] * rh + (rq * tdq)[:, None] * thh
    vel += (rq * st * pdq)[:, None] * phh
    nvec = nr * rh + nthq[:, None] * thh + nphq[:, None] * phh
    return {
        "theta": thq,
        "time": tq - tq[0],
        "time_from_pole": tq,
        "position": pos,
        "velocity": vel,
        "sail_normal": nvec,
    }
