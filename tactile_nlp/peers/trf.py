"""The trust-region-reflective peer: scipy ``least_squares(method='trf')`` on the
soft-penalty cost, the solver class of the paper (MATLAB ``lsqnonlin``).

Same residual vector r(x, p) as the IPOPT soft solve (cost = sum r^2), same start and fixed
variables, with CasADi's exact structured Jacobian. trf takes no equality constraints: the
two centroid constraints are appended as residuals weighted by sqrt(centroid_weight);
variables with lbx == ubx (the gauge) are removed. Where the IPOPT pipeline would solve a
coarse stage first (``estimation.continuation``: more than 400 knots), the peer does the
same with trf: a trf solve at the coarse size from the paper's guess, interpolated to the
requested knots as the start of the final trf solve.

The residual and Jacobian are CasADi Functions called through their buffer interface
(inputs and outputs are NumPy arrays the functions read and write in place), and the
Jacobian of the free variables is a CSC matrix whose structure is fixed once: each call only
fills in its data. Units: mm and rad.
"""

from __future__ import annotations

import time
from dataclasses import replace
from typing import Any

import numpy as np

from tactile_nlp.peers import PeerResult, PeerStage


class BufferedResiduals:
    """r(x) and its Jacobian over the free variables, as scipy's ``fun`` and ``jac``.

    The fixed variables keep their values in ``x0``. Counts the calls and the wall time spent
    in them (``callback_s``).
    """

    def __init__(self, nlp: Any, x0: np.ndarray, p: np.ndarray, free: np.ndarray,
                 centroid_weight: float) -> None:
        import casadi as ca
        import scipy.sparse as sp

        self._csc = sp.csc_matrix
        x, pp = nlp.x, nlp.p
        self.free = free
        # soft: g = the centroid gauge and c = c(shape) (the lifted c's constraint)
        r_all = ca.vertcat(nlp.residuals, np.sqrt(centroid_weight) * nlp.g)
        r_fun = ca.Function("r", [x, pp], [r_all])
        # the same structured Jacobian IPOPT gets (residual rows, then the rows of jac_g)
        j_r = nlp.residual_jacobian
        if j_r is None:
            j_r = ca.jacobian(nlp.residuals, x)
        j_c = nlp.jac_g(x, pp)[1] if nlp.jac_g is not None else ca.jacobian(nlp.g, x)
        j_all = ca.vertcat(j_r, np.sqrt(centroid_weight) * j_c)
        j_sp = j_all.sparsity()
        j_fun = ca.Function("J", [x, pp], [j_all.nz[:]])  # the nonzeros, column-major, dense
        self.n_r = r_all.shape[0]
        # the Jacobian of the free variables as a CSC matrix: structure fixed once, each call
        # only fills in the data (no per-call triplet sorting or Python lists)
        colind = np.asarray(j_sp.colind())
        row = np.asarray(j_sp.row())
        self.keep = np.concatenate([np.arange(colind[c], colind[c + 1]) for c in free])
        self.indptr = np.concatenate([[0], np.cumsum(np.diff(colind)[free])])
        self.rows_free = row[self.keep]
        # CasADi's buffer interface: the functions read x and p and write their outputs in
        # place, without a DM conversion per call (that alone was a third of the peer's time)
        self.xfull = np.ascontiguousarray(x0, dtype=float).copy()
        self.p = np.ascontiguousarray(p, dtype=float)
        self.r_out = np.zeros(self.n_r)
        self.j_out = np.zeros(j_sp.nnz())
        r_buf, self._r_eval = r_fun.buffer()
        j_buf, self._j_eval = j_fun.buffer()
        self._buffers = (r_buf, j_buf)  # kept alive with the arrays they point to
        for buf, out in ((r_buf, self.r_out), (j_buf, self.j_out)):
            buf.set_arg(0, memoryview(self.xfull))
            buf.set_arg(1, memoryview(self.p))
            buf.set_res(0, memoryview(out))
        self.callback_s = 0.0

    def full(self, z: np.ndarray) -> np.ndarray:
        """The whole variable vector with the free variables set to ``z``."""
        self.xfull[self.free] = z
        return self.xfull

    def fun(self, z: np.ndarray) -> np.ndarray:
        t0 = time.perf_counter()
        self.full(z)
        self._r_eval()
        out = self.r_out.copy()
        self.callback_s += time.perf_counter() - t0
        return out

    def jac(self, z: np.ndarray) -> Any:
        t0 = time.perf_counter()
        self.full(z)
        self._j_eval()
        out = self._csc((self.j_out[self.keep], self.rows_free, self.indptr),
                            shape=(self.n_r, len(self.free)))
        self.callback_s += time.perf_counter() - t0
        return out


