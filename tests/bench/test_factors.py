"""The factor view of the soft cost (tactile_nlp.bench.peers.factors) against the pipeline's
residual vector and structured Jacobian: the same cost, gradient and Gauss-Newton matrix,
with the gauge held out of the variables."""

from __future__ import annotations

import numpy as np
import pytest

from tactile_nlp.bench.peers.base import stage_setup
from tactile_nlp.bench.peers.factors import FactorModel
from tactile_nlp.bench.peers.trf import BufferedResiduals
from tactile_nlp.config.problem import load_problem
from tactile_nlp.estimate.pipeline import load_data

pytest.importorskip("scipy")


@pytest.fixture(scope="module", params=["PS", "P"])
def setup(request, square_yaml, half_turn_overrides):  # noqa: ANN001, ANN201
    """The tiny square, soft, shape and poses (PS: theta of knot 0 fixed) or poses only (P:
    the shape fixed), its NLP and start."""
    problem = load_problem(square_yaml, [*half_turn_overrides, "estimation.motion=soft",
                                         f"estimation.mode={request.param}"])
    log, truth, _ = load_data(problem)
    return stage_setup(problem, log, truth, None)


def _assemble(model: FactorModel, x: np.ndarray, n_x: int) -> tuple[float, np.ndarray,
                                                                      np.ndarray]:
    """Cost, J^T r and J^T J over the whole x, summed factor by factor."""
    values = model.values_of(x)
    cost, grad, gn = 0.0, np.zeros(n_x), np.zeros((n_x, n_x))
    for f in model.factors:
        r, blocks = model.evaluate(f, [values[v] for v in f.variables], True)
        r_only, none = model.evaluate(f, [values[v] for v in f.variables], False)
        np.testing.assert_array_equal(r, r_only)
        assert none is None
        J = np.zeros((len(r), n_x))
        for v, b in zip(f.variables, blocks):
            assert b.shape == (len(r), len(model.variables[v]))
            J[:, model.variables[v]] = b
        cost += float(r @ r)
        grad += J.T @ r
        gn += J.T @ J
    return cost, grad, gn


def test_factors_reproduce_the_residuals(setup) -> None:
    s = setup
    n_x = len(s.x0)
    model = FactorModel(s.nlp, s.x0, s.p, s.free, centroid_weight=1e6)
    T = s.nlp.structure.n_knots
    kinds = [f.kind for f in model.factors]
    # mode P: the shape is known, so the shape factor is a constant, left out
    assert kinds.count("shape") == int(bool(np.any(s.free < s.nlp.layout.shape_slice.stop)))
    assert kinds.count("knot") == T
    assert kinds.count("interval") == len(s.nlp.structure.intervals())
    # the variables hold exactly the free entries, each once
    np.testing.assert_array_equal(np.sort(np.concatenate(model.variables)), s.free)
    x = s.x0.copy()
    x[s.free] += np.random.default_rng(1).normal(0.0, 0.2, len(s.free))
    ref = BufferedResiduals(s.nlp, s.x0, s.p, s.free, centroid_weight=1e6)
    r_ref = ref.fun(x[s.free])
    j_ref = np.zeros((len(r_ref), n_x))
    j_ref[:, s.free] = ref.jac(x[s.free]).toarray()
    cost, grad, gn = _assemble(model, x, n_x)
    if "shape" not in kinds:  # the constant S and centroid rows
        rows = [s.nlp.residual_blocks["S"]]
        const = float(np.sum(r_ref[rows[0]] ** 2) + np.sum(r_ref[s.nlp.residuals.shape[0]:] ** 2))
        cost += const
    assert cost == pytest.approx(float(r_ref @ r_ref), rel=1e-12)
    np.testing.assert_allclose(grad, j_ref.T @ r_ref, rtol=1e-10, atol=1e-9)
    np.testing.assert_allclose(gn, j_ref.T @ j_ref, rtol=1e-10, atol=1e-9)
    assert model.model_s > 0.0 and model.calls["rj"] == model.calls["r"] == len(model.factors)
    assert all(f.variables for f in model.factors)
    np.testing.assert_array_equal(model.x_of(s.x0, model.values_of(x)), x)


def test_factors_need_the_soft_cost(square_yaml, half_turn_overrides) -> None:
    from tactile_nlp.estimate.pipeline import estimate
    from tactile_nlp.estimate.stages import with_estimation

    problem = load_problem(square_yaml, half_turn_overrides)
    log, truth, _ = load_data(problem)
    from dataclasses import replace

    e = problem.estimation
    est = estimate(with_estimation(problem, solver=replace(e.solver, max_iter=1),
                                   continuation=replace(e.continuation, enabled=False)),
                   log, truth)
    with pytest.raises(ValueError, match="least squares"):
        FactorModel(est.nlp, est.x0, est.p, np.arange(len(est.x0)), 1e6)


