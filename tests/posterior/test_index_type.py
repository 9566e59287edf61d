"""The posterior with 32-bit sparse indices (chain_linalg.INDEX, the memory-saving default) is
the posterior with 64-bit ones, to 1e-9 relative (the graph's triplets, whose patterns
hold most indices), on the square and on a log with a contact
gap, for the plain and the robust covariance."""

from __future__ import annotations

import numpy as np
import pytest

from tactile_nlp.config.problem import load_problem
from tactile_nlp.estimate.pipeline import estimate, load_data
from tactile_nlp.posterior import chain_linalg, uncertainty


@pytest.fixture(scope="module", params=["square", "gap"])
def solved(request, square_yaml, tiny_overrides):  # noqa: ANN001, ANN201
    extra = ["data.simulate.gaps=[[250,300]]"] if request.param == "gap" else []
    # an iterate (20 IPOPT iterations a solve), not the minimum: the index type changes
    # nothing at any (the staged solve to the minimum took 250 iterations)
    problem = load_problem(square_yaml, [*tiny_overrides, *extra,
                                         "estimation.uncertainty.enabled=false",
                                         "estimation.solver.max_iter=20"])
    log, truth, _ = load_data(problem)
    return problem, estimate(problem, log, truth)


def _posterior(est, spec, index, monkeypatch, method):  # noqa: ANN001, ANN202
    monkeypatch.setattr(chain_linalg, "INDEX", index)
    monkeypatch.setattr(uncertainty, "LINEARIZATION", "graph")  # the triplet patterns
    monkeypatch.setattr(uncertainty, "_EVALUATORS", {})  # patterns made with this index type
    post = uncertainty.posterior(est.nlp, est.solve.x, est.p, est.lbx, est.ubx, spec.noise,
                                 method)
    n = est.nlp.layout.n_points
    return post.pose_cov(), post.covariance(np.arange(2 * n)), post.components


@pytest.mark.parametrize("method", ["plain", "robust"])
def test_32_bit_indices_change_nothing(solved, monkeypatch, method) -> None:  # noqa: ANN001
    problem, est = solved
    if problem.data.simulate.gaps:
        assert est.nlp.structure.cut_intervals  # the gap is cut out of the motion model
    spec = problem.estimation.uncertainty
    wide = _posterior(est, spec, np.int64, monkeypatch, method)
    narrow = _posterior(est, spec, np.int32, monkeypatch, method)
    assert uncertainty._EVALUATORS  # the evaluator was made anew, with int32 patterns
    pattern = next(iter(uncertainty._EVALUATORS.values())).patterns[0]
    assert pattern[1].dtype == np.int32
    for a, b in zip(wide[:2], narrow[:2]):
        assert np.all(np.isfinite(a)) and np.max(np.abs(a)) > 0
        np.testing.assert_allclose(b, a, rtol=1e-9, atol=1e-9 * np.max(np.abs(a)))
    assert narrow[2].keys() == wide[2].keys()
    for g in wide[2]:
        assert narrow[2][g] == pytest.approx(wide[2][g], rel=1e-9)
