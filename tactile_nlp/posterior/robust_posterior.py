"""The robust posterior of a solved NLP (the default, ``estimation.uncertainty.method:
robust``): the block sandwich of :mod:`tactile_nlp.posterior.robust_covariance` for the shape, the
first pose and the globals, and the hard motion model's own error, its size estimated from
the residuals, in two parts: a systematic one (each twist component off by the same
fraction over the log, :func:`systematic_error`) and a random walk (process noise of the
twist, :func:`model_error_pct`); optionally (``estimation.uncertainty.outline_error``, off
by default: measured too wide where it fires, docs/uncertainty.md) a third, an error by
position on the outline, the same at every visit of a stretch (:func:`outline_error`).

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

__all__ = ["bin_correlation", "chosen_drift", "drift_components", "hac_meat",
           "identified_axes", "model_error_pct", "outline_bins", "outline_error", "principal_axes",
           "split_half_variance", "visit_parity", "white_excess"]

TEMPLATE_FRAC = 0.01  # process noise of the template: 1 % of each twist component
MAX_MODEL_ERROR_PCT = 100.0  # the settings' bound of noise.motion_pct
EXCESS_SIGMA = 3.0  # the residuals' excess over white noise counts beyond this many sd
SYSTEMATIC_CHI2 = 11.34  # chi-square, 3 degrees of freedom, 99 %: a systematic error shows
SYSTEMATIC_COMPONENT_CHI2 = 6.63  # ... 1 degree of freedom, 99 %: a component it is in
SYSTEMATIC_HINT_CHI2 = 6.25  # ... 90 %: below the test, a hint that is said where it matters
MISSED_WIDER = 2.0  # ... where the bands it would add pass the bands' own sd this many times
OUTLINE_BINS = 36  # the outline's stretches: 10-degree bins of the contact's object-frame angle
OUTLINE_CORR_BINS = 1.0  # the outline error's correlation length between bins (Gaussian), bins
OUTLINE_LEVEL = 0.99  # the chi-square test's level for the outline error of one component
OUTLINE_GROUPS = ("D",)  # the residual groups the outline error is fitted to


def knots_of_rows(lin: Linearization) -> np.ndarray:
    """(m,) the knot of each residual row (-1: none), :func:`row_knots`."""
    knot, _ = lin.knot_of()
    return row_knots(lin.pose_part("J"), knot, lin.free)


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
    J = lin.pose_part("J")
    sel = rk[J.row] == knot[J.col]
    Jp = np.zeros((J.shape[0], 3))
    np.add.at(Jp, (J.row[sel], comp[J.col[sel]]), J.val[sel])
    return Jp


def _drift_design(lin: Linearization, tangent: Tangent, JZ: np.ndarray, K: np.ndarray,
                  x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(L0, M), each with a column per twist component c (x, y, theta): the poses' part of a
    drift the estimate keeps, L0 = (I - Z K V^T) S, and its part in the residuals,
    M = (I - J Z K (J Z)^T) J S, S = A_dep^-1 (D_t diag(twist_t)) along the chain
    (:func:`systematic_error`)."""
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
    return S - tangent.Z @ KVS, JS - JZ @ KVS


def _drift_fit(M: np.ndarray, r: np.ndarray, rk: np.ndarray, T: int
               ) -> tuple[np.ndarray, np.ndarray, float] | None:
    """(delta, its own (HAC) covariance, its chi-square) of the least-squares fit of the
    residuals r on the columns of M; None where M has not full rank."""
    MtM = M.T @ M
    if not np.all(np.isfinite(MtM)) or np.linalg.matrix_rank(MtM) < M.shape[1]:
        return None
    delta = np.linalg.solve(MtM, M.T @ r)
    inv = np.linalg.inv(MtM)
    G = knot_scores(M, r - M @ delta, rk, T)
    cov = inv @ block_meat(G, block_length(G)) @ inv
    try:
        t2 = float(delta @ np.linalg.solve(cov, delta))
    except np.linalg.LinAlgError:
        t2 = 0.0
    return delta, cov, t2


def _systematic(lin: Linearization, tangent: Tangent, JZ: np.ndarray, K: np.ndarray,
                x: np.ndarray, rk: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, np.ndarray, np.ndarray
                           ] | None:
    """(L0, delta, M delta, t2, cov, M) of :func:`systematic_error`'s fit of all three
    components, t2 delta's chi-square against cov, its own (HAC) covariance; None where M
    has not full rank."""
    L0, M = _drift_design(lin, tangent, JZ, K, x)
    found = _drift_fit(M, lin.r, rk, len(lin.poses))
    if found is None:
        return None
    delta, cov, t2 = found
    return L0, delta, M @ delta, t2, cov, M


