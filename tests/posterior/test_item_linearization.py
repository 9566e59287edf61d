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
