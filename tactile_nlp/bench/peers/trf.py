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

from typing import Any

import numpy as np

from tactile_nlp.base import clock
from tactile_nlp.bench.peers.base import (
    GTrace,
    PeerStage,
    StagedPeer,
    finish_stage,
    nlp_g,
    stage_setup,
)

__all__ = ["BufferedResiduals", "TrustRegionReflective", "nlp_g"]


class BufferedResiduals:
    """r(x) and its Jacobian over the free variables, as scipy's ``fun`` and ``jac``.

    The fixed variables keep their values in ``x0``. Counts the calls and the wall time spent
    in them (``callback_s``; of that, inside the CasADi evaluations: ``model_s``).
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
        self.model_s = 0.0  # of callback_s: inside the CasADi evaluations

    def full(self, z: np.ndarray) -> np.ndarray:
        """The whole variable vector with the free variables set to ``z``."""
        self.xfull[self.free] = z
        return self.xfull

    def fun(self, z: np.ndarray) -> np.ndarray:
        t0 = clock.now()
        self.full(z)
        t1 = clock.now()
        self._r_eval()
        self.model_s += clock.now() - t1
        out = self.r_out.copy()
        self.callback_s += clock.now() - t0
        return out

    def jac(self, z: np.ndarray) -> Any:
        t0 = clock.now()
        self.full(z)
        t1 = clock.now()
        self._j_eval()
        self.model_s += clock.now() - t1
        out = self._csc((self.j_out[self.keep], self.rows_free, self.indptr),
                            shape=(self.n_r, len(self.free)))
        self.callback_s += clock.now() - t0
        return out


class TrustRegionReflective(StagedPeer):
    """The peer: ``least_squares(method='trf', x_scale='jac')``, tolerances 1e-8."""

    name = "trf"

    def __init__(self, centroid_weight: float = 1e6, max_nfev: int = 1000) -> None:
        self.centroid_weight = centroid_weight
        self.max_nfev = max_nfev

    def solve_stage(self, problem: Any, log: Any, truth: Any, warm: Any) -> tuple[PeerStage, Any]:
        """One trf solve of the problem's soft cost (from ``warm`` if given, else the guess);
        returns the stage and the pipeline's estimate it started from."""
        from scipy.optimize import least_squares

        s = stage_setup(problem, log, truth, warm)
        t1 = clock.now()
        r = BufferedResiduals(s.nlp, s.x0, s.p, s.free, self.centroid_weight)
        t_build = clock.now() - t1
        trace = GTrace(s.G_of_x)

        def each_iteration(intermediate_result: Any) -> None:
            trace.record(r.full(intermediate_result.x).copy())

        trace.start()
        res = least_squares(r.fun, s.x0[s.free], jac=r.jac, method="trf", x_scale="jac",
                            max_nfev=self.max_nfev, ftol=1e-8, xtol=1e-8, gtol=1e-8,
                            callback=each_iteration)
        solve_s = trace.elapsed()
        stage = finish_stage(
            s, r.full(res.x).copy(), t_build, solve_s, evaluations=int(res.nfev),
            jacobian_evaluations=int(res.njev or 0), iterations=int(res.njev or 0),
            callback_s=r.callback_s, model_s=r.model_s,
            status=f"trf status {res.status}: {res.message}", success=bool(res.status > 0),
            trace=trace.points)
        return stage, s.est
