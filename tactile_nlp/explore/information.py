"""The linearised information of predicted contacts about the shape.

The shape is the polygon of the N control points s_i (object frame); its parameters are
ordered as the estimator's decision vector orders them, (x_0..x_N-1, y_0..y_N-1). A contact
observed at object-frame point q on edge (s_i, s_i+1), at fraction lam along it, with the
edge's outward unit normal n, measures the signed distance

    r(s) = n . (q - ((1 - lam) s_i + lam s_i+1))

with noise sigma (mm); its Jacobian row is -n (1 - lam) on s_i and -n lam on s_i+1 (lam
and n held: their derivatives multiply r, which is 0 on the outline). The Fisher information
of m such contacts is J^T J / sigma^2, added to the current information matrix.

The score is the log-det (D-optimal) reduction: the expected entropy reduction of the
Gaussian posterior, i.e. the mutual information of the predicted contacts and the shape.
It is independent of how the shape is parametrised (any invertible linear reparametrisation
adds a constant to both log-dets), it saturates on directions already known (a second
contact where one was seen gains little), and, by the determinant lemma, it needs only
the current covariance Sigma (never its inverse, which the gauge and the centroid
constraint make singular): gain = log det(I_m + J Sigma J^T / sigma^2). The trace
(A-optimal) would be dominated by the largest variances, depends on the units of the
parameters, and rewards a contact that halves one large variance as much as many that
improve the whole outline.
"""

from __future__ import annotations

import numpy as np


def outline_point(shape: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray,
                                                             np.ndarray, np.ndarray]:
    """Points of the closed polygon ``shape`` (N, 2) at arc-length fractions ``u`` (m,) in
    [0, 1): (points (m, 2), outward normals (m, 2), edge index (m,), fraction on the edge)."""
    s = np.asarray(shape, dtype=float)
    e = np.roll(s, -1, axis=0) - s
    length = np.hypot(e[:, 0], e[:, 1])
    cum = np.concatenate([[0.0], np.cumsum(length)])
    arc = (np.asarray(u, dtype=float) % 1.0) * cum[-1]
    i = np.clip(np.searchsorted(cum, arc, side="right") - 1, 0, len(s) - 1)
    lam = (arc - cum[i]) / length[i]
    pts = s[i] + lam[:, None] * e[i]
    nrm = np.column_stack([e[i, 1], -e[i, 0]]) / length[i, None]  # CCW: outward is right
    return pts, nrm, i, lam


def arc_fraction(shape: np.ndarray, point: np.ndarray) -> float:
    """The arc-length fraction in [0, 1) of the outline point nearest to ``point`` (2,)."""
    s = np.asarray(shape, dtype=float)
    e = np.roll(s, -1, axis=0) - s
    length = np.hypot(e[:, 0], e[:, 1])
    w = np.asarray(point, dtype=float) - s
    lam = np.clip(np.einsum("ij,ij->i", w, e) / length**2, 0.0, 1.0)
    d = np.hypot(*(w - lam[:, None] * e).T)
    i = int(np.argmin(d))
    cum = np.concatenate([[0.0], np.cumsum(length)])
    return float((cum[i] + lam[i] * length[i]) / cum[-1])


def contact_jacobian(n_points: int, edge: np.ndarray, lam: np.ndarray,
                     normal: np.ndarray) -> np.ndarray:
    """(m, 2N) rows d r / d (x, y) of the contacts' signed distances (module docstring)."""
    edge = np.asarray(edge, dtype=int)
    m = len(edge)
    J = np.zeros((m, 2 * n_points))
    rows = np.arange(m)
    nxt = (edge + 1) % n_points
    for idx, wgt in ((edge, 1.0 - lam), (nxt, lam)):
        np.add.at(J, (rows, idx), -wgt * normal[:, 0])
        np.add.at(J, (rows, n_points + idx), -wgt * normal[:, 1])
    return J


def signed_distance(shape: np.ndarray, point: np.ndarray) -> float:
    """Signed distance (outside > 0) of ``point`` from the convex CCW polygon ``shape``."""
    s = np.asarray(shape, dtype=float)
    e = np.roll(s, -1, axis=0) - s
    w = np.asarray(point, dtype=float) - s
    lam = np.clip(np.einsum("ij,ij->i", w, e) / np.einsum("ij,ij->i", e, e), 0.0, 1.0)
    d = np.hypot(*(w - lam[:, None] * e).T)
    outside = np.any(e[:, 0] * w[:, 1] - e[:, 1] * w[:, 0] < 0)
    return float(d.min() if outside else -d.min())


def fisher(J: np.ndarray, sigma_mm: float) -> np.ndarray:
    """The Fisher information J^T J / sigma^2 of contacts with Jacobian ``J``."""
    return J.T @ J / sigma_mm**2


def logdet_gain(cov: np.ndarray, J: np.ndarray, sigma_mm: float) -> float:
    """log det(Sigma) - log det(Sigma') of the Gaussian update by the contacts ``J``:
    log det(I_m + J Sigma J^T / sigma^2) (the determinant lemma; Sigma may be singular)."""
    if len(J) == 0:
        return 0.0
    S = np.eye(len(J)) + J @ cov @ J.T / sigma_mm**2
    sign, val = np.linalg.slogdet(0.5 * (S + S.T))
    return float(val) if sign > 0 else 0.0


def logdet_gains(cov: np.ndarray, J: np.ndarray, sigma_mm: float) -> np.ndarray:
    """:func:`logdet_gain` of a stack of contact sets ``J`` (k, m, 2N): (k,) gains."""
    if J.shape[1] == 0:
        return np.zeros(len(J))
    S = np.eye(J.shape[1])[None] + J @ cov @ J.transpose(0, 2, 1) / sigma_mm**2
    sign, val = np.linalg.slogdet(0.5 * (S + S.transpose(0, 2, 1)))
    return np.where(sign > 0, val, 0.0)


def updated_covariance(cov: np.ndarray, J: np.ndarray, sigma_mm: float) -> np.ndarray:
    """Sigma' = Sigma - Sigma J^T (sigma^2 I + J Sigma J^T)^-1 J Sigma (the Kalman form of
    (Sigma^-1 + J^T J / sigma^2)^-1, valid for a singular Sigma)."""
    K = cov @ J.T @ np.linalg.inv(sigma_mm**2 * np.eye(len(J)) + J @ cov @ J.T)
    return cov - K @ J @ cov
