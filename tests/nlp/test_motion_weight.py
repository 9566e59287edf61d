"""The motion term's weight from the probe's speed change (tactile_nlp.nlp.motion_weight,
estimation.motion_accel_scale): the formula by hand, the scaled motion rows, and a push at
constant probe speed left as it was."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tactile_nlp.config.problem import load_problem
from tactile_nlp.estimate.pipeline import estimate, load_data
from tactile_nlp.nlp.functions import (
    probe_motion_gap_function,
    scaled_probe_motion_gap_function,
)
from tactile_nlp.nlp.motion_weight import (
    interval_speeds,
    motion_scales,
    relative_speed_change,
)
from tactile_nlp.nlp.terms import MOTION_SCALE

SQUARE = np.array([[-50.0, -50.0], [50.0, -50.0], [50.0, 50.0], [-50.0, 50.0]])


def _steps(lengths: list[list[float]]) -> np.ndarray:
    """Raw steps (T-1, k, 6) whose probe moves ``lengths`` mm per step along x+y/2 (unit)."""
    a = np.asarray(lengths, dtype=float)
    s = np.zeros((*a.shape, 6))
    s[:, :, 2] = 1.0
    s[:, :, 4] = 0.8 * a
    s[:, :, 5] = 0.6 * a
    return s


def test_the_weighting_formula_by_hand() -> None:
    """Speeds 1, 1, 2, 2 mm a step (a padded zero step does not count; a still interval is
    0): the median moving speed 1.5; the change at intervals 1 and 2 is 1, so r = 2/3, less
    the steady 0.05; with s = (2/3 - 0.05) 3/4 the factor is 1 / sqrt(1 + (4/3)^2) = 0.6;
    intervals 0 and 3 stay 1."""
    s = _steps([[1.0, 1.0], [1.0, 0.0], [2.0, 2.0], [2.0, 2.0]])
    np.testing.assert_allclose(interval_speeds(s), [1, 1, 2, 2])
    np.testing.assert_allclose(relative_speed_change(interval_speeds(s)), [0, 2 / 3, 2 / 3, 0])
    np.testing.assert_allclose(motion_scales(s, (2 / 3 - 0.05) * 0.75), [1.0, 0.6, 0.6, 1.0])
    np.testing.assert_allclose(motion_scales(s, None), np.ones(4))
    # a still interval between moving ones: change 1 (of the median 1) on both sides of it
    still = _steps([[1.0, 1.0], [0.0, 0.0], [1.0, 1.0]])
    np.testing.assert_allclose(relative_speed_change(interval_speeds(still)), [1, 1, 1])
    np.testing.assert_allclose(motion_scales(still, 0.95), np.full(3, 1 / np.sqrt(2)))
    # constant speed, and changes within the steady 5 %: exactly 1 at any scale
    np.testing.assert_array_equal(motion_scales(_steps([[0.7, 0.7]] * 5), 0.01), np.ones(5))
    np.testing.assert_array_equal(motion_scales(_steps([[1.0], [1.04], [1.0]]), 0.01),
                                  np.ones(3))


def test_the_parameter_field_reads_the_scale_from_the_data() -> None:
    """The packed field is the formula with the data's scale, ones without one."""

    class Data:
        steps = _steps([[1.0, 1.0], [1.0, 1.0], [2.0, 2.0], [2.0, 2.0]])
        motion_accel_scale: float | None = (2 / 3 - 0.05) * 0.75

    np.testing.assert_allclose(MOTION_SCALE.from_data(Data()), [1.0, 0.6, 0.6, 1.0])
    Data.motion_accel_scale = None
    np.testing.assert_array_equal(MOTION_SCALE.from_data(Data()), np.ones(4))


def test_the_scaled_motion_rows_are_the_gap_times_the_factor() -> None:
    q, q_next = [3.0, 4.0, 0.1], [3.5, 4.2, 0.12]
    step = [58.0, 10.0, 0.0, 0.0, -0.3, 0.05]
    data = step + step
    k, lo = probe_motion_gap_function(4, 2)(q, q_next, 40.0, 0.25, SQUARE, 0.05, data)
    ks, los = scaled_probe_motion_gap_function(4, 2)(q, q_next, 40.0, 0.25, SQUARE, 0.05,
                                                     data, 0.6)
    assert float(lo) != 0.0
    np.testing.assert_allclose(np.asarray(ks).ravel(), 0.6 * np.asarray(k).ravel(), rtol=1e-12)
    assert float(los) == pytest.approx(0.6 * float(lo), rel=1e-12)


def test_a_simulated_push_at_constant_speed_is_unchanged(square_yaml: Path,
                                                          tiny_overrides: list[str]) -> None:
    """The simulated square's probe keeps its speed (its raw steps differ by under 1 %, in
    the steady band): with the key on at 0.05 the estimate is the same to the digit."""
    over = tiny_overrides + ["estimation.mode=P", "estimation.contacts=probe",
                             "estimation.motion=soft", "estimation.initial_guess.hold_pose=true",
                             "estimation.initial_guess.pose=[0,0,0]",
                             "estimation.uncertainty.enabled=false"]
    base = load_problem(square_yaml, over)
    log, truth, _ = load_data(base)
    plain = estimate(base, log, truth)
    scaled = estimate(load_problem(square_yaml, over + ["estimation.motion_accel_scale=0.05"]),
                      log, truth)
    assert plain.solve.success and scaled.solve.success
    np.testing.assert_array_equal(scaled.poses, plain.poses)


