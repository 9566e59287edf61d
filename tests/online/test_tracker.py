"""The moving-horizon tracker (tactile_nlp.online.tracker) and its window NLP
(tactile_nlp.online.window,
tactile_nlp.online.window_solvers): the window is the batch NLP plus an arrival cost; a window
longer than the log ends at the batch optimum; on a short log the tracker matches the
batch's G; the compiled shift equals the numpy marginalisation; bad streams are refused."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from tactile_nlp.config.estimation_settings import SolverSpec
from tactile_nlp.config.problem import load_problem
from tactile_nlp.estimate.metrics import G_metric
from tactile_nlp.estimate.pipeline import estimate, load_data, structure_for
from tactile_nlp.estimate.solver import solve
from tactile_nlp.nlp.formulation import build, pack_parameters, prepare_data
from tactile_nlp.online.replay import final_metrics, online_summary, replay, samples_of
from tactile_nlp.online.tracker import GAUGE_WEIGHT, Sample, Tracker, TrackerError
from tactile_nlp.online.window import WindowData, build_window, leaving_prior, shift_function
from tactile_nlp.online.window_solvers import make_window_solver

# about 1.5 revolutions in 125 knots: the start-up ends at about 112 knots
ONE_AND_A_HALF = ["data.simulate.steps=1500", "data.simulate.step_mm=0.5",
                  "estimation.subsample=12"]


@pytest.fixture(scope="module")
def short_run(square_yaml, short_overrides):
    """The square's short log (250 knots, 2 revolutions) tracked with W = 10, and the batch."""
    # F = 0: on the start-up's 167 knots (1.3 revolutions) the free-space term leads the
    # batch to G = 0.151 mm (0.033 without it; the whole log: 0.045 either way), which the
    # tracker then carries (0.106 at the end): a known weakness of F on partial overlaps,
    # kept out of this test of the tracker's mechanics (README, Online)
    problem = load_problem(square_yaml, short_overrides + ["online.window_knots=10",
                                                           "estimation.weights.F=0"])
    log, truth, _ = load_data(problem)
    tracker = Tracker(problem)
    rep = replay(tracker, log)
    return problem, log, truth, tracker, rep, estimate(problem, log, truth)


def test_the_tracker_matches_the_batch_on_a_short_log(short_run):
    problem, log, truth, tracker, rep, batch = short_run
    assert tracker.phase == "tracking" and len(tracker.knots) == len(batch.knots) == 250
    assert all(u.state.success for u in rep.updates)
    assert [u.knot for u in rep.updates] == list(range(1, 250))  # one update per knot
    poses = tracker.knot_poses()
    assert np.all(np.isfinite(poses))
    g = final_metrics(tracker, truth.vertices, truth.poses[tracker.knot_rows()])["G_mm"]
    assert g < 1.2 * batch.metrics["G_mm"]  # 0.045 against the batch's 0.044 mm
    # the knots that left the window kept the estimate they left with; the last W are the
    # window's current solution
    w = tracker._window(tracker.first)[0]
    _, window_poses, _ = w.nlp.layout.unpack_x(tracker.x)
    np.testing.assert_array_equal(poses[-10:], window_poses[:10])
    summary = online_summary(rep, tracker)
    assert summary.updates == 249 and summary.window_knots == 10
    assert summary.latency_ms.p50 <= summary.latency_ms.p99 <= summary.latency_ms.max
    assert 100 < summary.start_up_knots < 250


def test_the_provisional_start_is_replaced_by_the_batch_of_the_data_so_far(short_run):
    problem, log, truth, tracker, rep, _ = short_run
    start = [u for u in rep.updates if u.state.phase == "start-up"]
    n = len(tracker.reinit.knots)
    assert len(start) == n - 2 and rep.updates[len(start)].state.phase == "tracking"
    # the batch of the data so far is what the pipeline computes on those rows
    rows = (n - 1) * problem.estimation.subsample + 1
    again = estimate(problem, log.slice(0, rows))
    np.testing.assert_allclose(again.shape, tracker.reinit.shape, atol=1e-12)
    # and it replaced the provisional poses of every knot so far
    first_g = G_metric(tracker.reinit.shape, tracker.reinit.poses, truth.vertices,
                       truth.poses[tracker.knot_rows()[:n]])
    assert first_g < 0.1


