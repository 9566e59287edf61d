"""The probe's path as free space: the samples the free-space term (``terms`` F) checks.

A rigid probe disc and the object never overlap, at any sample of the log, not only at the
knots, so every probe position is a point the object is not within the probe radius of. The
term reads, per interval j (knots a = knots[j] to b = knots[j+1]), m = min(k, 5) probe
positions of the rows a + floor(i (b - a) / m), each with the fraction of the way from knot
j to j+1 the object has moved by then (the term interpolates the pose linearly by it), a
weight (0 for an unused sample) and the clearance: the radius the estimator believes minus
a margin for contact noise and a radius error. Across a contact gap (no motion term) only
the knot's own sample is used: the pose between two knots so far apart in time is unknown.

The fraction is that of the interval's pushing, not of its rows: a quasi-static object moves
only while pushed, so it has moved sum_{k < row} push_k / sum_k push_k of the way, with push_k
= max(0, -(probe_k+1 - probe_k) . n_k) the probe's advance into the object along the step's
normal (mid-step, as the motion model's). On the square's log (steep sticking pushes between
gliding ones) the row fraction put the probe up to 0.57 mm closer to the true outline at its
true poses than it is (0.79 mm at 4 mm intervals), this fraction 0.08 mm.
"""

from __future__ import annotations

import numpy as np

from tactile_nlp.model.mechanics import step_normal
from tactile_nlp.nlp.functions import FREE_SPACE_FIELDS, free_space_samples


def pushing(probe: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """(R-1,) the probe's advance into the object at each raw step (mm, >= 0)."""
    n = step_normal(normal[:-1], normal[1:])
    push = np.maximum(0.0, -np.sum(np.diff(probe, axis=0) * n, axis=1))
    return np.nan_to_num(push, nan=0.0)  # a row without contact (NaN normal) pushes nothing


def probe_samples(
    probe: np.ndarray,
    normal: np.ndarray,
    knots: np.ndarray,
    steps_per_interval: int,
    motion_intervals: tuple[int, ...] | list[int],
    clearance_mm: float,
) -> np.ndarray:
    """(T-1, m, 5) samples [probe x, probe y, fraction, weight, clearance] of the estimator
    log's probe and normal columns (R, 2) for knots (T,) (see the module docstring)."""
    probe = np.asarray(probe, dtype=float)
    knots = np.asarray(knots, dtype=int)
    m = free_space_samples(steps_per_interval)
    push = pushing(probe, np.asarray(normal, dtype=float))
    a, b = knots[:-1], knots[1:]
    out = np.zeros((len(a), m, FREE_SPACE_FIELDS))
    if len(a) == 0:
        return out
    span = b - a
    rows = a[:, None] + (np.arange(m)[None, :] * span[:, None]) // m  # (T-1, m)
    out[:, :, 0:2] = probe[rows]
    # each interval's running push from its first row: a cumulative sum per interval, in
    # groups of intervals of one length (the same additions, in the same order, as one
    # cumsum per interval)
    at = np.zeros_like(rows, dtype=float)  # push before each sample row
    total = np.zeros(len(a))
    for length in np.unique(span):
        js = np.flatnonzero(span == length)
        seg = push[a[js, None] + np.arange(length)[None, :]]  # (n, length)
        cum = np.concatenate([np.zeros((len(js), 1)), np.cumsum(seg, axis=1)], axis=1)
        at[js] = np.take_along_axis(cum, rows[js] - a[js, None], axis=1)
        total[js] = cum[:, -1]
    moved = total > 1e-12
    out[:, :, 2] = np.where(moved[:, None], at / np.where(moved, total, 1.0)[:, None],
                            (rows - a[:, None]) / span[:, None])
    first = np.concatenate([np.ones((len(a), 1), bool), np.diff(rows, axis=1) > 0], axis=1)
    active = np.zeros(len(a), bool)
    idx = np.asarray(list(motion_intervals), dtype=int)
    active[idx[(idx >= 0) & (idx < len(a))]] = True
    out[:, :, 3] = np.where(active[:, None], first, np.arange(m)[None, :] == 0)
    out[:, :, 4] = clearance_mm
    return out
