"""IPOPT on a joint NLP of many logs (:mod:`tactile_nlp.nlp.joint`): the stacked residuals'
cost, its gradient, the constraints, their Jacobian and the Gauss-Newton Hessian from one
evaluation per iterate (:mod:`tactile_nlp.estimate.iterate_cache`). Used by ``calibrate``
(shared physics) and by the shape from many pushes (a shared outline)."""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import casadi as ca

from tactile_nlp.config.ipopt import FIXED_VARIABLES, MUMPS_OPTIONS, STALL_TERMINATION
from tactile_nlp.estimate.iterate_cache import cached_oracles
from tactile_nlp.nlp.joint import JointNLP

# The stall stop of a free-physics solve (solver.FREE_PHYSICS_STALL: 1 % for 3 iterations)
# ends a joint solve after 3 iterations on 14 real pushes, before the shared globals move:
# the cost is the sum over many logs, most of it pose residuals. A tighter stall test.
JOINT_STALL: dict[str, Any] = {"acceptable_obj_change_tol": 1e-5, "acceptable_iter": 5,
                               "acceptable_constr_viol_tol": 1e-4}


def joint_solver(joint: JointNLP, max_iter: int, print_level: int = 0,
                 name: str = "joint", stall: dict[str, Any] | None = None,
                 damping: float = 0.0) -> tuple[ca.Function, dict[str, Any]]:
    """An IPOPT nlpsol of the joint NLP (Gauss-Newton Hessian; trial points evaluate the
    residuals alone) and what keeps its cached oracles alive. ``stall``: the stall stop
    over :data:`STALL_TERMINATION` (default :data:`JOINT_STALL`, for shared globals that
    move late; a shared outline, pinned by every contact, stops as a single-log solve).
    ``damping``: a Levenberg-Marquardt term added to the Gauss-Newton Hessian's diagonal
    (cost units per unit of each variable squared): it changes the steps, not the optimum,
    and keeps them finite where J'J is singular."""
    X, P, r, J, g, Jg = joint.X, joint.P, joint.r, joint.J, joint.g, joint.Jg
    f = ca.sumsqr(r)
    JT = J.T
    gn = 2 * ca.mtimes(JT, J)
    if damping:
        gn = gn + damping * ca.DM.eye(X.shape[0])
    gn = ca.triu(gn)
    grad = ca.densify(2 * ca.mtimes(JT, r))
    lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", g.shape[0])
    grad_f = ca.Function("gf", [X, P], [f, grad], ["x", "p"], ["f", "grad_f_x"])
    jac_g = ca.Function("jg", [X, P], [g, Jg], ["x", "p"], ["g", "jac_g_x"])
    hess = ca.Function("hl", [X, P, lam_f, lam_g], [lam_f * gn], ["x", "p", "lam_f", "lam_g"],
                       ["triu_hess_gamma_x_x"])
    oracle = SimpleNamespace(
        x=X, p=P, g=g, grad_f=grad_f, jac_g=jac_g, hess_lag=hess,
        derivatives=ca.Function("jd", [X, P], [f, grad, g, Jg, gn], ["x", "p"],
                                ["f", "grad_f", "g", "jac_g", "hess_gn"]))
    oracle.derivative_sources = (grad_f, jac_g, hess)
    keep = cached_oracles(oracle)
    opts = {"print_time": False, "ipopt.print_level": print_level, "ipopt.sb": "yes",
            "ipopt.max_iter": max_iter, "ipopt.tol": 1e-8,
            **{f"ipopt.{k}": v for k, v in {
                **STALL_TERMINATION, **(JOINT_STALL if stall is None else stall),
                **FIXED_VARIABLES, **MUMPS_OPTIONS}.items()},
            **{k: v for k, v in keep.items() if k != "cache"}}
    nlp = {"x": X, "p": P, "f": ca.sumsqr(joint.r_plain), "g": g}  # trial points: f alone
    return ca.nlpsol(name, "ipopt", nlp, opts), keep
