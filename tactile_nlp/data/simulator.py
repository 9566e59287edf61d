"""Contour-following exploration: a round probe pushes a convex polygon around its boundary.

The probe is commanded along the contact tangent (counter-clockwise around the object),
turned ``push_angle`` into the object; it keeps its previous travel direction as the
sense of the tangent and closes the loop on the current contact normal (paper V-A).
The object moves by :func:`tactile_nlp.model.mechanics.push_twist`, with the step's normal at
mid-step (:func:`tactile_nlp.model.mechanics.step_normal`). After each step the probe is put back at
exactly its radius from the moved object (a compliant contour follower never penetrates nor
loses contact). The logged probe displacement, contact and mid-step normal reproduce the
true motion through the same model to about 0.1 % of a step (the re-contact correction of
a turning edge), 2 % at the few steps where the contact passes from an edge onto a vertex.

One step is a CasADi SX Function (:func:`contour_step`) built from the very geometry and
mechanics functions the estimator uses, on symbols; the steps run 500 at a time in CasADi's
virtual machine (``mapaccum``), with no numpy call a step (results/simulator.md:
``python benchmarks/simulator_speed.py``).
"""

from __future__ import annotations

import functools
import logging
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from tactile_nlp.base import interrupts
from tactile_nlp.data.contact_log import ContactLog
from tactile_nlp.model.geometry import (
    closest_boundary_point,
    closest_boundary_point_xy,
    fabs,
    fmax,
    point_polygon_distance,
    polygon_perimeter,
    rotate,
    to_object,
    to_object_xy,
    to_world,
    to_world_xy,
    where,
)
from tactile_nlp.model.mechanics import limit_surface_c, push_twist, step_normal_xy

