"""The shape problems: the simulator gets round every shape and the guess adapts to it."""

from __future__ import annotations

import pytest

from tactile_nlp.config.problem import load_problem
from tactile_nlp.estimate.pipeline import load_data, make_guess
from tactile_nlp.nlp.formulation import prepare_data

SHORT = ["data.simulate.steps=6000", "estimation.subsample=10"]


@pytest.mark.parametrize(
    "name, method, corners",
    [("triangle", "corners", 3), ("hexagon", "corners", 6), ("ellipse", "signature", 0)],
)
def test_contour_following_and_guess(problems_dir, name, method, corners):
    problem = load_problem(problems_dir / f"{name}.yaml", SHORT)
    log, truth, info = load_data(problem)
    # ~4 revolutions in 10,000 steps: over two in 6,000 (no jam at acute corners)
    assert info.revolutions > 2.0 and info.max_contact_error_mm < 1e-6
    data = prepare_data(log, 10, problem.estimation.prediction)
    guess = make_guess(problem, data, problem.estimation.control_points, truth)
    # the estimator never assumes a corner count; on these 2.4-revolution logs (T = 600)
    # the contact curvature misses the polygons' corners, the normals' turn rate finds them
    if method == "signature":
        # no corners: the radius signature, or the normals' turn rate, which peaks twice a
        # revolution at the ends of the major axis (on this log: period 248 knots, truth 247)
        assert (guess.method, guess.n_corners) in (("signature", 0), ("normal-turn corners", 2))
    else:
        assert guess.method in ("corners", "normal-turn corners")
        assert guess.n_corners == corners
    assert 50.0 < guess.period < 400.0
