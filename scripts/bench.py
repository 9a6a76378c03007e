#!/usr/bin/env python
"""Benchmark sail_nlp (CasADi + IPOPT) against the paper's own SciPy method (issue 6).

One process, one run, everything side by side on the solar probe of Section 4 (1 to 4 stages,
k <= 1.72659908, the bound inferred from Table 1):

1. **Optimisation.** (a) the SciPy baseline of :mod:`sail_nlp.surface.baseline` (Brent for one stage,
   trust-constr with finite differences for several, nested ``quad`` for Eq 12) and (b) sail_nlp
   with IPOPT from the same start: wall time (median, min, max of ``--repeats``), flight time,
   function evaluations, the time ratio, and whether sail_nlp's flight time is equal or better
   to 1e-6 d.
2. **Cost of one flight-time evaluation** (Eq 22) at equal accuracy: the adaptive SciPy
   evaluations (nested ``quad``; ``solve_ivp`` of the cumulative-integral ODE) at a ladder of
   tolerances against the Gauss-Legendre quadrature of sail_nlp at N nodes per stage, all measured
   against a tight reference; ours as one call and batched (``Function.map`` over 1000 designs).
3. **Scaling**: solve time (and time per IPOPT iteration) against quadrature nodes per stage
   (N = 10..320) and against the number of stages (1..32), each with a growth exponent fitted by
   log-log least squares, for today's transcription (MX graph, composite elements) and for the
   original one (dense N x N rule on an SX graph), side by side.
4. **CasADi build time** apart from solve time, and **peak memory** (tracemalloc for Python
   allocations; ``ru_maxrss`` of a fresh process that only builds one NLP, since RSS never falls).
5. **The command line**: ``sail-nlp solve problems/solar_probe.toml --stages 4`` from process
   start to solution.json, with and without ``--no-verify`` (subprocess, median of repeats), and
   IPOPT's own time from solution.json.

The machine this was written on has 2 cores shared with other work: expect timing noise, and
read the min of the repeats as the least disturbed number. Nothing here is asserted: no test
depends on a time.

Usage::

    python scripts/bench.py               # full run, human-readable (about 5 minutes)
    python scripts/bench.py --quick       # smoke run (under a minute)
    python scripts/bench.py --json        # JSON on stdout (sail_nlp.app.io.dumps_json)
    python scripts/bench.py --figure docs/figures/benchmarks_scaling.png
"""

from __future__ import annotations

import argparse
import copy
import gc
import math
import platform
import resource
import statistics
import sys
import time
import tracemalloc
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
import scipy

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # run from a checkout without installing
    sys.path.insert(0, str(ROOT))

from sail_nlp.surface import baseline  # noqa: E402
from sail_nlp.surface.baseline import PAPER_K_MAX, BaselineProblem, flight_time  # noqa: E402

PROBLEM_FILE = ROOT / "problems" / "solar_probe.toml"

# Table 1 of the paper (flight times, days), for the side-by-side column only.
PAPER_TABLE_1_DAYS = {1: 157.83, 2: 144.34, 3: 142.18, 4: 140.95}


# --- measurement helpers ----------------------------------------------------------------------


@dataclass(frozen=True)
class Timing:
    """Wall-clock statistics of repeated runs, seconds."""

    median_s: float
    min_s: float
    max_s: float
    repeats: int


def timed(fn: Callable[[], Any], repeats: int) -> tuple[Timing, Any]:
    """Run ``fn`` ``repeats`` times; return the timing and the last result."""
    times = []
    out = None
    for _ in range(max(1, repeats)):
        gc.collect()
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return Timing(statistics.median(times), min(times), max(times), len(times)), out


def per_call_time(fn: Callable[[], Any], min_time_s: float = 0.05, repeats: int = 5) -> float:
    """Median over ``repeats`` blocks of the mean time per call (blocks of >= ``min_time_s``)."""
    t0 = time.perf_counter()
    fn()
    once = max(time.perf_counter() - t0, 1e-7)
    loops = max(1, int(min_time_s / once))
    samples = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(loops):
            fn()
        samples.append((time.perf_counter() - t0) / loops)
    return statistics.median(samples)


def round_robin(
    fns: dict[str, Callable[[], Any]], repeats: int = 5, min_time_s: float = 0.05
) -> dict[str, Any]:
    """Per-call times of several functions measured in alternating blocks (A B C A B C ...).

    On a shared machine the load changes within seconds; alternating the blocks lets every
    function see the same load, and the per-round ratios to the first function (its time over
    each other's) are fair even when the absolute times drift.
    """
    loops = {}
    for name, fn in fns.items():
        t0 = time.perf_counter()
        fn()
        loops[name] = max(1, int(min_time_s / max(time.perf_counter() - t0, 1e-7)))
    samples: dict[str, list[float]] = {name: [] for name in fns}
    for _ in range(repeats):
        for name, fn in fns.items():
            t0 = time.perf_counter()
            for _ in range(loops[name]):
                fn()
            samples[name].append((time.perf_counter() - t0) / loops[name])
    first = next(iter(fns))
    ratios = {
        name: [a / b for a, b in zip(samples[first], samples[name])]
        for name in fns
        if name != first
    }
    return {
        "per_call_s": {name: statistics.median(v) for name, v in samples.items()},
        "spread": {name: [min(v), max(v)] for name, v in samples.items()},
        "ratio_to_first": {
            name: {"median": statistics.median(r), "min": min(r), "max": max(r)}
            for name, r in ratios.items()
        },
    }


