"""A moving-block bootstrap over the knots: the reference the robust covariance is measured
against (benchmarks/uncertainty_robust.py), by re-solving rather than by linear algebra.

Each replicate puts back the residuals of the solution in resampled blocks of consecutive
knots (Kuensch 1989, for a fixed design: the residual bootstrap of a regression with
serially correlated errors) and solves the same NLP again from the estimate:

- a knot's contact point is its fitted point (the observed one moved along the associated
  edge's normal by the signed distance D the fit leaves, so that it lies on the estimated
  outline) plus the distance residual of the knot the resampled block puts there, along
  that normal;
- its normal is the fitted edge normal (the observed one minus the residual G) plus the
  resampled knot's G, renormalised, in the world frame of its own pose.

Blocks of ``block`` knots (default: the robust covariance's ``block_knots``) start at
uniform knots, ceil(T / block) of them, laid end to end. ``kind="wild"`` keeps each knot's
own residual and multiplies it by one standard normal factor per block (a block wild
bootstrap): the residuals at the corners are larger than on the edges, and a resample
moves them onto an edge. The spread of the replicates'
estimates is the bootstrap covariance: nonlinear (the softmin's association at a corner,
the kinks of stick and slide are solved, not linearised), but, like the block sandwich, of
the data's errors only: the raw steps that drive the motion model are kept as logged, so a
model error the fit absorbs (a drift of the motion, a biased shape) shows in neither.
It costs ``replicates`` solves (warm: a few IPOPT iterations each).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from tactile_nlp.config.estimation_settings import SolverSpec
from tactile_nlp.estimate.outcome import Estimate
from tactile_nlp.estimate.solver import make_solver, solve

__all__ = ["Bootstrap", "Fitted", "block_indices", "block_multipliers", "fitted_observations",
           "moving_block_bootstrap"]


@dataclass
class Bootstrap:
    """The replicates of a moving-block bootstrap and their spread."""

    block: int  # knots per block
    replicates: np.ndarray  # (B, n) the converged replicates' solutions
    failed: int  # replicates IPOPT did not converge (left out)
    time_s: float

    def covariance(self, idx: np.ndarray) -> np.ndarray:
        """Covariance (k, k) of the variables ``idx`` over the replicates."""
        X = self.replicates[:, np.asarray(idx, dtype=int)]
        if len(X) < 2:
            return np.full((X.shape[1], X.shape[1]), np.nan)
        return np.atleast_2d(np.cov(X, rowvar=False))

    def pose_var(self, poses: np.ndarray) -> np.ndarray:
        """(T, 3) variance of x, y, theta at each knot; ``poses`` (T, 3) their x indices."""
        X = self.replicates[:, poses]
        return X.var(axis=0, ddof=1) if len(X) > 1 else np.full(poses.shape, np.nan)

    def shape_cov(self, n_points: int) -> np.ndarray:
        """(N, 2, 2) covariance of each control point (object frame)."""
        out = np.empty((n_points, 2, 2))
        for i in range(n_points):
            out[i] = self.covariance(np.array([i, n_points + i]))
        return out


@dataclass
class Fitted:
    """The knots' data as the fit sees them: what the bootstrap puts residuals back on."""

    contact: np.ndarray  # (T, 2) the observed contact moved onto the estimated outline
    edge_normal: np.ndarray  # (T, 2) the fitted edge normal, world frame
    normal: np.ndarray  # (T, 2) the unit edge normal the distance residual is along
    d: np.ndarray  # (T,) signed distance residual, mm
    g: np.ndarray  # (T, 2) normal residual, object frame
    theta: np.ndarray  # (T,) the estimated rotation of each knot
    field: slice  # where the knots' contacts and normals sit in p


