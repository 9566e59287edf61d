"""How sure are we: the posterior covariance of shape, poses and free globals at a solution.

The estimate x* of the tactile NLP is linearised there (Gauss-Newton: the structured
residual Jacobian J of the weighted residuals, the constraint Jacobian A) and its error
covariance computed on the constraint manifold by :mod:`tactile_nlp.posterior.covariance`:

- **observation noise** of each residual group (D, G, S, ...): the sandwich
  ``K (Z^T J^T Sigma J Z) K`` of the estimator as solved, with Sigma = s_g^2 I per group. The
  variance components s_g^2 come from the residuals at the solution (Helmert's equations:
  one scalar cannot calibrate D, G and the spacing prior S together, their residuals differ
  by orders of magnitude), unless ``estimation.uncertainty.noise`` gives the sensor's
  (contact_mm for D, normal_deg for G);
- **motion-model noise** (hard motion): the pose after each interval is a function of the
  pose before, the shape and c through the raw steps; its data (contact points, normals of
  every raw step) are as noisy as the observations, and the truth may not follow the model
  (``noise.motion_pct``, the simulator's motion noise). Their covariance is propagated
  through the interval's steps (:func:`motion_noise_function`) and then along the chain.

What it leaves out, measured in results/uncertainty.md: the bias of the estimator (the
point-to-polygon distance of noisy contacts at a vertex pushes corners outward, and c of
the shape carries that into the rotation), the correlation of a knot's contact with the
first raw step of its interval, and the correlation of consecutive normals.

Units: mm and rad (standard deviations of x, y in mm, theta in rad; shape in the object
frame). Fixed variables (the gauge theta_0, a known shape or known poses) have no variance.

API (also for an online tracker's arrival cost): :func:`posterior` -> :class:`Posterior`
with ``covariance(idx)`` (any subset of x), ``marginal_information(idx)`` (its information
and the directions without variance), ``linearization`` and ``row_weights()`` (the data's
Gauss-Newton information J^T diag(w) J); :func:`information` (the marginal information in
one call); :func:`of_estimate` for the pipeline.
"""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from tactile_nlp.base import clock, record
from tactile_nlp.config.estimation_settings import SensorNoiseSpec
from tactile_nlp.nlp.formulation import TactileNLP, term_blocks
from tactile_nlp.nlp.item_blocks import ItemBlocks
from tactile_nlp.nlp.terms import TERMS
from tactile_nlp.posterior import robust_posterior as RP
from tactile_nlp.posterior.chain_linalg import BlockSparse, ItemBlock, Sparse, SparsePlan
from tactile_nlp.posterior.covariance import (
    BandedCovariance,
    DenseCovariance,
    Linearization,
    NullspaceCovariance,
    arrow_basis,
    chain_noise_by_knot,
    chain_rows,
    dense_tangent,
    helmert,
    reduced_inverse,
    tangent_space,
)
from tactile_nlp.posterior.motion_noise import Noise, forget_solutions, motion_noise
from tactile_nlp.posterior.robust_covariance import long_run_factors

# The sensor each residual group measures, for noise given in the settings: D's residual
# moves 1:1 with a contact point's displacement along the normal (mm), G's with a normal's
# rotation (rad). Other groups (the spacing prior S, terms added later) take their variance
# component from their residuals.
SENSOR_OF_GROUP = {"D": "contact", "G": "normal", "D_probe": "contact"}
PRIOR_GROUPS = frozenset(t.name for t in TERMS if t.prior)  # weights are informations

# warn when the Gauss-Newton step left exceeds this many sigma: under one, the local
# model's minimum sits well inside the 2-sigma bands (result.json keeps the figure)
STATIONARITY_WARN = 1.0
MAX_TANGENT_DIM = 400  # null-space method up to this many coordinates (Z is n x r, dense)
MAX_DENSE_N = 2000  # dense fallback up to this many variables (n^3 work)


# ------------------------------------------------------------------------------------------
# Linearisation
# ------------------------------------------------------------------------------------------


class _Evaluator:
    """The residuals, J and A of an NLP at (x, p), their nonzeros through CasADi's buffer
    interface (a DM conversion of them costs more than all the linear algebra)."""

    def __init__(self, nlp: TactileNLP) -> None:
        J = nlp.residual_jacobian
        A = nlp.jac_g(nlp.x, nlp.p)[1]
        self.patterns = []
        for sp in (J.sparsity(), A.sparsity()):
            M = Sparse.from_csc(sp.shape, np.asarray(sp.colind()), np.asarray(sp.row()),
                                np.zeros(sp.nnz()))
            self.patterns.append((M.shape, M.row, M.col, SparsePlan.of(M.shape, M.row, M.col)))
        f = ca.Function("uncertainty_lin", [nlp.x, nlp.p], [nlp.residuals, J.nz[:], A.nz[:]])
        self.x, self.p = np.zeros(nlp.layout.n_x), np.zeros(nlp.layout.n_p)
        self.sizes = [f.numel_out(i) for i in range(3)]
        self.buf, self.run = f.buffer()
        self.buf.set_arg(0, memoryview(self.x))
        self.buf.set_arg(1, memoryview(self.p))

    def __call__(self, x: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, Sparse, Sparse]:
        self.x[:], self.p[:] = x, p
        # fresh outputs each call, handed over as they are: a reused buffer would keep a
        # second copy of J's and A's values alive for as long as the NLP (the cache's life)
        r, jnz, anz = (np.zeros(n) for n in self.sizes)
        for i, o in enumerate((r, jnz, anz)):
            self.buf.set_res(i, memoryview(o))
        self.run()
        J, A = (Sparse(shape, row, col, v, plan)
                for (shape, row, col, plan), v in zip(self.patterns, (jnz, anz)))
        return r, J, A


