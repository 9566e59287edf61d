"""The factor view of the soft cost (tactile_nlp.peers.factors) against the pipeline's
residual vector and structured Jacobian: the same cost, gradient and Gauss-Newton matrix,
with the gauge held out of the variables."""

from __future__ import annotations

import numpy as np
import pytest

from tactile_nlp.peers import stage_setup
from tactile_nlp.peers.factors import FactorModel
from tactile_nlp.peers.trf import BufferedResiduals
from tactile_nlp.pipeline import load_data
from tactile_nlp.problem import load_problem

pytest.importorskip("scipy")


@pytest.fixture(scope="module", params=["PS", "P"])
def setup(request, square_yaml, tiny_overrides):  # noqa: ANN001, ANN201
    """The tiny square, soft, shape and poses (PS: theta of knot 0 fixed) or poses only (P:
    the shape fixed), its NLP and start."""
    problem = load_problem(square_yaml, [*tiny_overrides, "estimation.motion=soft",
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


def test_factors_need_the_soft_cost(square_yaml, tiny_overrides) -> None:
    from tactile_nlp.pipeline import estimate, with_estimation

    problem = load_problem(square_yaml, tiny_overrides)
    log, truth, _ = load_data(problem)
    from dataclasses import replace

    e = problem.estimation
    est = estimate(with_estimation(problem, solver=replace(e.solver, max_iter=1),
                                   continuation=replace(e.continuation, enabled=False)),
                   log, truth)
    with pytest.raises(ValueError, match="least squares"):
        FactorModel(est.nlp, est.x0, est.p, np.arange(len(est.x0)), 1e6)