if TYPE_CHECKING:  # the settings' noise section (a layer above) is read by attribute only
    from tactile_nlp.config.data_settings import NoiseSpec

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

    The steps run in one call of a CasADi Function (:func:`contour_step` accumulated over
    the steps, evaluated by CasADi's virtual machine), built from the geometry and mechanics
    the estimator uses.
    """
    v = np.asarray(vertices, dtype=float)
    c_true = float(limit_surface_c(v)) if c is None else float(c)
    rng = rng if rng is not None else np.random.default_rng(0)
    T = steps
    pose = np.array(initial_pose, dtype=float)
    probe = start_probe(v, start, probe_radius, pose)
    q, n, _ = closest_boundary_point(to_object(probe[None, :], pose)[0], v)
    contact, normal = to_world(q[None, :], pose)[0], rotate(n[0], n[1], pose[2])
    state0 = np.concatenate([pose, probe, contact, normal, [0.0, 0.0]])
    states, sticking = state0[None, :], np.zeros(T)
    if T > 1:
        inputs = _step_inputs(
            T - 1, step_mm, push_angle_deg, probe_pushes, motion_pct, rng, no_push
        )
        param = np.array([probe_radius, c_true, mu_c])
        after, sticking[:-1] = _run_steps(state0, inputs, v, param, fixed_point_iterations)
        states = np.vstack([states, after])
    t_pose, t_probe = states[:, 0:3], states[:, 3:5]
    log = ContactLog(
        t=np.arange(T, dtype=float),
        probe=t_probe,
        contact=states[:, 5:7],
        normal=states[:, 7:9],
        true_pose=t_pose,
    )
    # the probe's distance to the object, recomputed (not the step's own): an honest check
    ox, oy = to_object_xy(t_probe[:, 0], t_probe[:, 1], t_pose.T)
    contact_err = np.abs(point_polygon_distance(np.column_stack([ox, oy]), v) - probe_radius)
    info = SimulationInfo(
        c=c_true,
        revolutions=revolutions(log),
        stick_fraction=float(sticking[:-1].mean()) if T > 1 else 0.0,
        translation_mm=float(np.hypot(*(t_pose[-1, :2] - t_pose[0, :2]))),
        path_mm=float(np.sum(np.hypot(*np.diff(t_pose[:, :2], axis=0).T))),
        rotation_rad=float(t_pose[-1, 2] - t_pose[0, 2]),
        max_contact_error_mm=float(contact_err.max()),
        sticking=sticking,
    )
    return log, info


def _step_inputs(
    n: int,
    step_mm: float,
    push_angle_deg: float,
    probe_pushes: tuple[int, int, float],
    motion_pct: float,
    rng: np.random.Generator,
    no_push: np.ndarray | None,
) -> np.ndarray:
    """The (n, 6) inputs of :func:`contour_step` for steps 0..n-1: tangential and normal
    travel (mm), the motion-noise factors of (vx, vy, omega), 1 where the step does not push.

    The noise is drawn as the step-by-step loop drew it (3 normals a step, in step order)."""
    every, n_steep, steep_deg = probe_pushes
    k = np.arange(n)
    steep = (k % every < n_steep) if every > 0 else np.zeros(n, dtype=bool)
    b_usual, b_steep = np.deg2rad(push_angle_deg), np.deg2rad(steep_deg)
    out = np.empty((n, 6))
    out[:, 0] = np.where(steep, step_mm * np.cos(b_steep), step_mm * np.cos(b_usual))
    out[:, 1] = np.where(steep, step_mm * np.sin(b_steep), step_mm * np.sin(b_usual))
    out[:, 2:5] = 1.0
    if motion_pct > 0:
        out[:, 2:5] = 1.0 + (motion_pct / 100.0) * rng.standard_normal((n, 3))
    out[:, 5] = 0.0 if no_push is None else np.asarray(no_push, dtype=bool)[:n]
    return out


_CHUNK = 500  # steps a call: CasADi takes 20x longer to build a mapaccum of 1,000 steps
_IDLE_STEP = (0.0, 0.0, 1.0, 1.0, 1.0, 1.0)  # no travel, no push: pads the last call
PROGRESS_EVERY_S = 2.0  # seconds between two progress lines of a long simulation
_progress = logging.getLogger(__name__)  # the CLI shows it


def _run_steps(
    state0: np.ndarray, inputs: np.ndarray, vertices: np.ndarray, param: np.ndarray,
    fixed_point_iterations: int,
) -> tuple[np.ndarray, np.ndarray]:
    """The states after each of the steps ``inputs`` (n, 6) and their sticking flags, in
    calls of :func:`contour_step` accumulated over ``_CHUNK`` steps (the last call padded
    with idle steps, so that one Function serves every log length)."""
    # before the build: CasADi swallows the exception of a signal that arrives while it
    # builds the mapaccum (a SIGINT in a simulation's first moments was lost, and the
    # simulation ran to its end and wrote its files)
    earlier = interrupts.received()
    run = _steps_function(len(vertices), fixed_point_iterations)
    n = len(inputs)
    states, sticking = np.empty((n, 11)), np.empty(n)
    state = state0
    t0 = time.perf_counter()
    due = t0 + PROGRESS_EVERY_S
    for a in range(0, n, _CHUNK):
        if earlier is None and interrupts.received() is not None:
            interrupts.check()  # a signal whose exception a CasADi call swallowed: stop here
        if time.perf_counter() >= due:  # a long simulation says how far it is
            due = time.perf_counter() + PROGRESS_EVERY_S
            _progress.info("  simulated %s of %s samples (%.1f s)", f"{a + 1:,}",
                           f"{n + 1:,}", time.perf_counter() - t0)
        block = inputs[a : a + _CHUNK]
        m = len(block)
        if m < _CHUNK:
            block = np.vstack([block, np.tile(_IDLE_STEP, (_CHUNK - m, 1))])
        out, stick = run(state, block.T, vertices, param)
        states[a : a + m] = np.asarray(out).T[:m]
        sticking[a : a + m] = np.asarray(stick).ravel()[:m]
        state = states[a + m - 1]
    return states, sticking


@functools.lru_cache(maxsize=16)
def _steps_function(n_vertices: int, fixed_point_iterations: int) -> ca.Function:
    """:func:`contour_step` accumulated over ``_CHUNK`` steps (one call runs them all)."""
    return contour_step(n_vertices, fixed_point_iterations).mapaccum(_CHUNK)


@functools.lru_cache(maxsize=16)
def contour_step(n_vertices: int, fixed_point_iterations: int = 6) -> ca.Function:
    """One step of contour following as a CasADi SX Function (cached per polygon size).

    ``(state, step, vertices, [radius, c, mu_c]) -> (next state, sticking)``; the state is
    (pose x, y, theta, probe x, y, contact x, y, normal x, y, last pusher displacement x, y),
    ``step`` one row of :func:`_step_inputs`. The probe glides along the still object's
    offset curve by the tangential travel, then pushes by the normal travel along the
    mid-step normal (the next normal found by fixed-point iteration, stopped as soon as it
    moves by less than 1e-14, as a loop with ``break`` would); the probe is then put back on
    the moved object's offset curve. Each closest point is computed once and reused.
    """
    state = ca.SX.sym("state", 11)
    step = ca.SX.sym("step", 6)
    verts = ca.SX.sym("vertices", n_vertices, 2)
    prm = ca.SX.sym("param", 3)
    radius, c, mu = prm[0], prm[1], prm[2]
    pose = state[0], state[1], state[2]
    px, py, cx, cy, nx, ny, dx, dy = (state[i] for i in range(3, 11))
    along, into, no_push = step[0], step[1], step[5]
    # tangent counter-clockwise, in the sense of the last displacement
    flip = -ny * dx + nx * dy < 0
    tx, ty = where(flip, ny, -ny), where(flip, -nx, nx)
    # glide: onto the still object's offset curve, along the tangential part of the step
    gx, gy = to_object_xy(px + along * tx, py + along * ty, pose)
    qx, qy, qnx, qny, _ = closest_boundary_point_xy(gx, gy, verts)
    gx, gy = to_world_xy(qx + radius * qnx, qy + radius * qny, pose)
    gx, gy = gx - px, gy - py
    rx, ry = cx - pose[0], cy - pose[1]
    done, now, n_next = 0, [], (nx, ny)
    for i in range(fixed_point_iterations):
        sx, sy = step_normal_xy(nx, ny, *n_next)
        vpx, vpy = gx - into * sx, gy - into * sy
        res = push_twist(rx, ry, sx, sy, vpx, vpy, c, mu)
        tw = [where(no_push, 0.0, t * step[2 + j]) for j, t in enumerate(res.twist)]
        new_pose = (pose[0] + tw[0], pose[1] + tw[1], pose[2] + tw[2])
        ox, oy = to_object_xy(px + vpx, py + vpy, new_pose)
        qx, qy, qnx, qny, _ = closest_boundary_point_xy(ox, oy, verts)
        n_new = rotate(qnx, qny, new_pose[2])
        candidate = [
            *new_pose,
            *to_world_xy(qx + radius * qnx, qy + radius * qny, new_pose),
            *to_world_xy(qx, qy, new_pose),
            *n_new,
            vpx, vpy, res.sticking,
        ]
        now = candidate if i == 0 else [where(done, a, b) for a, b in zip(now, candidate)]
        converged = fmax(fabs(n_new[0] - n_next[0]), fabs(n_new[1] - n_next[1])) < 1e-14
        n_next = (now[7], now[8])
        done = converged if i == 0 else fmax(done, converged)
    # one evaluation of each edge's vector, length, ... for all the closest points
    next_state, sticking = ca.cse([ca.vertcat(*now[:11]), now[11]])
    return ca.Function(
        "contour_step", [state, step, verts, prm], [next_state, sticking],
        ["state", "step", "vertices", "param"], ["next_state", "sticking"],
    )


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
