"""The linearised information of predicted contacts: the Jacobian against finite
differences, the log-det gain against the covariance after a simulated contact."""

import numpy as np

from tactile_nlp.data.commanded import Approach, CommandedSimulator
from tactile_nlp.explore.information import (
    arc_fraction,
    contact_jacobian,
    fisher,
    logdet_gain,
    outline_point,
    signed_distance,
    updated_covariance,
)

OCTAGON = 50.0 * np.column_stack([np.cos(np.arange(8) * np.pi / 4 + 0.3),
                                  np.sin(np.arange(8) * np.pi / 4 + 0.3)])


def _flat(shape):
    return np.r_[shape[:, 0], shape[:, 1]]


def _shape(z):
    n = len(z) // 2
    return np.column_stack([z[:n], z[n:]])


def test_contact_jacobian_is_the_derivative_of_the_signed_distance():
    rng = np.random.default_rng(1)
    u = rng.random(6)
    pts, nrm, edge, lam = outline_point(OCTAGON, u)
    J = contact_jacobian(8, edge, lam, nrm)
    z0, h = _flat(OCTAGON), 1e-6
    for m, q in enumerate(pts):
        fd = np.array([(signed_distance(_shape(z0 + h * e), q)
                        - signed_distance(_shape(z0 - h * e), q)) / (2 * h)
                       for e in np.eye(16)])
        np.testing.assert_allclose(J[m], fd, atol=1e-6)


def test_logdet_gain_is_the_entropy_drop_of_the_updated_posterior():
    rng = np.random.default_rng(2)
    A = rng.standard_normal((16, 16))
    cov = A @ A.T + 4.0 * np.eye(16)
    _, nrm, edge, lam = outline_point(OCTAGON, np.array([0.1, 0.4, 0.77]))
    J = contact_jacobian(8, edge, lam, nrm)
    after = updated_covariance(cov, J, 0.5)
    np.testing.assert_allclose(np.linalg.inv(after),
                               np.linalg.inv(cov) + fisher(J, 0.5), rtol=1e-8, atol=1e-8)
    drop = np.linalg.slogdet(cov)[1] - np.linalg.slogdet(after)[1]
    assert abs(logdet_gain(cov, J, 0.5) - drop) < 1e-8


def test_a_simulated_contact_shrinks_the_posterior_as_predicted():
    """The contact the commanded simulator makes on the (known) octagon, fed to a Gaussian
    posterior by finite differences of its distance, gives the predicted information."""
    sim = CommandedSimulator(OCTAGON, 5.0, 0.25, np.zeros(3), np.array([0.0, -90.0]))
    sim.run(Approach(target=(0.0, -45.0), direction=(0.0, 1.0), standoff_mm=20, reach_mm=30))
    q = sim.log().contact[-1]
    # the prediction: the outline point nearest the contact, its analytic Jacobian
    _, nrm, edge, lam = outline_point(OCTAGON, np.array([arc_fraction(OCTAGON, q)]))
    J = contact_jacobian(8, edge, lam, nrm)
    # the simulated contact's distance residual, differentiated numerically
    z0, h = _flat(OCTAGON), 1e-6
    J_fd = np.array([[(signed_distance(_shape(z0 + h * e), q)
                       - signed_distance(_shape(z0 - h * e), q)) / (2 * h)
                      for e in np.eye(16)]])
    cov = 20.0**2 * np.eye(16)
    predicted = logdet_gain(cov, J, 0.3)
    actual = np.linalg.slogdet(cov)[1] - np.linalg.slogdet(updated_covariance(cov, J_fd, 0.3))[1]
    assert predicted > 1.0
    assert abs(predicted - actual) < 1e-6 * predicted


def test_a_second_contact_at_the_same_place_gains_less():
    cov = 20.0**2 * np.eye(16)
    _, nrm, edge, lam = outline_point(OCTAGON, np.array([0.3, 0.3]))
    J = contact_jacobian(8, edge, lam, nrm)
    one, two = logdet_gain(cov, J[:1], 0.3), logdet_gain(cov, J, 0.3)
    _, nrm, edge, lam = outline_point(OCTAGON, np.array([0.3, 0.8]))
    apart = logdet_gain(cov, contact_jacobian(8, edge, lam, nrm), 0.3)
    assert one < two < apart
    assert two - one < 0.2 * one


def test_the_stacked_gains_are_the_gains_one_by_one():
    from tactile_nlp.explore.information import logdet_gains

    rng = np.random.default_rng(5)
    A = rng.standard_normal((16, 16))
    cov = A @ A.T + np.eye(16)
    sets = []
    for _ in range(4):
        _, nrm, edge, lam = outline_point(OCTAGON, rng.random(5))
        sets.append(contact_jacobian(8, edge, lam, nrm))
    np.testing.assert_allclose(logdet_gains(cov, np.stack(sets), 0.3),
                               [logdet_gain(cov, J, 0.3) for J in sets], rtol=1e-12)