class _ItemEvaluator:
    """r, J and A from the NLP's item blocks (:mod:`tactile_nlp.nlp.item_blocks`), J and A
    kept as blocks (:class:`~tactile_nlp.posterior.chain_linalg.BlockSparse`): the same
    values and structural nonzeros as the graph's, without a triplet form (at T = 100,000
    that and its sort orders took about 1 GB). The lazy NLP's own item blocks (compiled
    where the structured solver made them); for a built NLP, item blocks made from its
    structure and terms (the same functions its graph was assembled from)."""

    def __init__(self, nlp: Any) -> None:
        self.nlp = nlp
        self.items = None if hasattr(nlp, "linearization") else ItemBlocks(nlp.structure,
                                                                             nlp.terms)

    def __call__(self, x: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, Any, Any]:
        x, p = np.asarray(x, float), np.asarray(p, float)
        if self.items is None:
            blocks = self.nlp.evaluated_blocks(x, p)
        else:
            blocks = {b.name: b for b in self.items.evaluate(x, p, jacobians=True)}
        n_x = self.nlp.layout.n_x
        out = []
        for where in (self.nlp.residual_blocks, self.nlp.constraint_blocks or {}):
            m = max((sl.stop for sl in where.values()), default=0)
            out.append(BlockSparse((m, n_x), [
                ItemBlock(sl.start, blocks[name].jac, blocks[name].cols, blocks[name].mask)
                for name, sl in where.items()]))
        where = self.nlp.residual_blocks
        r = np.zeros(out[0].shape[0])
        for name, sl in where.items():
            r[sl] = blocks[name].rows.ravel()
        return r, out[0], out[1]


# Where the linearisation comes from: "items" (the terms' item blocks, any NLP built by
# nlp.formulation from its registry) or "graph" (a built NLP's CasADi Jacobians; the
# reference the items are tested against)
LINEARIZATION = "items"
_EVALUATORS: dict[tuple[int, str], _Evaluator | _ItemEvaluator] = {}


def _items_fit(nlp: Any) -> bool:
    """Whether the NLP's rows are its terms' item blocks in registry order."""
    if hasattr(nlp, "linearization") and not nlp.is_built:
        return True
    terms = getattr(nlp, "terms", ())
    return bool(terms) and (dict(nlp.residual_blocks), dict(nlp.constraint_blocks or {})
                            ) == term_blocks(nlp.structure, terms)


def _evaluator(nlp: TactileNLP) -> _Evaluator | _ItemEvaluator:
    """One evaluator per NLP and source (dropped with the NLP): the item blocks where they
    fit (:data:`LINEARIZATION`), else the graph's structured Jacobians."""
    source = LINEARIZATION if LINEARIZATION == "graph" or _items_fit(nlp) else "graph"
    if hasattr(nlp, "linearization") and not nlp.is_built:
        source = "items"  # no graph to read
    key = (id(nlp), source)
    if key not in _EVALUATORS:
        if source == "items":
            _EVALUATORS[key] = _ItemEvaluator(nlp)
        else:
            if nlp.residual_jacobian is None or nlp.jac_g is None:
                raise ValueError("the NLP has no structured Jacobians")
            _EVALUATORS[key] = _Evaluator(nlp)
        weakref.finalize(nlp, _EVALUATORS.pop, key, None)
    return _EVALUATORS[key]


def linearize(nlp: TactileNLP, x: np.ndarray, p: np.ndarray, lbx: np.ndarray,
              ubx: np.ndarray, bound_tol: float = 1e-9) -> Linearization:
    """J, r, A at x; a variable is free unless lbx == ubx or it sits on a bound (an active
    bound pins it, like a free c at its limit)."""
    r, J, A = _evaluator(nlp)(x, p)
    x = np.asarray(x, dtype=float)
    span = np.maximum(1.0, np.abs(x))
    on_bound = (np.abs(x - lbx) <= bound_tol * span) | (np.abs(ubx - x) <= bound_tol * span)
    lay = nlp.layout
    poses = np.arange(lay.pose_slice.start, lay.pose_slice.stop).reshape(lay.n_knots, 3)
    return Linearization(J, r, A, ~on_bound, dict(nlp.residual_blocks), poses)


def active_bounds(lin: Linearization, lbx: np.ndarray, ubx: np.ndarray) -> np.ndarray:
    """Variables fixed by an active bound rather than by lbx == ubx."""
    return ~lin.free & (np.asarray(lbx) < np.asarray(ubx))


# ------------------------------------------------------------------------------------------
# The posterior
# ------------------------------------------------------------------------------------------


