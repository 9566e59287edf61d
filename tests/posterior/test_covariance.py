"""tactile_nlp.posterior.covariance: the constrained Gauss-Newton covariance against closed forms, a
Monte Carlo of the exactly solved linear problem, and dense references."""

from __future__ import annotations

import numpy as np
import pytest

from tactile_nlp.posterior.chain_linalg import Sparse, block_tridiagonal_inverse
from tactile_nlp.posterior.covariance import (
    BandedCovariance,
    DenseCovariance,
    Linearization,
    NullspaceCovariance,
    arrow_basis,
    chain_noise_by_knot,
    helmert,
    reduced_inverse,
    tangent_space,
)


def _kkt_covariance(J: np.ndarray, A: np.ndarray, s2: float) -> np.ndarray:
    """s^2 times the upper-left block of the inverse KKT matrix [[J^T J, A^T], [A, 0]]."""
    n, c = J.shape[1], A.shape[0]
    K = np.block([[J.T @ J, A.T], [A, np.zeros((c, c))]])
    return s2 * np.linalg.inv(K)[:n, :n]


def _chain_toy(rng: np.random.Generator, T: int = 6, n_arrow: int = 4, m_per_knot: int = 4):
    """A linear problem shaped like the NLP: arrow variables s (first), poses q_t (3 each);
    constraints q_t+1 = F_t q_t + B_t s (the chain) and sum(s) = 0 (the gauge); residuals
    observe each pose with the arrow, and the arrow alone."""
    n = n_arrow + 3 * T
    poses = n_arrow + np.arange(3 * T).reshape(T, 3)
    rows = []
    A = np.zeros((3 * (T - 1) + 1, n))
    for t in range(T - 1):
        F = np.eye(3) + 0.1 * rng.standard_normal((3, 3))
        Bt = 0.2 * rng.standard_normal((3, n_arrow))
        r = slice(3 * t, 3 * t + 3)
        A[r, poses[t + 1]] = np.eye(3)
        A[r, poses[t]] = -F
        A[r, :n_arrow] = -Bt
    A[-1, :n_arrow] = 1.0
    for t in range(T):
        blk = np.zeros((m_per_knot, n))
        blk[:, poses[t]] = rng.standard_normal((m_per_knot, 3))
        blk[:, :n_arrow] = rng.standard_normal((m_per_knot, n_arrow))
        rows.append(blk)
    arrow_obs = np.zeros((n_arrow, n))
    arrow_obs[:, :n_arrow] = np.eye(n_arrow)
    rows.append(arrow_obs)
    J = np.vstack(rows)
    groups = {"obs": slice(0, m_per_knot * T), "prior": slice(m_per_knot * T, J.shape[0])}
    free = np.ones(n, dtype=bool)
    free[poses[0, 2]] = False  # a gauge: theta of the first knot fixed
    lin = Linearization(Sparse.from_dense(J), np.zeros(J.shape[0]), Sparse.from_dense(A), free,
                        groups, poses)
    return lin, J, A


def test_linear_toy_with_equality_constraint_matches_the_closed_form() -> None:
    """min ||y - J x||^2 s.t. a^T x = 0, noise s^2 I: Cov = s^2 Z (Z^T J^T J Z)^-1 Z^T, the
    upper-left block of the inverse KKT matrix; dense and null-space methods give it."""
    rng = np.random.default_rng(0)
    J = rng.standard_normal((12, 5))
    A = rng.standard_normal((1, 5))
    lin = Linearization(Sparse.from_dense(J), np.zeros(12), Sparse.from_dense(A),
                        np.ones(5, dtype=bool), {"all": slice(0, 12)}, np.zeros((0, 3), int))
    s2 = 0.7
    ref = _kkt_covariance(J, A, s2)
    dense = DenseCovariance.build(lin, s2 * np.eye(12))
    np.testing.assert_allclose(dense.C, ref, atol=1e-12)
    tangent = tangent_space(lin)
    JZ = J @ tangent.Z
    ns = NullspaceCovariance.build(lin, tangent, JZ, s2 * JZ.T @ JZ)
    np.testing.assert_allclose(ns.block(np.arange(5)), ref, atol=1e-12)
    assert abs((A @ ns.block(np.arange(5)) @ A.T).item()) < 1e-12  # none along the constraint


