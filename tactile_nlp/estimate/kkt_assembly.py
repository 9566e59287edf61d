"""The structured solver's KKT assembly (the terms' Gram blocks, constraint Jacobians and
right-hand side placed in the chain band, its border columns and the border) in a small
C kernel compiled once and kept on disk.

:func:`tactile_nlp.estimate.structured_solver._assemble` places every term's item blocks
with NumPy: batched Gram products, then one strided or indexed add per pose pair, which
must avoid two items adding to one place in one statement. At T = 10,000 that took
24-28 ms an iteration, the largest part of the KKT work once the band solve was compiled
(results/kkt_border.md). A C loop over the items has no such constraint: each item's
entries are added one by one where the layout maps its columns (``x_chain``,
``x_border``), the same sums in another order (tests/estimate/test_kkt_assembly.py:
agreement to 1e-12 with the NumPy assembly on the square and a log with gaps).

Where no C compiler is found, compiling fails or $TACTILE_NLP_INTERPRET is 1,
:func:`kernels` is None and the NumPy assembly runs.
"""

from __future__ import annotations

import ctypes

import numpy as np

from tactile_nlp.nlp.compiled import c_kernels

FLAGS = ("-O3", "-fPIC", "-shared")

SOURCE = r"""
#include <stddef.h>
/* Band storage as LAPACK's gbtrf takes it: A(i, j) at ab[2h + i - j + j * ldab].
   A local column of an item maps to a chain position (xc >= 0), a border position
   (xb >= 0) or nothing (held variables: both -1). Returns 0, or 1 where an entry would
   fall outside the band (then the caller raises). jac (n, m, c) and rows (n, m) are read
   through element strides; cols (n, c) is contiguous. */
#define JAC(i, k, a) jac[(size_t)(i) * js0 + (size_t)(k) * js1 + (size_t)(a) * js2]
#define ROW(i, k) rows[(size_t)(i) * rs0 + (size_t)(k) * rs1]

int kkt_cost(int n, int m, int c, const double *jac, long js0, long js1, long js2,
             const double *rows, long rs0, long rs1, const int *cols,
             const int *x_chain, const int *x_border, int h, double *ab, int ldab,
             double *cb, int ncb, double *rc, double *rb,
             int *xc, int *xb, int *lc, int *lb, double *jr) {
    /* Row by row, a rank-one update of the item's chain rows of J_k^T J_k: a zero entry
       of the row (an inactive hinge's whole row) costs nothing. A term's border columns
       are the same for every item (the indexing checks it); their block of the border,
       a product of two tall matrices, is the caller's (BLAS). */
    int nb = 0;
    for (int a = 0; a < c; ++a) {
        xb[a] = x_border[cols[a]];
        if (xb[a] >= 0) lb[nb++] = a;
    }
    /* the border columns a run of local columns placed on a run of border positions (the
       shape's 2N values, in order): the inner loops over them contiguous */
    int run = nb > 0;
    for (int t = 1; t < nb; ++t)
        run = run && lb[t] == lb[0] + t && xb[lb[t]] == xb[lb[0]] + t;
    const int lb0 = nb ? lb[0] : 0, xb0 = nb ? xb[lb[0]] : 0;
    for (int i = 0; i < n; ++i) {
        const int *ci = cols + (size_t)i * c;
        int nc = 0;
        for (int a = 0; a < c; ++a) {
            xc[a] = xb[a] >= 0 ? -1 : x_chain[ci[a]];
            if (xc[a] >= 0) lc[nc++] = a;
        }
        for (int k = 0; k < m; ++k) {
            const double r = ROW(i, k);
            for (int a = 0; a < c; ++a) jr[a] = JAC(i, k, a);
            for (int s = 0; s < nc; ++s) { /* chain columns: band and border columns */
                const int a = lc[s];
                const double ja = jr[a];
                if (ja == 0.0) continue;
                rc[xc[a]] -= ja * r;
                double *crow = cb + (size_t)xc[a] * ncb;
                if (run) {
                    double *restrict dst = crow + xb0;
                    const double *restrict src = jr + lb0;
                    for (int t = 0; t < nb; ++t) dst[t] += ja * src[t];
                } else {
                    for (int t = 0; t < nb; ++t) crow[xb[lb[t]]] += ja * jr[lb[t]];
                }
                for (int t = 0; t < nc; ++t) {
                    const int b = lc[t];
                    const int d = xc[a] - xc[b];
                    if (d > h || d < -h) return 1;
                    ab[(size_t)xc[b] * ldab + 2 * h + d] += ja * jr[b];
                }
            }
            for (int s = 0; s < nb; ++s) /* border columns: the right-hand side */
                rb[xb[lb[s]]] -= jr[lb[s]] * r;
        }
    }
    return 0;
}

/* A constraint term whose rows sit on the chain: pos (n, m) their chain positions. Its
   Jacobian goes into the band twice (the row and its transpose) and into the border
   columns; the right-hand side is -c. */
int kkt_chain_constraint(int n, int m, int c, const double *jac, long js0, long js1,
                         long js2, const double *rows, long rs0, long rs1, const int *cols,
                         const int *pos, const int *x_chain, const int *x_border, int h,
                         double *ab, int ldab, double *cb, int ncb, double *rc,
                         int *xc, int *xb) {
    for (int i = 0; i < n; ++i) {
        const int *ci = cols + (size_t)i * c;
        for (int a = 0; a < c; ++a) { xc[a] = x_chain[ci[a]]; xb[a] = x_border[ci[a]]; }
        for (int k = 0; k < m; ++k) {
            const int r = pos[(size_t)i * m + k];
            rc[r] = -ROW(i, k);
            for (int a = 0; a < c; ++a) {
                const double v = JAC(i, k, a);
                if (xc[a] >= 0) {
                    const int d = r - xc[a];
                    if (d > h || d < -h) return 1;
                    ab[(size_t)xc[a] * ldab + 2 * h + d] += v;
                    ab[(size_t)r * ldab + 2 * h - d] += v;
                } else if (xb[a] >= 0) {
                    cb[(size_t)r * ncb + xb[a]] += v;
                }
            }
        }
    }
    return 0;
}
"""

