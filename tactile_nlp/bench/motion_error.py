"""The pushing model's error on a log with reference poses, split by the phase of the push.

A diagnosis for benchmarks/real_model_error.py: where along a real push does the
quasi-static model (:func:`tactile_nlp.model.mechanics.push_twist`, the estimator's motion
model) go wrong? Each raw interval of the log (row k to k+1) is predicted from the
reference pose at row k with the raw steps the estimator integrates
(:func:`tactile_nlp.nlp.formulation.raw_steps`: the logged contact, the step normal, the
probe's displacement; nothing across a contact loss, where the model holds the object
still), and compared with the reference pose at row k+1. The error of the model over a
stretch of the push is the sum of those one-step errors (what the motion term has to
absorb there). Only the evaluation reads the reference poses: no estimate uses this.

The phase of each interval comes from the probe's speed, smoothed over ``SMOOTH`` rows
(``v``, mm per row) against the push's steady speed (the median of ``v`` where the probe
moves at all): ``static`` (the probe still: v under ``STILL`` of the steady speed),
``start`` (before the probe first reaches ``STEADY`` of it), ``end`` (after it last
does), ``steady`` (between), ``loss`` (a contact loss inside the push, whatever the
speed). Units mm and rad.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tactile_nlp.data.contact_log import ContactLog
from tactile_nlp.data.timeline import IntervalKind, Timeline, classify
from tactile_nlp.estimate.metrics import wrap_angle
from tactile_nlp.model.mechanics import push_twist
from tactile_nlp.nlp.formulation import raw_steps

PHASES = ("static", "start", "steady", "end", "loss")
SMOOTH = 7  # rows of the probe-speed smoothing (a centred moving mean)
STILL = 0.05  # below this fraction of the steady speed the probe is still
STEADY = 0.9  # the probe is at speed from this fraction of the steady speed on


@dataclass(frozen=True)
class IntervalErrors:
    """Per raw interval k (row k to k+1) of one log, over the push (first to last contact)."""

    rows: np.ndarray  # (m,) the interval's first row k
    phase: np.ndarray  # (m,) its phase, one of PHASES
    measured: np.ndarray  # (m, 3) reference pose change (dx, dy mm, dtheta rad)
    predicted: np.ndarray  # (m, 3) the model's prediction from the reference pose at row k
    sticking: np.ndarray  # (m,) the model's stick fraction over the interval's steps (NaN:
    # no step: a loss)
    lever: np.ndarray  # (m,) |r x n| / c: the push's moment arm about the centroid over c
    # (0: through the centroid), NaN without a step
    speed: np.ndarray  # (m,) probe speed, smoothed, mm per row
    steady_speed: float  # the push's steady probe speed, mm per row

    @property
    def error(self) -> np.ndarray:
        """(m, 3) measured minus predicted."""
        return self.measured - self.predicted


def padded_steps(log: ContactLog, tl: Timeline) -> np.ndarray:
    """(R-1, k, 6) the raw steps of each raw interval, padded with steps that push nothing
    (zero probe displacement): the estimator's steps (:func:`raw_steps`), by interval."""
    steps, src = raw_steps(log, tl)
    counts = np.bincount(src, minlength=len(log.t) - 1)
    k = max(1, int(counts.max()) if len(counts) else 1)
    out = np.zeros((len(log.t) - 1, k, 6))
    out[:, :, 2] = 1.0  # any unit normal: zero displacement pushes nothing
    first = np.concatenate([[0], np.cumsum(counts)[:-1]])
    out[src, np.arange(len(src)) - first[src]] = steps
    return out


