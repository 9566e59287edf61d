"""Solvers of the window NLP (tactile_nlp.window) with a fixed small budget per update.

The window problem is built once; each update only changes x0, p and the bounds. Two
solvers from the casadi wheel, chosen by ``online.solver``:

- ``ipopt``: IPOPT with the batch's options (tactile_nlp.solver: the structured
  derivatives, the Gauss-Newton Hessian, the stall stop), warm-started, capped at
  ``online.max_iter`` iterations;
- ``sqp``: CasADi's ``sqpmethod`` with the ``qrqp`` QP solver: Gauss-Newton SQP, one sparse
  QP per iteration, from the same derivative functions; stops when the step is small.

Measured side by side in results/online.md (``python benchmarks/online.py``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from tactile_nlp.settings import SolverSpec
from tactile_nlp.solver import SUCCESS_STATUSES, ipopt_options
from tactile_nlp.window import Window

SOLVERS = ("gn", "ipopt", "sqp")
# the Gauss-Newton KKT system [H + d I, A^T; A, -e I] is quasi-definite for d, e > 0, so
# CasADi's LDL (no pivoting, code-generated) factorises it; small next to H (entries 1e-2..1e8)
GN_REGULARISATION = (1e-9, 1e-12)
# an update that used its whole budget is not a failure: the next update continues from it
BUDGET_STATUSES = ("Maximum_Iterations_Exceeded",)

# IPOPT warm-started from the previous window: the only inequalities are a free c's
# bounds, far from the solution, so a small barrier parameter from the start
IPOPT_WARM: dict[str, Any] = {"mu_init": 1e-6, "warm_start_init_point": "yes",
                              "warm_start_bound_push": 1e-9, "warm_start_mult_bound_push": 1e-9}


@dataclass
class WindowSolve:
    """One update's solve."""

    x: np.ndarray
    f: float
    status: str
    success: bool  # converged, or stopped by the budget with a finite iterate
    iterations: int
    solve_s: float
    constraint_violation: float = 0.0  # max |g| at x


class WindowSolver:
    """A built solver of one window NLP: ``solve(x0, p, lbx, ubx)``."""

    def __init__(self, window: Window, function: ca.Function, name: str) -> None:
        self.window, self.function, self.name = window, function, name

    def solve(self, x0: np.ndarray, p: np.ndarray, lbx: np.ndarray,
              ubx: np.ndarray) -> WindowSolve:
        nlp = self.window.nlp
        t0 = time.perf_counter()
        res = self.function(x0=x0, p=p, lbx=lbx, ubx=ubx, lbg=nlp.lbg, ubg=nlp.ubg)
        dt = time.perf_counter() - t0
        stats = self.function.stats()
        status = str(stats.get("return_status", "unknown"))
        x = np.asarray(res["x"]).ravel()
        ok = bool(np.all(np.isfinite(x))) and (
            status in SUCCESS_STATUSES + BUDGET_STATUSES or bool(stats.get("success")))
        g = np.asarray(res["g"]).ravel()
        return WindowSolve(x, float(res["f"]), status, ok, int(stats.get("iter_count", -1)), dt,
                           float(np.max(np.abs(g))) if g.size else 0.0)


def _jac_fg(window: Window) -> ca.Function:
    nlp = window.nlp
    f, grad = nlp.grad_f(nlp.x, nlp.p)
    g, jg = nlp.jac_g(nlp.x, nlp.p)
    return ca.Function("nlp_jac_fg", [nlp.x, nlp.p], [f, grad, g, jg],
                       ["x", "p"], ["f", "grad_f_x", "g", "jac_g_x"])


def _gauss_newton(window: Window) -> ca.Function:
    nlp = window.nlp
    lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", nlp.g.shape[0])
    jac = nlp.residual_jacobian
    return ca.Function("nlp_hess_l", [nlp.x, nlp.p, lam_f, lam_g],
                       [lam_f * 2 * ca.mtimes(jac.T, jac)],
                       ["x", "p", "lam_f", "lam_g"], ["hess_gamma_x_x"])


def sqp_options(window: Window, max_iter: int) -> dict[str, Any]:
    """sqpmethod + qrqp options: Gauss-Newton Hessian, structured derivatives, silent."""
    return {
        "qpsol": "qrqp", "max_iter": max_iter, "hess_lag": _gauss_newton(window),
        "jac_fg": _jac_fg(window), "tol_pr": 1e-8, "tol_du": 1e-6, "min_step_size": 1e-12,
        "print_time": False, "print_header": False, "print_iteration": False,
        "print_status": False, "error_on_fail": False,
        "qpsol_options": {"print_iter": False, "print_header": False, "print_info": False,
                          "error_on_fail": False},
    }