@pytest.fixture(scope="module")
def whole_log_window(square_yaml):
    """A window of 125 knots over a 125-knot log (the start-up ends at about 112)."""
    problem = load_problem(square_yaml, ONE_AND_A_HALF + ["online.window_knots=125"])
    log, truth, _ = load_data(problem)
    tracker = Tracker(problem)
    replay(tracker, log)
    return problem, log, tracker


def test_a_window_longer_than_the_log_is_the_batch_nlp(whole_log_window):
    problem, log, tracker = whole_log_window
    assert tracker.first == 0 and tracker.n_valid == 125 == len(tracker.knots)
    est = problem.estimation
    data = prepare_data(log, est.subsample)
    batch = build(structure_for(problem, est.control_points, data))
    w = tracker._window(0)[0]
    shape, poses, _ = w.nlp.layout.unpack_x(tracker.x)
    xb = batch.layout.pack_x(shape, poses)
    pb = pack_parameters(batch.layout, data, est, problem.estimator_mu_c())
    pw = tracker._parameters(w, 0)
    f_w = float(w.nlp.residual_function()(tracker.x, pw).T @ w.nlp.residual_function()(
        tracker.x, pw))
    f_b = float(batch.residual_function()(xb, pb).T @ batch.residual_function()(xb, pb))
    assert f_w == pytest.approx(f_b, rel=1e-12)  # no prior: the window is the batch
    # and its solution is the batch's optimum: IPOPT from it does not move it
    x0 = xb.copy()
    lbx, ubx = np.full_like(x0, -np.inf), np.full_like(x0, np.inf)
    i = batch.layout.pose_slice.start + 2
    lbx[i] = ubx[i] = x0[i]
    out = solve(batch, x0, pb, lbx, ubx, SolverSpec(max_iter=50))
    assert out.success
    np.testing.assert_allclose(out.x, x0, atol=2e-3)  # mm and rad


def test_the_compiled_shift_equals_the_numpy_marginalisation(whole_log_window):
    """One knot leaving the window, hard and soft motion, with and without the gauge row."""
    problem, log, tracker = whole_log_window
    for motion in ("hard", "soft"):
        w = tracker._window(0)[0]
        if motion == "soft":
            w = build_window(replace(w.structure, motion="soft"))
        p = tracker._parameters(w, 0)
        shift = shift_function(w)
        for gauge in (0.0, GAUGE_WEIGHT):
            ref = leaving_prior(w.linearization, tracker.x, p, 1, gauge or None)
            r, offset = (np.asarray(v) for v in shift(tracker.x, p, gauge))
            info = ref.R.T @ ref.R
            tol = 1e-9 * np.abs(info).max()
            np.testing.assert_allclose(r.T @ r, info, rtol=1e-9, atol=tol)
            # the same quadratic: the information vector R^T R mean (the mean itself is free
            # where nothing informs it: this window had no prior yet)
            np.testing.assert_allclose(r.T @ offset.ravel(), info @ ref.mean, rtol=1e-8,
                                       atol=tol * np.abs(ref.mean).max())


def test_gauss_newton_steps_reach_the_ipopt_solution_of_a_window(whole_log_window):
    problem, log, tracker = whole_log_window
    w = tracker._window(0)[0]
    p = tracker._parameters(w, 0)
    lbx, ubx = np.full(len(tracker.x), -np.inf), np.full(len(tracker.x), np.inf)
    i = w.nlp.layout.pose_slice.start + 2
    lbx[i] = ubx[i] = tracker.x[i]
    x0 = tracker.x + np.random.default_rng(2).normal(0, 0.05, tracker.x.shape)
    x0[i] = tracker.x[i]
    gn = make_window_solver(w, "gn", 8).solve(x0, p, lbx, ubx)
    ip = make_window_solver(w, "ipopt", 200).solve(x0, p, lbx, ubx)
    assert gn.success and ip.success and gn.x[i] == tracker.x[i]
    # both stop among the kinks of contact switching: the same cost to 1 %, the same point
    # to a few hundredths of a mm (from 0.05 mm of noise), the constraints met
    assert gn.f < 1.01 * ip.f
    np.testing.assert_allclose(gn.x, ip.x, atol=0.03)
    assert gn.constraint_violation < 1e-6  # mm, as IPOPT's acceptable level


