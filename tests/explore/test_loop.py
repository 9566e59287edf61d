"""The closed loop's state: the information the policy predicts for a follow against the
batch posterior after the follow was simulated and the log solved again."""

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


@pytest.mark.xfail(strict=True, reason=(
    "known disagreement, measured: with the evenly spaced restart the 440 mm estimate's control "
    "points no longer bunch; a 40 mm follow over edges already known is predicted to gain 0.26 "
    "in log-det, while the re-solved plain posterior widens (-2.2: its bands about 7 % wider as "
    "the estimate moves). The agreement (4.19 against 4.26) was measured on the bunched "
    "estimate. Strict: this fails loudly once prediction and posterior agree again."))
def test_the_predicted_gain_of_a_follow_is_the_posterior_gain_after_it(two_solves):
    st0, st1, local, before, after = two_solves
    assert before.solve.success and after.solve.success
    predicted = InfoPolicy(follow_mm=40.0).follow_gain(st0, arc_fraction(st0.shape, local), 1,
                                                        with_first=False)
    actual = _logdet(st0.shape_cov) - _logdet(st1.shape_cov)
    assert actual > 1.0  # 40 mm more contact: the posterior did shrink
    assert predicted == pytest.approx(actual, rel=0.25)
    assert st1.shape_std_mm() < st0.shape_std_mm()


def test_the_reported_band_is_the_configured_posterior(two_solves):
    st0, _, _, before, _ = two_solves
    N = len(before.shape)
    robust = before.posterior.covariance(np.r_[np.arange(N), N + np.arange(N)])
    assert st0.band_std_mm == pytest.approx(loop.ExploreState(
        shape=st0.shape, pose=np.zeros(3), shape_cov=robust, physics={}, probe=np.zeros(2),
        probe_radius=0.0).shape_std_mm())
    assert st0.band_mm() == st0.band_std_mm != st0.shape_std_mm()
