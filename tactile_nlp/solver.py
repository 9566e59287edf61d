"""Numerical solution of a built :class:`~tactile_nlp.formulation.TactileNLP` with IPOPT."""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from tactile_nlp import interrupts
from tactile_nlp.formulation import TactileNLP
from tactile_nlp.iterate_cache import cached_oracles, can_cache
from tactile_nlp.settings import SolverSpec

# IPOPT return statuses that count as a converged solve.
SUCCESS_STATUSES = ("Solve_Succeeded", "Solved_To_Acceptable_Level")


# Contact switching (stick/slide, the nearest edge) leaves kinks in the NLP, and at the
# optimum IPOPT can cycle between two iterates on either side of one. These defaults stop a
# solve whose cost has stalled (relative change < 1e-3 for 3 iterations) with feasible
# constraints, as "Solved_To_Acceptable_Level". Any of them can be overridden in
# ``estimation.solver.ipopt``.
STALL_TERMINATION: dict[str, Any] = {
    "acceptable_tol": 1e20,
    "acceptable_obj_change_tol": 1e-3,
    "acceptable_iter": 3,
    "acceptable_constr_viol_tol": 1e-6,
    # the only inequalities are the bounds of a free c, far from the solution; at the kinks
    # the barrier subproblem never converges, mu stays at 0.1 and the complementarity test
    # (default 0.01) would block this stop: free-c solves then ran to max_iter
    # (results/pressure.md, before: 500 iterations; after: 11 in the second stage)
    "acceptable_compl_inf_tol": 1e20,
}

# With mu_c (or the probe offset) estimated, the stick/slide switches move with the variable
# itself and IPOPT can end in a 2-cycle across a kink: on the physics-engine square the cost
# alternated 13.47 / 13.50 (2e-3 relative) with constraint violations 6e-5 / 9e-6 mm from
# iteration 4 to the iteration limit (500, 63 s; the exact Hessian cycles too). Such NLPs
# stop when the cost changes by less than 1e-2 (relative) for 3 iterations with the
# constraints met to 1e-4 (mm, rad): 16 iterations there, G 0.36 mm.
FREE_PHYSICS_STALL: dict[str, Any] = {
    "acceptable_obj_change_tol": 1e-2,
    "acceptable_constr_viol_tol": 1e-4,
}

# The gauge (theta of the first knot) is a variable with lbx == ubx. IPOPT's default
# ``make_parameter`` also computes that variable's bound multiplier, from a second
# objective gradient at every iterate: 22 grad_f calls for 9 iterations (results/
# benchmarks.md). ``make_parameter_nodual`` removes it the same way without the multiplier
# (nothing here reads it): 11 calls, the same iterates.
FIXED_VARIABLES: dict[str, Any] = {"fixed_variable_treatment": "make_parameter_nodual"}

# MUMPS ordering: QAMD, the approximate minimum degree for matrices with quasi-dense rows,
# which the KKT matrix has (the shape's 2N columns meet every observation and, through c,
# every motion constraint). Against IPOPT's automatic choice, the same iterates and 10-25 %
# less linear-algebra time from T = 1,000 up (results/benchmarks.md).
MUMPS_OPTIONS: dict[str, Any] = {"mumps_pivot_order": 6}


@dataclass
class SolveOutput:
    """What IPOPT returned, with timings."""

    x: np.ndarray  # final iterate (also when not converged)
    f: float  # final cost
    status: str  # IPOPT's return status
    success: bool  # status is a converged one
    iterations: int
    solver_build_s: float  # nlpsol construction (derivative generation)
    solve_s: float  # IPOPT wall time
    constraint_violation: float  # max |g - lbg| at the final iterate (all g are equalities)
    stats: dict[str, Any]


