"""What makes sail_nlp fast, checked by structure and counters, never by timing (issue 6).

- CasADi graphs and IPOPT solvers are built once per structure and reused across solves,
  multi-starts and families (``transcription.BUILD_COUNTS``);
- the cumulative integration graph grows like N p with composite elements, not N^2;
- the MX and SX graphs of the NLP give the same numbers;
- the batched flight time equals the single-design function.
"""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from sail_nlp.surface import transcription
from sail_nlp.surface.design import layout_of, make_design, parameters_of, transcription_of
from sail_nlp.surface.solve import solve
from sail_nlp.surface.spec import Problem
from sail_nlp.surface.transcription import BUILD_COUNTS, FlightTimeTranscription, Layout


def test_solver_is_built_once_per_structure(probe: Problem) -> None:
    problem = probe.with_stages(2)
    solve(problem)  # builds (or finds) the solver of this structure
    before = dict(BUILD_COUNTS)
    for _ in range(2):
        result, _ = solve(problem)  # 1 + random_starts starts each
        assert result.success
    # neither the repeated solves nor their multi-starts built anything new
    assert BUILD_COUNTS["solver"] == before.get("solver", 0)
    assert BUILD_COUNTS["nlp_graph"] == before.get("nlp_graph", 0)
    assert BUILD_COUNTS["symbols"] == before.get("symbols", 0)
    assert BUILD_COUNTS["map"] == before.get("map", 0)


def test_parameter_family_reuses_the_solver(probe: Problem) -> None:
    # beta, mu and the theta range are NLP parameters: a family over them is one structure
    problem = probe.with_stages(1)
    tr = transcription_of(problem)
    solver = tr.solver(dict(problem.solver_options))
    count = BUILD_COUNTS["solver"]
    assert tr.solver(dict(problem.solver_options)) is solver
    assert BUILD_COUNTS["solver"] == count


def _mtimes_work(tr: FlightTimeTranscription) -> int:
    """Scalar instructions of the one-stage graph (SX), a proxy for its size."""
    return tr.stage_time_function.n_instructions()


def test_composite_graph_grows_like_n_p_not_n_squared(probe: Problem) -> None:
    sizes = {}
    for n in (80, 160, 320):
        lay = Layout("periodic", 1, n, 40)
        sizes[n] = _mtimes_work(FlightTimeTranscription(probe.surface, lay))
    # doubling N doubles the graph (within 10 %), where the dense N x N rule quadruples it
    assert sizes[160] / sizes[80] == pytest.approx(2.0, rel=0.1)
    assert sizes[320] / sizes[160] == pytest.approx(2.0, rel=0.1)
    dense = {
        n: _mtimes_work(FlightTimeTranscription(probe.surface, Layout("periodic", 1, n, None)))
        for n in (80, 160)
    }
    assert dense[160] / dense[80] > 3.0


def test_mx_and_sx_nlps_agree(probe: Problem) -> None:
    problem = probe.with_stages(3)
    base = layout_of(problem)
    design = make_design(problem, [1.6, 1.4, 1.2], [45.0, 65.0])
    p = parameters_of(problem)
    x = np.concatenate([design, np.linspace(0.5, 1.5, base.n_lifted)])
    out = {}
    for graph in ("MX", "SX"):
        lay = Layout(base.law, base.stages, base.nodes, base.nodes_per_element, graph)
        f, g = FlightTimeTranscription(problem.surface, lay).nlp_function(x, p)
        out[graph] = (float(f), np.asarray(g).ravel())
    assert out["MX"][0] == pytest.approx(out["SX"][0], rel=1e-14)
    np.testing.assert_allclose(out["MX"][1], out["SX"][1], rtol=1e-13, atol=1e-13)


def test_batched_flight_time_equals_single_calls(probe: Problem) -> None:
    problem = probe.with_stages(2)
    tr = transcription_of(problem)
    p = parameters_of(problem)
    designs = np.column_stack(
        [make_design(problem, [k, 1.25], [58.0]) for k in np.linspace(1.2, 1.7, 7)]
    )
    batched = np.asarray(tr.batched_flight_time(designs.shape[1])(designs, p)).ravel()
    single = [float(tr.flight_time_function(designs[:, j], p)) for j in range(designs.shape[1])]
    full = [float(tr.evaluation_function(designs[:, j], p)[0]) for j in range(designs.shape[1])]
    np.testing.assert_array_equal(batched, single)
    np.testing.assert_allclose(single, full, rtol=1e-15)
    count = BUILD_COUNTS["map"]
    tr.batched_flight_time(designs.shape[1])
    assert BUILD_COUNTS["map"] == count


def test_default_layout_keeps_the_single_rule_at_the_file_nodes(probe: Problem) -> None:
    # [quadrature] nodes_per_stage = 40 <= the default nodes_per_element: one element
    lay = layout_of(probe)
    assert lay.nodes == 40
    assert lay.rule.n_elements == 1
    assert transcription.DEFAULT_NODES_PER_ELEMENT >= lay.nodes


@pytest.mark.skipif(
    shutil.which("gcc") is None and shutil.which("cc") is None, reason="no C compiler"
)
def test_compiled_batched_flight_time_equals_the_interpreted_one(probe: Problem) -> None:
    problem = probe.with_stages(2)
    tr = transcription_of(problem)
    p = parameters_of(problem)
    designs = np.column_stack(
        [make_design(problem, [k, 1.25], [58.0]) for k in np.linspace(1.2, 1.7, 5)]
    )
    vm = np.asarray(tr.batched_flight_time(5)(designs, p)).ravel()
    compiled = np.asarray(tr.batched_flight_time(5, compiled=True)(designs, p)).ravel()
    np.testing.assert_allclose(compiled, vm, rtol=1e-14)
    count = BUILD_COUNTS["jit"]
    tr.batched_flight_time(5, compiled=True)
    assert BUILD_COUNTS["jit"] == count