def chosen_drift(L0: np.ndarray, M: np.ndarray, r: np.ndarray, rk: np.ndarray, T: int
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """(L, delta, fit) of :func:`systematic_error` from the drift's columns L0 (its part in
    the poses, n x k) and M (in the residuals r, m x k; ``rk`` the knot of each row, T
    knots; k = 3 twist components): the components :func:`drift_components` chooses (all
    of them where none passes alone) fitted again without the others; L = L0_c |delta_c|
    per chosen component c. None where their columns of M have not full rank."""
    chosen = drift_components(M, r, rk, T) or list(range(M.shape[1]))
    d = _drift_fit(M[:, chosen], r, rk, T)
    if d is None:
        return None
    delta = np.zeros(M.shape[1])
    delta[chosen] = d[0]
    return L0[:, chosen] * np.abs(d[0]), delta, M[:, chosen] @ d[0]


def drift_components(M: np.ndarray, r: np.ndarray, rk: np.ndarray, T: int,
                     chi2: float = SYSTEMATIC_COMPONENT_CHI2) -> list[int]:
    """The twist components a drift is in (forward selection): the component whose fit, added
    to those already chosen, gives it the largest chi-square against its own (HAC) noise,
    while that passes ``chi2`` (1 degree of freedom). The three columns of M can be nearly
    collinear (on the default job a drift of x and y in proportion changes the residuals
    hardly more than one of theta alone): the joint fit then spreads a theta drift over
    all three, each component within its own noise, and x and y get the bands of a drift
    that is not there."""
    chosen: list[int] = []
    while len(chosen) < M.shape[1]:
        best, best_c = chi2, -1
        for c in range(M.shape[1]):
            if c in chosen:
                continue
            found = _drift_fit(M[:, chosen + [c]], r, rk, T)
            if found is not None:
                z2 = found[0][-1] ** 2 / max(found[1][-1, -1], 1e-300)
                if z2 > best:
                    best, best_c = z2, c
        if best_c < 0:
            break
        chosen.append(best_c)
    return sorted(chosen)


def systematic_error(lin: Linearization, tangent: Tangent, JZ: np.ndarray, K: np.ndarray,
                     x: np.ndarray, rk: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A systematic motion error: each interval's twist off by the same fraction delta_c
    per component c (x, y, theta; a friction or pressure error that the model's physics
    misses, a discretisation error). The truth's poses then leave the model's by S delta,
    S = A_dep^-1 (D_t diag(twist_t)) along the chain; the estimate absorbs the part along
    its tangent space and keeps the rest, L0 delta, L0 = (I - Z K V^T) S, which shows in
    the residuals as M delta, M = (I - J Z K (J Z)^T) J S. Whether there is one: delta of
    all three components fitted to the residuals (least squares) and tested against its
    own noise (the fit's block sandwich, a chi-square test at 99 %). Where it is, the
    components it is in (:func:`drift_components`: each one's own test at 99 %; all three
    where none passes alone) are fitted again without the others, and each one's variance
    taken as delta_c^2; it reaches the other pose components only through the chain, L0.
    Returns (L, the n x k factor L0_c |delta_c| of the covariance it adds, a column per
    chosen component; delta, zero in the components not chosen and where the test finds
    none; its fit to the residuals, M delta). ``rk``: the knot of each residual row."""
    none = np.zeros((lin.n, 0)), np.zeros(3), np.zeros_like(lin.r)
    found = _systematic(lin, tangent, JZ, K, x, rk)
    if found is None or found[3] <= SYSTEMATIC_CHI2:
        return none
    chosen = chosen_drift(found[0], found[5], lin.r, rk, len(lin.poses))
    return none if chosen is None else chosen


def systematic_missed(lin: Linearization, tangent: Tangent, JZ: np.ndarray, K: np.ndarray,
                      x: np.ndarray, rk: np.ndarray
                      ) -> tuple[np.ndarray, np.ndarray, float] | None:
    """A systematic motion error the 99 % test leaves out of the bands although the
    residuals hint at it (t2 past SYSTEMATIC_HINT_CHI2, 90 %): (L, the n x k factor it
    would add, as :func:`systematic_error` would give it; delta; t2). None where there is
    no such hint. The test is all or nothing: one log edited by a few rows moved t2 from 24
    to 8.2 and its pose bands 15 times narrower, with the same estimate and error."""
    found = _systematic(lin, tangent, JZ, K, x, rk)
    if found is None or not SYSTEMATIC_HINT_CHI2 < found[3] <= SYSTEMATIC_CHI2:
        return None
    chosen = chosen_drift(found[0], found[5], lin.r, rk, len(lin.poses))
    if chosen is None:
        return None
    return chosen[0], chosen[1], found[3]


def outline_bins(contacts: np.ndarray, poses: np.ndarray, bins: int = OUTLINE_BINS
                 ) -> np.ndarray:
    """(T,) the outline stretch of each knot: the bin (of ``bins`` equal ones) of its
    contact's angle about the object's origin in the object frame of its pose (T, 3), -1
    where the contact (T, 2, world) is not finite. From the estimate, no truth."""
    d = np.asarray(contacts, dtype=float) - poses[:, :2]
    c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
    ang = np.arctan2(-s * d[:, 0] + c * d[:, 1], c * d[:, 0] + s * d[:, 1])
    out = np.full(len(ang), -1, dtype=int)
    ok = np.isfinite(ang)
    out[ok] = np.floor((ang[ok] + np.pi) / (2 * np.pi) * bins).astype(int) % bins
    return out


def bin_correlation(used: np.ndarray, bins: int, length: float = OUTLINE_CORR_BINS
                    ) -> np.ndarray:
    """(k, k) the correlation of the outline error between the bins ``used`` (indices of a
    circle of ``bins``): exp(-d^2 / 2 length^2), d the circular distance in bins (the
    identity for length 0): the error is smooth along the outline."""
    u = np.asarray(used, dtype=int)
    if length <= 0:
        return np.eye(len(u))
    d = np.abs(u[:, None] - u[None, :])
    d = np.minimum(d, bins - d)
    return np.exp(-0.5 * (d / length) ** 2)


def visit_parity(bins: np.ndarray) -> np.ndarray:
    """(T,) the parity (0, 1) of the visit of its stretch each knot belongs to, -1 where it
    has no stretch: a visit is a run of consecutive knots in one stretch, counted per
    stretch in time order. Alternate visits of a stretch are a revolution or more apart."""
    b = np.asarray(bins, dtype=int)
    out = np.full(len(b), -1, dtype=int)
    count: dict[int, int] = {}
    prev = -2
    for t, v in enumerate(b):
        if v < 0:
            prev = -2
            continue
        if v != prev:
            count[v] = count.get(v, -1) + 1
        out[t] = count[v] % 2
        prev = v
    return out


def split_half_variance(a_odd: np.ndarray, a_even: np.ndarray, cross: np.ndarray,
                        weights: np.ndarray, level: float = OUTLINE_LEVEL
                        ) -> tuple[float, float]:
    """The variance s2 of an error the same at every visit of a stretch, from its estimates
    on the odd and on the even visits of each stretch (k stretches): their noises are
    independent (a revolution apart), so E[a_odd a_even] = s2 whatever the noise's level
    (``cross``: the fit's own covariance of the two, subtracted). s2 the weighted mean of
    the products, zero unless it exceeds its standard error times the one-sided normal
    quantile at ``level`` (noise explains it). Returns (s2, its z)."""
    from statistics import NormalDist  # scipy.stats costs seconds to import

    p = np.asarray(a_odd) * np.asarray(a_even) - np.asarray(cross)
    w = np.asarray(weights, dtype=float)
    ok = np.isfinite(p) & np.isfinite(w) & (w > 0)
    p, w = p[ok], w[ok]
    if len(p) < 3:
        return 0.0, 0.0
    m = float(w @ p / w.sum())
    se = float(np.sqrt(np.sum(w**2 * (p - m) ** 2)) / w.sum())
    z = m / se if se > 0 else 0.0
    return (m if z > NormalDist().inv_cdf(level) else 0.0), z


def outline_error(lin: Linearization, tangent: Tangent, JZ: np.ndarray, K: np.ndarray,
                  x: np.ndarray, rk: np.ndarray, bins: np.ndarray, residual: np.ndarray,
                  n_bins: int = OUTLINE_BINS, groups: tuple[str, ...] = OUTLINE_GROUPS
                  ) -> tuple[np.ndarray, np.ndarray, float]:
    """A motion-model error indexed by the position on the outline: each twist component
    off by a fraction a_bc while the contact lies in outline stretch b (``bins``, from
    :func:`outline_bins`), the same at every visit of that stretch (an engine's contact or
    a pressure distribution that slides the object the same way along the same edge),
    smooth between neighbouring stretches (:func:`bin_correlation`). As
    :func:`systematic_error` with columns per stretch, visit parity
    (:func:`visit_parity`) and component: S along the chain, the residuals' part M, the
    poses' part the estimate keeps L; fitted to ``residual`` (the residuals less the
    systematic error's fit) in the rows of ``groups`` (the contacts' distances: the
    normals' residuals at the corners are the contact model's misfit, which repeats at
    every visit as well), the fit's noise its block sandwich; the variance s_c^2 of each
    component from the odd and the even visits' estimates, :func:`split_half_variance`
    (what repeats is in both, the noise in one). Returns (L, the n x k factor of the
    covariance it adds, the stretch's columns' L C^1/2 s_c; s_c, (3,), fractions of the
    twist; the sum of squares it puts into the residuals, sum_c s_c^2 tr(M_c C M_c^T),
    which the random walk of :func:`model_error_pct` must not count again)."""
    ch = tangent.chain
    P = lin.poses
    T = len(P)
    none = np.zeros((lin.n, 0)), np.zeros(3), 0.0
    q = np.asarray(x, dtype=float)[P]
    twist = np.vstack([np.zeros((1, 3)), np.diff(q, axis=0)])
    rhs0 = np.linalg.inv(ch.Dinv) * twist[:, None, :]
    rhs0[~ch.pivot_mask] = 0.0
    bins = np.asarray(bins, dtype=int)
    used = np.unique(bins[bins >= 0])
    if not len(used) or not any(g in lin.groups for g in groups):
        return none
    k = len(used)
    par = visit_parity(bins)
    mask = ((bins[:, None, None] == used[None, :, None])
            & (par[:, None, None] == np.arange(2)[None, None, :])).astype(float)  # (T,k,2)
    rhs = (rhs0[:, :, None, None, :] * mask[:, None, :, :, None]).reshape(T, 3, 6 * k)
    S = np.zeros((lin.n, 6 * k))
    S[P] = ch.solve(rhs)  # column (2 j + h) 3 + c: stretch used[j], parity h, component c
    JS = lin.J.dot(S, support=lin.pose_mask())  # S is zero off the poses
    KVS = K @ (JZ.T @ JS)
    keep = np.zeros(len(residual), dtype=bool)
    for g in groups:
        if g in lin.groups:
            keep[lin.groups[g]] = True
    M = JS[keep] - JZ[keep] @ KVS
    res = np.asarray(residual, dtype=float)[keep]
    MtM = M.T @ M
    inv = np.linalg.pinv(MtM, rcond=1e-10)
    a = inv @ (M.T @ res)
    G = knot_scores(M, res - M @ a, rk[keep], T)
    noise = inv @ block_meat(G, block_length(G)) @ inv
    both = mask.any(axis=0).all(axis=1)  # stretches visited at both parities
    sd, explained = np.zeros(3), 0.0
    Mb = M.reshape(len(res), k, 2, 3).sum(axis=2)  # (rows, k, 3): a stretch's columns
    C = bin_correlation(used, n_bins)
    for c in range(3):
        o = (np.arange(k) * 2) * 3 + c
        e = o + 3
        o, e = o[both], e[both]
        nd = np.diag(noise)
        w = 1.0 / np.sqrt(np.maximum(nd[o] * nd[e], 1e-300))
        s2, _ = split_half_variance(a[o], a[e], noise[o, e], w)
        sd[c] = np.sqrt(s2)
        explained += s2 * float(np.trace(Mb[:, :, c].T @ Mb[:, :, c] @ C))
    if not np.any(sd):
        return none
    wc, U = np.linalg.eigh(C)
    root = U * np.sqrt(np.maximum(wc, 0.0))  # C = root root^T
    L0 = (S - tangent.Z @ KVS).reshape(lin.n, k, 2, 3).sum(axis=2)
    L = np.einsum("nbc,bk,c->nkc", L0, root, sd).reshape(lin.n, -1)
    return L[:, np.tile(sd > 0, k)], sd, explained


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


def principal_axes(shape_cov: np.ndarray, ratio: float = 10.0
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per control point (shape_cov N x 2 x 2): the principal directions of its covariance
    (N x 2 x 2, row j the j-th unit vector, the smallest std first), the std along each
    (N x 2, mm) and whether the data identify it (its std at most ``ratio`` times the
    smallest): the directions the data fix and those the priors hold."""
    C = 0.5 * (np.asarray(shape_cov, dtype=float) + np.swapaxes(shape_cov, 1, 2))
    w, U = np.linalg.eigh(C)  # ascending
    sd = np.sqrt(np.maximum(w, 0.0))
    ok = sd <= ratio * np.maximum(sd[:, :1], 1e-12)
    return np.swapaxes(U, 1, 2), sd, ok


def timed(f: Any, *args: Any) -> tuple[Any, float]:
    """f(*args) and its wall time, s."""
    t0 = time.perf_counter()
    out = f(*args)
    return out, time.perf_counter() - t0
