"""Numerical building blocks of :mod:`tactile_nlp.posterior.covariance` (numpy only): sparse
matrices in CasADi's column-major layout with products by dense blocks, the parallel prefix
scan of an affine recursion along the knots, and the block-tridiagonal selected inverse.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

# the index type of the sparse patterns and plans: half the memory of int64 (a posterior at
# T = 100,000 holds some 100 M indices), and every pattern here has far fewer than 2^31 entries
INDEX = np.int32


@dataclass
class SparsePlan:
    """How :class:`Sparse` multiplies a sparsity pattern (it depends on the pattern only, so
    one plan serves every evaluation of the same Jacobian): columns that are mostly nonzero
    (the shape's: every residual and motion constraint depends on the whole outline) as one
    dense block, the other nonzeros sorted by row and by column for segment sums."""

    heavy: np.ndarray  # the dense columns
    block_nz: np.ndarray  # their nonzeros
    block_at: tuple[np.ndarray, np.ndarray]  # (row, position in heavy) of those
    by_row: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]  # nz, rows, cols, starts
    by_col: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]  # nz, cols, rows, starts

    @classmethod
    def of(cls, shape: tuple[int, int], row: np.ndarray, col: np.ndarray) -> SparsePlan:
        count = np.bincount(col, minlength=shape[1])
        heavy = np.flatnonzero(count > max(shape[0] // 4, 8))
        is_heavy = np.zeros(shape[1], dtype=bool)
        is_heavy[heavy] = True
        h = np.flatnonzero(is_heavy[col]).astype(INDEX)
        light = np.flatnonzero(~is_heavy[col]).astype(INDEX)

        def sorted_by(key: np.ndarray, other: np.ndarray, presorted: bool) -> tuple:
            nz = light if presorted else light[np.argsort(key[light], kind="stable")]
            k = key[nz].astype(INDEX, copy=False)
            starts = (np.flatnonzero(np.r_[True, k[1:] != k[:-1]]).astype(INDEX) if len(k)
                      else k)
            return nz, k, other[nz].astype(INDEX, copy=False), starts

        by_col_sorted = bool(np.all(np.diff(col) >= 0))  # CasADi's column-major order
        return cls(heavy, h, (row[h].astype(INDEX, copy=False),
                              np.searchsorted(heavy, col[h]).astype(INDEX)),
                   sorted_by(row, col, False), sorted_by(col, row, by_col_sorted))


@dataclass
class Sparse:
    """A sparse matrix as CasADi lays out its nonzeros (column-major), with products by
    dense matrices in numpy (a conversion of dense blocks to CasADi costs more than the
    products), following a :class:`SparsePlan`."""

    shape: tuple[int, int]
    row: np.ndarray
    col: np.ndarray
    val: np.ndarray
    plan: SparsePlan | None = None

    @classmethod
    def from_csc(cls, shape: tuple[int, int], colind: np.ndarray, row: np.ndarray,
                 val: np.ndarray) -> Sparse:
        col = np.repeat(np.arange(shape[1], dtype=INDEX), np.diff(np.asarray(colind)))
        return cls(shape, np.asarray(row, dtype=INDEX), col, np.asarray(val, dtype=float))

    @classmethod
    def from_dense(cls, M: np.ndarray) -> Sparse:
        c, r = np.nonzero(np.asarray(M).T)  # column-major order
        return cls(M.shape, r, c, np.asarray(M)[r, c].astype(float))

    def dense(self) -> np.ndarray:
        out = np.zeros(self.shape)
        np.add.at(out, (self.row, self.col), self.val)
        return out

    def _parts(self) -> tuple[SparsePlan, np.ndarray]:
        if self.plan is None:
            self.plan = SparsePlan.of(self.shape, self.row, self.col)
        if getattr(self, "_block", None) is None:
            self._block = np.zeros((self.shape[0], len(self.plan.heavy)))
            self._block[self.plan.block_at] = self.val[self.plan.block_nz]
        return self.plan, self._block

    def dot(self, X: np.ndarray, support: np.ndarray | None = None) -> np.ndarray:
        """M X for X (n, k); ``support`` (n,) bool: the rows of X that may be nonzero (the
        other nonzeros of M are skipped)."""
        plan, block = self._parts()
        nz, rows, cols, starts = plan.by_row
        if support is not None:
            keep = support[cols]
            nz, rows, cols = nz[keep], rows[keep], cols[keep]
            starts = np.flatnonzero(np.r_[True, rows[1:] != rows[:-1]]) if len(rows) else rows
        return _reduce(self.val, nz, rows, cols, starts, X, self.shape[0]) + block @ X[plan.heavy]

    def tdot(self, X: np.ndarray) -> np.ndarray:
        """M^T X for X (m, k)."""
        plan, block = self._parts()
        out = _reduce(self.val, *plan.by_col, X, self.shape[1])
        out[plan.heavy] += block.T @ X
        return out


def _reduce(val: np.ndarray, nz: np.ndarray, out_idx: np.ndarray, in_idx: np.ndarray,
            starts: np.ndarray, X: np.ndarray, n_out: int) -> np.ndarray:
    """sum over the nonzeros ``nz`` (sorted by out_idx) of val * X[in_idx], into out_idx."""
    out = np.zeros((n_out, X.shape[1]))
    if len(nz):
        out[out_idx[starts]] = np.add.reduceat(val[nz, None] * X[in_idx], starts, axis=0)
    return out


def null_space(M: np.ndarray, rtol: float = 1e-10) -> np.ndarray:
    """Orthonormal basis (columns) of the null space of a small dense matrix."""
    if M.shape[0] == 0 or M.shape[1] == 0:
        return np.eye(M.shape[1])
    _, s, vt = np.linalg.svd(M)
    rank = int(np.sum(s > rtol * max(s[0], 1e-300)))
    return vt[rank:].T.copy()



def scan_passes(F: np.ndarray, reverse: bool = False) -> list[np.ndarray]:
    """The transition products of each pass of :func:`affine_scan` over ``F`` (T, b, b): they
    do not depend on the right-hand sides, so a chain solved many times computes them once."""
    F = F[::-1].copy() if reverse else F.copy()
    out, s = [], 1
    while s < len(F):
        out.append(F.copy())
        F[s:] = F[s:] @ F[:-s]
        s *= 2
    return out


def affine_scan(F: np.ndarray | list[np.ndarray], g: np.ndarray, apply: Callable,
                reverse: bool = False) -> np.ndarray:
    """All x_t of x_t = apply(F_t, x_t-1) + g_t from x_-1 = 0 (``reverse``: from the last
    t down, x_t = apply(F_t, x_t+1) + g_t), ``apply`` linear in x and composable as
    apply(F_b, apply(F_a, x)) = apply(F_b F_a, x): a Hillis-Steele prefix scan, log2 T
    passes over all knots at once instead of T small steps. ``F``: the transitions (T, b, b)
    or their :func:`scan_passes` (same ``reverse``)."""
    passes = scan_passes(F, reverse) if isinstance(F, np.ndarray) else F
    g = g[::-1].copy() if reverse else g.copy()
    s = 1
    for Fp in passes:
        g[s:] = apply(Fp[s:], g[:-s]) + g[s:]
        s *= 2
    return g[::-1] if reverse else g


def times(F: np.ndarray, x: np.ndarray) -> np.ndarray:
    return F @ x


def congruence(F: np.ndarray, S: np.ndarray) -> np.ndarray:
    return F @ S @ np.swapaxes(F, -1, -2)


def same_row_pairs(r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """All (a, b) with r[a] == r[b] (rows with few entries each)."""
    order = np.argsort(r, kind="stable")
    rs = r[order]
    starts = np.flatnonzero(np.r_[True, rs[1:] != rs[:-1]])
    counts = np.diff(np.r_[starts, len(rs)])
    a_list, b_list = [], []
    for k in np.unique(counts):
        s = starts[counts == k]
        idx = s[:, None] + np.arange(k)[None, :]  # (groups, k)
        a_list.append(order[np.repeat(idx, k, axis=1)].ravel())
        b_list.append(order[np.tile(idx, (1, k))].ravel())
    return np.concatenate(a_list), np.concatenate(b_list)


def block_tridiagonal_inverse(
    diag: np.ndarray, off: np.ndarray
) -> tuple[np.ndarray, Callable[[np.ndarray], np.ndarray]]:
    """For the SPD block-tridiagonal H with diagonal blocks ``diag`` (T, b, b) and upper
    blocks ``off`` (T-1, b, b) (H[t, t+1]): the diagonal blocks of H^-1 and a solver
    X (T, b, k) -> H^-1 X (block LDL^T: forward elimination, backward substitution)."""
    T = len(diag)
    Dinv = np.empty_like(diag)
    d = diag[0]
    for t in range(T):
        if t > 0:
            d = diag[t] - off[t - 1].T @ Dinv[t - 1] @ off[t - 1]
        Dinv[t] = np.linalg.inv(d)
    G = Dinv[:-1] @ off  # (T-1, b, b)
    Sd = np.empty_like(diag)
    Sd[-1] = Dinv[-1]
    for t in range(T - 2, -1, -1):
        Sd[t] = Dinv[t] + G[t] @ Sd[t + 1] @ G[t].T

    def solve(X: np.ndarray) -> np.ndarray:
        y = X.copy()
        for t in range(1, T):
            y[t] -= off[t - 1].T @ (Dinv[t - 1] @ y[t - 1])
        z = Dinv @ y
        for t in range(T - 2, -1, -1):
            z[t] -= G[t] @ z[t + 1]
        return z

    return Sd, solve
