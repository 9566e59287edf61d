"""Is a track plausible? The batch's blow-up checks on the tracker's final estimate.

A window solve can run away (a blown-up outline, poses that outrun the probe) or, across a
gap in the log where only the weak gap prior holds the poses, turn further than the probe
could turn the object; IPOPT's or Gauss-Newton's status says nothing of it. The checks are
the batch's own (:func:`tactile_nlp.estimate.plausibility.check_track`: not finite, shape,
travel, turn, c, gap, push), read from what the tracker keeps per knot: the knots' rows,
contacts and last pose estimates, per interval whether it has a motion term, the probe's
travel and the raw steps (the probe's displacement and normal: its push into the object).
The centroid's path and the turn are summed over every W-th knot (the tracking window):
a knot's pose is the window's estimate as it left, and its knot-to-knot jitter is no motion
(:func:`~tactile_nlp.estimate.plausibility.check_track`). Where the log has a force stream,
the batch's force check too (the centroid moves along the measured force), over the same
stride. They read no truth. Units: mm and rad.

The drift check (:func:`drift_check`): at the end of a replay, the batch solves the same log
with the problem's own physics (``tactile-nlp solve``: on a recorded log c staged and kept
only where its gate allows), and each knot's turn as tracked is compared with the batch's.
The tracker's start-up batch goes through that gate on the data so far, but the gate can
decide otherwise on the whole log, and the window re-estimates a free c; where the track's
c is off (a noisy probe pulls it), every tracking knot is the dead reckoning of the hard
motion model with that c, and the track drifts inside every check above. A track that
departs from a batch that passed its checks by more than ``online.drift_check_deg`` is not
trusted (exit 3); where the batch itself is no success, the drift is not checked and a
warning says so. Reads no truth.

:func:`track_result` makes the record of a finished track with all of these (what
``tactile-nlp track`` writes as result.json and the Python API's ``track`` returns).

Mode PS only: with the outline known (mode P) the window's contacts observe each pose, and
on real pushes the batch is no better a reference than the track (a truth-free import of an
ellip3 push: the batch passes its checks at 5.7 deg RMSE against the Vicon, the track is at
2.7 deg and, in a run of a version that checked mode P, 16 deg from the batch), so
``track`` makes no drift check there.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass
from types import SimpleNamespace
from typing import Any

import numpy as np

from tactile_nlp.base import record
from tactile_nlp.config.problem import Problem
from tactile_nlp.data.contact_log import ContactLog
from tactile_nlp.estimate import loose_outline
from tactile_nlp.estimate.data_checks import DataError
from tactile_nlp.estimate.outcome import PipelineError
from tactile_nlp.estimate.pipeline import estimate
from tactile_nlp.estimate.plausibility import Plausibility, check_track
from tactile_nlp.nlp.functions import prediction_function
from tactile_nlp.nlp.layout import STEP_FIELDS
from tactile_nlp.online.replay import Replay, final_metrics, track_record
from tactile_nlp.online.tracker import TRACKING, Tracker, TrackerError


def steps_push_mm(steps: list[np.ndarray]) -> float:
    """The probe's motion into the object over raw steps (each (m, 6): contact x, y,
    normal x, y, probe displacement x, y), mm: each step's displacement along its inward
    normal, pushes only (the batch's :func:`~tactile_nlp.estimate.plausibility.probe_push_mm`
    on the rows the steps came from)."""
    if not steps:
        return 0.0
    s = np.concatenate([np.asarray(st, dtype=float).reshape(-1, 6) for st in steps])
    push = np.maximum(0.0, -np.einsum("ij,ij->i", s[:, 4:6], s[:, 2:4]))
    return float(np.sum(push[np.isfinite(push)]))


def track_motion_gaps(tracker: Tracker) -> np.ndarray | None:
    """(M, 3) the pushing model's gap on each motion interval of the track (interval j from
    knot j to j + 1, those with a motion term): pose j + 1 as tracked minus the model's
    prediction from pose j as tracked through the interval's raw steps, with the track's
    final c and the believed mu_c (the batch's soft motion terms K and L unweighted,
    :func:`~tactile_nlp.estimate.plausibility.motion_gaps`). None where they are not made:
    hard motion (each window's constraints follow the model) or mode PS (its drift check
    compares the track with a batch that makes the soft-motion check)."""
    if getattr(tracker, "mode", "PS") != "P" or tracker.problem.estimation.motion != "soft":
        return None
    kn = tracker.knots
    poses = tracker.knot_poses()
    c = float(tracker.state(0.0).c)
    gaps = []
    for j, active in enumerate(kn.active):
        if not active:
            continue
        steps = np.asarray(kn.steps[j], dtype=float).ravel()
        q = np.asarray(prediction_function(steps.size // STEP_FIELDS)(
            poses[j], c, tracker.mu_c, 0.0, steps), dtype=float).ravel()
        gaps.append(poses[j + 1] - q)
    return np.asarray(gaps, dtype=float).reshape(-1, 3)


def soft_motion_warnings(pl: Plausibility | None) -> list[str]:
    """The soft-motion check's verdict on a track (:func:`track_motion_gaps`) taken out of
    ``pl``'s problems and said as a warning: not a reason to refuse the track. On 15 real
    pushes tracked in mode P without a profile it flagged 5 (results/track_soft_motion.md):
    two the push check refuses anyway, the hexagon push `solve` refuses on it (14.7 deg RMS
    against the Vicon), and two tracks 1.31 mm / 1.34 deg and 1.52 mm / 3.05 deg off the
    Vicon, which an exit 3 would have thrown away. Its figures stay in ``pl``."""
    if pl is None or "motion" not in pl.codes:
        return []
    said = [t for c, t in zip(pl.codes, pl.problems) if c == "motion"]
    pl.drop("motion")
    return [f"the track fails the soft-motion check `solve` refuses an estimate on: {t}; not "
            "a failure of the track (on real pushes it also flags tracks close to the "
            "reference), but its rotation is not confirmed by the pushing model: compare "
            "`tactile-nlp solve` of the same problem" for t in said]


def track_plausibility(tracker: Tracker, force: np.ndarray | None = None
                       ) -> Plausibility | None:
    """The plausibility of the tracker's estimate so far (None: fewer than 2 knots).
    ``force``: the log's probe force (rows, 2; N, world) where it has a force stream, for the
    force check (``estimation.force_check_deg``; None: not made)."""
    kn = tracker.knots
    n = len(kn)
    if n < 2:
        return None
    active = list(kn.active)
    data = SimpleNamespace(
        knots=np.asarray(kn.row, dtype=int), n_knots=n, contact=np.asarray(kn.contact),
        normal=np.asarray(kn.normal), travel=np.asarray(kn.travel, dtype=float),
        motion_intervals=tuple(j for j, a in enumerate(active) if a),
        cut_intervals=tuple(j for j, a in enumerate(active) if not a))
    state = tracker.state(0.0)
    return check_track(state.shape, tracker.knot_poses(), float(state.c), data,
                       float(np.sum(kn.travel)), steps_push_mm(kn.steps),
                       tracker.start_shape(), shape_known=tracker.outline is not None,
                       window_knots=tracker.W,
                       force=None if force is None else np.asarray(force)[data.knots],
                       force_limit_deg=None if force is None else
                       tracker.problem.estimation.force_check_deg,
                       motion_gap=track_motion_gaps(tracker))


@dataclass(frozen=True)
class Drift:
    """The track against the batch solve of the same log (:func:`drift_check`).

    Turns are compared relative to the first knot (the gauge), the batch's interpolated at
    the track's knot rows; deg and mm. ``batch_failure``: why the batch is no success
    (then nothing is compared: ``knots`` 0)."""

    limit_deg: float
    knots: int  # knots compared
    theta_max_deg: float | None  # the largest |turn as tracked - the batch's turn|
    theta_last_deg: float | None  # the same at the last knot compared
    worst_knot: int | None  # the knot of theta_max_deg
    xy_max_mm: float | None  # the largest |position as tracked - the batch's|
    track_c_mm: float  # the track's final c
    batch_c_mm: float | None  # the batch's c
    batch_failure: str | None
    batch_cpu_s: float

    @property
    def checked(self) -> bool:
        """The batch passed its checks and knots were compared."""
        return self.batch_failure is None and self.knots > 0

    @property
    def ok(self) -> bool:
        """Not flagged: unchecked (said by :meth:`unchecked_text`) or inside the limit."""
        return not self.checked or float(self.theta_max_deg) <= self.limit_deg

    def problem_text(self) -> str:
        """Why the track is not trusted (only where it is flagged)."""
        return (f"drifting track: its turn departs from the batch solve of the same log by "
                f"{self.theta_max_deg:.2f} deg at knot {self.worst_knot} "
                f"({self.theta_last_deg:.2f} deg at the last; limit online.drift_check_deg = "
                f"{self.limit_deg:g} deg; positions up to {self.xy_max_mm:.2f} mm apart); the "
                f"track's c {self.track_c_mm:.2f} mm, the batch's {self.batch_c_mm:.2f} mm "
                "(the batch's physics gate decides c on the whole log, the tracker's start-up "
                "on the data so far): the track's poses are not trusted, `tactile-nlp solve` "
                "gives the batch's")

    def unchecked_text(self) -> str:
        """Said where the drift could not be checked."""
        return (f"the track's drift is not checked: the batch solve of the same log is no "
                f"success ({self.batch_failure}); the track's poses are not confirmed by it")

    def to_dict(self) -> dict[str, Any]:
        """For result.json's online section."""
        return {**asdict(self), "checked": self.checked, "ok": self.ok}


