"""The contour-following simulator as it was before issue 16, frozen: the reference that the
fast simulator (tactile_nlp.data.simulator.contour_following) is checked against.

A step-by-step numpy loop: every closest point, frame change and push evaluated on arrays of
two to eight numbers (about 12 closest points a step, with the contact recomputed for a
probe whose closest point was just computed). It is kept, verbatim apart from names, only
to compare against: tests/test_simulator.py (short logs of every kind) and
benchmarks/simulator_speed.py (the full logs, old vs new time). The geometry it used is
frozen with it (numpy only); the mechanics, push_twist and limit_surface_c, is the package's.
"""

from __future__ import annotations

import functools
from typing import Any

import numpy as np

from tactile_nlp.data.contact_log import ContactLog
from tactile_nlp.data.simulator import SimulationInfo, revolutions
from tactile_nlp.model.mechanics import limit_surface_c, push_twist

_CORNERS = {
    "lower-left": (-1.0, -1.0),
    "lower-right": (1.0, -1.0),
    "upper-left": (-1.0, 1.0),
    "upper-right": (1.0, 1.0),
}


def _point_segment_distance(px, py, ax, ay, bx, by):
    ex, ey = bx - ax, by - ay
    len2 = ex**2 + ey**2
    u = np.minimum(np.maximum(((px - ax) * ex + (py - ay) * ey) / len2, 0.0), 1.0)
    dx, dy = px - (ax + u * ex), py - (ay + u * ey)
    dist = np.sqrt(dx**2 + dy**2)
    side = (px - ax) * ey - (py - ay) * ex
    interior = (u > 0.0) * (u < 1.0)
    signed = np.where(interior, side / np.sqrt(len2), dist)
    return dist, u, signed


def closest_boundary_point(point: np.ndarray, vertices: np.ndarray):
    """(closest point, outward normal, distance) of a point to a convex polygon's boundary."""
    v = np.asarray(vertices, dtype=float)
    a, b = v, np.roll(v, -1, axis=0)
    d, u, s = _point_segment_distance(point[0], point[1], a[:, 0], a[:, 1], b[:, 0], b[:, 1])
    i = int(np.argmin(d))
    q = a[i] + u[i] * (b[i] - a[i])
    diff = point - q
    dist = float(np.hypot(*diff))
    if dist > 1e-12:
        outside = bool(np.any(s > 0))
        normal = diff / dist * (1.0 if outside else -1.0)
    else:
        e = b[i] - a[i]
        normal = np.array([e[1], -e[0]]) / np.hypot(*e)
    return q, normal, dist


def _rotate(x, y, theta):
    c, s = np.cos(theta), np.sin(theta)
    return c * x - s * y, s * x + c * y


def to_world(points: np.ndarray, pose: np.ndarray) -> np.ndarray:
    wx, wy = _rotate(points[:, 0], points[:, 1], pose[2])
    return np.column_stack([wx + pose[0], wy + pose[1]])


def to_object(points: np.ndarray, pose: np.ndarray) -> np.ndarray:
    ox, oy = _rotate(points[:, 0] - pose[0], points[:, 1] - pose[1], -pose[2])
    return np.column_stack([ox, oy])


def step_normal(n0: np.ndarray, n1: np.ndarray) -> np.ndarray:
    s = np.asarray(n0, dtype=float) + np.asarray(n1, dtype=float)
    return s / np.linalg.norm(s, axis=-1, keepdims=True)


def start_probe(vertices, start, radius, pose) -> np.ndarray:
    v = np.asarray(vertices, dtype=float)
    if isinstance(start, str):
        sx, sy = _CORNERS[start]
        lo, hi = v.min(axis=0), v.max(axis=0)
        target = np.array([lo[0] if sx < 0 else hi[0], lo[1] if sy < 0 else hi[1]])
    else:
        target = np.asarray(start, dtype=float)
    centroid = np.zeros(2)
    direction = target - centroid
    far = target + direction / max(np.hypot(*direction), 1e-9) * (10 * radius)
    q, n, _ = closest_boundary_point(far, v)
    return to_world((q + radius * n)[None, :], pose)[0]