def fitted_observations(result: Estimate) -> tuple[Any, Fitted]:
    """The linearisation at the solution and the knots' fitted data (module docstring).
    Raises ValueError where the NLP has no per-knot distance and normal residuals."""
    from tactile_nlp.posterior.uncertainty import linearize

    nlp, x = result.nlp, np.asarray(result.solve.x, dtype=float)
    lin = linearize(nlp, x, result.p, result.lbx, result.ubx)
    lay = nlp.layout
    T = lay.n_knots
    if "D" not in lin.groups or "G" not in lin.groups or "obs" not in lay.p_fields:
        raise ValueError("the bootstrap needs the distance (D) and normal (G) residuals")
    sD, sG = lin.groups["D"], lin.groups["G"]
    if sD.stop - sD.start != T or sG.stop - sG.start != 2 * T:
        raise ValueError("the bootstrap needs one D and two G residual rows per knot")
    w = dict(zip(lay.weight_keys, result.p[lay.p_fields["weights"]]))
    d = lin.r[sD] / np.sqrt(float(w["D"]))
    g = lin.r[sG].reshape(T, 2) / np.sqrt(float(w["G"]))
    theta = x[lin.poses[:, 2]]
    obs = result.p[lay.p_fields["obs"]].reshape(T, 4)
    n_obs = obs[:, 2:].copy()
    edge = n_obs - _rotate(g, theta)  # the soft-associated edge normal, world frame
    unit = edge / np.maximum(np.linalg.norm(edge, axis=1, keepdims=True), 1e-12)
    return lin, Fitted(obs[:, :2] - d[:, None] * unit, edge, unit, d, g, theta,
                       lay.p_fields["obs"])


def block_indices(T: int, block: int, rng: np.random.Generator) -> np.ndarray:
    """(T,) for each knot, the knot whose residual a moving-block resample puts there."""
    b = int(np.clip(block, 1, max(T, 1)))
    starts = rng.integers(0, T - b + 1, size=-(-T // b))
    return (starts[:, None] + np.arange(b)[None, :]).ravel()[:T]


def _rotate(v: np.ndarray, theta: np.ndarray) -> np.ndarray:
    c, s = np.cos(theta), np.sin(theta)
    return np.column_stack([c * v[:, 0] - s * v[:, 1], s * v[:, 0] + c * v[:, 1]])


def block_multipliers(T: int, block: int, rng: np.random.Generator) -> np.ndarray:
    """(T,) standard normal multipliers, one per block of ``block`` consecutive knots, the
    blocks' boundaries shifted by a uniform offset (a block wild bootstrap)."""
    b = int(np.clip(block, 1, max(T, 1)))
    shift = int(rng.integers(0, b))
    eta = rng.standard_normal(-(-(T + shift) // b) + 1)
    return eta[(np.arange(T) + shift) // b]


def moving_block_bootstrap(result: Estimate, options: SolverSpec | None = None,
                           replicates: int = 40, block: int | None = None,
                           seed: int = 0, kind: str = "moving-block",
                           max_iter: int = 100) -> Bootstrap:
    """The moving-block bootstrap of ``result`` (module docstring) with IPOPT ``options``
    (the problem's ``estimation.solver``; default: the defaults). ``block``: knots per
    block (default: the block length the robust covariance chooses from the residuals).
    Raises ValueError where the NLP has no per-knot distance and normal residuals."""
    from tactile_nlp.posterior import robust_posterior as RP

    t0 = time.perf_counter()
    nlp, x = result.nlp, np.asarray(result.solve.x, dtype=float)
    lin, fit = fitted_observations(result)
    T = len(lin.poses)
    d, g, theta, n_obs = fit.d, fit.g, fit.theta, fit.normal
    if block is None:
        block = RP.residual_block_length(lin, RP.knots_of_rows(lin))
    rng = np.random.default_rng(seed)
    if kind not in ("moving-block", "wild"):
        raise ValueError(f"unknown bootstrap {kind!r} (moving-block | wild)")
    options = replace(options or SolverSpec(), max_iter=max_iter)
    solver = make_solver(nlp, options)
    sols, failed = [], 0
    for _ in range(replicates):
        if kind == "moving-block":
            k = block_indices(T, block, rng)
            dk, gk = d[k], g[k]
        else:
            eta = block_multipliers(T, block, rng)
            dk, gk = eta * d, eta[:, None] * g
        n_new = fit.edge_normal + _rotate(gk, theta)
        n_new /= np.linalg.norm(n_new, axis=1, keepdims=True)
        c_new = fit.contact + dk[:, None] * n_obs
        p = result.p.copy()
        p[fit.field] = np.column_stack([c_new, n_new]).ravel()
        out = solve(nlp, x, p, result.lbx, result.ubx, options, solver=solver)
        if out.success:
            sols.append(out.x)
        else:
            failed += 1
    reps = np.array(sols) if sols else np.zeros((0, len(x)))
    return Bootstrap(int(block), reps, failed, time.perf_counter() - t0)

