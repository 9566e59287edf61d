"""Numerical solution of a built :class:`~tactile_nlp.nlp.formulation.TactileNLP` with IPOPT."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from tactile_nlp.base import clock, interrupts
from tactile_nlp.config.estimation_settings import SolverSpec
from tactile_nlp.config.ipopt import ipopt_options
from tactile_nlp.estimate.iterate_cache import cached_oracles, can_cache
from tactile_nlp.nlp.formulation import TactileNLP

# IPOPT return statuses that count as a converged solve.
SUCCESS_STATUSES = ("Solve_Succeeded", "Solved_To_Acceptable_Level")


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


def make_solver(nlp: TactileNLP, options: SolverSpec, cached: bool = True,
                iteration_callback: ca.Function | None = None) -> ca.Function:
    """An IPOPT ``nlpsol`` for the NLP (reusable across data: data are parameters).

    ``cached``: IPOPT's grad_f, jac_g and hess_lag come from one evaluation per iterate
    (:mod:`tactile_nlp.estimate.iterate_cache`); Python callbacks, so not for code generation
    (:mod:`tactile_nlp.export.codegen` asks for ``cached=False``). ``iteration_callback``: called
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
    :class:`~tactile_nlp.base.interrupts.Interrupted` instead of returning the iterate CasADi
    hands back (status ``NonIpopt_Exception_Thrown``), also when it came during the build."""
    options = options or SolverSpec()
    t0 = clock.now()
    if solver is None:
        solver = make_solver(nlp, options)
    t1 = clock.now()
    keep = getattr(solver, "_tactile_oracles", None)
    if keep is not None:  # progress of this solve, from now
        keep["cache"].start_clock()
    with interrupts.handling():
        try:
            res = solver(x0=x0, p=p, lbx=lbx, ubx=ubx, lbg=nlp.lbg, ubg=nlp.ubg)
        finally:
            interrupts.check()  # CasADi returns normally (or raises) after a signal
    t2 = clock.now()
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
