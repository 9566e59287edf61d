"""Solves with a banded LU factor (LAPACK ``gbtrf``'s) for many right-hand sides at once,
in a small C kernel compiled once and kept on disk.

The structured solver (:mod:`tactile_nlp.estimate.structured_solver`) needs A^-1 C for the
band A of its KKT system and the 16-18 border columns C, every iteration. LAPACK's
``gbtrs`` makes that one triangular band solve (``tbsv``) per column: at T = 10,000 (a band
of 60,000 rows) it took 3-8 times the factorisation itself (results/kkt_border.md). The
kernel here runs the same row operations over every right-hand side of a row together
(the right-hand sides stored row by row, so the innermost loop runs over contiguous
memory): the same arithmetic, once through the factor instead of once per column.

Where no C compiler is found, or compiling fails, :func:`kernel` is None and
:func:`lu_solve_rows` calls LAPACK's ``gbtrs`` (the same numbers to rounding;
tests/estimate/test_band_solve.py).
"""

from __future__ import annotations

import ctypes

import numpy as np
from scipy.linalg import LinAlgError
from scipy.linalg.lapack import dgbtrs

from tactile_nlp.nlp.compiled import c_kernels

FLAGS = ("-O2", "-fPIC", "-shared")

SOURCE = r"""
#include <stddef.h>
/* LAPACK dgbtrs('N') on row-major right-hand sides: X (n rows of m, row stride ldx)
   := A^-1 X for A = P L U from dgbtrf: ab its band storage (column-major, leading
   dimension ldab, kl sub- and ku superdiagonals of A), ipiv its 0-based pivots. */
void band_lu_solve_rows(int n, int kl, int ku, const double *ab, int ldab,
                        const int *ipiv, double *x, int m, int ldx) {
    const int kd = kl + ku; /* the diagonal's row in ab (0-based) */
    for (int j = 0; j < n - 1; ++j) { /* L, with the row interchanges */
        const int lm = kl < n - 1 - j ? kl : n - 1 - j;
        const int l = ipiv[j];
        double *xj = x + (size_t)j * ldx;
        if (l != j) {
            double *xl = x + (size_t)l * ldx;
            for (int r = 0; r < m; ++r) { double t = xl[r]; xl[r] = xj[r]; xj[r] = t; }
        }
        const double *col = ab + (size_t)j * ldab + kd;
        for (int i = 1; i <= lm; ++i) {
            const double a = col[i];
            if (a != 0.0) {
                double *xi = xj + (size_t)i * ldx;
                for (int r = 0; r < m; ++r) xi[r] -= a * xj[r];
            }
        }
    }
    for (int j = n - 1; j >= 0; --j) { /* U: kl + ku superdiagonals */
        const double *col = ab + (size_t)j * ldab; /* U(i, j) at col[kd + i - j] */
        double *xj = x + (size_t)j * ldx;
        const double d = col[kd];
        for (int r = 0; r < m; ++r) xj[r] /= d;
        const int i0 = j - kd > 0 ? j - kd : 0;
        for (int i = i0; i < j; ++i) {
            const double a = col[kd + i - j];
            if (a != 0.0) {
                double *xi = x + (size_t)i * ldx;
                for (int r = 0; r < m; ++r) xi[r] -= a * xj[r];
            }
        }
    }
}
"""

_DP = ctypes.POINTER(ctypes.c_double)
_IP = ctypes.POINTER(ctypes.c_int)


def kernel() -> object | None:
    """The compiled kernel (a ctypes function), or None: no compiler, compiling failed, or
    $TACTILE_NLP_INTERPRET is 1 (then LAPACK's per-column solves). Looked up once a process
    (:func:`tactile_nlp.nlp.compiled.c_kernels` keeps it)."""
    fns = c_kernels("band_lu_solve_rows", SOURCE, FLAGS, {"band_lu_solve_rows": (
        None, [ctypes.c_int, ctypes.c_int, ctypes.c_int, _DP, ctypes.c_int, _IP, _DP,
               ctypes.c_int, ctypes.c_int])})
    return None if fns is None else fns[0]


def lu_solve_rows(lu: np.ndarray, piv: np.ndarray, kl: int, ku: int, b: np.ndarray,
                  use_kernel: bool = True) -> np.ndarray:
    """A^-1 b for ``lu, piv`` = LAPACK ``gbtrf(A, kl, ku)`` (scipy's: 0-based pivots) and b of
    shape (n,) or (n, m): a new array. With the compiled kernel (unless ``use_kernel`` is
    False or there is none) all m columns go through the factor together; else LAPACK's
    ``gbtrs``, column by column."""
    fn = kernel() if use_kernel else None
    if fn is None:
        x, info = dgbtrs(lu, kl, ku, b, piv)
        if info != 0:
            raise LinAlgError(f"gbtrs info {info}")
        return x
    n = lu.shape[1]
    if b.shape[0] != n or lu.shape[0] != 2 * kl + ku + 1 or not lu.flags.f_contiguous:
        raise ValueError(f"band solve: a factor of shape {lu.shape} and {b.shape} sides")
    x = np.array(b, dtype=float, order="C")  # a copy: b is kept
    piv32 = np.ascontiguousarray(piv, dtype=np.intc)
    m = 1 if x.ndim == 1 else x.shape[1]
    if m:
        fn(n, kl, ku, lu.ctypes.data_as(_DP), lu.shape[0], piv32.ctypes.data_as(_IP),
           x.ctypes.data_as(_DP), m, m)
    return x