def ipopt_options(nlp: TactileNLP, options: SolverSpec) -> dict[str, Any]:
    """The nlpsol option dict: silence, tolerances, STALL_TERMINATION, FIXED_VARIABLES and
    (with MUMPS) MUMPS_OPTIONS, then the user's ``ipopt`` options over them; the
    Gauss-Newton Hessian and the structured ``jac_g`` and ``grad_f`` when the NLP has them."""
    opts: dict[str, Any] = {
        "print_time": False,
        "ipopt.print_level": options.print_level,
        "ipopt.sb": "yes",
        "ipopt.max_iter": options.max_iter,
        "ipopt.tol": options.tol,
        "ipopt.linear_solver": options.linear_solver,
    }
    defaults = {**STALL_TERMINATION, **FIXED_VARIABLES}
    structure = getattr(nlp, "structure", None)
    if structure is not None and "free" in (structure.friction, structure.probe_offset):
        defaults.update(FREE_PHYSICS_STALL)
    if options.linear_solver == "mumps":
        defaults.update(MUMPS_OPTIONS)
    for key, value in {**defaults, **options.ipopt}.items():
        opts[f"ipopt.{key}"] = value
    if nlp.hess_lag is not None:
        opts["hess_lag"] = nlp.hess_lag
    # Structured derivatives (per-knot/per-interval SX Jacobians mapped over time): several
    # times cheaper than CasADi's MX Jacobian of the mapped graph (results/benchmarks.md).
    if getattr(nlp, "jac_g", None) is not None:
        opts["jac_g"] = nlp.jac_g
    if getattr(nlp, "grad_f", None) is not None:
        opts["grad_f"] = nlp.grad_f
    return opts


def make_solver(nlp: TactileNLP, options: SolverSpec, cached: bool = True,
                iteration_callback: ca.Function | None = None) -> ca.Function:
    """An IPOPT ``nlpsol`` for the NLP (reusable across data: data are parameters).

    ``cached``: IPOPT's grad_f, jac_g and hess_lag come from one evaluation per iterate
    (:mod:`tactile_nlp.iterate_cache`); Python callbacks, so not for code generation
    (:mod:`tactile_nlp.codegen` asks for ``cached=False``). ``iteration_callback``: called
    with nlpsol's outputs after every iteration (CasADi's option; the benchmark's G trace)."""
    opts = ipopt_options(nlp, options)
    if iteration_callback is not None:
        opts["iteration_callback"] = iteration_callback
    keep = None
    if cached and can_cache(nlp):
        keep = cached_oracles(nlp)
        opts.update({k: v for k, v in keep.items() if k != "cache"})
    solver = ca.nlpsol("tactile_nlp", "ipopt", nlp.nlp_dict(), opts)
    solver._tactile_oracles = keep  # the callbacks must outlive the solver's calls
    solver._tactile_iteration_callback = iteration_callback  # so must this one
    return solver


def solve(
    nlp: TactileNLP,
    x0: np.ndarray,
    p: np.ndarray,
    lbx: np.ndarray,
    ubx: np.ndarray,
    options: SolverSpec | None = None,
    solver: ca.Function | None = None,
) -> SolveOutput:
    """Run IPOPT from ``x0`` with ``options`` (default: the YAML's defaults); never raises on
    non-convergence (see ``success``).

    An interrupt (Ctrl-C, or SIGTERM under the CLI) raises
    :class:`~tactile_nlp.interrupts.Interrupted` instead of returning the iterate CasADi
    hands back (status ``NonIpopt_Exception_Thrown``), also when it came during the build."""
    options = options or SolverSpec()
    t0 = time.perf_counter()
    if solver is None:
        solver = make_solver(nlp, options)
    t1 = time.perf_counter()
    keep = getattr(solver, "_tactile_oracles", None)
    if keep is not None:  # progress of this solve, from now
        keep["cache"].start_clock()
    with interrupts.handling():
        try:
            res = solver(x0=x0, p=p, lbx=lbx, ubx=ubx, lbg=nlp.lbg, ubg=nlp.ubg)
        finally:
            interrupts.check()  # CasADi returns normally (or raises) after a signal
    t2 = time.perf_counter()
    stats = solver.stats()
    status = str(stats.get("return_status", "unknown"))
    g = np.asarray(res["g"]).ravel()
    viol = float(np.max(np.abs(g - nlp.lbg))) if g.size else 0.0
    return SolveOutput(
        x=np.asarray(res["x"]).ravel(),
        f=float(res["f"]),
        status=status,
        success=status in SUCCESS_STATUSES,
        iterations=int(stats.get("iter_count", -1)),
        solver_build_s=t1 - t0,
        solve_s=t2 - t1,
        constraint_violation=viol,
        stats={k: v for k, v in stats.items() if isinstance(v, (int, float, str, bool))},
    )