def fit_exponent(xs: Sequence[float], ys: Sequence[float]) -> float:
    """Slope p of ``log y = p log x + c`` by least squares (the growth exponent)."""
    x, y = np.log(np.asarray(xs, float)), np.log(np.asarray(ys, float))
    if x.size < 2:
        return math.nan
    return float(np.polyfit(x, y, 1)[0])


def max_rss_mb() -> float:
    """Peak resident set size of this process so far, MiB (Linux reports KiB)."""
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return rss / 1024.0 if sys.platform != "darwin" else rss / 2**20


def traced_peak(fn: Callable[[], Any]) -> tuple[float, Any]:
    """Peak Python-heap allocation (MiB) of one call of ``fn`` (tracemalloc; not C++ heaps)."""
    tracemalloc.start()
    tracemalloc.reset_peak()
    try:
        out = fn()
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    return peak / 2**20, out


def equal_spacing_start(n_stages: int, k_guess: float, theta_end_deg: float = 80.0) -> list[float]:
    """The common starting point of both optimisers: every k = k_guess, equal stages."""
    return [k_guess] * n_stages + list(
        np.radians(np.linspace(0.0, theta_end_deg, n_stages + 1)[1:-1])
    )


# --- (a) the SciPy baseline -------------------------------------------------------------------


def baseline_optimize(
    problem: BaselineProblem,
    n_stages: int,
    k_bounds: tuple[float, float],
    k_guess: float,
    min_width_rad: float,
    method: baseline.Method = "quad",
) -> baseline.BaselineResult:
    """The paper's optimiser for ``n_stages`` (Brent for one, trust-constr for more)."""
    if n_stages == 1:
        return baseline.optimize_single_stage(problem, k_bounds, method=method)
    return baseline.optimize_multistage(
        problem,
        n_stages,
        k_bounds,
        x0=equal_spacing_start(n_stages, k_guess, math.degrees(problem.theta_end)),
        min_stage_width=min_width_rad,
        method=method,
    )


def baseline_eval_ladder(
    problem: BaselineProblem, ks: Sequence[float], transitions: Sequence[float], quick: bool
) -> dict[str, Any]:
    """Error and time per call of the adaptive SciPy evaluations of Eq 22 over tolerances."""
    # Reference: solve_ivp (DOP853) at 1e-13, an algorithm independent of quad's Gauss-Kronrod
    # rule (quad at any epsrel >= 1e-12 accepts its first 21-point rule here, so a quad reference
    # would only measure quad against itself). The quad-ivp spread bounds the reference's error.
    ref = flight_time(problem, ks, transitions, epsrel=1e-13, method="ivp")
    ref_quad = flight_time(problem, ks, transitions, epsrel=1e-13, method="quad", limit=1000)
    tols = (
        [1e-4, 1e-6, 1e-8, 1e-10]
        if quick
        else [1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-11, 1e-12]
    )
    rows = []
    for method in ("quad", "ivp"):
        for eps in tols:
            ft = flight_time(problem, ks, transitions, epsrel=eps, method=method)

            def call(eps: float = eps, method: str = method) -> None:
                flight_time(problem, ks, transitions, epsrel=eps, method=method)  # type: ignore[arg-type]

            rows.append(
                {
                    "method": f"scipy-{method}",
                    "epsrel": eps,
                    "rel_error": abs(ft.total_days - ref.total_days) / ref.total_days,
                    "n_evaluations": ft.n_evaluations,
                    "time_per_call_s": per_call_time(
                        call, 0.02 if quick else 0.1, 3 if quick else 5
                    ),
                }
            )
    return {
        "reference_days": ref.total_days,
        "reference_method": "scipy-ivp epsrel 1e-13",
        "reference_spread_rel": abs(ref_quad.total_days - ref.total_days) / ref.total_days,
        "rows": rows,
    }


# --- (b) sail_nlp: adapter to the CasADi/IPOPT core -------------------------------------------

#: The transcription before issue 6 item 3: one dense N x N rule per stage on an SX graph.
ORIGINAL = {"graph": "SX", "nodes_per_element": None}