@dataclass
class Posterior:
    """The Gaussian approximation of the estimate's error at the solution."""

    method: str  # nullspace | banded | dense
    cov: NullspaceCovariance | BandedCovariance | DenseCovariance
    n_points: int
    components: dict[str, float]  # variance component of each residual group (weighted)
    sources: dict[str, str]  # group -> "data" | "settings"
    weights: dict[str, float]  # alpha of each group (1 for an unweighted one)
    variance_factor: float  # r^T r / (m - dim): the single a-posteriori factor
    noise: Noise  # what the motion model's data and process noise were propagated with
    stationarity_sigma: float  # the remaining Gauss-Newton step, in standard deviations
    time_s: float = 0.0
    warnings: list[str] = field(default_factory=list)
    phases: dict[str, float] = field(default_factory=dict)  # each step, s (base.clock)
    estimator: str = "plain"  # plain | sandwich | long-run (posterior.robust_covariance)
    block_knots: int = 1  # knots per block of the sandwich's meat (1: none)
    motion_source: str = "none"  # where the motion noise comes from: none | settings | data
    motion_drift: np.ndarray | None = None  # (3,) systematic twist error fitted (fraction)
    outline_error: np.ndarray | None = None  # (3,) sd of the twist error by outline stretch
    model_error: Any = None  # a rig's ModelErrorLevel widening pose_cov (None: this log alone)

    def covariance(self, idx: np.ndarray) -> np.ndarray:
        """Covariance (k, k) of the decision variables ``idx`` (indices into x)."""
        return self.cov.block(np.asarray(idx, dtype=int))

    def pose_cov(self) -> np.ndarray:
        """(T, 3, 3): x mm, y mm, theta rad of each knot (widened by a rig's model-error
        level where one is carried: :mod:`tactile_nlp.posterior.model_error`)."""
        if self.model_error is None:
            return self.cov.pose_blocks()
        from tactile_nlp.posterior.model_error import inflate_pose_cov

        return inflate_pose_cov(self.cov.pose_blocks(), self.model_error)

    def shape_cov(self) -> np.ndarray:
        """(N, 2, 2) covariance of each control point, object frame, mm^2."""
        N = self.n_points
        C = self.covariance(np.r_[np.arange(N), N + np.arange(N)])
        i = np.arange(N)
        return np.stack([np.stack([C[i, i], C[i, N + i]], -1),
                         np.stack([C[N + i, i], C[N + i, N + i]], -1)], -2)

    def world_shape_cov(self, knot: int, shape: np.ndarray, pose: np.ndarray) -> np.ndarray:
        """(N, 2, 2) covariance of the control points placed in the world by the pose of
        ``knot``, w_i = R(theta) s_i + (x, y): shape and pose together, so that the object
        frame's own uncertainty (its origin is the centroid of the estimated outline)
        cancels where the outline was seen. ``shape`` (N, 2), ``pose`` (3,): the estimate."""
        N = self.n_points
        q = self.cov.lin.poses[knot]
        C = self.covariance(np.r_[np.arange(2 * N), q])
        c, s = np.cos(pose[2]), np.sin(pose[2])
        R = np.array([[c, -s], [s, c]])
        dR = np.array([[-s, -c], [c, -s]]) @ np.asarray(shape, dtype=float).T  # (2, N)
        Jw = np.zeros((N, 2, 2 * N + 3))
        i = np.arange(N)
        Jw[i, :, i] = R[:, 0]
        Jw[i, :, N + i] = R[:, 1]
        Jw[:, :, 2 * N:2 * N + 2] = np.eye(2)
        Jw[:, :, 2 * N + 2] = dR.T
        return Jw @ C @ np.swapaxes(Jw, 1, 2)

    @property
    def linearization(self) -> Linearization:
        """J, r, A and the free variables at the solution."""
        return self.cov.lin

    def row_weights(self) -> np.ndarray:
        """1 / s_g^2 of each weighted residual row: the Gauss-Newton information of the
        data is J^T diag(w) J (on the tangent space of the constraints)."""
        return 1.0 / _row_variances(self.cov.lin, self.components)

    def marginal_information(self, idx: np.ndarray, rtol: float = 1e-10
                             ) -> tuple[np.ndarray, np.ndarray]:
        """(information, null basis) of the marginal of ``idx``: the pseudo-inverse of its
        covariance on its range, and an orthonormal basis of the directions without variance
        (fixed or constrained: the gauge, the centroid), which a prior on these variables
        must keep as constraints, not penalise. An arrival cost is then
        0.5 (z - z*)^T information (z - z*) with the null directions held."""
        C = self.covariance(idx)
        w, U = np.linalg.eigh(C)
        keep = w > rtol * max(w.max(initial=0.0), 1e-300)
        info = (U[:, keep] / w[keep]) @ U[:, keep].T
        return 0.5 * (info + info.T), U[:, ~keep]


def information(nlp: TactileNLP, x: np.ndarray, p: np.ndarray, lbx: np.ndarray,
                ubx: np.ndarray, idx: np.ndarray, noise: SensorNoiseSpec | None = None,
                method: str = "plain") -> tuple[np.ndarray, np.ndarray]:
    """The information (k, k) of the marginal posterior of the variables ``idx`` at the
    solution x, and the basis (k, j) of their directions without variance (fixed or held by
    the constraints): :meth:`Posterior.marginal_information` of :func:`posterior`. For an
    arrival cost, 0.5 (z - x[idx])^T information (z - x[idx]), with the null directions
    kept as constraints. ``method``: as :func:`posterior`."""
    return posterior(nlp, x, p, lbx, ubx, noise, method).marginal_information(idx)


def _group_weights(nlp: TactileNLP, p: np.ndarray) -> dict[str, float]:
    """alpha of each residual group (the registry's weight key; 1 for unweighted terms)."""
    w = dict(zip(nlp.layout.weight_keys, p[nlp.layout.p_fields["weights"]]))
    return {t.name: float(w[t.weight.key]) if t.weight else 1.0 for t in nlp.terms
            if t.name in nlp.residual_blocks}


def _source(group: str, given: dict[str, float]) -> str:
    """Where a group's variance component comes from: data | settings | prior."""
    if group in PRIOR_GROUPS:
        return "prior"
    return "settings" if group in given else "data"


