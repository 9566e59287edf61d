"""IPOPT on a joint NLP of many logs (:mod:`tactile_nlp.nlp.joint`): the stacked residuals'
cost, its gradient, the constraints, their Jacobian and the Gauss-Newton Hessian from one
evaluation per iterate (:mod:`tactile_nlp.estimate.iterate_cache`). Used by ``calibrate``
(shared physics) and by the shape from many pushes (a shared outline).

The Gauss-Newton Hessian can be damped (Levenberg-Marquardt): by a fixed amount, or by
:class:`AdaptiveDamping`, which follows the gain ratio of each step IPOPT takes (the
Lagrangian's change against the change its quadratic model predicted): the damping grows
where the model fails (the motion model's stick/slide kinks, the far-from-quadratic cost of
many real pushes) and shrinks where it holds, so it follows the cost's scale instead of a
number chosen for one log set."""

from __future__ import annotations

import math
from dataclasses import dataclass
from types import SimpleNamespace
from typing import Any

import casadi as ca
import numpy as np
import scipy.sparse as sp

from tactile_nlp.config.ipopt import FIXED_VARIABLES, MUMPS_OPTIONS, STALL_TERMINATION
from tactile_nlp.estimate.iterate_cache import IterateCache, cached_oracles
from tactile_nlp.nlp.joint import JointNLP

# The stall stop of a free-physics solve (solver.FREE_PHYSICS_STALL: 1 % for 3 iterations)
# ends a joint solve after 3 iterations on 14 real pushes, before the shared globals move:
# the cost is the sum over many logs, most of it pose residuals. A tighter stall test.
JOINT_STALL: dict[str, Any] = {"acceptable_obj_change_tol": 1e-5, "acceptable_iter": 5,
                               "acceptable_constr_viol_tol": 1e-4}


@dataclass(frozen=True)
class AdaptiveDamping:
    """Levenberg-Marquardt damping mu I of the Gauss-Newton Hessian, set from each step's
    gain ratio rho = (actual decrease of the l1 merit f + w |g|_1) / (decrease its model
    predicted: the undamped Gauss-Newton cost, the constraints linearised; w 1.1 times the
    largest multiplier so far), updated as
    Nielsen's rule does (rho > 0: mu *= max(1/3, 1 - (2 rho - 1)^3); else mu *= nu,
    nu *= 2). IPOPT takes every step its line search accepts, so a poor step is not undone:
    it only shortens the next. ``start``: mu at the first iterate relative to the largest
    diagonal entry of 2 J'J there (the cost's scale); mu stays within ``[floor, ceiling]``
    times that entry."""

    start: float = 1e-3
    floor: float = 1e-9
    ceiling: float = 1e3
    diagonal: bool = False  # mu diag(2 J'J) (Marquardt's scaling) instead of mu I
    minimum: float = 0.0  # mu never below this (absolute, cost units per unit squared)