class Core:
    """Thin adapter to the sail_nlp core; every sail_nlp measurement below goes through it.

    Two ways of timing sail_nlp, both from the baseline's start (every k = ``k_guess``, equal
    stage widths, no random starts):

    * :meth:`solve` is one IPOPT solve of the core's NLP (``sail_nlp.surface.transcription``) with the
      core's own bounds and lifted-q guess (``sail_nlp.surface.solve._bounds`` / ``_lifted_guess``):
      the like-for-like counterpart of one SciPy optimiser run.
    * :meth:`solve_public` is ``sail_nlp.surface.solve.solve`` end to end: the same IPOPT solve plus
      the core's post-processing (2N-node error estimate, dense trajectory).

    Build time (CasADi graph, derivatives and ``nlpsol``) is measured on a fresh transcription,
    apart from solve time. ``variant`` selects the transcription: ``{}`` is today's default
    (MX graph, composite elements of ``DEFAULT_NODES_PER_ELEMENT``), :data:`ORIGINAL` the one
    before (dense SX).
    """

    def __init__(self, problem_file: Path) -> None:
        from sail_nlp.app import io
        from sail_nlp.surface import solve, spec, transcription

        self.tr, self.sv, self.spec = transcription, solve, spec
        self.problem = spec.parse_problem(io.read_toml(problem_file), str(problem_file))
        self.p = solve.parameters_of(self.problem)
        self.nodes = self.problem.quadrature.nodes_per_stage

    def problem_for(self, n_stages: int, nodes_per_stage: int) -> Any:
        """The problem file with ``n_stages``, N nodes and the guess as its only start."""
        raw = copy.deepcopy(dict(self.problem.raw))
        raw["control"]["stages"] = n_stages
        raw["control"].pop("transitions_guess_deg", None)
        if isinstance(raw["control"].get("k_guess"), list):
            raw["control"]["k_guess"] = raw["control"]["k_guess"][0]
        opt = raw.setdefault("optimization", {})
        opt["random_starts"] = 0
        opt.pop("start", None)
        raw.setdefault("quadrature", {})["nodes_per_stage"] = nodes_per_stage
        return self.spec.parse_problem(raw, self.problem.source)

    def layout(self, prob: Any, variant: dict[str, Any] | None = None) -> Any:
        base = self.sv.layout_of(prob)
        return self.tr.Layout(
            base.law,
            base.stages,
            base.nodes,
            (variant or {}).get("nodes_per_element", base.nodes_per_element),
            (variant or {}).get("graph", base.graph),
        )

    def build(
        self, n_stages: int, nodes_per_stage: int, variant: dict[str, Any] | None = None
    ) -> Any:
        """Build the CasADi NLP and its IPOPT solver from scratch (no cache): the build time."""
        prob = self.problem_for(n_stages, nodes_per_stage)
        t = self.tr.FlightTimeTranscription(prob.surface, self.layout(prob, variant))
        t.solver(dict(prob.solver_options))
        return prob, t

    def solve(self, handle: Any, x0: Sequence[float]) -> dict[str, Any]:
        """One IPOPT solve from ``x0 = (k_1..k_n, theta_1..theta_{n-1})`` (radians)."""
        prob, t = handle
        lay = t.layout
        design = np.concatenate([np.asarray(x0, float), [math.radians(prob.sail.cone_angle_deg)]])
        solver = t.solver(dict(prob.solver_options))
        x_init = np.concatenate([design, self.sv._lifted_guess(prob, t, design)])
        sol = solver(x0=x_init, p=self.p, **self.sv._bounds(prob, lay))
        st = solver.stats()
        x = np.asarray(sol["x"]).ravel()
        # flight time re-evaluated from the design alone (no lifted q)
        t_days = float(t.evaluation_function(x[: lay.n_design], self.p)[0])
        return {
            "success": bool(st["success"]),
            "message": str(st["return_status"]),
            "flight_time_days": t_days,
            "objective_days": float(sol["f"]),
            "ks": tuple(float(v) for v in x[lay.sl_controls]),
            "transitions_deg": tuple(math.degrees(v) for v in x[lay.sl_transitions]),
            "iterations": int(st["iter_count"]),
            "nfev": int(st.get("n_call_nlp_f", -1)),
            "n_grad_f": int(st.get("n_call_nlp_grad_f", -1)),
            "n_hess_l": int(st.get("n_call_nlp_hess_l", -1)),
            "function_time_s": float(sum(v for k, v in st.items() if k.startswith("t_wall_nlp"))),
        }

    def solve_public(self, n_stages: int, nodes_per_stage: int) -> dict[str, Any]:
        """``sail_nlp.surface.solve.solve`` on the single-start problem; wall time of the call."""
        prob = self.problem_for(n_stages, nodes_per_stage)
        t0 = time.perf_counter()
        res, _ = self.sv.solve(prob)
        wall = time.perf_counter() - t0
        return {
            "success": res.success,
            "status": res.status,
            "flight_time_days": res.flight_time_days,
            "iterations": res.iterations,
            "wall_s": wall,
            "ipopt_time_s": res.ipopt_time_s,
            "solver_build_time_s": res.build_time_s,
        }

    def flight_time_function(
        self, n_stages: int, nodes_per_stage: int
    ) -> Callable[[Sequence[float], Sequence[float]], float]:
        """Numeric Eq 22 at N Gauss-Legendre nodes per stage (the core's lean CasADi Function)."""
        prob = self.problem_for(n_stages, nodes_per_stage)
        f = self.sv.transcription_of(prob).flight_time_function
        p, alpha = self.p, math.radians(prob.sail.cone_angle_deg)

        def call(ks: Sequence[float], transitions: Sequence[float]) -> float:
            return float(f(np.concatenate([ks, transitions, [alpha]]), p))

        return call

    def batched_flight_time(
        self, n_stages: int, nodes_per_stage: int, count: int, compiled: bool = False
    ) -> Callable[[np.ndarray], np.ndarray]:
        """Eq 22 for ``count`` designs in one call (``Function.map``): designs as columns."""
        prob = self.problem_for(n_stages, nodes_per_stage)
        f = self.sv.transcription_of(prob).batched_flight_time(count, compiled=compiled)
        p = self.p

        def call(designs: np.ndarray) -> np.ndarray:
            return np.asarray(f(designs, p)).ravel()

        return call

    def design(self, ks: Sequence[float], transitions: Sequence[float]) -> np.ndarray:
        return np.concatenate([ks, transitions, [math.radians(self.problem.sail.cone_angle_deg)]])


def load_core() -> tuple[Core | None, str]:
    try:
        return Core(PROBLEM_FILE), ""
    except Exception as exc:  # report, never crash the baseline half
        return None, str(exc)


# --- the run ----------------------------------------------------------------------------------


