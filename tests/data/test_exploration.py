"""Tests of the contour-following simulator (tactile_nlp.data.simulator)."""

from __future__ import annotations

import numpy as np
import pytest

from tactile_nlp.config.data_settings import NoiseSpec
from tactile_nlp.data.simulator import add_observation_noise, contour_following
from tactile_nlp.model.geometry import ellipse_polygon, point_polygon_distance, to_object
from tactile_nlp.model.mechanics import limit_surface_c, push_twist, step_normal

RADIUS, MU, STEP = 5.0, 0.25, 0.2
KW = dict(probe_radius=RADIUS, mu_c=MU, step_mm=STEP, push_angle_deg=10.0)


@pytest.fixture(scope="module")
def square_run(square_log):
    return square_log(800)  # the square with KW's probe, friction, step and push angle


def _probe_gap(log, v):
    obj = np.array([to_object(p[None], q)[0] for p, q in zip(log.probe, log.true_pose)])
    return point_polygon_distance(obj, v) - RADIUS


def _contact_gap(log, v):
    obj = np.array([to_object(p[None], q)[0] for p, q in zip(log.contact, log.true_pose)])
    return point_polygon_distance(obj, v)


def _model_residual(log, c, mid_step=True):
    """Max |pose[k+1] - pose[k] - push_twist(...)| per step, with the mid-step or start normal."""
    out = []
    for k in range(len(log) - 1):
        pose = log.true_pose[k]
        r = log.contact[k] - pose[:2]
        n = step_normal(log.normal[k], log.normal[k + 1]) if mid_step else log.normal[k]
        vp = log.probe[k + 1] - log.probe[k]
        tw = push_twist(r[0], r[1], n[0], n[1], vp[0], vp[1], c, MU).twist
        pred = pose + np.array([tw.vx, tw.vy, tw.omega], dtype=float)
        out.append(np.abs(log.true_pose[k + 1] - pred).max())
    return np.array(out)


def test_contact_geometry(square, square_run):
    log, info = square_run
    assert len(log) == 800 and log.true_pose.shape == (800, 3)
    assert np.abs(_probe_gap(log, square)).max() < 1e-9
    assert np.abs(_contact_gap(log, square)).max() < 1e-9
    assert np.allclose(np.linalg.norm(log.normal, axis=1), 1.0, atol=1e-12)
    # normal points from the contact to the probe centre, which is one radius away
    assert np.allclose(log.probe - log.contact, RADIUS * log.normal, atol=1e-9)
    assert info.max_contact_error_mm < 1e-9
    assert info.c == pytest.approx(limit_surface_c(square))


def test_object_moves_and_both_branches(square_run):
    log, info = square_run
    assert info.translation_mm > 1.0 and abs(info.rotation_rad) > 0.01
    assert info.rotation_rad == pytest.approx(log.true_pose[-1, 2] - log.true_pose[0, 2])
    assert info.revolutions > 0.1
    s = info.sticking[:-1]
    assert set(np.unique(s)) == {0.0, 1.0}
    assert 0 < info.stick_fraction < 1 and info.stick_fraction == pytest.approx(s.mean())
    # the probe advances by roughly one commanded step per sample
    travel = np.hypot(*np.diff(log.probe, axis=0).T)
    assert np.median(travel) == pytest.approx(STEP, rel=0.2)
    # starts in contact near the lower-left corner
    assert np.all(log.probe[0] < -45)


def test_motion_model_reproduces_log(square_run):
    """The module's promise: the log reproduces the motion through push_twist with the
    mid-step normal to ~0.1 % of a step, 2 % at edge-to-vertex transitions."""
    log, info = square_run
    res = _model_residual(log, info.c) / STEP
    assert np.median(res) < 1e-3 and np.quantile(res, 0.95) < 1e-3
    assert res.max() < 0.02
    # the start-of-step normal is a worse model of the same data
    assert _model_residual(log, info.c, mid_step=False).max() > res.max() * STEP


