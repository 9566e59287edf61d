"""Checks of a contact log against the model, before anything is solved.

The estimator assumes a round probe of the configured radius touching a rigid object that the
pushes move: the contact sits one probe radius from the probe centre, the normal points from
the object into the probe, the contacts vary, and the probe pushes into the object somewhere.
Data that contradict this used to be solved without a word (normals flipped: G 17 mm with
exit 0; contacts 50 mm from a 5 mm probe: G 34 mm; all rows identical: "G = 0.0, cost 0.0",
which looks perfect; a probe sliding along one face of an object that never moves:
"Solve_Succeeded" with a shape thousands of mm wide). Each rule here is either an error (the
data cannot be what the file says, or cannot determine what is asked: exit 2 before the
solve) or a warning kept with the result, and names the rows. :func:`check_problem_log` adds
the checks that depend on the settings: enough knots (and not too many) at the subsample,
and, where the shape is estimated, normals that turn enough to outline a shape.

Rows are the log's data rows counted from 0 (its samples, as docs/data.md numbers them and
``result.json`` lists them), as :class:`~tactile_nlp.data.contact_log.ContactLogError` counts them;
a check run on the rows in contact maps its indices back to the log's rows.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Literal

import numpy as np

from tactile_nlp.data.contact_log import ContactLog
from tactile_nlp.data.timeline import nominal_period

if TYPE_CHECKING:
    from tactile_nlp.config.problem import Problem

MAX_ROWS_SHOWN = 5  # rows named in a message
FLIPPED_FRACTION = 0.5  # normals facing away from the probe at more rows than this: an error
# a logged force against the normal (into the object) at more of the contact rows with a force
# than this: an error. The force columns are the object's force on the probe (pointing from the
# object into the probe); one logged as the force on the object has every solve refused by the
# force check (a simulated square solved to 0.04 mm read 169 deg off its force, exit 3). Noise
# on a force near zero points either way (about half the rows); the 57 live-force MIT pushes
# have no contact row against the normal
FORCE_FLIPPED_FRACTION = 0.8
MIN_FORCE_ROWS = 10  # ... over at least this many rows
MIN_SPREAD_MM = 0.1  # contacts (or the probe) within this of each other everywhere: no data
MIN_PUSH_MM = 0.05  # total probe travel into the object below this: nothing is pushed
# the probe positions' sample-to-sample noise, as a fraction of the median probe step, past
# which it is said: the motion model takes the probe's displacement as exact, and its
# response to the push is one-sided, so the noise drives a drift. A simulated ellipse (about
# 1.5 revolutions of 0.18 mm steps, mode P, the outline known: `tactile-nlp solve
# problems/ellipse.yaml --set data.simulate.steps=3000 --set estimation.mode=P --set
# data.simulate.noise.probe_mm=0.05`): poses 4.6 mm and 5.7 deg off (RMSE), G 3.6 mm, with
# 0.05 mm of probe noise (the check reads 0.27 of a step); 0.01 mm, 0.01 deg without
# (probe_mm=0). The 56 MIT pushes with contacts: 0.0038 (median) to 0.044 over their
# contact rows
PROBE_JITTER_FRACTION = 0.1
MIN_NORMAL_TURN_DEG = 30.0  # normals spanning fewer directions than this: one face only
PARTIAL_TURN_DEG = 300.0  # normals spanning fewer: part of the outline is never touched


class DataError(ValueError):
    """The log contradicts the model so plainly that solving it would be meaningless."""


@dataclass(frozen=True)
class Finding:
    """One contradiction between the log and the model."""

    level: Literal["error", "warning"]
    message: str  # what is wrong, with numbers and the first rows
    of_log: bool = False  # the log's own contradiction (else the settings')


def _rows(idx: np.ndarray, rows: np.ndarray | None = None) -> str:
    """"rows 3, 8": the log rows (0-based) of ``idx``, indices into a log whose rows are the
    log rows ``rows`` (None: the log itself)."""
    if rows is not None:
        idx = np.asarray(rows)[idx]
    shown = ", ".join(str(int(i)) for i in idx[:MAX_ROWS_SHOWN])
    more = f" and {len(idx) - MAX_ROWS_SHOWN} more" if len(idx) > MAX_ROWS_SHOWN else ""
    return f"row{'s' if len(idx) > 1 else ''} {shown}{more}"


def _spread(points: np.ndarray) -> float:
    """Diagonal of the bounding box, mm."""
    return float(np.hypot(*(points.max(axis=0) - points.min(axis=0))))


def _in_metres_hint(log: ContactLog, probe_radius: float) -> str:
    """The hint for a log whose positions are in metres: they move (a push logged in metres
    spans a thousandth of its millimetres, under MIN_SPREAD_MM for a push shorter than 100
    mm) and the contacts sit much less than the probe radius from the probe centre; empty
    otherwise (rows that are truly identical get no hint)."""
    moves = max(_spread(log.contact), _spread(log.probe)) > 0
    gap = float(np.median(np.hypot(*(log.probe - log.contact).T)))
    if not moves or not gap < probe_radius / 100:
        return ""
    return (f" (the contacts sit {gap:.3g} mm from the probe centre, the probe radius is "
            f"{probe_radius:g} mm: are the positions in metres? The log's positions "
            "(probe_x, probe_y, contact_x, contact_y) must be in millimetres)")


def radius_doubt_mm(probe_radius: float) -> float:
    """How far (mm) the contacts' median distance from the probe centre may sit off the
    probe radius before it is worth a word: a calibration offset is smaller."""
    return max(0.5, 0.1 * probe_radius)


def radius_offset_mm(log: ContactLog, probe_radius: float) -> float | None:
    """Median over the rows in contact of (probe centre - contact) along the normal, minus
    ``probe_radius`` (mm): about 0 where the contacts and the radius agree; None without
    contacts."""
    if log.in_contact is not None and not log.in_contact.all():
        log = log.in_contact_rows()
    if len(log) == 0:
        return None
    facing = np.einsum("ij,ij->i", log.normal, log.probe - log.contact)
    return float(np.median(facing) - probe_radius)


def metres_hint(radius: float, measured: float) -> str | None:
    """"is probe.radius in metres?" where the contacts sit about 1000 times the radius from
    the probe centre (within 20 %); None otherwise."""
    if radius > 0 and measured > 0 and abs(measured / (1000.0 * radius) - 1.0) < 0.2:
        return (f"is probe.radius in metres? It is read in mm, and the contacts sit "
                f"{measured:.3g} mm from the probe centre: probe.radius: {1000 * radius:g}")
    return None


DEGREES_ERROR_RAD = 4.0 * np.pi  # a first-pose theta past this is an error, past a turn a warning


def turns_hint(problem: Problem) -> Finding | None:
    """Where ``estimation.initial_guess.pose``'s theta is more than a turn: most likely degrees
    (theta is in radians). An error past two turns (a solve from 90 rad ran to exit 3 without
    naming the slip); a warning between one and two (an imported first pose is the Vicon's
    unwrapped yaw plus the frame's offset, which can pass one turn)."""
    pose = problem.estimation.initial_guess.pose
    if pose is None or abs(pose[2]) <= 2.0 * np.pi:
        return None
    level = "error" if abs(pose[2]) > DEGREES_ERROR_RAD else "warning"
    return Finding(level, f"estimation.initial_guess.pose: theta = {pose[2]:g} rad is "
                   f"more than {'two turns' if level == 'error' else 'a turn'}: is it in "
                   f"degrees? theta is in radians ({pose[2]:g} deg = "
                   f"{np.deg2rad(pose[2]):.4g} rad)")


def probe_jitter(probe: np.ndarray, t: np.ndarray | None = None,
                 period: float | None = None) -> tuple[float, float] | None:
    """(noise, step), mm: the probe positions' white-noise sd from their second differences
    (robust: the median absolute deviation; a smooth path's second differences are about 0,
    white noise's have sd sqrt(6) times its own), and the median step; None for fewer
    than 10 such differences or a probe that does not move. ``t``: the rows' times; only
    consecutive rows (at most 1.5 ``period`` apart; None: the median spacing of ``t``) are
    differenced, so rows left out between them (the rows in contact of a log whose contact
    flickers) are no noise."""
    p = np.asarray(probe, dtype=float)
    if len(p) < 3:
        return None
    near = np.ones(len(p) - 1, dtype=bool)
    if t is not None and len(t) == len(p):
        dt = np.diff(np.asarray(t, dtype=float))
        near = dt <= 1.5 * (float(np.median(dt)) if period is None else period)
    steps = np.hypot(*np.diff(p, axis=0).T)[near]
    triple = near[1:] & near[:-1]
    if int(np.sum(triple)) < 8 or not len(steps):
        return None
    step = float(np.median(steps))
    if step <= 0:
        return None
    d2 = (p[2:] - 2 * p[1:-1] + p[:-2])[triple]
    mad = 1.4826 * np.median(np.abs(d2 - np.median(d2, axis=0)), axis=0)
    return float(np.sqrt(np.mean(mad**2)) / np.sqrt(6.0)), step


def flipped_force(log: ContactLog, rows: np.ndarray | None = None) -> str | None:
    """Why the log's force columns have the wrong sign: the force points against the normal
    (into the object) at more than FORCE_FLIPPED_FRACTION of the rows with a finite,
    non-zero force and a normal (at least MIN_FORCE_ROWS); None otherwise or without a
    force stream. ``rows``: the log row of each of ``log``'s rows (None: its own)."""
    if log.force is None:
        return None
    f = np.asarray(log.force, dtype=float)
    along = np.einsum("ij,ij->i", f, np.asarray(log.normal, dtype=float))
    ok = np.isfinite(along) & (np.hypot(f[:, 0], f[:, 1]) > 0)
    against = np.flatnonzero(ok & (along < 0))
    if ok.sum() < MIN_FORCE_ROWS or len(against) <= FORCE_FLIPPED_FRACTION * ok.sum():
        return None
    return (f"the force (force_x, force_y) points into the object, against the normal, at "
            f"{len(against)} of {int(ok.sum())} rows with a force ({_rows(against, rows)}): "
            "it must be the object's force on the probe, pointing from the object into the probe "
            "(the force on the object is its negative: flip its sign?)")


def check_log(log: ContactLog, probe_radius: float, period: float | None = None,
              rows: np.ndarray | None = None) -> list[Finding]:
    """Every contradiction between ``log`` and the model of a probe of ``probe_radius`` mm;
    ``period``: the sample period of the log its rows were taken from (None: their own);
    ``rows``: the row of that log each of ``log``'s rows is, for the messages (None: its own)."""
    found: list[Finding] = []
    n = len(log)
    rel = log.probe - log.contact  # contact -> probe centre

    metres = _in_metres_hint(log, probe_radius)
    if _spread(log.contact) < MIN_SPREAD_MM:
        found.append(Finding("error", f"the contacts do not vary: all {n} rows lie within "
                             f"{MIN_SPREAD_MM} mm of ({log.contact[0, 0]:.6g}, "
                             f"{log.contact[0, 1]:.6g}) mm, so they say nothing of a shape"
                             + metres))
    if _spread(log.probe) < MIN_SPREAD_MM:
        found.append(Finding("error", f"the probe does not move: all {n} rows lie within "
                             f"{MIN_SPREAD_MM} mm of ({log.probe[0, 0]:.6g}, "
                             f"{log.probe[0, 1]:.6g}) mm, so nothing is pushed" + metres))

    facing = np.einsum("ij,ij->i", log.normal, rel)
    span = _spread(log.contact)
    if MIN_SPREAD_MM <= span < probe_radius and abs(float(np.median(facing))) < probe_radius / 10:
        found.append(Finding("error", f"the contacts span {span:.3g} mm and sit "
                             f"{float(np.median(facing)):.3g} mm from the probe centre, while "
                             f"the probe radius is {probe_radius:g} mm: are the positions in "
                             "metres? The log's positions (probe_x, probe_y, contact_x, "
                             "contact_y) must be in millimetres"))
    away = np.flatnonzero(facing < 0)
    if len(away) > FLIPPED_FRACTION * n:
        found.append(Finding("error", f"the normals point from the probe into the object at "
                             f"{len(away)} of {n} rows ({_rows(away, rows)}); normal_x, normal_y "
                             "must point from the object into the probe (flip their sign?)"))
    elif len(away):
        found.append(Finding("warning", f"the normal points away from the probe at "
                             f"{len(away)} of {n} rows ({_rows(away, rows)}): noisy contacts, or "
                             "normals of the wrong sign there"))
    flipped = flipped_force(log, rows)
    if flipped is not None:
        found.append(Finding("error", flipped))

    # the probe centre's distance from the contact along the normal: one radius (contact
    # noise is symmetric along it, unlike the Euclidean distance, which noise biases up)
    dist = facing
    offset = float(np.median(dist) - probe_radius)
    far = max(2.0 * probe_radius, 10.0)  # beyond any calibration offset: another model
    inside = abs(offset) > 10.0 and np.median(dist) < probe_radius / 3  # a radius far too big
    if abs(offset) > far or inside:
        found.append(Finding("error", f"the contacts sit {np.median(dist):.3g} mm from the "
                             f"probe centre along the normal (median over {n} rows), but the "
                             f"probe radius is {probe_radius:g} mm: "
                             + (f"{hint}; " if (hint := metres_hint(
                                 probe_radius, float(np.median(dist)))) else "")
                             + "check probe.radius (and "
                             "estimation.probe_radius) and the contact columns (contact_x, "
                             "contact_y must be the contact point, probe_x, probe_y the "
                             "probe centre)"))
    else:
        metres = metres_hint(probe_radius, probe_radius + offset)
        if metres:  # a unit slip, not an offset: the solve would fit a 1000-fold radius
            found.append(Finding("error", f"the contacts sit {offset:+.2f} mm (median) off "
                                 f"the probe radius {probe_radius:g} mm: {metres}"))
        elif abs(offset) > radius_doubt_mm(probe_radius):
            found.append(Finding("warning", f"the contacts sit {offset:+.2f} mm (median) off "
                                 f"the probe radius {probe_radius:g} mm: a calibration offset "
                                 "or a wrong probe.radius (estimation.probe_radius_search can "
                                 "estimate it)"))
        stray = np.flatnonzero(np.abs(dist - probe_radius) > far)
        if len(stray):
            found.append(Finding("warning", f"{len(stray)} rows have a contact more than "
                                 f"{far:g} mm off the probe radius ({_rows(stray, rows)}): "
                                 "outliers? (estimation.robust: huber)"))

    found += _lateral_findings(rel, log.normal, n, far, rows)
    jitter = probe_jitter(log.probe, log.t, period)
    if jitter is not None and jitter[0] > PROBE_JITTER_FRACTION * jitter[1]:
        found.append(Finding("warning", f"the probe positions are noisy: about "
                             f"{jitter[0]:.2g} mm from sample to sample against a median step "
                             f"of {jitter[1]:.2g} mm ({jitter[0] / jitter[1]:.2f} of a step): "
                             "the motion model takes the probe's displacement as exact, so the "
                             "noise drives the object (on a simulated log 0.27 of a step made "
                             "the poses 4.6 mm and 5.7 deg off with the outline known, against "
                             "0.01 mm without it); filter probe_x, probe_y before solving, or log "
                             "them at a lower rate"))
    step = np.diff(log.probe, axis=0)
    push = np.maximum(0.0, -np.einsum("ij,ij->i", step, log.normal[:-1]))
    if n > 1 and push.sum() < MIN_PUSH_MM and _spread(log.probe) >= MIN_SPREAD_MM:
        found.append(Finding("warning", f"the probe never pushes into the object (it moves "
                             f"{float(push.sum()):.3g} mm along the inward normals in all): the "
                             "motion model predicts no motion, so only the contacts fix the "
                             "poses"))
    if log.true_pose is not None and n > 1 and push.sum() >= MIN_PUSH_MM:
        moved = np.abs(log.true_pose - log.true_pose[0]).max(axis=0)
        if moved[0] < 1e-9 and moved[1] < 1e-9 and moved[2] < 1e-12:
            found.append(Finding("warning", "the true pose never changes although the probe "
                                 f"pushes {float(push.sum()):.3g} mm into the object: the data "
                                 "contradict the motion model (a fixed object?)"))
    return found


def _lateral_findings(rel: np.ndarray, normal: np.ndarray, n: int, far: float,
                      rows: np.ndarray | None = None) -> list[Finding]:
    """Contacts off the probe sideways (across the normal): a round probe touches where its
    normal meets its rim, so the contact -> probe-centre vector is along the normal. The
    along-normal test above cannot see a contact moved sideways (one 50 mm sideways of a
    5 mm probe was solved to G 80 mm, exit 0)."""
    side = np.abs(rel[:, 0] * normal[:, 1] - rel[:, 1] * normal[:, 0])
    median = float(np.median(side))
    if median > far:
        return [Finding("error", f"the contacts sit {median:.3g} mm sideways of the probe "
                        f"centre (across the normal, median over {n} rows), but a round probe "
                        "touches on its normal: check the contact and probe columns (contact_x,"
                        " contact_y must be the contact point, probe_x, probe_y the probe "
                        "centre) and the normals")]
    stray = np.flatnonzero(side > far)
    if len(stray):
        return [Finding("warning", f"{len(stray)} rows have a contact more than {far:g} mm "
                        f"sideways of the probe centre ({_rows(stray, rows)}): outliers? "
                        "(estimation.robust: huber)")]
    return []


def enforce(findings: list[Finding], source: str, log: str | Path | None = None) -> list[str]:
    """Raise :class:`DataError` if any finding is an error, naming the file that is wrong:
    ``log`` (the log file, as the problem ``source``'s data.log) for the log's own
    contradictions, ``source`` for the rest (a log in metres was named by its problem file
    only); else return the warnings' messages."""
    errors = [f for f in findings if f.level == "error"]
    if errors:
        own = [f.message for f in errors if f.of_log and log is not None]
        rest = [f.message for f in errors if not (f.of_log and log is not None)]
        parts = ([f"{log} (data.log of {source}): " + "; ".join(own)] if own else []) + (
            [f"{source}: " + "; ".join(rest)] if rest else [])
        raise DataError("; ".join(parts))
    return [f.message for f in findings if f.level == "warning"]


def normal_coverage_deg(normals: np.ndarray) -> float:
    """The range of directions the normals cover, degrees (360 less the largest gap between
    neighbouring directions; 0 when they all point the same way)."""
    ang = np.sort(np.degrees(np.arctan2(normals[:, 1], normals[:, 0])))
    if len(ang) < 2:
        return 0.0
    gaps = np.diff(np.r_[ang, ang[0] + 360.0])
    return float(360.0 - gaps.max())


PERIOD_WHY = " (the paper's initial guess finds the period from them)"


def knot_count_problem(n_rows: int, subsample: int, paper_guess: bool,
                       why: str = PERIOD_WHY) -> str | None:
    """Why ``n_rows`` rows at knot stride ``subsample`` are too few or too many knots for the
    estimator (None: they are not). The paper's initial guess needs MIN_KNOTS knots to find
    the period (``why`` says what needs them); any solve needs 2; more than MAX_KNOTS would
    take hours and gigabytes."""
    from tactile_nlp.config.limits import MAX_KNOTS, MIN_KNOTS

    knots = len(range(0, n_rows, subsample))
    need = MIN_KNOTS if paper_guess else 2
    why = why if paper_guess else ""
    if knots < need:
        if n_rows < need:
            return (f"{n_rows} row{'s' * (n_rows != 1)} in contact give {knots} "
                    f"knot{'s' * (knots != 1)}, but the estimator needs at least {need} "
                    f"knots{why}: the log is too short")
        most = math.ceil(n_rows / (need - 1)) - 1
        return (f"{n_rows} rows at estimation.subsample = {subsample} give {knots} "
                f"knot{'s' * (knots != 1)}, but the estimator needs at least {need}{why}: use "
                f"estimation.subsample <= {most}")
    if knots > MAX_KNOTS:
        return (f"{n_rows} rows at estimation.subsample = {subsample} give {knots} knots; at "
                f"most {MAX_KNOTS} are supported (T = 10,000 takes about 2.4 s and 330 MB, "
                f"time and memory grow with T): use estimation.subsample >= "
                f"{math.ceil(n_rows / MAX_KNOTS)}")
    return None


PARTIAL_WHY = (" (a log that turns less than a revolution is solved from two starts, the "
               "second from the paper's guess, which needs them; from one start nothing "
               "confirms the estimate, and the solve ends in exit 3)")


def partial_knots_problem(problem: Problem, log: ContactLog) -> str | None:
    """Why a log whose normals turn less than a revolution has too few knots for the
    estimator to judge it (None: enough, or the rule does not apply): mode PS from the
    paper's guess solves it from the partial-log guess and from the paper's guess, which
    needs MIN_KNOTS knots; with one start the estimate is no success (the stages' rule), so
    the solve command refuses such a log before solving it. Rows without contact do not
    count (the knots are taken from the rows in contact)."""
    from tactile_nlp.estimate.partial_logs import is_partial

    est = problem.estimation
    guess = est.initial_guess
    if est.mode != "PS" or guess.kind != "paper" or not guess.partial_logs:
        return None
    if log.in_contact is not None and not log.in_contact.all():
        log = log.in_contact_rows()
    if len(log) < 2 or not is_partial(log.normal[:: est.subsample]):
        return None  # too few rows: the knot count check says it
    return knot_count_problem(len(log), est.subsample, True, PARTIAL_WHY)


# mode P without the outline it holds fixed (said by these checks, and by the pipeline for a
# caller that skips them)
MODE_P_NEEDS_OUTLINE = ("estimation.mode: P holds the object's outline fixed: give it as "
                        "object.polygon (or object.ellipse)")


def check_problem_log(problem: Problem, log: ContactLog) -> list[Finding]:
    """:func:`check_log` with the probe radius the estimator believes, then the checks that
    depend on the settings: the knot count, and (modes PS and S, where the shape is
    estimated) the range of directions the normals cover."""
    period = nominal_period(log.t) if len(log) > 1 else None  # of every row
    rows = None
    if log.in_contact is not None and not log.in_contact.all():
        rows = np.flatnonzero(log.in_contact)  # messages name the log's rows, not these
        log = log.in_contact_rows()  # the checks read contacts: rows without them say nothing
    found = [replace(f, of_log=True)
             for f in check_log(log, problem.estimator_probe_radius(), period, rows)]
    turns = turns_hint(problem)
    if turns is not None:
        found.append(turns)
    est = problem.estimation
    if est.mode == "P" and not problem.object_given and problem.data.simulate is None:
        found.append(Finding("error", MODE_P_NEEDS_OUTLINE))
    from tactile_nlp.estimate.partial_logs import needs_period

    knots = log.normal[:: est.subsample]
    period = len(log) > 1 and needs_period(est.mode, est.initial_guess, knots)
    why = knot_count_problem(len(log), est.subsample, period)
    if why is not None:
        found.append(Finding("error", why))
    if est.mode != "P" and len(log) > 1:
        normals = log.normal
        frame = "world"
        if est.mode == "S" and log.true_pose is not None:  # poses known: the object's frame
            c, s = np.cos(log.true_pose[:, 2]), np.sin(log.true_pose[:, 2])
            normals = np.column_stack([c * normals[:, 0] + s * normals[:, 1],
                                       -s * normals[:, 0] + c * normals[:, 1]])
            frame = "object"
        turn = normal_coverage_deg(normals)
        if turn < MIN_NORMAL_TURN_DEG:
            mean = normals.mean(axis=0)
            found.append(Finding("error", f"the normals cover only {turn:.1f} deg of directions "
                                 f"(in the {frame} frame, all {len(log)} rows near "
                                 f"({mean[0]:.3g}, {mean[1]:.3g})): the probe touched one "
                                 "face only, which cannot determine a closed outline (mode "
                                 f"{est.mode} estimates the shape; mode P, a known shape, can "
                                 "use such a log)"))
        elif turn < PARTIAL_TURN_DEG:
            found.append(Finding("warning", f"the normals cover only {turn:.0f} deg of "
                                 f"directions ({frame} frame): the outline is estimated only "
                                 "where the probe touched it; elsewhere the control points "
                                 "follow the shape regularisation (S)"))
    return found


def check_simulated_knots(problem: Problem) -> None:
    """Before a simulated problem is simulated for a solve: raise ``ProblemError`` naming
    ``data.simulate.steps`` or ``estimation.subsample`` when its log would give the
    estimator too few knots or too many (the same rule as :func:`check_problem_log`)."""
    from tactile_nlp.config.data_settings import simulated_rows
    from tactile_nlp.config.limits import MAX_KNOTS
    from tactile_nlp.config.schema import KeyPath

    sim, est = problem.data.simulate, problem.estimation
    if sim is None:
        return
    paper = est.initial_guess.kind == "paper"
    rows = simulated_rows(sim)
    why = knot_count_problem(rows, est.subsample, paper)
    if why is not None:
        short = knot_count_problem(rows, 1, paper) is not None and rows < MAX_KNOTS
        key = "data.simulate.steps" if short else "estimation.subsample"
        raise (KeyPath(problem.source) / key).problem(f"the simulated log: {why}")
