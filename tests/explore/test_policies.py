"""The policies: the safety rule, the info policy's choice, the contour policy."""

import time

import numpy as np
import pytest

from tactile_nlp.data.commanded import Approach, Follow
from tactile_nlp.explore.policies import (
    ContourPolicy,
    InfoPolicy,
    RandomPolicy,
    macro_travel,
    path_clearance,
    predictor,
)
from tactile_nlp.explore.state import ExploreState, Workspace
from tactile_nlp.model.geometry import to_world

SQUARE = np.array([[-50.0, -50.0], [50.0, -50.0], [50.0, 50.0], [-50.0, 50.0]])
N = 8


def _outline():
    """The square as 8 control points (corners and edge midpoints), counter-clockwise."""
    pts = []
    for a, b in zip(SQUARE, np.roll(SQUARE, -1, axis=0)):
        pts += [a, 0.5 * (a + b)]
    return np.array(pts)


def state(box: Workspace | None = None, std: float = 5.0) -> ExploreState:
    return ExploreState(shape=_outline(), pose=np.zeros(3), shape_cov=std**2 * np.eye(2 * N),
                        physics={"c": 38.0, "mu_c": 0.25}, probe=np.array([0.0, -55.0]),
                        probe_radius=5.0, touching=True, workspace=box or Workspace())


def _predicted_in_box(policy, st, macro) -> bool:
    sim = predictor(st, 2.0)
    for a in macro:
        if isinstance(a, Approach):
            sim.probe = np.asarray(a.target) - a.standoff_mm * np.asarray(a.direction)
            sim.run(Approach(a.target, a.direction, a.standoff_mm, a.reach_mm))
        elif not sim.touching():
            break
        else:
            sim.run(a)
    return all(st.workspace.contains(to_world(sim.vertices, r[3])) for r in sim.rows)


@pytest.mark.parametrize("make", [lambda: InfoPolicy(senses=(1, -1)),
                                  lambda: RandomPolicy(seed=3, senses=(1, -1))])
def test_an_action_that_pushes_the_object_out_of_the_box_is_never_chosen(make):
    box = Workspace(lo=(-57.0, -57.0), hi=(57.0, 57.0), margin_mm=2.0)  # 7 mm of room
    st = state(box)
    policy = make()
    chosen = [policy.plan(st) for _ in range(3)]
    assert policy.rejected > 0  # the rule was exercised: some candidates push it out
    for m in chosen:
        assert _predicted_in_box(policy, st, m)


def test_the_best_candidate_in_a_roomy_box_would_leave_the_tight_one():
    """The rule is not vacuous: without it info would take an action that leaves the box."""
    tight = state(Workspace(lo=(-57.0, -57.0), hi=(57.0, 57.0), margin_mm=2.0))
    roomy = InfoPolicy(senses=(1, -1))
    m = roomy.plan(state())
    assert roomy.rejected == 0 and not _predicted_in_box(roomy, tight, m)
    careful = InfoPolicy(senses=(1, -1))
    assert careful.plan(tight) != m


def test_the_transit_never_goes_through_the_estimated_object():
    st = state()
    policy = RandomPolicy(seed=0)
    for _ in range(10):
        a = policy.plan(st)[0]
        path = np.vstack([st.probe, np.asarray(a.via)])
        assert path_clearance(st, path) >= st.probe_radius - 1e-6  # it leaves from a contact
        if len(path) > 3:  # round the object: the legs between keep the margin too
            assert path_clearance(st, path[1:-1]) >= st.probe_radius + st.workspace.margin_mm - 1e-6