class _DampingState:
    """The running state of :class:`AdaptiveDamping` over one solve."""

    def __init__(self, rule: AdaptiveDamping, cache: IterateCache, diag: np.ndarray,
                 base: float) -> None:
        self.rule, self.cache, self.diag, self.base = rule, cache, diag, base
        f = cache.function
        self.sp_jg = f.sparsity_out(3)
        self.sp_h = f.sparsity_out(4)
        self.mu = math.nan
        self.weights: np.ndarray | float = 1.0  # the damping's per-variable factors
        self.nu = 2.0
        self.weight = 0.0  # the merit's penalty weight
        self.scale = math.nan
        self.prev: tuple[np.ndarray, float, np.ndarray, np.ndarray, sp.csc_matrix,
                         sp.csc_matrix] | None = None
        self.history: list[tuple[float, float]] = []  # (rho, mu after the update)

    def _matrix(self, sparsity: ca.Sparsity, nz: np.ndarray) -> sp.csc_matrix:
        colind, row = sparsity.get_ccs()
        return sp.csc_matrix((nz.copy(), row, colind), shape=sparsity.shape)

    def update(self, x: np.ndarray, out: list[np.ndarray], lam_g: np.ndarray) -> float:
        """mu for the Hessian at ``x`` (the cache's outputs there, the multipliers)."""
        if self.prev is not None and np.array_equal(x, self.prev[0]):
            return self.mu
        f, grad, g = float(out[0][0]), out[1].copy(), out[2].copy()
        jg = self._matrix(self.sp_jg, out[3])
        h = self._matrix(self.sp_h, out[4])  # triu(2 J'J + base I)
        h = h - self.base * sp.eye(h.shape[0], format="csc")
        if self.prev is None:
            self.scale = max(float(np.max(h.diagonal(), initial=0.0)), 1e-12)
            self.mu = self.rule.start * self.scale
            self.weights = 1.0
        else:
            x0, f0, grad0, g0, jg0, h0 = self.prev
            s = x - x0
            # the l1 merit f + w |g|_1, w above the multipliers (an exact penalty): its
            # model has the constraints linearised, so the ratio sees where their
            # linearisation fails as well as the cost's
            self.weight = max(self.weight, 1.1 * float(np.max(np.abs(lam_g), initial=0.0)))
            hs = h0 @ s + h0.T @ s - h0.diagonal() * s  # the symmetric H from its triu
            w = self.weight
            theta0 = float(np.abs(g0).sum())
            pred = (-(float(grad0 @ s) + 0.5 * float(s @ hs))
                    + w * (theta0 - float(np.abs(g0 + jg0 @ s).sum())))
            actual = (f0 + w * theta0) - (f + w * float(np.abs(g).sum()))
            if pred > 0.0 and np.isfinite(actual):
                rho = actual / pred
                if rho > 0.0:
                    self.mu *= max(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3)
                    self.nu = 2.0
                else:
                    self.mu *= self.nu
                    self.nu *= 2.0
                self.mu = min(max(self.mu, self.rule.floor * self.scale, self.rule.minimum),
                              self.rule.ceiling * self.scale)
                self.history.append((rho, self.mu))
        self.prev = (x.copy(), f, grad, g, jg, h)
        if self.rule.diagonal:  # per variable; one only a constraint sees: the scale's floor
            self.weights = np.maximum(h.diagonal() / self.scale, 1e-6)
        return self.mu


class _DampedHessian(ca.Callback):
    """IPOPT's hess_lag: lam_f (2 J'J + mu I), J'J from the shared cache, mu adaptive."""

    def __init__(self, state: _DampingState, n_g: int) -> None:
        ca.Callback.__init__(self)
        self.state = state
        f = state.cache.function
        self.sp_in = [f.sparsity_in(0), f.sparsity_in(1), ca.Sparsity.dense(1, 1),
                      ca.Sparsity.dense(n_g, 1)]
        self.construct("joint_hess_l", {})

    def get_n_in(self) -> int:
        return 4

    def get_n_out(self) -> int:
        return 1

    def get_name_in(self, i: int) -> str:
        return ["x", "p", "lam_f", "lam_g"][i]

    def get_name_out(self, i: int) -> str:
        return "triu_hess_gamma_x_x"

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        return self.sp_in[i]

    def get_sparsity_out(self, i: int) -> ca.Sparsity:
        return self.state.cache.function.sparsity_out(4)

    def has_eval_buffer(self) -> bool:
        return True

    def eval_buffer(self, arg: list[Any], res: list[Any]) -> int:
        st = self.state
        lam_f = 0.0 if arg[2] is None else float(np.frombuffer(arg[2], dtype=float)[0])
        n_g = self.sp_in[3].nnz()
        lam_g = np.zeros(n_g) if arg[3] is None else np.frombuffer(arg[3], dtype=float)
        with st.cache.lock:
            out = st.cache.at(arg[0], arg[1])
            mu = st.update(st.cache.x, out, lam_g)
            if res[0] is not None:
                r = np.frombuffer(res[0], dtype=float)
                r[:] = out[4]
                r[st.diag] += mu * st.weights - st.base
                r *= lam_f
        return 0