def test_masked_tail_knots_do_not_count(square_yaml, square_log):
    """The growing start: window knots past the data have scale 0 and padded motion (no
    probe displacement), so the window is the batch NLP of the knots so far."""
    problem = load_problem(square_yaml, [])
    est = problem.estimation
    log, _ = square_log(600)
    data = prepare_data(log, 25)  # 24 knots
    k = 12
    window = build_window(structure_for(problem, 8, data))
    steps = data.steps.copy()
    steps[k - 1:] = 0.0
    steps[k - 1:, :, 2] = 1.0
    part = WindowData(data.knots, data.contact, data.normal, steps, data.motion_intervals,
                      knot_scale=(np.arange(data.n_knots) < k).astype(float))
    head = prepare_data(log.slice(0, (k - 1) * 25 + 1), 25)
    batch = build(structure_for(problem, 8, head))
    poses = log.true_pose[data.knots].copy()
    poses[k:] = poses[k - 1]
    shape = np.array([[-50, -50], [0, -50], [50, -50], [50, 0], [50, 50], [0, 50], [-50, 50],
                      [-50, 0]], float) + 0.3
    lay = window.nlp.layout
    pw = lay.pack_p(part, {w: getattr(est.weights, w) for w in lay.weight_keys}, tau=0.3,
                    mu=0.25, robust_scale=1.0, arrival_R=np.zeros(19 * 19),
                    arrival_offset=np.zeros(19))
    pb = pack_parameters(batch.layout, head, est, 0.25)
    rw = np.asarray(window.nlp.residual_function()(lay.pack_x(shape, poses), pw)).ravel()
    rb = np.asarray(batch.residual_function()(batch.layout.pack_x(shape, poses[:k]), pb)).ravel()
    assert rw @ rw == pytest.approx(rb @ rb, rel=1e-12)
    # the tail's motion constraints hold exactly: no motion predicted
    g = np.asarray(window.linearization.at(lay.pack_x(shape, poses), pw)[2]).ravel()
    gk = g[window.nlp.constraint_blocks["K"]].reshape(-1, 2)
    gl = g[window.nlp.constraint_blocks["L"]]
    np.testing.assert_allclose(gk[k - 1:], 0, atol=1e-12)
    np.testing.assert_allclose(gl[k - 1:], 0, atol=1e-12)


def test_bad_samples_are_counted_and_bad_settings_refused(square_yaml, tiny_overrides,
                                                            square_log):
    problem = load_problem(square_yaml, tiny_overrides)
    tracker = Tracker(problem)
    log, _ = square_log(50)
    s = samples_of(log)
    tracker.update(s[1])
    assert tracker.update(s[0]).knot == -1  # before the last sample: dropped, counted
    tracker.update(Sample(5.0, np.array([np.nan, 0.0]), np.zeros(2), np.array([1.0, 0])))
    assert (tracker.faults.out_of_order, tracker.faults.nan_rows) == (1, 1)
    # a row without contact is probe motion, no knot
    assert tracker.update(Sample(6.0, np.zeros(2), np.zeros(2), np.zeros(2), False)).knot == -1
    with pytest.raises(TrackerError, match="window_knots"):
        Tracker(problem, window_knots=1)
    with pytest.raises(TrackerError, match="not mode S"):
        Tracker(load_problem(square_yaml, tiny_overrides + ["estimation.mode=S"]))
    with pytest.raises(TrackerError, match="initial_guess.pose"):
        Tracker(load_problem(square_yaml, tiny_overrides + ["estimation.mode=P"]))


