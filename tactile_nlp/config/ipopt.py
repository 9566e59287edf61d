"""IPOPT's options: those a solve passes (:func:`ipopt_options`), and the user's own checked
when the problem file is read, not after the simulation.

``estimation.solver.ipopt`` passes options through to IPOPT verbatim, and IPOPT reads them
only when a solve starts: an unknown name (``foo_bar``), a value of the wrong type or out of
IPOPT's range (``tol: -1``), or a linear solver this installation lacks (``ma57`` without
HSL) used to surface as a RuntimeError traceback, or the status ``Invalid_Option``, after the
whole simulation. :func:`option_problem` runs IPOPT once on a one-variable problem with the
same options (about 5 ms) and, when it refuses them, finds the option to blame and IPOPT's
own explanation (which it prints on stdout, captured here).
"""

from __future__ import annotations

import os
import sys
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from functools import lru_cache
from types import SimpleNamespace
from typing import Any

from tactile_nlp.base import interrupts


@contextmanager
def _stdout_captured(into: list[str]) -> Iterator[None]:
    """File descriptor 1 redirected to a temporary file for the block (IPOPT writes there
    from C); its text is appended to ``into``."""
    sys.stdout.flush()
    saved = os.dup(1)
    with tempfile.TemporaryFile() as tmp:
        os.dup2(tmp.fileno(), 1)
        try:
            yield
        finally:
            os.dup2(saved, 1)
            os.close(saved)
            tmp.seek(0)
            into.append(tmp.read().decode("utf-8", errors="replace"))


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


def ipopt_options(nlp: Any, options: Any) -> dict[str, Any]:
    """The nlpsol option dict: :func:`ipopt_settings`; the Gauss-Newton Hessian and the
    structured ``jac_g`` and ``grad_f`` when the NLP has them."""
    opts = ipopt_settings(getattr(nlp, "structure", None), options)
    if nlp.hess_lag is not None:
        opts["hess_lag"] = nlp.hess_lag
    # Structured derivatives (per-knot/per-interval SX Jacobians mapped over time): several
    # times cheaper than CasADi's MX Jacobian of the mapped graph (results/benchmarks.md).
    if getattr(nlp, "jac_g", None) is not None:
        opts["jac_g"] = nlp.jac_g
    if getattr(nlp, "grad_f", None) is not None:
        opts["grad_f"] = nlp.grad_f
    return opts


def ipopt_settings(structure: Any, options: Any) -> dict[str, Any]:
    """IPOPT's settings for an NLP of ``structure`` (None: unknown): silence, tolerances,
    STALL_TERMINATION, FIXED_VARIABLES and (with MUMPS) MUMPS_OPTIONS, then the user's
    ``ipopt`` options over them (also the structured solver's stopping rule)."""
    opts: dict[str, Any] = {
        "print_time": False,
        "ipopt.print_level": options.print_level,
        "ipopt.sb": "yes",
        "ipopt.max_iter": options.max_iter,
        "ipopt.tol": options.tol,
        "ipopt.linear_solver": options.linear_solver,
    }
    defaults = {**STALL_TERMINATION, **FIXED_VARIABLES}
    if structure is not None and "free" in (structure.friction, structure.probe_offset):
        defaults.update(FREE_PHYSICS_STALL)
    if options.linear_solver == "mumps":
        defaults.update(MUMPS_OPTIONS)
    for key, value in {**defaults, **options.ipopt}.items():
        opts[f"ipopt.{key}"] = value
    return opts


