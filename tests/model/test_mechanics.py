"""Tests of tactile_nlp.model.mechanics (limit surface, eq. 9, motion cone) against hand algebra."""

from __future__ import annotations

import inspect

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import dblquad

from tactile_nlp.model import mechanics as m
from tactile_nlp.model.geometry import polygon_centroid, regular_polygon

MU = 0.25
C_SQ = 100.0 / 6.0 * (np.sqrt(2.0) + np.log(1.0 + np.sqrt(2.0)))


def _c_dblquad(v: np.ndarray) -> float:
    """(1/A) integral |r - centroid| dA by adaptive quadrature over a triangle fan."""
    cen = np.array(polygon_centroid(v))
    total, area = 0.0, 0.0
    for a, b in zip(v, np.roll(v, -1, axis=0)):
        ea, eb = a - cen, b - cen
        jac = abs(ea[0] * eb[1] - ea[1] * eb[0])

        def f(t, s, ea=ea, eb=eb, jac=jac):
            return np.hypot(*(s * ea + t * eb)) * jac

        val, _ = dblquad(f, 0.0, 1.0, 0.0, lambda s: 1.0 - s, epsabs=1e-10, epsrel=1e-10)
        total += val
        area += 0.5 * jac
    return total / area


def _inv_mobility(rx, ry, vx, vy, c):
    """Force f whose contact-point velocity is v: v = (c^2 I + p p^T) f, p = (-ry, rx)."""
    p = np.array([-ry, rx])
    return np.linalg.solve(c**2 * np.eye(2) + np.outer(p, p), np.array([vx, vy]))


def _twist(res):
    return np.array([res.twist.vx, res.twist.vy, res.twist.omega], dtype=float)


# ----------------------------------------------------------------------------- limit surface


def test_c_square_closed_form(square):
    # mean distance from the centre of a unit square: (sqrt2 + ln(1 + sqrt2)) / 6
    assert C_SQ == pytest.approx(38.2598, abs=5e-5)
    assert m.limit_surface_c(square) == pytest.approx(C_SQ, rel=1e-13)


def test_c_disk():
    R = 30.0
    assert m.limit_surface_c(regular_polygon(2000, R)) == pytest.approx(2 * R / 3, rel=1e-4)


def test_c_equilateral_triangle_closed_form():
    # polar: (1/A) * 3 * integral_{-pi/3}^{pi/3} (h sec phi)^3 / 3 dphi, A = 3 sqrt3 h^2
    h = 10.0
    expect = h * (2.0 / 3.0 + np.log(2.0 + np.sqrt(3.0)) / (3.0 * np.sqrt(3.0)))
    tri = regular_polygon(3, 2 * h, 0.4)
    assert m.limit_surface_c(tri) == pytest.approx(expect, rel=1e-12)
    assert m.limit_surface_c_quadrature(tri) == pytest.approx(expect, rel=2e-3)
    assert _c_dblquad(tri) == pytest.approx(expect, rel=1e-9)


@pytest.mark.parametrize("polygon", ["pentagon", "ellipse", "square"], indirect=True)
def test_c_vs_independent_integrals(polygon):
    v = polygon
    c = m.limit_surface_c(v)
    assert c == pytest.approx(_c_dblquad(v), rel=1e-9)
    assert c == pytest.approx(m.limit_surface_c_quadrature(v), rel=2e-3)
    rng = np.random.default_rng(0)
    lo, hi = v.min(axis=0), v.max(axis=0)
    pts = rng.uniform(lo, hi, size=(400_000, 2))
    from matplotlib.path import Path

    r = np.hypot(*(pts[Path(v).contains_points(pts)] - polygon_centroid(v)).T)
    assert c == pytest.approx(r.mean(), rel=3 * r.std() / np.sqrt(r.size) / r.mean())


