"""The banded LU solve with many right-hand sides (compiled kernel) against LAPACK's gbtrs
and a dense solve; without a C compiler LAPACK's gbtrs serves (as tests/nlp/test_lazy_nlp.py
does for the item functions)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg.lapack import dgbtrf, dgbtrs

from tactile_nlp.base.compiler import compiler_path, has_compiler
from tactile_nlp.estimate import band_solve
from tactile_nlp.nlp import compiled as compiled_mod


def _built() -> None:
    assert band_solve.kernel() is not None, f"{compiler_path()} did not build the band kernel"


def _band(n: int, h: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """A random (non-symmetric: rows get interchanged) band matrix, dense and in gbtrf's
    storage."""
    A = np.zeros((n, n))
    for d in range(-h, h + 1):
        j = np.arange(max(0, -d), min(n, n - d))
        A[j + d, j] = rng.standard_normal(len(j))
    ab = np.zeros((3 * h + 1, n), order="F")
    for d in range(-h, h + 1):
        j = np.arange(max(0, -d), min(n, n - d))
        ab[2 * h + d, j] = A[j + d, j]
    return A, ab


@pytest.mark.skipif(not has_compiler(), reason="no C compiler")
@pytest.mark.parametrize("n,h", [(1, 2), (7, 3), (300, 8)])
def test_the_kernel_solves_as_lapack_and_a_dense_solve(n, h):
    _built()
    rng = np.random.default_rng(n)
    A, ab = _band(n, h, rng)
    lu, piv, info = dgbtrf(ab, h, h)
    assert info == 0 and np.any(piv != np.arange(n)) == (n > 1)  # rows were interchanged
    for b in (rng.standard_normal(n), rng.standard_normal((n, 18))):
        ref = np.linalg.solve(A, b)
        got = band_solve.lu_solve_rows(lu, piv, h, h, b)
        lapack, _ = dgbtrs(lu, h, h, b, piv)
        scale = max(1.0, np.abs(ref).max())
        assert got.shape == b.shape
        assert np.abs(got - ref).max() <= 1e-10 * scale
        assert np.abs(got - lapack).max() <= 1e-12 * scale
        fallback = band_solve.lu_solve_rows(lu, piv, h, h, b, use_kernel=False)
        assert np.array_equal(fallback, lapack)
    b = rng.standard_normal((n, 3))
    kept = b.copy()
    band_solve.lu_solve_rows(lu, piv, h, h, b)
    assert np.array_equal(b, kept)  # the right-hand side is not overwritten


@pytest.mark.skipif(not has_compiler(), reason="no C compiler")
def test_a_factor_of_the_wrong_shape_is_refused():
    _built()
    _, ab = _band(10, 2, np.random.default_rng(0))
    lu, piv, _ = dgbtrf(ab, 2, 2)
    with pytest.raises(ValueError, match="band solve"):
        band_solve.lu_solve_rows(lu, piv, 2, 2, np.zeros(9))
    with pytest.raises(ValueError, match="band solve"):
        band_solve.lu_solve_rows(lu, piv, 3, 1, np.zeros(10))  # not gbtrf(kl=3, ku=1)'s


def test_without_a_compiler_lapack_serves(monkeypatch):
    monkeypatch.setenv("CC", "/nonexistent/cc")
    monkeypatch.setattr(compiled_mod, "_kernels", {})
    assert band_solve.kernel() is None
    _, ab = _band(50, 3, np.random.default_rng(1))
    lu, piv, _ = dgbtrf(ab, 3, 3)
    b = np.random.default_rng(2).standard_normal((50, 4))
    lapack, _ = dgbtrs(lu, 3, 3, b, piv)
    np.testing.assert_array_equal(band_solve.lu_solve_rows(lu, piv, 3, 3, b), lapack)
