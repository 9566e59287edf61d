"""Contour-following exploration: a round probe pushes a convex polygon around its boundary.

The probe is commanded along the contact tangent (counter-clockwise around the object),
turned ``push_angle`` into the object; it keeps its previous travel direction as the
sense of the tangent and closes the loop on the current contact normal (paper V-A).
The object moves by :func:`tactile_nlp.mechanics.push_twist`, with the step's normal at
mid-step (:func:`tactile_nlp.mechanics.step_normal`). After each step the probe is put back at
exactly its radius from the moved object (a compliant contour follower never penetrates nor
loses contact). The logged probe displacement, contact and mid-step normal reproduce the
true motion through the same model to about 0.1 % of a step (the re-contact correction of
a turning edge), 2 % at the few steps where the contact passes from an edge onto a vertex.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tactile_nlp.contact_log import ContactLog
from tactile_nlp.geometry import closest_boundary_point, polygon_perimeter, to_object, to_world
from tactile_nlp.mechanics import limit_surface_c, push_twist, step_normal
from tactile_nlp.settings import NoiseSpec

_CORNERS = {
    "lower-left": (-1.0, -1.0),
    "lower-right": (1.0, -1.0),
    "upper-left": (-1.0, 1.0),
    "upper-right": (1.0, 1.0),
}


@dataclass
class SimulationInfo:
    """What a simulation did, for reports and tests."""

    c: float  # limit-surface constant used, mm
    revolutions: float  # probe turns around the object (object frame)
    stick_fraction: float  # fraction of steps whose contact sticks
    translation_mm: float  # distance between the object's first and last centroid
    path_mm: float  # length of the object's centroid path
    rotation_rad: float  # total object rotation, last minus first theta
    max_contact_error_mm: float  # max | probe-to-object distance - radius | (truth, before noise)
    sticking: np.ndarray  # per-step 1/0


def start_probe(
    vertices: np.ndarray, start: str | tuple[float, float], radius: float, pose: np.ndarray
) -> np.ndarray:
    """World position of the probe in contact nearest to the named corner or object-frame point."""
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
    """Simulate ``steps`` samples of contour following; returns the true (noiseless) log.

    ``vertices``: convex polygon about its centroid, counter-clockwise, mm. ``c`` overrides
    the uniform-pressure limit-surface constant (a different true pressure distribution).
    ``motion_pct`` perturbs every step of the true motion (each component multiplied by
    1 + N(0, motion_pct/100)). ``probe_pushes = (every, steps, angle_deg)``: every ``every``
    steps, ``steps`` steps are pushed at ``angle_deg`` into the object instead (steep pushes
    inside the motion cone stick, so the data exercise both branches of the model).
    Each step uses the normal at mid-step, ``step_normal(n_k, n_k+1)`` (solved by fixed-point
    iteration on n_k+1), the convention the estimator's motion model uses too: a chord of the
    probe's arc around a vertex is then tangent, so rolling over a corner pushes nothing.
    ``no_push``: a boolean mask of steps in which the probe glides along the contour
    without pushing (a contact loss: the object stays put).
    """
    v = np.asarray(vertices, dtype=float)
    c_true = float(limit_surface_c(v)) if c is None else float(c)
    rng = rng if rng is not None else np.random.default_rng(0)
    beta = np.deg2rad(push_angle_deg)
    pose = np.array(initial_pose, dtype=float)
    probe = start_probe(v, start, probe_radius, pose)

    def contact_of(probe_w: np.ndarray, pose_: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        p_obj = to_object(probe_w[None, :], pose_)[0]
        q, n, d = closest_boundary_point(p_obj, v)
        q_w = to_world(q[None, :], pose_)[0]
        cth, sth = np.cos(pose_[2]), np.sin(pose_[2])
        n_w = np.array([cth * n[0] - sth * n[1], sth * n[0] + cth * n[1]])
        return q_w, n_w, d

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
        # Glide: slide along the (momentarily still) object's offset curve by the tangential
        # part of the step; around a vertex this is a chord of the probe's arc.
        glide_w = probe + step_mm * np.cos(b) * tangent
        gq, gn, _ = closest_boundary_point(to_object(glide_w[None, :], pose)[0], v)
        glide = to_world((gq + probe_radius * gn)[None, :], pose)[0] - probe
        factor = 1.0 + (motion_pct / 100.0) * rng.standard_normal(3) if motion_pct > 0 else 1.0
        r = contact - pose[:2]
        n_next = normal
        for _ in range(fixed_point_iterations):
            n_step = step_normal(normal, n_next)
            vp = glide - step_mm * np.sin(b) * n_step
            res = push_twist(r[0], r[1], n_step[0], n_step[1], vp[0], vp[1], c_true, mu_c)
            tw = np.array([res.twist.vx, res.twist.vy, res.twist.omega], dtype=float) * factor
            if no_push is not None and no_push[k]:
                tw = np.zeros(3)
            new_pose = pose + tw
            p_obj = to_object((probe + vp)[None, :], new_pose)[0]
            q, n, _ = closest_boundary_point(p_obj, v)
            new_probe = to_world((q + probe_radius * n)[None, :], new_pose)[0]
            _, n_new, _ = contact_of(new_probe, new_pose)
            converged = np.max(np.abs(n_new - n_next)) < 1e-14
            n_next = n_new
            if converged:
                break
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


def revolutions(log: ContactLog) -> float:
    """Turns of the probe around the object, counted in the object frame (needs the truth)."""
    if log.true_pose is None:
        raise ValueError("counting revolutions needs the true poses")
    q = log.true_pose
    dx, dy = log.probe[:, 0] - q[:, 0], log.probe[:, 1] - q[:, 1]
    ang = np.unwrap(np.arctan2(dy, dx) - q[:, 2])
    return float(abs(ang[-1] - ang[0]) / (2 * np.pi))


def add_observation_noise(
    log: ContactLog, noise: NoiseSpec, rng: np.random.Generator
) -> ContactLog:
    """A copy of the log with Gaussian noise on contacts, normals (rotation) and probe positions
    (``noise.motion_pct`` is applied by the simulation itself)."""
    T = len(log)
    contact = log.contact + noise.contact_mm * rng.standard_normal((T, 2))
    ang = np.deg2rad(noise.normal_deg) * rng.standard_normal(T)
    c, s = np.cos(ang), np.sin(ang)
    n = log.normal
    normal = np.column_stack([c * n[:, 0] - s * n[:, 1], s * n[:, 0] + c * n[:, 1]])
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    probe = log.probe + noise.probe_mm * rng.standard_normal((T, 2))
    return ContactLog(
        t=log.t.copy(),
        probe=probe,
        contact=contact,
        normal=normal,
        true_pose=None if log.true_pose is None else log.true_pose.copy(),
    )


def default_step_mm(vertices: np.ndarray, steps: int, revolutions_wanted: float = 4.0) -> float:
    """A probe step that gives roughly the wanted number of turns (a heuristic for new shapes)."""
    return 1.6 * revolutions_wanted * float(polygon_perimeter(vertices)) / steps
