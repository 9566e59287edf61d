"""Tests of the evaluation metrics (G of eq. 10, pose errors with gauge alignment, shape error)."""

import numpy as np
import pytest

from tactile_nlp.estimate.initial_guess import resample_polygon
from tactile_nlp.estimate.metrics import (
    G_metric,
    compose_offset,
    evaluate,
    hausdorff,
    pose_errors,
    shape_error,
    world_points,
)


@pytest.fixture(scope="module")
def poses() -> np.ndarray:
    t = np.linspace(0.0, 1.0, 50)
    return np.column_stack([20 * np.sin(3 * t), -10 * t, 2.0 * t])


def test_G_zero_for_truth(square, poses):
    assert G_metric(square, poses, square, poses) == pytest.approx(0.0, abs=1e-10)
    eight = resample_polygon(square, 8)  # corners and edge midpoints
    assert np.allclose(eight[1], [0.0, -50.0])
    assert G_metric(eight, poses, square, poses) == pytest.approx(0.0, abs=1e-10)


def test_G_hand_values(square, poses):
    mids = np.array([[0, -51], [51, 0], [0, 51], [-51, 0.0]])  # 1 mm outside each edge
    assert G_metric(mids, poses, square, poses) == pytest.approx(1.0, abs=1e-10)
    # every world pose shifted by (d, 0) in the world: points -> (+-d along x of true frame)
    d = 3.0
    moved = poses.copy()
    moved[:, 0] += d
    eight = resample_polygon(square, 8)
    local = world_points(eight, moved) - poses[:, None, :2]
    c, s = np.cos(poses[:, 2])[:, None], np.sin(poses[:, 2])[:, None]
    lx = c * local[..., 0] + s * local[..., 1]
    ly = -s * local[..., 0] + c * local[..., 1]
    # by hand for a square: distance to the boundary of |x|, |y| <= 50
    ax, ay = np.abs(lx) - 50, np.abs(ly) - 50
    out = np.hypot(np.maximum(ax, 0), np.maximum(ay, 0))
    inside = np.minimum(np.maximum(ax, ay), 0)
    dist = np.where((ax > 0) | (ay > 0), out, -inside)
    assert G_metric(eight, moved, square, poses) == pytest.approx(np.sqrt(np.mean(dist**2)))
    # without rotation: the two right corners and the two x-edge midpoints are d off, the
    # left corners slide along the horizontal edges and the y-edge midpoints too: 0
    flat = poses.copy()
    flat[:, 2] = 0.0
    moved_flat = flat.copy()
    moved_flat[:, 0] += d
    assert G_metric(eight, moved_flat, square, flat) == pytest.approx(d * np.sqrt(4 / 8))


def test_G_invariant_to_regauging(square, poses):
    shape = resample_polygon(square, 8) * 1.1 + [2.0, -1.0]
    phi, a = 0.7, np.array([5.0, -3.0])
    c, s = np.cos(phi), np.sin(phi)
    rot = np.array([[c, -s], [s, c]])
    shape2 = shape @ rot.T + a  # s' = R(phi) s + a
    # world unchanged: pose' composed with the inverse transform
    ainv = -(rot.T @ a)
    poses2 = compose_offset(poses, ainv, -phi)
    assert np.allclose(world_points(shape2, poses2), world_points(shape, poses))
    assert G_metric(shape2, poses2, square, poses) == pytest.approx(
        G_metric(shape, poses, square, poses)
    )


def test_pose_alignment_recovers_offset(poses):
    est = compose_offset(poses, np.array([7.0, -4.0]), 0.4)
    est[:, 2] += 2 * np.pi  # wrapping must not matter
    e = pose_errors(est, poses)
    assert e["rotation_rmse_deg"] == pytest.approx(np.rad2deg(0.4))
    assert e["translation_rmse_mm"] == pytest.approx(np.hypot(7, 4))
    assert e["aligned_translation_rmse_mm"] == pytest.approx(0.0, abs=1e-9)
    assert e["aligned_rotation_rmse_deg"] == pytest.approx(0.0, abs=1e-9)


def test_shape_error_and_evaluate(square, poses):
    assert shape_error(square, poses, square, poses) == pytest.approx(0.0, abs=1e-9)
    big = square * 1.02  # edges 1 mm outside
    assert shape_error(big, poses, square, poses) == pytest.approx(1.0, rel=0.05)
    assert hausdorff(big, poses, square, poses) == pytest.approx(np.sqrt(2), rel=0.01)
    ev = evaluate(big, poses, square, poses)
    assert set(ev) >= {"G_mm", "translation_rmse_mm", "aligned_rotation_rmse_deg",
                       "shape_error_mm"}
    with pytest.raises(ValueError):
        G_metric(square, poses, square, poses[:-1])


def test_touched_outline_error_counts_only_where_contacts_touched() -> None:
    """A square whose right face is 1 mm out, touched on the right face only: 1 mm RMS over
    about a quarter of the outline; touched on the left face only: 0."""
    from tactile_nlp.estimate.metrics import touched_outline_error

    true = np.array([[-50.0, -50.0], [50.0, -50.0], [50.0, 50.0], [-50.0, 50.0]])
    est = true.copy()
    est[1:3, 0] += 1.0
    right = np.column_stack([np.full(50, 50.0), np.linspace(-40, 40, 50)])
    left = right * np.array([-1.0, 1.0])
    r = touched_outline_error(est, true, right, within_mm=3.0)
    assert r["touched_rms_mm"] == pytest.approx(1.0, abs=0.02)
    assert 0.2 < r["touched_fraction"] < 0.25
    assert touched_outline_error(est, true, left, 3.0)["touched_rms_mm"] < 1e-9


def test_a_truth_in_degrees_is_named():
    from tactile_nlp.estimate.metrics import truth_in_degrees_warning

    est = np.linspace(0.0, 2.9, 400)  # the square's push turns the object about 2.9 rad
    assert truth_in_degrees_warning(est, est + 0.01) is None  # radians: no warning
    warning = truth_in_degrees_warning(est, np.rad2deg(est))
    assert warning is not None and "degrees" in warning and "166" in warning
    still = np.zeros(400)  # an object that hardly turns, with a truth that does not either
    assert truth_in_degrees_warning(still, still + 1e-3) is None


def test_a_solve_that_ends_further_from_the_truth_than_its_guess_gets_a_note():
    from tactile_nlp.estimate.metrics import guess_closer_note

    note = guess_closer_note(0.7187, 0.47)  # a real hexagon push in mode P
    assert note and "further from the truth than its initial guess" in note and "0.47" in note
    assert guess_closer_note(0.04, 11.6) is None  # the usual: the solve gets closer
    assert guess_closer_note(0.5, 0.47) is None  # within 10 %: no word
    assert guess_closer_note(0.09, 0.05) is None  # within 0.05 mm: no word
    assert guess_closer_note(None, 0.47) is None
