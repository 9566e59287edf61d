"""Replay a contact log through a :class:`~tactile_nlp.online.tracker.Tracker` as a stream.

Samples arrive at their recorded times (``realtime``: sample i at ``(t_i - t_0) *
online.time_unit_s`` seconds after the start, as a sensor would deliver them) or as fast as
the tracker takes them. A knot's *delay* is the wall time from the arrival of its last
sample to the publication of its estimate; it is the update's compute time unless the
tracker fell behind (then the samples that arrived meanwhile are taken together and the
pending knots solved in one update, :meth:`Tracker.solve`). Every update is recorded
once (:class:`UpdateRow`: how many knots it solved, the oldest one's delay);
:func:`online_summary` gives the record's ``online`` figures, and
:func:`final_metrics` G with each knot's pose as last estimated and the final shape.
As ``--follow`` does (:mod:`tactile_nlp.online.follow`), the objects alive when the replay
starts (the imports, the tracker's built functions) are frozen out of the garbage
collector's full collections (``gc.freeze``) while it runs.
"""

from __future__ import annotations

import gc
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from tactile_nlp.base import record
from tactile_nlp.base.fileio import jsonable
from tactile_nlp.config.problem import Problem
from tactile_nlp.data.contact_log import ContactLog
from tactile_nlp.estimate.metrics import evaluate
from tactile_nlp.estimate.plausibility import Plausibility
from tactile_nlp.online.tracker import TRACKING, Sample, Tracker, TrackState


@dataclass
class UpdateRow:
    """One published update."""

    t: float  # log time of the sample that completed the newest knot
    knot: int
    latency_ms: float  # compute time of the update
    # arrival of the knot's last sample -> publication (see the docstring); of the oldest
    # knot where the update solved several
    delay_ms: float
    state: TrackState
    wall_s: float = 0.0  # time.time() at publication (following a live source; 0: replay)
    # the knots this update solved: more than one where the tracker fell behind and took the
    # pending knots together (one row an update: a row per knot repeated the same estimate)
    knots_solved: int = 1


@dataclass
class Replay:
    """The updates of a replay and its timing."""

    updates: list[UpdateRow] = field(default_factory=list)
    compute_s: float = 0.0  # wall time inside the tracker (samples taken + solves)
    wall_s: float = 0.0  # wall time of the replay
    duration_s: float = 0.0  # the recording's duration
    realtime: bool = False

    @property
    def final(self) -> TrackState:
        return self.updates[-1].state


def samples_of(log: ContactLog) -> list[Sample]:
    """The log's rows as samples (rows without contact keep in_contact False)."""
    flags = np.ones(len(log), bool) if log.in_contact is None else log.in_contact
    return [Sample(float(log.t[i]), log.probe[i], log.contact[i], log.normal[i], bool(flags[i]))
            for i in range(len(log))]


def replay(tracker: Tracker, log: ContactLog, realtime: bool = False,
           observe: Callable[[Replay, int], None] | None = None) -> Replay:
    """Feed the log to the tracker as a stream; ``observe(replay, samples_taken)`` is called
    after each update, outside the timed part (progress lines, G over time)."""
    gc.collect()  # what is alive now out of the full collections' reach (module docstring)
    gc.freeze()
    try:
        return _replay(tracker, log, realtime, observe)
    finally:
        gc.unfreeze()


def _replay(tracker: Tracker, log: ContactLog, realtime: bool,
            observe: Callable[[Replay, int], None] | None) -> Replay:
    unit = tracker.problem.online.time_unit_s
    samples = samples_of(log)
    out = Replay(duration_s=float(log.t[-1] - log.t[0]) * unit, realtime=realtime)
    start = time.perf_counter()
    arrival = (np.asarray(log.t) - log.t[0]) * unit
    i, n = 0, len(samples)
    while i < n:
        if realtime:
            wait = start + arrival[i] - time.perf_counter()
            if wait > 0:
                time.sleep(wait)
        t0 = time.perf_counter()
        pending: list[float] = []  # arrival (wall) of the samples that completed knots
        while i < n:
            if tracker.add(samples[i]):
                pending.append(start + arrival[i] if realtime else t0)
            i += 1
            if not realtime or i >= n or start + arrival[i] > t0:  # what had come by t0
                break
        published = False
        if pending:
            state = tracker.solve(t0, samples[i - 1].t)
            now = time.perf_counter()
            published = state.solved
            if published:  # one row an update, its delay the oldest pending knot's
                out.updates.append(UpdateRow(state.t, state.knot, state.latency_ms,
                                             1e3 * (now - min(pending)), state,
                                             knots_solved=len(pending)))
                tracker.refresh_band()  # after publication: never in a knot's delay
        out.compute_s += time.perf_counter() - t0
        if published and observe is not None:
            observe(out, i)
    out.wall_s = time.perf_counter() - start
    return out