def test_step_normal_is_unit_bisector():
    n0, n1 = np.array([1.0, 0.0]), np.array([0.0, 1.0])
    assert np.allclose(step_normal(n0, n1), [np.sqrt(0.5), np.sqrt(0.5)])
    rows = step_normal(np.array([[0.0, -1.0], [1.0, 0.0]]), np.array([[0.0, -1.0], [0.6, 0.8]]))
    assert np.allclose(rows, [[0, -1], np.array([2.0, 1.0]) / np.sqrt(5.0)])


def test_no_push_keeps_object_still(square):
    mask = np.zeros(300, dtype=bool)
    mask[100:150] = True
    log, info = contour_following(square, steps=300, no_push=mask, **KW)
    assert np.array_equal(log.true_pose[101:151], np.repeat(log.true_pose[100:101], 50, axis=0))
    assert np.abs(log.true_pose[200] - log.true_pose[150]).max() > 1e-3
    assert np.abs(_probe_gap(log, square)).max() < 1e-9
    assert np.hypot(*(log.probe[150] - log.probe[100])) > 20 * STEP * 0.5


def test_reproducible_and_motion_noise(square):
    a, _ = contour_following(square, steps=300, motion_pct=5.0, rng=np.random.default_rng(7), **KW)
    b, _ = contour_following(square, steps=300, motion_pct=5.0, rng=np.random.default_rng(7), **KW)
    c, _ = contour_following(square, steps=300, **KW)
    d, _ = contour_following(square, steps=300, **KW)
    for x, y in ((a, b), (c, d)):
        for f in ("probe", "contact", "normal", "true_pose"):
            assert np.array_equal(getattr(x, f), getattr(y, f))
    assert np.abs(a.true_pose - c.true_pose).max() > 1e-3
    # noisy motion still keeps the probe in contact with the moved object
    assert np.abs(_probe_gap(a, square)).max() < 1e-9


def test_ellipse():
    v = ellipse_polygon(60, 40, 64)
    log, info = contour_following(v, steps=600, **KW)
    assert np.abs(_probe_gap(log, v)).max() < 1e-9
    assert np.abs(_contact_gap(log, v)).max() < 1e-9
    assert np.allclose(log.probe - log.contact, RADIUS * log.normal, atol=1e-9)
    assert info.translation_mm > 0.5 and abs(info.rotation_rad) > 1e-3
    assert _model_residual(log, info.c).max() < 0.02 * STEP


def test_observation_noise(square_run):
    log, _ = square_run
    noise = NoiseSpec(contact_mm=0.5, normal_deg=3.0, probe_mm=0.2)
    a = add_observation_noise(log, noise, np.random.default_rng(1))
    b = add_observation_noise(log, noise, np.random.default_rng(1))
    c = add_observation_noise(log, noise, np.random.default_rng(2))
    assert np.allclose(np.linalg.norm(a.normal, axis=1), 1.0, atol=1e-12)
    for f in ("probe", "contact", "normal"):
        assert np.array_equal(getattr(a, f), getattr(b, f))
        assert not np.array_equal(getattr(a, f), getattr(c, f))
    assert np.std(a.contact - log.contact) == pytest.approx(0.5, rel=0.1)
    assert np.std(a.probe - log.probe) == pytest.approx(0.2, rel=0.1)
    cross = log.normal[:, 0] * a.normal[:, 1] - log.normal[:, 1] * a.normal[:, 0]
    ang = np.arctan2(cross, np.sum(log.normal * a.normal, axis=1))
    assert np.rad2deg(np.std(ang)) == pytest.approx(3.0, rel=0.1)
    assert np.array_equal(a.true_pose, log.true_pose) and a.true_pose is not log.true_pose
    z = add_observation_noise(log, NoiseSpec(), np.random.default_rng(3))
    assert np.allclose(z.contact, log.contact) and np.allclose(z.normal, log.normal)
    assert np.array_equal(z.probe, log.probe)