def _nlp_cost_and_gradient(s, x: np.ndarray, centroid_weight: float  # noqa: ANN001
                           ) -> tuple[np.ndarray, float, np.ndarray, float]:
    """From the NLP itself (nlp.residuals, nlp.residual_jacobian, AD of the gauge g): its
    residual vector r, the soft cost 0.5 ||r||^2, its gradient J^T r, and the part of the
    cost in rows of single-item terms and g (the shape factor's, a constant in mode P)."""
    import casadi as ca

    nlp, w = s.nlp, np.sqrt(centroid_weight)
    r_all = ca.vertcat(nlp.residuals, w * nlp.g)
    j_all = ca.vertcat(nlp.residual_jacobian, w * ca.jacobian(nlp.g, nlp.x))
    r, J = (np.asarray(v) for v in ca.Function("rj", [nlp.x, nlp.p], [r_all, j_all])(x, s.p))
    r = r.ravel()
    single = [np.arange(sl.start, sl.stop) for t in nlp.terms
              if t.scope.per is None and (sl := nlp.residual_blocks.get(t.name)) is not None]
    single.append(np.arange(nlp.residuals.shape[0], len(r)))
    rows = np.concatenate(single)
    return r, 0.5 * float(r @ r), J.T @ r, 0.5 * float(r[rows] @ r[rows])


@pytest.mark.parametrize("gaps", ["[]", "[[200, 260], [400, 430]]"], ids=["no gap", "gaps"])
@pytest.mark.parametrize("mode", ["P", "PS"])
def test_factors_give_the_soft_cost_and_gradient_with_free_space(
        square_yaml, half_turn_overrides, mode, gaps) -> None:  # noqa: ANN001
    """F on (its default weight), from the paper's guess, where the probe's path crosses the
    guessed square: the factors' 0.5 sum ||r_f||^2 and sum J_f^T r_f are the NLP's soft cost
    and gradient, also on a log with gaps (F on every interval, the cut ones too, and the gap
    prior on the cut ones, where no motion term is)."""
    problem = load_problem(square_yaml, [*half_turn_overrides, "estimation.motion=soft",
                                         f"estimation.mode={mode}", f"data.simulate.gaps={gaps}",
                                         "estimation.initial_guess.partial_logs=false"])
    log, truth, _ = load_data(problem)
    s = stage_setup(problem, log, truth, None)
    st, n_x, w = s.nlp.structure, len(s.x0), 1e6
    assert "F" in st.optional_terms
    model = FactorModel(s.nlp, s.x0, s.p, s.free, centroid_weight=w)
    kinds = [f.kind for f in model.factors]
    cuts = list(st.cut_intervals)
    assert len(cuts) == (2 if gaps != "[]" else 0)
    assert kinds.count("interval") == len(st.intervals())
    # F: with the motion terms where every interval has them, else a factor per interval
    assert kinds.count("every_interval") == (st.n_knots - 1 if cuts else 0)
    assert kinds.count("cut") == len(cuts)
    x1 = s.x0.copy()
    x1[s.free] += np.random.default_rng(2).normal(0.0, 0.3, len(s.free))
    if cuts:  # the poses after the first gap moved on: the gap prior's hinges bite
        x1[s.nlp.layout.pose_slice.start + 3 * (cuts[0] + 1):
           s.nlp.layout.pose_slice.start + 3 * st.n_knots:3] += 40.0
    for x in (s.x0, x1):
        r, cost_ref, grad_ref, constant = _nlp_cost_and_gradient(s, x, w)
        f_rows = r[s.nlp.residual_blocks["F"]].reshape(st.n_knots - 1, -1)
        assert np.count_nonzero(f_rows) > 10  # F is active, not a zero block
        for j in cuts:  # ... on the cut intervals too (from the paper's guess)
            assert np.any(f_rows[j] != 0)
        if cuts and x is x1:
            assert r[s.nlp.residual_blocks["gap"]][0] > 0  # the first gap's linear hinge
        cost, grad, _ = _assemble(model, x, n_x)
        if "shape" not in kinds:
            cost += 2 * constant
        assert 0.5 * cost == pytest.approx(cost_ref, rel=1e-12)
        g_ref = grad_ref[s.free]  # the fixed entries are no variables of the graph
        np.testing.assert_allclose(grad[s.free], g_ref, rtol=1e-10, atol=1e-9 * np.abs(g_ref).max())
