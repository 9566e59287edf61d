"""Quasi-static planar pushing with the ellipsoidal limit surface (paper section IV).

All functions take components (numbers, numpy arrays or CasADi symbols), so the
simulator and the estimator share one implementation. Vectors are in any one frame
(the formulas are rotation-equivariant); ``r`` is the contact point relative to the
object's centroid, the reference point of moments; lengths in mm, angles in rad.

The model (Lynch et al. 1992, Lee and Cutkosky 1991):
- ``c = m_max / f_max = (1/A) * integral |r| dA`` for uniform pressure;
- a force f at r gives the twist ``(c^2 f, r x f)`` up to scale (velocity normal to the
  limit-surface ellipsoid);
- the motion cone is spanned by the contact-point velocities of the two friction-cone
  edges; a pusher velocity inside it sticks (contact velocity = pusher velocity, eq. 9),
  outside it slides and the object's contact point moves along the nearer cone edge
  ``v_o = kappa v_b`` with ``kappa = (v_p . n) / (v_b . n)``.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from tactile_nlp.model.geometry import (
    Array,
    _next,
    _sum,
    _xy,
    asinh,
    fabs,
    polygon_area,
    polygon_centroid,
    sign,
    sqrt,
    where,
)


def limit_surface_c(vertices: Array) -> Array:
    """Limit-surface constant c (mm) of a uniform-pressure polygon, exactly.

    ``c = (1/A) * integral |r| dA`` with r measured from the area centroid. Each edge
    contributes the signed triangle (centroid, a, b), integrated in closed form in polar
    coordinates: with h the distance of the edge's line from the centroid and s the
    coordinate along it, ``integral = sign(h)/6 [ |h| s sqrt(h^2+s^2) + |h|^3 asinh(s/|h|) ]``
    between the edge's two ends. Accepts numpy or CasADi vertices.
    """
    cx, cy = polygon_centroid(vertices)
    x, y = _xy(vertices)
    x, y = x - cx, y - cy
    xn, yn = _next(x), _next(y)
    ex, ey = xn - x, yn - y
    length = sqrt(ex**2 + ey**2)
    ux, uy = ex / length, ey / length
    h = x * uy - y * ux  # signed distance of the edge's line from the centroid
    sa = x * ux + y * uy
    sb = xn * ux + yn * uy
    ah = fabs(h) + 1e-300  # asinh(s/|h|) * |h|^3 -> 0 as h -> 0

    def primitive(s: Array) -> Array:
        return ah * s * sqrt(h**2 + s**2) + ah**3 * asinh(s / ah)

    integral = _sum(sign(h) * (primitive(sb) - primitive(sa))) / 6.0
    return integral / polygon_area(vertices)


def limit_surface_c_quadrature(vertices: np.ndarray, n: int = 400) -> float:
    """c by midpoint quadrature on a grid (an independent check of ``limit_surface_c``)."""
    from matplotlib.path import Path

    v = np.asarray(vertices, dtype=float)
    cx, cy = polygon_centroid(v)
    lo, hi = v.min(axis=0), v.max(axis=0)
    hx, hy = (hi - lo) / n
    gx = lo[0] + hx * (np.arange(n) + 0.5)
    gy = lo[1] + hy * (np.arange(n) + 0.5)
    X, Y = np.meshgrid(gx, gy)
    pts = np.column_stack([X.ravel(), Y.ravel()])
    inside = Path(v).contains_points(pts)
    r = np.hypot(pts[inside, 0] - cx, pts[inside, 1] - cy)
    return float(r.mean())


class Twist(NamedTuple):
    """Object velocity (per step: displacement) at its centroid: (vx, vy) mm, omega rad."""

    vx: Array
    vy: Array
    omega: Array


def force_twist(rx: Array, ry: Array, fx: Array, fy: Array, c: Array) -> Twist:
    """The twist direction that a force f applied at r produces: (c^2 f, r x f)."""
    return Twist(c**2 * fx, c**2 * fy, rx * fy - ry * fx)


def contact_point_velocity(rx: Array, ry: Array, tw: Twist) -> tuple[Array, Array]:
    """Velocity of the object's material point at r: v + omega k x r."""
    return tw.vx - tw.omega * ry, tw.vy + tw.omega * rx


