"""The free-space term's probe samples (tactile_nlp.nlp.free_space) and its wiring: built with a
positive weight F only, clearance = believed radius - margin."""

from __future__ import annotations

import numpy as np
import pytest

from tactile_nlp.config.problem import load_problem
from tactile_nlp.estimate.pipeline import estimate, load_data, structure_for, with_free_space
from tactile_nlp.model.mechanics import step_normal
from tactile_nlp.nlp.formulation import prepare_data
from tactile_nlp.nlp.free_space import probe_samples


def test_samples_by_hand():
    probe = np.column_stack([np.arange(11.0), 100.0 + np.arange(11.0)])
    normal = np.tile([-1.0, 0.0], (11, 1))  # the probe advances 1 mm into the object a row
    knots = np.array([0, 4, 8])
    s = probe_samples(probe, normal, knots, 4, motion_intervals=(0,), clearance_mm=4.5)
    assert s.shape == (2, 4, 5)
    np.testing.assert_array_equal(s[0, :, 0], [0, 1, 2, 3])  # rows 0..3 of interval 0
    np.testing.assert_array_equal(s[0, :, 1], [100, 101, 102, 103])
    np.testing.assert_array_equal(s[0, :, 2], [0, 0.25, 0.5, 0.75])
    np.testing.assert_array_equal(s[0, :, 3], [1, 1, 1, 1])
    np.testing.assert_array_equal(s[1, :, 3], [1, 0, 0, 0])  # across a gap: the knot only
    assert np.all(s[..., 4] == 4.5)
    many = probe_samples(probe, normal, np.array([0, 10]), 10, (0,), 4.5)  # 5 an interval
    np.testing.assert_array_equal(many[0, :, 0], [0, 2, 4, 6, 8])
    # the fraction is the pushing's: the probe glides (no advance) but for rows 2 and 3
    glide = normal.copy()
    glide[[0, 1, 4, 5, 6], :] = [1.0, -1.0] / np.sqrt(2)  # along the tangent: no advance
    f = probe_samples(probe, glide, knots, 4, (0, 1), 4.5)[0, :, 2]
    push = np.maximum(0, -(np.array([1.0, 1.0]) @ step_normal(glide[:-1], glide[1:]).T))[:4]
    np.testing.assert_allclose(f, np.r_[0, np.cumsum(push)[:3]] / push.sum())
    assert f[1] < 0.25 < f[3]


def _samples_one_interval_at_a_time(probe, normal, knots, steps_per_interval,
                                    motion_intervals, clearance_mm):
    """The samples interval by interval, as the term was first written (the reference)."""
    from tactile_nlp.nlp.free_space import pushing
    from tactile_nlp.nlp.functions import FREE_SPACE_FIELDS, free_space_samples

    m = free_space_samples(steps_per_interval)
    push = pushing(probe, normal)
    out = np.zeros((len(knots) - 1, m, FREE_SPACE_FIELDS))
    for j, (a, b) in enumerate(zip(knots[:-1], knots[1:])):
        rows = a + (np.arange(m) * (b - a)) // m
        out[j, :, 0:2] = probe[rows]
        cum = np.r_[0.0, np.cumsum(push[a:b])]
        total = cum[-1]
        out[j, :, 2] = cum[rows - a] / total if total > 1e-12 else (rows - a) / (b - a)
        first = np.r_[True, np.diff(rows) > 0]
        out[j, :, 3] = first if j in set(motion_intervals) else (np.arange(m) == 0)
        out[j, :, 4] = clearance_mm
    return out


def test_all_intervals_at_once_give_the_interval_by_interval_samples():
    rng = np.random.default_rng(3)
    R = 700
    probe = np.cumsum(rng.normal(0, 0.3, (R, 2)), axis=0)
    ang = np.cumsum(rng.normal(0, 0.05, R))
    normal = np.column_stack([np.cos(ang), np.sin(ang)])
    normal[200:230] = np.nan  # rows without contact push nothing
    # uneven knots: intervals of 1 to 40 rows, one long (a gap), and some without motion
    steps = np.cumsum(rng.integers(1, 40, 30))
    knots = np.unique(np.r_[0, steps[steps < 450], 500, 699])
    motion = [j for j in range(len(knots) - 1) if j % 4 != 2]
    for spi in (1, 3, 10):
        got = probe_samples(probe, normal, knots, spi, motion, 4.2)
        want = _samples_one_interval_at_a_time(probe, normal, knots, spi, motion, 4.2)
        np.testing.assert_array_equal(got, want)  # the same additions: the same bits


def test_the_term_follows_its_weight(square_yaml, tiny_overrides):
    off = load_problem(square_yaml, tiny_overrides + ["estimation.weights.F=0"])
    on = load_problem(square_yaml, tiny_overrides + ["estimation.weights.F=10",
                                                     "estimation.free_space_margin_mm=0.25"])
    log, _, _ = load_data(off)
    data = prepare_data(log, 10)
    assert with_free_space(off, log, data).free_space is None
    samples = with_free_space(on, log, data).free_space
    assert samples.shape == (data.n_knots - 1, 5, 5) and np.all(samples[..., 4] == 4.75)
    assert "F" not in structure_for(off, 6, data).optional_terms
    assert "F" in structure_for(on, 6, data).optional_terms


def test_a_solve_with_free_space_keeps_the_probe_out(square_yaml, short_overrides):
    """On the square's short log the estimate with the term keeps every probe sample at
    least the clearance from its outline (within 0.05 mm) and does as well as without."""
    plain = load_problem(square_yaml, short_overrides + ["estimation.weights.F=0"])
    free = load_problem(square_yaml, short_overrides + ["estimation.weights.F=10"])
    log, truth, _ = load_data(plain)
    a, b = estimate(plain, log, truth), estimate(free, log, truth)
    assert a.solve.success and b.solve.success
    assert b.metrics["G_mm"] <= a.metrics["G_mm"] * 1.2
    rows = np.asarray(b.nlp.residual_function()(b.solve.x, b.p)).ravel()
    f = rows[b.nlp.residual_blocks["F"]] / np.sqrt(10.0)
    assert np.max(f) < 0.05  # no probe sample more than 0.05 mm into the clearance
    assert "F" not in a.nlp.residual_blocks
    assert pytest.approx(b.data.free_space[0, 0, 4]) == 4.5