@pytest.mark.parametrize("name", ["physics_square.yaml", "physics_rough_square.yaml"])
def test_the_engine_logs_probe_is_steady(problems_dir: Path, name: str) -> None:
    """The physics-engine logs' probe keeps its speed within the steady band: the factor is
    exactly 1 on every interval even at a small scale, so their solves do not change."""
    from tactile_nlp.nlp.formulation import prepare_data

    problem = load_problem(problems_dir / name)
    log, _, _ = load_data(problem)
    data = prepare_data(log, problem.estimation.subsample, problem.estimation.prediction)
    np.testing.assert_array_equal(motion_scales(data.steps, 0.02), np.ones(len(data.steps)))
    # nor does their probe stand still over a knot interval: the still factor changes nothing
    np.testing.assert_array_equal(motion_scales(data.steps, None, 100.0),
                                  np.ones(len(data.steps)))


def test_the_nlp_scales_the_probe_motion_rows_by_the_field(square_yaml: Path,
                                                           tiny_overrides: list[str]) -> None:
    """The field reaches the NLP: halving motion_scale in p halves the K_probe and L_probe
    rows at the same x, and leaves the other rows as they were."""
    from tactile_nlp.estimate.pipeline import _prepare, _start

    problem = load_problem(square_yaml, tiny_overrides + [
        "estimation.mode=P", "estimation.contacts=probe", "estimation.motion=soft",
        "estimation.initial_guess.hold_pose=true", "estimation.initial_guess.pose=[0,0,0]",
        "estimation.solver.method=ipopt"])
    log, truth, _ = load_data(problem)
    prep = _prepare(problem, log, truth, None)
    x0, _, _, p = _start(problem, prep, truth, None)
    x0 = x0 + 0.01 * np.sin(np.arange(len(x0)))  # off the simulated motion: gaps not 0
    half = p.copy()
    half[prep.nlp.layout.p_fields["motion_scale"]] *= 0.5
    r, r_half = prep.nlp.residual_values(x0, p), prep.nlp.residual_values(x0, half)
    blocks = prep.nlp.residual_blocks
    for name in ("K_probe", "L_probe"):
        assert np.abs(r[blocks[name]]).max() > 1e-6
        np.testing.assert_allclose(r_half[blocks[name]], 0.5 * r[blocks[name]], rtol=1e-12)
    others = np.ones(len(r), dtype=bool)
    for name in ("K_probe", "L_probe"):
        others[blocks[name]] = False
    np.testing.assert_array_equal(r_half[others], r[others])


def test_still_intervals_and_their_factor_by_hand() -> None:
    """Travels 0, 0.001, 2, 2, 1, 2 mm per interval (the largest 2: the median of those over
    0.2 mm is 2, the still limit 0.1 mm): the first two are still and take the factor, the
    others keep the speed-change factor (none here: ones); without the key, ones."""
    from tactile_nlp.nlp.motion_weight import still_intervals

    s = _steps([[0.0, 0.0], [0.0005, 0.0005], [1.0, 1.0], [1.0, 1.0], [0.5, 0.5], [1.0, 1.0]])
    np.testing.assert_array_equal(still_intervals(s), [True, True, False, False, False, False])
    np.testing.assert_array_equal(motion_scales(s, None, 100.0),
                                  [100.0, 100.0, 1.0, 1.0, 1.0, 1.0])
    np.testing.assert_array_equal(motion_scales(s, None), np.ones(6))
    # with the speed-change factor too: the still intervals take 100, the others as before
    both = motion_scales(s, 0.5, 100.0)
    np.testing.assert_array_equal(both[:2], [100.0, 100.0])
    np.testing.assert_allclose(both[2:], motion_scales(s, 0.5)[2:], rtol=0, atol=0)
    # a slow push (0.04 mm a row) is not still; nothing moves at all: nothing is still
    np.testing.assert_array_equal(still_intervals(_steps([[0.04, 0.04]] * 4)), [False] * 4)
    np.testing.assert_array_equal(still_intervals(_steps([[0.0]] * 3)), [False] * 3)


def test_the_parameter_field_reads_the_still_factor() -> None:
    class Data:
        steps = _steps([[0.0, 0.0], [1.0, 1.0], [1.0, 1.0]])
        motion_accel_scale = None
        motion_still_scale: float | None = 30.0

    np.testing.assert_array_equal(MOTION_SCALE.from_data(Data()), [30.0, 1.0, 1.0])
    Data.motion_still_scale = None
    np.testing.assert_array_equal(MOTION_SCALE.from_data(Data()), np.ones(3))


def test_the_still_key_reaches_the_nlp_data(square_yaml: Path, tiny_overrides: list[str]
                                            ) -> None:
    """estimation.motion_still_scale is carried into the NLP's data (contacts from the
    probe); the simulated square's probe never stands still, so no factor applies."""
    from tactile_nlp.estimate.pipeline import _prepare

    over = tiny_overrides + ["estimation.mode=P", "estimation.contacts=probe",
                             "estimation.motion=soft", "estimation.initial_guess.hold_pose=true",
                             "estimation.initial_guess.pose=[0,0,0]",
                             "estimation.motion_still_scale=50"]
    problem = load_problem(square_yaml, over)
    log, truth, _ = load_data(problem)
    prep = _prepare(problem, log, truth, None)
    assert prep.packed.motion_still_scale == 50.0
    np.testing.assert_array_equal(MOTION_SCALE.from_data(prep.packed),
                                  np.ones(len(prep.packed.steps)))
