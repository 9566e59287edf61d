"""The trust-region-reflective peer on the tiny square: its buffered residual and CSC
Jacobian against the CasADi functions and finite differences, its stages, its record."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from tactile_nlp.bench.peers.base import PeerResult, get_peer
from tactile_nlp.bench.peers.trf import BufferedResiduals, TrustRegionReflective
from tactile_nlp.config.problem import load_problem
from tactile_nlp.estimate.pipeline import estimate, load_data
from tactile_nlp.estimate.stages import with_estimation

pytest.importorskip("scipy")


# the tiny log goes a third of the way around the square: the paper's guess, as these tests
# were written for (not the partial-log guesses)
PAPER_GUESS = "estimation.initial_guess.partial_logs=false"


@pytest.fixture(scope="module")
def tiny(square_yaml, half_turn_overrides):  # noqa: ANN001, ANN201
    """The tiny square, soft (the peer's cost), poses only (trf converges in about 100
    evaluations), its log and truth."""
    problem = load_problem(square_yaml, [*half_turn_overrides, "estimation.motion=soft",
                                         "estimation.mode=P", PAPER_GUESS])
    log, truth, _ = load_data(problem)
    return problem, log, truth


def _start(problem, log, truth):  # noqa: ANN001, ANN202
    """The pipeline's NLP and start for the problem (one IPOPT iteration, unused)."""
    e = problem.estimation
    return estimate(with_estimation(problem, solver=replace(e.solver, max_iter=1),
                                    continuation=replace(e.continuation, enabled=False)),
                    log, truth)


def test_residuals_and_jacobian_of_the_free_variables(tiny) -> None:
    import casadi as ca

    problem, log, truth = tiny
    est = _start(problem, log, truth)
    nlp = est.nlp
    free = np.flatnonzero(est.lbx != est.ubx)
    assert 0 < len(free) < len(est.x0)  # the gauge is fixed
    r = BufferedResiduals(nlp, est.x0, est.p, free, centroid_weight=4.0)
    z = est.x0[free] + np.random.default_rng(0).normal(0.0, 0.1, len(free))
    x = est.x0.copy()
    x[free] = z
    ref = ca.Function("r", [nlp.x, nlp.p], [ca.vertcat(nlp.residuals, 2.0 * nlp.g)])
    np.testing.assert_allclose(r.fun(z), np.asarray(ref(x, est.p)).ravel(), rtol=0, atol=1e-12)
    jac = r.jac(z).toarray()
    assert jac.shape == (len(r.fun(z)), len(free))
    h = 1e-6
    for k in range(0, len(free), max(1, len(free) // 15)):  # central differences, 15 columns
        e = np.zeros(len(free))
        e[k] = h
        fd = (r.fun(z + e) - r.fun(z - e)) / (2 * h)
        np.testing.assert_allclose(jac[:, k], fd, rtol=1e-5, atol=1e-6)
    assert r.callback_s > 0.0


def test_solve_lowers_the_cost_and_reports_its_record(tiny) -> None:
    problem, log, truth = tiny
    peer = get_peer("trf")
    assert isinstance(peer, TrustRegionReflective) and peer.name == "trf"
    run = peer.solve(problem, log, truth)
    assert isinstance(run, PeerResult) and len(run.stages) == 1  # 60 knots: no coarse stage
    st = run.last
    assert st.success, st.status
    assert st.status.startswith("trf status ")
    assert (st.n_knots, st.n_points) == (60, 4)  # mode P: the true square, poses estimated
    est = _start(problem, log, truth)
    free = np.flatnonzero(est.lbx != est.ubx)
    r0 = BufferedResiduals(est.nlp, est.x0, est.p, free, centroid_weight=1e6)
    start_cost = float(np.sum(r0.fun(est.x0[free])[: est.nlp.residuals.shape[0]] ** 2))
    assert st.cost < 0.5 * start_cost
    assert st.G_mm is not None and st.G_mm < st.G_initial_mm
    assert st.constraint_violation < 1e-3  # the centroid constraints, as a stiff penalty
    assert 0 < st.jacobian_evaluations <= st.evaluations == run.total("evaluations")
    assert 0.0 < run.total("callback_s") <= run.total("solve_s") <= run.wall_s
    assert run.total("build_s") >= st.symbolic_s > 0.0


def test_a_coarse_stage_first_unless_given_a_start(tiny, square_yaml, half_turn_overrides) -> None:
    """As the pipeline: above ``continuation.max_knots`` a coarse solve first, whose answer
    starts the final one; a given start skips it."""
    _, log, truth = tiny
    coarse = load_problem(square_yaml, [*half_turn_overrides, "estimation.motion=soft",
                                        "estimation.continuation.max_knots=30", PAPER_GUESS])
    peer = TrustRegionReflective(max_nfev=20)  # the stages, not their convergence
    run = peer.solve(coarse, log, truth)
    assert [s.n_knots for s in run.stages] == [30, 60]
    # the final stage starts from the coarse answer (its poses interpolated to 60 knots)
    assert run.stages[1].G_initial_mm == pytest.approx(run.stages[0].G_mm, rel=0.02)
    assert run.stages[1].G_initial_mm != pytest.approx(run.stages[0].G_initial_mm, rel=0.02)
    assert run.total("evaluations") == run.stages[0].evaluations + run.stages[1].evaluations
    start = _start(coarse, log, truth)  # any estimate at the final knots
    warm = peer.solve(coarse, log, truth, start=start)
    assert [s.n_knots for s in warm.stages] == [60]


def test_unknown_peer() -> None:
    with pytest.raises(ValueError, match="unknown peer 'lsqnonlin'; known: trf, gtsam, ceres"):
        get_peer("lsqnonlin")