def test_c_invariance_and_casadi(pentagon):
    c0 = m.limit_surface_c(pentagon)
    th = 1.1
    rot = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    assert m.limit_surface_c(pentagon @ rot.T) == pytest.approx(c0, rel=1e-12)
    assert m.limit_surface_c(pentagon + [500.0, -300.0]) == pytest.approx(c0, rel=1e-10)
    assert m.limit_surface_c(np.roll(pentagon, 2, axis=0)) == pytest.approx(c0, rel=1e-12)
    V = ca.SX.sym("V", len(pentagon), 2)
    f = ca.Function("c", [V], [m.limit_surface_c(V)])
    assert float(f(pentagon)) == pytest.approx(c0, rel=1e-13)
    # scales linearly with size
    assert m.limit_surface_c(3 * pentagon) == pytest.approx(3 * c0, rel=1e-12)


# ----------------------------------------------------------------------------- eq. (9)


def test_sticking_twist_hand_values():
    # r = (3, -7), c = 5, vp = (2, 1.5): c^2 = 25, den = 25 + 9 + 49 = 83, rx ry = -21
    tw = m.sticking_twist(3.0, -7.0, 2.0, 1.5, 5.0)
    vx = (34 * 2.0 - 21 * 1.5) / 83  # (c^2 + rx^2) vpx + rx ry vpy
    vy = (-21 * 2.0 + 74 * 1.5) / 83  # rx ry vpx + (c^2 + ry^2) vpy
    assert tw.vx == pytest.approx(36.5 / 83, rel=1e-14) and vx == pytest.approx(36.5 / 83)
    assert tw.vy == pytest.approx(69.0 / 83, rel=1e-14) and vy == pytest.approx(69.0 / 83)
    assert tw.omega == pytest.approx((3 * 69.0 + 7 * 36.5) / 83 / 25, rel=1e-14)


def test_sticking_twist_vs_linear_solve():
    rng = np.random.default_rng(1)
    for _ in range(50):
        rx, ry, vpx, vpy = rng.normal(size=4) * [40, 25, 1, 1]
        c = rng.uniform(5, 60)
        tw = m.sticking_twist(rx, ry, vpx, vpy, c)
        f = _inv_mobility(rx, ry, vpx, vpy, c)
        assert np.allclose(
            [tw.vx, tw.vy, tw.omega], [c**2 * f[0], c**2 * f[1], rx * f[1] - ry * f[0]]
        )
        assert np.allclose(m.contact_point_velocity(rx, ry, tw), [vpx, vpy])


def test_push_through_centroid_is_translation():
    res = m.push_twist(0.0, -50.0, 0.0, -1.0, 0.0, 0.3, C_SQ, MU)
    assert np.allclose(_twist(res), [0, 0.3, 0], atol=1e-15) and res.sticking == 1
    phi = 0.7
    n = np.array([np.cos(phi), np.sin(phi)])
    r = 40.0 * n
    res = m.push_twist(*r, *n, *(-0.2 * n), 27.0, MU)
    assert np.allclose(_twist(res), [*(-0.2 * n), 0], atol=1e-15) and res.sticking == 1


def test_force_twist_limit_surface_relation():
    rx, ry, fx, fy, c = 12.0, -31.0, 0.4, 1.3, 22.0
    tw = m.force_twist(rx, ry, fx, fy, c)
    mom = rx * fy - ry * fx
    assert tw.vx / tw.omega == pytest.approx(c**2 * fx / mom)
    assert tw.vy / tw.omega == pytest.approx(c**2 * fy / mom)
    assert tw.omega == pytest.approx(mom)


# ----------------------------------------------------------------------------- motion cone