class TrustRegionReflective:
    """The peer: ``least_squares(method='trf', x_scale='jac')``, tolerances 1e-8."""

    name = "trf"

    def __init__(self, centroid_weight: float = 1e6, max_nfev: int = 1000) -> None:
        self.centroid_weight = centroid_weight
        self.max_nfev = max_nfev

    def solve(self, problem: Any, log: Any, truth: Any, start: Any = None) -> PeerResult:
        """Solve the problem's soft cost (a coarse stage first where the pipeline has one;
        none from a given ``start``, as in the pipeline)."""
        from tactile_nlp.pipeline import coarse_stage_of, with_estimation

        coarse = None if start is not None else coarse_stage_of(problem, len(log))
        t0 = time.perf_counter()
        stages = []
        warm = start
        if coarse is not None:
            small = with_estimation(problem, subsample=coarse.subsample,
                                    control_points=coarse.n_points)
            first, est = self.solve_stage(small, log, truth, None)
            stages.append(first)
            warm = replace(est, shape=first.shape, poses=first.poses)
        last, _ = self.solve_stage(problem, log, truth, warm)
        stages.append(last)
        return PeerResult(stages, time.perf_counter() - t0)

    def solve_stage(self, problem: Any, log: Any, truth: Any, warm: Any) -> tuple[PeerStage, Any]:
        """One trf solve of the problem's soft cost (from ``warm`` if given, else the guess);
        returns the stage and the pipeline's estimate it started from."""
        from scipy.optimize import least_squares

        from tactile_nlp.metrics import G_metric
        from tactile_nlp.pipeline import estimate, with_estimation

        # the NLP and the start only: one IPOPT iteration (unused), no stages of its own
        e = problem.estimation
        setup = with_estimation(problem, motion="soft", recover=False,
                                continuation=replace(e.continuation, enabled=False),
                                solver=replace(e.solver, max_iter=1))
        est = estimate(setup, log, truth, warm=warm)
        nlp, x0, p = est.nlp, est.x0, est.p
        t1 = time.perf_counter()
        free = np.flatnonzero(est.lbx != est.ubx)
        r = BufferedResiduals(nlp, x0, p, free, self.centroid_weight)
        t_build = time.perf_counter() - t1
        t2 = time.perf_counter()
        res = least_squares(r.fun, x0[free], jac=r.jac, method="trf", x_scale="jac",
                            max_nfev=self.max_nfev, ftol=1e-8, xtol=1e-8, gtol=1e-8)
        solve_s = time.perf_counter() - t2
        callback_s = r.callback_s
        shape, poses, _ = nlp.layout.unpack_x(r.full(res.x))
        G = None if truth is None else G_metric(shape, poses, truth.vertices,
                                                truth.poses[est.knots])
        stage = PeerStage(
            n_knots=int(len(est.knots)), n_points=int(len(shape)), symbolic_s=est.build_s,
            build_s=est.build_s + t_build, solve_s=solve_s, evaluations=int(res.nfev),
            jacobian_evaluations=int(res.njev or 0), callback_s=callback_s, G_mm=G,
            G_initial_mm=est.metrics_initial.get("G_mm"),
            cost=float(np.sum(r.fun(res.x)[: nlp.residuals.shape[0]] ** 2)),
            constraint_violation=float(np.max(np.abs(nlp_g(nlp, r.full(res.x), p)))),
            status=f"trf status {res.status}: {res.message}", success=bool(res.status > 0),
            shape=shape, poses=poses,
        )
        return stage, est


def nlp_g(nlp: Any, x: np.ndarray, p: np.ndarray) -> np.ndarray:
    """The NLP's constraint vector at x (for the peer's violation)."""
    import casadi as ca

    return np.asarray(ca.Function("g", [nlp.x, nlp.p], [nlp.g])(x, p)).ravel()
