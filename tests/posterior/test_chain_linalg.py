"""tactile_nlp.posterior.chain_linalg: sparse products and the affine prefix scan against dense and
sequential references (the block-tridiagonal inverse: tests/test_covariance.py)."""

from __future__ import annotations

import numpy as np

from tactile_nlp.posterior.chain_linalg import Sparse, affine_scan, congruence, same_row_pairs


def test_affine_scan_equals_the_sequential_recursion() -> None:
    rng = np.random.default_rng(4)
    F = np.eye(3) + 0.3 * rng.standard_normal((37, 3, 3))
    g = rng.standard_normal((37, 3, 2))
    x, ref = np.zeros((3, 2)), []
    for t in range(37):
        x = F[t] @ x + g[t]
        ref.append(x)
    np.testing.assert_allclose(affine_scan(F, g, lambda a, b: a @ b), ref, rtol=1e-10)
    y, back = np.zeros((3, 2)), [None] * 37
    for t in range(36, -1, -1):
        y = F[t] @ y + g[t]
        back[t] = y
    np.testing.assert_allclose(affine_scan(F, g, lambda a, b: a @ b, reverse=True), back,
                               rtol=1e-10)


def test_affine_scan_of_congruences_is_the_covariance_recursion() -> None:
    """S_t = F_t S_t-1 F_t^T + Q_t, the recursion of a random walk's covariance."""
    rng = np.random.default_rng(8)
    F = np.eye(3) + 0.2 * rng.standard_normal((20, 3, 3))
    L = rng.standard_normal((20, 3, 3))
    Q = L @ np.swapaxes(L, 1, 2)
    S, ref = np.zeros((3, 3)), []
    for t in range(20):
        S = F[t] @ S @ F[t].T + Q[t]
        ref.append(S)
    np.testing.assert_allclose(affine_scan(F, Q, congruence), ref, rtol=1e-10)


def test_sparse_products_equal_dense() -> None:
    rng = np.random.default_rng(7)
    M = rng.standard_normal((50, 9)) * (rng.random((50, 9)) < 0.2)
    M[:, 3] = rng.standard_normal(50)  # a dense ("heavy") column
    S = Sparse.from_dense(M)
    X, Y = rng.standard_normal((9, 4)), rng.standard_normal((50, 4))
    np.testing.assert_allclose(S.dot(X), M @ X, atol=1e-12)
    np.testing.assert_allclose(S.tdot(Y), M.T @ Y, atol=1e-12)
    np.testing.assert_allclose(S.dense(), M)


def test_same_row_pairs_lists_every_pair_within_a_row() -> None:
    r = np.array([3, 1, 3, 0, 1, 3])
    a, b = same_row_pairs(r)
    got = sorted(zip(a.tolist(), b.tolist()))
    ref = sorted((i, j) for i in range(6) for j in range(6) if r[i] == r[j])
    assert got == ref


def test_block_sparse_equals_its_triplets_and_dense() -> None:
    """Item blocks (shared shape columns, per-item pose columns, a mask, a column two items
    share) multiply as the dense matrix they place; select keeps exactly the chosen
    structural nonzeros."""
    from tactile_nlp.posterior.chain_linalg import BlockSparse, ItemBlock

    rng = np.random.default_rng(3)
    n_x, items, m = 40, 7, 2
    cols = np.hstack([np.tile(np.arange(4), (items, 1)),  # shared by all items
                      10 + 3 * np.arange(items)[:, None] + np.arange(3),  # own columns
                      np.full((items, 1), 39)])  # a shared global
    cols[3, 5] = cols[4, 5]  # two items on one column: accumulated, not assigned
    jac = rng.standard_normal((items, m, cols.shape[1]))
    mask = rng.random((m, cols.shape[1])) < 0.7
    second = ItemBlock(items * m, rng.standard_normal((3, 1, 2)),
                       np.array([[0, 25], [1, 26], [2, 27]]))
    M = BlockSparse((items * m + 3, n_x), [ItemBlock(0, jac, cols, mask), second])
    ref = np.zeros(M.shape)
    for i in range(items):
        for k in range(m):
            for j in range(cols.shape[1]):
                if mask[k, j]:
                    ref[k + m * i, cols[i, j]] += jac[i, k, j]
    for i in range(3):
        ref[items * m + i, second.cols[i]] += second.jac[i, 0]
    X, Y = rng.standard_normal((n_x, 5)), rng.standard_normal((M.shape[0], 5))
    np.testing.assert_allclose(M.dot(X), ref @ X, atol=1e-12)
    np.testing.assert_allclose(M.tdot(Y), ref.T @ Y, atol=1e-12)
    np.testing.assert_allclose(M.dense(), ref, atol=0)
    assert M.nnz == int(mask.sum()) * items + 6
    support = np.zeros(n_x, dtype=bool)
    support[10:28] = True
    Xs = np.where(support[:, None], X, 0.0)
    np.testing.assert_allclose(M.dot(Xs, support=support), ref @ Xs, atol=1e-12)
    rows = np.zeros(M.shape[0], dtype=bool)
    rows[[1, 4, 15]] = True
    part = M.select(cols=support, rows=rows)
    np.testing.assert_allclose(part.dense(), np.where(rows[:, None] & support[None], ref, 0))
    assert np.all(np.diff(part.col) >= 0)  # column-major


def test_affine_scan_at_every_chunking() -> None:
    """Lengths around the chunk sizes (a square, one more, one less, 1, 2): the sequential
    recursion, forward and reverse."""
    rng = np.random.default_rng(5)
    for T in (1, 2, 3, 15, 16, 17, 50):
        F = np.eye(3) + 0.3 * rng.standard_normal((T, 3, 3))
        g = rng.standard_normal((T, 3, 2))
        x, ref = np.zeros((3, 2)), []
        for t in range(T):
            x = F[t] @ x + g[t]
            ref.append(x)
        np.testing.assert_allclose(affine_scan(F, g, lambda a, b: a @ b), ref, rtol=1e-10)
        y, back = np.zeros((3, 2)), [None] * T
        for t in range(T - 1, -1, -1):
            y = F[t] @ y + g[t]
            back[t] = y
        np.testing.assert_allclose(affine_scan(F, g, lambda a, b: a @ b, reverse=True),
                                   back, rtol=1e-10)
