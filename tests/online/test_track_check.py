"""The tracker's plausibility check (tactile_nlp.online.track_check) on hand-made tracks: the
batch's checks read from what the tracker keeps per knot."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from tactile_nlp.estimate.initial_guess import circle_shape
from tactile_nlp.online.track_check import steps_push_mm, track_plausibility


def _tracker(square: np.ndarray, poses: np.ndarray, cut: int | None = None,
             shape: np.ndarray | None = None, window: int = 5) -> SimpleNamespace:
    """A tracker's per-knot record: the probe sliding along the square's bottom edge, 4 mm
    an interval, pushing 1 mm into it (one raw step an interval), the object at ``poses``."""
    n = len(poses)
    contact = np.column_stack([np.linspace(-40.0, 40.0, n), np.full(n, -50.0)])
    normal = np.tile([0.0, -1.0], (n, 1))  # outward: the probe pushes along +y
    steps = [np.array([[*contact[j], *normal[j], 4.0, 1.0]]) for j in range(n - 1)]
    knots = SimpleNamespace(row=list(range(0, 10 * n, 10)), contact=list(contact),
                            normal=list(normal), travel=[4.0] * (n - 1), steps=steps,
                            active=[j != cut for j in range(n - 1)])
    state = SimpleNamespace(shape=square if shape is None else shape, c=38.26)
    return SimpleNamespace(knots=_Sized(knots, n), state=lambda t: state,
                           knot_poses=lambda: poses, start_shape=lambda: circle_shape(8, 30.0),
                           outline=None, W=window,
                           problem=SimpleNamespace(estimation=SimpleNamespace(
                               force_check_deg=15.0)))


class _Sized(SimpleNamespace):
    def __init__(self, ns: SimpleNamespace, n: int) -> None:
        super().__init__(**ns.__dict__)
        self._n = n

    def __len__(self) -> int:
        return self._n


def test_the_push_is_the_probe_motion_into_the_object():
    steps = [np.array([[0, 0, 0.0, -1.0, 3.0, 2.0], [0, 0, 0.0, -1.0, 0.0, -5.0]])]
    assert steps_push_mm(steps) == 2.0  # the second step leaves the object: no push
    assert steps_push_mm([]) == 0.0


def test_a_still_track_passes_and_a_turn_across_a_gap_is_named(square):
    n = 21
    still = np.zeros((n, 3))
    pl = track_plausibility(_tracker(square, still, cut=10))
    assert pl.ok and pl.probe_path_mm == 80.0 and pl.probe_push_mm == 20.0
    turned = still.copy()
    turned[11:, 2] = 0.5  # c |dtheta| = 19 mm where the probe travels 4 mm
    pl = track_plausibility(_tracker(square, turned, cut=10))
    assert pl.codes == ["gap"]
    assert "between log rows 100 and 110 (knots 10 and 11" in pl.problems[0]
    # the same turn where the motion model covers the interval is not a gap's
    assert track_plausibility(_tracker(square, turned)).ok


def test_a_blown_up_or_run_away_track_is_implausible(square):
    n = 21
    still = np.zeros((n, 3))
    assert track_plausibility(_tracker(square, still, shape=1e3 * square)).codes == ["shape"]
    run = still.copy()
    run[:, 0] = np.linspace(0.0, 100.0, n)  # 100 mm for a push of 20 mm
    assert track_plausibility(_tracker(square, run)).codes == ["push"]
    nan = still.copy()
    nan[5, 1] = np.nan
    assert track_plausibility(_tracker(square, nan)).codes == ["nonfinite"]
    assert track_plausibility(_tracker(square, still[:1])) is None


def test_a_jittery_track_is_read_at_its_window_not_knot_by_knot(square):
    """Each knot's pose is the window's estimate as it left: +-2 mm of jitter knot to knot
    adds 80 mm of path over 20 intervals (over the push limit, 3 x 20 + 2 mm) but is no
    motion; read every W-th knot it is 16 mm, and a run-away is as long at any stride."""
    n = 21
    jitter = np.zeros((n, 3))
    jitter[:, 1] = 2.0 * (-1.0) ** np.arange(n)
    assert track_plausibility(_tracker(square, jitter, window=1)).codes == ["push"]
    pl = track_plausibility(_tracker(square, jitter, window=5))
    assert pl.ok and pl.centroid_path_mm == 16.0 and pl.path_stride_knots == 5
    run = np.zeros((n, 3))
    run[:, 0] = np.linspace(0.0, 100.0, n)
    pl = track_plausibility(_tracker(square, run, window=5))
    assert pl.codes == ["push"] and "travels 100 mm (every 5th knot)" in pl.problems[0]


def test_a_track_off_the_measured_force_is_implausible(square):
    """Where the log has a force stream, the batch's force check on the track (every W-th
    knot): a centroid that moves along the force passes, one that moves 30 deg off it
    (the knots' poses turned off the push) is refused; no force stream, no check."""
    n = 31
    along = np.zeros((n, 3))
    along[:, 1] = np.linspace(0.0, 15.0, n)  # +y, 0.5 mm an interval
    rows = 10 * (n - 1) + 1
    force = np.tile([0.0, -2.0], (rows, 1))  # on the probe: the object pushes back (-y)
    pl = track_plausibility(_tracker(square, along), force)
    assert pl.ok and pl.force_motion_deg < 1e-6 and pl.force_intervals == 6
    off = along.copy()
    off[:, 0] = np.tan(np.radians(30.0)) * off[:, 1]
    pl = track_plausibility(_tracker(square, off), force)
    assert pl.codes == ["force"] and abs(pl.force_motion_deg - 30.0) < 1e-6
    assert track_plausibility(_tracker(square, off)).ok  # no force stream
    force[::7] = np.nan  # missing force rows are left out, not a crash
    assert track_plausibility(_tracker(square, off), force).codes == ["force"]


def test_a_mode_p_track_that_turns_away_from_the_pushing_model_is_implausible(square):
    """The batch's soft-motion check on a track (mode P, soft motion): a real hexagon push
    that `solve` refuses on it (0.26 rad against the model's 0.028) tracked with exit 0 at
    14.7 deg RMS. The model's own dead reckoning passes; the same push turned 0.5 rad more
    fails it in the batch's words, said as a warning (commands/track.py); hard motion and
    mode PS are not checked here."""
    from tactile_nlp.nlp.functions import prediction_function
    from tactile_nlp.online.track_check import soft_motion_warnings, track_motion_gaps

    n = 21
    base = _tracker(square, np.zeros((n, 3)))
    poses = np.zeros((n, 3))
    for j in range(n - 1):  # the pushing model's dead reckoning through each step
        steps = base.knots.steps[j].ravel()
        poses[j + 1] = np.asarray(prediction_function(1)(poses[j], 38.26, 0.25, 0.0,
                                                         steps)).ravel()

    def tracker(q: np.ndarray, mode: str = "P", motion: str = "soft") -> SimpleNamespace:
        t = _tracker(square, q)
        t.mode, t.mu_c = mode, 0.25
        t.problem.estimation.motion = motion
        return t

    assert np.abs(track_motion_gaps(tracker(poses))).max() < 1e-9
    pl = track_plausibility(tracker(poses))
    assert pl.ok and pl.motion_excess_rad is not None
    turned = poses.copy()
    turned[:, 2] += np.linspace(0.0, 0.5, n)
    pl = track_plausibility(tracker(turned))
    assert pl.codes == ["motion"] and "the pushing model" in pl.problems[0]
    (said,) = soft_motion_warnings(pl)  # said as a warning, not a reason to refuse
    assert pl.ok and pl.motion_excess_rad > 0.1 and "the pushing model" in said
    assert soft_motion_warnings(pl) == [] and soft_motion_warnings(None) == []
    assert track_motion_gaps(tracker(turned, motion="hard")) is None
    assert track_motion_gaps(tracker(turned, mode="PS")) is None
    assert track_plausibility(tracker(turned, motion="hard")).ok


def test_a_track_that_turns_away_from_the_batch_is_flagged_and_a_close_one_passes():
    """The drift check's comparison: the batch's knots (every 4th row) interpolated at the
    track's (every 2nd); the track's turn drifting 8 deg away by the last knot is flagged
    with the numbers, 1 deg of jitter passes."""
    from tactile_nlp.online.track_check import compare_with_batch

    b_rows = np.arange(0, 401, 4)
    b_poses = np.column_stack([np.linspace(0, 20, len(b_rows)), np.zeros(len(b_rows)),
                               np.linspace(0.0, 1.0, len(b_rows))])
    rows = np.arange(0, 401, 2)
    truth_like = np.column_stack([np.linspace(0, 20, len(rows)), np.zeros(len(rows)),
                                  np.linspace(0.0, 1.0, len(rows))])
    drifting = truth_like.copy()
    drifting[:, 2] += np.radians(np.linspace(0.0, 8.0, len(rows)))
    d = compare_with_batch(rows, drifting, b_rows, b_poses, 5.0, 19.0, 23.0)
    assert d.checked and not d.ok and d.knots == len(rows)
    assert np.isclose(d.theta_max_deg, 8.0) and d.worst_knot == len(rows) - 1
    assert "8.00 deg at knot 200" in d.problem_text() and "c 19.00 mm" in d.problem_text()
    close = truth_like.copy()
    close[:, 2] += np.radians(np.sin(np.arange(len(rows))))  # +-1 deg
    assert compare_with_batch(rows, close, b_rows, b_poses, 5.0, 23.0, 23.0).ok
    # a constant offset from the first knot on is the gauge, not drift
    shifted = truth_like.copy()
    shifted[:, 2] += 0.3
    d = compare_with_batch(rows, shifted, b_rows, b_poses, 5.0, 23.0, 23.0)
    assert d.ok and d.theta_max_deg < 1e-9


def test_a_batch_that_is_no_success_leaves_the_drift_unchecked_and_says_so():
    from tactile_nlp.online.track_check import Drift, compare_with_batch

    d = Drift(5.0, 0, None, None, None, None, 19.0, None, "the spacing check failed", 1.0)
    assert d.ok and not d.checked
    assert "not checked" in d.unchecked_text() and "the spacing check failed" in \
        d.unchecked_text()
    assert d.to_dict()["checked"] is False
    # a batch that does not span the track's knots compares nothing
    d = compare_with_batch(np.arange(10), np.zeros((10, 3)), np.array([20, 30]),
                           np.zeros((2, 3)), 5.0, 1.0, 1.0)
    assert not d.checked and d.ok


@pytest.mark.slow
def test_a_track_given_a_wrong_c_is_flagged_and_the_right_one_passes(square_yaml,
                                                                      short_overrides):
    """The drift check on real tracks of the square's short log (250 knots): the tracker
    given c 0.7 times the outline's (a deliberate error the window cannot see: its poses
    are the dead reckoning of that c) turns 19 deg away from the batch of the same log
    (22 deg off the truth); given the problem's own c it stays within 0.1 deg."""
    from tactile_nlp.config.problem import load_problem
    from tactile_nlp.estimate.pipeline import load_data
    from tactile_nlp.online.replay import replay
    from tactile_nlp.online.track_check import drift_check
    from tactile_nlp.online.tracker import Tracker

    sets = [*short_overrides, "online.window_knots=10", "estimation.weights.F=0"]
    problem = load_problem(square_yaml, sets)
    log, _, _ = load_data(problem)
    good = Tracker(problem)
    replay(good, log)
    d = drift_check(problem, log, good, 5.0)
    assert d.checked and d.ok and d.theta_max_deg < 0.1 and d.knots == 250
    wrong = Tracker(load_problem(square_yaml, [*sets, "estimation.physics.c_scale=0.7"]))
    replay(wrong, log)
    d = drift_check(problem, log, wrong, 5.0)
    assert wrong.phase == "tracking" and d.checked and not d.ok and d.theta_max_deg > 10.0
    assert d.problem_text().startswith("drifting track: its turn departs from the batch")


@pytest.mark.slow
def test_the_noisy_probe_log_starts_from_the_passing_batch_and_its_drift_is_flagged(
        noisy_ellipse_log, tmp_path, capsys):
    """The new user's noisy ellipse (tests/online/test_tracker.py): the start-up batch
    through the batch's physics gate holds c but fails its spacing check (1.3 revolutions
    do not decide this outline with c tied); the c-free batch passes it and is the start.
    With c free the track drifts 6.09 deg from the batch of the same log, which passes
    (measured; c 19.26 mm against the batch's 23.16): `track` exits 3 for the drift, and
    result.json's notes say which start-up batch the tracking began from and why."""
    import json

    from tactile_nlp.cli import main

    code = main(["track", str(noisy_ellipse_log), "--out", str(tmp_path / "o"), "--no-plots"])
    err = capsys.readouterr().err
    assert code == 3, err
    assert "exit 3: drifting track: its turn departs from the batch" in err
    assert "the start-up batch (279 knots) is no success" not in err
    res = json.loads((tmp_path / "o" / "result.json").read_text())
    d = res["online"]["drift"]
    assert not res["success"] and d["checked"] and not d["ok"] and d["theta_max_deg"] > 5.0
    assert d["batch_c_mm"] - d["track_c_mm"] > 2.0
    (note,) = [n for n in res["notes"] if n.startswith("the start-up batch: the physics gate")]
    assert "but that batch failed its checks (the log does not decide the outline" in note
    assert f"note: {note}" in err
    assert [(s["stage"], s["success"]) for s in res["stages"]] == [
        ("start-up batch: 279 knots", True),
        ("start-up batch (the physics staged and gated): 279 knots, not used", False)]
