"""Numerical building blocks of :mod:`tactile_nlp.posterior.covariance` (numpy only): sparse
matrices, as triplets in CasADi's column-major layout (:class:`Sparse`) or as the terms'
item blocks (:class:`BlockSparse`), with products by dense blocks; an affine recursion
along the knots solved in chunks of sqrt(T) knots; the block-tridiagonal selected inverse.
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

    def select(self, cols: np.ndarray | None = None, rows: np.ndarray | None = None
               ) -> Sparse:
        """The nonzeros in the columns ``cols`` and the rows ``rows`` ((n,) and (m,) bool;
        None: all), as a matrix of the same shape (column-major order kept)."""
        keep = np.ones(len(self.val), dtype=bool)
        if cols is not None:
            keep &= np.asarray(cols)[self.col]
        if rows is not None:
            keep &= np.asarray(rows)[self.row]
        return Sparse(self.shape, self.row[keep], self.col[keep], self.val[keep])


def _reduce(val: np.ndarray, nz: np.ndarray, out_idx: np.ndarray, in_idx: np.ndarray,
            starts: np.ndarray, X: np.ndarray, n_out: int) -> np.ndarray:
    """sum over the nonzeros ``nz`` (sorted by out_idx) of val * X[in_idx], into out_idx."""
    out = np.zeros((n_out, X.shape[1]))
    if len(nz):
        out[out_idx[starts]] = np.add.reduceat(val[nz, None] * X[in_idx], starts, axis=0)
    return out


@dataclass
class ItemBlock:
    """One term's part of a :class:`BlockSparse`: its item i's rows are start + m i + k
    (k < m), with the values ``jac`` (items, m, c) at the columns ``cols`` (items, c) of x;
    ``mask`` (m, c): the structural nonzeros (None: all)."""

    start: int
    jac: np.ndarray
    cols: np.ndarray
    mask: np.ndarray | None = None


@dataclass
class _Part:
    """An :class:`ItemBlock` split into its shared columns ``js`` (items m, s) at the x
    columns ``sh`` (s,) and its per-item ones ``jp`` (p, items, m) at ``cp`` (p, items)."""

    start: int
    n: int
    m: int
    js: np.ndarray
    sh: np.ndarray
    jp: np.ndarray
    cp: np.ndarray
    unique: list[bool]  # per-item column j: its items all sit in different x columns
    mask_s: np.ndarray  # (m, s) structural nonzeros
    mask_p: np.ndarray  # (m, p)


def _distinct(v: np.ndarray) -> bool:
    """Whether the integers v are all different."""
    return len(v) < 2 or int(np.bincount(v - v.min()).max()) <= 1


class BlockSparse:
    """A sparse matrix kept as the terms' item blocks (:class:`ItemBlock`), as a structured
    solver evaluates them: the products by dense blocks work on the blocks, the columns
    every item shares (the shape, the free globals) as one dense product, the few others
    (the poses) one gathered column at a time. Nothing per nonzero is stored but its value
    (a triplet form with its sort orders takes some 60 bytes a nonzero); :meth:`select`
    gives a part as triplets (the poses' columns, a few rows)."""

    def __init__(self, shape: tuple[int, int], blocks: list[ItemBlock]) -> None:
        self.shape = (int(shape[0]), int(shape[1]))
        self.parts: list[_Part] = []
        for b in blocks:
            n, m, c = b.jac.shape
            cols = np.asarray(b.cols)
            shared = (np.all(cols == cols[:1], axis=0) if n else np.ones(c, dtype=bool))
            mask = np.ones((m, c), dtype=bool) if b.mask is None else np.asarray(b.mask, bool)
            sh, per = np.flatnonzero(shared), np.flatnonzero(~shared)
            js = b.jac[:, :, sh]  # copies, in which the non-structural entries are zeroed
            js[:, ~mask[:, sh]] = 0.0
            jp = np.moveaxis(b.jac, 2, 0)[per]
            np.copyto(jp, 0.0, where=~mask[:, per].T[:, None, :])
            cp = np.ascontiguousarray(cols[:, per].T).astype(INDEX)
            self.parts.append(_Part(int(b.start), n, m, js.reshape(n * m, len(sh)),
                                    (cols[0, sh] if n else sh).astype(np.int64), jp, cp,
                                    [_distinct(cp[j]) for j in range(len(per))],
                                    mask[:, sh], mask[:, per]))
        self._triplets: Sparse | None = None

    @property
    def nnz(self) -> int:
        return sum(p.n * int(p.mask_s.sum() + p.mask_p.sum()) for p in self.parts)

    def dot(self, X: np.ndarray, support: np.ndarray | None = None) -> np.ndarray:
        """M X for X (n, k); ``support`` (n,) bool: the rows of X that may be nonzero (the
        blocks' columns outside it are skipped)."""
        X = np.asarray(X, dtype=float)
        k = X.shape[1]
        out = np.zeros((self.shape[0], k))
        for p in self.parts:
            y = out[p.start:p.start + p.n * p.m]
            if len(p.sh) and (support is None or support[p.sh].any()):
                y += p.js @ X[p.sh]
            y3 = y.reshape(p.n, p.m, k)
            for j in range(len(p.cp)):
                if support is None or support[p.cp[j]].any():
                    y3 += p.jp[j][:, :, None] * X[p.cp[j]][:, None, :]
        return out

    def tdot(self, Y: np.ndarray) -> np.ndarray:
        """M^T Y for Y (m, k)."""
        Y = np.asarray(Y, dtype=float)
        k = Y.shape[1]
        out = np.zeros((self.shape[1], k))
        for p in self.parts:
            y = Y[p.start:p.start + p.n * p.m]
            if len(p.sh):
                out[p.sh] += p.js.T @ y
            y3 = y.reshape(p.n, p.m, k)
            for j in range(len(p.cp)):
                v = np.matmul(p.jp[j][:, None, :], y3)[:, 0]  # (items, k)
                if p.unique[j]:
                    out[p.cp[j]] += v
                else:
                    np.add.at(out, p.cp[j], v)
        return out

    def select(self, cols: np.ndarray | None = None, rows: np.ndarray | None = None
               ) -> Sparse:
        """The structural nonzeros in the columns ``cols`` and the rows ``rows`` ((n,) and
        (m,) bool; None: all) as triplets, in column-major order."""
        rr, cc, vv = [], [], []
        for p in self.parts:
            n, m = p.n, p.m
            rk = (np.ones((n, m), dtype=bool) if rows is None
                  else np.asarray(rows)[p.start:p.start + n * m].reshape(n, m))
            keep = rk[:, :, None] & p.mask_s[None]
            if cols is not None:
                keep &= np.asarray(cols)[p.sh][None, None, :]
            i, k, j = np.nonzero(keep)
            rr.append(p.start + m * i + k)
            cc.append(p.sh[j])
            vv.append(p.js.reshape(n, m, -1)[i, k, j])
            keep = rk[None] & p.mask_p.T[:, None, :]
            if cols is not None:
                keep &= np.asarray(cols)[p.cp][:, :, None]
            j, i, k = np.nonzero(keep)
            rr.append(p.start + m * i + k)
            cc.append(p.cp[j, i])
            vv.append(p.jp[j, i, k])
        if not rr:
            z = np.zeros(0, dtype=INDEX)
            return Sparse(self.shape, z, z, np.zeros(0))
        r, c = np.concatenate(rr).astype(INDEX), np.concatenate(cc).astype(INDEX)
        v = np.concatenate(vv)
        order = np.lexsort((r, c))
        return Sparse(self.shape, r[order], c[order], v[order])

    def triplets(self) -> Sparse:
        """Every structural nonzero as triplets (kept: for small matrices and tests)."""
        if self._triplets is None:
            self._triplets = self.select()
        return self._triplets

    @property
    def row(self) -> np.ndarray:
        return self.triplets().row

    @property
    def col(self) -> np.ndarray:
        return self.triplets().col

    @property
    def val(self) -> np.ndarray:
        return self.triplets().val

    def dense(self) -> np.ndarray:
        return self.triplets().dense()


def null_space(M: np.ndarray, rtol: float = 1e-10) -> np.ndarray:
    """Orthonormal basis (columns) of the null space of a small dense matrix."""
    if M.shape[0] == 0 or M.shape[1] == 0:
        return np.eye(M.shape[1])
    _, s, vt = np.linalg.svd(M)
    rank = int(np.sum(s > rtol * max(s[0], 1e-300)))
    return vt[rank:].T.copy()



def affine_scan(F: np.ndarray, g: np.ndarray, apply: Callable,
                reverse: bool = False, overwrite: bool = False) -> np.ndarray:
    """All x_t of x_t = apply(F_t, x_t-1) + g_t from x_-1 = 0 (``reverse``: from the last
    t down, x_t = apply(F_t, x_t+1) + g_t), ``apply`` linear in x and composable as
    apply(F_b, apply(F_a, x)) = apply(F_b F_a, x); ``overwrite``: into g itself.

    In chunks of L ~ sqrt(T) knots: the recursion runs inside all chunks at once from zero
    (keeping each chunk's transition products), then across the chunks' ends, then each
    chunk's true start state is carried in; the last T mod L knots follow one by one. About
    3 sqrt(T) vectorised steps and O(T) work; its memory is the output and the transition
    products (T, b, b) (a prefix scan over all knots does O(T log T) work and holds
    log2 T copies of F and g)."""
    out = g if overwrite else g.copy()
    if reverse:
        affine_scan(F[::-1], out[::-1], apply, overwrite=True)
        return out
    T = len(F)
    L = max(1, int(np.sqrt(T)))
    C = T // L
    T0 = C * L
    if C:
        b = F.shape[-1]
        Fc = F[:T0].reshape((C, L, b, b))
        oc = out[:T0].reshape((C, L) + g.shape[1:])  # a view: the chunks are written in out
        phi = np.empty_like(Fc)  # each chunk's transition products F_j ... F_0
        x = np.zeros((C,) + g.shape[1:])
        P = np.broadcast_to(np.eye(b), (C, b, b))
        for j in range(L):  # inside every chunk at once, from a zero start
            x = apply(Fc[:, j], x) + oc[:, j]
            oc[:, j] = x
            P = Fc[:, j] @ P
            phi[:, j] = P
        start = np.zeros_like(x)  # the true state before each chunk
        for c in range(1, C):
            start[c] = apply(phi[c - 1, L - 1], start[c - 1]) + oc[c - 1, L - 1]
        for j in range(L):  # carried in
            oc[:, j] += apply(phi[:, j], start)
    for t in range(max(T0, 1), T):
        out[t] += apply(F[t], out[t - 1])
    return out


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