def check_problem_file(problem: BaselineProblem) -> dict[str, Any]:
    """Cross-check the baseline's hard-coded probe against problems/solar_probe.toml."""
    from sail_nlp.app import io

    raw = io.read_toml(PROBLEM_FILE)
    same = (
        math.isclose(raw["sail"]["beta"], problem.beta)
        and math.isclose(raw["sail"]["cone_angle_deg"], problem.cone_angle_deg)
        and math.isclose(math.radians(raw["trajectory"]["theta_end_deg"]), problem.theta_end)
        and raw["surface"]["a_au"] == raw["surface"]["radius_au"] == 0.5
    )
    if not same:
        raise SystemExit(f"{PROBLEM_FILE} no longer matches BaselineProblem.solar_probe()")
    ctl, opt = raw["control"], raw.get("optimization", {})
    return {
        "file": str(PROBLEM_FILE.relative_to(ROOT)),
        "k_guess": float(ctl.get("k_guess", 1.5)),
        "k_min": float(ctl.get("k_min", 1.0)),
        "k_max": float(ctl.get("k_max", PAPER_K_MAX)),
        "min_stage_width_deg": float(opt.get("min_stage_width_deg", 1.0)),
    }


def run(args: argparse.Namespace, log: Callable[[str], None]) -> dict[str, Any]:
    quick = args.quick
    repeats = args.repeats if args.repeats else (1 if quick else 5)
    stages = [1, 2] if quick else [1, 2, 3, 4]
    problem = BaselineProblem.solar_probe()
    pfile = check_problem_file(problem)
    k_bounds = (pfile["k_min"], PAPER_K_MAX)
    width = math.radians(pfile["min_stage_width_deg"])
    core, core_missing = load_core()
    out: dict[str, Any] = {
        "environment": _environment(),
        "problem": pfile | {"k_bounds": k_bounds},
        "repeats": repeats,
        "quick": quick,
        "core_available": core is not None,
        "core_missing_reason": core_missing,
    }

    # 1. optimisation, side by side
    log(f"== 1. optimisation (repeats={repeats}) ==")
    opt_rows = []
    for n in stages:
        base_fn = partial(baseline_optimize, problem, n, k_bounds, pfile["k_guess"], width)
        prepared = _core_prepare(core, n, pfile) if core is not None else None
        # baseline and sail_nlp runs alternate, so both see the same machine load
        ours_fn = (lambda p=prepared: core.solve(p[0], p[1])) if core is not None else None
        timing, ours_timing, pair_ratios, res, ours_res = interleaved(
            base_fn, ours_fn, max(repeats, 3)
        )
        mem_py, _ = traced_peak(
            lambda n=n: baseline_optimize(problem, n, k_bounds, pfile["k_guess"], width)
        )
        row: dict[str, Any] = {
            "stages": n,
            "paper_days": PAPER_TABLE_1_DAYS.get(n),
            "baseline": {
                "success": res.success,
                "message": res.message,
                "flight_time_days": res.flight_time_days,
                "ks": res.ks,
                "transitions_deg": res.transitions_deg,
                "nfev": res.nfev,
                "n_integrand_evaluations": res.n_integrand_evaluations,
                "wall": asdict(timing),
                "python_peak_mib": mem_py,
            },
        }
        if core is not None:
            c = row["sail_nlp"] = _core_optimize_row(
                core, n, prepared, ours_timing, ours_res, repeats
            )
            row["time_ratio_baseline_over_sail_nlp"] = _ratio(timing, ours_timing) | {
                "pairs_median": statistics.median(pair_ratios),
                "pairs_min": min(pair_ratios),
                "pairs_max": max(pair_ratios),
            }
            row["flight_time_gain_days"] = res.flight_time_days - c["flight_time_days"]
            row["equal_or_better_to_1e-6_d"] = bool(row["flight_time_gain_days"] >= -1e-6)
        opt_rows.append(row)
        log(
            f"{n} stage(s): scipy    {res.flight_time_days:.6f} d (paper {PAPER_TABLE_1_DAYS[n]}),"
            f" nfev {res.nfev}, {_ms(timing)}, k {_fmt(res.ks)}, transitions"
            f" {_fmt(res.transitions_deg)} deg"
        )
        if core is not None:
            c, r = row["sail_nlp"], row["time_ratio_baseline_over_sail_nlp"]
            log(
                f"{n} stage(s): sail_nlp {c['flight_time_days']:.6f} d, {c['iterations']} it, "
                f"nfev {c['nfev']}, {_ms(Timing(**c['wall']))} (build {c['build_s']:.3f} s), "
                f"k {_fmt(c['ks'])}, transitions {_fmt(c['transitions_deg'])} deg; "
                f"public solve() {_ms(Timing(**c['public_solve']['wall']))}"
            )
            log(
                f"{n} stage(s): ratio scipy/sail_nlp {r['pairs_median']:.1f}x (median of "
                f"interleaved pairs, {r['pairs_min']:.1f}-{r['pairs_max']:.1f}x; min/min "
                f"{r['min']:.1f}x); sail_nlp shorter by {row['flight_time_gain_days']:.2e} d"
            )
    out["optimisation"] = opt_rows

    # 2. cost of one flight-time evaluation at equal accuracy, at the 2-stage baseline optimum
    log("== 2. cost of one flight-time evaluation (Eq 22) ==")
    two = next(r for r in opt_rows if r["stages"] == 2)["baseline"]
    ks, tr = list(two["ks"]), list(np.radians(two["transitions_deg"]))
    ladder = baseline_eval_ladder(problem, ks, tr, quick)
    if core is not None:
        ladder["sail_nlp_rows"] = _core_eval_rows(
            core, problem, ks, tr, ladder["reference_days"], quick
        )
        ladder["equal_accuracy"] = _equal_accuracy(ladder)
    out["evaluation_cost"] = ladder
    log(
        f"reference {ladder['reference_days']:.12f} d ({ladder['reference_method']}); "
        f"quad at 1e-13 differs by {ladder['reference_spread_rel']:.1e} rel"
    )
    for r in ladder["rows"]:
        log(
            f"{r['method']:<11} epsrel {r['epsrel']:.0e}: rel err {r['rel_error']:.1e}, "
            f"{r['n_evaluations']} evals, {r['time_per_call_s'] * 1e6:.0f} us/call"
        )
    for r in ladder.get("sail_nlp_rows", []):
        log(
            f"sail_nlp N={r['nodes_per_stage']:>3}: rel err {r['rel_error']:.1e}, "
            f"{r['time_per_call_s'] * 1e6:.1f} us/call single, "
            f"{r['time_per_design_batched_s'] * 1e6:.2f} us/design batched ({r['batch']}), "
            f"{r['time_per_design_compiled_s'] * 1e6:.2f} us/design compiled "
            f"(compile {r['compile_s']:.2f} s); interleaved with quad: "
            + ", ".join(
                f"{k} {v['median']:.0f}x"
                for k, v in r["interleaved_vs_quad"]["ratio_to_first"].items()
            )
        )
    for r in ladder.get("equal_accuracy", []):
        log(
            f"equal accuracy N={r['nodes_per_stage']:>3} ({r['rel_error']:.1e}): {r['scipy']} "
            f"epsrel {r['scipy_epsrel']:.0e} is {r['time_ratio_scipy_over_ours']:.1f}x slower "
            f"than one call, {r['time_ratio_scipy_over_ours_batched']:.0f}x than batched, "
            f"{r['time_ratio_scipy_over_ours_compiled']:.0f}x than compiled batched"
        )

    if core is not None:
        out["accuracy"] = _accuracy_vs_nodes(core, problem, quick)
        for r in out["accuracy"]["rows"]:
            log(
                f"accuracy {r['case']}: N={r['nodes_per_stage']:>3} "
                + ", ".join(f"{k} {v:.1e}" for k, v in r["rel_error"].items())
            )

    # 3. scaling; 4. build vs solve (sail_nlp only), and the baseline's stage scaling for contrast
    log("== 3. scaling ==")
    out["scaling"] = {"baseline_stages": _baseline_stage_scaling(problem, k_bounds, pfile, quick)}
    s = out["scaling"]["baseline_stages"]
    log(f"baseline optimisation time ~ stages^{s['exponent']:.2f} over {s['stages']}")
    if core is not None:
        for name, variant in (("sail_nlp", {}), ("original", ORIGINAL)):
            nodes = _core_node_scaling(core, pfile, quick, variant, name == "original")
            out["scaling"][f"{name}_nodes"] = nodes
            for r in nodes["rows"]:
                log(
                    f"{name} 2 stages, N={r['nodes_per_stage']:>3}: build {r['build_s']:.3f} s, "
                    f"solve {r['solve']['median_s'] * 1e3:.1f} ms, {r['iterations']} it "
                    f"({r['ms_per_iteration']:.2f} ms/it), T {r['flight_time_days']:.9f} d"
                )
            log(
                f"{name} ~ N^{nodes['solve_exponent']:.2f} (solve), "
                f"N^{nodes['per_iteration_exponent']:.2f} (per iteration), "
                f"N^{nodes['build_exponent']:.2f} (build)"
            )
        for name, variant in (("sail_nlp", {}), ("original", ORIGINAL)):
            stg = _core_stage_scaling(core, pfile, quick, variant, name == "original")
            out["scaling"][f"{name}_stages"] = stg
            for r in stg["rows"]:
                log(
                    f"{name} {r['stages']:>2} stages, N=40: build {r['build_s']:.3f} s, "
                    f"solve {r['solve']['median_s'] * 1e3:.1f} ms, {r['iterations']} it "
                    f"({r['ms_per_iteration']:.2f} ms/it), T {r['flight_time_days']:.9f} d"
                )
            log(
                f"{name} ~ stages^{stg['solve_exponent']:.2f} (solve), "
                f"stages^{stg['per_iteration_exponent']:.2f} (per iteration), "
                f"stages^{stg['build_exponent']:.2f} (build)"
            )
        out["memory_build"] = _build_memory(quick)
        for r in out["memory_build"]:
            log(
                f"peak RSS building {r['variant']} at 2 stages, N={r['nodes_per_stage']}: "
                f"{r['max_rss_mib']:.0f} MiB (fresh process; {r['import_rss_mib']:.0f} MiB after "
                f"imports), build {r['build_s']:.2f} s"
            )
        log("== 5. command line: process start to solution.json ==")
        out["cli"] = _cli_timing(1 if quick else max(3, repeats))
        for r in out["cli"]:
            log(
                f"sail-nlp solve --stages 4 {' '.join(r['flags'])}: {_ms(Timing(**r['wall']))} "
                f"(in-process wall_time_s {r['solution_wall_time_s']:.3f} s, "
                f"ipopt_time_s {r['ipopt_time_s']:.3f} s, T {r['flight_time_days']:.6f} d)"
            )
    else:
        log(f"sail_nlp half skipped: {core_missing}")

    out["memory"] = {"process_max_rss_mib": max_rss_mb()}
    log(f"process peak RSS {out['memory']['process_max_rss_mib']:.1f} MiB")
    return out


