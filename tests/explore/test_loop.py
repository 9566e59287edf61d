"""The closed loop's state: the information the policy predicts for a follow against the
batch posterior after the follow was simulated and the log solved again."""

from dataclasses import replace

import numpy as np
import pytest

from tactile_nlp.config.problem import load_problem
from tactile_nlp.data.commanded import Follow
from tactile_nlp.estimate.outcome import Truth
from tactile_nlp.estimate.pipeline import estimate
from tactile_nlp.explore import loop
from tactile_nlp.explore.information import arc_fraction
from tactile_nlp.explore.policies import InfoPolicy
from tactile_nlp.model.geometry import to_object
from tactile_nlp.posterior import uncertainty


def _logdet(cov: np.ndarray) -> float:
    w = np.linalg.eigvalsh(0.5 * (cov + cov.T))
    return float(np.sum(np.log(w[w > 1e-9 * w.max()])))  # without the gauge's null directions


@pytest.fixture(scope="module")
def two_solves(square_yaml):
    prob = load_problem(square_yaml, ["estimation.subsample=5",
                                      "estimation.initial_guess.pose=[0, 0, 0]"])
    sim = loop.world(prob, 1.0)
    sim.run(Follow(440.0, 1))
    log = sim.log()
    before = estimate(prob, log, Truth(sim.vertices, log.true_pose))
    local = to_object(log.contact[-1:], before.poses[-1])[0]
    prior = loop.prior_state(prob, sim, loop.Workspace())
    st0 = loop.state_of(before, prior, sim, prob)
    sim.run(Follow(40.0, 1))
    log = sim.log()
    after = estimate(prob, log, Truth(sim.vertices, log.true_pose), warm=before)
    st1 = loop.state_of(after, st0, sim, prob)
    return st0, st1, local, before, after


def _plain(est, prob, components=None):
    """The shape block of the estimate's plain posterior, and its variance components."""
    spec = replace(prob.estimation.uncertainty, method="plain")
    post, _ = uncertainty.of_estimate(est, spec, components)
    N = len(est.shape)
    return post.covariance(np.r_[np.arange(N), N + np.arange(N)]), post.components


def test_the_predicted_gain_of_a_follow_is_the_posterior_gain_after_it(two_solves, square_yaml):
    """The Fisher information of the predicted contacts (with the posterior's contact noise)
    against the re-solved posterior of the same noise model: its variance components held at
    the first solve's. Measured: predicted 2.24, the posterior 2.55 in log-det."""
    st0, _, local, before, after = two_solves
    prob = load_problem(square_yaml, ["estimation.subsample=5"])
    assert before.solve.success and after.solve.success
    cov0, comp = _plain(before, prob)
    cov1, _ = _plain(after, prob, comp)
    st = replace(st0, shape_cov=cov0)
    predicted = InfoPolicy(follow_mm=40.0, contact_floor_mm=0.0).follow_gain(
        st, arc_fraction(st.shape, local), 1, with_first=False)
    actual = _logdet(cov0) - _logdet(cov1)
    assert actual > 1.0  # 40 mm more contact: the posterior did shrink
    assert predicted == pytest.approx(actual, rel=0.25)
    assert replace(st0, shape_cov=cov1).shape_std_mm() < st.shape_std_mm()


def test_the_data_driven_posterior_also_reestimates_the_noise(two_solves, square_yaml):
    """Why the posterior the policy steers by does not shrink as predicted over a follow:
    each solve estimates the contact noise from its residuals again (0.022 mm before, 0.027
    after the 40 mm on the square), and the posterior scales with it; with the components
    held it shrinks (the test above)."""
    _, _, _, before, after = two_solves
    prob = load_problem(square_yaml, ["estimation.subsample=5"])
    cov0, comp0 = _plain(before, prob)
    cov1, comp1 = _plain(after, prob)
    held, _ = _plain(after, prob, comp0)
    assert comp1["D"] > comp0["D"]  # the new contacts' residuals are larger than the mean
    assert _logdet(cov1) > _logdet(held)  # the re-estimated noise widens the posterior
    assert _logdet(held) < _logdet(cov0)


def test_the_reported_band_is_the_configured_posterior(two_solves):
    st0, _, _, before, _ = two_solves
    N = len(before.shape)
    robust = before.posterior.covariance(np.r_[np.arange(N), N + np.arange(N)])
    assert st0.band_std_mm == pytest.approx(loop.ExploreState(
        shape=st0.shape, pose=np.zeros(3), shape_cov=robust, physics={}, probe=np.zeros(2),
        probe_radius=0.0).shape_std_mm())
    assert st0.band_mm() == st0.band_std_mm != st0.shape_std_mm()


def test_an_unconverged_update_is_said_to_be_reported_not_steered_by():
    """The docs: such an update is reported (converged 0, its G) but not steered by; the
    warning had said '(used)'."""
    w = loop.update_warning(1, "IPOPT: Maximum_Iterations_Exceeded", reported=True)
    assert w == "decision 1: IPOPT: Maximum_Iterations_Exceeded (reported, not steered by)"
    assert "used" not in w
    assert "the last one stays" in loop.update_warning(2, "IPOPT: x", reported=False)


def test_a_state_held_after_an_unconverged_update_is_marked_held(two_solves, square_yaml):
    """The state of a converged estimate is not held; carried past an update that did not
    converge (the new contacts' information added) it is: a policy does not reverse on it."""
    st0, _, _, _, _ = two_solves
    assert not st0.held and not st0.prior
    prob = load_problem(square_yaml, ["estimation.subsample=5"])
    sim = loop.world(prob, 1.0)
    rows = sim.run(Follow(30.0, 1))
    prior = loop.prior_state(prob, sim, loop.Workspace())
    assert prior.prior and not prior.held
    assert loop.informed(prior, sim, rows, 5.0).prior  # still the circle, held
    held = loop.informed(st0, sim, rows, 5.0)
    assert held.held and held.shape_std_mm() < st0.shape_std_mm()
    np.testing.assert_array_equal(held.shape, st0.shape)