def drift_check(problem: Problem, log: ContactLog, tracker: Tracker, limit_deg: float
                ) -> Drift:
    """The batch solve of ``log`` (the replayed log) with ``problem``'s own settings (the
    user's, not the tracker's: its physics staged and gated as ``solve`` does), and each
    tracked knot's turn and position against it (:func:`compare_with_batch`). Reads no
    truth."""
    t0 = time.process_time()
    track_c = float(tracker.state(0.0).c)
    try:
        batch = estimate(problem, log)
        failure = None if batch.solve.success else (batch.failure or "no success")
    except (PipelineError, DataError) as e:
        batch, failure = None, str(e)
    cpu = time.process_time() - t0
    if batch is None or failure is not None:
        return Drift(limit_deg, 0, None, None, None, None, track_c,
                     None if batch is None else float(batch.c), failure, cpu)
    return compare_with_batch(tracker.knot_rows(), tracker.knot_poses(), batch.knots,
                              batch.poses, limit_deg, track_c, float(batch.c), cpu)


def compare_with_batch(rows: np.ndarray, poses: np.ndarray, batch_rows: np.ndarray,
                       batch_poses: np.ndarray, limit_deg: float, track_c: float,
                       batch_c: float, cpu_s: float = 0.0) -> Drift:
    """The tracked knots (log ``rows``, ``poses`` (T, 3)) against the batch's (its knots'
    rows and poses, interpolated at the tracked rows it spans): the turn difference
    relative to the first knot compared (the batch and the track fix theta there alike),
    the position difference. mm, rad in; deg out."""
    rows = np.asarray(rows, dtype=float)
    b_rows, b_poses = np.asarray(batch_rows, dtype=float), np.asarray(batch_poses, dtype=float)
    poses = np.asarray(poses, dtype=float)
    inside = (rows >= b_rows[0]) & (rows <= b_rows[-1])
    if inside.sum() < 2:
        return Drift(limit_deg, 0, None, None, None, None, track_c, batch_c,
                     "the batch's knots do not span the track's", cpu_s)
    r = rows[inside]
    b = np.column_stack([np.interp(r, b_rows, b_poses[:, 0]),
                         np.interp(r, b_rows, b_poses[:, 1]),
                         np.interp(r, b_rows, np.unwrap(b_poses[:, 2]))])
    t = poses[inside]
    dtheta = np.unwrap(t[:, 2]) - b[:, 2]
    dtheta = np.degrees(np.abs(dtheta - dtheta[0]))
    k = int(np.argmax(dtheta))
    return Drift(limit_deg, int(inside.sum()), float(dtheta[k]), float(dtheta[-1]),
                 int(np.flatnonzero(inside)[k]),
                 float(np.max(np.hypot(t[:, 0] - b[:, 0], t[:, 1] - b[:, 1]))), track_c,
                 batch_c, None, cpu_s)