_DP = ctypes.POINTER(ctypes.c_double)
_IP = ctypes.POINTER(ctypes.c_int)
_L = ctypes.c_long
_I = ctypes.c_int
_COST_ARGS = [_I, _I, _I, _DP, _L, _L, _L, _DP, _L, _L, _IP, _IP, _IP, _I, _DP, _I, _DP, _I,
              _DP, _DP, _IP, _IP, _IP, _IP, _DP]
_CHAIN_ARGS = [_I, _I, _I, _DP, _L, _L, _L, _DP, _L, _L, _IP, _IP, _IP, _IP, _I, _DP, _I, _DP,
               _I, _DP, _IP, _IP]


def kernels() -> tuple[object, object] | None:
    """The compiled (cost, chain constraint) kernels as ctypes functions, or None: no
    compiler, compiling failed, or $TACTILE_NLP_INTERPRET is 1. Looked up once a process
    (:func:`tactile_nlp.nlp.compiled.c_kernels` keeps it)."""
    fns = c_kernels("kkt_assembly", SOURCE, FLAGS,
                    {"kkt_cost": (ctypes.c_int, _COST_ARGS),
                     "kkt_chain_constraint": (ctypes.c_int, _CHAIN_ARGS)})
    return None if fns is None else (fns[0], fns[1])


def _ptr(a: np.ndarray, kind: type) -> object:
    return a.ctypes.data_as(kind)


def _strides(a: np.ndarray) -> tuple[int, ...]:
    """``a``'s strides in elements (float64 arrays: a view keeps its own strides)."""
    if a.dtype != np.float64 or any(s % 8 for s in a.strides):
        raise ValueError(f"kkt assembly: an array of {a.dtype} with strides {a.strides}")
    return tuple(s // 8 for s in a.strides)


class Placement:
    """The layout's maps as the kernels read them (int32, contiguous), made once per
    indexing: x index -> chain position and border position (-1: none, or held), and each
    chain constraint term's row positions."""

    def __init__(self, x_chain: np.ndarray, x_border: np.ndarray, fixed: np.ndarray,
                 chain_pos: dict[int, np.ndarray]) -> None:
        self.x_chain = np.ascontiguousarray(np.where(fixed, -1, x_chain), dtype=np.intc)
        self.x_border = np.ascontiguousarray(np.where(fixed, -1, x_border), dtype=np.intc)
        self.pos = {i: np.ascontiguousarray(p, dtype=np.intc) for i, p in chain_pos.items()}


def add_cost(fn: object, pl: Placement, jac: np.ndarray, rows: np.ndarray, cols: np.ndarray,
             h: int, ab: np.ndarray, cb: np.ndarray, rc: np.ndarray, rb: np.ndarray) -> None:
    """A cost term's Gram blocks J^T J into the band (``ab``, gbtrf's storage with ``h``
    sub- and superdiagonals) and the border columns ``cb``, and -J^T r into the
    right-hand side (rc, rb): all in place. The border's own block is not added."""
    n, m, c = jac.shape
    if n == 0 or c == 0:
        return
    js, rs = _strides(jac), _strides(rows)
    cc = np.ascontiguousarray(cols, dtype=np.intc)
    scratch = np.empty((4, c), dtype=np.intc)
    jr = np.empty(c)
    code = fn(n, m, c, _ptr(jac, _DP), *js, _ptr(rows, _DP), *rs, _ptr(cc, _IP),
              _ptr(pl.x_chain, _IP), _ptr(pl.x_border, _IP), h, _ptr(ab, _DP), ab.shape[0],
              _ptr(cb, _DP), cb.shape[1], _ptr(rc, _DP), _ptr(rb, _DP),
              *(_ptr(scratch[j], _IP) for j in range(4)), _ptr(jr, _DP))
    if code:
        raise ValueError("kkt assembly: a cost entry outside the band")


def add_chain_constraint(fn: object, pl: Placement, term: int, jac: np.ndarray,
                         rows: np.ndarray, cols: np.ndarray, h: int, ab: np.ndarray,
                         cb: np.ndarray, rc: np.ndarray) -> None:
    """A chain constraint term's Jacobian into the band (as a row and its transpose) and
    the border columns, -c into rc at its rows' chain positions (``pl.pos[term]``, n x m)."""
    n, m, c = jac.shape
    if n == 0:
        return
    js, rs = _strides(jac), _strides(rows)
    cc = np.ascontiguousarray(cols, dtype=np.intc)
    pp = pl.pos[term]
    scratch = np.empty(2 * max(c, 1), dtype=np.intc)
    code = fn(n, m, c, _ptr(jac, _DP), *js, _ptr(rows, _DP), *rs, _ptr(cc, _IP),
              _ptr(pp, _IP), _ptr(pl.x_chain, _IP), _ptr(pl.x_border, _IP), h,
              _ptr(ab, _DP), ab.shape[0], _ptr(cb, _DP), cb.shape[1], _ptr(rc, _DP),
              _ptr(scratch, _IP), _ptr(scratch[max(c, 1):], _IP))
    if code:
        raise ValueError("kkt assembly: a constraint entry outside the band")
