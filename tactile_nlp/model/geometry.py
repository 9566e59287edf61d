"""Polygon geometry, written once for numpy arrays and CasADi symbols.

Polygons are (n, 2) arrays of vertices in mm, counter-clockwise, closed implicitly
(edge i runs from vertex i to vertex i+1 mod n). Every function that the estimator
uses accepts either numpy arrays or CasADi ``SX``/``MX`` matrices and returns the
same kind; the simulator and the metrics call the very same code on numbers.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

Array = Any  # numpy array or CasADi SX/MX/DM

_CASADI_TYPES = (ca.SX, ca.MX, ca.DM)
DISTANCE_FLOOR_MM = 1e-6  # symbolic distances are sqrt(d^2 + floor^2): differentiable at 0


def is_symbolic(*xs: Array) -> bool:
    """True if any argument is a CasADi matrix (then CasADi operators are used)."""
    return any(isinstance(x, _CASADI_TYPES) for x in xs)


def sqrt(x: Array) -> Array:
    return ca.sqrt(x) if is_symbolic(x) else np.sqrt(x)


def fabs(x: Array) -> Array:
    return ca.fabs(x) if is_symbolic(x) else np.abs(x)


def sign(x: Array) -> Array:
    return ca.sign(x) if is_symbolic(x) else np.sign(x)


def asinh(x: Array) -> Array:
    return ca.asinh(x) if is_symbolic(x) else np.arcsinh(x)


def exp(x: Array) -> Array:
    return ca.exp(x) if is_symbolic(x) else np.exp(x)


def cos(x: Array) -> Array:
    return ca.cos(x) if is_symbolic(x) else np.cos(x)


def sin(x: Array) -> Array:
    return ca.sin(x) if is_symbolic(x) else np.sin(x)


def hypot(x: Array, y: Array) -> Array:
    """sqrt(x^2 + y^2) without overflow (C's hypot, bit for bit the same in both)."""
    return ca.hypot(x, y) if is_symbolic(x, y) else np.hypot(x, y)


def fmin(a: Array, b: Array) -> Array:
    return ca.fmin(a, b) if is_symbolic(a, b) else np.minimum(a, b)


def fmax(a: Array, b: Array) -> Array:
    return ca.fmax(a, b) if is_symbolic(a, b) else np.maximum(a, b)


def where(cond: Array, a: Array, b: Array) -> Array:
    """Elementwise ``cond ? a : b`` (``if_else`` for CasADi, ``np.where`` for numpy)."""
    if is_symbolic(cond, a, b):
        return ca.if_else(cond, a, b)
    return np.where(cond, a, b)


def _next(col: Array) -> Array:
    """The column shifted by one: element i is element i+1 (mod n)."""
    if is_symbolic(col):
        return ca.vertcat(col[1:], col[0])
    return np.roll(col, -1)


def _xy(vertices: Array) -> tuple[Array, Array]:
    if is_symbolic(vertices):
        return vertices[:, 0], vertices[:, 1]
    v = np.asarray(vertices, dtype=float)
    return v[:, 0], v[:, 1]


def _sum(x: Array) -> Array:
    return ca.sum1(x) if is_symbolic(x) else np.sum(x)


def _max(x: Array) -> Array:
    return ca.mmax(x) if is_symbolic(x) else np.max(x)


def polygon_area(vertices: Array) -> Array:
    """Signed area (mm^2) by the shoelace formula; positive for counter-clockwise."""
    x, y = _xy(vertices)
    return 0.5 * _sum(x * _next(y) - _next(x) * y)


def polygon_centroid(vertices: Array) -> tuple[Array, Array]:
    """Area centroid (cx, cy) in mm."""
    x, y = _xy(vertices)
    xn, yn = _next(x), _next(y)
    cross = x * yn - xn * y
    a6 = 3.0 * _sum(cross)
    return _sum((x + xn) * cross) / a6, _sum((y + yn) * cross) / a6


def polygon_perimeter(vertices: Array) -> Array:
    x, y = _xy(vertices)
    return _sum(sqrt((_next(x) - x) ** 2 + (_next(y) - y) ** 2))


def reflex_vertices(vertices: np.ndarray, rel_tol: float = 1e-9) -> np.ndarray:
    """Indices of the vertices at which a counter-clockwise polygon turns clockwise (the
    polygon is convex when there are none; straight-through vertices are not reflex)."""
    v = np.asarray(vertices, dtype=float)
    a, b = v - np.roll(v, 1, axis=0), np.roll(v, -1, axis=0) - v
    cross = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    scale = np.hypot(*a.T) * np.hypot(*b.T)
    return np.flatnonzero(cross < -rel_tol * scale)


def _orientation(p: np.ndarray, q: np.ndarray, r: np.ndarray, tol: np.ndarray) -> np.ndarray:
    """Sign (-1, 0, 1) of the turn p -> q -> r, rows broadcast; 0 within ``tol``."""
    c = (q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1]) - (q[..., 1] - p[..., 1]) * (
        r[..., 0] - p[..., 0])
    return np.where(np.abs(c) <= tol, 0, np.sign(c))