def test_info_takes_the_best_scoring_safe_candidate_and_scores_per_mm():
    st = state()
    policy = InfoPolicy()
    m = policy.plan(st)
    assert m == policy.last_scores[0][1]  # roomy box: the best is safe
    score, best = policy.last_scores[0]
    assert score == pytest.approx(max(s for s, _ in policy.last_scores))
    # a follow from here (either sense) costs no transit: its score is its gain over its
    # own length; on the symmetric estimate both senses score alike
    follows = [(s, x) for s, x in policy.candidates(st) if len(x) == 1]
    lengths = sorted(f * policy.follow_mm for f in policy.lengths)
    assert sorted((x[0].sense, x[0].length_mm) for _, x in follows) == \
        [(s, L) for s in (-1, 1) for L in lengths]
    assert all(isinstance(x[0], Follow) for _, x in follows)
    assert all(macro_travel(st, x) == pytest.approx(x[0].length_mm) for _, x in follows)
    # on the symmetric estimate both senses score alike
    a, b = [sc for sc, x in follows if x[0].length_mm == policy.follow_mm]
    assert a == pytest.approx(b, rel=1e-6)


def test_info_goes_where_the_posterior_is_uncertain():
    st = state(std=0.01)
    i = np.array([4, 5])  # the top edge's corner and midpoint (x, y) badly known
    for j in (*i, *(N + i)):
        st.shape_cov[j, j] = 20.0**2
    policy = InfoPolicy()
    m = policy.plan(st)
    # it goes to the top: an approach there, or following on far enough (150 mm from the
    # bottom's middle, counter-clockwise, is the top right corner)
    assert (isinstance(m[0], Approach) and m[0].target[1] > 0) or (
        isinstance(m[0], Follow) and m[0].sense > 0 and m[0].length_mm >= 150)


def test_contour_follows_on_counter_clockwise():
    m = ContourPolicy().plan(state())
    assert m == (Follow(40.0, 1),)


def test_a_decision_of_info_at_n8_is_fast_enough_to_measure():
    st, policy = state(), InfoPolicy()
    times = []
    for _ in range(5):
        t0 = time.perf_counter()
        policy.plan(st)
        times.append(time.perf_counter() - t0)
    assert min(times) < 1.0  # a loose bound on a shared machine; results/ has the p99


def test_a_probe_inside_a_wrong_estimate_leaves_it_straight_out():
    """In contact with the true object but inside the estimate (a prior circle too big):
    the transit's first leg runs out along the ray from the estimated centroid."""
    st = state()
    st.shape = 1.2 * st.shape  # the probe at (0, -55) is now inside the estimate
    m = RandomPolicy(seed=1).plan(st)
    via = np.asarray(m[0].via)
    a, b = st.probe, via[0]
    assert abs(a[0] * b[1] - a[1] * b[0]) < 1e-6 * np.hypot(*a) * np.hypot(*b)
    assert np.hypot(*b) > np.hypot(*a)
    assert path_clearance(st, via) >= st.probe_radius - 1e-6


def test_a_follow_after_a_missed_approach_is_replanned():
    st = state()
    policy = RandomPolicy(seed=2)
    first = policy.next_action(st)
    assert isinstance(first, Approach) and isinstance(policy.queue[0], Follow)
    st.touching = False  # the approach met nothing: the estimate was wrong there
    assert isinstance(policy.next_action(st), Approach)


@pytest.mark.parametrize("touching", [True, False])
def test_the_lazy_ranking_is_the_order_of_scoring_every_candidate(touching):
    """The best-first search plans a transit only where its bound could still win: the
    candidates it yields come in the order (and with the scores) of scoring all of them."""
    rng = np.random.default_rng(4)
    st = state()
    A = rng.standard_normal((2 * N, 2 * N))
    st.shape_cov = A @ A.T + np.eye(2 * N)  # no symmetry: no ties between candidates
    st.touching = touching
    policy = InfoPolicy()
    every = policy.candidates(st)
    lazy = []
    for score, m in policy.ranked(st):
        lazy.append((score, m))
        if len(lazy) == 6:
            break
    assert [m for _, m in lazy] == [m for _, m in every[:6]]
    np.testing.assert_allclose([s for s, _ in lazy], [s for s, _ in every[:6]], rtol=1e-12)