def test_chain_toy_nullspace_equals_kkt_and_has_no_variance_along_the_gauge() -> None:
    rng = np.random.default_rng(1)
    lin, J, A = _chain_toy(rng)
    tangent = tangent_space(lin)
    assert tangent.Z.shape[1] == 4 - 1 + 2  # arrow minus its constraint, x0 and y0
    np.testing.assert_allclose(A @ tangent.Z, 0.0, atol=1e-12)
    np.testing.assert_allclose(tangent.Z.T @ tangent.Z, np.eye(tangent.Z.shape[1]), atol=1e-12)
    JZ = J @ tangent.Z
    ns = NullspaceCovariance.build(lin, tangent, JZ, JZ.T @ JZ)
    f = np.flatnonzero(lin.free)
    ref = _kkt_covariance(J[:, f], A[:, f], 1.0)
    C = ns.block(np.arange(lin.n))
    np.testing.assert_allclose(C[np.ix_(f, f)], ref, atol=1e-10)
    theta0 = lin.poses[0, 2]
    assert np.all(C[theta0] == 0.0)  # a fixed variable has no variance
    np.testing.assert_allclose(A @ C @ A.T, 0.0, atol=1e-10)  # none across the constraints
    np.testing.assert_allclose(ns.pose_blocks(), C[lin.poses[:, :, None], lin.poses[:, None, :]],
                               atol=1e-12)


def test_sandwich_and_constraint_noise_match_a_monte_carlo_of_the_exact_solution() -> None:
    """The covariance with residual noise of two groups and noise on the chain constraints
    against the spread of the exactly solved linear problem over many noise draws."""
    rng = np.random.default_rng(2)
    lin, J, A = _chain_toy(rng, T=5)
    f = np.flatnonzero(lin.free)
    m, c = J.shape[0], A.shape[0]
    sd_rows = np.where(np.arange(m) < lin.groups["obs"].stop, 0.3, 1.5)
    noise = np.zeros((len(lin.poses), 3, 3))  # constraint noise of the rows pivoting on knot t
    L = 0.05 * rng.standard_normal((len(lin.poses), 3, 3))
    noise[1:] = (L @ np.swapaxes(L, 1, 2))[1:]
    cons = np.zeros((c, c))
    for t in range(1, len(lin.poses)):
        cons[3 * (t - 1):3 * t, 3 * (t - 1):3 * t] = noise[t]
    tangent = tangent_space(lin)
    JZ = J @ tangent.Z
    meat = JZ.T @ (sd_rows[:, None] ** 2 * JZ)
    ns = NullspaceCovariance.build(lin, tangent, JZ, meat, noise)
    dense = DenseCovariance.build(lin, np.diag(sd_rows**2), cons)
    C = ns.block(np.arange(lin.n))
    np.testing.assert_allclose(C, dense.C, atol=1e-12)
    Z = tangent.Z  # the tangent coordinates u = Z^T dx
    np.testing.assert_allclose(ns.tangent_cov(), Z.T @ C @ Z, atol=1e-12)
    np.testing.assert_allclose(ns.pose_blocks(), dense.pose_blocks(), atol=1e-12)
    # Monte Carlo: y = eps, n ~ N(0, cons); solve min ||J x - eps||^2 s.t. A x = -n exactly
    K = np.block([[J[:, f].T @ J[:, f], A[:, f].T], [A[:, f], np.zeros((c, c))]])
    Kinv = np.linalg.inv(K)
    draws = 20000
    eps = rng.standard_normal((draws, m)) * sd_rows
    n = rng.multivariate_normal(np.zeros(c), cons + 1e-300 * np.eye(c), size=draws,
                                method="cholesky")
    rhs = np.hstack([eps @ J[:, f], -n])
    x = (rhs @ Kinv.T)[:, :len(f)]
    emp = np.cov(x.T)
    rel = np.abs(emp - C[np.ix_(f, f)]) / np.sqrt(np.outer(np.diag(emp), np.diag(emp)))
    assert rel.max() < 0.05  # 20,000 draws: correlations to a few percent


def test_helmert_variance_components_are_unbiased_on_a_linear_toy() -> None:
    """Two residual groups with noise std 0.5 and 1.5 and fixed (non-optimal) weights: the
    mean of Helmert's estimates over many draws is the truth (the mean square of each group
    is not: it also holds the other group's noise and the fitted dimensions)."""
    rng = np.random.default_rng(3)
    J = rng.standard_normal((60, 4))
    Z = np.linalg.qr(rng.standard_normal((4, 3)))[0]
    JZ = J @ Z
    groups = {"a": slice(0, 40), "b": slice(40, 60)}
    sd = np.r_[np.full(40, 0.5), np.full(20, 1.5)]
    K = reduced_inverse(JZ)
    P = np.eye(60) - JZ @ K @ JZ.T
    normals = {g: JZ[s].T @ JZ[s] for g, s in groups.items()}
    est, naive = [], []
    for _ in range(4000):
        r = P @ (sd * rng.standard_normal(60))
        sq = {g: float(r[s] @ r[s]) for g, s in groups.items()}
        est.append(helmert(normals, sq, {"a": 40, "b": 20}, K))
        naive.append(sq["b"] / 20)
    assert np.mean([e["a"] for e in est]) == pytest.approx(0.25, rel=0.03)
    assert np.mean([e["b"] for e in est]) == pytest.approx(2.25, rel=0.03)
    assert np.mean(naive) < 0.96 * 2.25  # the fitted dimensions take their share
    # a group whose equations give no positive value falls back to r^T r / (m - tr(K N))
    out = helmert(normals, {"a": 1.0, "b": 500.0}, {"a": 40, "b": 20}, K)
    assert out["a"] == pytest.approx(1.0 / (40 - np.trace(K @ normals["a"])))


