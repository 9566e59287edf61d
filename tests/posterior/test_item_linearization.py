"""The posterior covariance of a structured solve, whose NLP graph is never built: from the
item blocks' Jacobians, the same as from the built NLP's (square, and a log with a gap;
the plain and the robust estimator)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from tactile_nlp.config.problem import load_problem
from tactile_nlp.estimate.pipeline import estimate, load_data
from tactile_nlp.nlp.formulation import build
from tactile_nlp.posterior import uncertainty


@pytest.mark.parametrize("extra", [[], ["data.simulate.gaps=[[1000,1150]]",
                                        "estimation.uncertainty.method=robust"]])
def test_structured_covariance_without_the_graph_matches_the_built_nlps(
        square_yaml, short_overrides, extra):
    problem = load_problem(square_yaml, short_overrides + extra
                           + ["estimation.solver.method=structured"])
    log, truth, _ = load_data(problem)
    est = estimate(problem, log, truth)
    assert est.solve.stats.get("solver") == "structured"
    assert not est.nlp.is_built  # the solve, the checks and the covariance needed no graph
    assert est.posterior is not None
    built = build(est.nlp.structure, est.nlp.terms)
    ref, _ = uncertainty.of_estimate(replace(est, nlp=built), problem.estimation.uncertainty)
    mine = est.posterior
    assert mine.method == ref.method and mine.warnings == ref.warnings
    np.testing.assert_allclose(mine.pose_cov(), ref.pose_cov(), rtol=1e-8, atol=1e-14)
    idx = np.arange(2 * est.nlp.layout.n_points)
    np.testing.assert_allclose(mine.covariance(idx), ref.covariance(idx), rtol=1e-8,
                               atol=1e-14)
    assert mine.variance_factor == pytest.approx(ref.variance_factor, rel=1e-10)


@pytest.fixture(scope="module", params=["square", "gap"])
def built_solve(request, square_yaml, tiny_overrides):  # noqa: ANN001, ANN201
    """An IPOPT solve (its NLP built symbolically) of the tiny square, or of it with a gap."""
    extra = ["data.simulate.gaps=[[250,300]]"] if request.param == "gap" else []
    problem = load_problem(square_yaml, [*tiny_overrides, *extra,
                                         "estimation.uncertainty.enabled=false"])
    log, truth, _ = load_data(problem)
    est = estimate(problem, log, truth)
    if extra:
        assert est.nlp.structure.cut_intervals  # the gap is cut out of the motion model
    return problem, est


@pytest.mark.parametrize("method", ["plain", "robust"])
def test_item_blocks_give_the_graphs_covariance(built_solve, monkeypatch, method) -> None:  # noqa: ANN001
    """The linearisation from the terms' item blocks (kept as blocks) against the built
    NLP's CasADi Jacobians (as triplets), on one built NLP: every number the posterior
    reports, to 1e-9 relative."""
    problem, est = built_solve
    spec = replace(problem.estimation.uncertainty, method=method)
    out = {}
    for source in ("graph", "items"):
        monkeypatch.setattr(uncertainty, "LINEARIZATION", source)
        post, rec = uncertainty.of_estimate(est, spec)
        kind = type(post.linearization.J).__name__
        assert kind == ("Sparse" if source == "graph" else "BlockSparse")
        n = est.nlp.layout.n_points
        out[source] = (post, rec, post.pose_cov(), post.covariance(np.arange(2 * n)))
    (pg, rg, *ref), (pi, ri, *mine) = out["graph"], out["items"]
    for a, b in zip(ref, mine):
        assert np.max(np.abs(a)) > 0
        np.testing.assert_allclose(b, a, rtol=1e-9, atol=1e-9 * np.max(np.abs(a)))
    assert pi.components.keys() == pg.components.keys()
    for g in pg.components:
        assert pi.components[g] == pytest.approx(pg.components[g], rel=1e-9)
    assert pi.variance_factor == pytest.approx(pg.variance_factor, rel=1e-9)
    assert pi.noise.motion_frac == pytest.approx(pg.noise.motion_frac, rel=1e-9, abs=1e-15)
    assert pi.stationarity_sigma == pytest.approx(pg.stationarity_sigma, rel=1e-6)
    np.testing.assert_allclose(ri.poses_std, rg.poses_std, rtol=1e-9)
    assert pi.warnings == pg.warnings and pi.block_knots == pg.block_knots
