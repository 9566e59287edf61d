"""Coarse-to-fine continuation: the stage plan, the warm-start transfer, and end to end."""

from __future__ import annotations

import numpy as np
import pytest

from tactile_nlp.config.coarse import plan_coarse_stage
from tactile_nlp.config.problem import load_problem
from tactile_nlp.config.yaml_io import ProblemError
from tactile_nlp.estimate.continuation import interpolate_poses, transfer_shape
from tactile_nlp.estimate.pipeline import estimate, load_data, summary


def test_plan_none_when_small_already():
    assert plan_coarse_stage(10_000, 25, 8, 400, 8) is None
    assert plan_coarse_stage(10_000, 50, 6, 400, 8) is None


def test_plan_coarser_knots_and_fewer_points():
    st = plan_coarse_stage(10_000, 1, 8, 400, 8)  # full rate: T = 10,000 -> 400
    assert (st.subsample, st.n_points) == (25, 8)
    st = plan_coarse_stage(10_000, 10, 8, 400, 8)  # T = 1000 -> ceil(10000/400) = 25
    assert (st.subsample, st.n_points) == (25, 8)
    st = plan_coarse_stage(10_001, 25, 16, 400, 8)  # 10,001 rows need stride 26
    assert (st.subsample, st.n_points) == (26, 8)


def test_interpolate_poses_linear_and_unwrapped():
    knots = np.array([0, 10, 20])
    poses = np.array([[0.0, 0.0, 3.0], [10.0, -5.0, -3.0], [20.0, 0.0, -2.9]])  # crosses pi
    q = interpolate_poses(knots, poses, np.array([0, 5, 10, 15, 25]))
    assert q[1, :2] == pytest.approx([5.0, -2.5])
    # 3.0 -> -3.0 is a turn of 2 pi - 6 = +0.283 rad, not -6 rad
    assert q[1, 2] == pytest.approx(3.0 + (2 * np.pi - 6.0) / 2)
    assert q[4] == pytest.approx([20.0, 0.0, -2.9 + 2 * np.pi])  # clamped at the end
    assert q[0] == pytest.approx(poses[0])


def test_transfer_shape_keeps_or_resamples():
    square = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])
    assert transfer_shape(square, 4) == pytest.approx(square)
    eight = transfer_shape(square, 8)
    assert eight.shape == (8, 2)
    assert eight[1] == pytest.approx([0.0, -1.0])  # edge midpoints in between


SMALL = [
    "data.simulate.steps=2500",
    "data.simulate.step_mm=0.4",
    "estimation.subsample=5",  # T = 500 knots
    "estimation.continuation.max_knots=250",  # coarse: stride 10, T = 250
]


def test_continuation_runs_a_coarse_stage_first(square_yaml):
    problem = load_problem(square_yaml, SMALL)
    log, truth, _ = load_data(problem)
    result = estimate(problem, log, truth)
    assert len(result.knots) == 500
    assert [s.n_knots for s in result.stages] == [250]
    assert result.solve.success
    assert result.metrics["G_mm"] < 0.5
    info = summary(problem, result, 1.0)
    assert info["iterations"] == result.solve.iterations + result.stages[0].iterations
    assert info["time"]["solve_s"] > result.solve.solve_s
    assert info["stages"][0]["stage"].startswith("coarse")


def test_continuation_off_is_one_solve(square_yaml):
    problem = load_problem(square_yaml, SMALL + ["estimation.continuation.enabled=false"])
    log, truth, _ = load_data(problem)
    result = estimate(problem, log, truth)
    assert result.stages == []


def test_bad_continuation_flag_names_the_key(square_yaml, tmp_path):
    with pytest.raises(ProblemError, match=r"estimation\.continuation\.enabled.*true or false"):
        load_problem(square_yaml, ["estimation.continuation.enabled=3"])


def test_coarse_stage_is_capped_and_its_cap_is_no_warning(square_yaml):
    problem = load_problem(square_yaml, SMALL + ["estimation.continuation.max_iter=3"])
    log, truth, _ = load_data(problem)
    result = estimate(problem, log, truth)
    assert result.stages[0].iterations == 3
    assert result.stages[0].status == "Maximum_Iterations_Exceeded"
    assert not any("coarse" in w for w in result.warnings)


def test_no_coarse_stage_that_leaves_too_few_knots_for_the_guess():
    # 30 rows, stride 2 would give 15 knots (< 20 the guess needs): keep the requested one
    assert plan_coarse_stage(30, 1, 8, 20, 8) is None
    st = plan_coarse_stage(30, 1, 16, 20, 8)  # only the control points are reduced
    assert (st.subsample, st.n_points) == (1, 8)