def predict(poses: np.ndarray, steps: np.ndarray, c: float, mu: float
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The model's pose change over one interval each from ``poses`` (n, 3) through its
    ``steps`` (n, k, 6), each step's lever arm from the pose predicted before it, as the
    estimator's chain: (pose change (n, 3), stick fraction (n,) over the pushing steps
    (NaN: none pushes), |r x n| / c (n,) of the first pushing step)."""
    q = np.array(poses, dtype=float)
    n = len(q)
    stick, pushes = np.zeros(n), np.zeros(n)
    lever = np.full(n, np.nan)
    for s in range(steps.shape[1]):
        st = steps[:, s]
        rx, ry = st[:, 0] - q[:, 0], st[:, 1] - q[:, 1]
        res = push_twist(rx, ry, st[:, 2], st[:, 3], st[:, 4], st[:, 5], c, mu)
        push = st[:, 4] * st[:, 2] + st[:, 5] * st[:, 3] < 0
        new = push & np.isnan(lever)
        lever[new] = np.abs(rx * st[:, 3] - ry * st[:, 2])[new] / c
        stick += np.where(push, res.sticking, 0.0)
        pushes += push
        q = q + np.column_stack([res.twist.vx, res.twist.vy, res.twist.omega])
    frac = np.where(pushes > 0, stick / np.maximum(pushes, 1), np.nan)
    return q - poses, frac, lever


def phases(log: ContactLog, tl: Timeline) -> tuple[np.ndarray, np.ndarray, float]:
    """(R-1,) the phase of every raw interval ('' outside the push), the smoothed probe
    speed (mm per row) and the push's steady speed (the module docstring)."""
    R = len(log.t)
    step = np.hypot(*np.diff(log.probe, axis=0).T)
    v = np.convolve(step, np.ones(SMOOTH) / SMOOTH, mode="same")
    lo, hi = tl.first_contact, tl.last_contact
    inside = v[lo:hi]
    moving = inside[inside > STILL * inside.max()] if len(inside) and inside.max() > 0 else []
    vs = float(np.median(moving)) if len(moving) else 0.0
    at = np.flatnonzero(v[lo:hi] >= STEADY * vs) + lo if vs > 0 else np.array([], int)
    first, last = (int(at[0]), int(at[-1])) if len(at) else (hi, lo - 1)
    ph = np.full(R - 1, "", dtype=object)
    for k in range(lo, hi):
        if tl.kinds[k] == IntervalKind.LOSS:
            ph[k] = "loss"
        elif v[k] < STILL * vs or vs == 0:
            ph[k] = "static"
        elif k < first:
            ph[k] = "start"
        elif k > last:
            ph[k] = "end"
        else:
            ph[k] = "steady"
    return ph, v, vs


def interval_errors(log: ContactLog, c: float, mu: float) -> IntervalErrors:
    """The model's one-interval errors over the push of ``log`` (it needs reference poses),
    with limit-surface constant ``c`` (mm) and probe friction ``mu``."""
    if log.true_pose is None:
        raise ValueError("the log has no reference poses (true_x, true_y, true_theta)")
    tl = classify(log)
    ph, v, vs = phases(log, tl)
    k = np.flatnonzero(ph != "")
    q = log.true_pose
    meas = q[k + 1] - q[k]
    meas[:, 2] = wrap_angle(meas[:, 2])
    pred, stick, lever = predict(q[k], padded_steps(log, tl)[k], c, mu)
    return IntervalErrors(rows=k, phase=ph[k].astype(str), measured=meas, predicted=pred,
                          sticking=stick, lever=lever, speed=v[k], steady_speed=vs)


def window_errors(log: ContactLog, c: float, mu: float, rows: int) -> np.ndarray:
    """(w, 3) the model's error over windows of ``rows`` raw intervals, back to back from
    the first contact, each predicted open loop from the reference pose at its start
    (measured minus predicted pose at its end): the drift the model accumulates, less
    dominated by the reference's noise per row than one interval is."""
    tl = classify(log)
    steps = padded_steps(log, tl)
    starts = np.arange(tl.first_contact, tl.last_contact - rows + 1, rows)
    if not len(starts):
        return np.zeros((0, 3))
    q0 = log.true_pose[starts]
    q = q0.copy()
    for j in range(rows):
        dq, _, _ = predict(q, steps[starts + j], c, mu)
        q = q + dq
    err = log.true_pose[starts + rows] - q
    err[:, 2] = wrap_angle(err[:, 2])
    return err
