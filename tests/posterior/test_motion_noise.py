"""tactile_nlp.posterior.motion_noise: the motion model's noise against independent derivations (the
AD Jacobian of a whole interval's prediction; a Monte Carlo of perturbed steps)."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from tactile_nlp.config.problem import load_problem
from tactile_nlp.estimate.pipeline import estimate, load_data
from tactile_nlp.nlp.functions import prediction_function, step_function
from tactile_nlp.nlp.layout import STEP_FIELDS
from tactile_nlp.posterior.motion_noise import motion_noise_function


@pytest.fixture(scope="module")
def short_noisy(square_yaml, short_overrides):
    """The square's short log (T = 250) with 0.5 mm contact noise, solved."""
    problem = load_problem(square_yaml, short_overrides + [
        "data.simulate.noise.contact_mm=0.5", "estimation.uncertainty.enabled=false"])
    log, truth, _ = load_data(problem)
    return estimate(problem, log, truth)


def _interval(res):
    """One interval of the solve: (q, q_next, c, mu, probe offset, steps) as the motion terms
    get them (an offset of 0.3 mm, so that its input is exercised)."""
    lay = res.nlp.layout
    j = 40
    steps = res.p[lay.p_fields["steps"]].reshape(lay.n_knots - 1, -1)[j]
    mu = float(res.p[lay.p_fields["mu"]][0])
    return res.poses[j], res.poses[j + 1], res.c, mu, 0.3, steps


def test_motion_noise_of_the_data_equals_the_prediction_jacobian(short_noisy):
    """Contact and normal noise of the raw steps: J W J^T with J the AD Jacobian of the
    whole interval's prediction with respect to its step data (independent of the
    step-by-step propagation)."""
    res = short_noisy
    q, qn, c, mu, off, steps = _interval(res)
    k = res.nlp.structure.steps_per_interval
    data = ca.SX.sym("d", STEP_FIELDS * k)
    Jf = ca.Function("j", [data], [ca.jacobian(prediction_function(k)(q, c, mu, off, data), data)])
    Jd = np.asarray(Jf(steps).full())
    sc, sn = 0.7, np.deg2rad(3.0)
    W = np.zeros((STEP_FIELDS * k,) * 2)
    for s in range(k):
        b = STEP_FIELDS * s
        W[b, b] = W[b + 1, b + 1] = sc**2
        t = np.array([-steps[b + 3], steps[b + 2]])
        W[b + 2:b + 4, b + 2:b + 4] = 0.5 * sn**2 * np.outer(t, t)
    ref = Jd @ W @ Jd.T
    got = np.asarray(motion_noise_function(k, True)(q, qn, c, mu, off, steps,
                                                      [sc**2, sn**2, 0.0]).full())
    np.testing.assert_allclose(got, ref, rtol=1e-8, atol=1e-14)
    no_normals = np.asarray(motion_noise_function(k)(q, qn, c, mu, off, steps,
                                                       [sc**2, sn**2, 0.0]).full())
    W[:, :] = np.where(np.arange(len(W)) % STEP_FIELDS < 2, np.diag(W), 0.0) * np.eye(len(W))
    np.testing.assert_allclose(no_normals, Jd @ W @ Jd.T, rtol=1e-8, atol=1e-14)


def test_motion_process_noise_matches_a_monte_carlo(short_noisy):
    """Each step's twist components times 1 + N(0, 0.05^2), as the simulator perturbs the
    truth: the spread of the interval's end pose over many draws."""
    res = short_noisy
    q, qn, c, mu, off, steps = _interval(res)
    k = res.nlp.structure.steps_per_interval
    step = step_function()
    rng = np.random.default_rng(0)
    draws = 1500
    Q = np.tile(q, (draws, 1))
    for s in range(k):
        st = steps[STEP_FIELDS * s:STEP_FIELDS * (s + 1)]
        nxt = np.asarray(step.map(draws)(Q.T, c, mu, off, st)[0].full()).T
        Q = Q + (nxt - Q) * (1 + 0.05 * rng.standard_normal((draws, 3)))
    emp = np.cov(Q.T)
    got = np.asarray(motion_noise_function(k)(q, qn, c, mu, off, steps, [0, 0, 0.05**2]).full())
    np.testing.assert_allclose(np.sqrt(np.diag(emp)), np.sqrt(np.diag(got)), rtol=0.08)


@pytest.mark.parametrize("normals", [False, True])
def test_noise_parts_sum_to_the_propagated_covariance(short_noisy, normals):
    """One evaluation of the unit-variance parts serves every variance: sum_i var_i S_i is the
    step-by-step propagation at those variances."""
    from tactile_nlp.posterior.motion_noise import motion_noise_parts_function

    q, qn, c, mu, off, steps = _interval(short_noisy)
    k = short_noisy.nlp.structure.steps_per_interval
    parts = np.asarray(motion_noise_parts_function(k, normals)(q, qn, c, mu, off,
                                                                 steps).full())
    var = np.array([0.7**2, np.deg2rad(3.0) ** 2, 0.05**2])
    ref = np.asarray(motion_noise_function(k, normals)(q, qn, c, mu, off, steps, var).full())
    got = sum(v * parts[:, 3 * i:3 * i + 3] for i, v in enumerate(var))
    np.testing.assert_allclose(got, ref, rtol=1e-10, atol=1e-14 * np.max(np.abs(ref)))
    assert np.max(np.abs(parts[:, 3:6])) > 0 if normals else not np.any(parts[:, 3:6])