def _settings_components(spec: SensorNoiseSpec, weights: dict[str, float]) -> dict[str, float]:
    """Variance components (weighted units) of the groups whose sensor noise is given."""
    given = {"contact": spec.contact_mm,
             "normal": None if spec.normal_deg is None else np.deg2rad(spec.normal_deg)}
    out = {g: weights[g] * float(given[s]) ** 2 for g, s in SENSOR_OF_GROUP.items()
           if g in weights and given[s] is not None}
    # a prior's weight is its information: its weighted residual has unit variance
    return out | {t.name: 1.0 for t in TERMS if t.prior and t.name in weights}


def _propagated_noise(spec: SensorNoiseSpec, s2: dict[str, float],
                      weights: dict[str, float]) -> Noise:
    """The noise of the motion model's data and steps: as given; else the contact noise
    from D's component (D's residuals are contact noise along the normal, plus what the
    model misses), the normals' none (G's residuals measure mostly the model's error at the
    corners, where a rolling probe's normal lies between two edge normals: 20-40 degrees
    rms on the square, not the sensor's), the motion's none."""
    w = weights.get("D", 0.0)
    contact = (float(spec.contact_mm) if spec.contact_mm is not None
               else float(np.sqrt(s2["D"] / w)) if w > 0 and "D" in s2 else 0.0)
    return Noise(contact, 0.0 if spec.normal_deg is None else float(np.deg2rad(spec.normal_deg)),
                 0.0 if spec.motion_pct is None else spec.motion_pct / 100.0)


def posterior(nlp: TactileNLP, x: np.ndarray, p: np.ndarray, lbx: np.ndarray,
              ubx: np.ndarray, noise: SensorNoiseSpec | None = None,
              method: str = "plain", components: dict[str, float] | None = None,
              outline: bool = False) -> Posterior:
    """The posterior of the estimate x (see the module docstring). ``method``: plain (white
    noise) | robust (:mod:`tactile_nlp.posterior.robust_posterior`: the block sandwich and the
    motion
    model's error from the residuals). ``components``: variance components held at these
    values (weighted units, e.g. another solve's :attr:`Posterior.components`) instead of
    estimated from the residuals, so that two posteriors of one noise model differ by their
    data only (the data re-estimate them at every solve). Raises ValueError where the
    information is singular or the structure is one no method handles."""
    if method not in ("plain", "robust"):
        raise ValueError(f"unknown covariance method {method!r} (plain | robust)")
    robust = method == "robust"
    t0 = clock.now()
    forget_solutions()  # this posterior's motion noise is evaluated in it
    spec = noise or SensorNoiseSpec()
    lin = linearize(nlp, x, p, lbx, ubx)
    t1 = clock.now()
    warnings = []
    if np.any(active_bounds(lin, lbx, ubx)):
        warnings.append("a variable sits on its bound: it is held fixed (no variance)")
    weights = _group_weights(nlp, p)
    given = _settings_components(spec, weights) | {
        g: float(v) for g, v in (components or {}).items() if g in weights}
    try:
        tangent = tangent_space(lin, max_dim=MAX_TANGENT_DIM)
    except ValueError:
        tangent = None
    t2 = clock.now()
    if tangent is not None:
        post = _nullspace(nlp, lin, tangent, x, p, spec, weights, given, robust, outline)
    elif not len(chain_rows(lin)[0]):
        post = _banded(nlp, lin, spec, weights, given, robust)
    elif lin.n <= MAX_DENSE_N:
        post = _dense(nlp, lin, x, p, spec, weights, given, robust)
    else:
        raise ValueError(f"no covariance method for this structure ({lin.n} variables, "
                         f"motion {nlp.structure.motion}, a tangent space of more than "
                         f"{MAX_TANGENT_DIM} dimensions)")
    post.warnings = warnings + post.warnings
    lin.release()  # its triplet parts: the covariance is built
    post.time_s = clock.now() - t0
    post.phases = {"linearize": t1 - t0, "tangent space": t2 - t1,
                   **post.phases, "total": post.time_s}
    return post


def _components(lin: Linearization, JZ: np.ndarray, K: np.ndarray,
                given: dict[str, float]) -> tuple[dict[str, float], dict[str, str]]:
    normals = {g: JZ[s].T @ JZ[s] for g, s in lin.groups.items()}
    sq = {g: float(lin.r[s] @ lin.r[s]) for g, s in lin.groups.items()}
    rows = {g: s.stop - s.start for g, s in lin.groups.items()}
    s2 = helmert(normals, sq, rows, K, given)
    return s2, {g: _source(g, given) for g in s2}


def stationarity_warning(sigma: float) -> str | None:
    """The warning for a Gauss-Newton step of ``sigma`` standard deviations left at the
    solution; None at most :data:`STATIONARITY_WARN` (or not finite: not computed)."""
    if not np.isfinite(sigma) or sigma <= STATIONARITY_WARN:
        return None
    return (f"the solution is not stationary: a Gauss-Newton step of {sigma:.2g} standard "
            "deviations is left (IPOPT stops where the cost stalls; the contact switches make "
            "the cost kinked, so the step does not vanish there): the bands are centred on "
            "the estimate, which may sit that far from the local model's minimum "
            "(docs/method.md, stationarity)")


def _stationarity(JZ: np.ndarray, r: np.ndarray, K: np.ndarray, W: np.ndarray) -> float:
    """The Gauss-Newton step that remains at x, du = -K (JZ)^T r, as a Mahalanobis length
    in the posterior ``W`` of the tangent coordinates (0: a stationary point)."""
    du = -K @ (JZ.T @ r)
    return float(np.sqrt(max(du @ np.linalg.lstsq(W, du, rcond=1e-12)[0], 0.0)))


