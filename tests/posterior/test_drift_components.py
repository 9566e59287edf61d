"""tactile_nlp.posterior.robust_posterior's drift: which twist components a systematic motion
error is in, and the bands it adds, on a toy whose chain geometry is worked out by hand."""

from __future__ import annotations

import numpy as np

from tactile_nlp.posterior import robust_posterior as RP

T, V, OMEGA = 200, 1.0, 0.01  # knots; body speed mm per step; rotation rad per step


def _toy() -> tuple[np.ndarray, np.ndarray]:
    """(L0, rk) of an object that moves V along its own x axis and turns OMEGA every step,
    from theta 0, every pose (x, y, theta) observed directly (J = I, nothing absorbed, so
    M = L0). A drift of fraction d in a world twist component scales that component's
    steps; the pose errors, per unit d (hand-worked, first order):
    x twist: (sum_{s<t} V cos(OMEGA s), 0, 0); y twist: (0, sum_{s<t} V sin(OMEGA s), 0);
    theta twist: theta_t off by OMEGA t, so each later step turns by OMEGA s more:
    (-sum_{s<t} V OMEGA s sin(OMEGA s), sum_{s<t} V OMEGA s cos(OMEGA s), OMEGA t)."""
    s = np.arange(T)
    before = np.tril(np.ones((T, T)), -1)  # row t sums s < t
    cols = np.zeros((T, 3, 3))  # (knot, pose component, drift component)
    cols[:, 0, 0] = before @ (V * np.cos(OMEGA * s))
    cols[:, 1, 1] = before @ (V * np.sin(OMEGA * s))
    cols[:, 0, 2] = -before @ (V * OMEGA * s * np.sin(OMEGA * s))
    cols[:, 1, 2] = before @ (V * OMEGA * s * np.cos(OMEGA * s))
    cols[:, 2, 2] = OMEGA * s
    return cols.reshape(3 * T, 3), np.repeat(np.arange(T), 3)


def test_a_theta_drift_widens_x_and_y_by_the_chains_geometry_alone() -> None:
    L0, rk = _toy()
    rng = np.random.default_rng(0)
    true = 0.02  # theta's steps 2 % too large
    r = true * L0[:, 2] + 0.01 * rng.standard_normal(len(rk))  # 0.01 mm / rad white noise
    assert RP.drift_components(L0, r, rk, T) == [2]
    L, delta, fit = RP.chosen_drift(L0, L0, r, rk, T)
    assert delta[0] == delta[1] == 0.0
    d = delta[2]
    assert abs(d - true) < 0.001 * true  # the toy's noise moves it by far less
    var = np.sum(L ** 2, axis=1).reshape(T, 3)
    cols = L0.reshape(T, 3, 3)
    # x and y: exactly the theta drift's lever through the chain, d^2 times the hand sums
    np.testing.assert_allclose(var, (d * cols[:, :, 2]) ** 2, rtol=1e-12, atol=0.0)
    np.testing.assert_allclose(fit, d * L0[:, 2], rtol=1e-12)


def test_a_drift_of_the_x_steps_is_found_in_x_and_does_not_reach_theta() -> None:
    L0, rk = _toy()
    rng = np.random.default_rng(1)
    r = -0.03 * L0[:, 0] + 0.01 * rng.standard_normal(len(rk))
    assert RP.drift_components(L0, r, rk, T) == [0]
    L, delta, _ = RP.chosen_drift(L0, L0, r, rk, T)
    var = np.sum(L ** 2, axis=1).reshape(T, 3)
    assert abs(delta[0] + 0.03) < 0.001 and delta[1] == delta[2] == 0.0
    assert np.all(var[:, 1:] == 0.0) and np.all(var[1:, 0] > 0.0)


def test_white_noise_alone_chooses_no_component() -> None:
    L0, rk = _toy()
    r = 0.01 * np.random.default_rng(2).standard_normal(len(rk))
    assert RP.drift_components(L0, r, rk, T) == []


def test_the_bands_come_from_the_poses_columns_and_the_fit_from_the_residuals() -> None:
    """L0 (the drift's part in the poses) and M (its part in the residuals) differ where the
    estimate absorbs part of it: here M is L0 with one direction projected out. The bands
    are L0's theta column times |delta|, the fit M's."""
    L0, rk = _toy()
    rng = np.random.default_rng(3)
    u = rng.standard_normal(len(rk))
    u /= np.linalg.norm(u)
    M = L0 - np.outer(u, u @ L0)  # (I - u u^T) L0
    r = 0.02 * M[:, 2] + 0.01 * rng.standard_normal(len(rk))
    assert RP.drift_components(M, r, rk, T) == [2]
    L, delta, fit = RP.chosen_drift(L0, M, r, rk, T)
    d = delta[2]
    assert abs(d - 0.02) < 0.001 * 0.02
    np.testing.assert_allclose(L[:, 0], L0[:, 2] * abs(d), rtol=1e-12)
    np.testing.assert_allclose(fit, M[:, 2] * d, rtol=1e-12)
    assert not np.allclose(L[:, 0], M[:, 2] * abs(d), rtol=1e-3)


def _patterns(n: int, k: int, seed: int) -> np.ndarray:
    """k orthonormal random columns of n rows."""
    q, _ = np.linalg.qr(np.random.default_rng(seed).standard_normal((n, k)))
    return q


def test_a_drift_no_component_explains_alone_keeps_all_of_them() -> None:
    """Two nearly opposite columns (e1 +- eps e2 ... ) whose sum alone is in the residuals:
    each fitted alone explains almost nothing, together they fit it exactly, so no
    component passes its own test and all are fitted together."""
    n, T_ = 600, 200
    rk = np.repeat(np.arange(T_), 3)
    e = _patterns(n, 3, 4)
    eps = 0.05
    M = np.column_stack([e[:, 0] + eps * e[:, 1], -e[:, 0] + eps * e[:, 1], e[:, 2]])
    r = M @ np.array([1.0, 1.0, 0.0]) + 1e-4 * np.random.default_rng(5).standard_normal(n)
    assert RP.drift_components(M, r, rk, T_) == []
    L, delta, fit = RP.chosen_drift(M, M, r, rk, T_)
    np.testing.assert_allclose(delta, [1.0, 1.0, 0.0], atol=0.02)
    assert L.shape == (n, 3)


def test_no_drift_where_the_columns_are_not_independent() -> None:
    """Two equal columns and residuals that no component explains: all would be fitted
    together, and they have no full rank, so there is no drift (None)."""
    n, T_ = 600, 200
    rk = np.repeat(np.arange(T_), 3)
    e = _patterns(n, 2, 6)
    M = np.column_stack([e[:, 0], e[:, 0], e[:, 1]])
    r = 1e-3 * np.random.default_rng(7).standard_normal(n)
    assert RP.drift_components(M, r, rk, T_) == []
    assert RP.chosen_drift(M, M, r, rk, T_) is None
