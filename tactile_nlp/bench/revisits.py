"""What repeats at every visit of an outline stretch, and what varies between visits.

Contour following touches the same stretch of the outline once a revolution. An error of
the estimate that is the same at every visit (a motion model that slips the same way along
the same edge, absorbed by the shape) looks, to any truth-free check that compares visits
or parts of the log, like no error at all; an error that varies from visit to visit is what
such a check (and the residuals) can see. :func:`repeated_part` splits a per-knot error
into the two: the stretch is the contact's angle in the object frame, from the estimate
(no truth), in ``bins`` equal bins; the repeated part of a knot's error is the mean error
of the knots in its bin. Used by benchmarks/uncertainty_robust.py to say how much of the
error the bands miss is of the kind no log can show. Units: mm and rad.
"""

from __future__ import annotations

import numpy as np

__all__ = ["contact_angles", "repeated_part"]


def contact_angles(contacts: np.ndarray, poses: np.ndarray) -> np.ndarray:
    """(T,) the angle (rad, -pi..pi) of each contact (T, 2, world) about the object's
    origin in the object frame of its pose (T, 3); NaN where the contact is."""
    d = np.asarray(contacts, dtype=float) - poses[:, :2]
    c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
    return np.arctan2(-s * d[:, 0] + c * d[:, 1], c * d[:, 0] + s * d[:, 1])


def repeated_part(angles: np.ndarray, err: np.ndarray, bins: int = 36) -> np.ndarray:
    """(T, k) the part of each knot's error (T, k) that repeats at every visit: the mean
    error over the knots whose contact angle falls in the same of ``bins`` equal bins
    (zero where the angle is NaN). ``err`` minus it varies between visits."""
    err = np.asarray(err, dtype=float)
    ang = np.asarray(angles, dtype=float)
    ok = np.isfinite(ang)
    b = np.zeros(len(ang), dtype=int)
    b[ok] = np.floor((ang[ok] + np.pi) / (2 * np.pi) * bins).astype(int) % bins
    out = np.zeros_like(err)
    for i in np.unique(b[ok]):
        m = ok & (b == i)
        out[m] = err[m].mean(axis=0)
    return out