def _nullspace(nlp: TactileNLP, lin: Linearization, tangent: Any, x: np.ndarray,
               p: np.ndarray, spec: SensorNoiseSpec, weights: dict[str, float],
               given: dict[str, float], robust: bool = False, outline: bool = False
               ) -> Posterior:
    JZ = lin.J.dot(tangent.Z)
    K = reduced_inverse(JZ)
    s2, sources = _components(lin, JZ, K, given)
    motion = _propagated_noise(spec, s2, weights)
    t_robust = clock.now()
    block, motion_source = 1, "none" if spec.motion_pct is None else "settings"
    post_drift = post_outline = missed = None
    long_run = robust and tangent.chain is None
    if long_run:
        # soft motion: every pose is a coordinate of its own, whose score sums to zero over
        # the rows of its two knots at the solution; a block holding both has no spread, so
        # the block meat of a local coordinate shrinks as the blocks grow (it falls below
        # the plain one on the real pushes). The residuals' long-run variance instead.
        lr, block = _long_run(lin, s2, given)
        meat = sum(lr[g] * (JZ[s].T @ JZ[s]) for g, s in lin.groups.items())
    elif robust:
        rk = RP.knots_of_rows(lin)
        meat, block = RP.hac_meat(lin, JZ, s2, rk)
    else:
        meat = sum(s2[g] * (JZ[s].T @ JZ[s]) for g, s in lin.groups.items())
    t0 = clock.now()
    noises = [motion]
    if robust and spec.motion_pct is None and tangent.chain is not None:
        noises.append(Noise(0.0, 0.0, RP.TEMPLATE_FRAC))  # the model error's template
    by_knot, warn = [], []
    for nz in noises:
        rows, cov_rows, w = _motion_noise_or_warning(nlp, x, p, nz)
        warn += w
        if rows.size and tangent.chain is not None:
            by_knot.append(chain_noise_by_knot(lin, tangent.chain, rows, cov_rows))
    t1 = clock.now()
    if not robust or not by_knot:
        cov = NullspaceCovariance.build(lin, tangent, JZ, meat, by_knot[0] if by_knot else None)
    else:
        covs = NullspaceCovariance.mixture(lin, tangent, JZ, meat, by_knot)
        cov = covs[0]
        if len(covs) == len(noises) == 2:
            low_rank, drift, fit = RP.systematic_error(lin, tangent, JZ, cov.K, x, rk)
            explained = float(fit @ fit)
            if not np.any(drift):
                missed = RP.systematic_missed(lin, tangent, JZ, cov.K, x, rk)
            if outline and "obs" in nlp.layout.p_fields:
                obs = np.asarray(p, dtype=float)[nlp.layout.p_fields["obs"]]
                bins = RP.outline_bins(obs.reshape(len(lin.poses), -1)[:, :2],
                                       np.asarray(x, dtype=float)[lin.poses])
                extra, post_outline, more = RP.outline_error(
                    lin, tangent, JZ, cov.K, x, rk, bins, lin.r - fit)
                low_rank = np.hstack([low_rank, extra])
                explained += more
            pct = RP.model_error_pct(lin, covs[1], rk, explained)
            cov = cov.combine(covs[1], (pct / 100 / RP.TEMPLATE_FRAC) ** 2)
            cov.low_rank = low_rank if low_rank.size else None
            motion = Noise(motion.contact_mm, motion.normal_rad, pct / 100.0)
            motion_source = "data"
            post_drift = drift
    dim = tangent.Z.shape[1]
    post = Posterior("nullspace", cov, nlp.layout.n_points, s2, sources, weights,
                     float(lin.r @ lin.r) / max(len(lin.r) - dim, 1), motion,
                     _stationarity(JZ, lin.r, cov.K, cov.tangent_cov()))
    post.phases = {"robust meat": t0 - t_robust, "motion noise": t1 - t0,
                   "chain noise": clock.now() - t1}
    if post_outline is not None and np.any(post_outline > 0):
        warn.append("the contacts' residuals show a motion error that repeats at every visit "
                    "of an outline stretch (x, y, theta: "
                    + ", ".join(f"{100 * v:.1f}" for v in post_outline)
                    + " % of the twist); its size from one log is uncertain: on the engine "
                    "logs the bands it adds were too wide (docs/uncertainty.md)")
    if missed is not None:
        hint = _missed_warning(cov, lin, *missed)
        if hint:
            warn.append(hint)
    post.warnings += list(dict.fromkeys(warn))
    post.estimator = "long-run" if long_run else "sandwich" if robust else "plain"
    post.block_knots, post.motion_source = block, motion_source
    post.motion_drift = post_drift
    post.outline_error = post_outline
    return post