def gauss_newton_function(window: Window, iterations: int) -> ca.Function:
    """(x0, p, fixed) -> (x, f, |g|_inf, |last step|_inf): ``iterations`` full Gauss-Newton
    SQP steps, unrolled into one Function (a fixed cost per update, code-generable).

    Each step solves the KKT system of the Gauss-Newton model (Hessian 2 J^T J, the
    constraints linearised) with CasADi's sparse LDL; variables with ``fixed`` = 1 (the
    gauge) do not move."""
    nlp = window.nlp
    n, m = nlp.layout.n_x, nlp.g.shape[0]
    x, p, fixed = nlp.x, nlp.p, ca.MX.sym("fixed", n)
    free = 1 - fixed
    d, e = GN_REGULARISATION
    xk, dx = x, ca.MX.zeros(n)
    for _ in range(iterations):
        _, grad, g, jg, h_up = nlp.derivatives(xk, p)
        h = h_up + h_up.T - ca.diag(ca.diag(h_up))
        a = ca.mtimes(jg, ca.diag(free))
        kkt = ca.blockcat([[ca.mtimes([ca.diag(free), h, ca.diag(free)]) + ca.diag(fixed)
                            + d * ca.DM.eye(n), a.T], [a, -e * ca.DM.eye(m)]])
        dx = ca.solve(kkt, ca.vertcat(-free * grad, -g), "ldl")[:n]
        xk = xk + dx
    f_end, g_end = ca.Function("fg", [x, p], [nlp.f, nlp.g])(xk, p)
    return ca.Function("window_gauss_newton", [x, p, fixed],
                       [xk, f_end, ca.norm_inf(g_end), ca.norm_inf(dx)],
                       ["x0", "p", "fixed"], ["x", "f", "g_norm", "step"])


class Buffered:
    """A CasADi Function called through its buffer interface: numpy arrays in and out, no
    DM conversion (which costs about a millisecond for the window's 3,000-odd parameters).
    The outputs are views, overwritten by the next call."""

    def __init__(self, function: ca.Function) -> None:
        f = self.function = function
        self.inputs = [np.zeros(f.nnz_in(i)) for i in range(f.n_in())]
        self.outputs = [np.zeros(f.nnz_out(i)) for i in range(f.n_out())]
        self._buf, self._eval = f.buffer()
        for i, a in enumerate(self.inputs):
            self._buf.set_arg(i, memoryview(a))
        for i, o in enumerate(self.outputs):
            self._buf.set_res(i, memoryview(o))

    def __call__(self, *args: Any) -> list[np.ndarray]:
        for a, v in zip(self.inputs, args):
            a[:] = np.asarray(v, dtype=float).ravel(order="F")
        self._eval()
        if self._buf.ret() != 0:
            raise RuntimeError(f"evaluation of {self.function.name()} failed")
        return self.outputs


class GaussNewtonSolver(WindowSolver):
    """The unrolled Gauss-Newton function (:func:`gauss_newton_function`), buffered."""

    def __init__(self, window: Window, iterations: int) -> None:
        super().__init__(window, gauss_newton_function(window, iterations), "gn")
        self.iterations = iterations
        self.call = Buffered(self.function)

    def solve(self, x0: np.ndarray, p: np.ndarray, lbx: np.ndarray,
              ubx: np.ndarray) -> WindowSolve:
        t0 = time.perf_counter()
        out = self.call(x0, p, lbx == ubx)
        x = np.clip(out[0], lbx, ubx)  # a free c kept inside its bounds
        f, viol = float(out[1][0]), float(out[2][0])
        ok = bool(np.all(np.isfinite(x)) and np.isfinite(f))
        status = "Gauss_Newton_Steps" if ok else "Gauss_Newton_Not_Finite"
        return WindowSolve(x.copy(), f, status, ok, self.iterations, time.perf_counter() - t0,
                           viol)


def make_window_solver(window: Window, name: str, max_iter: int,
                       spec: SolverSpec | None = None) -> WindowSolver:
    """The window's solver ``name`` (one of SOLVERS) with ``max_iter`` iterations an update."""
    nlp = window.nlp
    if name == "gn":
        return GaussNewtonSolver(window, max_iter)
    if name == "ipopt":
        spec = SolverSpec(max_iter=max_iter) if spec is None else spec
        opts = ipopt_options(nlp, SolverSpec(max_iter=max_iter, tol=spec.tol,
                                             linear_solver=spec.linear_solver,
                                             ipopt=spec.ipopt))
        opts.update({f"ipopt.{k}": v for k, v in IPOPT_WARM.items()})
        function = ca.nlpsol("window_ipopt", "ipopt", nlp.nlp_dict(), opts)
    elif name == "sqp":
        function = ca.nlpsol("window_sqp", "sqpmethod", nlp.nlp_dict(),
                             sqp_options(window, max_iter))
    else:
        raise ValueError(f"unknown window solver {name!r} (choices: {', '.join(SOLVERS)})")
    return WindowSolver(window, function, name)