def _environment() -> dict[str, Any]:
    """Machine and versions (the CPU model from /proc/cpuinfo where there is one)."""
    import os

    model = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        import casadi

        casadi_version = casadi.__version__
    except ImportError:  # the baseline half still runs
        casadi_version = None
    return {
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "casadi": casadi_version,
        "machine": platform.machine(),
        "cpu_model": model,
        "cpus": os.cpu_count(),
        "load_average_at_start": os.getloadavg() if hasattr(os, "getloadavg") else None,
        "note": "shared cores: timing noise expected; min of repeats is least disturbed",
    }


def _ratio(slow: Timing, fast: Timing) -> dict[str, float]:
    """Time ratio slow/fast: of the medians, of the minima, and the extreme range."""
    return {
        "median": slow.median_s / fast.median_s,
        "min": slow.min_s / fast.min_s,
        "low": slow.min_s / fast.max_s,
        "high": slow.max_s / fast.min_s,
    }


def _baseline_stage_scaling(
    problem: BaselineProblem, k_bounds: tuple[float, float], pfile: dict[str, Any], quick: bool
) -> dict[str, Any]:
    """Baseline optimisation wall time against stages (trust-constr's cost grows fast)."""
    counts = [1, 2, 4] if quick else [1, 2, 4, 8]
    width = math.radians(pfile["min_stage_width_deg"])
    rows = []
    for n in counts:
        timing, res = timed(
            lambda n=n: baseline_optimize(problem, n, k_bounds, pfile["k_guess"], width), 1
        )
        rows.append(
            {
                "stages": n,
                "wall_s": timing.median_s,
                "nfev": res.nfev,
                "flight_time_days": res.flight_time_days,
                "success": res.success,
            }
        )
    return {
        "stages": counts,
        "rows": rows,
        "exponent": fit_exponent(counts[1:], [r["wall_s"] for r in rows[1:]]),
        "exponent_note": "fitted over the trust-constr counts (>= 2); 1 stage is Brent",
    }