def _missed_warning(cov: NullspaceCovariance, lin: Linearization, L: np.ndarray,
                    delta: np.ndarray, t2: float) -> str | None:
    """The warning for a systematic motion error the bands leave out
    (:func:`~tactile_nlp.posterior.robust_posterior.systematic_missed`) where the pose band it
    would add passes the bands' own by RP.MISSED_WIDER (median over the knots, x, y or
    theta); None where it would not matter that much."""
    have = np.sqrt(np.maximum(np.diagonal(cov.pose_blocks(), axis1=1, axis2=2), 0.0))
    add = np.sqrt(np.sum(L[np.asarray(lin.poses)] ** 2, axis=-1))  # (T, 3)
    ratio = np.median(add, axis=0) / np.maximum(np.median(have, axis=0), 1e-12)
    if not np.any(ratio > RP.MISSED_WIDER):
        return None
    with_it, now = np.median(np.hypot(have, add), axis=0), np.median(have, axis=0)

    def sds(v: np.ndarray) -> str:
        return f"{v[0]:.2g} mm, {v[1]:.2g} mm, {np.degrees(v[2]):.2g} deg"

    return ("the pose bands may be too narrow: the residuals hint at a systematic motion "
            "error (x, y, theta: " + ", ".join(f"{100 * d:.1f}" for d in delta)
            + f" % of the twist; chi-square {t2:.3g}, between the "
            f"{RP.SYSTEMATIC_HINT_CHI2:g} of 90 % and the {RP.SYSTEMATIC_CHI2:g} of 99 % the "
            "bands take it at), which the bands leave out; with it the median pose sd would "
            f"be {sds(with_it)} instead of {sds(now)} (a few rows more or less can move the "
            "test either way: docs/uncertainty.md)")


def _motion_noise_or_warning(nlp: TactileNLP, x: np.ndarray, p: np.ndarray, noise: Noise
                             ) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """:func:`motion_noise`, or none with a warning where this NLP's motion terms are not the
    ones it knows (the rest of the covariance does not depend on them)."""
    try:
        return (*motion_noise(nlp, x, p, noise), [])
    except (ValueError, RuntimeError, NotImplementedError) as e:
        return (np.zeros((0, 0), dtype=int), np.zeros((0, 0, 0)),
                [f"the motion model's noise is not propagated ({e})"])


def _row_variances(lin: Linearization, s2: dict[str, float]) -> np.ndarray:
    v = np.zeros(len(lin.r))
    for g, s in lin.groups.items():
        v[s] = s2[g]
    return v


def _dense(nlp: TactileNLP, lin: Linearization, x: np.ndarray, p: np.ndarray,
           spec: SensorNoiseSpec, weights: dict[str, float],
           given: dict[str, float], robust: bool = False) -> Posterior:
    """Any structure, dense: small problems whose constraints the other methods do not
    handle (hard motion with one of K, L weighted zero: a free theta or x, y at every knot)."""
    Z = dense_tangent(lin)
    JZ = lin.J.dense() @ Z
    K = reduced_inverse(JZ)
    s2, sources = _components(lin, JZ, K, given)
    motion = _propagated_noise(spec, s2, weights)
    block = 1
    if robust:
        s2, block = _long_run(lin, s2, given)
    cons = np.zeros((lin.A.shape[0], lin.A.shape[0]))
    rows, cov_rows, warn = _motion_noise_or_warning(nlp, x, p, motion)
    for r, c in zip(rows, cov_rows):
        cons[np.ix_(r, r)] += c
    cov = DenseCovariance.build(lin, np.diag(_row_variances(lin, s2)), cons, Z)
    W = K @ (JZ.T @ (_row_variances(lin, s2)[:, None] * JZ)) @ K
    post = Posterior("dense", cov, nlp.layout.n_points, s2, sources, weights,
                     float(lin.r @ lin.r) / max(len(lin.r) - Z.shape[1], 1), motion,
                     _stationarity(JZ, lin.r, K, W))
    post.warnings += warn
    post.estimator, post.block_knots = ("long-run" if robust else "plain"), block
    post.motion_source = "none" if spec.motion_pct is None else "settings"
    return post


def _long_run(lin: Linearization, s2: dict[str, float], given: dict[str, float]
              ) -> tuple[dict[str, float], int]:
    """Each data group's variance component times its residuals' long-run variance factor
    (:func:`tactile_nlp.posterior.robust_covariance.long_run_factors`); given ones are kept."""
    factors, block = long_run_factors(lin.r, RP.knots_of_rows(lin), lin.groups)
    return ({g: v * (factors.get(g, 1.0) if g not in given else 1.0) for g, v in s2.items()},
            block)


def _banded(nlp: TactileNLP, lin: Linearization, spec: SensorNoiseSpec,
            weights: dict[str, float], given: dict[str, float],
            robust: bool = False) -> Posterior:
    """No constraint on the poses (soft motion): the posterior with variance-component
    weights, H^-1 with
    H = J^T diag(1 / s_g^2) J on the tangent space of the gauge. Each component is the
    group's mean square residual scaled by the overall redundancy (m - dim) / m (Helmert's
    traces would need the whole inverse)."""
    Za = arrow_basis(lin, np.zeros(0, dtype=int))
    dim = int(np.sum(lin.free & lin.pose_mask())) + Za.shape[1]
    m = len(lin.r)
    red = max(m - dim, 1) / m
    s2 = {g: float(lin.r[s] @ lin.r[s]) / max((s.stop - s.start) * red, 1e-300)
          for g, s in lin.groups.items()}
    s2.update(given)
    s2 = {g: max(v, 1e-300) for g, v in s2.items()}
    sources = {g: _source(g, given) for g in s2}
    motion = _propagated_noise(spec, s2, weights)
    block = 1
    if robust:
        s2, block = _long_run(lin, s2, given)
    cov = BandedCovariance.build(lin, 1.0 / _row_variances(lin, s2), Za)
    post = Posterior("banded", cov, nlp.layout.n_points, s2, sources, weights,
                     float(lin.r @ lin.r) / max(m - dim, 1), motion, float("nan"))
    post.estimator, post.block_knots = ("long-run" if robust else "plain"), block
    return post


# ------------------------------------------------------------------------------------------
# The record
# ------------------------------------------------------------------------------------------


