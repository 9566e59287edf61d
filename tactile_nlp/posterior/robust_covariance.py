"""The sandwich covariance that survives a wrong model (numbers only; no CasADi, no NLP).

The Gauss-Newton covariance ``K (Z^T J^T Sigma J Z) K`` of :mod:`tactile_nlp.posterior.covariance`
trusts a noise model: each weighted residual independent, of variance s_g^2. Where the
model is wrong (friction, pressure distribution, probe offset, discretisation, an engine's
soft contact) the residuals are the model's error: systematic and correlated over many
consecutive knots, and that covariance is many times too narrow. The sandwich (Huber-White)
keeps the bread K = (Z^T J^T J Z)^-1 and replaces the meat by the observed spread of the
score, the gradient contribution of the data:

    g_t = sum_{rows i at knot t} (J Z)_i^T r_i          (the score of knot t)
    M   = (1 / b) sum_t S_t S_t^T,   S_t = g_t + ... + g_{t+b-1}   (overlapping blocks)

summed over blocks of b consecutive knots, so that errors correlated within a block count
together (HAC: heteroskedasticity and autocorrelation consistent; overlapping block sums
are the Bartlett kernel, Newey-West 1987, and keep M positive semi-definite). Rows that
belong to no knot (priors on the shape) keep their model-based meat. The block length
comes from a series' autocorrelation (:func:`block_length`: Andrews' 1991 plug-in for the
Bartlett kernel from a pooled AR(1) fit; the robust posterior feeds it the residuals).
An exact model gives the plain covariance (blocks of about one knot, the same meat in
expectation), AR(1) errors the widening theory gives (tests/test_robust_covariance.py).

Where the information is banded (soft motion) and no small tangent space exists, the
sandwich's pose blocks would need a column of H^-1 per block; :func:`long_run_factors`
gives the diagonal version instead: each residual group's variance component times the
long-run variance factor of its residual series (the integrated autocorrelation time,
estimated with the same Bartlett window).
"""

from __future__ import annotations

import numpy as np

from tactile_nlp.posterior.chain_linalg import Sparse

__all__ = ["bartlett_factor", "block_length", "block_meat", "knot_scores", "long_run_factors",
           "pooled_ar1", "row_knots"]

MAX_BLOCK_FRACTION = 0.5  # a block holds at most this fraction of the knots


def row_knots(J: Sparse, pose_knot: np.ndarray, free: np.ndarray) -> np.ndarray:
    """(m,) the knot of each residual row: the latest knot whose free pose it touches; -1 for
    rows that touch no free pose (priors on the shape, globals). ``pose_knot`` (n,): the
    knot of each variable (-1 for non-pose ones)."""
    out = np.full(J.shape[0], -1)
    sel = (pose_knot[J.col] >= 0) & free[J.col]
    np.maximum.at(out, J.row[sel], pose_knot[J.col[sel]])
    return out


def knot_scores(JZ: np.ndarray, r: np.ndarray, knots: np.ndarray, T: int) -> np.ndarray:
    """(T, k) score of each knot, g_t = sum over its rows of (J Z)_i r_i."""
    on = knots >= 0
    X = JZ[on] * r[on, None]
    if JZ.shape[1] == 0:  # no free direction (hard motion from a known first pose)
        return np.zeros((T, 0))
    return np.stack([np.bincount(knots[on], X[:, j], minlength=T)
                     for j in range(JZ.shape[1])], axis=1).reshape(T, JZ.shape[1])


def pooled_ar1(G: np.ndarray) -> float:
    """Lag-1 autocorrelation of the columns of G (T, k), pooled over the columns (each
    weighted by its variance), clipped to [0, 0.999]."""
    if len(G) < 3:
        return 0.0
    X = G - G.mean(axis=0)
    den = float(np.sum(X * X))
    if den <= 0:
        return 0.0
    return float(np.clip(np.sum(X[1:] * X[:-1]) / den, 0.0, 0.999))


def block_length(G: np.ndarray) -> int:
    """Block length b (knots) for the Bartlett/block meat of the series G (T, k): Andrews'
    plug-in b = 1.1447 (alpha T)^(1/3), alpha = 4 rho^2 / ((1 - rho)^2 (1 + rho)^2), rho
    the pooled AR(1) coefficient; at least 1, at most half the knots."""
    T = len(G)
    rho = pooled_ar1(G)
    if rho <= 0 or T < 4:
        return 1
    alpha = 4 * rho**2 / ((1 - rho) ** 2 * (1 + rho) ** 2)
    b = int(np.ceil(1.1447 * (alpha * T) ** (1 / 3)))
    return int(np.clip(b, 1, max(1, int(MAX_BLOCK_FRACTION * T))))


def block_meat(G: np.ndarray, b: int) -> np.ndarray:
    """(k, k) meat M = (1 / b) sum_t S_t S_t^T over the overlapping blocks S_t of b
    consecutive scores, rescaled to the T knots (T / (T - b + 1) blocks per knot)."""
    T, k = G.shape
    b = int(np.clip(b, 1, max(T, 1)))
    if T == 0:
        return np.zeros((k, k))
    C = np.vstack([np.zeros((1, k)), np.cumsum(G, axis=0)])
    S = C[b:] - C[:-b]  # (T - b + 1, k)
    return (S.T @ S) / b * (T / (T - b + 1))


def bartlett_factor(x: np.ndarray, b: int) -> float:
    """Long-run variance over variance of the series x with a Bartlett window of b lags,
    1 + 2 sum_{l < b} (1 - l / b) rho_l, at least 1 (a correlation never narrows)."""
    x = np.asarray(x, dtype=float) - np.mean(x)
    v = float(x @ x)
    if v <= 0 or b <= 1:
        return 1.0
    f = 1.0 + 2.0 * sum((1 - lag / b) * float(x[lag:] @ x[:-lag]) / v
                        for lag in range(1, min(b, len(x))))
    return max(f, 1.0)


def long_run_factors(r: np.ndarray, knots: np.ndarray, groups: dict[str, slice]
                     ) -> tuple[dict[str, float], int]:
    """Per residual group with knot rows: the long-run variance factor of its residuals
    summed per knot (:func:`bartlett_factor`), and the block length used (the largest of
    the groups', :func:`block_length` of each series)."""
    T = int(knots.max(initial=-1)) + 1
    out, b_max = {}, 1
    for g, s in groups.items():
        k = knots[s]
        if T == 0 or not np.any(k >= 0):
            continue
        series = np.zeros(T)
        np.add.at(series, k[k >= 0], r[s][k >= 0])
        b = block_length(series[:, None])
        out[g], b_max = bartlett_factor(series, b), max(b_max, b)
    return out, b_max
