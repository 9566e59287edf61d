"""The limit-surface extensions of benchmarks/real_limit_surface.py: the general-H pushing model
reduces to mechanics.push_twist; a centre-of-friction offset by hand; the fit recovers a known
offset and a known mass from simulated intervals (so the study's scattered real offsets are
not a fitter failure)."""

from __future__ import annotations

import numpy as np
import pytest

from tactile_nlp.bench import limit_surface as ls
from tactile_nlp.model.mechanics import push_twist


def test_general_h_with_the_isotropic_surface_is_todays_pushing_model():
    rng = np.random.default_rng(0)
    c, mu = 20.0, 0.4
    H = np.diag([c * c, c * c, 1.0])
    for _ in range(300):
        r, n, vp = rng.normal(size=2) * 30, rng.normal(size=2), rng.normal(size=2)
        n /= np.linalg.norm(n)
        got = ls.push_twist_h(H, r, n, vp, mu)
        want = push_twist(r[0], r[1], n[0], n[1], vp[0], vp[1], c, mu).twist
        assert np.allclose(got, np.array(want), atol=1e-9)


def test_cof_offset_by_hand():
    p = ls.P0.copy()
    p[0] = 0.0  # c = c0
    p[1], p[2] = 3.0, -2.0  # o = (3, -2) mm
    H = ls.hmat(p, 10.0)
    # a pure moment turns the object about o: the centroid moves omega k x (0 - o) = (o_y, -o_x)
    assert np.allclose(H @ [0.0, 0.0, 1.0], [-2.0, -3.0, 1.0])
    # a force through o translates it along the force: (c^2 f, 0)
    f = np.array([0.6, -0.8])
    w = [f[0], f[1], 3.0 * f[1] - (-2.0) * f[0]]
    assert np.allclose(H @ w, [60.0, -80.0, 0.0])
    # no offset: today's diag(c^2, c^2, 1)
    assert np.allclose(ls.hmat(ls.P0 * 0, 10.0), np.diag([100.0, 100.0, 1.0]))


def _simulated(p_true: np.ndarray, m: int = 60, seed: int = 1) -> dict:
    """Intervals of a simulated push: contacts on a 40 mm circle, forces within 30 deg of
    the inward normal, twists lambda H w (+ 1 % noise), accelerations at random."""
    rng = np.random.default_rng(seed)
    a = rng.uniform(-0.6, 0.6, m) + np.pi
    r = 40.0 * np.column_stack([np.cos(a), np.sin(a)])
    b = a + np.pi + rng.uniform(-0.5, 0.5, m)
    f = 3.0 * np.column_stack([np.cos(b), np.sin(b)])
    iv = {"r": r, "f": {0: f}, "th": rng.uniform(-1, 1, m), "c0": 30.0,
          "acc": rng.normal(size=(m, 3)) * [0.5, 0.5, 2e-3],
          "V": np.zeros((m, 3)), "n": -r / 40.0, "vp": np.zeros((m, 2))}
    P = ls.predicted(p_true, iv)
    lam = rng.uniform(0.5, 1.5, m) / np.max(np.abs(P[:, :2]))
    iv["V"] = lam[:, None] * P * (1 + 0.01 * rng.normal(size=(m, 3)))
    return iv


def test_fit_recovers_a_known_cof_offset():
    p_true = ls.P0.copy()
    p_true[0], p_true[1], p_true[2] = np.log(0.9), 6.0, -4.0
    iv = _simulated(p_true)
    today = ls.scores(ls.P0, iv)["angle"]
    p = ls.fit(iv, ls.MODELS["(a) COF offset"])
    assert p[1] == pytest.approx(6.0, abs=0.5) and p[2] == pytest.approx(-4.0, abs=0.5)
    assert np.exp(p[0]) == pytest.approx(0.9, rel=0.03)
    assert today > 3.0 and ls.scores(p, iv)["angle"] < 0.5


def test_fit_recovers_a_known_mass():
    p_true = ls.P0.copy()
    p_true[9] = 1.2
    iv = _simulated(p_true, seed=2)
    p = ls.fit(iv, ls.MODELS["(i) inertia"])
    assert p[9] == pytest.approx(1.2, rel=0.05)