def truth_in_gauge(true_poses: np.ndarray, poses: np.ndarray) -> np.ndarray:
    """True poses (T, 3) in the estimate's gauge: the object frame's origin is the centroid
    in both; theta is turned by the estimate's theta_0 minus the true one, the gauge fixed
    at the guess, without using the data (x, y unchanged)."""
    out = np.array(true_poses, dtype=float)
    out[:, 2] += float(poses[0, 2]) - out[0, 2]
    return out


def shape_in_gauge(true_vertices: np.ndarray, true_poses: np.ndarray,
                   poses: np.ndarray) -> np.ndarray:
    """The true outline (n, 2) in the estimate's object frame: the true object frame turned
    by theta_0 true minus theta_0 estimated (the same gauge as :func:`truth_in_gauge`)."""
    d = float(true_poses[0, 2] - poses[0, 2])
    c, s = np.cos(d), np.sin(d)
    return np.asarray(true_vertices, dtype=float) @ np.array([[c, s], [-s, c]])


def normal_errors(shape: np.ndarray, true_outline: np.ndarray, corner_mm: float = 3.0
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Each control point's offset from the true outline along an outline normal, mm
    (positive outside), and that normal (N, 2): the tangential position of a point on a
    straight edge is not identified, so only the normal offset is compared. A point within
    ``corner_mm`` of a true vertex is compared with that vertex along the estimated outline's
    normal there (:func:`vertex_normals`: at a corner both coordinates are identified, and
    the distance to the outline would be one-sided); any other with the closest point of the
    true outline along the true edge's normal."""
    from tactile_nlp.model.geometry import closest_boundary_point

    shape = np.asarray(shape, dtype=float)
    true_outline = np.asarray(true_outline, dtype=float)
    est_normals = vertex_normals(shape)
    err, nrm = np.empty(len(shape)), np.empty((len(shape), 2))
    for i, p in enumerate(shape):
        d = np.hypot(*(true_outline - p).T)
        k = int(np.argmin(d))
        if d[k] < corner_mm:
            q, n = true_outline[k], est_normals[i]
        else:
            q, n, _ = closest_boundary_point(p, true_outline)
        err[i], nrm[i] = float(np.dot(p - q, n)), n
    return err, nrm


def vertex_normals(shape: np.ndarray) -> np.ndarray:
    """(N, 2) outward unit normal of a counter-clockwise outline at each control point:
    normal to the chord between its two neighbours."""
    chord = np.roll(shape, -1, axis=0) - np.roll(shape, 1, axis=0)
    n = np.column_stack([chord[:, 1], -chord[:, 0]])
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def summary(post: Posterior, shape: np.ndarray, globals_index: dict[str, int]
            ) -> record.Uncertainty:
    """The ``uncertainty`` entry of result.json."""
    sc = post.shape_cov()
    nrm = vertex_normals(np.asarray(shape, dtype=float))
    normal_std, tangent_std, identified = RP.identified_axes(sc, nrm)
    pc = post.pose_cov()
    poses_std = np.sqrt(np.maximum(np.diagonal(pc, axis1=1, axis2=2), 0.0))
    gstd = {k: float(np.sqrt(max(post.covariance([i])[0, 0], 0.0)))
            for k, i in globals_index.items()}
    resid = {g: float(np.sqrt(v / post.weights[g])) if post.weights.get(g, 0) > 0 else None
             for g, v in post.components.items()}
    return record.Uncertainty(
        method=post.method,
        variance_factor=post.variance_factor,
        residual_std=resid,
        residual_std_source=dict(post.sources),
        propagated_noise={"contact_mm": post.noise.contact_mm,
                          "normal_deg": float(np.rad2deg(post.noise.normal_rad)),
                          "motion_pct": 100.0 * post.noise.motion_frac},
        shape_cov=sc.tolist(),
        shape_normal_std=normal_std.tolist(),
        poses_std=poses_std.tolist(),
        globals_std=gstd,
        stationarity_sigma=(None if not np.isfinite(post.stationarity_sigma)
                            else post.stationarity_sigma),
        time_s=post.time_s,
        estimator=post.estimator,
        block_knots=int(post.block_knots),
        motion_pct_source=post.motion_source,
        motion_drift_pct=(None if post.motion_drift is None
                          else (100 * np.asarray(post.motion_drift)).tolist()),
        shape_tangent_std=tangent_std.tolist(),
        shape_tangent_identified=[bool(v) for v in identified],
        outline_error_pct=(None if post.outline_error is None
                           else (100 * np.asarray(post.outline_error)).tolist()),
        **_axes_fields(sc),
    )


# the corners' outward offset per unit of contact noise std, measured on the simulator
# (results/uncertainty_bias.md: 0.16-0.23 at 0.5-2 mm on the square; a bias, not a spread)
CORNER_BIAS_PER_NOISE = 0.2
# a control point is a corner where the outline turns by at least this much there (the
# square's 90, the triangle's 120, the hexagon's 60 deg; a smooth outline's 16 control
# points turn by at most about 35 deg): the bias is that of noisy contacts at a vertex
CORNER_TURN_DEG = 45.0
# the corners' bias is named in the figure's caption where it is at least this many of the
# corners' band sd (the simulator's: about 1 sd at 0.5-2 mm; the noiseless main job's 0.2)
CORNER_BIAS_MATERIAL_SD = 0.5


def corner_turns(shape: np.ndarray) -> np.ndarray:
    """(N,) the outline's turn at each vertex of a closed polygon, degrees in [0, 180]."""
    s = np.asarray(shape, dtype=float)
    e = np.roll(s, -1, axis=0) - s
    a = np.arctan2(e[:, 1], e[:, 0])
    return np.degrees(np.abs((a - np.roll(a, 1) + np.pi) % (2 * np.pi) - np.pi))


def not_covered(rec: record.Uncertainty, shape: np.ndarray, poses: np.ndarray,
                rig_level: bool) -> list[str]:
    """What the bands do not hold, and about how much (docs/uncertainty.md): the corners'
    outward bias under contact noise and the rotation bias it carries through c of the
    shape (an estimated polygon with corners, CORNER_TURN_DEG, and contact noise), and,
    without a rig's model-error level, an error that repeats at every visit (absorbed by
    the shape: no residual shows it). Sizes from the contacts' residual std and the
    estimate only. The corners' entry starts "a bias, not in the bands" where the bias is
    at least CORNER_BIAS_MATERIAL_SD of the corners' median band sd, else "a bias, small
    beside the bands"; a shape without corners (an ellipse's) gets none."""
    out = []
    s = np.asarray(shape, dtype=float)
    sd_d = rec.residual_std.get("D")
    shape_free = len(rec.shape_normal_std) > 0 and max(rec.shape_normal_std) > 0
    corner = corner_turns(s) >= CORNER_TURN_DEG if len(s) >= 3 else np.zeros(0, bool)
    if shape_free and sd_d and corner.any() and not rig_level:
        x, y = s[:, 0], s[:, 1]
        area = 0.5 * abs(float(x @ np.roll(y, -1) - y @ np.roll(x, -1)))
        perim = float(np.sum(np.linalg.norm(s - np.roll(s, -1, axis=0), axis=1)))
        b = CORNER_BIAS_PER_NOISE * float(sd_d)
        rel = (b / np.sqrt(2)) * perim / (2 * area) if area > 0 else 0.0
        turn = abs(float(poses[-1, 2] - poses[0, 2])) if len(poses) else 0.0
        sd_c = float(np.median(np.asarray(rec.shape_normal_std, dtype=float)[corner]))
        ratio = b / sd_c if sd_c > 0 else math.inf
        head = ("a bias, not in the bands" if ratio >= CORNER_BIAS_MATERIAL_SD
                else "a bias, small beside the bands")
        out.append(
            f"{head}: corner points lie about {b:.2g} mm outside the "
            f"outline ({CORNER_BIAS_PER_NOISE} x the contacts' noise std "
            f"{float(sd_d):.2g} mm, the point-to-outline distance of noisy contacts at a "
            f"vertex; {ratio:.2g} x the corners' band sd); the larger shape makes c larger "
            f"and the rotation about "
            f"{100 * rel:.2g} % smaller than the truth ({np.rad2deg(rel * turn):.2g} deg by "
            f"the last knot)")
    if shape_free and not rig_level:
        out.append("an error the same at every visit of an outline stretch (a model the "
                   "engine or rig does not follow) is absorbed by the shape and shows in no "
                   "residual: not in the bands; a rig's model-error level "
                   "(calibrate --model-error) carries it")
    return out


def _axes_fields(shape_cov: np.ndarray) -> dict[str, Any]:
    """result.json's principal axes of each control point's covariance
    (:func:`~tactile_nlp.posterior.robust_posterior.principal_axes`)."""
    d, sd, ok = RP.principal_axes(shape_cov)
    return {"shape_axes": d.tolist(), "shape_axes_std": sd.tolist(),
            "shape_axes_identified": ok.tolist()}


def of_estimate(result: Any, spec: Any, components: dict[str, float] | None = None,
                model_error: Any = None, model_error_source: str = ""
                ) -> tuple[Posterior, record.Uncertainty]:
    """The posterior of a pipeline :class:`~tactile_nlp.estimate.pipeline.Estimate` (its last
    stage) with ``estimation.uncertainty`` settings ``spec``, and its record; ``components``
    as :func:`posterior`'s. ``model_error``: a rig's calibrated
    :class:`~tactile_nlp.config.physics_profile.ModelErrorLevel` (from
    ``model_error_source``, a profile) that widens the pose bands; it reads nothing of this
    log's truth."""
    nlp = result.nlp
    post = posterior(nlp, result.solve.x, result.p, result.lbx, result.ubx, spec.noise,
                     spec.method, components, outline=spec.outline_error)
    post.model_error = model_error
    if not result.solve.success:  # IPOPT stopped short, or its answer failed a check
        converged = result.solve.status in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
        implausible = result.plausibility is not None and not result.plausibility.ok
        post.warnings.append(
            f"evaluated at IPOPT's last iterate ({result.solve.status})" if not converged
            else f"evaluated at an estimate that failed the plausibility checks (IPOPT: "
            f"{result.solve.status})" if implausible
            else "evaluated at an estimate that is no success (see its failure)")
    stationary = stationarity_warning(post.stationarity_sigma)
    if stationary:
        post.warnings.append(stationary)
    lay = nlp.layout
    t0 = clock.now()
    rec = summary(post, result.shape, {g: lay.global_index(g) for g in lay.globals})
    if model_error is not None:
        rec.method = f"{rec.method} + rig model error"
        rec.estimator = f"{rec.estimator} + rig model error"
        rec.model_error = {"source": model_error_source, **model_error.to_dict()}
    rec.not_covered = not_covered(rec, result.shape, result.poses, model_error is not None)
    post.phases["record"] = clock.now() - t0
    post.time_s = rec.time_s = post.time_s + post.phases["record"]
    return post, rec


__all__ = ["Noise", "Posterior", "information", "linearize", "motion_noise",
           "normal_errors", "of_estimate", "posterior",
           "shape_in_gauge", "summary", "truth_in_gauge", "vertex_normals"]
