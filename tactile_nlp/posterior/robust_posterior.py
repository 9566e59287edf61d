"""The robust posterior of a solved NLP (the default, ``estimation.uncertainty.method:
robust``): the block sandwich of :mod:`tactile_nlp.posterior.robust_covariance` for the shape, the
first pose and the globals, and the hard motion model's own error, its size estimated from
the residuals, in two parts: a systematic one (each twist component off by the same
fraction over the log, :func:`systematic_error`) and a random walk (process noise of the
twist, :func:`model_error_pct`).

Why both. With hard motion every pose is the motion model integrated from the first pose:
the sandwich widens what the data decide (shape, c, first pose), but a model whose motion
drifts from the truth (friction, pressure distribution, discretisation) moves every later
pose by an error the constraints hide. Its systematic part is fitted to the residuals
(least squares on the part of its effect the estimate cannot absorb); what remains of the
residuals' sum of squares beyond white noise (white noise's level from the first
differences of each residual series, which a slow drift hardly changes) is taken as
per-step process noise of the twist (``noise.motion_pct``): that excess divided by what
1 % of process noise adds to the sum after the fit. Assumptions: the motion error is a
constant fraction of the twist plus a random walk; white sensor noise is rough from knot to
knot; a smooth drift of the residuals is the motion's; the part of a systematic error that
the shape or c can absorb is invisible in the residuals and not in the bands.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from tactile_nlp.posterior.covariance import Linearization, NullspaceCovariance, Tangent
from tactile_nlp.posterior.robust_covariance import block_length, block_meat, knot_scores, row_knots

__all__ = ["hac_meat", "identified_axes", "model_error_pct", "white_excess"]

TEMPLATE_FRAC = 0.01  # process noise of the template: 1 % of each twist component
MAX_MODEL_ERROR_PCT = 100.0  # the settings' bound of noise.motion_pct
EXCESS_SIGMA = 3.0  # the residuals' excess over white noise counts beyond this many sd
SYSTEMATIC_CHI2 = 11.34  # chi-square, 3 degrees of freedom, 99 %: a systematic error shows


def knots_of_rows(lin: Linearization) -> np.ndarray:
    """(m,) the knot of each residual row (-1: none), :func:`row_knots`."""
    knot, _ = lin.knot_of()
    return row_knots(lin.J, knot, lin.free)


def hac_meat(lin: Linearization, JZ: np.ndarray, s2: dict[str, float], rk: np.ndarray
             ) -> tuple[np.ndarray, int]:
    """(meat, block length): the block meat of the knots' scores (blocks of
    :func:`residual_block_length` knots) plus the model-based meat
    s_g^2 (J_g Z)^T (J_g Z) of the rows that belong to no knot (priors)."""
    G = knot_scores(JZ, lin.r, rk, len(lin.poses))
    b = residual_block_length(lin, rk)
    meat = block_meat(G, b)
    for g, s in lin.groups.items():
        off = rk[s] < 0
        if np.any(off):
            Jg = JZ[s][off]
            meat = meat + s2[g] * (Jg.T @ Jg)
    return meat, b


def residual_block_length(lin: Linearization, rk: np.ndarray) -> int:
    """The block length from the residuals' autocorrelation: the largest of
    :func:`block_length` over the residual groups' series summed per knot (the scores'
    own series would do where the tangent coordinates are global, but not where each pose
    is a coordinate of its own: soft motion)."""
    T = len(lin.poses)
    b = 1
    for s in lin.groups.values():
        k = rk[s]
        on = k >= 0
        if np.any(on):
            series = np.zeros(T)
            np.add.at(series, k[on], lin.r[s][on])
            b = max(b, block_length(series[:, None]))
    return b


def white_excess(lin: Linearization, rk: np.ndarray) -> float:
    """Sum over the residual groups with knot rows of r_g^T r_g minus what white noise
    explains: m_g times half the mean square first difference of the group's residuals
    summed per knot (a smooth drift hardly changes the differences). Zero unless it exceeds
    EXCESS_SIGMA times its own noise under white residuals (about sqrt(3.5 T) v_g per
    group, v_g the white variance of its series: the sum of squares and the differences'
    estimate are both noisy)."""
    T = len(lin.poses)
    out, noise2 = 0.0, 0.0
    for s in lin.groups.values():
        k = rk[s]
        on = k >= 0
        if T < 3 or not np.any(on):
            continue
        series = np.zeros(T)
        np.add.at(series, k[on], lin.r[s][on])
        rr = lin.r[s][on]
        white = float(np.sum(np.diff(series) ** 2)) / (2 * (T - 1)) * T
        out += float(rr @ rr) - white
        noise2 += 3.5 * T * (white / T) ** 2
    return out if out > EXCESS_SIGMA * np.sqrt(noise2) else 0.0


def _pose_rows(lin: Linearization, rk: np.ndarray) -> np.ndarray:
    """(m, 3) each knot row's Jacobian with respect to its own knot's pose."""
    knot, comp = lin.knot_of()
    J = lin.J
    sel = (knot[J.col] >= 0) & lin.free[J.col] & (rk[J.row] == knot[J.col])
    Jp = np.zeros((J.shape[0], 3))
    np.add.at(Jp, (J.row[sel], comp[J.col[sel]]), J.val[sel])
    return Jp


def systematic_error(lin: Linearization, tangent: Tangent, JZ: np.ndarray, K: np.ndarray,
                     x: np.ndarray, rk: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """A systematic motion error: each interval's twist off by the same fraction delta_c
    per component c (x, y, theta; a friction or pressure error that the model's physics
    misses, a discretisation error). The truth's poses then leave the model's by S delta,
    S = A_dep^-1 (D_t diag(twist_t)) along the chain; the estimate absorbs the part along
    its tangent space and keeps the rest, L0 delta, L0 = (I - Z K V^T) S, which shows in
    the residuals as M delta, M = (I - J Z K (J Z)^T) J S. delta is fitted to the
    residuals (least squares), and each component's variance taken as delta_c^2 where delta
    differs from zero by more than its own noise (the fit's block sandwich, a chi-square
    test at 99 %), none elsewhere: (L,
    the n x 3 factor L0 diag(sd) of the covariance it adds; delta, zero where the test
    finds none; the residual sum of squares it explains). ``rk``: the knot of each residual row."""
    ch = tangent.chain
    P = lin.poses
    q = np.asarray(x, dtype=float)[P]
    twist = np.vstack([np.zeros((1, 3)), np.diff(q, axis=0)])
    D = np.linalg.inv(ch.Dinv)
    rhs = D * twist[:, None, :]  # D_t diag(twist_t): column c perturbs component c
    rhs[~ch.pivot_mask] = 0.0
    S = np.zeros((lin.n, 3))
    S[P] = ch.solve(rhs)
    JS = lin.J.dot(S)
    KVS = K @ (JZ.T @ JS)
    M = JS - JZ @ KVS
    MtM = M.T @ M
    if not np.all(np.isfinite(MtM)) or np.linalg.matrix_rank(MtM) < 3:
        return np.zeros((lin.n, 0)), np.zeros(3), 0.0
    delta = np.linalg.solve(MtM, M.T @ lin.r)
    fit = M @ delta
    inv = np.linalg.inv(MtM)
    G = knot_scores(M, lin.r - fit, rk, len(P))
    cov = inv @ block_meat(G, block_length(G)) @ inv  # delta's own (HAC) covariance
    try:
        t2 = float(delta @ np.linalg.solve(cov, delta))
    except np.linalg.LinAlgError:
        t2 = 0.0
    # the error's variance delta^2 where the residuals show it (a chi-square test of delta
    # against its own noise at 99 %); none where noise explains it
    var = delta**2 if t2 > SYSTEMATIC_CHI2 else np.zeros(3)
    if not np.any(var):
        return np.zeros((lin.n, 0)), np.zeros(3), 0.0
    return (S - tangent.Z @ KVS) * np.sqrt(var), delta, float(fit @ fit)


def model_error_pct(lin: Linearization, template: NullspaceCovariance, rk: np.ndarray,
                    explained: float = 0.0) -> float:
    """The motion model's error as process noise, % of each step's twist, from the
    residuals (module docstring): excess / (tr(J S J^T) - tr(K V^T S V)), S the poses'
    covariance under the ``template``'s process noise (TEMPLATE_FRAC of each twist: its
    constraint-noise part); ``explained``: the part of the excess a systematic error
    explains (:func:`systematic_error`); 0 where the residuals show no excess."""
    excess = white_excess(lin, rk) - explained
    if excess <= 0 or template.Y is None:
        return 0.0
    on = rk >= 0
    Jp = _pose_rows(lin, rk)[on]
    raw = float(np.sum((Jp[:, None, :] @ template.chain_blocks[rk[on]])[:, 0, :] * Jp))
    fitted = float(np.trace(template.K @ (template.V.T @ template.Y)))
    denom = raw - fitted
    if denom <= 1e-12 * max(raw, 1e-300):
        return 0.0
    return float(min(100 * TEMPLATE_FRAC * np.sqrt(excess / denom), MAX_MODEL_ERROR_PCT))


def identified_axes(shape_cov: np.ndarray, normals: np.ndarray, ratio: float = 10.0
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per control point: the std along the outline normal and along the tangent (mm), and
    whether the tangential direction is identified (its std at most ``ratio`` times the
    normal one): a point on a straight edge can slide along it without changing the fit."""
    t = np.column_stack([-normals[:, 1], normals[:, 0]])
    sn = np.sqrt(np.maximum(np.einsum("ni,nij,nj->n", normals, shape_cov, normals), 0.0))
    st = np.sqrt(np.maximum(np.einsum("ni,nij,nj->n", t, shape_cov, t), 0.0))
    return sn, st, st <= ratio * np.maximum(sn, 1e-12)


def timed(f: Any, *args: Any) -> tuple[Any, float]:
    """f(*args) and its wall time, s."""
    t0 = time.perf_counter()
    out = f(*args)
    return out, time.perf_counter() - t0
