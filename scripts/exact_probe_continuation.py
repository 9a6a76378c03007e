"""Exact-dynamics solar probe, 20 -> 80 deg without the sphere: the free-cone chain (docs/exact.md).

Run ``.venv/bin/python scripts/exact_probe_continuation.py [OUT.json]``. Each solve starts from
the previous solution (its dense collocation polynomials as a trajectory guess):

1. problems/exact_solar_probe_80_fixed_cone.toml's start and target, free cone (<= 85 deg, never
   active), guess = the -35.26 deg propagation stopped at the second northward crossing of
   80 deg (147.1 d): 40 Hermite-Simpson + 80 Lobatto-5 intervals (Sundman mesh r^-1.5);
2. the same 80 intervals with ``smooth_final_control`` (the last tilt otherwise jumps by 7 deg
   and the residual of the last interval is 7e-4 of gravity);
3. 120 intervals on a Sundman r^-2.5 mesh, 4. 200 intervals on a Sundman r^-2 mesh
   (the sail is at 83 deg cone near the 0.14 AU perihelion, where the tilt turns fast).

Prints t_f and the independent verifier's checks of every stage; with OUT.json, writes the
summary there (sail_nlp.app.io). About 20 s on a 2-core machine.

``--sphere``: instead, how long the sphere a = R = 0.5 AU can be held from the holdable start of
problems/exact_solar_probe_sphere_holdable.toml, choosing at every instant (RK4, 0.002 TU) the
ideal-sail orientation that satisfies ``d . a = -|v|^2`` with the most braking; stops when no
orientation satisfies it (docs/exact.md: 24.9 d, theta = 27.0 deg).
"""

from __future__ import annotations

import dataclasses as dc
import math
import sys
from pathlib import Path

import numpy as np

from sail_nlp import exact as E
from sail_nlp import verify as V
from sail_nlp.app.io import read_toml, write_json

ROOT = Path(__file__).resolve().parents[1]


def _guess(res: E.ExactResult) -> E.TrajectoryGuess:
    s = res.sample(8)
    return E.TrajectoryGuess(s["time"], s["position"], s["velocity"], s["sail_normal"])


def run() -> list[dict]:
    base = E.config_from_mapping(
        read_toml(ROOT / "problems/exact_solar_probe_80_fixed_cone.toml"), "probe"
    )
    free = E.PhaseSpec(n_intervals=80, cone_max_deg=85.0)
    cfg = dc.replace(
        base,
        phases=(free,),
        smooth_final_control=False,
        max_refinements=0,
    )
    out = []
    res = None
    plan = [
        ("80, HS start", {}),
        ("80, smooth end", {}),
        ("120, Sundman 2.5", dict(n=120, p=2.5)),
        ("200, Sundman 2.0", dict(n=200, p=2.0)),
    ]
    for label, opt in plan:
        if res is None:
            c = cfg
        else:
            n = opt.get("n", 80)
            c = dc.replace(
                cfg,
                phases=(dc.replace(free, n_intervals=n),),
                guess=_guess(res),
                mesh_factors=(1.0,),
                warm_start=True,
                smooth_final_control=True,
                mesh_sundman_power=opt.get("p", 1.5),
            )
        res = E.solve_exact(c)
        row = {
            "stage": label,
            "success": res.success,
            "status": res.status,
            "flight_time_days": res.flight_time_days,
            "n_intervals": int(res.n_intervals[0]),
            "max_residual": res.max_residual,
            "iterations": res.iterations,
        }
        if res.success:
            rep = V.verify_trajectory(V.parse_trajectory(res.trajectory_dict(), label))
            row["verification_passed"] = rep.passed
            row["checks"] = {ch.name: ch.value for ch in rep.checks}
        print(row, flush=True)
        out.append(row)
        if not res.success:
            break
    return out


def sphere_hold_greedy(dt: float = 2e-3, t_max: float = 10.0) -> dict:
    """Greedy sphere-following from the holdable start (canonical units inside)."""
    cfg = E.config_from_mapping(
        read_toml(ROOT / "problems/exact_solar_probe_sphere_holdable.toml"), "sphere"
    )
    beta, c, R = cfg.beta, np.array([0.0, 0.0, cfg.sphere.a]), cfg.sphere.R
    x = E._canonical_initial(cfg)
    al, ka = np.meshgrid(
        np.radians(np.linspace(0.0, 89.5, 400)), np.radians(np.arange(360.0)), indexing="ij"
    )

    def acc(x: np.ndarray) -> np.ndarray | None:
        r, v = x[:3], x[3:]
        rn = np.linalg.norm(r)
        rh, d = r / rn, r - c
        e1 = np.cross(rh, d)
        e1 = e1 / np.linalg.norm(e1)
        e2 = np.cross(rh, e1)
        n = np.cos(al)[..., None] * rh + np.sin(al)[..., None] * (
            np.cos(ka)[..., None] * e1 + np.sin(ka)[..., None] * e2
        )
        sail = beta / rn**2 * np.cos(al)[..., None] ** 2 * n
        g = -r / rn**3
        h = (sail + g) @ d + v @ v  # d . a + |v|^2, must vanish
        ii, jj = np.nonzero(np.sign(h[:-1]) * np.sign(h[1:]) <= 0)
        if ii.size == 0:
            return None
        w = (h[ii, jj] / (h[ii, jj] - h[ii + 1, jj]))[:, None]
        sc = sail[ii, jj] * (1 - w) + sail[ii + 1, jj] * w
        return np.concatenate([v, g + sc[np.argmax(-(sc @ v))]])

    t = 0.0
    while t < t_max:
        k1 = acc(x)
        k2 = None if k1 is None else acc(x + dt / 2 * k1)
        k3 = None if k2 is None else acc(x + dt / 2 * k2)
        k4 = None if k3 is None else acc(x + dt * k3)
        if k4 is None:
            break
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        t += dt
        d = x[:3] - c
        d *= R / np.linalg.norm(d)
        x[:3] = c + d
        x[3:] -= (x[3:] @ d) / R**2 * d
    rn = float(np.linalg.norm(x[:3]))
    return {
        "held_days": t / math.sqrt(cfg.mu),
        "r_au": rn,
        "theta_deg": math.degrees(math.acos(x[2] / rn)),
    }


if __name__ == "__main__":
    if "--sphere" in sys.argv:
        print(sphere_hold_greedy())
        sys.exit(0)
    rows = run()
    if len(sys.argv) > 1:
        write_json(sys.argv[1], {"rows": rows})