def _contact_of(probe_w: np.ndarray, pose_: np.ndarray,
                v: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """The closest outline point to the probe centre (world), the outward normal there and
    the distance."""
    p_obj = to_object(probe_w[None, :], pose_)[0]
    q, n, d = closest_boundary_point(p_obj, v)
    q_w = to_world(q[None, :], pose_)[0]
    cth, sth = np.cos(pose_[2]), np.sin(pose_[2])
    n_w = np.array([cth * n[0] - sth * n[1], sth * n[0] + cth * n[1]])
    return q_w, n_w, d


def _push_step(v: np.ndarray, probe: np.ndarray, pose: np.ndarray, contact: np.ndarray,
               normal: np.ndarray, glide: np.ndarray, push_mm: float, c_true: float,
               mu_c: float, probe_radius: float, factor: Any, still: bool,
               iterations: int) -> tuple[np.ndarray, np.ndarray, Any, np.ndarray]:
    """One step's pose and probe, the normal at the step's end found by fixed-point
    iteration (the motion cone reads the mean of the two normals)."""
    r = contact - pose[:2]
    n_next = normal
    for _ in range(iterations):
        n_step = step_normal(normal, n_next)
        vp = glide - push_mm * n_step
        res = push_twist(r[0], r[1], n_step[0], n_step[1], vp[0], vp[1], c_true, mu_c)
        tw = np.array([res.twist.vx, res.twist.vy, res.twist.omega], dtype=float) * factor
        if still:
            tw = np.zeros(3)
        new_pose = pose + tw
        p_obj = to_object((probe + vp)[None, :], new_pose)[0]
        q, n, _ = closest_boundary_point(p_obj, v)
        new_probe = to_world((q + probe_radius * n)[None, :], new_pose)[0]
        _, n_new, _ = _contact_of(new_probe, new_pose, v)
        converged = np.max(np.abs(n_new - n_next)) < 1e-14
        n_next = n_new
        if converged:
            break
    return new_pose, new_probe, res, vp


def contour_following(
    vertices: np.ndarray,
    probe_radius: float,
    mu_c: float,
    steps: int,
    step_mm: float,
    push_angle_deg: float,
    start: str | tuple[float, float] = "lower-left",
    initial_pose: tuple[float, float, float] = (0.0, 0.0, 0.0),
    c: float | None = None,
    motion_pct: float = 0.0,
    rng: np.random.Generator | None = None,
    probe_pushes: tuple[int, int, float] = (0, 0, 80.0),
    no_push: np.ndarray | None = None,
    fixed_point_iterations: int = 6,
) -> tuple[ContactLog, SimulationInfo]:
    """The old simulator: same arguments and results as
    :func:`tactile_nlp.data.simulator.contour_following`."""
    v = np.asarray(vertices, dtype=float)
    c_true = float(limit_surface_c(v)) if c is None else float(c)
    rng = rng if rng is not None else np.random.default_rng(0)
    beta = np.deg2rad(push_angle_deg)
    pose = np.array(initial_pose, dtype=float)
    probe = start_probe(v, start, probe_radius, pose)

    contact_of = functools.partial(_contact_of, v=v)
    T = steps
    t_probe = np.zeros((T, 2))
    t_contact = np.zeros((T, 2))
    t_normal = np.zeros((T, 2))
    t_pose = np.zeros((T, 3))
    sticking = np.zeros(T)
    contact_err = 0.0
    direction_prev = None
    for k in range(T):
        contact, normal, dist = contact_of(probe, pose)
        contact_err = max(contact_err, abs(dist - probe_radius))
        t_probe[k], t_contact[k], t_normal[k], t_pose[k] = probe, contact, normal, pose
        if k == T - 1:
            break
        tangent = np.array([-normal[1], normal[0]])
        if direction_prev is not None and tangent @ direction_prev < 0:
            tangent = -tangent
        every, n_steep, steep_deg = probe_pushes
        b = np.deg2rad(steep_deg) if every > 0 and k % every < n_steep else beta
        glide_w = probe + step_mm * np.cos(b) * tangent
        gq, gn, _ = closest_boundary_point(to_object(glide_w[None, :], pose)[0], v)
        glide = to_world((gq + probe_radius * gn)[None, :], pose)[0] - probe
        factor = 1.0 + (motion_pct / 100.0) * rng.standard_normal(3) if motion_pct > 0 else 1.0
        still = no_push is not None and bool(no_push[k])
        new_pose, new_probe, res, vp = _push_step(
            v, probe, pose, contact, normal, glide, step_mm * np.sin(b), c_true, mu_c,
            probe_radius, factor, still, fixed_point_iterations)
        sticking[k] = float(res.sticking)
        direction_prev = vp
        pose, probe = new_pose, new_probe

    log = ContactLog(
        t=np.arange(T, dtype=float),
        probe=t_probe,
        contact=t_contact,
        normal=t_normal,
        true_pose=t_pose,
    )
    info = SimulationInfo(
        c=c_true,
        revolutions=revolutions(log),
        stick_fraction=float(sticking[:-1].mean()) if T > 1 else 0.0,
        translation_mm=float(np.hypot(*(t_pose[-1, :2] - t_pose[0, :2]))),
        path_mm=float(np.sum(np.hypot(*np.diff(t_pose[:, :2], axis=0).T))),
        rotation_rad=float(t_pose[-1, 2] - t_pose[0, 2]),
        max_contact_error_mm=float(contact_err),
        sticking=sticking,
    )
    return log, info