def _on_segment(p: np.ndarray, q: np.ndarray, r: np.ndarray) -> np.ndarray:
    """r (collinear with p, q) lies within the bounding box of the segment p q."""
    return ((np.minimum(p[..., 0], q[..., 0]) <= r[..., 0])
            & (r[..., 0] <= np.maximum(p[..., 0], q[..., 0]))
            & (np.minimum(p[..., 1], q[..., 1]) <= r[..., 1])
            & (r[..., 1] <= np.maximum(p[..., 1], q[..., 1])))


def polygon_self_intersections(vertices: np.ndarray) -> list[tuple[int, int]]:
    """Pairs (i, j), i < j, of edges of a closed polygon (edge i runs from vertex i to i + 1)
    that cross or touch although they are not neighbours, or that are neighbours folding back
    onto each other. Empty for a simple polygon."""
    v = np.asarray(vertices, dtype=float)
    n = len(v)
    a, b = v, np.roll(v, -1, axis=0)
    tol = 1e-12 * max(float(np.abs(v).max()), 1.0) ** 2
    found: list[tuple[int, int]] = []
    for i in range(n):  # edge i against edges j > i, vectorised over j
        j = np.arange(i + 1, n)
        if not len(j):
            continue
        p1, p2, q1, q2 = a[i][None], b[i][None], a[j], b[j]
        o1, o2 = _orientation(p1, p2, q1, tol), _orientation(p1, p2, q2, tol)
        o3, o4 = _orientation(q1, q2, p1, tol), _orientation(q1, q2, p2, tol)
        cross = (o1 * o2 < 0) & (o3 * o4 < 0)
        touch = (((o1 == 0) & _on_segment(p1, p2, q1)) | ((o2 == 0) & _on_segment(p1, p2, q2))
                 | ((o3 == 0) & _on_segment(q1, q2, p1)) | ((o4 == 0) & _on_segment(q1, q2, p2)))
        hit = cross | touch
        nxt, prv = j == (i + 1) % n, (j + 1) % n == i
        # neighbours share a vertex: they only count when collinear and folding back
        d1, d2 = p2 - p1, q2 - q1
        back = (d1[..., 0] * d2[..., 0] + d1[..., 1] * d2[..., 1]) < 0
        fold = (o1 == 0) & (o2 == 0) & back
        hit = np.where(nxt | prv, fold, hit)
        found += [(i, int(k)) for k in j[hit]]
    return found


def edge_normals(vertices: Array) -> tuple[Array, Array]:
    """Unit outward normals (nx, ny) of each edge of a counter-clockwise polygon."""
    x, y = _xy(vertices)
    ex, ey = _next(x) - x, _next(y) - y
    length = sqrt(ex**2 + ey**2)
    return ey / length, -ex / length


