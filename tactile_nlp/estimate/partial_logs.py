"""Guesses for logs whose contacts do not go once around the object (partial logs).

The paper's guess (:mod:`tactile_nlp.estimate.initial_guess`) counts corners and a period over
revolutions of the contact around the object; on a push of one face there is no revolution
and it invents one (a 50 mm straight push of the real hexagon: the object turned 88 deg the
wrong way). These guesses use what was seen instead:

- :func:`is_partial`: the normals turn less than :data:`MIN_REVOLUTIONS` of a turn;
- :func:`known_shape_guess` (mode P, the outline known): the motion model dead-reckoned
  (:func:`dead_reckoning_knots`) from the first pose when it is known (vision at the start),
  else from the best start that fits the outline to the first contact and normal;
- :func:`partial_guess` (mode PS): a circle through the first contact, centred behind it,
  dead-reckoned.

Units: mm and rad; poses at the knots of ``TactileData`` (steps, motion intervals).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from functools import cache
from typing import Any

import numpy as np

from tactile_nlp.estimate.initial_guess import TWO_PI, GuessResult, _normal_angle, circle_shape


def dead_reckoning_knots(
    steps: np.ndarray,
    motion_intervals: tuple[int, ...] | list[int],
    start: np.ndarray,
    c: float,
    mu_c: float,
) -> np.ndarray:
    """Poses at the knots by integrating the estimator's motion model through each
    interval's raw steps (``TactileData.steps``: contact, mid-step normal, probe
    displacement; padded steps push nothing) from ``start``; across an interval without a
    motion term (a contact loss) the pose holds.

    ``start`` is one pose (3,) or M candidate poses (M, 3): the result is (T, 3) or
    (M, T, 3). It is the motion constraints' own function (``terms.prediction_function``,
    mapped over the candidates), so a known-shape guess from it satisfies them.
    """
    start = np.asarray(start, dtype=float)
    q = np.atleast_2d(start).T.copy()  # (3, M)
    f = _mapped_prediction(int(steps.shape[1]), q.shape[1])
    active = set(int(j) for j in motion_intervals)
    out = np.zeros((q.shape[1], len(steps) + 1, 3))
    out[:, 0] = q.T
    for j, interval in enumerate(steps):
        if j in active:
            q = np.asarray(f(q, c, mu_c, 0.0, interval.ravel()))  # no probe offset
        out[:, j + 1] = q.T
    return out[0] if start.ndim == 1 else out


@cache
def _mapped_prediction(steps_per_interval: int, n: int) -> Any:
    from tactile_nlp.nlp.functions import prediction_function

    return prediction_function(steps_per_interval).map(n)


# ------------------------------------------------------------------- partial logs

MIN_REVOLUTIONS = 0.75  # a log whose normals turn less than this goes not once around


def revolutions(normal: np.ndarray) -> float:
    """How far the contact went around the object, in revolutions: the net turn of the
    unwrapped normal angle over 2 pi (the object's own rotation included: it is small
    against a revolution when the probe goes around, and all of the turn when it pushes
    one face)."""
    phi = _normal_angle(np.asarray(normal, dtype=float))
    return float(abs(phi[-1] - phi[0]) / TWO_PI)


def is_partial(normal: np.ndarray) -> bool:
    """The contacts do not go once around the object (:data:`MIN_REVOLUTIONS`): the
    corner/period guess, which assumes a revolution, does not apply."""
    return revolutions(normal) < MIN_REVOLUTIONS


def needs_period(mode: str, initial_guess: Any, normal: np.ndarray) -> bool:
    """Whether the initial guess a solve makes is the paper's, which finds the log's period
    (and so needs enough knots: initial_guess.MIN_KNOTS): not for mode P with a first pose
    or on a partial log (the known outline dead-reckoned), nor for mode PS on a partial log
    (a circle behind the first contact) (the choice of ``pipeline.make_guess``)."""
    if initial_guess.kind != "paper":
        return False
    partial = bool(initial_guess.partial_logs) and is_partial(normal)
    if mode == "P" and (initial_guess.pose is not None or partial):
        return False
    return not (mode == "PS" and partial)


def _outline_candidates(vertices: np.ndarray, contact: np.ndarray, normal: np.ndarray,
                        spacing_mm: float, cone_step: float = np.radians(5.0)) -> np.ndarray:
    """First poses (M, 3) that put an outline point on the first contact with its outward
    normal along the first observed normal: one per ``spacing_mm`` of arc inside every edge
    (the edge's normal), and at every vertex one per ``cone_step`` of its normal cone (a
    round probe on a vertex sees any normal between those of its two edges)."""
    v = np.asarray(vertices, dtype=float)
    e = np.roll(v, -1, axis=0) - v
    phi_edge = np.arctan2(-e[:, 0], e[:, 1])  # outward normal of a CCW edge: (ey, -ex)
    phi_obs = math.atan2(normal[1], normal[0])
    points, thetas = [], []
    for i, (a, ei) in enumerate(zip(v, e)):
        length = float(np.hypot(*ei))
        for u in np.arange(0.0, 1.0, min(1.0, spacing_mm / length))[1:]:
            points.append(a + u * ei)
            thetas.append(phi_obs - phi_edge[i])
        turn = (phi_edge[i] - phi_edge[i - 1]) % TWO_PI  # the vertex's cone, CCW
        for f in np.linspace(0.0, 1.0, max(2, int(np.ceil(turn / cone_step)) + 1)):
            points.append(a)
            thetas.append(phi_obs - (phi_edge[i - 1] + f * turn))
    p, th = np.asarray(points), np.asarray(thetas)
    c, s = np.cos(th), np.sin(th)
    return np.column_stack([contact[0] - (c * p[:, 0] - s * p[:, 1]),
                            contact[1] - (s * p[:, 0] + c * p[:, 1]), th])


def _data_cost(vertices: np.ndarray, poses: np.ndarray, contact: np.ndarray,
               normal: np.ndarray, w_d: float, w_g: float, tau: float = 0.3) -> np.ndarray:
    """Per candidate trajectory (M, T, 3): the estimator's D and G cost of the contacts and
    normals (T, 2) (:func:`tactile_nlp.model.geometry.softmin_closest_point`, temperature tau)."""
    from tactile_nlp.model.geometry import softmin_closest_point

    c, s = np.cos(poses[..., 2]), np.sin(poses[..., 2])
    dx, dy = contact[None, :, 0] - poses[..., 0], contact[None, :, 1] - poses[..., 1]
    ox, oy = c * dx + s * dy, -s * dx + c * dy
    onx = c * normal[None, :, 0] + s * normal[None, :, 1]
    ony = -s * normal[None, :, 0] + c * normal[None, :, 1]
    d, nx, ny = softmin_closest_point(ox.ravel(), oy.ravel(), vertices, tau)
    r = w_d * d**2 + w_g * ((onx.ravel() - nx) ** 2 + (ony.ravel() - ny) ** 2)
    return r.reshape(poses.shape[:2]).sum(axis=1)


def known_shape_guess(
    vertices: np.ndarray,
    contact: np.ndarray,
    normal: np.ndarray,
    steps: np.ndarray,
    motion_intervals: tuple[int, ...] | list[int],
    c: float,
    mu_c: float,
    pose: np.ndarray | None = None,
    weights: tuple[float, float] = (10.0, 0.5),
    spacing_mm: float = 1.0,
) -> GuessResult:
    """Poses for a known outline (mode P) that do not assume a revolution: dead reckoning
    (:func:`dead_reckoning_knots`) from ``pose`` when the first pose is known (vision at
    the start), else from the best of the first poses that fit the outline to the first
    contact and normal (:func:`_outline_candidates`), the best being the one whose dead
    reckoning fits all contacts and normals best (the D and G cost with ``weights``)."""
    v = np.asarray(vertices, dtype=float)
    if pose is not None:
        poses = dead_reckoning_knots(steps, motion_intervals, np.asarray(pose, float), c, mu_c)
        return GuessResult(shape=v.copy(), poses=poses, method="pose + dead reckoning")

    def cost(starts: np.ndarray, knots: int | None = None) -> np.ndarray:
        tracks = dead_reckoning_knots(steps[:knots], motion_intervals, starts, c, mu_c)
        t = tracks.shape[1]
        return _data_cost(v, tracks, contact[:t], normal[:t], *weights)

    starts = _outline_candidates(v, contact[0], normal[0], spacing_mm)
    # rank by a short prefix (the object has barely moved: a start's error does not yet
    # compound), then refine the best few on every knot: along a pushed face the dead
    # reckoning of a start 1 mm off fits worse than that of a wrong start
    prefix = cost(starts, min(len(contact), PREFIX_KNOTS) - 1)
    best = None
    for start in starts[np.argsort(prefix)[:REFINED_STARTS]]:
        q, f = _pattern_search(cost, start)
        if best is None or f < best[1]:
            best = (q, f)
    poses = dead_reckoning_knots(steps, motion_intervals, best[0], c, mu_c)
    return GuessResult(shape=v.copy(), poses=poses, method="outline fit + dead reckoning")


PREFIX_KNOTS = 10  # the outline fit ranks its candidate starts on this many knots
REFINED_STARTS = 6  # and refines this many of them on all knots


def _pattern_search(cost: Callable[[np.ndarray], np.ndarray], start: np.ndarray,
                    steps: tuple[float, float, float] = (1.0, 1.0, np.radians(2.0)),
                    min_step: float = 0.01, max_rounds: int = 60) -> tuple[np.ndarray, float]:
    """Compass search of a start pose (3,): each round tries +-step on each coordinate (all
    six at once) and moves to the best if it lowers the cost, else halves the steps."""
    q = np.asarray(start, dtype=float).copy()
    h = np.asarray(steps, dtype=float)
    f = float(cost(q[None, :])[0])
    for _ in range(max_rounds):
        trial = q[None, :] + np.vstack([np.diag(h), -np.diag(h)])
        ft = cost(trial)
        i = int(np.argmin(ft))
        if ft[i] < f:
            q, f = trial[i], float(ft[i])
        else:
            h = h / 2
            if h[0] < min_step:
                break
    return q, f


def partial_guess(
    contact: np.ndarray,
    normal: np.ndarray,
    steps: np.ndarray,
    motion_intervals: tuple[int, ...] | list[int],
    n_points: int,
    radius: float,
    mu_c: float,
    pose: np.ndarray | None = None,
) -> GuessResult:
    """An unknown shape seen from one side (mode PS, a partial log): a circle through the
    first contact, centred ``radius`` behind it along the first normal (or at the given
    first pose's position, with the radius it then has), theta_0 = 0 (or the pose's), and
    poses by dead reckoning with the circle's c, so that the motion model holds from the
    start."""
    from tactile_nlp.model.mechanics import limit_surface_c

    if pose is not None:
        start = np.asarray(pose, dtype=float).copy()
        radius = float(np.hypot(*(contact[0] - start[:2])))
    else:
        start = np.r_[contact[0] - radius * normal[0], 0.0]
    shape = circle_shape(n_points, radius)
    poses = dead_reckoning_knots(steps, motion_intervals, start, float(limit_surface_c(shape)),
                                 mu_c)
    return GuessResult(shape=shape, poses=poses, method="partial: circle behind the first "
                       "contact + dead reckoning")
