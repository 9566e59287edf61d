"""Imperfect data: contact gaps, outliers and a wrong probe radius, on short simulated logs.

Each test compares the option with the run that lacks it, with a wide margin (not flaky).
Short logs: the square, 2500 steps of 0.4 mm (about 2 revolutions), subsample 10, T = 250.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from tactile_nlp.config.problem import load_problem
from tactile_nlp.estimate.pipeline import estimate, load_data


@pytest.fixture
def solve(square_yaml, short_overrides):
    """``solve(overrides, bridge_gaps=False)``: simulate and estimate the short square
    problem; ``bridge_gaps`` renumbers t so the estimator cannot see a contact gap (its
    motion term wrongly spans it)."""

    def run(overrides: list[str], bridge_gaps: bool = False):
        problem = load_problem(square_yaml, short_overrides + overrides)
        log, truth, _ = load_data(problem)
        if bridge_gaps:
            log = replace(log, t=np.arange(len(log), dtype=float))
        return estimate(problem, log, truth)

    return run


def test_gap_gets_no_motion_term_and_stays_accurate(solve):
    gap = ["data.simulate.gaps=[[1000,1150]]"]  # 150 steps (60 mm of probe travel) lost
    with_gap = solve(gap)
    assert with_gap.solve.success
    assert with_gap.metrics["G_mm"] < 0.5
    # the interval over the gap has no motion term (raw t spacing > 1.5 x median)
    assert len(with_gap.data.motion_intervals) < with_gap.data.n_knots - 1
    bridged = solve(gap, bridge_gaps=True)
    assert bridged.metrics["G_mm"] > 5 * with_gap.metrics["G_mm"]


def robust_pair(square_yaml, short_overrides, loss: str):
    """(plain, robust) on 5 % outliers of 20 mm, both from the paper's circle guess. From
    there every residual is an 'outlier' to Huber / soft-L1 and IPOPT wanders off (G of
    1e7 mm seen), so ``estimate`` runs the robust loss as a second stage after the plain
    least-squares solve: checked here through ``stages``."""
    outliers = ["data.simulate.outliers.fraction=0.05", "data.simulate.outliers.magnitude_mm=20"]
    problem = load_problem(square_yaml, short_overrides + outliers)
    log, truth, _ = load_data(problem)
    plain = estimate(problem, log, truth)
    rob = load_problem(square_yaml, short_overrides + outliers + [f"estimation.robust={loss}"])
    robust = estimate(rob, log, truth)
    assert [s.robust for s in robust.stages] == ["none"]
    assert robust.nlp.structure.robust == loss
    assert robust.stages[0].G_mm == pytest.approx(plain.metrics["G_mm"], rel=1e-6)
    return plain, robust


def test_huber_helps_on_outliers(square_yaml, short_overrides):
    plain, robust = robust_pair(square_yaml, short_overrides, "huber")
    assert robust.solve.success
    assert robust.metrics["G_mm"] < 0.6 * plain.metrics["G_mm"]


@pytest.mark.slow
def test_soft_l1_helps_on_outliers(square_yaml, short_overrides):
    plain, robust = robust_pair(square_yaml, short_overrides, "soft_l1")
    assert robust.solve.success
    assert robust.metrics["G_mm"] < 0.6 * plain.metrics["G_mm"]


def test_wrong_probe_radius_degrades_gracefully(solve):
    """Believing r = 5.5 mm (truth 5): contacts re-derived 0.5 mm inside the true boundary.

    The shape shrinks by about that offset and the solve still converges; with the right
    radius the same re-derivation is exact.
    """
    right = solve(["estimation.probe_radius=5.0"])
    wrong = solve(["estimation.probe_radius=5.5"])
    assert right.solve.success and wrong.solve.success
    assert right.metrics["G_mm"] < 0.3
    assert wrong.metrics["G_mm"] < 1.5
    assert 0.2 < wrong.metrics["shape_error_mm"] < 1.0


@pytest.mark.slow
def test_a_hexagon_that_turns_across_a_gap_is_restarted_to_the_right_minimum(problems_dir):
    """A 1.6-revolution noisy hexagon with a 20-step gap (seed 9, subsample 5): the main
    solve turns about 52 deg across the cut interval and stays off (the code before the gap
    check: exit 0, no warning, rotation RMSE 23 deg, G 1.5 mm); the gap check flags it and
    the recovery with the gap prior stiffer reaches the right minimum (G 0.12 mm)."""
    problem = load_problem(problems_dir / "hexagon.yaml", [
        "data.simulate.steps=1500", "data.simulate.step_mm=0.5",
        "data.simulate.noise.contact_mm=0.05", "data.simulate.noise.normal_deg=1.0",
        "data.simulate.gaps=[[1200,1220]]", "data.simulate.seed=9",
        "estimation.control_points=8", "estimation.subsample=5"])
    log, truth, _ = load_data(problem)
    result = estimate(problem, log, truth)
    assert result.solve.success
    assert result.metrics["rotation_rmse_deg"] < 1.0 and result.metrics["G_mm"] < 0.3
    said = result.warnings + result.notes  # the replaced solves' words: notes
    assert any("across the gap between log rows" in w for w in said)
    assert any("recovered by a coarse restart" in w and "the gap prior 100 x stiffer" in w
               for w in said)


def test_a_dropout_while_the_probe_pushes_is_said_in_the_result(square_yaml, tiny_overrides):
    """Ten rows read as without contact while the probe keeps pushing (a sensor dropout)
    are a loss the time line holds still: the solve's result says so, naming the rows."""
    problem = load_problem(square_yaml, tiny_overrides
                           + ["estimation.uncertainty.enabled=false"])
    log, truth, _ = load_data(problem)
    on = log.in_contact.copy()
    on[300:310] = False
    said = [w for w in estimate(problem, replace(log, in_contact=on), truth).warnings
            if "a contact loss at rows 299-310" in w]
    assert len(said) == 1 and "into the object" in said[0]
    assert not any("a contact loss" in w for w in estimate(problem, log, truth).warnings)