# The sail_nlp half: each helper calls only the Core adapter.


def interleaved(
    fa: Callable[[], Any], fb: Callable[[], Any] | None, repeats: int
) -> tuple[Timing, Timing | None, list[float], Any, Any]:
    """Run ``fa`` and ``fb`` alternately ``repeats`` times: timings, per-pair ratios a/b."""
    ta, tb, out_a, out_b = [], [], None, None
    for _ in range(max(1, repeats)):
        gc.collect()
        t0 = time.perf_counter()
        out_a = fa()
        ta.append(time.perf_counter() - t0)
        if fb is not None:
            t0 = time.perf_counter()
            out_b = fb()
            tb.append(time.perf_counter() - t0)
    timing_a = Timing(statistics.median(ta), min(ta), max(ta), len(ta))
    if fb is None:
        return timing_a, None, [], out_a, None
    timing_b = Timing(statistics.median(tb), min(tb), max(tb), len(tb))
    return timing_a, timing_b, [a / b for a, b in zip(ta, tb)], out_a, out_b


def _core_prepare(core: Core, n: int, pfile: dict[str, Any]) -> tuple[Any, list[float], float]:
    """Build (timed) and warm the n-stage solver: ``(handle, x0, build_s)``."""
    t0 = time.perf_counter()
    handle = core.build(n, core.nodes)
    build_s = time.perf_counter() - t0
    x0 = equal_spacing_start(n, pfile["k_guess"])
    core.solve(handle, x0)  # the first call of a fresh solver pays one-off set-up: warm it
    return handle, x0, build_s


def _core_optimize_row(
    core: Core,
    n: int,
    prepared: tuple[Any, list[float], float],
    timing: Timing,
    res: dict[str, Any],
    repeats: int,
) -> dict[str, Any]:
    handle, x0, build_s = prepared
    mem_py, _ = traced_peak(lambda: core.solve(handle, x0))
    core.solve_public(n, core.nodes)  # warm the core's transcription cache, then time it warm
    pub = [core.solve_public(n, core.nodes) for _ in range(max(1, repeats))]
    walls = [r["wall_s"] for r in pub]
    public = pub[-1] | {
        "wall": asdict(Timing(statistics.median(walls), min(walls), max(walls), len(walls)))
    }
    return res | {
        "wall": asdict(timing),
        "build_s": build_s,
        "python_peak_mib": mem_py,
        "public_solve": public,
    }


_BATCH = 1000  # designs per batched call (Function.map)


def _core_eval_rows(
    core: Core,
    problem: BaselineProblem,
    ks: Sequence[float],
    tr: Sequence[float],
    ref: float,
    quick: bool,
) -> list[dict[str, Any]]:
    rows = []
    rng = np.random.default_rng(0)
    # the batch: the same design with k jittered by 1e-3 (all feasible), one per column
    base = core.design(ks, tr)
    designs = np.repeat(base[:, None], _BATCH, axis=1)
    designs[: len(ks)] += 1e-3 * rng.standard_normal((len(ks), _BATCH))
    designs[: len(ks)] = np.minimum(designs[: len(ks)], PAPER_K_MAX)
    for n_nodes in [5, 10, 20, 40, 80] if quick else [5, 10, 15, 20, 30, 40, 60, 80, 160]:
        f = core.flight_time_function(len(ks), n_nodes)
        val = f(ks, tr)
        fb = core.batched_flight_time(len(ks), n_nodes, _BATCH)
        batched = fb(designs)
        per_design = per_call_time(lambda fb=fb: fb(designs), 0.05, 3 if quick else 5) / _BATCH
        t0 = time.perf_counter()
        fc = core.batched_flight_time(len(ks), n_nodes, _BATCH, compiled=True)
        compile_s = time.perf_counter() - t0
        compiled_max_diff = float(np.max(np.abs(fc(designs) - batched)))
        per_design_c = per_call_time(lambda fc=fc: fc(designs), 0.05, 3 if quick else 5) / _BATCH
        # the same comparison in alternating blocks against quad at the baseline's own epsrel
        # (1e-10; quad's error is 7.8e-16 from epsrel 1e-4 to 1e-11, at the same cost)
        rr = round_robin(
            {
                "scipy-quad": lambda: flight_time(problem, ks, tr, epsrel=1e-10),
                "single": lambda f=f: f(ks, tr),
                "batched": lambda fb=fb: fb(designs),
                "compiled": lambda fc=fc: fc(designs),
            },
            3 if quick else 5,
        )
        for name in ("batched", "compiled"):  # per design, not per call of the batch
            rr["ratio_to_first"][name] = {
                k: v * _BATCH for k, v in rr["ratio_to_first"][name].items()
            }
        rows.append(
            {
                "method": "sail_nlp-gauss-legendre",
                "nodes_per_stage": n_nodes,
                "rel_error": abs(val - ref) / ref,
                "time_per_call_s": per_call_time(lambda f=f: f(ks, tr)),
                "time_per_design_batched_s": per_design,
                "time_per_design_compiled_s": per_design_c,
                "compile_s": compile_s,
                "compiled_max_abs_diff_days": compiled_max_diff,
                "batch": _BATCH,
                "batched_all_finite": bool(np.all(np.isfinite(batched))),
                "interleaved_vs_quad": rr,
            }
        )
    return rows


