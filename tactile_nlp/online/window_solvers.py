"""Solvers of the window NLP (tactile_nlp.online.window) with a fixed small budget per update.

The window problem is built once; each update only changes x0, p and the bounds. Two
solvers from the casadi wheel, chosen by ``online.solver``:

- ``ipopt``: IPOPT with the batch's options (tactile_nlp.estimate.solver: the structured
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

from tactile_nlp.config.estimation_settings import SolverSpec
from tactile_nlp.config.ipopt import ipopt_options
from tactile_nlp.estimate.solver import SUCCESS_STATUSES
from tactile_nlp.online.window import Window, z_index

SOLVERS = ("gn", "ipopt", "sqp")
# the Gauss-Newton KKT system [H + d I, A^T; A, -e I] is quasi-definite for d, e > 0, so
# CasADi's LDL (no pivoting, code-generated) factorises it; small next to H (entries 1e-2..1e8)
GN_REGULARISATION = (1e-9, 1e-12)
LINE_SEARCH = (1.0, 0.5, 0.25, 0.125)  # step lengths tried by the Gauss-Newton steps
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


def gauss_newton_functions(window: Window) -> tuple[ca.Function, ca.Function]:
    """The Gauss-Newton SQP step and the merit of the window NLP, as two Functions
    (code-generable; :class:`GaussNewtonSolver` and the exported C tracker loop over them).

    ``step(x, p, fixed) -> (dx, f, |g|_1, nu)``: the KKT system of the Gauss-Newton model
    (Hessian 2 J^T J, the constraints linearised) solved with CasADi's sparse LDL (it is
    quasi-definite, GN_REGULARISATION); variables with ``fixed`` = 1 (the gauge) do not
    move; nu = 2 |lambda|_inf + 1, the weight of |g|_1 in the merit. ``merit(x, p) -> (f,
    |g|_1, |g|_inf)``."""
    nlp = window.nlp
    if not window.shape_in_prior:
        return _known_shape_functions(window)
    n, m = nlp.layout.n_x, nlp.g.shape[0]
    x, p, fixed = nlp.x, nlp.p, ca.MX.sym("fixed", n)
    free = 1 - fixed
    d, e = GN_REGULARISATION
    f, grad, g, jg, h_up = nlp.derivatives(x, p)
    h = h_up + h_up.T - ca.diag(ca.diag(h_up))
    a = ca.mtimes(jg, ca.diag(free))
    kkt = ca.blockcat([[ca.mtimes([ca.diag(free), h, ca.diag(free)]) + ca.diag(fixed)
                        + d * ca.DM.eye(n), a.T], [a, -e * ca.DM.eye(m)]])
    sol = ca.solve(kkt, ca.vertcat(-free * grad, -g), "ldl")
    step = ca.Function("window_gn_step", [x, p, fixed],
                       [sol[:n], f, ca.norm_1(g), 2 * ca.norm_inf(sol[n:]) + 1],
                       ["x", "p", "fixed"], ["dx", "f", "g_norm1", "nu"])
    merit = ca.Function("window_merit", [x, p], [nlp.f, ca.norm_1(nlp.g), ca.norm_inf(nlp.g)],
                        ["x", "p"], ["f", "g_norm1", "g_norm_inf"])
    return step, merit


def _known_shape_functions(window: Window) -> tuple[ca.Function, ca.Function]:
    """:func:`gauss_newton_functions` for a known outline (mode P): the Jacobians only with
    respect to the poses and free globals (the shape's 2N columns, constant, are never
    formed: on a 99-point outline they were most of the work); dx is 0 on the shape."""
    nlp = window.nlp
    lay = nlp.layout
    k = 2 * lay.n_points
    n = lay.n_x
    xs, xf, p = ca.MX.sym("xs", k), ca.MX.sym("xf", n - k), nlp.p
    x = ca.MX.sym("x", n)
    fixed = ca.MX.sym("fixed", n)
    r, jr, g, jg = _known_shape_jacobians(window)(xs, xf, p)
    m = g.shape[0]
    d, e = GN_REGULARISATION
    fr = fixed[k:]
    free = 1 - fr
    h = 2 * ca.mtimes(jr.T, jr)
    grad = 2 * ca.mtimes(jr.T, r)
    a = ca.mtimes(jg, ca.diag(free))
    kkt = ca.blockcat([[ca.mtimes([ca.diag(free), h, ca.diag(free)]) + ca.diag(fr)
                        + d * ca.DM.eye(n - k), a.T], [a, -e * ca.DM.eye(m)]])
    sol = ca.solve(kkt, ca.vertcat(-free * grad, -g), "ldl")
    inner = ca.Function("gn_inner", [xs, xf, p, fixed],
                        [ca.vertcat(ca.DM.zeros(k), sol[: n - k]), ca.sumsqr(r), ca.norm_1(g),
                         2 * ca.norm_inf(sol[n - k:]) + 1])
    out = inner(x[:k], x[k:], p, fixed)
    step = ca.Function("window_gn_step", [x, p, fixed], out, ["x", "p", "fixed"],
                       ["dx", "f", "g_norm1", "nu"])
    merit = ca.Function("window_merit", [nlp.x, p], [nlp.f, ca.norm_1(nlp.g),
                                                     ca.norm_inf(nlp.g)],
                        ["x", "p"], ["f", "g_norm1", "g_norm_inf"])
    return step, merit


def _known_shape_jacobians(window: Window) -> ca.Function:
    """(shape, poses and globals, p) -> (r, dr/dx_f, g, dg/dx_f) of a known-outline window,
    expanded to SX: the derivatives only in the free columns, in one flat SX graph (the MX
    graph's Jacobian through the mapped terms took about four times as long an update on
    a 99-vertex outline)."""
    if "known_shape_jacobians" in window.functions:
        return window.functions["known_shape_jacobians"]
    nlp = window.nlp
    lay = nlp.layout
    k, n = 2 * lay.n_points, lay.n_x
    rf = nlp.residual_function().expand()
    gf = ca.Function("g", [nlp.x, nlp.p], [nlp.g]).expand()
    xs, xf, p = ca.SX.sym("xs", k), ca.SX.sym("xf", n - k), ca.SX.sym("p", lay.n_p)
    full = ca.vertcat(xs, xf)
    r, g = rf(full, p), gf(full, p)
    f = window.functions["known_shape_jacobians"] = ca.Function(
        "known_shape_jacobians", [xs, xf, p], [r, ca.jacobian(r, xf), g, ca.jacobian(g, xf)])
    return f


def band_function(window: Window) -> ca.Function:
    """``band(x, p, fixed) -> cov``: the Gauss-Newton posterior covariance of z = (vec shape
    unless the outline is known, the window's last pose, free globals) at x, as one
    Function: the top-left block of the inverse of the Gauss-Newton KKT matrix (that of
    :func:`gauss_newton_functions`) is Z (Z^T J^T J Z)^-1 Z^T, the covariance on the
    manifold of the constraints, read on z's columns by one sparse LDL solve. Fixed
    variables (``fixed`` = 1) have none. The weights are read as inverse variances;
    a direction nothing informs has a variance of about 1 / GN_REGULARISATION[0]
    (:func:`tactile_nlp.online.window.last_knot_covariance` is the same by
    marginalisation, one knot at a time)."""
    nlp = window.nlp
    lay = nlp.layout
    n, m = lay.n_x, nlp.g.shape[0]
    z = z_index(lay, lay.n_knots - 1, window.shape_in_prior).tolist()
    x, p, fixed = nlp.x, nlp.p, ca.MX.sym("fixed", n)
    d, e = GN_REGULARISATION
    if window.shape_in_prior:
        jr = nlp.residual_jacobian
        jg = nlp.jac_g(x, p)[1]
        info = ca.mtimes(jr.T, jr)
        cols, k = list(range(n)), 0
    else:  # a known outline: only the free columns, as the step's
        k = 2 * lay.n_points
        _, jr, _, jg = _known_shape_jacobians(window)(x[:k], x[k:], p)
        info = ca.mtimes(jr.T, jr)
        cols = list(range(k, n))
    nf = len(cols)
    fr = fixed[cols]
    free = 1 - fr
    a = ca.mtimes(jg, ca.diag(free))
    kkt = ca.blockcat([[ca.mtimes([ca.diag(free), info, ca.diag(free)]) + ca.diag(fr)
                        + d * ca.DM.eye(nf), a.T], [a, -e * ca.DM.eye(m)]])
    pick = np.zeros((nf + m, len(z)))
    pick[[cols.index(i) for i in z], np.arange(len(z))] = 1.0
    rhs = ca.mtimes(ca.diag(ca.vertcat(free, ca.DM.ones(m))), ca.DM(pick))
    sol = ca.solve(kkt, rhs, "qr")  # (the LDL without pivoting lost digits here)
    cov = ca.mtimes(ca.DM(pick[:nf].T), ca.mtimes(ca.diag(free), sol[:nf, :]))
    return ca.Function("window_band", [x, p, fixed], [cov], ["x", "p", "fixed"], ["cov"])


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
    """At most ``iterations`` Gauss-Newton SQP steps (:func:`gauss_newton_functions`), each
    of the first length in LINE_SEARCH that lowers the merit f + nu |g|_1; none lowers it:
    stop (contact switching leaves kinks at which full steps cycle: on the square between
    two points 2.5 % apart in cost). The C tracker (tactile_nlp.export.tracker) runs this
    same loop on the generated functions."""

    def __init__(self, window: Window, iterations: int,
                 functions: tuple[ca.Function, ca.Function] | None = None) -> None:
        step, merit = gauss_newton_functions(window) if functions is None else functions
        super().__init__(window, step, "gn")
        self.iterations = iterations
        self.step, self.merit = Buffered(step), Buffered(merit)

    def solve(self, x0: np.ndarray, p: np.ndarray, lbx: np.ndarray,
              ubx: np.ndarray) -> WindowSolve:
        t0 = time.perf_counter()
        x, fixed = np.clip(x0, lbx, ubx), (lbx == ubx).astype(float)
        taken = 0
        f, viol = float("nan"), float("nan")
        for _ in range(self.iterations):
            dx, f0, g0, nu = (v.copy() for v in self.step(x, p, fixed))
            merit0 = f0[0] + nu[0] * g0[0]
            f = f0[0]
            for alpha in LINE_SEARCH:
                x_try = np.clip(x + alpha * dx, lbx, ubx)  # a free c inside its bounds
                f_try, g_try, g_inf = self.merit(x_try, p)
                if f_try[0] + nu[0] * g_try[0] < merit0:
                    x, f, viol = x_try, float(f_try[0]), float(g_inf[0])
                    taken += 1
                    break
            else:
                break  # no step length lowers the merit: as far as this model goes
        if not np.isfinite(viol):
            f_end, _, g_inf = self.merit(x, p)
            f, viol = float(f_end[0]), float(g_inf[0])
        ok = bool(np.all(np.isfinite(x)) and np.isfinite(f))
        status = ("Gauss_Newton_Steps" if taken == self.iterations else
                  "Gauss_Newton_Stalled") if ok else "Gauss_Newton_Not_Finite"
        return WindowSolve(x, f, status, ok, taken, time.perf_counter() - t0, viol)


def make_window_solver(window: Window, name: str, max_iter: int,
                       spec: SolverSpec | None = None,
                       functions: dict[str, ca.Function] | None = None) -> WindowSolver:
    """The window's solver ``name`` (one of SOLVERS) with ``max_iter`` iterations an update;
    ``functions``: the window's functions from a compiled library (gn only)."""
    nlp = window.nlp
    if name == "gn":
        pair = None if functions is None else (functions["window_gn_step"],
                                               functions["window_merit"])
        return GaussNewtonSolver(window, max_iter, pair)
    if functions is not None:
        raise ValueError(f"compiled window functions serve the gn solver, not {name!r}")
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