def test_following_back_right_after_a_follow_pays_for_the_stretch_again():
    st = state()
    policy = InfoPolicy()
    policy.last_follow = Follow(policy.follow_mm, 1)  # it has just followed counter-clockwise
    back = [(s, x[0]) for s, x in policy.candidates(st) if len(x) == 1 and x[0].sense < 0]
    on = [(s, x[0]) for s, x in policy.candidates(st) if len(x) == 1 and x[0].sense > 0]
    assert all(f.length_mm > policy.follow_mm for _, f in back)  # over the stretch, then on
    assert sorted(f.length_mm for _, f in back) == sorted(f.length_mm + policy.follow_mm
                                                          for _, f in on)
    # on the symmetric square the same new contacts, but the longer travel: a lower score
    assert max(s for s, _ in back) < max(s for s, _ in on)


def test_info_executes_only_follow_mm_of_a_longer_follow_it_chose():
    """The longer follows are a lookahead: the policy decides again after follow_mm."""
    st = state(std=0.01)
    i = np.array([4, 5])  # the top badly known: following on far scores best
    for j in (*i, *(N + i)):
        st.shape_cov[j, j] = 20.0**2
    policy = InfoPolicy()
    planned = policy.plan(st)
    a = InfoPolicy().next_action(st)
    if isinstance(planned[-1], Follow) and len(planned) == 1:
        assert planned[0].length_mm > policy.follow_mm  # the lookahead chose a long one
        assert a == Follow(policy.follow_mm, planned[0].sense)
    else:
        assert isinstance(a, Approach) and policy.executed(planned)[-1].length_mm == \
            policy.follow_mm
    assert InfoPolicy(receding=False).executed(planned) == planned
    policy.last_follow = Follow(policy.follow_mm, -1)  # a follow back re-travels, then on
    assert policy.executed((Follow(policy.follow_mm + 4 * policy.follow_mm, 1),)) == (
        Follow(2 * policy.follow_mm, 1),)


def test_a_tie_between_the_senses_goes_counter_clockwise():
    """On the symmetric square both senses score alike but for rounding: the tie goes
    counter-clockwise (contour following's sense), whatever the rounding."""
    st = state()
    scores = {x[0].sense: s for s, x in InfoPolicy().candidates(st)
              if len(x) == 1 and x[0].length_mm == 40.0}
    assert scores[1] == pytest.approx(scores[-1], rel=1e-9)
    for eps in (0.0, 1e-12, 1e-11):  # clockwise ahead by rounding's size: still ccw
        s2 = state()
        for j in (0, 7, N, N + 7):  # the corner and the side clockwise of the probe
            s2.shape_cov[j, j] *= 1 + eps
        m = InfoPolicy().plan(s2)
        assert isinstance(m[0], Follow) and m[0].sense == 1


def test_a_held_state_never_reverses_the_follow():
    """Behind the probe badly known: on a converged state info goes back; on a held one
    (the last update did not converge: a stale outline and pose) it does not."""
    st = state(std=0.01)
    for j in (0, 7):  # the lower-left corner and the left side's middle, behind a ccw follow
        for k in (j, N + j):
            st.shape_cov[k, k] = 20.0**2
    policy = InfoPolicy()
    policy.last_follow = Follow(policy.follow_mm, 1)  # it has just followed counter-clockwise
    m = policy.plan(st)
    assert isinstance(m[0], Follow) and m[0].sense == -1  # back, where it is uncertain
    st.held = True
    for _ in range(2):
        m = policy.plan(st)
        assert not (len(m) == 1 and m[0].sense == -1)
        assert all(len(x) > 1 or x[0].sense == 1 for _, x in policy.last_scores)


def test_on_the_prior_circle_info_follows_on_counter_clockwise():
    """Before any estimate the senses' scores differ only by where the circle's control
    points sit: on a prior state the follow on is counter-clockwise even where clockwise
    scores more (here: the corner clockwise of the probe badly known)."""
    st = state(std=0.01)
    for j in (0, 7):
        for k in (j, N + j):
            st.shape_cov[k, k] = 20.0**2
    m = InfoPolicy().plan(st)
    assert isinstance(m[0], Follow) and m[0].sense == -1  # an estimate: clockwise scores
    st.prior = True
    m = InfoPolicy().plan(st)
    assert not (len(m) == 1 and m[0].sense == -1)