def _equal_accuracy(ladder: dict[str, Any]) -> list[dict[str, Any]]:
    """For each sail_nlp N: the cheapest SciPy setting at least as accurate, and the ratio."""
    out = []
    for ours in ladder["sail_nlp_rows"]:
        # errors below 1e-15 are at the reference's own spread (quad vs ivp): treat as equal
        target = max(ours["rel_error"], 1e-15)
        for method in ("scipy-quad", "scipy-ivp"):
            ok = [r for r in ladder["rows"] if r["method"] == method and r["rel_error"] <= target]
            if ok:
                best = min(ok, key=lambda r: r["time_per_call_s"])
                out.append(
                    {
                        "nodes_per_stage": ours["nodes_per_stage"],
                        "rel_error": ours["rel_error"],
                        "scipy": method,
                        "scipy_epsrel": best["epsrel"],
                        "scipy_rel_error": best["rel_error"],
                        "time_ratio_scipy_over_ours": best["time_per_call_s"]
                        / ours["time_per_call_s"],
                        "time_ratio_scipy_over_ours_batched": best["time_per_call_s"]
                        / ours["time_per_design_batched_s"],
                        "time_ratio_scipy_over_ours_compiled": best["time_per_call_s"]
                        / ours["time_per_design_compiled_s"],
                    }
                )
    return out


def _accuracy_vs_nodes(core: Core, problem: BaselineProblem, quick: bool) -> dict[str, Any]:
    """Relative error of Eq 22 against N for three quadratures (spectral accuracy kept?).

    Cases: the paper's single-stage k (steep integrand near theta_f) and Table 1's two-stage
    row; rules: the default (one element up to 40 nodes, then elements of 40), the dense single
    rule, and elements of 20. Reference: nested ``quad`` at epsrel 1e-13 (its spread against
    ``solve_ivp`` at 1e-13 is about 1e-15).
    """
    cases = {
        "1 stage, k = 1.50968650": ([1.50968650], []),
        "2 stages, Table 1": ([1.72659908, 1.24968798], [math.radians(58.556)]),
    }
    rules = {"default": None, "dense": "dense", "elements of 20": 20}
    nodes = [10, 20, 40, 80] if quick else [10, 20, 30, 40, 60, 80, 160, 320]
    rows = []
    for case, (ks, tr) in cases.items():
        ref = flight_time(problem, ks, tr, epsrel=1e-13, limit=1000).total_days
        prob = core.problem_for(len(ks), 40)
        design = core.design(ks, tr)
        for n in nodes:
            errs = {}
            for name, per_element in rules.items():
                base = core.sv.layout_of(prob, n)
                if per_element == "dense":
                    per = None
                elif per_element is None:
                    per = base.nodes_per_element
                else:
                    per = per_element
                lay = core.tr.Layout(base.law, base.stages, n, per)
                f = core.tr.get_transcription(prob.surface, lay).flight_time_function
                errs[name] = abs(float(f(design, core.p)) - ref) / ref
            rows.append({"case": case, "nodes_per_stage": n, "rel_error": errs})
    return {"reference": "scipy quad epsrel 1e-13", "rows": rows}


def _scaling_row(
    core: Core, n_stages: int, n_nodes: int, pfile: dict[str, Any], reps: int, variant: Any
) -> dict[str, Any]:
    gc.collect()
    t0 = time.perf_counter()
    handle = core.build(n_stages, n_nodes, variant)
    build_s = time.perf_counter() - t0
    x0 = equal_spacing_start(n_stages, pfile["k_guess"])
    core.solve(handle, x0)  # warm, as above
    timing, res = timed(lambda h=handle, x0=x0: core.solve(h, x0), reps)
    return {
        "stages": n_stages,
        "nodes_per_stage": n_nodes,
        "build_s": build_s,
        "solve": asdict(timing),
        "ms_per_iteration": timing.min_s / max(res["iterations"], 1) * 1e3,
        "function_ms_per_iteration": res["function_time_s"] / max(res["iterations"], 1) * 1e3,
        "flight_time_days": res["flight_time_days"],
        "success": res["success"],
        "iterations": res["iterations"],
        "rss_mib": max_rss_mb(),
    }


def _fits(rows: list[dict[str, Any]], key: str) -> dict[str, float]:
    xs = [r[key] for r in rows]
    return {
        "solve_exponent": fit_exponent(xs, [r["solve"]["min_s"] for r in rows]),
        "per_iteration_exponent": fit_exponent(xs, [r["ms_per_iteration"] for r in rows]),
        "build_exponent": fit_exponent(xs, [r["build_s"] for r in rows]),
    }