def _diagonal_positions(sparsity: ca.Sparsity) -> np.ndarray:
    """Where the diagonal entries sit among a square sparsity's nonzeros (all present)."""
    colind, row = sparsity.get_ccs()
    pos = np.full(sparsity.size1(), -1)
    for j in range(sparsity.size2()):
        for k in range(colind[j], colind[j + 1]):
            if row[k] == j:
                pos[j] = k
    if np.any(pos < 0):
        raise AssertionError("the damped Hessian lacks a structural diagonal entry")
    return pos


def joint_solver(joint: JointNLP, max_iter: int, print_level: int = 0,
                 name: str = "joint", stall: dict[str, Any] | None = None,
                 damping: float | AdaptiveDamping = 0.0
                 ) -> tuple[ca.Function, dict[str, Any]]:
    """An IPOPT nlpsol of the joint NLP (Gauss-Newton Hessian; trial points evaluate the
    residuals alone) and what keeps its cached oracles alive (with an adaptive damping,
    its state under ``"damping"``). ``stall``: the stall stop over
    :data:`STALL_TERMINATION` (default :data:`JOINT_STALL`, for shared globals that move
    late; a shared outline, pinned by every contact, stops as a single-log solve).
    ``damping``: a Levenberg-Marquardt term added to the Gauss-Newton Hessian's diagonal,
    fixed (cost units per unit of each variable squared) or :class:`AdaptiveDamping`: it
    changes the steps, not the optimum, and keeps them finite where J'J is singular."""
    X, P, r, J, g, Jg = joint.X, joint.P, joint.r, joint.J, joint.g, joint.Jg
    f = ca.sumsqr(r)
    JT = J.T
    gn = 2 * ca.mtimes(JT, J)
    adaptive = isinstance(damping, AdaptiveDamping)
    base = 1.0 if adaptive else float(damping)  # adaptive: a unit diagonal, corrected later
    if base:
        gn = gn + base * ca.DM.eye(X.shape[0])
    gn = ca.triu(gn)
    grad = ca.densify(2 * ca.mtimes(JT, r))
    lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", g.shape[0])
    grad_f = ca.Function("gf", [X, P], [f, grad], ["x", "p"], ["f", "grad_f_x"])
    jac_g = ca.Function("jg", [X, P], [g, Jg], ["x", "p"], ["g", "jac_g_x"])
    hess = ca.Function("hl", [X, P, lam_f, lam_g], [lam_f * gn], ["x", "p", "lam_f", "lam_g"],
                       ["triu_hess_gamma_x_x"])
    oracle = SimpleNamespace(
        x=X, p=P, g=g, grad_f=grad_f, jac_g=jac_g, hess_lag=None if adaptive else hess,
        derivatives=ca.Function("jd", [X, P], [f, grad, g, Jg, gn], ["x", "p"],
                                ["f", "grad_f", "g", "jac_g", "hess_gn"]))
    oracle.derivative_sources = (grad_f, jac_g, hess)
    keep = cached_oracles(oracle)
    if adaptive:
        cache = keep["cache"]
        state = _DampingState(damping, cache, _diagonal_positions(
            cache.function.sparsity_out(4)), base)
        keep["hess_lag"] = _DampedHessian(state, g.shape[0])
        keep["damping"] = state
    opts = {"print_time": False, "ipopt.print_level": print_level, "ipopt.sb": "yes",
            "ipopt.max_iter": max_iter, "ipopt.tol": 1e-8,
            **{f"ipopt.{k}": v for k, v in {
                **STALL_TERMINATION, **(JOINT_STALL if stall is None else stall),
                **FIXED_VARIABLES, **MUMPS_OPTIONS}.items()},
            **{k: v for k, v in keep.items() if k not in ("cache", "damping")}}
    nlp = {"x": X, "p": P, "f": ca.sumsqr(joint.r_plain), "g": g}  # trial points: f alone
    return ca.nlpsol(name, "ipopt", nlp, opts), keep
