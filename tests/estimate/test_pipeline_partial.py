"""The pipeline on a partial log (the pentagon pushed along a quarter of its outline, as a
log file with its truth): mode P without and with a first pose, mode PS seen from one side."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from tactile_nlp.config.problem import load_problem
from tactile_nlp.data.contact_log import save_csv
from tactile_nlp.data.simulator import contour_following
from tactile_nlp.estimate.pipeline import estimate, load_data
from tactile_nlp.model.geometry import polygon_centroid


@pytest.fixture(scope="module")
def pentagon_log(pentagon, tmp_path_factory):
    """(problem file, log, truth) of the pentagon pushed 500 steps of 0.2 mm."""
    v = pentagon - np.array(polygon_centroid(pentagon))
    log, _ = contour_following(v, 5.0, 0.25, 500, 0.2, 10.0, probe_pushes=(40, 4, 80.0))
    folder = tmp_path_factory.mktemp("pentagon")
    save_csv(log, folder / "log.csv")
    problem = {"probe": {"radius": 5.0}, "object": {"polygon": v.round(9).tolist()},
               "data": {"log": "log.csv"},
               "estimation": {"mode": "P", "subsample": 10}}
    path = folder / "p.yaml"
    path.write_text(yaml.safe_dump(problem))
    return path, log


def _solve(path, overrides):  # noqa: ANN001, ANN202
    problem = load_problem(path, overrides)
    log, truth, _ = load_data(problem)
    return estimate(problem, log, truth)


def test_mode_p_without_a_pose_fits_the_outline(pentagon_log):
    path, _ = pentagon_log
    r = _solve(path, [])
    assert r.guess.method == "outline fit + dead reckoning"
    assert r.solve.success
    assert r.metrics["translation_rmse_mm"] < 0.5 and r.metrics["rotation_rmse_deg"] < 0.5
    # the paper's guess assumes a revolution and turns the object the wrong way
    paper = _solve(path, ["estimation.initial_guess.partial_logs=false"])
    assert paper.metrics["rotation_rmse_deg"] > 5 * r.metrics["rotation_rmse_deg"] + 2


def test_mode_p_holds_the_given_first_pose(pentagon_log):
    path, log = pentagon_log
    pose = log.true_pose[0] + np.array([0.3, -0.2, 0.01])  # a measurement, a little off
    r = _solve(path, [f"estimation.initial_guess.pose={pose.tolist()}"])
    assert r.guess.method == "pose + dead reckoning"
    np.testing.assert_array_equal(r.poses[0], pose)  # held
    assert r.lbx[r.nlp.layout.pose_slice][:3].tolist() == pose.tolist()
    assert "centroid" not in (r.nlp.constraint_blocks or {})  # nothing left to gauge
    assert r.solve.success and r.metrics["translation_rmse_mm"] < 1.0
    free = _solve(path, [f"estimation.initial_guess.pose={pose.tolist()}",
                         "estimation.initial_guess.hold_pose=false"])
    assert not np.array_equal(free.poses[0], pose)  # only the guess's start
    assert "centroid" in free.nlp.constraint_blocks


def test_mode_ps_seen_from_one_side_is_calm_and_says_so(pentagon_log):
    """No balloon, the coverage said; the unobserved stretch, which only the size prior
    holds, folds back on itself (an inner angle of about 1 deg; G about 11 mm), and the
    outline check refuses that, and only that."""
    path, _ = pentagon_log
    r = _solve(path, ["estimation.mode=PS"])
    assert r.guess.method.startswith("partial: circle behind the first contact")
    assert r.plausibility is not None
    assert r.plausibility.problems and all(
        "the outline has a needle" in p or "crosses itself" in p
        for p in r.plausibility.problems), r.plausibility.problems
    assert r.plausibility.coverage < 0.5
    assert any("% of the estimated outline; the rest is unobserved" in w for w in r.warnings)
    assert r.plausibility.shape_extent_mm < 3 * 100  # the pentagon is 95 mm across