def test_reduced_inverse_refuses_unidentified_directions() -> None:
    JZ = np.array([[1.0, 0.0], [0.0, 0.0], [2.0, 0.0]])
    with pytest.raises(ValueError, match="1 of 2 directions"):
        reduced_inverse(JZ)


def test_chain_noise_is_placed_by_pivot_knot_and_component() -> None:
    rng = np.random.default_rng(5)
    lin, J, A = _chain_toy(rng, T=4)
    chain = tangent_space(lin).chain
    rows = np.array([[0, 1, 2], [6, 7, 8]])  # the constraints into knots 1 and 3
    cov = np.stack([np.diag([1.0, 2.0, 3.0]), 4.0 * np.eye(3)])
    out = chain_noise_by_knot(lin, chain, rows, cov)
    np.testing.assert_allclose(out[1], np.diag([1.0, 2.0, 3.0]))
    np.testing.assert_allclose(out[3], 4.0 * np.eye(3))
    assert not out[0].any() and not out[2].any()
    with pytest.raises(ValueError, match="no chain row"):
        chain_noise_by_knot(lin, chain, np.array([[A.shape[0] - 1]]), np.ones((1, 1, 1)))


def test_block_tridiagonal_inverse_and_banded_covariance_against_dense() -> None:
    rng = np.random.default_rng(6)
    T, a = 7, 3
    n = a + 3 * T
    poses = a + np.arange(3 * T).reshape(T, 3)
    rows = []
    for t in range(T):  # observations of a pose with the arrow; links of consecutive poses
        blk = np.zeros((4, n))
        blk[:, poses[t]] = rng.standard_normal((4, 3))
        blk[:, :a] = rng.standard_normal((4, a))
        rows.append(blk)
        if t:
            link = np.zeros((3, n))
            link[:, poses[t]] = np.eye(3)
            link[:, poses[t - 1]] = -np.eye(3) - 0.1 * rng.standard_normal((3, 3))
            rows.append(link)
    J = np.vstack(rows)
    w = rng.uniform(0.5, 2.0, len(J))
    A = np.zeros((1, n))
    A[0, :a] = 1.0
    free = np.ones(n, dtype=bool)
    free[poses[0, 2]] = False
    lin = Linearization(Sparse.from_dense(J), np.zeros(len(J)), Sparse.from_dense(A), free,
                        {"all": slice(0, len(J))}, poses)
    H = J.T @ (w[:, None] * J)
    Hp = H[np.ix_(poses.ravel(), poses.ravel())].reshape(T, 3, T, 3)
    Sd, solve = block_tridiagonal_inverse(Hp[range(T), :, range(T), :],
                                          Hp[range(T - 1), :, range(1, T), :])
    Hinv = np.linalg.inv(H[np.ix_(poses.ravel(), poses.ravel())]).reshape(T, 3, T, 3)
    np.testing.assert_allclose(Sd, Hinv[range(T), :, range(T), :], rtol=1e-9)
    X = rng.standard_normal((T, 3, 2))
    np.testing.assert_allclose(solve(X).reshape(-1, 2),
                               Hinv.reshape(3 * T, 3 * T) @ X.reshape(-1, 2), rtol=1e-9)
    Za = arrow_basis(lin, np.zeros(0, dtype=int))
    banded = BandedCovariance.build(lin, w, Za)
    f = np.flatnonzero(free)
    Zf = np.linalg.svd(A[:, f])[2][1:].T
    Z = np.zeros((n, len(f) - 1))
    Z[f] = Zf
    ref = Z @ np.linalg.inv(Z.T @ H @ Z) @ Z.T
    np.testing.assert_allclose(banded.pose_blocks(), ref[poses[:, :, None], poses[:, None, :]],
                               atol=1e-10)
    idx = np.r_[0, 1, 2, poses[3]]
    np.testing.assert_allclose(banded.block(idx), ref[np.ix_(idx, idx)], atol=1e-10)
    with pytest.raises(NotImplementedError):
        banded.block(np.r_[poses[1], poses[2]])


def test_the_stacked_inner_product_with_and_without_columns():
    # sum_t a_t^T b_t against einsum; a stack with no columns (mode P with the physics held:
    # nothing but poses) is an empty product, not a reshape error
    from tactile_nlp.posterior.covariance import _inner

    rng = np.random.default_rng(0)
    a, b = rng.normal(size=(6, 3, 2)), rng.normal(size=(6, 3, 4))
    np.testing.assert_allclose(_inner(a, b), np.einsum("tia,tib->ab", a, b))
    assert _inner(np.zeros((6, 3, 0)), np.zeros((6, 3, 0))).shape == (0, 0)