def _random_contacts(square, rng, k):
    """Contacts on the 100 mm square (edges and vertices) with outward normals."""
    out = []
    for _ in range(k):
        if rng.random() < 0.3:  # a vertex with a normal in its normal cone
            i = rng.integers(4)
            phi = rng.uniform(-np.pi / 4 + i * np.pi / 2, np.pi / 4 + i * np.pi / 2) - 3 * np.pi / 4
            out.append((square[i], np.array([np.cos(phi), np.sin(phi)])))
        else:
            i = rng.integers(4)
            a, b = square[i], square[(i + 1) % 4]
            e = b - a
            out.append((a + rng.random() * e, np.array([e[1], -e[0]]) / 100.0))
    return out


def test_motion_cone_edges_are_friction_cone_edges(square):
    rng = np.random.default_rng(2)
    for r, n in _random_contacts(square, rng, 40):
        (vrx, vry), (vlx, vly) = m.motion_cone(r[0], r[1], n[0], n[1], C_SQ, MU)
        for (vx, vy), sgn in (((vrx, vry), -1.0), ((vlx, vly), 1.0)):
            f = _inv_mobility(r[0], r[1], vx, vy, C_SQ)
            ang = np.arctan2(-n[0] * f[1] + n[1] * f[0], -n @ f)  # angle from -n to f
            assert ang == pytest.approx(sgn * np.arctan(MU), abs=1e-12)
        assert vrx * vly - vry * vlx > 0  # left is counter-clockwise from right


def test_push_twist_stick_inside_slide_outside(square):
    rng = np.random.default_rng(3)
    for r, n in _random_contacts(square, rng, 40):
        (vr, vl) = (np.array(e) for e in m.motion_cone(r[0], r[1], n[0], n[1], C_SQ, MU))
        a, b = rng.uniform(0.05, 1.0, size=2)
        vp = a * vr / np.hypot(*vr) + b * vl / np.hypot(*vl)
        assert vp @ n < 0
        res = m.push_twist(*r, *n, *vp, C_SQ, MU)
        assert res.sticking == 1
        assert np.allclose(m.contact_point_velocity(*r, res.twist), vp, atol=1e-14)
        # outside: rotate beyond each edge by a small angle
        for edge, sgn in ((vr, -1.0), (vl, 1.0)):
            phi = sgn * 0.05
            rot = np.array([[np.cos(phi), -np.sin(phi)], [np.sin(phi), np.cos(phi)]])
            vp = 0.3 * rot @ edge / np.hypot(*edge)
            if vp @ n >= 0:
                continue
            res = m.push_twist(*r, *n, *vp, C_SQ, MU)
            assert res.sticking == 0
            vo = np.array(m.contact_point_velocity(*r, res.twist))
            assert abs(vo[0] * edge[1] - vo[1] * edge[0]) < 1e-12 * np.hypot(*edge)
            assert vo @ edge > 0
            assert vo @ n == pytest.approx(vp @ n, abs=1e-14)


def test_push_twist_coulomb_random(square):
    """Every random push: contact normal velocity matched, the force obeys Coulomb friction,
    strictly inside the cone when sticking, on the edge opposing the slip when sliding."""
    rng = np.random.default_rng(4)
    counts = {0: 0, 1: 0}
    for r, n in _random_contacts(square, rng, 400):
        phi = rng.uniform(0, 2 * np.pi)
        vp = rng.uniform(0.01, 0.5) * np.array([np.cos(phi), np.sin(phi)])
        if vp @ n > 0:
            vp = -vp
        res = m.push_twist(*r, *n, *vp, C_SQ, MU)
        vo = np.array(m.contact_point_velocity(*r, res.twist))
        assert vo @ n == pytest.approx(vp @ n, abs=1e-13)
        f = _inv_mobility(*r, *vo, C_SQ)
        t = np.array([-n[1], n[0]])
        fn, ft = -(f @ n), f @ t
        assert fn > 0
        stick = int(res.sticking)
        counts[stick] += 1
        if stick:
            assert abs(ft) < MU * fn
            assert np.allclose(vo, vp, atol=1e-14)
        else:
            assert abs(ft) == pytest.approx(MU * fn, rel=1e-9)
            slip = (vp - vo) @ t
            assert abs((vp - vo) @ n) < 1e-13
            assert np.sign(slip) == np.sign(ft) and abs(slip) > 0
            # v_o is along the cone edge nearer to vp
            (vr, vl) = (np.array(e) for e in m.motion_cone(*r, *n, C_SQ, MU))
            ang = [np.arccos(vp @ e / np.hypot(*vp) / np.hypot(*e)) for e in (vr, vl)]
            near = (vr, vl)[int(np.argmin(ang))]
            assert abs(vo[0] * near[1] - vo[1] * near[0]) < 1e-12 * np.hypot(*near)
    assert counts[0] > 50 and counts[1] > 50


