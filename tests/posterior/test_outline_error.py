"""tactile_nlp.posterior.robust_posterior: the motion model's error by position on the outline
(the same at every visit of a stretch): the stretches, their correlation, the variance
estimator on a toy with a known repeated perturbation, and the control points' principal
axes in result.json."""

from __future__ import annotations

import numpy as np

from tactile_nlp.posterior.robust_posterior import (
    bin_correlation,
    outline_bins,
    principal_axes,
    repeated_variance,
)


def test_outline_bins_by_hand():
    # pose (10, 0, pi/2): the world's (10, 5) is 5 mm along the object's x axis (angle 0:
    # bin 18 of 36); (10, -5) along its -x axis (angle pi: bin 0); (0, 0), 10 mm along -x
    # of the world, along +y of the object (angle pi/2: bin 27); a missing contact has none
    poses = np.tile([10.0, 0.0, np.pi / 2], (4, 1))
    contacts = np.array([[10.0, 5.0], [10.0, -5.0], [0.0, 0.0], [np.nan, np.nan]])
    assert outline_bins(contacts, poses).tolist() == [18, 0, 27, -1]
    assert outline_bins(contacts, poses, bins=4).tolist() == [2, 0, 3, -1]


def test_bin_correlation_is_smooth_and_circular():
    C = bin_correlation(np.array([0, 1, 3, 35]), 36)
    assert np.allclose(np.diag(C), 1.0)
    assert np.isclose(C[0, 1], np.exp(-0.5))  # neighbours
    assert np.isclose(C[0, 3], np.exp(-0.5))  # 35 and 0 are neighbours on the circle
    assert np.isclose(C[0, 2], np.exp(-4.5)) and np.isclose(C[2, 3], np.exp(-0.5 * 16))
    assert np.array_equal(bin_correlation(np.array([2, 3]), 36, length=0.0), np.eye(2))


def _visits(rng: np.random.Generator, bins: int, visits: int, s: float, e: float,
            corr: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One log of the toy: a perturbation a_b ~ N(0, s^2 C) of each stretch, the same at
    each of ``visits`` visits, every visit observed with white noise of sd ``e``; the
    stretch's estimate is the mean of its visits, its noise covariance e^2 / visits I."""
    a = np.linalg.cholesky(corr + 1e-12 * np.eye(bins)) @ rng.standard_normal(bins) * s
    seen = a[:, None] + e * rng.standard_normal((bins, visits))
    return seen.mean(axis=1), np.eye(bins) * e**2 / visits


def test_repeated_variance_recovers_a_known_repeated_perturbation():
    rng = np.random.default_rng(3)
    bins, visits, e = 36, 4, 0.2
    for corr in (np.eye(bins), bin_correlation(np.arange(bins), bins)):
        for s in (0.15, 0.3):  # the noise of a stretch's mean: 0.1
            est = [repeated_variance(*_visits(rng, bins, visits, s, e, corr), corr)[0]
                   for _ in range(300)]
            # noise alone gives a statistic of mean k: the excess over it is s^2 tr(N^-1 C)
            assert abs(np.mean(est) / s**2 - 1) < 0.15, (s, np.mean(est))
        # a perturbation well below the noise mostly fails the test: it is under-reported
        weak = [repeated_variance(*_visits(rng, bins, visits, 0.03, e, corr), corr)[0]
                for _ in range(300)]
        assert np.mean(weak) < 0.03**2


def test_repeated_variance_finds_none_where_noise_explains_the_fit():
    rng = np.random.default_rng(4)
    bins, e = 36, 0.2
    C = bin_correlation(np.arange(bins), bins)
    s2 = [repeated_variance(*_visits(rng, bins, 4, 0.0, e, C), C)[0] for _ in range(500)]
    assert np.mean(np.array(s2) > 0) < 0.03  # the chi-square test at 99 %
    # with a different noise level per stretch (few visits of some), still none
    N = np.diag(np.linspace(0.005, 0.05, bins))
    a = np.sqrt(np.diag(N)) * rng.standard_normal((500, bins))
    s2 = [repeated_variance(ai, N, C)[0] for ai in a]
    assert np.mean(np.array(s2) > 0) < 0.03


def test_principal_axes_by_hand():
    # an edge point: 1 mm across the edge (x), 20 mm along it (y): the along-edge
    # direction is not identified (20 > 10 x 1); a corner point: 2 and 3 mm, both are
    c, s = np.cos(np.pi / 4), np.sin(np.pi / 4)
    R = np.array([[c, -s], [s, c]])
    cov = np.stack([np.diag([1.0, 400.0]), R @ np.diag([4.0, 9.0]) @ R.T])
    d, sd, ok = principal_axes(cov)
    np.testing.assert_allclose(sd, [[1.0, 20.0], [2.0, 3.0]])
    assert ok.tolist() == [[True, False], [True, True]]
    np.testing.assert_allclose(np.abs(d[0]), np.eye(2), atol=1e-12)
    np.testing.assert_allclose(np.abs(d[1, 0]), [c, s], atol=1e-12)  # 45 degrees
    np.testing.assert_allclose(np.abs(d[1, 1]), [c, s], atol=1e-12)
    assert abs(d[1, 0] @ d[1, 1]) < 1e-12
    # each direction's variance is the covariance along it
    for i in range(2):
        for j in range(2):
            assert np.isclose(d[i, j] @ cov[i] @ d[i, j], sd[i, j] ** 2)


def test_the_pipeline_records_the_outline_error_and_the_axes(square_yaml, short_overrides):
    """With estimation.uncertainty.outline_error the record holds its level per twist
    component; with or without it, each control point's principal axes and stds (the
    tangent of a mid-edge point the unidentified one)."""
    from tactile_nlp.config.problem import load_problem
    from tactile_nlp.estimate.pipeline import estimate, load_data

    pr = load_problem(square_yaml, short_overrides + [
        "data.simulate.noise.contact_mm=1.0", "estimation.uncertainty.outline_error=true"])
    res = estimate(pr, *load_data(pr)[:2])
    u = res.uncertainty
    assert len(u.outline_error_pct) == 3 and all(v >= 0 for v in u.outline_error_pct)
    N = len(u.shape_normal_std)
    axes, sd = np.array(u.shape_axes), np.array(u.shape_axes_std)
    assert axes.shape == (N, 2, 2) and sd.shape == (N, 2)
    assert np.all(sd[:, 0] <= sd[:, 1])
    # the smaller std is at most the normal one, the larger at least the tangent one
    assert np.all(sd[:, 0] <= np.array(u.shape_normal_std) * (1 + 1e-9))
    assert np.all(sd[:, 1] >= np.array(u.shape_tangent_std) * (1 - 1e-9))
    off = load_problem(square_yaml, short_overrides + ["data.simulate.noise.contact_mm=1.0"])
    assert estimate(off, *load_data(off)[:2]).uncertainty.outline_error_pct is None
