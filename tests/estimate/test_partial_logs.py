"""The guesses for partial logs (tactile_nlp.estimate.partial_logs) on the pentagon pushed along a
quarter of its outline: the revolution test, the known-shape guesses with and without a
first pose (against the paper's), the circle behind the first contact."""

import numpy as np
import pytest

from tactile_nlp.data.simulator import contour_following
from tactile_nlp.estimate.initial_guess import circle_shape, paper_guess
from tactile_nlp.estimate.metrics import pose_errors
from tactile_nlp.model.geometry import polygon_centroid


@pytest.fixture(scope="module")
def square_knots(square_log):
    """The square's 10,000-step log at 400 knots (about four revolutions)."""
    log, _ = square_log(10000)
    return log.subsample(25)



@pytest.fixture(scope="module")
def pentagon_push(pentagon):
    """The irregular pentagon (about its centroid) pushed 500 steps of 0.2 mm from its
    lower-left corner: about a quarter of its outline, the object turning and moving."""
    from tactile_nlp.nlp.formulation import prepare_data

    v = pentagon - np.array(polygon_centroid(pentagon))
    log, info = contour_following(v, 5.0, 0.25, 500, 0.2, 10.0, probe_pushes=(40, 4, 80.0))
    return v, log, info.c, prepare_data(log, 10)


def test_revolutions_tell_a_partial_log(square_knots, pentagon_push):
    from tactile_nlp.estimate.partial_logs import is_partial, revolutions

    normal = square_knots.normal
    assert revolutions(normal) > 3 and not is_partial(normal)
    assert is_partial(pentagon_push[3].normal)


def test_known_shape_guess_from_the_first_pose_is_the_dead_reckoning(pentagon_push):
    from tactile_nlp.estimate.partial_logs import known_shape_guess

    v, log, c, data = pentagon_push
    g = known_shape_guess(v, data.contact, data.normal, data.steps, data.motion_intervals, c,
                          0.25, pose=log.true_pose[0])
    assert g.method == "pose + dead reckoning"
    err = g.poses - log.true_pose[data.knots]  # the model is the simulator's
    assert np.max(np.abs(err[:, :2])) < 0.05 and np.max(np.abs(err[:, 2])) < 1e-3
    moved = log.true_pose[data.knots[-1]] - log.true_pose[0]
    assert np.hypot(*moved[:2]) > 2.0 and abs(moved[2]) > np.radians(1)  # a real push


def test_known_shape_guess_without_a_pose_fits_the_outline(pentagon_push):
    """No pose: the outline fitted to the first contact and normal, the candidate whose dead
    reckoning fits every contact best; the paper's guess, which assumes a revolution, turns
    the object the wrong way."""
    from tactile_nlp.estimate.partial_logs import known_shape_guess

    v, log, c, data = pentagon_push
    g = known_shape_guess(v, data.contact, data.normal, data.steps, data.motion_intervals, c,
                          0.25)
    assert g.method == "outline fit + dead reckoning"
    e = pose_errors(g.poses, log.true_pose[data.knots])
    assert e["translation_rmse_mm"] < 1.0 and e["rotation_rmse_deg"] < 1.0
    paper = paper_guess(data.contact, data.normal, 5, 30.0)
    assert pose_errors(paper.poses, log.true_pose[data.knots])["rotation_rmse_deg"] > 10


def test_partial_guess_is_a_circle_through_the_first_contact(pentagon_push):
    from tactile_nlp.estimate.partial_logs import partial_guess
    from tactile_nlp.model.mechanics import limit_surface_c

    _, log, _, data = pentagon_push
    g = partial_guess(data.contact, data.normal, data.steps, data.motion_intervals, 8, 30.0,
                      0.25)
    assert np.allclose(g.shape, circle_shape(8, 30.0))
    assert g.poses[0, 2] == 0.0
    np.testing.assert_allclose(np.hypot(*(data.contact[0] - g.poses[0, :2])), 30.0)
    np.testing.assert_allclose(g.poses[0, :2], data.contact[0] - 30.0 * data.normal[0])
    from tactile_nlp.estimate.partial_logs import dead_reckoning_knots

    again = dead_reckoning_knots(data.steps, data.motion_intervals, g.poses[0],
                                 float(limit_surface_c(g.shape)), 0.25)
    np.testing.assert_allclose(g.poses, again)  # feasible for the hard motion constraints
    posed = partial_guess(data.contact, data.normal, data.steps, data.motion_intervals, 8,
                          30.0, 0.25, pose=log.true_pose[0])
    assert np.allclose(posed.poses[0], log.true_pose[0])  # centred there, through contact 0
    r = np.hypot(*posed.shape[0])
    np.testing.assert_allclose(r, np.hypot(*(data.contact[0] - log.true_pose[0, :2])))
