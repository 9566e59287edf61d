"""A Gauss-Newton SQP that factorises the KKT system along the pose chain, with the shape
and the global scalars as a border (``estimation.solver.method: structured``).

The NLP is min 1/2 |r(x)|^2 s.t. c(x) = 0 (the same cost and constraints IPOPT solves:
IPOPT's f is |r|^2). Every term's item reads at most two consecutive knots, the shape and
the free globals (:mod:`tactile_nlp.nlp.item_blocks` gives the rows and the dense item
Jacobians as numbers). One iteration:

1. one evaluation of every item's rows and Jacobian at x;
2. the Gauss-Newton KKT system [J^T J + D, Jc^T; Jc, 0] [dx; lambda] = -[J^T r; c], D a
   Levenberg-Marquardt damping (mu diag(J^T J), mu adapted), its unknowns ordered knot by
   knot (pose k, then the multipliers of the constraints whose first knot is k: a band of
   half-width 5 + rows) and the border last (2N shape values, the free globals, the
   multipliers of the shape-only constraints, e.g. the centroid gauge);
3. the band is factorised once (LAPACK gbsv) for the border columns and the right-hand
   side together; the border's Schur complement (about 20 x 20) is solved densely and the
   poses are recovered by back substitution: O(T) work and memory, no general sparse
   factorisation and no copy of a KKT matrix;
4. a backtracking line search on the l1 merit 1/2 |r|^2 + rho |c|_1.

It stops when the constraints hold to ``tol_c`` and the step's predicted decrease is
below ``tol`` relative to the cost (the point is then a KKT point of the NLP: the same
point IPOPT converges to, to the tolerances). Variables with lbx = ubx are held; a bounded
free global that ends at its bound is reported as a failure (this solver keeps the bound
by shortening the step, it does not estimate a bound multiplier): the caller falls back
to IPOPT.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass

import numpy as np
from scipy.linalg import LinAlgError, lu_factor, lu_solve
from scipy.linalg.lapack import dgbtrf, dgbtrs

from tactile_nlp.base import interrupts
from tactile_nlp.estimate.solver import SolveOutput
from tactile_nlp.nlp.item_blocks import ItemBlocks, TermBlocks

CONVERGED = "Solve_Succeeded"  # a converged solve (IPOPT's words)
ACCEPTABLE = "Solved_To_Acceptable_Level"  # stopped where the cost stalled (IPOPT's rule)
_DEBUG = bool(os.environ.get("TACTILE_NLP_STRUCTURED_DEBUG"))


class NotStructured(ValueError):
    """The NLP does not have the chain-plus-border structure this solver needs."""


@dataclass
class StructuredOptions:
    """Stopping rule and damping of :func:`solve_structured`."""

    max_iter: int = 100
    tol: float = 1e-10  # predicted decrease / (1 + cost) at the stop
    tol_c: float = 1e-8  # max |c| at the stop
    mu0: float = 1e-6  # initial Levenberg-Marquardt damping (relative to diag J^T J)
    # IPOPT's stall stop (config.ipopt.STALL_TERMINATION): the cost's relative change
    # below this for ``acceptable_iter`` iterations with the constraints met
    acceptable_obj_change_tol: float = 1e-3
    acceptable_iter: int = 3
    acceptable_constr_viol_tol: float = 1e-6


class _Indexing:
    """Where each x entry and each constraint row sits among the KKT unknowns."""

    def __init__(self, ib: ItemBlocks, first: list[TermBlocks], fixed: np.ndarray) -> None:
        lay = ib.layout
        self.T, self.n_x = lay.n_knots, lay.n_x
        self.p0, self.p1 = lay.pose_slice.start, lay.pose_slice.stop
        n_shape = 2 * lay.n_points
        self.n_glob = lay.n_x - self.p1
        self.fixed = fixed
        # constraint rows: chain (they read a pose: first knot) or border
        per_knot = np.zeros(self.T, dtype=int)
        self.chain_rows: dict[int, np.ndarray] = {}  # term index -> (n, m) first knots
        n_border_c = 0
        self.border_rows: dict[int, np.ndarray] = {}
        for i, b in enumerate(first):
            knots = self._knots(b)
            if b.role != "constraint":
                continue
            n, m = b.rows.shape
            if knots is None:
                self.border_rows[i] = n_border_c + np.arange(n * m).reshape(n, m)
                n_border_c += n * m
            else:
                k0 = knots.min(axis=1)
                self.chain_rows[i] = np.repeat(k0[:, None], m, axis=1)
                np.add.at(per_knot, k0, m)
        self.off = np.concatenate([[0], np.cumsum(3 + per_knot)[:-1]])  # pose k's position
        self.n_chain = int(3 * self.T + per_knot.sum())
        self.half_band = int(5 + per_knot.max()) if self.T > 1 else 2
        # constraint rows' positions: after their first knot's pose, in term/item order
        fill = np.zeros(self.T, dtype=int)
        self.chain_pos: dict[int, np.ndarray] = {}
        for i, k0 in self.chain_rows.items():
            pos = np.empty(k0.shape, dtype=int)
            for r in range(k0.shape[1]):  # items of one term have distinct first knots
                col = k0[:, r]
                pos[:, r] = self.off[col] + 3 + fill[col]
                fill[col] += 1
            self.chain_pos[i] = pos
        # the border: shape, globals, border multipliers
        self.n_border_x = n_shape + self.n_glob
        self.n_border = self.n_border_x + n_border_c
        # x index -> (chain position or -1, border position or -1)
        self.x_chain = np.full(self.n_x, -1)
        pose = np.arange(self.p0, self.p1)
        k, comp = (pose - self.p0) // 3, (pose - self.p0) % 3
        self.x_chain[pose] = self.off[k] + comp
        self.x_border = np.full(self.n_x, -1)
        self.x_border[:n_shape] = np.arange(n_shape)
        self.x_border[self.p1:] = n_shape + np.arange(self.n_glob)

    def _knots(self, b: TermBlocks) -> np.ndarray | None:
        pose_cols = (b.cols >= self.p0) & (b.cols < self.p1)
        if not pose_cols.any():
            return None
        knots = (b.cols[pose_cols].reshape(b.cols.shape[0], -1) - self.p0) // 3
        if np.any(knots.max(axis=1) - knots.min(axis=1) > 1):
            raise NotStructured(f"term {b.name} reads knots further apart than one interval")
        return knots


class _System:
    """The KKT system of one iterate: the chain band, its border columns, the border."""

    def __init__(self, ix: _Indexing) -> None:
        self.ix = ix
        w = 2 * ix.half_band + 1
        self.band = np.zeros((w, ix.n_chain))  # A[i, j] at band[h + i - j, j]
        self.cb = np.zeros((ix.n_chain, ix.n_border))
        self.bb = np.zeros((ix.n_border, ix.n_border))
        self.rc = np.zeros(ix.n_chain)
        self.rb = np.zeros(ix.n_border)

    def add_chain(self, rows: np.ndarray, cols: np.ndarray, vals: np.ndarray) -> None:
        """A[rows, cols] += vals (arrays of one shape; no (row, col) pair twice)."""
        h = self.ix.half_band
        np.add.at(self.band, (h + rows.ravel() - cols.ravel(), cols.ravel()), vals.ravel())


def _cost_and_constraints(blocks: list[TermBlocks]) -> tuple[float, np.ndarray]:
    r2 = sum(float(np.sum(b.rows ** 2)) for b in blocks if b.role == "cost")
    c = [b.rows.ravel() for b in blocks if b.role == "constraint"]
    return 0.5 * r2, (np.concatenate(c) if c else np.zeros(0))


def _assemble(ix: _Indexing, blocks: list[TermBlocks], mu: float) -> tuple[_System, np.ndarray]:
    """The damped KKT system at an iterate; also the cost gradient J^T r (n_x)."""
    sysm = _System(ix)
    grad = np.zeros(ix.n_x)
    diag = np.zeros(ix.n_x)
    for i, b in enumerate(blocks):
        jac = np.where(ix.fixed[b.cols][:, None, :], 0.0, b.jac)
        chain = ix.x_chain[b.cols]  # (n, c)
        border = ix.x_border[b.cols]
        is_c, is_b = chain >= 0, border >= 0
        if b.role == "cost":
            H = np.einsum("nmc,nmd->ncd", jac, jac)
            g = np.einsum("nmc,nm->nc", jac, b.rows)
            np.add.at(grad, b.cols, g)
            np.add.at(diag, b.cols, np.einsum("ncc->nc", H))
            cc = is_c[:, :, None] & is_c[:, None, :]
            if cc.any():
                ri = np.broadcast_to(chain[:, :, None], H.shape)[cc]
                ci = np.broadcast_to(chain[:, None, :], H.shape)[cc]
                sysm.add_chain(ri, ci, H[cc])
            cbm = is_c[:, :, None] & is_b[:, None, :]
            if cbm.any():
                ri = np.broadcast_to(chain[:, :, None], H.shape)[cbm]
                ci = np.broadcast_to(border[:, None, :], H.shape)[cbm]
                np.add.at(sysm.cb, (ri, ci), H[cbm])
            bbm = is_b[:, :, None] & is_b[:, None, :]
            if bbm.any():
                ri = np.broadcast_to(border[:, :, None], H.shape)[bbm]
                ci = np.broadcast_to(border[:, None, :], H.shape)[bbm]
                np.add.at(sysm.bb, (ri, ci), H[bbm])
        else:
            if i in ix.chain_pos:
                pos = ix.chain_pos[i]  # (n, m)
                sysm.rc[pos.ravel()] = -b.rows.ravel()
                n, m, c = jac.shape
                rows = np.broadcast_to(pos[:, :, None], jac.shape)
                m_c = np.broadcast_to(is_c[:, None, :], jac.shape)
                cols = np.broadcast_to(chain[:, None, :], jac.shape)
                sysm.add_chain(rows[m_c], cols[m_c], jac[m_c])
                sysm.add_chain(cols[m_c], rows[m_c], jac[m_c])
                m_b = np.broadcast_to(is_b[:, None, :], jac.shape)
                bcols = np.broadcast_to(border[:, None, :], jac.shape)
                np.add.at(sysm.cb, (rows[m_b], bcols[m_b]), jac[m_b])
            else:
                pos = ix.n_border_x + ix.border_rows[i]
                sysm.rb[pos.ravel()] = -b.rows.ravel()
                if is_c.any():
                    raise NotStructured(f"constraint {b.name}: border row reads a pose")
                rows = np.broadcast_to(pos[:, :, None], jac.shape)
                bcols = np.broadcast_to(border[:, None, :], jac.shape)
                np.add.at(sysm.bb, (rows.ravel(), bcols.ravel()), jac.ravel())
                np.add.at(sysm.bb, (bcols.ravel(), rows.ravel()), jac.ravel())
    # damping (held variables: identity, zero step)
    scale = max(float(diag.max()), 1.0)
    d = mu * np.maximum(diag, 1e-8 * scale) + 1e-12 * scale
    d[ix.fixed] = 1.0
    xc = ix.x_chain >= 0
    h = ix.half_band
    sysm.band[h, ix.x_chain[xc]] += d[xc]
    xb = ix.x_border >= 0
    sysm.bb[ix.x_border[xb], ix.x_border[xb]] += d[xb]
    g = np.where(ix.fixed, 0.0, grad)
    sysm.rc[ix.x_chain[xc]] = -g[xc]
    sysm.rb[ix.x_border[xb]] = -g[xb]
    return sysm, grad


class _Factored:
    """The assembled system factorised: the band (LAPACK gbtrf), its solves with the
    border columns, the border's Schur complement (dense LU); solves any right-hand side."""

    def __init__(self, sysm: _System) -> None:
        ix = sysm.ix
        h = self.h = ix.half_band
        ab = np.zeros((3 * h + 1, ix.n_chain))
        ab[h:] = sysm.band
        self.lu, self.piv, info = dgbtrf(ab, h, h, overwrite_ab=1)
        if info != 0:
            raise LinAlgError(f"the chain's band is singular (gbtrf info {info})")
        self.cb = sysm.cb
        self.xc = self._band_solve(sysm.cb)
        self.s_lu = lu_factor(sysm.bb - sysm.cb.T @ self.xc, check_finite=False)

    def _band_solve(self, b: np.ndarray) -> np.ndarray:
        x, info = dgbtrs(self.lu, self.h, self.h, b, self.piv)
        if info != 0:
            raise LinAlgError(f"gbtrs info {info}")
        return x

    def solve(self, rc: np.ndarray, rb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(chain unknowns, border unknowns) for the right-hand side (rc, rb)."""
        xr = self._band_solve(rc)
        z = lu_solve(self.s_lu, rb - self.cb.T @ xr, check_finite=False)
        return xr - self.xc @ z, z


def _unpack(ix: _Indexing, y: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """dx (n_x) and all constraint multipliers."""
    dx = np.zeros(ix.n_x)
    xc, xb = ix.x_chain >= 0, ix.x_border >= 0
    dx[xc] = y[ix.x_chain[xc]]
    dx[xb] = z[ix.x_border[xb]]
    lam = [y[p.ravel()] for p in ix.chain_pos.values()] + [z[ix.n_border_x:]]
    return dx, np.concatenate(lam)


def _max_step(x: np.ndarray, dx: np.ndarray, lbx: np.ndarray, ubx: np.ndarray,
              free: np.ndarray) -> float:
    """The largest alpha <= 1 keeping the bounded free variables inside (99.5 % of the way
    to a bound)."""
    alpha = 1.0
    for bound, sign in ((ubx, 1.0), (lbx, -1.0)):
        m = free & np.isfinite(bound) & (sign * dx > 0)
        if m.any():
            alpha = min(alpha, float(np.min(0.995 * (bound[m] - x[m]) / dx[m])))
    return max(alpha, 0.0)


def _constraint_rhs(ix: _Indexing, blocks: list[TermBlocks]) -> tuple[np.ndarray, np.ndarray]:
    """The right-hand side (0; -c) of a correction step for the constraint values c."""
    rc, rb = np.zeros(ix.n_chain), np.zeros(ix.n_border)
    for i, b in enumerate(blocks):
        if b.role != "constraint":
            continue
        if i in ix.chain_pos:
            rc[ix.chain_pos[i].ravel()] = -b.rows.ravel()
        else:
            rb[ix.n_border_x + ix.border_rows[i].ravel()] = -b.rows.ravel()
    return rc, rb


def solve_structured(ib: ItemBlocks, x0: np.ndarray, p: np.ndarray, lbx: np.ndarray,
                     ubx: np.ndarray, options: StructuredOptions | None = None) -> SolveOutput:
    """Solve the NLP of ``ib`` from x0 (see the module docstring); never raises on
    non-convergence (``success``), raises :class:`NotStructured` if the NLP does not fit."""
    opt = options or StructuredOptions()
    t0 = time.perf_counter()
    lbx, ubx = np.asarray(lbx, float), np.asarray(ubx, float)
    fixed = lbx == ubx
    x = np.clip(np.where(fixed, lbx, np.asarray(x0, float)), lbx, ubx)
    bounded = ~fixed & (np.isfinite(lbx) | np.isfinite(ubx))
    clock = {"eval": 0.0, "kkt": 0.0}
    evals = [0, 0]

    def evaluate(xv: np.ndarray, jac: bool) -> list[TermBlocks]:
        te = time.perf_counter()
        out = ib.evaluate(xv, p, jacobians=jac)
        clock["eval"] += time.perf_counter() - te
        evals[0 if jac else 1] += 1
        return out

    blocks = evaluate(x, True)
    ix = _Indexing(ib, blocks, fixed)
    F, c = _cost_and_constraints(blocks)
    mu, rho = opt.mu0, 0.0
    status, it, calm = "Maximum_Iterations_Exceeded", 0, 0
    with interrupts.handling():
        while it < opt.max_iter:
            interrupts.check()
            tk = time.perf_counter()
            try:
                sysm, grad = _assemble(ix, blocks, mu)
                fac = _Factored(sysm)
                rc, rb = sysm.rc.copy(), sysm.rb.copy()
                dx, lam = _unpack(ix, *fac.solve(rc, rb))
            except (LinAlgError, ValueError) as e:
                status = f"KKT factorisation failed: {e}"
                break
            clock["kkt"] += time.perf_counter() - tk
            if not np.all(np.isfinite(dx)):
                status = "KKT factorisation failed: a non-finite step"
                break
            c_max = float(np.abs(c).max()) if c.size else 0.0
            gd = float(grad @ dx)
            if c_max <= opt.tol_c and -gd <= opt.tol * (1.0 + F):
                status = CONVERGED
                break
            if c.size:
                rho = max(rho, 1.1 * float(np.abs(lam).max()) + 1e-6)
            theta = float(np.abs(c).sum())
            merit = F + rho * theta
            pred = max(-gd + rho * theta, 0.0)
            alpha = _max_step(x, dx, lbx, ubx, bounded)
            accepted, xt = False, x
            if alpha == 1.0 and c.size:  # the full step with a second-order correction
                xt = x + dx
                tk = time.perf_counter()
                ct = evaluate(xt, False)
                soc, _ = _unpack(ix, *fac.solve(*_constraint_rhs(ix, ct)))
                clock["kkt"] += time.perf_counter() - tk
                if np.all(np.isfinite(soc)) and _max_step(xt, soc, lbx, ubx, bounded) == 1.0:
                    xt = xt + soc
                    Ft, ctv = _cost_and_constraints(evaluate(xt, False))
                    mt = Ft + rho * float(np.abs(ctv).sum())
                    accepted = bool(np.isfinite(mt) and mt <= merit - 1e-4 * pred)
            while not accepted and alpha > 1e-10:
                xt = x + alpha * dx
                Ft, ctv = _cost_and_constraints(evaluate(xt, False))
                mt = Ft + rho * float(np.abs(ctv).sum())
                if np.isfinite(mt) and mt <= merit - 1e-4 * alpha * pred:
                    accepted = True
                    break
                alpha *= 0.5
            it += 1
            if _DEBUG:
                print(f"it {it} F {F:.10g} c {c_max:.2e} -gd {-gd:.3e} alpha {alpha:.3g} "
                      f"mu {mu:.1e} rho {rho:.3g} ok {accepted}")
            if not accepted:
                if mu >= 1e8:
                    status = "line search failed (no decrease of the merit)"
                    break
                mu *= 100.0
                continue
            F_old = F
            x = xt
            blocks = evaluate(x, True)
            F, c = _cost_and_constraints(blocks)
            mu = max(mu / 10.0, 1e-12) if alpha == 1.0 else min(mu * 10.0, 1e8)
            c_max = float(np.abs(c).max()) if c.size else 0.0
            change = abs(F - F_old) / max(1.0, abs(F))
            calm = calm + 1 if (change <= opt.acceptable_obj_change_tol
                                and c_max <= opt.acceptable_constr_viol_tol) else 0
            if calm >= opt.acceptable_iter:
                status = ACCEPTABLE
                break
    success = status in (CONVERGED, ACCEPTABLE)
    at_bound = bounded & ((np.abs(x - lbx) <= 1e-6 * (1 + np.abs(lbx)))
                          | (np.abs(x - ubx) <= 1e-6 * (1 + np.abs(ubx))))
    if success and at_bound.any():
        success, status = False, "a bounded variable ends at its bound"
    t1 = time.perf_counter()
    viol = float(np.abs(c).max()) if c.size else 0.0
    return SolveOutput(
        x=x, f=2.0 * F, status=status, success=success, iterations=it,
        solver_build_s=0.0, solve_s=t1 - t0, constraint_violation=viol,
        stats={"solver": "structured", "iter_count": it, "jacobian_evaluations": evals[0],
               "value_evaluations": evals[1], "t_eval_s": clock["eval"],
               "t_kkt_s": clock["kkt"], "return_status": status,
               "half_band": ix.half_band, "border": ix.n_border})