def knots_in(log: ContactLog, subsample: int) -> int:
    """Knots the batch (and the tracker) make of a log: rows in contact 0, s, 2s, ..."""
    rows = int(np.sum(log.in_contact)) if log.in_contact is not None else len(log)
    return len(range(0, rows, subsample))


def contacts_note(problem: Problem) -> str | None:
    """A note where the problem asks for contacts from the probe (the import's default with a
    profile): the tracker reads the log's contacts, fixed (tactile_nlp.online.tracker)."""
    if problem.estimation.contacts != "probe":
        return None
    return ("estimation.contacts is probe (the batch's setting): the tracker reads the "
            "log's contacts and normals as measured (fixed contacts)")


# a sample period outside this range (s) is most likely online.time_unit_s misread
PLAUSIBLE_PERIOD_S = (1e-4, 10.0)


def time_unit_warning(t: Any, unit_s: float) -> str | None:
    """A warning where the log's median t spacing times ``online.time_unit_s`` gives a
    sample period no sensor has (a log stamped in seconds read with the default 0.004 s:
    16 us a sample, a 62.5 kHz log); None where it is plausible or unknown."""
    dt = np.diff(np.asarray(t, dtype=float))
    dt = dt[np.isfinite(dt) & (dt > 0)]
    if not len(dt):
        return None
    step = float(np.median(dt))
    period = step * unit_s
    lo, hi = PLAUSIBLE_PERIOD_S
    if lo <= period <= hi:
        return None
    return (f"online.time_unit_s: the log's t advances {step:g} a sample, times time_unit_s "
            f"{unit_s:g} s = {period:.3g} s a sample (a {1 / period:.3g} Hz log?); "
            "time_unit_s is the length of one unit of t in seconds: 1 for t in seconds, the "
            "sample period for t in samples (the delays and --realtime read it)")


