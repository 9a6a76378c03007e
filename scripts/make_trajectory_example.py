"""Write docs/examples/trajectory_example.json: a small valid trajectory in the schema.

50 samples of an exact solution of Eq 1: a sun-facing sail (cone 0, n = r_hat, beta = 0.15) on a
200-day arc of its Keplerian ellipse (mu_eff = mu (1 - beta)) in the x-z plane, starting at
perihelion r0 = 1 AU, theta = 20 deg with the circular speed sqrt(mu/r0). It carries every
optional field (stage, theta, control_law, surface, theta_end), so `sail-nlp verify` exercises
every check on it.

Usage: .venv/bin/python scripts/make_trajectory_example.py
"""

from __future__ import annotations

from pathlib import Path

from sail_nlp.app import io
from sail_nlp.constants import MU_SUN
from sail_nlp.verify import parse_trajectory, sun_facing_kepler_trajectory, verify_trajectory

OUT = Path(__file__).resolve().parents[1] / "docs" / "examples" / "trajectory_example.json"


def main() -> None:
    data = sun_facing_kepler_trajectory(
        beta=0.15, n_samples=50, t_end=200.0, mu=MU_SUN, theta_perihelion_deg=20.0
    )
    data["surface"]["theta"] = data["surface"]["theta"][::6]  # keep the file small
    data["surface"]["r"] = data["surface"]["r"][::6]
    report = verify_trajectory(parse_trajectory(data, str(OUT)))
    if not report.passed:
        raise SystemExit(f"example does not verify: {[c.name for c in report.failed]}")
    io.write_json(OUT, data)
    print(f"wrote {OUT} ({len(data['time'])} samples, verification passed)")


if __name__ == "__main__":
    main()