def _run(opts: dict[str, Any]) -> str | None:
    """None if IPOPT accepts ``opts`` (nlpsol options) on a trivial problem; else why not."""
    import casadi as ca

    x = ca.MX.sym("x")
    printed: list[str] = []
    try:
        with _stdout_captured(printed):
            solver = ca.nlpsol("ipopt_option_check", "ipopt", {"x": x, "f": (x - 1) ** 2}, opts)
            try:
                solver(x0=0.0)
            finally:
                interrupts.check()  # CasADi turns a signal inside IPOPT into a status
        status = str(solver.stats().get("return_status"))
    except RuntimeError as exc:
        lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip()]
        return _explain(printed[0] if printed else "",
                        lines[-1].split(": ", 1)[-1] if lines else "refused")
    if status == "Invalid_Option":
        return "IPOPT returned Invalid_Option (a linear solver this installation lacks?)"
    return None


def _explain(printed: str, why: str) -> str:
    """IPOPT's own words on a refused option (its first complaint, the valid settings or
    range), else CasADi's ``why``."""
    lines = printed.splitlines()
    said = [ln.strip().replace(" Check the option documentation.", "").rstrip(".")
            for ln in lines if ln.startswith(("Setting:", "Tried to set"))]
    if not said:
        return why if why != "type mismatch" else "a value of another type is expected"
    parts = said[:1]
    if "Valid Settings:" in lines:
        i = lines.index("Valid Settings:") + 1
        valid = []
        while i < len(lines) and lines[i].startswith("\t"):
            valid.append(lines[i].strip().split(" (", 1)[0])
            i += 1
        parts.append("valid settings: " + ", ".join(valid))
    ranges = [ln.strip() for ln in lines if "<=" in ln or " < " in ln]
    if ranges:
        parts.append(f"IPOPT's range: {ranges[0]} (the default in parentheses)")
    return "; ".join(parts)


def _nlpsol_options(linear_solver: str, print_level: int, extra: dict[str, Any]) -> dict:
    """The options a solve passes (solver.ipopt_options, on an NLP without derivatives of
    its own), with ``extra`` as ``estimation.solver.ipopt``."""
    spec = SimpleNamespace(linear_solver=linear_solver, print_level=print_level, ipopt=extra,
                           max_iter=3, tol=1e-8)
    nlp = SimpleNamespace(hess_lag=None, jac_g=None, grad_f=None)
    return ipopt_options(nlp, spec)  # type: ignore[arg-type]


@lru_cache(maxsize=256)
def _problem(linear_solver: str, items: tuple[tuple[str, Any], ...]) -> tuple[str, str] | None:
    why = _run(_nlpsol_options(linear_solver, 0, dict(items)))
    if why is None:
        return None
    if _run(_nlpsol_options(linear_solver, 0, {})) is not None:
        return "linear_solver", f"IPOPT cannot use linear solver {linear_solver!r}: {why}"
    for key, value in items:  # the first option that IPOPT refuses on its own
        alone = _run(_nlpsol_options(linear_solver, 0, {key: value}))
        if alone is not None:
            return f"ipopt.{key}", f"IPOPT refuses {key} = {value!r}: {alone}"
    return "ipopt", f"IPOPT refuses these options together: {why}"


def option_problem(linear_solver: str, ipopt: dict[str, Any]) -> tuple[str, str] | None:
    """(key below ``estimation.solver``, message) of the first option IPOPT refuses, or None.
    Results are cached: a sweep's cases share their solver settings."""
    try:
        items = tuple(sorted(ipopt.items()))
        hash(items)
    except TypeError:
        return None  # the schema's own check reports values that are not scalars
    return _problem(linear_solver, items)


def ipopt_accepts_rule(values: dict[str, Any], at: Any) -> None:
    """IPOPT accepts the options of ``estimation.solver`` (names, types, ranges, the linear
    solver): tried on a one-variable problem when the problem is loaded, not found out after
    the simulation. A rule of the whole problem (attached in :mod:`tactile_nlp.config.problem`)."""
    solver = values["estimation"].solver
    if not solver.ipopt and solver.linear_solver == "mumps":
        return  # the defaults: IPOPT takes them
    found = option_problem(solver.linear_solver, solver.ipopt)
    if found is not None:
        key, message = found
        raise (at / "estimation" / "solver" / key).problem(message)
