"""Contacts from the probe and its force sensor alone: what a robot knows while it pushes.

No object pose enters here. Per probe sample:

- **Contact** (:func:`force_contact`): the force magnitude is at least a threshold and the
  probe is not moving away from the object (along the force direction, which points from the
  object into the probe) over a short window; short force dropouts inside a contact are
  filled.
- **Normal** (:func:`cone_normals`), through a friction-cone measurement model: the measured
  force is ``f = f_n (n - mu t_s)`` with ``t_s`` the direction the probe slides over the
  object. While the probe sticks the force lies inside the cone (taken along the normal);
  while it slides it lies on the cone's edge, turned by ``atan(mu)`` away from the slip.
  Which side the probe slides to is read from the probe's own motion: a probe moving to one
  side of the line it pushes along (the force line) slips to that side of the object (on the
  MIT pushes the sign agrees with the slip measured from the Vicon on 95 % of the sliding
  rows; see docs/real-robots.md). The cone edge is reached gradually: the fraction
  ``clip(angle(-f, v) / slide_angle, -1, 1)`` of ``atan(mu)``, so that a probe moving along
  the force line (sticking, or a push through the centre) keeps the force direction.
- **Contact point**: ``probe - r n`` for a round probe of radius ``r`` (the nominal radius
  plus a calibrated offset, never one fitted to the object's pose).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

NOMINAL_MU_C = 0.25  # probe-block friction the dataset's README suggests


def fill_holes(flag: np.ndarray, allowed: np.ndarray, max_len: int) -> np.ndarray:
    """``flag`` with each run of at most ``max_len`` False rows between True rows set True,
    where ``allowed`` holds on the whole run."""
    out = flag.copy()
    idx = np.flatnonzero(flag)
    for a, b in zip(idx[:-1], idx[1:]):
        if 1 < b - a <= max_len + 1 and np.all(allowed[a + 1 : b]):
            out[a + 1 : b] = True
    return out



@dataclass(frozen=True)
class ForceContactSettings:
    """Contact detection and the friction-cone normal model from the probe and the force."""

    force_threshold_n: float = 0.5  # minimum force magnitude of a contact, N
    window: int = 5  # half-width of the probe-motion window, samples
    retreat_mm: float = 0.2  # probe motion away from the object over the window: no contact
    fill_rows: int = 3  # longest force dropout inside a contact that is filled, rows
    mu_c: float = NOMINAL_MU_C  # probe-object friction of the cone model
    slide_angle_deg: float = 10.0  # probe-motion angle off the force line at the cone edge
    still_mm: float = 0.02  # probe motion over the window below this: sticking (no side)


@dataclass
class ForceContacts:
    """Per row: contact flag, unit normal (object -> probe), contact point, slip fraction."""

    in_contact: np.ndarray  # (R,) bool
    normal: np.ndarray  # (R, 2) unit normals (NaN where |F| = 0)
    contact: np.ndarray  # (R, 2) contact points, world, mm
    # (R,) in [-1, 1]: 0 sticking, +-1 sliding on a cone edge; +1: the probe slides over
    # the object along -t, t the normal turned +90 deg (the force is n turned +atan(mu))
    slip: np.ndarray


def _window_motion(probe: np.ndarray, window: int) -> np.ndarray:
    """Probe displacement (R, 2) from ``window`` rows before to ``window`` rows after."""
    n = len(probe)
    a = np.clip(np.arange(n) - window, 0, n - 1)
    b = np.clip(np.arange(n) + window, 0, n - 1)
    return probe[b] - probe[a]


def _unit(v: np.ndarray) -> np.ndarray:
    mag = np.hypot(v[:, 0], v[:, 1])
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(mag[:, None] > 0, v / mag[:, None], np.nan)


def _signed_angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Signed angle (R,) from the rows of ``a`` to those of ``b``, rad."""
    return np.arctan2(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0], np.sum(a * b, axis=1))


def _rotate(u: np.ndarray, angle: np.ndarray) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.column_stack([c * u[:, 0] - s * u[:, 1], s * u[:, 0] + c * u[:, 1]])


def force_contact(probe: np.ndarray, force: np.ndarray, s: ForceContactSettings) -> np.ndarray:
    """Rows in contact (R,) from the force magnitude and the probe's motion."""
    mag = np.hypot(force[:, 0], force[:, 1])
    pushed = mag >= s.force_threshold_n
    away = np.einsum("ij,ij->i", _window_motion(probe, s.window), np.nan_to_num(_unit(force)))
    approaching = away <= s.retreat_mm
    return fill_holes(pushed & approaching, approaching, s.fill_rows)


def cone_normals(
    probe: np.ndarray, force: np.ndarray, s: ForceContactSettings
) -> tuple[np.ndarray, np.ndarray]:
    """Unit normals (R, 2) and slip fractions (R,) by the friction-cone model (module doc)."""
    f_hat = _unit(force)
    v = _window_motion(probe, s.window)
    angle = _signed_angle(-np.nan_to_num(f_hat), v)
    slip = np.clip(angle / math.radians(s.slide_angle_deg), -1.0, 1.0)
    slip[np.hypot(v[:, 0], v[:, 1]) < s.still_mm] = 0.0
    return _rotate(f_hat, -math.atan(s.mu_c) * slip), slip


def force_contacts(
    probe: np.ndarray, force: np.ndarray, radius_mm: float, s: ForceContactSettings
) -> ForceContacts:
    """Contact flag, normal, contact point ``probe - r n`` and slip per row."""
    in_contact = force_contact(probe, force, s)
    normal, slip = cone_normals(probe, force, s)
    contact = probe - radius_mm * normal
    return ForceContacts(in_contact, normal, contact, slip)
