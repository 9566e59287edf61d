"""Coarse-to-fine continuation: solve a smaller problem first, warm-start the requested one.

Why: from the paper's circle guess, joint pose + shape solves with many knots or many control
points end in wrong local minima that the paper-sized problem (T = 400 knots, N = 8) does not
have: on the noise-free square, hard motion, T = 1000 gave G = 22.5 mm and N = 16 gave
G = 11.4 mm. The T = 400, N = 8 solution, interpolated in time and resampled along its
outline, starts the large problem next to the right minimum (G = 0.039 / 0.032 mm, fewer
iterations). The coarse stage is planned in :mod:`tactile_nlp.config.coarse` (beside the settings it
reads); this module maps its solution onto the fine problem;
:func:`tactile_nlp.estimate.pipeline.estimate` runs the stages.
"""

from __future__ import annotations

import numpy as np

from tactile_nlp.estimate.initial_guess import resample_polygon


def interpolate_poses(
    knots_from: np.ndarray, poses: np.ndarray, knots_to: np.ndarray
) -> np.ndarray:
    """Poses at the rows ``knots_to``: linear in x, y and the unwrapped angle, clamped at the
    ends (the coarse solution mapped onto the fine knots)."""
    k = np.asarray(knots_from, dtype=float)
    q = np.asarray(poses, dtype=float)
    t = np.asarray(knots_to, dtype=float)
    theta = np.unwrap(q[:, 2])
    return np.column_stack([np.interp(t, k, v) for v in (q[:, 0], q[:, 1], theta)])


def transfer_shape(shape: np.ndarray, n_points: int) -> np.ndarray:
    """The coarse outline as ``n_points`` control points (unchanged if the count matches)."""
    s = np.asarray(shape, dtype=float)
    return s.copy() if len(s) == n_points else resample_polygon(s, n_points)