def sticking_twist(rx: Array, ry: Array, vpx: Array, vpy: Array, c: Array) -> Twist:
    """Eq. (9): the twist whose contact-point velocity equals the pusher velocity vp."""
    c2 = c**2
    den = c2 + rx**2 + ry**2
    vx = ((c2 + rx**2) * vpx + rx * ry * vpy) / den
    vy = (rx * ry * vpx + (c2 + ry**2) * vpy) / den
    return Twist(vx, vy, (rx * vy - ry * vx) / c2)


def motion_cone(
    rx: Array, ry: Array, nx: Array, ny: Array, c: Array, mu: Array
) -> tuple[tuple[Array, Array], tuple[Array, Array]]:
    """Edges (v_right, v_left) of the motion cone: contact-point velocities for the
    friction-cone edge forces. n is the object's outward normal; the pusher's force is
    along -n rotated by -/+ atan(mu). v_left is counter-clockwise from v_right."""
    ca_, sa_ = 1.0 / sqrt(1.0 + mu**2), mu / sqrt(1.0 + mu**2)  # cos, sin of atan(mu)
    fx, fy = -nx, -ny
    right = force_twist(rx, ry, ca_ * fx + sa_ * fy, -sa_ * fx + ca_ * fy, c)
    left = force_twist(rx, ry, ca_ * fx - sa_ * fy, sa_ * fx + ca_ * fy, c)
    return contact_point_velocity(rx, ry, right), contact_point_velocity(rx, ry, left)


class PushResult(NamedTuple):
    twist: Twist
    sticking: Array  # 1 where the contact sticks, 0 where it slides or does not push


def push_twist(
    rx: Array,
    ry: Array,
    nx: Array,
    ny: Array,
    vpx: Array,
    vpy: Array,
    c: Array,
    mu: Array,
) -> PushResult:
    """Object twist for a pusher velocity vp at contact r with outward normal n.

    Inside the motion cone the contact sticks (eq. 9); outside, the object's contact
    point moves along the nearer cone edge, scaled by kappa so that its normal component
    equals the pusher's; a pusher moving away from the object (vp . n >= 0) pushes nothing.
    """
    (vrx, vry), (vlx, vly) = motion_cone(rx, ry, nx, ny, c, mu)
    cross_r = vrx * vpy - vry * vpx  # > 0: vp counter-clockwise of the right edge
    cross_l = vpx * vly - vpy * vlx  # > 0: vp clockwise of the left edge
    beyond_right = cross_r < 0
    beyond_left = cross_l < 0
    vbx = where(beyond_right, vrx, vlx)
    vby = where(beyond_right, vry, vly)
    vpn = vpx * nx + vpy * ny
    vbn = vbx * nx + vby * ny
    kappa = vpn / vbn
    slides = beyond_right + beyond_left > 0
    vox = where(slides, kappa * vbx, vpx)
    voy = where(slides, kappa * vby, vpy)
    pushing = vpn < 0
    vox = where(pushing, vox, 0.0 * vox)
    voy = where(pushing, voy, 0.0 * voy)
    tw = sticking_twist(rx, ry, vox, voy, c)
    stick = where(pushing, 1.0 - slides, 0.0 * vpn)
    return PushResult(tw, stick)


def step_pose(x: Array, y: Array, theta: Array, tw: Twist) -> tuple[Array, Array, Array]:
    """Pose after one step: the twist is the per-step displacement (explicit Euler)."""
    return x + tw.vx, y + tw.vy, theta + tw.omega


def step_normal_xy(n0x: Array, n0y: Array, n1x: Array, n1y: Array) -> tuple[Array, Array]:
    """The contact normal of a step from sample k to k+1: the unit bisector of n_k and n_k+1.

    A midpoint rule: for a probe rolling around a vertex, the chord of its arc is
    perpendicular to this normal, so the discretised step pushes only by its true push.
    Components: numbers, numpy arrays or CasADi symbols.
    """
    sx, sy = n0x + n1x, n0y + n1y
    length = sqrt(sx**2 + sy**2)
    return sx / length, sy / length


def step_normal(n0: np.ndarray, n1: np.ndarray) -> np.ndarray:
    """:func:`step_normal_xy` of numpy normals (2,) or rows (m, 2)."""
    a, b = np.asarray(n0, dtype=float), np.asarray(n1, dtype=float)
    return np.stack(step_normal_xy(a[..., 0], a[..., 1], b[..., 0], b[..., 1]), axis=-1)


def friction_cone_half_angle(mu: float) -> float:
    """atan(mu) in rad."""
    return math.atan(mu)