def test_samples_completing_several_knots_at_once_are_caught_up(short_run):
    """A tracker that fell behind solves the pending knots in one update (at most W - 1 a
    window solve) and ends close to the knot-by-knot tracker."""
    problem, log, truth, one, _, _ = short_run
    behind = Tracker(problem)
    taken = 0
    for s in samples_of(log):
        if behind.add(s):
            taken += 1
            if behind.phase == "start-up" or taken % 23 == 0:
                behind.solve()
    behind.solve()
    assert len(behind.knots) == len(one.knots) and behind.first == one.first
    assert np.all(np.isfinite(behind.knot_poses()))
    g_one = final_metrics(one, truth.vertices, truth.poses[one.knot_rows()])["G_mm"]
    g_behind = final_metrics(behind, truth.vertices, truth.poses[behind.knot_rows()])["G_mm"]
    assert g_behind < 1.5 * g_one


def test_a_recorded_log_is_tracked_with_c_free_and_the_rest_known(square_yaml, tmp_path):
    """On a log the batch estimates c and mu_c (estimation.physics: auto, staged from the
    prior physics); the tracker estimates c at most: its window and its start-up batch keep
    mu_c and the probe offset known (with mu_c free the batch's arrival prior had one column
    more than the window)."""
    from tactile_nlp.config.estimation_settings import physics_modes
    from tactile_nlp.data.contact_log import save_csv

    log, _, _ = load_data(load_problem(square_yaml, ONE_AND_A_HALF))
    save_csv(log, tmp_path / "log.csv")
    (tmp_path / "p.yaml").write_text("probe: {radius: 5.0}\ndata: {log: log.csv}\n"
                                     "estimation: {subsample: 12}\n"
                                     "online: {window_knots: 10}\n")
    problem = load_problem(tmp_path / "p.yaml")
    assert physics_modes(problem) == {"c": "staged", "mu_c": "staged", "probe_offset": "known"}
    tracker = Tracker(problem)
    assert physics_modes(tracker.problem) == {"c": "free", "mu_c": "known",
                                              "probe_offset": "known"}
    assert tracker.problem.estimation.time_line.max_normal_jump_deg == 180.0  # no glitch test
    rep = replay(tracker, log)
    assert tracker.phase == "tracking" and all(u.state.success for u in rep.updates)
    assert np.all(np.isfinite(tracker.knot_poses()))


def test_the_start_up_takes_the_gated_batch_only_where_the_gate_held_the_physics():
    """Tracker._gate: the batch solved as `solve` stages the physics is the start where
    its gate held c and mu_c (c tied to the shape, mu_c not a variable) and it passed its
    checks, or neither batch did; where the gate freed either, or only the c-free batch
    passed, the c-free batch (what the window estimates) is, and the other is kept aside."""
    from types import SimpleNamespace

    def batch(c: float, globals_: tuple[str, ...], turn: float = 0.0,
              ok: bool = True) -> SimpleNamespace:
        lay = SimpleNamespace(free_c="c" in globals_, globals=globals_)
        poses = np.zeros((5, 3))
        poses[:, 2] = np.linspace(0.0, turn, 5)
        return SimpleNamespace(c=c, nlp=SimpleNamespace(layout=lay), poses=poses,
                               solve=SimpleNamespace(success=ok),
                               failure=None if ok else "the log does not decide the outline")

    def gate(free: SimpleNamespace, gated: SimpleNamespace) -> tuple:
        t = SimpleNamespace(problem=problem, start_up_other=None, start_up_note=None,
                            start_up_gated=False)
        return Tracker._gate(t, free, gated), t

    problem = SimpleNamespace(estimation=SimpleNamespace(physics=SimpleNamespace(c_scale=1.0)))
    free = batch(20.2, ("c",))
    for gated, held in ((batch(23.0, (), np.radians(6.0)), True),
                        (batch(22.0, ("c", "mu")), False), (batch(23.0, ("mu",)), False),
                        (batch(21.0, ("c",)), False), (batch(21.0, ("c",), ok=False), False)):
        out, t = gate(free, gated)
        assert out is (gated if held else free) and t.start_up_other is (free if held else gated)
        assert (t.start_up_note is not None) == held == t.start_up_gated
    out, t = gate(free, batch(23.0, (), np.radians(6.0)))
    assert "took 20.20 mm (the two batches' turns up to 6.00 deg apart): the tracking window " \
        "ties c to the shape" in t.start_up_note
    # held, but only the c-free batch passed its checks: the c-free batch, said in the note
    gated = batch(23.0, (), np.radians(6.0), ok=False)
    out, t = gate(free, gated)
    assert out is free and t.start_up_other is gated and not t.start_up_gated
    assert "but that batch failed its checks (the log does not decide the outline) where " \
        "the c-free one passed: the tracking starts from the c-free batch" in t.start_up_note
    # held and neither passed: the gated batch, as where both pass
    for ok_free in (True, False):
        gated = batch(23.0, (), np.radians(6.0), ok=ok_free)
        out, t = gate(batch(20.2, ("c",), ok=ok_free), gated)
        assert out is gated and t.start_up_gated