def test_mirror_symmetry_and_linearity(square):
    rng = np.random.default_rng(5)
    for r, n in _random_contacts(square, rng, 50):
        phi = rng.uniform(0, 2 * np.pi)
        vp = 0.2 * np.array([np.cos(phi), np.sin(phi)])
        if vp @ n > 0:
            vp = -vp
        tw = _twist(m.push_twist(*r, *n, *vp, C_SQ, MU))
        tw_m = _twist(m.push_twist(r[0], -r[1], n[0], -n[1], vp[0], -vp[1], C_SQ, MU))
        assert np.allclose(tw_m, tw * [1, -1, -1], atol=1e-14)
        for lam in (0.01, 3.0):
            res = m.push_twist(*r, *n, *(lam * vp), C_SQ, MU)
            assert np.allclose(_twist(res), lam * tw, rtol=1e-12, atol=1e-16)


def test_pulling_away_gives_zero_twist():
    res = m.push_twist(10.0, -50.0, 0.0, -1.0, 0.1, -0.2, C_SQ, MU)
    assert np.all(_twist(res) == 0) and res.sticking == 0
    res = m.push_twist(10.0, -50.0, 0.0, -1.0, 0.3, 0.0, C_SQ, MU)  # tangential: no push
    assert np.all(_twist(res) == 0) and res.sticking == 0


def test_no_support_friction_argument():
    assert "mu_s" not in inspect.signature(m.push_twist).parameters
    assert "mu_s" not in inspect.signature(m.sticking_twist).parameters


def test_vectorized_scalar_casadi_agree(square):
    rng = np.random.default_rng(6)
    cont = _random_contacts(square, rng, 60)
    r = np.array([c[0] for c in cont])
    n = np.array([c[1] for c in cont])
    phi = rng.uniform(0, 2 * np.pi, size=60)
    vp = 0.2 * np.column_stack([np.cos(phi), np.sin(phi)])
    vec = m.push_twist(r[:, 0], r[:, 1], n[:, 0], n[:, 1], vp[:, 0], vp[:, 1], C_SQ, MU)
    s = [ca.SX.sym(k) for k in ("rx", "ry", "nx", "ny", "vx", "vy", "c", "mu")]
    res = m.push_twist(*s)
    f = ca.Function("push", s, [*res.twist, res.sticking])
    for j in range(60):
        sc = m.push_twist(*r[j], *n[j], *vp[j], C_SQ, MU)
        cas = np.array([float(o) for o in f(*r[j], *n[j], *vp[j], C_SQ, MU)])
        vj = np.array([vec.twist.vx[j], vec.twist.vy[j], vec.twist.omega[j], vec.sticking[j]])
        sj = np.array([*_twist(sc), float(sc.sticking)])
        assert np.allclose(vj, sj, rtol=1e-14, atol=1e-16)
        assert np.allclose(cas, sj, rtol=1e-12, atol=1e-15)


def test_step_pose_and_half_angle():
    assert m.step_pose(1.0, 2.0, 0.5, m.Twist(0.1, -0.2, 0.01)) == pytest.approx((1.1, 1.8, 0.51))
    assert m.friction_cone_half_angle(1.0) == pytest.approx(np.pi / 4)
