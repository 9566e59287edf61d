"""The arrival cost of a moving-horizon estimator: a Gaussian prior that summarises what
left the window, from the Gauss-Newton information at the last solution.

When the window moves on, the residual rows that involve a variable leaving it (the
oldest knots' poses) leave with it. Linearised at the solution v*, those rows say
``||J dv + r||^2`` subject to the linearised equality constraints ``A dv = 0`` (hard
motion constraints of the leaving intervals); minimising over the leaving variables (the
hidden ones) leaves a quadratic in the kept ones, ``||R (y - mean)||^2 + const``: the
standard MHE arrival cost, i.e. marginalisation by Schur complement, done here in
square-root form (projections and a QR, never forming J^T J), so that it is exact for a
linear-Gaussian model: there the window's estimates equal the full-information ones (the
Kalman smoother's), tests/test_arrival.py.

Everything is dense: a window has tens to a few hundred variables. The linear algebra is
numpy; the residual Jacobian comes from the window NLP (tactile_nlp.online.window). This is the
only place that knows what an arrival cost is; a covariance (the inverse of R^T R) of the
kept variables is one ``numpy.linalg.inv`` away (:func:`covariance`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class GaussianPrior:
    """The prior ``||R (y - mean)||^2`` on a vector y: R is the square-root information
    (upper triangular, k x k; rows of zeros where y is not informed)."""

    R: np.ndarray
    mean: np.ndarray
    given_offset: np.ndarray | None = None  # R mean as given (from_offset), kept exactly

    @classmethod
    def none(cls, k: int, mean: np.ndarray | None = None) -> GaussianPrior:
        """No information at all (R = 0)."""
        return cls(np.zeros((k, k)), np.zeros(k) if mean is None else np.asarray(mean, float))

    @classmethod
    def from_offset(cls, r: np.ndarray, r_mean: np.ndarray, rtol: float = 1e-12) -> GaussianPrior:
        """The prior ``||R y - r_mean||^2``: its mean by least squares (free, min-norm,
        where R informs nothing)."""
        r, b = np.asarray(r, float).copy(), np.asarray(r_mean, float).ravel().copy()
        return cls(r, np.linalg.lstsq(r, b, rcond=rtol)[0], b)

    def residual(self, y: np.ndarray) -> np.ndarray:
        return self.R @ (np.asarray(y, float) - self.mean)

    @property
    def offset(self) -> np.ndarray:
        """R mean (the prior's residual is R y - offset)."""
        return self.R @ self.mean if self.given_offset is None else self.given_offset

    @property
    def information(self) -> np.ndarray:
        """R^T R."""
        return self.R.T @ self.R


def null_space(a: np.ndarray, rtol: float = 1e-12) -> np.ndarray:
    """Orthonormal basis (n x d) of {v : a v = 0}; the identity for a matrix without rows."""
    n = a.shape[1]
    if a.shape[0] == 0:
        return np.eye(n)
    _, s, vt = np.linalg.svd(a, full_matrices=True)
    rank = int(np.sum(s > rtol * max(s[0], 1.0))) if s.size else 0
    return vt[rank:].T


def _orthonormal_columns(m: np.ndarray, rtol: float = 1e-12) -> np.ndarray:
    """Orthonormal basis of the column space of m."""
    if m.shape[1] == 0:
        return np.zeros((m.shape[0], 0))
    u, s, _ = np.linalg.svd(m, full_matrices=False)
    rank = int(np.sum(s > rtol * max(s[0] if s.size else 0.0, 1e-300)))
    return u[:, :rank]


def marginalize(
    jac: np.ndarray,
    res: np.ndarray,
    constraints: np.ndarray,
    keep: np.ndarray,
    rtol: float = 1e-12,
) -> GaussianPrior:
    """The prior on the kept variables left by ``min ||jac dv + res||^2 s.t.
    constraints dv = 0`` over the others, as ``||R (dy - mean)||^2`` (+ a constant).

    ``jac`` (rows x n) and ``res`` (rows) are the leaving residual rows linearised at the
    solution, ``constraints`` (m x n) the linearised equality constraints among them (zero
    at the solution), ``keep`` the indices of the kept variables y in v. ``dy`` and
    ``mean`` are offsets from the solution's y. The constraints may determine hidden
    variables from kept ones (hard motion) or leave some free (they are then minimised
    over: the Schur complement); a constraint among the kept variables alone is not carried
    (the caller keeps it, as the window keeps the centroid gauge).
    """
    jac = np.atleast_2d(np.asarray(jac, float))
    res = np.asarray(res, float).ravel()
    keep = np.asarray(keep, dtype=int)
    k = len(keep)
    z = null_space(np.asarray(constraints, float).reshape(-1, jac.shape[1]), rtol)
    u, s, vt = np.linalg.svd(z[keep], full_matrices=True)  # what y sees of the free directions
    rank = int(np.sum(s > rtol * max(s[0] if s.size else 0.0, 1.0)))
    jz = jac @ z
    seen, hidden = jz @ vt[:rank].T, jz @ vt[rank:].T
    q = _orthonormal_columns(hidden, rtol)  # minimise over the directions y does not see
    seen = seen - q @ (q.T @ seen)
    res = res - q @ (q.T @ res)
    # y = U1 S1 a on the seen directions: the cost in dy is ||seen S1^-1 U1^T dy + res||^2
    m = (seen / s[:rank]) @ u[:, :rank].T
    if m.shape[0] < k:  # fewer rows than kept variables: pad (zero rows change nothing)
        m = np.vstack([m, np.zeros((k - m.shape[0], k))])
        res = np.r_[res, np.zeros(k - len(res))]
    qm, r = np.linalg.qr(m, mode="reduced")
    b = qm.T @ res  # the cost is ||r dy + b||^2 + (what r cannot reach: a constant)
    mean = -np.linalg.lstsq(r, b, rcond=rtol)[0]
    return GaussianPrior(r, mean)


def covariance(prior: GaussianPrior) -> np.ndarray:
    """(R^T R)^-1 of an informative prior (raises on a singular one)."""
    return np.linalg.inv(prior.information)
