"""The motion term's weight per knot interval from the probe's measured speed change.

The pushing model is quasi-static: the contact force balances friction alone. Where the probe
speeds up or slows down, the object's inertia takes part of the force, and the real pushes
move far off the model there (docs/real-robots.md: 3.6-6.2 deg off the force on steady
intervals, 31-108 deg on accelerating ones at 100-150 mm/s). The probe's acceleration is known
from the probe track alone (no truth), so the motion term's noise can grow with it: an
interval's motion noise variance is (1 + (r / s)^2) times the steady one, r the probe's
relative speed change at the interval beyond a steady band (``STEADY``: changes under 5 % of
the median speed count as steady, as the sampling of a probe moving at constant speed gives
them), s the scale (``estimation.motion_accel_scale``). The rows of the motion term are
scaled by the square root of the inverse, 1 / sqrt(1 + (r / s)^2): exactly 1 where the
probe's speed is steady.

Where the probe stands still over a whole interval, nothing pushes the object: the model's
prediction (no motion) is exact whatever the physics, quasi-static or not. On the real pushes
the estimate drifts there all the same (up to 1.8 mm and 4.4 deg before the probe first moves,
with contacts from the probe: the cone term turns the outline towards a preload's force, and
the soft motion spreads the steady phase's misfit over the still knots;
results/real_still_heldout.md, *The drift before the probe first moves*).
``estimation.motion_still_scale`` multiplies the motion rows of such an interval by a factor
(its weight by the factor squared): an interval is still where the probe travels less than
``STILL`` of the median travel of the moving intervals (those travelling more than ``MOVING``
of the largest interval's travel).
"""

from __future__ import annotations

import numpy as np

STEADY = 0.05  # relative speed changes up to this count as steady (factor exactly 1)
STILL = 0.05  # an interval whose probe travels less than this of the median travel is still
MOVING = 0.1  # the median is over the intervals travelling more than this of the largest
PROBE_DX = 4  # the probe displacement's first field in a raw step (layout.STEP_FIELDS)


def interval_speeds(steps: np.ndarray) -> np.ndarray:
    """The probe's speed per interval (mm per raw step): the mean length of the interval's
    moving raw steps (``steps`` (T-1, k, 6) as ``TactileData.steps``; 0 where none moves)."""
    d = np.hypot(steps[:, :, PROBE_DX], steps[:, :, PROBE_DX + 1])
    moving = d > 0
    n = moving.sum(axis=1)
    return np.where(n > 0, d.sum(axis=1) / np.maximum(n, 1), 0.0)


def relative_speed_change(speeds: np.ndarray) -> np.ndarray:
    """Per interval: the larger change of the probe's speed to the interval before and the
    one after, over the median speed of the moving intervals (0 with no moving interval or
    a single interval)."""
    v = np.asarray(speeds, dtype=float)
    if len(v) < 2 or not (v > 0).any():
        return np.zeros(len(v))
    dv = np.abs(np.diff(v))
    change = np.maximum(np.concatenate([[0.0], dv]), np.concatenate([dv, [0.0]]))
    return change / float(np.median(v[v > 0]))


def interval_travel(steps: np.ndarray) -> np.ndarray:
    """The probe's travel per interval (mm): the summed length of its raw steps."""
    return np.hypot(steps[:, :, PROBE_DX], steps[:, :, PROBE_DX + 1]).sum(axis=1)


def still_intervals(steps: np.ndarray) -> np.ndarray:
    """(T-1,) True where the probe travels less than ``STILL`` of the median travel of the
    moving intervals (those over ``MOVING`` of the largest travel); none if none moves."""
    d = interval_travel(steps)
    if not len(d) or d.max() <= 0:
        return np.zeros(len(d), dtype=bool)
    return d < STILL * float(np.median(d[d > MOVING * d.max()]))


def motion_scales(steps: np.ndarray, scale: float | None,
                  still: float | None = None) -> np.ndarray:
    """The factor on each interval's motion rows: 1 / sqrt(1 + (r / scale)^2), r the
    :func:`relative_speed_change` less ``STEADY`` (0 below it); ones where ``scale`` is None
    (the model trusted alike on every interval). ``still``: the factor on the intervals where
    the probe stands still (:func:`still_intervals`), instead; None: no such factor."""
    n = steps.shape[0]
    out = np.ones(n)
    if scale is not None:
        r = np.maximum(relative_speed_change(interval_speeds(steps)) - STEADY, 0.0)
        out = 1.0 / np.sqrt(1.0 + (r / float(scale)) ** 2)
    if still is not None:
        out = np.where(still_intervals(steps), float(still), out)
    return out