def final_metrics(tracker: Tracker, truth_vertices: np.ndarray,
                  true_poses: np.ndarray) -> dict[str, float]:
    """The metrics of the final shape with each knot's pose as last estimated (a knot that
    left the window keeps the estimate it left with). ``true_poses``: at the knots."""
    return evaluate(tracker.state(0.0).shape, tracker.knot_poses(), truth_vertices, true_poses)


def online_summary(rep: Replay, tracker: Tracker, source: str = "replay",
                   drift: dict[str, Any] | None = None) -> record.Online:
    """The record's ``online`` figures: updates, rate, delays (p50, p99, max), window, the
    stream's faults; ``drift``: the drift check's figures
    (:meth:`tactile_nlp.online.track_check.Drift.to_dict`; None: not made)."""
    delay = np.array([u.delay_ms for u in rep.updates]) if rep.updates else np.zeros(1)
    busy = sum(u.latency_ms for u in rep.updates) / 1e3
    knots = tracker.knots if tracker.reinit is None else tracker.reinit.knots
    start_up = 0 if tracker.mode == "P" else len(knots)
    return record.Online(
        updates=len(rep.updates), rate_hz=len(rep.updates) / busy if busy > 0 else None,
        latency_ms=record.Latency(float(np.percentile(delay, 50)),
                                  float(np.percentile(delay, 99)), float(delay.max())),
        window_knots=tracker.W, solver=tracker.solver_name, max_iter=tracker.max_iter,
        realtime=rep.realtime, compute_s=rep.compute_s, duration_s=rep.duration_s,
        start_up_knots=start_up, faults=record.StreamFaults(**asdict(tracker.faults)),
        source=source, drift=drift)


def _other_start_up(tracker: Tracker) -> list[record.Stage]:
    """The start-up batch the tracking phase did not start from, as a stage (none: c was
    not staged, one batch ran; :meth:`Tracker._gate`)."""
    other = tracker.start_up_other
    if other is None:
        return []
    # the tracking started from the gated batch: the other is the c-free one; else the gated
    how = "c free from the start" if tracker.start_up_gated else "the physics staged and gated"
    return [other.stage_record(f"start-up batch ({how}): {len(other.knots)} knots, not used")]


def track_record(problem: Problem, tracker: Tracker, rep: Replay, metrics: dict[str, float],
                 warnings: list[str], total_s: float, source: str = "replay",
                 plausibility: Plausibility | None = None, drift: Any = None
                 ) -> record.Result:
    """The result.json of a replay: the usual record (final shape, each knot's last pose,
    the start-up batch as a stage), its ``online`` figures and the track's plausibility
    and drift (:mod:`tactile_nlp.online.track_check`; an implausible or drifting track is
    no success; ``drift``: a :class:`~tactile_nlp.online.track_check.Drift` or None)."""
    last = rep.final
    est = problem.estimation
    re = tracker.reinit
    start = "first pose (mode P)" if tracker.mode == "P" else "circle (start-up)"
    guess = record.Guess(method=start) if re is None else record.Guess(
        method=re.guess.method, n_corners=re.guess.n_corners,
        period_knots=jsonable(re.guess.period),
        dtheta_per_rev_rad=jsonable(re.guess.dtheta_per_rev),
        n_knots=len(re.knots))
    solve_s = sum(u.latency_ms for u in rep.updates) / 1e3
    return record.Result(
        problem=problem.name, source=problem.source, mode=est.mode,
        motion=tracker.structure.motion, motion_requested=est.motion,
        prediction=est.prediction, hessian=est.hessian,
        success=all(u.state.success for u in rep.updates) and tracker.phase == TRACKING
        and (plausibility is None or plausibility.ok) and (drift is None or drift.ok),
        status=last.status, iterations=int(sum(u.state.iterations for u in rep.updates)),
        iterations_last_stage=last.iterations, G_mm=metrics.get("G_mm"), G_initial_mm=None,
        metrics={k: jsonable(v) for k, v in metrics.items()}, cost=jsonable(tracker.cost),
        constraint_violation=jsonable(tracker.constraint_violation),
        n_timesteps=len(tracker.knots), n_control_points=len(last.shape), c_mm=jsonable(last.c),
        probe_radius_mm=est.probe_radius, guess=guess,
        time=record.Timing(build_s=tracker.build_s, symbolic_s=tracker.build_s, nlpsol_s=0.0,
                           guess_s=0.0 if re is None else re.guess_s, solve_s=solve_s,
                           total_s=total_s),
        stages=[] if re is None else [re.stage_record(f"start-up batch: {len(re.knots)} knots")]
        + _other_start_up(tracker),
        shape=last.shape.tolist(), poses=tracker.knot_poses().tolist(),
        knots=tracker.knot_rows().tolist(), warnings=list(warnings),
        settings=problem.to_dict(), online=online_summary(
            rep, tracker, source, None if drift is None else jsonable(drift.to_dict())),
        plausibility=None if plausibility is None else {
            k: jsonable(v) for k, v in plausibility.to_dict().items()})
