"""Tests of the paper's initial guess (Appendix) on simulated and synthetic contour following."""

import numpy as np
import pytest

from tactile_nlp.data.simulator import contour_following, default_step_mm
from tactile_nlp.estimate.initial_guess import (
    circle_shape,
    noisy_truth_guess,
    paper_guess,
    refine_translation,
    resample_polygon,
    truth_guess,
)
from tactile_nlp.estimate.metrics import G_metric, pose_errors
from tactile_nlp.model.geometry import (
    closest_boundary_point,
    ellipse_polygon,
    polygon_centroid,
    regular_polygon,
    to_object,
    to_world,
)


def truth_period(probe: np.ndarray, poses: np.ndarray) -> tuple[float, float]:
    """(knots per revolution, rotation per revolution) from the probe angle in the object frame."""
    rel = np.array([to_object(p[None, :], q)[0] for p, q in zip(probe, poses)])
    ang = np.unwrap(np.arctan2(rel[:, 1], rel[:, 0]))
    revs = (ang[-1] - ang[0]) / (2 * np.pi)
    return (len(ang) - 1) / revs, (poses[-1, 2] - poses[0, 2]) / revs


def simulate(vertices: np.ndarray, step: float | None = None, steps: int = 10000):
    """About 4 revolutions subsampled to ~400 knots."""
    step = default_step_mm(vertices, steps) if step is None else step
    log, _ = contour_following(vertices, 5.0, 0.25, steps, step, 10.0, probe_pushes=(40, 4, 80.0))
    return log.subsample(steps // 400)


def synthetic_log(vertices: np.ndarray, T: int = 400, revs: float = 4.0, radius: float = 5.0):
    """Kinematic contour following (no mechanics): probe at constant speed on the offset curve,
    object rotating 40 deg per revolution and swaying. Returns (probe, contact, normal, poses)."""
    psi = np.linspace(0, 2 * np.pi, 2000, endpoint=False)
    u = np.column_stack([np.cos(psi), np.sin(psi)])
    support = vertices[np.argmax(u @ vertices.T, axis=1)]
    path = resample_polygon(support + radius * u, 4000)
    s = (np.arange(T) * revs / T) % 1.0
    obj_probe = path[(s * len(path)).astype(int) % len(path)]
    t = np.arange(T)
    poses = np.column_stack(
        [15 * np.sin(2 * np.pi * t / 150), 0.05 * t, np.deg2rad(40.0) * t * revs / T]
    )
    probe, contact, normal = np.zeros((T, 2)), np.zeros((T, 2)), np.zeros((T, 2))
    for k in range(T):
        q, _, dist = closest_boundary_point(obj_probe[k], vertices)
        n = (obj_probe[k] - q) / dist  # (the returned normal can flip at acute vertices)
        probe[k] = to_world(obj_probe[k][None, :], poses[k])[0]
        contact[k] = to_world(q[None, :], poses[k])[0]
        c, sn = np.cos(poses[k, 2]), np.sin(poses[k, 2])
        normal[k] = [c * n[0] - sn * n[1], sn * n[0] + c * n[1]]
    return probe, contact, normal, poses


@pytest.fixture(scope="module")
def square_knots(square_log):
    """The square's 10,000-step log of 0.2 mm subsampled to 400 knots (as ``simulate``)."""
    return square_log(10000)[0].subsample(25)


def test_helpers(square):
    c = circle_shape(8, 30.0)
    assert c.shape == (8, 2) and np.allclose(np.hypot(*c.T), 30.0)
    (ax, ay), (bx, by) = c[1] - c[0], c[2] - c[1]
    assert ax * by - ay * bx > 0  # counter-clockwise
    r = resample_polygon(square, 8)
    assert np.allclose(r[::2], square) and np.allclose(r[1], [0, -50])
    g = truth_guess(r, np.zeros((5, 3)))
    assert g.method == "truth"
    n = noisy_truth_guess(r, np.zeros((5, 3)), 1.0, 2.0, 0.5, np.random.default_rng(0))
    assert n.poses.shape == (5, 3) and not np.allclose(n.shape, r)


def test_square_guess(square, square_knots):
    log = square_knots
    assert abs(len(log) - 400) <= 1
    g = paper_guess(log.contact, log.normal, 8, 30.0)
    period, dtheta = truth_period(log.probe, log.true_pose)
    assert g.method == "corners" and g.n_corners == 4
    assert abs(g.period - period) < 0.05 * period
    assert abs(np.rad2deg(g.dtheta_per_rev - dtheta)) < 2.0
    e = pose_errors(g.poses, log.true_pose)
    assert e["rotation_rmse_deg"] < 5.0
    # the windowed mean cannot follow the sway of the object within a revolution (~17 mm);
    # the least-squares refinement does
    assert e["translation_rmse_mm"] < 25.0
    ref = g.poses.copy()
    ref[:, :2] = refine_translation(log.contact, log.normal, g.poses[:, 2], g.period)
    assert pose_errors(ref, log.true_pose)["translation_rmse_mm"] < 10.0
    G = G_metric(g.shape, g.poses, square, log.true_pose)
    print(f"square: G of the guess {G:.1f} mm, {e}")
    assert 0.0 < G < 30.0


@pytest.mark.parametrize("contact_mm", [0.5, 2.0, 4.0])
def test_noisy_contacts_find_corners_by_the_normal_turn(square_knots, contact_mm):
    """Contact noise buries the corners in the contact curvature (the paper's signal); the
    normals' turn rate keeps them, and the guess keeps the noise-free period and rotation."""
    log = square_knots
    rng = np.random.default_rng(1)
    noisy = log.contact + rng.normal(0.0, contact_mm, log.contact.shape)
    g = paper_guess(noisy, log.normal, 8, 30.0)
    period, dtheta = truth_period(log.probe, log.true_pose)
    assert g.method == "normal-turn corners" and g.n_corners == 4
    assert abs(g.period - period) < 0.05 * period
    assert abs(np.rad2deg(g.dtheta_per_rev - dtheta)) < 2.0


def test_turn_profile_peaks_at_corners():
    from tactile_nlp.estimate.initial_guess import turn_profile

    phi = np.concatenate([np.zeros(10), np.linspace(0, np.pi / 2, 4)[1:], np.full(10, np.pi / 2)])
    prof = turn_profile(phi, smooth=1)
    assert prof[0] == prof[-1] == 0.0
    assert np.argmax(prof) in (10, 11)
    assert prof[5] == 0.0 and prof[11] == pytest.approx(np.pi / 6)


def hexagon() -> np.ndarray:
    v = np.array([[60, 0], [35, 45], [-20, 55], [-60, 10], [-40, -40], [20, -50.0]])
    return v - np.array(polygon_centroid(v))


@pytest.mark.parametrize("name", ["ellipse", "hexagon"])
def test_other_shapes_simulated(name):
    v = ellipse_polygon(60, 40, 64) if name == "ellipse" else hexagon()
    log = simulate(v)
    g = paper_guess(log.contact, log.normal, 8, 30.0)
    e = pose_errors(g.poses, log.true_pose)
    print(name, g.method, g.n_corners, e)
    assert e["rotation_rmse_deg"] < 6.0


@pytest.mark.parametrize("shape", ["triangle", "rectangle"])
def test_synthetic_polygons(shape):
    # the simulator jams at the 60 deg corners of the triangle, hence kinematic data
    if shape == "triangle":
        v = regular_polygon(3, 120 / np.sqrt(3), phase=np.pi / 2)
    else:
        v = np.array([[-60, -30], [60, -30], [60, 30], [-60, 30.0]])
    probe, contact, normal, poses = synthetic_log(v)
    g = paper_guess(contact, normal, 8, 30.0)
    assert g.method == "corners" and g.n_corners == len(v)
    assert abs(g.period - 100.0) < 2.0
    assert pose_errors(g.poses, poses)["rotation_rmse_deg"] < 5.0


def test_circle_does_not_raise():
    probe, contact, normal, poses = synthetic_log(regular_polygon(64, 50.0))
    g = paper_guess(contact, normal, 8, 30.0)
    assert g.method in ("signature", "normals")
    assert np.all(np.isfinite(g.poses)) and np.isfinite(g.period)


def test_short_input_raises():
    with pytest.raises(ValueError, match="at least"):
        paper_guess(np.zeros((10, 2)), np.tile([1.0, 0.0], (10, 1)), 8, 30.0)



@pytest.mark.parametrize("revs", [1.0, 4.0])
def test_clockwise_following_gets_the_same_period(revs):
    """A smooth outline followed clockwise (the mirror image of a counter-clockwise log):
    its normals turn back, and the period must not come out negative (it did, clipped to
    2 knots, and the batch estimate of a clockwise log diverged)."""
    probe, contact, normal, poses = synthetic_log(regular_polygon(64, 50.0), revs=revs)
    ccw = paper_guess(contact, normal, 8, 30.0)
    mirror = np.array([-1.0, 1.0])
    cw = paper_guess(contact * mirror, normal * mirror, 8, 30.0)
    assert 0.6 * 400 / revs < ccw.period < 1.1 * 400 / revs  # not clipped to 2 knots
    assert cw.period == pytest.approx(ccw.period, rel=1e-9)
    assert cw.dtheta_per_rev == pytest.approx(-ccw.dtheta_per_rev, abs=1e-9)
