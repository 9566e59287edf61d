"""Tests of tactile_nlp.model.geometry against hand values and independent computations."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from scipy.spatial import ConvexHull

from tactile_nlp.model import geometry as g

TRI = np.array([[0.0, 0.0], [4.0, 0.0], [0.0, 3.0]])  # 3-4-5 right triangle


def _fan(v: np.ndarray) -> tuple[float, np.ndarray]:
    """Area and centroid by a triangle fan from vertex 0 (independent of the shoelace)."""
    area, moment = 0.0, np.zeros(2)
    for i in range(1, len(v) - 1):
        a, b, c = v[0], v[i], v[i + 1]
        t = 0.5 * ((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]))
        area += t
        moment += t * (a + b + c) / 3.0
    return area, moment / area


def _dense_boundary(v: np.ndarray, per_edge: int) -> np.ndarray:
    s = np.linspace(0.0, 1.0, per_edge, endpoint=False)[:, None]
    return np.vstack([a + s * (b - a) for a, b in zip(v, np.roll(v, -1, axis=0))])


# ----------------------------------------------------------------------------- area, centroid


def test_hand_values(square):
    assert g.polygon_area(square) == pytest.approx(1e4)
    assert g.polygon_perimeter(square) == pytest.approx(400.0)
    assert np.allclose(g.polygon_centroid(square), (0.0, 0.0), atol=1e-12)
    assert g.polygon_area(TRI) == pytest.approx(6.0)
    assert g.polygon_perimeter(TRI) == pytest.approx(12.0)
    assert np.allclose(g.polygon_centroid(TRI), (4.0 / 3.0, 1.0))
    # clockwise order flips the sign of the area only
    assert g.polygon_area(TRI[::-1]) == pytest.approx(-6.0)
    assert np.allclose(g.polygon_centroid(TRI[::-1]), (4.0 / 3.0, 1.0))


@pytest.mark.parametrize("polygon", ["pentagon", "ellipse", "heptagon"], indirect=True)
def test_area_centroid_independent(polygon):
    v = polygon
    area, cen = _fan(v)
    assert g.polygon_area(v) == pytest.approx(area, rel=1e-12)
    assert g.polygon_area(v) == pytest.approx(ConvexHull(v).volume, rel=1e-12)
    assert g.polygon_perimeter(v) == pytest.approx(ConvexHull(v).area, rel=1e-12)
    assert np.allclose(g.polygon_centroid(v), cen, rtol=0, atol=1e-10)


def test_regular_polygon_and_ellipse_hand_values():
    n, r = 6, 10.0
    v = g.regular_polygon(n, r)
    assert g.polygon_area(v) == pytest.approx(0.5 * n * r**2 * np.sin(2 * np.pi / n))
    assert g.polygon_perimeter(v) == pytest.approx(n * 2 * r * np.sin(np.pi / n))
    e = g.ellipse_polygon(60, 40, 4000)
    assert g.polygon_area(e) == pytest.approx(np.pi * 60 * 40, rel=1e-5)
    assert g.polygon_area(e) > 0  # counter-clockwise


def test_casadi_matches_numpy(pentagon):
    n = len(pentagon)
    V = ca.SX.sym("V", n, 2)
    cx, cy = g.polygon_centroid(V)
    nx, ny = g.edge_normals(V)
    f = ca.Function("f", [V], [g.polygon_area(V), cx, cy, g.polygon_perimeter(V), nx, ny])
    out = [np.asarray(o).ravel() for o in f(pentagon)]
    nnx, nny = g.edge_normals(pentagon)
    expect = [
        [g.polygon_area(pentagon)],
        *[[c] for c in g.polygon_centroid(pentagon)],
        [g.polygon_perimeter(pentagon)],
        nnx,
        nny,
    ]
    for o, e in zip(out, expect):
        assert np.allclose(o, e, rtol=1e-13, atol=1e-12)


# ----------------------------------------------------------------------------- normals


@pytest.mark.parametrize("polygon", ["square", "pentagon", "ellipse"], indirect=True)
def test_edge_normals_outward_unit(polygon):
    v = polygon
    nx, ny = g.edge_normals(v)
    assert np.allclose(np.hypot(nx, ny), 1.0)
    a, b = v, np.roll(v, -1, axis=0)
    e = b - a
    assert np.allclose(nx * e[:, 0] + ny * e[:, 1], 0.0, atol=1e-12)  # perpendicular
    # outward: the centroid lies on the negative side of every edge line
    cen = np.array(g.polygon_centroid(v))
    mid = 0.5 * (a + b)
    assert np.all(nx * (mid[:, 0] - cen[0]) + ny * (mid[:, 1] - cen[1]) > 0)


def test_square_normals_hand(square):
    nx, ny = g.edge_normals(square)
    assert np.allclose(np.column_stack([nx, ny]), [[0, -1], [1, 0], [0, 1], [-1, 0]])


# ----------------------------------------------------------------------------- distances


@pytest.mark.parametrize(
    "p, dist, u, signed",
    [
        ((3.0, -4.0), 4.0, 0.3, 4.0),  # interior, right of a->b (outside a CCW polygon)
        ((3.0, 4.0), 4.0, 0.3, -4.0),  # interior, left (inside)
        ((-3.0, -4.0), 5.0, 0.0, 5.0),  # beyond a
        ((-3.0, 4.0), 5.0, 0.0, 5.0),  # beyond an end: positive whatever the side
        ((13.0, -4.0), 5.0, 1.0, 5.0),  # beyond b
        ((13.0, 4.0), 5.0, 1.0, 5.0),
        ((7.5, 0.0), 0.0, 0.75, 0.0),  # on the segment
    ],
)
def test_point_segment_distance(p, dist, u, signed):
    d, uu, s = g.point_segment_distance(p[0], p[1], 0.0, 0.0, 10.0, 0.0)
    assert d == pytest.approx(dist, abs=1e-12)
    assert uu == pytest.approx(u, abs=1e-12)
    assert s == pytest.approx(signed, abs=1e-12)


def test_signed_positive_outside_ccw_polygon(pentagon):
    rng = np.random.default_rng(1)
    pts = rng.uniform(-30, 120, size=(400, 2))
    d, s = g.segment_distances(pts[:, 0], pts[:, 1], pentagon)
    i = np.argmin(d, axis=1)
    s_min = s[np.arange(len(pts)), i]
    from matplotlib.path import Path

    inside = Path(pentagon).contains_points(pts)
    assert np.all(s_min[inside] < 0) and np.all(s_min[~inside] > 0)
    assert np.allclose(np.abs(s_min), d.min(axis=1))


def test_point_polygon_distance_vs_dense_sampling(pentagon):
    rng = np.random.default_rng(2)
    pts = rng.uniform(-40, 130, size=(60, 2))
    dense = _dense_boundary(pentagon, 20000)  # spacing < 5e-3 mm
    brute = np.min(np.hypot(*(pts[:, None, :] - dense[None]).transpose(2, 0, 1)), axis=1)
    d = g.point_polygon_distance(pts, pentagon)
    assert np.all(d <= brute + 1e-12)
    assert np.allclose(d, brute, atol=1e-4)


def test_closest_boundary_point_edge_and_vertex(square):
    q, n, d = g.closest_boundary_point(np.array([10.0, -60.0]), square)
    assert np.allclose(q, [10, -50]) and np.allclose(n, [0, -1]) and d == pytest.approx(10)
    p = np.array([60.0, -70.0])
    q, n, d = g.closest_boundary_point(p, square)
    assert np.allclose(q, [50, -50])
    assert np.allclose(n, (p - q) / np.hypot(10, 20))
    assert d == pytest.approx(np.hypot(10, 20))
    # a point on the boundary gets the edge normal
    q, n, d = g.closest_boundary_point(np.array([50.0, 20.0]), square)
    assert np.allclose(q, [50, 20]) and np.allclose(n, [1, 0]) and d == 0


# ----------------------------------------------------------------------------- softmin


def test_softmin_on_edge(square):
    # exact up to exp(-40 / T) from the next-nearest edge, 40 mm away
    for T in (0.25, 0.5, 1.0):
        dist, nx, ny = g.softmin_closest_point(np.array([10.0]), np.array([-50.0]), square, T)
        assert abs(dist[0]) < 1e-12
        assert np.allclose([nx[0], ny[0]], [0, -1], atol=1e-12)


def test_softmin_temperature_to_zero(pentagon):
    rng = np.random.default_rng(3)
    pts = rng.uniform(-30, 120, size=(200, 2))
    d, s = g.segment_distances(pts[:, 0], pts[:, 1], pentagon)
    i = np.argmin(d, axis=1)
    dmin = d.min(axis=1)
    smin = s[np.arange(len(pts)), i]
    errs_w, errs_l = [], []
    for T in (1.0, 0.1, 1e-3):
        w, _, _ = g.softmin_closest_point(pts[:, 0], pts[:, 1], pentagon, T)
        lse, _, _ = g.softmin_closest_point(pts[:, 0], pts[:, 1], pentagon, T, kind="logsumexp")
        assert np.all(lse <= dmin + 1e-12) and np.all(lse >= dmin - T * np.log(5) - 1e-12)
        errs_w.append(np.abs(w - smin).max())
        errs_l.append(np.abs(lse - dmin).max())
    assert errs_l[-1] < 1e-2 and errs_l[0] > errs_l[1] > errs_l[2]
    assert errs_w[-1] < 1e-3 and errs_w[0] >= errs_w[2]
    # weighted: exact away from ties; at T = 1e-3 only near-ties contribute
    w, _, _ = g.softmin_closest_point(pts[:, 0], pts[:, 1], pentagon, 1e-3)
    gap = np.sort(d, axis=1)[:, 1] - dmin
    clear = gap > 0.1
    assert clear.sum() > 100
    assert np.allclose(w[clear], smin[clear], atol=1e-12)


def test_softmin_bias_at_ties(square):
    T = 0.5
    # outside the corner (50, 50), equidistant from the right and top edges
    p = (57.0, 57.0)
    dtrue = 7.0 * np.sqrt(2)
    w, nx, ny = g.softmin_closest_point(np.array([p[0]]), np.array([p[1]]), square, T)
    lse, _, _ = g.softmin_closest_point(np.array([p[0]]), np.array([p[1]]), square, T, "logsumexp")
    assert lse[0] == pytest.approx(dtrue - T * np.log(2), abs=1e-9)
    assert w[0] >= dtrue - 1e-12 and w[0] == pytest.approx(dtrue, abs=1e-9)
    assert np.allclose([nx[0], ny[0]], [0.5, 0.5], atol=1e-9)
    # collinear split edge: a point below the split vertex is equidistant from both halves
    split = np.array([[-50.0, -50.0], [0.0, -50.0], [50.0, -50.0], [50.0, 50.0], [-50.0, 50.0]])
    w, nx, ny = g.softmin_closest_point(np.array([0.0]), np.array([-60.0]), split, T)
    lse, _, _ = g.softmin_closest_point(np.array([0.0]), np.array([-60.0]), split, T, "logsumexp")
    assert lse[0] == pytest.approx(10.0 - T * np.log(2), abs=1e-9)
    assert w[0] == pytest.approx(10.0, abs=1e-12)
    assert np.allclose([nx[0], ny[0]], [0, -1], atol=1e-12)
    # the square's centre: 4 equal distances
    lse, _, _ = g.softmin_closest_point(np.array([0.0]), np.array([0.0]), square, T, "logsumexp")
    assert lse[0] == pytest.approx(50.0 - T * np.log(4), abs=1e-9)


@pytest.mark.parametrize("kind", ["weighted", "logsumexp"])
def test_softmin_casadi_matches_numpy(pentagon, kind):
    px, py, T = ca.SX.sym("px"), ca.SX.sym("py"), ca.SX.sym("T")
    V = ca.SX.sym("V", len(pentagon), 2)
    f = ca.Function("f", [px, py, V, T], list(g.softmin_closest_point(px, py, V, T, kind)))
    fdm = ca.Function(
        "fdm", [px, py, T], list(g.softmin_closest_point(px, py, ca.DM(pentagon), T, kind))
    )
    rng = np.random.default_rng(4)
    pts = rng.uniform(-30, 120, size=(30, 2))
    for T_ in (0.3, 2.0):
        ref = g.softmin_closest_point(pts[:, 0], pts[:, 1], pentagon, T_, kind)
        for j, (x, y) in enumerate(pts):
            for fun, args in ((f, (x, y, pentagon, T_)), (fdm, (x, y, T_))):
                out = [float(o) for o in fun(*args)]
                assert np.allclose(out, [r[j] for r in ref], rtol=1e-12, atol=1e-12)


# ----------------------------------------------------------------------------- frames


def test_frames_inverse_and_hand():
    rng = np.random.default_rng(5)
    pts = rng.normal(size=(20, 2)) * 40
    pose = np.array([12.0, -7.0, 0.7])
    w = g.to_world(pts, pose)
    c, s = np.cos(0.7), np.sin(0.7)
    assert np.allclose(w, pts @ np.array([[c, s], [-s, c]]) + pose[:2])
    assert np.allclose(g.to_object(w, pose), pts)
    assert np.allclose(g.to_world(g.to_object(pts, pose), pose), pts)
    assert np.allclose(g.to_world(np.array([[1.0, 0.0]]), np.array([0, 0, np.pi / 2])), [[0, 1]])


def test_points_in_polygon_by_the_even_odd_rule(square):
    pts = np.array([[0.0, 0.0], [49.0, -49.0], [51.0, 0.0], [0.0, 60.0], [-50.5, 10.0]])
    np.testing.assert_array_equal(g.points_in_polygon(pts, square),
                                  [True, True, False, False, False])
    notch = np.array([[0, 0], [4, 0], [4, 4], [2, 1], [0, 4]], dtype=float)  # non-convex
    np.testing.assert_array_equal(g.points_in_polygon([[2.0, 3.0], [1.0, 1.0]], notch),
                                  [False, True])


def test_reflex_vertices_by_hand(square):
    from tactile_nlp.model.geometry import ellipse_polygon, reflex_vertices

    assert list(reflex_vertices(square)) == []
    assert list(reflex_vertices(ellipse_polygon(60, 40, 64))) == []
    ell = np.array([[0, 0], [100, 0], [100, 40], [40, 40], [40, 100], [0, 100]], float)
    assert list(reflex_vertices(ell)) == [3]  # the inner corner of the L
    straight = np.array([[0, 0], [50, 0], [100, 0], [100, 100], [0, 100]], float)
    assert list(reflex_vertices(straight)) == []  # a straight-through vertex is not reflex


@pytest.mark.parametrize(("vertices", "pairs"), [
    ([[-50, -50], [50, -50], [50, 50], [-50, 50]], []),
    ([[0, 0], [100, 0], [100, 40], [40, 40], [40, 100], [0, 100]], []),  # simple, not convex
    ([[0, 0], [100, 100], [100, 0], [0, 100]], [(0, 2)]),  # bow-tie: edges 0 and 2 cross
    ([[0, 0], [100, 60], [100, 0], [0, 80]], [(0, 2)]),  # asymmetric bow-tie
    ([[0, 0], [100, 0], [50, 50], [100, 100], [0, 100], [50, 50]],  # touches itself at [2]
     [(1, 4), (1, 5), (2, 4), (2, 5)]),
    ([[0, 0], [100, 0], [100, 100], [100, 50], [0, 100]], [(1, 2), (1, 3)]),  # a spike
    ([[0, 0], [60, 0], [60, 60], [30, -10], [0, 60]], [(0, 2), (0, 3)]),  # a vertex crosses
])
def test_self_intersections_by_hand(vertices, pairs):
    from tactile_nlp.model.geometry import polygon_self_intersections

    assert polygon_self_intersections(np.array(vertices, float)) == pairs


def test_convex_hull_and_diameter_against_brute_force():
    """The hull's vertices are points of the set, the set lies inside it, and the diameter
    equals the pairwise maximum (brute force on a small set); a line and a point too."""
    from tactile_nlp.model.geometry import convex_hull, point_set_diameter

    rng = np.random.default_rng(3)
    pts = rng.normal(size=(300, 2)) * [40.0, 15.0]
    h = convex_hull(pts)
    assert all(any(np.allclose(v, q) for q in pts) for v in h)
    edges = np.roll(h, -1, axis=0) - h
    rel = pts[:, None, :] - h[None, :, :]
    cross = edges[None, :, 0] * rel[:, :, 1] - edges[None, :, 1] * rel[:, :, 0]
    assert np.all(cross >= -1e-9)  # counter-clockwise, every point inside
    brute = np.sqrt(np.max(np.sum((pts[:, None] - pts[None]) ** 2, axis=-1)))
    assert point_set_diameter(pts, chunk=7) == pytest.approx(brute, rel=1e-12)
    line = np.column_stack([np.linspace(0, 10, 50), np.zeros(50)])
    assert point_set_diameter(line) == pytest.approx(10.0)
    assert point_set_diameter(np.zeros((5, 2))) == 0.0
