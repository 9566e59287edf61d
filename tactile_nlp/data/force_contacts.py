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
- **Normal from the torque** (:func:`torque_normals`, the import's ``normals:
  force_torque``): a round probe whose axis is the sensor's z axis measures
  ``tz = (c - p) x F = -r |F| sin(a)``, a the signed angle from the normal to the force, so
  the torque gives the friction angle directly, sticking or sliding, with no slip side
  read from the probe's motion. The force and torque are averaged over a short window, the
  sensor's torque zero is tared from the rows without force, and the angle is kept inside
  the friction cone (the force cannot leave it).
- **Contact point**: ``probe - r n`` for a round probe of radius ``r`` (the nominal radius
  plus a calibrated offset, never one fitted to the object's pose).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tactile_nlp.model.geometry import closest_boundary_point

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
    # outline normals at an estimated pose: the probe's slip over the object along the
    # tangent over the window at which the force reaches the cone's edge, mm
    slide_mm: float = 0.2
    # normals from the torque: moving mean of force and torque over +-torque_window rows;
    # the torque's zero is the median torque of the rows with |F| below torque_zero_n (0 if
    # fewer than torque_zero_rows of them)
    torque_window: int = 5
    torque_zero_n: float = 0.2
    torque_zero_rows: int = 10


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


def _moving_mean(x: np.ndarray, w: int) -> np.ndarray:
    """Mean over +-w rows (fewer at the ends), per column."""
    x2 = x.reshape(len(x), -1)
    c = np.vstack([np.zeros((1, x2.shape[1])), np.cumsum(x2, axis=0)])
    i = np.arange(len(x))
    a, b = np.clip(i - w, 0, len(x)), np.clip(i + w + 1, 0, len(x))
    return ((c[b] - c[a]) / (b - a)[:, None]).reshape(x.shape)


def torque_tare(force: np.ndarray, torque_nmm: np.ndarray, s: ForceContactSettings
                ) -> tuple[float, int]:
    """The sensor's torque zero, N mm, and the rows it was tared from: the median torque of
    the rows without force (|F| below ``torque_zero_n``); 0 when fewer than
    ``torque_zero_rows`` such rows exist (a push that starts under a preload has none), which
    the import then says."""
    quiet = np.hypot(force[:, 0], force[:, 1]) < s.torque_zero_n
    n = int(quiet.sum())
    return (float(np.median(torque_nmm[quiet])) if n >= s.torque_zero_rows else 0.0), n


def torque_zero(force: np.ndarray, torque_nmm: np.ndarray, s: ForceContactSettings) -> float:
    """The sensor's torque zero, N mm (:func:`torque_tare`)."""
    return torque_tare(force, torque_nmm, s)[0]


def torque_normals(
    force: np.ndarray, torque_nmm: np.ndarray, lever_mm: float, s: ForceContactSettings
) -> tuple[np.ndarray, np.ndarray]:
    """Unit normals (R, 2) and slip fractions (R,) from the force and the torque about the
    probe axis (N mm): ``a = -asin((tz - zero) / (r |F|))`` with force and torque averaged
    over +-``torque_window`` rows, clipped to the cone ``|a| <= atan(mu_c)``; the normal is
    the force turned by ``-a``, the slip fraction ``a / atan(mu_c)`` (the sign of
    :class:`ForceContacts`). ``lever_mm``: the probe's radius (the torque's lever)."""
    w = max(0, int(s.torque_window))
    fm = _moving_mean(np.asarray(force, dtype=float), w)
    tm = _moving_mean(np.asarray(torque_nmm, dtype=float) - torque_zero(force, torque_nmm, s), w)
    mag = np.hypot(fm[:, 0], fm[:, 1])
    with np.errstate(invalid="ignore", divide="ignore"):
        a = -np.arcsin(np.clip(tm / (lever_mm * mag), -1.0, 1.0))
    cap = math.atan(s.mu_c)
    a = np.clip(np.nan_to_num(a), -cap, cap)
    normal = _rotate(_unit(fm), -a)
    return normal, (a / cap if cap > 0 else np.zeros(len(a)))


def force_contacts(
    probe: np.ndarray, force: np.ndarray, radius_mm: float, s: ForceContactSettings,
    torque: tuple[np.ndarray, float] | None = None,
) -> ForceContacts:
    """Contact flag, normal, contact point ``probe - r n`` and slip per row. ``torque``:
    (the torque about the probe axis per row, N mm; the probe's radius, its lever, mm): the
    normals from the torque (:func:`torque_normals`) instead of the cone model."""
    in_contact = force_contact(probe, force, s)
    if torque is None:
        normal, slip = cone_normals(probe, force, s)
    else:
        normal, slip = torque_normals(force, torque[0], torque[1], s)
    contact = probe - radius_mm * normal
    return ForceContacts(in_contact, normal, contact, slip)


def rows_poses(rows: np.ndarray, knots: np.ndarray, poses: np.ndarray) -> np.ndarray:
    """Poses (R, 3) at log rows ``rows``: linear in the row index between the knots'
    estimated poses (held before the first and after the last knot)."""
    return np.column_stack([np.interp(rows, knots, poses[:, i]) for i in range(3)])


def closest_outline(
    probe: np.ndarray, vertices: np.ndarray, poses: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per row, for an outline (object frame) at poses (R, 3): the outline point closest
    to the probe centre (world), the outward normal there (world, object -> probe) and
    the probe-centre-to-outline distance (mm)."""
    n = len(probe)
    point, normal, dist = np.zeros((n, 2)), np.zeros((n, 2)), np.zeros(n)
    for k in range(n):
        c, s = math.cos(poses[k, 2]), math.sin(poses[k, 2])
        dx, dy = probe[k, 0] - poses[k, 0], probe[k, 1] - poses[k, 1]
        q, nrm, d = closest_boundary_point(np.array([c * dx + s * dy, -s * dx + c * dy]),
                                           vertices)
        point[k] = (poses[k, 0] + c * q[0] - s * q[1], poses[k, 1] + s * q[0] + c * q[1])
        normal[k] = (c * nrm[0] - s * nrm[1], s * nrm[0] + c * nrm[1])
        dist[k] = d
    return point, normal, dist


def _object_point_motion(points: np.ndarray, pa: np.ndarray, pb: np.ndarray) -> np.ndarray:
    """Displacement (R, 2) of world points ``points`` fixed to the object from poses ``pa``
    to poses ``pb`` (R, 3)."""
    d = pb[:, 2] - pa[:, 2]
    rx, ry = points[:, 0] - pa[:, 0], points[:, 1] - pa[:, 1]
    c, s = np.cos(d), np.sin(d)
    return np.column_stack([pb[:, 0] + c * rx - s * ry, pb[:, 1] + s * rx + c * ry]) - points


def cone_outline_normals(
    probe: np.ndarray, force: np.ndarray | None, vertices: np.ndarray, poses: np.ndarray,
    mu_c: float, s: ForceContactSettings, logged: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Normals (R, 2) for a known outline at estimated poses (R, 3, every row of a log),
    measured by the force through the friction cone with the slip read from the poses;
    and the slip fractions (R,).

    Per row: the outline normal ``n_m`` at the estimated pose, and the probe's slip over
    the object along the tangent ``t`` (``n_m`` turned +90 deg) over +-``window`` rows
    (probe motion minus the motion of the object's contact point), ``slip = clip(-that /
    slide_mm, -1, 1)`` (the sign of :class:`ForceContacts`). With ``a = atan(mu_c)`` and
    ``alpha_m`` the angle from the force direction to ``n_m``: sticking (slip 0) the
    normal is ``n_m`` clipped into the cone (``|alpha| <= a``); sliding it is the force
    turned by ``+-a`` towards the slip (the force ``f ~ n - mu t_s``); in between, the
    angles blended by ``|slip|``. ``slide_mm`` infinite: always clipped, never sliding.
    ``logged``: the normals of the import's cone model (:func:`cone_normals`, the slip side
    read from the probe's own motion, with the same ``mu_c``), from which its slip
    fraction is read back; the slip is then the smaller of the two where they agree in
    sign and 0 where they do not (a slip that only one of them sees is not trusted).
    Without a force (``force`` None, or |F| = 0) the normal is ``n_m``, the pose's alone."""
    point, n_m, _ = closest_outline(probe, vertices, poses)
    n = len(probe)
    a_i = np.clip(np.arange(n) - s.window, 0, n - 1)
    b_i = np.clip(np.arange(n) + s.window, 0, n - 1)
    rel = (probe[b_i] - probe[a_i]) - _object_point_motion(point, poses[a_i], poses[b_i])
    tangent = np.column_stack([-n_m[:, 1], n_m[:, 0]])
    # the sign of ForceContacts.slip: +1 the probe slides along -t (the force is n turned
    # by +atan(mu))
    slip = np.clip(-np.sum(rel * tangent, axis=1) / s.slide_mm, -1.0, 1.0)
    if force is None:
        return n_m, np.zeros(n)
    f_hat = _unit(force)
    has_f = np.all(np.isfinite(f_hat), axis=1)
    f0 = np.nan_to_num(f_hat)
    a = math.atan(mu_c)
    if logged is not None:
        ok = np.all(np.isfinite(logged), axis=1)
        s_log = np.clip(-_signed_angle(f0, np.nan_to_num(logged)) / a, -1.0, 1.0)
        agree = ok & (np.sign(s_log) == np.sign(slip))
        slip = np.where(agree, np.sign(slip) * np.minimum(np.abs(slip), np.abs(s_log)), 0.0)
    alpha = (1 - np.abs(slip)) * np.clip(_signed_angle(f0, n_m), -a, a) - slip * a
    out = np.where(has_f[:, None], _rotate(f0, alpha), n_m)
    return out, np.where(has_f, slip, 0.0)