def point_segment_distance(
    px: Array, py: Array, ax: Array, ay: Array, bx: Array, by: Array
) -> tuple[Array, Array, Array]:
    """Distance from points p to segments ab, with the closest point's parameter u in [0, 1].

    Broadcasts elementwise. Returns (distance, u, signed) where ``signed`` is the
    distance: within the segment's span, the distance to its line, positive on the right
    of a->b (outside a counter-clockwise polygon) and negative on the left; beyond an end,
    the (positive) distance to that end.
    """
    ex, ey = bx - ax, by - ay
    len2 = ex**2 + ey**2
    u = fmin(fmax(((px - ax) * ex + (py - ay) * ey) / len2, 0.0), 1.0)
    dx, dy = px - (ax + u * ex), py - (ay + u * ey)
    # A floor of DISTANCE_FLOOR_MM keeps derivatives finite for a point on the segment.
    floor2 = DISTANCE_FLOOR_MM**2 if is_symbolic(dx, dy) else 0.0
    dist = sqrt(dx**2 + dy**2 + floor2)
    side = (px - ax) * ey - (py - ay) * ex  # cross(e, p - a) with sign: > 0 on the right
    interior = (u > 0.0) * (u < 1.0)
    # Inside the edge's span the signed distance is the (smooth, linear) line distance.
    # Beyond an end it is the positive distance to that end: for a convex polygon a point
    # whose closest feature is a vertex lies outside (the side of this edge's line says
    # nothing there: a point off a corner can be on the inner side of one edge's line).
    signed = where(interior, side / sqrt(len2), dist)
    return dist, u, signed


def segment_distances(px: Array, py: Array, vertices: Array) -> tuple[Array, Array]:
    """Distances and signed distances from one point to every edge of the polygon.

    For CasADi input the point is scalar and the results are (n, 1) columns; for numpy
    ``px, py`` may be arrays of shape (m,) and the results are (m, n).
    """
    x, y = _xy(vertices)
    if is_symbolic(px, py, vertices):
        return point_segment_distance(px, py, x, y, _next(x), _next(y))[::2]
    px = np.asarray(px, dtype=float)[..., None]
    py = np.asarray(py, dtype=float)[..., None]
    d, _, s = point_segment_distance(px, py, x, y, _next(x), _next(y))
    return d, s


