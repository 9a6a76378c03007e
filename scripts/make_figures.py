"""Regenerate every paper figure (Garrido & Esguerra 2023, Figs 3-8) into docs/figures/.

Each paper case is a problem file in problems/ (fig3_constant_clock.toml, fig4_periodic.toml,
fig5_6_probe_optima.toml). This script runs each through :mod:`sail_nlp.app.run` (the full
report of each goes to ``runs/paper/<name>/``) and draws the figures of docs/figures.md from
the results with :mod:`sail_nlp.app.plots`, written by :mod:`sail_nlp.app.io`. It also writes
docs/figures/numbers.json with the numbers quoted in docs/figures.md.

Usage::

    .venv/bin/python scripts/make_figures.py [--quick] [--runs DIR] [--out DIR]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from sail_nlp.app import io, plots
from sail_nlp.app.outcome import MemberOutcome, legend_label
from sail_nlp.app.run import write_run
from sail_nlp.app.runfile import load_run_file

ROOT = Path(__file__).resolve().parents[1]


def _numbers(outcomes: list[MemberOutcome]) -> list[dict]:
    return [
        {
            "value": o.value,
            "status": o.status,
            "flight_time_days": o.flight_time_days,
            "quadrature_error_days": o.quadrature_error_days,
            "theta_exists_deg": o.theta_exists_deg,
            "theta_clock_limit_deg": o.theta_clock_limit_deg,
            "theta_drawn_deg": o.theta_drawn_deg,
            "controls": [s.get("control") for s in o.stages],
            "transitions_deg": [s["theta_start_deg"] for s in o.stages[1:]],
            "verification_passed": o.verified,
        }
        for o in outcomes
    ]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="low resolution (smoke run)")
    parser.add_argument("--runs", default=str(ROOT / "runs" / "paper"), help="report dirs")
    parser.add_argument("--out", default=str(ROOT / "docs" / "figures"), help="figure dir")
    args = parser.parse_args(argv)
    out = Path(args.out)
    numbers: dict[str, object] = {"quick": args.quick}
    results: dict[str, tuple] = {}
    for name in ("fig3_constant_clock", "fig4_periodic", "fig5_6_probe_optima"):
        t0 = time.perf_counter()
        run_file = load_run_file(str(ROOT / "problems" / f"{name}.toml"), quick=args.quick)
        outcomes = write_run(run_file, Path(args.runs) / name, quick=args.quick)
        fam = run_file.family
        labels = [legend_label(fam.label, o.value) for o in outcomes]
        trajs = [o.trajectory for o in outcomes]
        results[name] = (run_file, outcomes, labels, trajs)
        numbers[name] = _numbers(outcomes)
        print(
            f"{name}: {len(outcomes)} members in {time.perf_counter() - t0:.1f} s", file=sys.stderr
        )

    def save(fig: object, file: str) -> None:
        io.save_figure(fig, out / file)
        print(f"wrote {out / file}", file=sys.stderr)

    run_file, outcomes, labels, trajs = results["fig3_constant_clock"]
    save(
        plots.plot_trajectories_3d(trajs, labels, title="Constant clock angle (cf. paper Fig 3)"),
        "fig3_constant_clock.png",
    )
    save(
        plots.plot_trajectory_panels(
            trajs, labels, ncols=4, title="Constant clock angle, one panel per delta_0"
        ),
        "fig3_panels.png",
    )
    save(
        plots.plot_family_flight_time(
            [o.value for o in outcomes],
            [o.flight_time_days for o in outcomes],
            run_file.family.label,
            parameter=run_file.family.parameter,
            title="Flight time from the pole to theta = 179 deg",
        ),
        "fig3_flight_time.png",
    )

    run_file, outcomes, labels, trajs = results["fig4_periodic"]
    save(
        plots.plot_trajectory_panels(
            trajs, labels, ncols=3, title="Periodic n_theta, Eq 20 (cf. paper Figs 4a-f)"
        ),
        "fig4_periodic.png",
    )
    save(
        plots.plot_family_flight_time(
            [o.value for o in outcomes],
            [o.flight_time_days for o in outcomes],
            run_file.family.label,
            parameter=run_file.family.parameter,
            theta_end_deg=[o.theta_drawn_deg for o in outcomes],
            title="Periodic n_theta: flight time and where each trajectory is drawn to",
        ),
        "fig4_flight_time.png",
    )

    run_file, outcomes, labels, trajs = results["fig5_6_probe_optima"]
    save(
        plots.plot_trajectories_3d(
            trajs[:2], labels[:2], title="Optimal 1- and 2-stage probe (cf. paper Fig 5)"
        ),
        "fig5_probe_1_2_stages.png",
    )
    save(
        plots.plot_trajectories_3d(
            trajs[2:], labels[2:], title="Optimal 3- and 4-stage probe (cf. paper Fig 6)"
        ),
        "fig6_probe_3_4_stages.png",
    )
    save(
        plots.plot_velocity_profiles(
            trajs, labels, title="Velocity components of the optimal probes (cf. paper Fig 7)"
        ),
        "fig7_velocity_profiles.png",
    )
    save(
        plots.plot_velocity_components(
            trajs, labels, title="Velocity components by stage count (cf. paper Fig 8)"
        ),
        "fig8_velocity_components.png",
    )
    save(
        plots.plot_coordinates(trajs, labels, title="Optimal probes: r, theta, phi against time"),
        "probe_coordinates.png",
    )
    io.write_json(out / "numbers.json", numbers)
    return 0


if __name__ == "__main__":
    sys.exit(main())