def test_a_known_c_is_the_believed_c_scale_times_the_outline_s(square_yaml, tiny_overrides):
    """Mode P (c known): the window ties c to c_scale x c(uniform pressure) of the outline,
    as the batch does, and publishes that c: with c_scale 0.7 the track follows the batch
    solved with 0.7 (measured 0.03 deg apart; the batch with c_scale 1 is 21 deg away) and
    its c is 0.7 times the c_scale-1 track's."""
    base = tiny_overrides + ["estimation.mode=P", "online.window_knots=10"]
    log, truth, _ = load_data(load_problem(square_yaml, base))
    p0 = [float(v) for v in truth.poses[0]]
    sets = base + [f"estimation.initial_guess.pose=[{p0[0]!r},{p0[1]!r},{p0[2]!r}]"]
    tracks = {}
    for scale in (1.0, 0.7):
        problem = load_problem(square_yaml, sets + [f"estimation.physics.c_scale={scale}"])
        tracks[scale] = Tracker(problem)
        replay(tracks[scale], log)
    batch = estimate(problem, log)  # c_scale 0.7
    assert tracks[0.7].state(0.0).c == pytest.approx(0.7 * tracks[1.0].state(0.0).c, rel=1e-12)
    assert tracks[0.7].state(0.0).c == pytest.approx(batch.c, rel=1e-9)

    def apart(poses: np.ndarray) -> float:
        return float(np.degrees(np.abs(tracks[0.7].knot_poses()[:, 2] - poses[:, 2])).max())

    assert apart(batch.poses) < 0.5 and apart(tracks[1.0].knot_poses()) > 10.0


@pytest.mark.slow
def test_a_noisy_probe_log_starts_from_the_batch_that_passes(noisy_ellipse_log):
    """A new user's log: a simulated ellipse pushed across its long side with a noisy probe
    (0.05 mm on 0.18 mm steps) and a 40-row gap, saved as a log (physics auto: staged),
    then 5 rows deleted (dropouts) and 8 flagged out of contact (a loss). The start-up
    batch solved as `solve` stages the physics holds c and mu_c at the belief (c tied to
    the outline's 23.0 mm) but fails its spacing check on 1.3 revolutions; c freed without
    the gate (20.2 mm; the truth's 23.8) passes it, so the tracking starts from that batch
    and keeps the gated one aside, and its tracking knots drift to 7.8 deg off the truth
    at the last (evaluation only; `track`'s drift check flags it, results/track_check.md)."""
    problem = load_problem(noisy_ellipse_log)
    log, truth, _ = load_data(problem)
    tracker = Tracker(problem)
    replay(tracker, log)
    assert tracker.phase == "tracking" and tracker.faults.dropouts and tracker.faults.losses
    assert tracker.limit_surface == "free" and tracker.reinit.solve.success
    assert tracker.reinit.c < 21.0 and not tracker.start_up_gated
    other = tracker.start_up_other
    assert not other.nlp.layout.free_c and not other.solve.success
    assert "the log does not decide the outline" in other.failure
    assert "but that batch failed its checks" in tracker.start_up_note
    rows = tracker.knot_rows()
    n0 = len(tracker.reinit.knots)
    err = np.degrees(np.abs(tracker.knot_poses()[n0:, 2] - truth.poses[rows[n0:], 2]))
    assert len(err) > 30 and err[-1] > 5.0  # the c-free start drifts