def point_polygon_distance(points: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    """Unsigned distance (mm) from each of m points (m, 2) to the polygon boundary."""
    pts = np.atleast_2d(np.asarray(points, dtype=float))
    d, _ = segment_distances(pts[:, 0], pts[:, 1], vertices)
    return d.min(axis=1)


def _at_first_minimum(d: Array, *columns: Array) -> list[Array]:
    """The elements of ``columns`` at the first index where ``d`` is smallest (np.argmin's
    rule for ties). For CasADi, dot products with the indicator of that index: exact, as
    the other terms are zeros."""
    if not is_symbolic(d, *columns):
        i = int(np.argmin(d))
        return [col[i] for col in columns]
    is_min = d == ca.mmin(d)
    first = is_min * (ca.cumsum(is_min) == 1)
    return [ca.dot(first, col) for col in columns]


def points_in_polygon(points: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    """(n,) bool: which of ``points`` (n, 2) lie inside the simple polygon ``vertices``
    (k, 2), by the even-odd rule (ray casting along +x; a point on the boundary may fall
    either way)."""
    p = np.atleast_2d(np.asarray(points, dtype=float))
    v = np.asarray(vertices, dtype=float)
    x0, y0 = v[:, 0][None, :], v[:, 1][None, :]
    x1, y1 = np.roll(v[:, 0], -1)[None, :], np.roll(v[:, 1], -1)[None, :]
    px, py = p[:, 0][:, None], p[:, 1][:, None]
    straddles = (y0 > py) != (y1 > py)
    with np.errstate(divide="ignore", invalid="ignore"):
        x_cross = x0 + (py - y0) * (x1 - x0) / (y1 - y0)
    return np.count_nonzero(straddles & (px < x_cross), axis=1) % 2 == 1


def closest_boundary_point_xy(
    px: Array, py: Array, vertices: Array
) -> tuple[Array, Array, Array, Array, Array]:
    """Closest point (qx, qy) on a convex polygon's boundary to a point, the outward normal
    (nx, ny) there and the distance: numbers or CasADi scalars (the simulator's step).

    The normal is the unit vector from the closest point towards the point (at a vertex
    this is how a round probe sees the contact), flipped for a point inside; for a point
    on the boundary it is the edge normal.
    """
    x, y = _xy(vertices)
    xn, yn = _next(x), _next(y)
    d, u, s = point_segment_distance(px, py, x, y, xn, yn)
    ex, ey = xn - x, yn - y
    qx, qy, ex, ey = _at_first_minimum(d, x + u * ex, y + u * ey, ex, ey)
    dx, dy = px - qx, py - qy
    dist = hypot(dx, dy)
    on_boundary = dist <= 1e-12
    # outside a convex polygon iff on the outer side of some edge's line
    outward = where(_max(s) > 0, 1.0, -1.0)
    safe = where(on_boundary, 1.0, dist)
    length = hypot(ex, ey)
    nx = where(on_boundary, ey / length, dx / safe * outward)
    ny = where(on_boundary, -ex / length, dy / safe * outward)
    return qx, qy, nx, ny, dist


def closest_boundary_point(
    point: np.ndarray, vertices: np.ndarray
) -> tuple[np.ndarray, np.ndarray, float]:
    """:func:`closest_boundary_point_xy` of a numpy point (2,): (point, normal, distance)."""
    qx, qy, nx, ny, dist = closest_boundary_point_xy(point[0], point[1], vertices)
    return np.array([qx, qy]), np.array([nx, ny]), float(dist)


def softmin_closest_point(
    px: Array,
    py: Array,
    vertices: Array,
    temperature: Array,
    kind: str = "weighted",
) -> tuple[Array, Array, Array]:
    """Smooth data association of a point with a polygon's edges.

    Weights ``w = softmax(-d_i / temperature)`` over the point-to-segment distances d_i
    choose the closest edge smoothly. Returns (distance residual, nx, ny), where the normal
    is the ``w``-weighted edge normal and the distance residual is

    - ``weighted``: the ``w``-weighted signed edge distance. Never biased below the true
      minimum at ties (collinear midpoints, corners), smooth across an edge.
    - ``logsumexp``: ``-T log sum exp(-d_i/T)``, the classic softmin, biased low by up to
      ``T log k`` where k edges are equally close.

    Temperature in mm. Works on CasADi scalars (px, py) or numpy arrays of points.
    """
    d, s = segment_distances(px, py, vertices)
    nx, ny = edge_normals(vertices)
    if is_symbolic(px, py, vertices, temperature):
        z = -d / temperature
        lse = ca.logsumexp(z)
        w = ca.exp(z - lse)
        if kind == "logsumexp":
            dist = -temperature * lse
        else:
            dist = ca.dot(w, s)
        return dist, ca.dot(w, nx), ca.dot(w, ny)
    z = -d / temperature
    zmax = z.max(axis=-1, keepdims=True)
    e = np.exp(z - zmax)
    lse = np.log(e.sum(axis=-1, keepdims=True)) + zmax
    w = e / e.sum(axis=-1, keepdims=True)
    if kind == "logsumexp":
        dist = (-temperature * lse)[..., 0]
    else:
        dist = (w * s).sum(axis=-1)
    return dist, (w * nx).sum(axis=-1), (w * ny).sum(axis=-1)


def softmin_probe_contact(
    px: Array, py: Array, vertices: Array, temperature: Array
) -> tuple[Array, Array, Array, Array, Array]:
    """Where a round probe centred at p touches a polygon, smoothly: (signed distance, contact
    qx, qy, normal nx, ny), object frame.

    With ``w = softmax(-d_i / temperature)`` over the point-to-segment distances d_i (the
    association of :func:`softmin_closest_point`), the contact is the ``w``-weighted closest
    point of the segments, the distance the ``w``-weighted signed distance, and the normal
    the unit vector from the contact to p (flipped where p is inside): on an edge its
    normal, at a vertex the probe rolls around the direction from the vertex to the probe
    centre, as the simulator's contact (:func:`closest_boundary_point_xy`). CasADi scalars
    (px, py) or numpy arrays of points (results one per point)."""
    x, y = _xy(vertices)
    xn, yn = _next(x), _next(y)
    if is_symbolic(px, py, vertices, temperature):
        d, u, s = point_segment_distance(px, py, x, y, xn, yn)
        z = -d / temperature
        w = ca.exp(z - ca.logsumexp(z))
        dist = ca.dot(w, s)
        qx, qy = ca.dot(w, x + u * (xn - x)), ca.dot(w, y + u * (yn - y))
        floor2 = DISTANCE_FLOOR_MM**2
    else:
        px = np.asarray(px, dtype=float)
        py = np.asarray(py, dtype=float)
        d, u, s = point_segment_distance(px[..., None], py[..., None], x, y, xn, yn)
        z = -d / temperature
        e = np.exp(z - z.max(axis=-1, keepdims=True))
        w = e / e.sum(axis=-1, keepdims=True)
        dist = (w * s).sum(axis=-1)
        qx = (w * (x + u * (xn - x))).sum(axis=-1)
        qy = (w * (y + u * (yn - y))).sum(axis=-1)
        floor2 = 0.0
    dx, dy = px - qx, py - qy
    length = sqrt(dx**2 + dy**2 + floor2)
    side = where(dist < 0, -1.0, 1.0)
    return dist, qx, qy, side * dx / length, side * dy / length


def rotate(x: Array, y: Array, theta: Array) -> tuple[Array, Array]:
    """Rotate (x, y) by theta (rad) counter-clockwise."""
    c, s = cos(theta), sin(theta)
    return c * x - s * y, s * x + c * y


def to_world_xy(x: Array, y: Array, pose: Array) -> tuple[Array, Array]:
    """Object-frame coordinates to world for pose [x, y, theta]: R(theta) p + (x, y)."""
    wx, wy = rotate(x, y, pose[2])
    return wx + pose[0], wy + pose[1]


def to_object_xy(x: Array, y: Array, pose: Array) -> tuple[Array, Array]:
    """World coordinates to the object frame of pose [x, y, theta]."""
    return rotate(x - pose[0], y - pose[1], -pose[2])


def to_world(points: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """Object-frame points (m, 2) to world frame for pose [x, y, theta]: R(theta) p + (x, y)."""
    return np.column_stack(to_world_xy(points[:, 0], points[:, 1], pose))


def to_object(points: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """World-frame points (m, 2) to the object frame of pose [x, y, theta]."""
    return np.column_stack(to_object_xy(points[:, 0], points[:, 1], pose))


def ellipse_polygon(a: float, b: float, n: int) -> np.ndarray:
    """A counter-clockwise n-gon inscribed in the ellipse with semi-axes a, b (mm)."""
    phi = 2.0 * np.pi * np.arange(n) / n
    return np.column_stack([a * np.cos(phi), b * np.sin(phi)])


def regular_polygon(n: int, radius: float, phase: float = 0.0) -> np.ndarray:
    """A counter-clockwise regular n-gon of circumradius ``radius`` (mm)."""
    phi = phase + 2.0 * np.pi * np.arange(n) / n
    return np.column_stack([radius * np.cos(phi), radius * np.sin(phi)])


def convex_hull(points: np.ndarray) -> np.ndarray:
    """(H, 2) vertices of the convex hull of ``points`` (N, 2), counter-clockwise (Andrew's
    monotone chain, O(N log N); collinear points dropped; fewer than 3 distinct points are
    returned as they are)."""
    p = np.unique(np.asarray(points, dtype=float).reshape(-1, 2), axis=0)  # sorted by x, y
    if len(p) < 3:
        return p

    def chain(pts: np.ndarray) -> list[tuple[float, float]]:
        out: list[tuple[float, float]] = []
        for x, y in pts.tolist():
            while len(out) >= 2:
                (ax, ay), (bx, by) = out[-2], out[-1]
                if (bx - ax) * (y - ay) - (by - ay) * (x - ax) > 0:
                    break
                out.pop()
            out.append((x, y))
        return out

    lower, upper = chain(p), chain(p[::-1])
    return np.array(lower[:-1] + upper[:-1])


def point_set_diameter(points: np.ndarray, chunk: int = 512) -> float:
    """The largest distance between two of ``points`` (N, 2), mm: over the vertices of their
    convex hull, in chunks of rows (memory O(chunk x H), not O(N^2))."""
    h = convex_hull(points)
    if len(h) < 2:
        return 0.0
    best = 0.0
    for i in range(0, len(h), chunk):
        d = h[i : i + chunk, None, :] - h[None, :, :]
        best = max(best, float(np.max(np.sum(d**2, axis=-1))))
    return float(np.sqrt(best))