@dataclass
class ReplayPreamble:
    """What a replay says of its log before it starts (notes; warnings, kept with the
    result's), and the log's knots."""

    notes: list[str]
    warnings: list[str]
    n_knots: int


def replay_preamble(problem: Problem, log: ContactLog) -> ReplayPreamble:
    """The checks ``tactile-nlp track`` and :func:`tactile_nlp.track` make of a log before
    replaying it: a window longer than the log is refused (TrackerError: that is the batch
    solve); notes where the log's truth gives no metrics or the contacts are read as
    measured; warnings where ``online.time_unit_s`` gives an implausible sample period and
    where the data checks find something (:func:`replay_data_warnings`)."""
    from tactile_nlp.estimate.pipeline import no_truth_note

    est, online = problem.estimation, problem.online
    n_knots = knots_in(log, est.subsample)
    if online.window_knots > n_knots:
        raise TrackerError(
            f"{problem.source}: online.window_knots: a window of {online.window_knots} knots "
            f"is longer than the log ({n_knots} knots of {est.subsample} rows): that is the "
            "batch solve, `tactile-nlp solve`")
    notes = [n.removeprefix("note: ") for n in (no_truth_note(problem, log),
                                                contacts_note(problem)) if n]
    unit = time_unit_warning(log.t, online.time_unit_s)
    return ReplayPreamble(notes, [unit] * bool(unit) + replay_data_warnings(problem, log),
                          n_knots)


def replay_data_warnings(problem: Problem, log: ContactLog) -> list[str]:
    """The batch's data checks' warnings on a replayed log (``data: ...``, as ``solve`` says
    them), and the rows whose normal glitches, which the batch reads as without contact and
    the tracker keeps: a user sees what the tracker was fed. Their errors are the batch's to
    refuse; the tracker does not refuse on them."""
    from tactile_nlp.data.timeline import glitch_rows_text, normal_glitches
    from tactile_nlp.estimate.data_checks import check_problem_log

    out = [f"data: {f.message}" for f in check_problem_log(problem, log)
           if f.level == "warning"]
    if log.in_contact is not None:
        jump = problem.estimation.time_line.max_normal_jump_deg
        rows = normal_glitches(log, jump)
        if len(rows):
            out.append(f"data: {glitch_rows_text(rows)}, a one-row spike of more than "
                       f"{jump:g} deg: `solve` reads them as without contact, the tracker keeps "
                       "them as contacts")
    return out


def start_up_loose_outline(tracker: Tracker) -> list[str]:
    """The loose-outline warning of ``solve`` (:func:`tactile_nlp.estimate.loose_outline.
    apply`) on the tracker's start-up batch, the batch estimate of the outline the tracking
    window starts from and refines (mode PS; its posterior as ``solve``'s); [] where it is
    not loose, or there is none (mode P: the outline known; the start-up never ended)."""
    batch = tracker.reinit
    if batch is None:
        return []
    why = loose_outline.apply(batch, tracker.mode, about=(
        f"the tracker's start-up batch ({len(batch.knots)} knots), the outline the tracking "
        "window starts from"))
    return [] if why is None else [why]


