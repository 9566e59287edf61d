"""Mode P online: the tracker with a known outline on imported pushes (the synthetic push
of tests/importers and a real MIT push when the shared data is there): no start-up, the
window starts at the problem's first pose and holds it; the estimates track the Vicon
poses as closely as the batch does."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from mit_synthetic import build_push, shared_dir

from tactile_nlp.cli import main
from tactile_nlp.config.problem import load_problem
from tactile_nlp.estimate.metrics import evaluate
from tactile_nlp.estimate.pipeline import estimate, load_data
from tactile_nlp.online.replay import replay
from tactile_nlp.online.tracker import Tracker

REAL_PUSH = (shared_dir() / "data" / "mit-push" / "h5" /
             "motion_surface=abs_shape=hex_a=0_v=100_i=1.000_s=0.600_t=0.000.h5")


def tracked(h5: Path, out: Path, contacts: str = "force") -> tuple:
    """Import the push, track it in mode P and solve it in batch."""
    assert main(["import", "mit-push", str(h5), "--out", str(out), "--contacts", contacts]) == 0
    problem = load_problem(out / "problem.yaml")
    assert problem.estimation.mode == "P"
    log, truth, _ = load_data(problem)
    tracker = Tracker(problem)
    assert tracker.phase == "tracking"  # no start-up: the first pose is given
    rep = replay(tracker, log)
    batch = estimate(problem, log, truth)
    rows = tracker.knot_rows()
    online = evaluate(tracker.state(0.0).shape, tracker.knot_poses(), truth.vertices,
                      truth.poses[rows])
    return problem, tracker, rep, batch, online


def check(problem, tracker, rep, batch, online) -> None:
    assert all(u.state.success for u in rep.updates)
    np.testing.assert_array_equal(tracker.knot_rows(), batch.knots)  # the batch's knots
    np.testing.assert_array_equal(tracker.knot_poses()[0], problem.estimation.initial_guess.pose)
    np.testing.assert_allclose(tracker.state(0.0).shape, tracker.outline)  # the outline known
    assert online["translation_rmse_mm"] <= 1.2 * batch.metrics["translation_rmse_mm"] + 0.05


def test_mode_p_online_on_a_synthetic_push(tmp_path):
    push = build_push(tmp_path)
    check(*tracked(push.h5, tmp_path / "imported"))


@pytest.mark.skipif(not REAL_PUSH.is_file(), reason=f"shared MIT data not found: {REAL_PUSH}")
def test_mode_p_online_on_a_real_push(tmp_path):
    # the study contacts (from the outline at the Vicon pose): the tracker's error, not the
    # truth-free import's (results/real_truthfree.md), is what this bound is about
    problem, tracker, rep, batch, online = tracked(REAL_PUSH, tmp_path / "real", "vicon")
    check(problem, tracker, rep, batch, online)
    assert online["translation_rmse_mm"] < 1.0  # measured 0.37 mm (the batch: 0.47 mm)


def test_the_known_outline_shift_equals_the_numpy_marginalisation(tmp_path):
    """Mode P: the shift's flat SX graph (only the leaving rows, in the kept columns) gives
    the arrival cost of the general numpy path (every row, the outline's columns ignored)."""
    from tactile_nlp.online.window import leaving_prior, shift_function

    push = build_push(tmp_path)
    problem, tracker, _, _, _ = tracked(push.h5, tmp_path / "imported")
    w = tracker._window(tracker.first)[0]
    assert not w.shape_in_prior
    p = tracker._parameters(w, tracker.first)
    shift = shift_function(w)
    for gauge in (0.0, 1e3):
        ref = leaving_prior(w.linearization, tracker.x, p, 1, gauge or None, shape=False)
        r, offset = (np.asarray(v) for v in shift(tracker.x, p, gauge))
        info = ref.R.T @ ref.R
        tol = 1e-9 * np.abs(info).max()
        np.testing.assert_allclose(r.T @ r, info, rtol=1e-9, atol=tol)
        np.testing.assert_allclose(r.T @ offset.ravel(), info @ ref.mean, rtol=1e-8,
                                   atol=tol * np.abs(ref.mean).max())


def test_contacts_from_the_probe_are_tracked_as_the_logged_contacts(tmp_path):
    """The tracker's stream carries the logged contacts and normals: a problem with contacts
    from the probe (the import's default with a profile) is tracked as with fixed contacts,
    the offset at the profile's (in the radius), to the last digit."""
    push = build_push(tmp_path)
    assert main(["import", "mit-push", str(push.h5), "--out", str(tmp_path / "i")]) == 0
    poses = []
    for sets in (["estimation.contacts=probe", "estimation.cone_robust=cauchy",
                  "estimation.physics.probe_offset=free"], []):
        problem = load_problem(tmp_path / "i" / "problem.yaml", sets)
        log, _, _ = load_data(problem)
        tracker = Tracker(problem)
        assert tracker.problem.estimation.contacts == "fixed"
        replay(tracker, log)
        poses.append(tracker.knot_poses())
    np.testing.assert_array_equal(poses[0], poses[1])
