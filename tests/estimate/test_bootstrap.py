"""tactile_nlp.estimate.bootstrap: the resampling schemes, the fitted data the residuals are
put back on, and a bootstrap that spreads where the data are noisy."""

from __future__ import annotations

import numpy as np
import pytest

from tactile_nlp.estimate.bootstrap import block_indices, block_multipliers


def test_moving_blocks_are_runs_of_consecutive_knots():
    rng = np.random.default_rng(0)
    k = block_indices(103, 10, rng)
    assert k.shape == (103,) and k.min() >= 0 and k.max() < 103
    runs = k.reshape(-1, 10) if len(k) % 10 == 0 else k[:100].reshape(10, 10)
    assert np.all(np.diff(runs, axis=1) == 1)
    # one-knot blocks: a plain resample with replacement
    assert not np.all(np.diff(block_indices(50, 1, rng)) == 1)


def test_block_multipliers_are_constant_within_a_block():
    rng = np.random.default_rng(1)
    eta = block_multipliers(200, 20, rng)
    changes = np.flatnonzero(np.diff(eta) != 0) + 1
    assert len(changes) in (9, 10) and np.all(np.diff(changes) == 20)
    many = np.concatenate([block_multipliers(200, 1, rng) for _ in range(50)])
    assert abs(many.std() - 1) < 0.05 and abs(many.mean()) < 0.05


@pytest.fixture(scope="module")
def noisy(square_yaml, half_turn_overrides):
    from tactile_nlp.config.problem import load_problem
    from tactile_nlp.estimate.pipeline import estimate, load_data

    pr = load_problem(square_yaml, half_turn_overrides + ["data.simulate.noise.contact_mm=1.0",
                                                     "estimation.uncertainty.method=plain"])
    return pr, estimate(pr, *load_data(pr)[:2])


def test_the_fitted_data_lie_on_the_estimate(noisy):
    """Contacts moved by their distance residual lie on the estimated outline and the fitted
    normals are the associated edges' (the signs of D and G as the NLP defines them)."""
    from tactile_nlp.estimate.bootstrap import fitted_observations
    from tactile_nlp.posterior.uncertainty import linearize

    _, res = noisy
    lin, fit = fitted_observations(res)
    assert np.sqrt(np.mean(fit.d**2)) > 0.3  # 1 mm noise: the residuals are not zero
    p = res.p.copy()
    p[fit.field] = np.column_stack([fit.contact, fit.edge_normal]).ravel()
    again = linearize(res.nlp, res.solve.x, p, res.lbx, res.ubx)
    d_fit = again.r[again.groups["D"]]
    # D moves 1:1 with the contact along the normal; the softmin makes it almost exact
    assert np.sqrt(np.mean(d_fit**2)) < 0.1 * np.sqrt(np.mean(lin.r[lin.groups["D"]] ** 2))
    g_fit = again.r[again.groups["G"]]
    # (moving the contact shifts the soft association a little: not exact)
    assert np.sqrt(np.mean(g_fit**2)) < 0.3 * np.sqrt(np.mean(lin.r[lin.groups["G"]] ** 2))


@pytest.mark.slow
def test_the_bootstrap_spreads_like_the_noise(noisy):
    """On white contact noise the bootstrap's standard deviations are of the plain
    covariance's order (not zero, not many times it), and zero where the gauge holds."""
    from tactile_nlp.estimate.bootstrap import moving_block_bootstrap

    pr, res = noisy
    bt = moving_block_bootstrap(res, pr.estimation.solver, replicates=12, block=1,
                                kind="wild")
    assert len(bt.replicates) >= 8
    P = res.posterior.linearization.poses
    ratio = np.sqrt(bt.pose_var(P)[1:] / np.diagonal(res.posterior.pose_cov(), axis1=1,
                                                      axis2=2)[1:])
    assert np.all((np.median(ratio, axis=0) > 0.3) & (np.median(ratio, axis=0) < 4)), ratio
    assert bt.pose_var(P)[0, 2] < 1e-12  # theta_0: the gauge
