"""The tracker's early estimate (tactile_nlp.online.tracker): the start-up window grows to
hold every knot so far, so the estimate is usable from the first contacts on, and each
update publishes its posterior band (tactile_nlp.online.window.last_knot_covariance), which
shrinks as the contacts accumulate and says how much is known."""

from __future__ import annotations

import numpy as np
import pytest

from tactile_nlp.config.problem import load_problem
from tactile_nlp.estimate.metrics import (
    G_metric,
    revolutions,
    to_frames,
    touched_error,
    touched_outline,
    world_points,
)
from tactile_nlp.estimate.pipeline import load_data
from tactile_nlp.model.geometry import point_polygon_distance
from tactile_nlp.online.arrival import null_space
from tactile_nlp.online.replay import replay
from tactile_nlp.online.tracker import GAUGE_WEIGHT, Tracker
from tactile_nlp.online.window import last_knot_covariance, z_index
from tactile_nlp.online.window_solvers import band_function

# about 1.5 revolutions in 125 knots (83 knots a revolution): the start-up ends at about 112
ONE_AND_A_HALF = ["data.simulate.steps=1500", "data.simulate.step_mm=0.5",
                  "estimation.subsample=12"]


@pytest.fixture(scope="module")
def early_run(square_yaml):
    """Every update of the start-up and after, with its G, its error where the contacts
    have touched the outline, the revolutions so far (true, for evaluation) and the
    error of each control point against its band."""
    problem = load_problem(square_yaml, ONE_AND_A_HALF)
    log, truth, _ = load_data(problem)
    tracker = Tracker(problem)
    rows: list[dict] = []

    def observe(rep, _taken):
        s = rep.updates[-1].state
        knots = tracker.knot_rows()[: s.knot + 1]
        poses = truth.poses[knots]
        local = to_frames(log.contact[knots][:, None, :], poses)[:, 0]
        # each control point's distance to the true outline, in the true frame of the newest
        # knot (the published pose)
        pts = to_frames(world_points(s.shape, s.pose[None]), poses[-1:])[0]
        rows.append(dict(
            knot=s.knot, phase=s.phase, band=s.shape_sd_mm.copy(), band_knot=s.band_knot,
            rev=float(revolutions(local)[-1]),
            G=G_metric(s.shape, tracker.knot_poses()[: s.knot + 1], truth.vertices, poses),
            touched=touched_error(s.shape, s.pose, touched_outline(truth.vertices, local),
                                  poses[-1]),
            point_error=point_polygon_distance(pts, truth.vertices)))

    replay(tracker, log, observe=observe)
    return tracker, rows


def test_the_outline_is_accurate_where_touched_after_half_a_revolution(early_run):
    _, rows = early_run
    after = [r for r in rows if r["rev"] >= 0.5]
    assert after and after[0]["phase"] == "start-up"  # long before the start-up batch
    worst = max(r["touched"] for r in after)
    assert worst < 1.0, worst  # 0.15 mm on this log
    # before the first corner has been rounded, nothing of the sort holds (the test can fail)
    assert max(r["G"] for r in rows[:10]) > 5.0


def test_the_estimate_after_one_revolution_is_the_batch_quality(early_run):
    _, rows = early_run
    first = next(r for r in rows if r["rev"] >= 1.0)
    assert first["phase"] == "start-up" and first["G"] < 0.2, first["G"]  # 0.038 mm


def test_the_band_shrinks_as_contacts_accumulate(early_run):
    _, rows = early_run
    assert all(np.isfinite(r["band"]).all() for r in rows)
    bands = {r["band_knot"]: np.median(r["band"]) for r in rows if r["phase"] == "start-up"}
    seq = [bands[k] for k in sorted(bands)]
    assert len(seq) > 20  # recomputed at a falling rate, not once
    # information only accumulates: each band at most a little above the one before
    assert all(b <= 1.1 * a for a, b in zip(seq, seq[1:]))
    assert seq[0] > 10.0 and seq[-1] < 0.05 * seq[0]  # 16.8 mm -> 0.45 mm
    one = next(r for r in rows if r["rev"] >= 1.0)
    assert np.median(one["band"]) < 1.0


def test_the_band_covers_the_error_of_each_control_point(early_run):
    """The band says how much is known: early on, when the estimate is far off, the band
    is wide. Each control point's distance to the true outline is within 3 of its sds (a
    band from an earlier knot is the wider one) plus 0.1 mm (the softmin corner rounding
    and the estimator's bias at the corners, which no covariance has)."""
    _, rows = early_run
    ratio = [np.max(r["point_error"] / (3 * r["band"] + 0.1)) for r in rows]
    assert max(ratio) <= 1.0, (max(ratio), rows[int(np.argmax(ratio))]["knot"])


def test_the_band_is_the_dense_gauss_newton_covariance(square_yaml, tiny_overrides):
    """last_knot_covariance (every pose marginalised, one knot at a time) against the
    dense covariance of the window: J^T J on the manifold of the constraints, theta_0
    fixed."""
    problem = load_problem(square_yaml, tiny_overrides)
    log, _, _ = load_data(problem)
    tracker = Tracker(problem)
    rows = 15 * problem.estimation.subsample  # 15 knots: the start-up, window of 20
    replay(tracker, log.slice(0, rows))
    assert tracker.first == 0 and tracker.phase == "start-up"
    w = tracker._window(0)[0]
    p = tracker._parameters(w, 0)
    lin, lay = w.linearization, w.nlp.layout
    cov = last_knot_covariance(lin, tracker.x, p, GAUGE_WEIGHT, (2,))
    _, jac, _, jg = lin.at(tracker.x, p)
    fixed = lay.pose_slice.start + 2  # theta of knot 0
    free = np.setdiff1d(np.arange(lay.n_x), [fixed])
    z = null_space(jg[:, free])
    dense = np.zeros((lay.n_x, lay.n_x))
    jz = jac[:, free] @ z
    dense[np.ix_(free, free)] = z @ np.linalg.inv(jz.T @ jz) @ z.T
    idx = z_index(lay, lay.n_knots - 1)
    # the stiff gauge row (1e4 / rad) against the exact fix: 1e-7 of the largest entry
    ref = dense[np.ix_(idx, idx)]
    np.testing.assert_allclose(cov, ref, rtol=0, atol=1e-6 * np.abs(ref).max())
    # the tracker's band: the same covariance from one solve of the Gauss-Newton KKT system
    lbx, ubx = tracker.bounds(w)
    kkt = np.asarray(band_function(w)(tracker.x, p, (lbx == ubx).astype(float)))
    # (its regularisation, 1e-9 on the Gauss-Newton Hessian and 1e-12 on the constraints,
    # moves it by about 1e-6 of the largest entry)
    np.testing.assert_allclose(kkt, ref, rtol=0, atol=1e-5 * np.abs(ref).max())
    sd, pose_sd = tracker.band()
    n = lay.n_points
    assert np.allclose(pose_sd, np.sqrt(np.diag(ref)[2 * n: 2 * n + 3]), rtol=1e-5)
    for i in range(n):
        block = ref[np.ix_([i, n + i], [i, n + i])]
        assert sd[i] == pytest.approx(np.sqrt(np.linalg.eigvalsh(block).max()), rel=1e-5)