def track_result(problem: Problem, tracker: Tracker, rep: Replay, truth: Any = None,
                 log: ContactLog | None = None, force: np.ndarray | None = None,
                 data_warnings: list[str] | None = None, notes: list[str] | None = None,
                 source: str = "replay", started: float | None = None,
                 say: Any = None) -> record.Result:
    """The result record of a finished replay or follow (``problem``: the user's, not the
    tracker's), with every check ``tactile-nlp track`` makes: the start-up ended and
    succeeded, every update succeeded, the track's plausibility (``force``: the log's force
    stream, for the force check), the soft-motion check (said), the drift check against the
    batch solve of ``log`` (mode PS, the start-up ended, ``online.drift_check_deg`` set;
    ``log`` None: not made, as with ``--follow``), the start-up batch's loose outline (said).
    An implausible, drifting or unfinished track is no success, its reasons the failure.
    ``truth``: the metrics only (never an input); ``data_warnings``: what the data checks
    said of the log; ``notes``: said before the replay; ``started``: when the run started
    (``time.perf_counter()``; None: this call), for the record's total time; ``say(line)``:
    the drift check's progress lines. Raises TrackerError where the log made fewer than 2
    knots."""
    t0 = time.perf_counter() if started is None else started
    say = say or (lambda line: None)
    if not rep.updates:
        raise TrackerError(f"{problem.source}: the log has fewer than 2 knots: nothing to track")
    warnings = []  # these, where they apply, are why the run is no success
    if tracker.phase != TRACKING:
        warnings.append(f"the start-up never ended: the log covers less than "
                        f"online.start_revolutions = {problem.online.start_revolutions} "
                        "revolutions; the estimates are provisional: the start-up window's, the "
                        "start circle's prior still in them (their band says how much)")
    if tracker.start_up_failure:
        warnings.append(f"the start-up batch ({len(tracker.reinit.knots)} knots) is no success: "
                        f"{tracker.start_up_failure}")
    failed = [u for u in rep.updates if not u.state.success]
    if failed:
        warnings.append(f"{len(failed)} updates failed (first at knot {failed[0].knot}: "
                        f"status {failed[0].state.status})")
    pl = track_plausibility(tracker, force)
    motion = soft_motion_warnings(pl)  # mode P, soft motion: said, not refused
    implausible = [] if pl is None or pl.ok else [
        "implausible track: " + "; ".join(pl.problems)]
    drift, unchecked = None, []
    limit = problem.online.drift_check_deg
    # mode PS only: with a known outline the contacts pin each pose (module docstring)
    if log is not None and limit is not None and tracker.phase == TRACKING \
            and tracker.mode == "PS":
        say(f"{problem.name}: drift check: the batch solve of the same log ...")
        drift = drift_check(problem, log, tracker, limit)
        if drift.checked:
            say(f"drift check: the track's turn within {drift.theta_max_deg:.2f} deg of the "
                f"batch's (limit {limit:g} deg), c {drift.track_c_mm:.2f} mm against "
                f"{drift.batch_c_mm:.2f} ({drift.batch_cpu_s:.1f} s CPU)")
        else:
            unchecked = [drift.unchecked_text()]
        if not drift.ok:
            implausible.append(drift.problem_text())
    metrics = {} if truth is None else final_metrics(tracker, truth.vertices,
                                                     truth.poses[tracker.knot_rows()])
    warnings = implausible + warnings  # said as a warning and kept as the failure
    reasons = list(warnings)
    loose = start_up_loose_outline(tracker)  # said, not a failure (as `solve` says it)
    # the reasons first, then what is not checked, then the data's
    warnings = [*warnings, *unchecked, *loose, *motion, *(data_warnings or [])]
    result = track_record(problem, tracker, rep, metrics, warnings,
                          time.perf_counter() - t0, source, plausibility=pl, drift=drift)
    if not result.success:
        result.failure = "; ".join(reasons) or "no success"
    # which start-up batch the tracking phase started from; the settings a physics profile
    # gave the problem (or that differ from its own), kept as solve keeps them
    notes = [*(notes or []), *([tracker.start_up_note] if tracker.start_up_note else [])]
    result.notes = list(problem.profile_notes) + notes + list(result.notes)
    result.warnings = list(problem.profile_warnings) + list(result.warnings)
    return result