def _core_node_scaling(
    core: Core, pfile: dict[str, Any], quick: bool, variant: Any, original: bool
) -> dict[str, Any]:
    nodes = [10, 20, 40] if quick else [10, 20, 40, 80, 160, 320]
    if original and not quick:
        nodes = nodes[:-1]  # N = 320 of the original: see the fresh-process build (memory) rows
    rows = [_scaling_row(core, 2, n, pfile, 1 if quick else 3, variant) for n in nodes]
    return {"variant": variant or "default", "rows": rows, "fit_over": nodes} | _fits(
        rows, "nodes_per_stage"
    )


def _core_stage_scaling(
    core: Core, pfile: dict[str, Any], quick: bool, variant: Any, original: bool
) -> dict[str, Any]:
    counts = [1, 2, 4] if quick else [1, 2, 4, 8, 16, 32]
    if original and not quick:
        counts = [1, 2, 4, 8, 16]  # 32 stages of the original: ~10 s of build, same trend
    rows = [_scaling_row(core, n, core.nodes, pfile, 1 if quick else 3, variant) for n in counts]
    return {"variant": variant or "default", "rows": rows, "fit_over": counts} | _fits(
        rows, "stages"
    )


# ru_maxrss survives fork + exec on Linux (a child reports its parent's peak), so the fresh
# process reads its own high-water mark, VmHWM, from /proc (falling back to ru_maxrss)
_MEMORY_PROBE = """
import resource, sys, time, json
sys.path.insert(0, {root!r})
def hwm():
    try:
        for line in open("/proc/self/status"):
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
from scripts.bench import Core, PROBLEM_FILE, ORIGINAL
core = Core(PROBLEM_FILE)
rss0 = hwm()
t0 = time.perf_counter()
core.build(2, {nodes}, {variant})
build = time.perf_counter() - t0
print(json.dumps([rss0, hwm(), build]))
"""


def _build_memory(quick: bool) -> list[dict[str, Any]]:
    """Peak RSS of building the 2-stage NLP in a fresh process (RSS never falls in-process)."""
    import json
    import subprocess

    cases = [("default", "{}", 40), ("original", "ORIGINAL", 40)]
    cases += (
        [("default", "{}", 160)]
        if quick
        else [("default", "{}", 320), ("original", "ORIGINAL", 320)]
    )
    out = []
    for name, variant, nodes in cases:
        code = _MEMORY_PROBE.format(root=str(ROOT), nodes=nodes, variant=variant)
        proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
        if proc.returncode != 0:
            out.append({"variant": name, "nodes_per_stage": nodes, "error": proc.stderr[-500:]})
            continue
        rss0, rss, build = json.loads(proc.stdout.strip().splitlines()[-1])
        out.append(
            {
                "variant": name,
                "nodes_per_stage": nodes,
                "import_rss_mib": rss0,
                "max_rss_mib": rss,
                "build_s": build,
            }
        )
    return out


def _cli_timing(repeats: int) -> list[dict[str, Any]]:
    """``sail-nlp solve problems/solar_probe.toml --stages 4``: process start to solution.json."""
    import json
    import subprocess
    import tempfile

    exe = Path(sys.executable).with_name("sail-nlp")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "sail_nlp.app.cli"]
    rows = []
    for flags in (["--no-verify"], []):
        walls, docs = [], []
        for _ in range(repeats):
            with tempfile.TemporaryDirectory() as tmp:
                out = Path(tmp) / "run"
                argv = [*cmd, "solve", str(PROBLEM_FILE), "--stages", "4", "--out", str(out)]
                t0 = time.perf_counter()
                subprocess.run([*argv, *flags], capture_output=True, check=False, cwd=ROOT)
                walls.append(time.perf_counter() - t0)
                docs.append(json.loads((out / "solution.json").read_text()))
        doc = docs[-1]
        rows.append(
            {
                "flags": flags,
                "wall": asdict(
                    Timing(statistics.median(walls), min(walls), max(walls), len(walls))
                ),
                "solution_wall_time_s": statistics.median(d["wall_time_s"] for d in docs),
                "ipopt_time_s": statistics.median(d["ipopt_time_s"] for d in docs),
                "flight_time_days": doc["flight_time_days"],
                "success": doc["success"],
            }
        )
    return rows


def _ms(t: Timing) -> str:
    return f"{t.median_s * 1e3:.1f} ms [{t.min_s * 1e3:.1f}, {t.max_s * 1e3:.1f}]"


def _fmt(values: Sequence[float]) -> str:
    return "(" + ", ".join(f"{v:.6f}" for v in values) + ")"


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="smoke run: fewer sizes, 1 repeat")
    parser.add_argument("--json", action="store_true", help="print the results as JSON on stdout")
    parser.add_argument("--repeats", type=int, default=0, help="repeats per timing (default 5)")
    parser.add_argument(
        "--figure",
        type=Path,
        default=None,
        help="save the scaling figure here (e.g. docs/figures/benchmarks_scaling.png)",
    )
    args = parser.parse_args(argv)

    def log(msg: str) -> None:
        print(msg, file=sys.stderr if args.json else sys.stdout, flush=True)

    results = run(args, log)
    if args.figure is not None and "sail_nlp_nodes" in results.get("scaling", {}):
        from sail_nlp.app.io import save_figure
        from sail_nlp.app.plots import plot_benchmark_scaling

        log(f"figure: {save_figure(plot_benchmark_scaling(results['scaling']), args.figure)}")
    if args.json:
        from sail_nlp.app.io import dumps_json

        print(dumps_json(results))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
