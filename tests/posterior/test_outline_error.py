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
    split_half_variance,
    visit_parity,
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


def test_visit_parity_counts_the_visits_of_each_stretch():
    # stretches 3, 3, 5, 5, 3, (none), 3, 5, 7: stretch 3 is visited at knots 0-1, 4 and 6
    # (a knot without a stretch ends a visit), stretch 5 at 2-3 and 7, stretch 7 once
    bins = np.array([3, 3, 5, 5, 3, -1, 3, 5, 7])
    assert visit_parity(bins).tolist() == [0, 0, 0, 0, 1, -1, 0, 1, 0]


def _halves(rng: np.random.Generator, bins: int, visits: int, s: float, e: float
            ) -> tuple[np.ndarray, np.ndarray]:
    """One log of the toy: a perturbation a_b ~ N(0, s^2) of each stretch, the same at each
    of ``visits`` visits, every visit observed with white noise of sd ``e``; the estimates
    of a_b from the odd and from the even visits (the mean of each half)."""
    a = s * rng.standard_normal(bins)
    seen = a[:, None] + e * rng.standard_normal((bins, visits))
    return seen[:, 0::2].mean(axis=1), seen[:, 1::2].mean(axis=1)


def test_split_half_variance_recovers_a_known_repeated_perturbation():
    rng = np.random.default_rng(3)
    bins, visits, e = 36, 4, 0.2  # each half's mean has noise 0.2 / sqrt(2) = 0.14
    zero, w = np.zeros(bins), np.ones(bins)
    for s in (0.15, 0.3):
        est = [split_half_variance(*_halves(rng, bins, visits, s, e), zero, w)[0]
               for _ in range(400)]
        # the product of the halves has mean s^2: the noise is in one half only
        assert abs(np.mean(est) / s**2 - 1) < 0.15, (s, np.mean(est))
    # the noise level is not an input: the same s from noisier and more visits
    noisy = [split_half_variance(*_halves(rng, bins, 16, 0.3, 0.6), zero, w)[0]
             for _ in range(400)]
    assert abs(np.mean(noisy) / 0.09 - 1) < 0.15, np.mean(noisy)


def test_split_half_variance_finds_none_where_nothing_repeats():
    rng = np.random.default_rng(4)
    bins, zero, w = 36, np.zeros(36), np.ones(36)
    s2 = [split_half_variance(*_halves(rng, bins, 4, 0.0, 0.2), zero, w)[0]
          for _ in range(500)]
    assert np.mean(np.array(s2) > 0) < 0.03  # a one-sided test at 99 %
    # a known covariance of the two halves (a joint fit's) is taken out: halves that share
    # a noise of variance 0.01 and repeat nothing give no variance either
    shared = 0.1 * rng.standard_normal((500, bins))
    s2 = [split_half_variance(c + 0.05 * rng.standard_normal(bins),
                              c + 0.05 * rng.standard_normal(bins), np.full(bins, 0.01), w)[0]
          for c in shared]
    assert np.mean(np.array(s2) > 0) < 0.05
    assert split_half_variance(np.ones(2), np.ones(2), np.zeros(2), np.ones(2)) == (0.0, 0.0)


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


def test_the_outline_error_fires_on_an_engine_log_whose_error_repeats(problems_dir):
    """The clean engine square (problems/physics_square.yaml: its x and y errors repeat at
    every visit, results/uncertainty_revisits.md): the split-half test finds the error by
    outline stretch, widens the bands and says so; off, nothing changes."""
    from tactile_nlp.config.problem import load_problem
    from tactile_nlp.estimate.pipeline import estimate, load_data
    from tactile_nlp.posterior import uncertainty as U

    pr = load_problem(problems_dir / "physics_square.yaml",
                      ["estimation.uncertainty.outline_error=true"])
    res = estimate(pr, *load_data(pr)[:2])
    assert max(res.uncertainty.outline_error_pct) > 0
    assert any("repeats at every visit" in w for w in res.warnings)
    off = U.posterior(res.nlp, res.solve.x, res.p, res.lbx, res.ubx, None, "robust")
    assert off.outline_error is None
    wide = np.diagonal(res.posterior.pose_cov(), axis1=1, axis2=2)
    narrow = np.diagonal(off.pose_cov(), axis1=1, axis2=2)
    assert np.median(wide[1:, :2] / narrow[1:, :2]) > 2
