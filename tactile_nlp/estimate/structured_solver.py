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
3. the band is factorised once (LAPACK gbtrf) and solved with all border columns in one
   pass (:mod:`tactile_nlp.estimate.band_solve`); the border's Schur complement (about
   20 x 20) is solved densely and the poses are recovered by one more band solve: O(T)
   work and memory, no general sparse factorisation and no copy of a KKT matrix;
4. a backtracking line search with IPOPT's filter (Waechter and Biegler 2006): a trial
   point is taken where it lowers the cost (Armijo) while the constraints are nearly met,
   else where it lowers the constraint violation |c|_1 or the cost against the current
   point, and never where an earlier point's (violation, cost) pair dominates it.
   (The l1 merit 1/2 |r|^2 + rho |c|_1, the earlier rule, is ``globalisation="merit"``:
   on the engine square it refused the Gauss-Newton steps that lower the cost by 0.3 %
   for a violation of 1e-4, whose weight rho ~ 4e3 made them a rise of the merit, and
   stopped there.)

It stops when the constraints hold to ``tol_c`` and the step's predicted decrease is
below ``tol`` relative to the cost (the point is then a KKT point of the NLP: the same
point IPOPT converges to, to the tolerances). Variables with lbx = ubx are held; a bounded
free global that ends at its bound is reported as a failure (this solver keeps the bound
by shortening the step, it does not estimate a bound multiplier): the caller falls back
to IPOPT.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.linalg import LinAlgError, lu_factor, lu_solve
from scipy.linalg.lapack import dgbtrf

from tactile_nlp.base import clock, interrupts
from tactile_nlp.config.ipopt import ipopt_settings
from tactile_nlp.estimate import kkt_assembly
from tactile_nlp.estimate.band_solve import lu_solve_rows
from tactile_nlp.estimate.solver import SolveOutput
from tactile_nlp.nlp.compiled import compile_wanted
from tactile_nlp.nlp.formulation import TactileNLP
from tactile_nlp.nlp.item_blocks import ItemBlocks, TermBlocks

CONVERGED = "Solve_Succeeded"  # a converged solve (IPOPT's words)
ACCEPTABLE = "Solved_To_Acceptable_Level"  # stopped where the cost stalled (IPOPT's rule)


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
    globalisation: str = "filter"  # "filter" (IPOPT's) or "merit" (the l1 merit)
    # the damping's fall after a full step (it rises 10x after a shortened one): slower than
    # its rise, so that a 2-cycle of full and halved steps across a kink of the constraints
    # raises it until the steps stop crossing (with 10, the earlier value, on the engine
    # square a 2-cycle held the damping at 1e-9/1e-8 for 95 iterations)
    mu_down: float = 3.0
    # the second-order correction of a full step: "always" (before the step is tried:
    # one values pass more an iteration), "rejected" (IPOPT's: only where the full step is
    # refused), "auto" (always while the constraints are far from met, |c|_1 above
    # 1e-4 max(1, |c_0|_1), the filter's theta_min; else where refused). On the square at
    # T = 10,000: "rejected" took 13 coarse iterations where "always" took 10; "auto" the
    # 10 and saved the fine stage's values passes, but its uncorrected full steps realised
    # less of their decrease (T = 100,000: cost 1143.7 against 1121.1): "always"
    soc: str = "always"
    # the bounded free globals: "cut" (the default) cuts the whole step at 99.5 % of the way
    # to a bound, and a variable that ends on one is a failure (IPOPT solves the stage);
    # "active" holds one on its bound as an active set (:class:`_Bounds`) and projects the
    # steps. "active" removes the alpha = 0 failure of a start on a bound, but on the
    # engine rough ellipse that failure had handed the main stage to IPOPT (cost 20.52):
    # solved here it stalls on shortened steps at 27.19 (the stall rule with c and mu_c
    # free is 1e-2), so it is not the default
    bounds: str = "cut"
    # the filter between points that meet the constraints to tol_c (|c|_1): judged by the
    # cost alone (see _Filter.theta_feasible); off (False) by default
    feasible_by_cost: bool = False
    # the stall count: a step counts as stalled only where the model's predicted decrease
    # -g'dx is below the rule's tolerance of the cost as well (True; a stop that a kink's
    # short realised steps cannot trigger), or, by default, unless it promised 10x that
    # (see _PROMISE). True: the simulated ellipse 51 iterations to the same local minimum
    # (35), the square at T = 10,000 11 fine iterations (3): off (docs/speed.md)
    stall_by_model: bool = False
    trace: list | None = None  # if a list: one dict per iteration appended (diagnostics)
    # called with (x, this solve's seconds so far) at the start point and after every
    # accepted step (the bench's G trace: its time to a G, as IPOPT's iteration callback)
    on_iterate: Callable[[np.ndarray, float], None] | None = None


_PROMISE = 10.0  # see the stall count in solve_structured

# IPOPT's filter constants (its options theta_max_fact, theta_min_fact, s_phi, s_theta,
# delta, gamma_theta, gamma_phi, eta_phi)
_THETA_MAX, _THETA_MIN = 1e4, 1e-4
_S_PHI, _S_THETA, _DELTA = 2.3, 1.1, 1.0
_GAMMA_THETA, _GAMMA_PHI, _ETA = 1e-5, 1e-8, 1e-4


class _Filter:
    """The filter line search's acceptance test at one iterate (cost F, violation theta,
    directional derivative gd of the cost along the step)."""

    def __init__(self, theta0: float, theta_feasible: float = 0.0) -> None:
        self.theta_max = _THETA_MAX * max(1.0, theta0)
        self.theta_min = _THETA_MIN * max(1.0, theta0)
        # a violation at or below this (the constraints met to their tolerance) is no
        # measure to trade against the cost: between two such points the cost decides
        # (on the engine ellipse a damped step that lowered |c|_1 from 2.5e-12 to 4e-13
        # raised the cost 3 % across a jump of the contact term, and back: 450 iterations)
        self.theta_feasible = theta_feasible
        self.entries: list[tuple[float, float]] = []

    def at(self, F: float, theta: float, gd: float) -> None:
        self.F, self.theta, self.gd = F, theta, gd

    def f_type(self, alpha: float) -> bool:
        """The switching condition: the step is a descent of the cost large against the
        violation, and the violation is small: judged by the cost alone."""
        return (self.gd < 0 and alpha * (-self.gd) ** _S_PHI > _DELTA * self.theta ** _S_THETA
                and self.theta <= self.theta_min)

    def accepts(self, Ft: float, theta_t: float, alpha: float) -> bool:
        if not (np.isfinite(Ft) and np.isfinite(theta_t)) or theta_t > self.theta_max:
            return False
        if any(theta_t >= tj and Ft >= Fj for tj, Fj in self.entries):
            return False
        if self.f_type(alpha) or (self.theta_feasible > 0.0
                                  and max(self.theta, theta_t) <= self.theta_feasible):
            return Ft <= self.F + _ETA * alpha * self.gd
        return (theta_t <= (1.0 - _GAMMA_THETA) * self.theta
                or Ft <= self.F - _GAMMA_PHI * self.theta)

    def record(self, alpha: float) -> None:
        """After an accepted step: a step taken for the violation (not by the cost alone)
        adds the current point, with its margins, to the filter."""
        if not self.f_type(alpha):
            self.entries.append(((1.0 - _GAMMA_THETA) * self.theta,
                                 self.F - _GAMMA_PHI * self.theta))


@dataclass
class _BlockMap:
    border_local: np.ndarray  # local columns that are border variables
    border_pos: np.ndarray  # their border positions
    triples: list[tuple[np.ndarray, np.ndarray]]  # (3 local columns, (n,) chain positions)
    # per triple: (first position, stride) when the positions are evenly spaced, else None
    strides: list[tuple[int, int] | None]
    bl: slice | np.ndarray = None  # type: ignore[assignment]  # border_local, a slice if a run
    bp: slice | np.ndarray = None  # type: ignore[assignment]  # border_pos, likewise
    tri: list[slice | np.ndarray] | None = None  # the triples' local columns, likewise
    rows_stride: tuple[int, int] | None = None  # a chain constraint's rows (_row_stride)
    held: tuple[np.ndarray, np.ndarray] | None = None  # (items, local columns) held fixed


def _as_slice(idx: np.ndarray) -> slice | np.ndarray:
    """A run of consecutive indices as a slice (views, not copies, when indexing); else the
    indices."""
    idx = np.asarray(idx)
    if len(idx) and np.all(np.diff(idx) == 1):
        return slice(int(idx[0]), int(idx[-1]) + 1)
    return idx


def _pair(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(n, c, d) = a^T b per item for (n, m, c) and (n, m, d): batched products (on
    contiguous operands: numpy's batched matmul of a transposed view is 30x slower)."""
    return np.matmul(np.ascontiguousarray(a.transpose(0, 2, 1)), np.ascontiguousarray(b))


def _row_stride(pos: np.ndarray) -> tuple[int, int] | None:
    """(first, stride) when a constraint term's (n, m) row positions are item-evenly spaced
    and consecutive within an item; else None."""
    first = _stride(pos[:, 0])
    if first is None or first[1] < pos.shape[1]:
        return None
    if not np.array_equal(pos, pos[:, :1] + np.arange(pos.shape[1])[None, :]):
        return None
    return first


def _stride(pos: np.ndarray) -> tuple[int, int] | None:
    if len(pos) == 1:
        return int(pos[0]), 3
    d = np.diff(pos)
    return (int(pos[0]), int(d[0])) if d[0] >= 3 and np.all(d == d[0]) else None


_AR3 = np.arange(3)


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
        self.pad = int(3 + per_knot.max())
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
        self.maps = [self._block_map(b) for b in first]
        for i, pos in self.chain_pos.items():
            self.maps[i].rows_stride = _row_stride(pos)
        primal = np.arange(self.n_x)
        self.primal_chain = self.x_chain[primal[self.x_chain >= 0]]
        self.primal_border = self.x_border[primal[self.x_border >= 0]]
        self.fixed_chain = self.x_chain[np.flatnonzero(fixed & (self.x_chain >= 0))]
        self.fixed_border = self.x_border[np.flatnonzero(fixed & (self.x_border >= 0))]
        self.placement: kkt_assembly.Placement | None = None  # the compiled assembly's maps

    def _block_map(self, b: TermBlocks) -> _BlockMap:
        """A term's local columns: the border ones (the same x for every item) and the pose
        triples (their chain positions per item)."""
        first = b.cols[0]
        border_local = np.flatnonzero(self.x_border[first] >= 0)
        if not np.all(b.cols[:, border_local] == first[border_local]):
            raise NotStructured(f"term {b.name}: a border column differs between items")
        pose_local = np.flatnonzero(self.x_chain[first] >= 0)
        triples = []
        for j in range(0, len(pose_local), 3):
            c3 = pose_local[j:j + 3]
            if len(c3) != 3 or np.any(np.diff(c3) != 1):
                raise NotStructured(f"term {b.name}: a pose input is not three columns")
            pos = self.x_chain[b.cols[:, c3[0]]]  # (n,) the pose's first chain position
            if len(np.unique(pos)) != len(pos):
                raise NotStructured(f"term {b.name}: two items read the same pose input")
            triples.append((c3, pos))
        mask = self.fixed[b.cols]
        border_pos = self.x_border[first[border_local]]
        return _BlockMap(border_local, border_pos, triples,
                         [_stride(pos) for _, pos in triples], _as_slice(border_local),
                         _as_slice(border_pos), [_as_slice(c3) for c3, _ in triples],
                         held=np.nonzero(mask) if mask.any() else None)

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
        h = ix.half_band
        n = ix.n_chain + ix.pad  # padded: strided views of the last item stay in bounds
        # LAPACK's band storage, column-major, factorised in place (gbtrf's fill-in rows
        # on top); the band A[i, j] at band[h + i - j, j]
        self.ab = np.zeros((3 * h + 1, n), order="F")
        self.band = self.ab[h:]
        self.cb = np.zeros((n, ix.n_border))
        self.bb = np.zeros((ix.n_border, ix.n_border))
        self.rc = np.zeros(n)
        self.rb = np.zeros(ix.n_border)

    def add_chain(self, rows: np.ndarray, cols: np.ndarray, vals: np.ndarray) -> None:
        """A[rows, cols] += vals (arrays of one shape; no (row, col) pair twice)."""
        h = self.ix.half_band
        np.add.at(self.band, (h + rows.ravel() - cols.ravel(), cols.ravel()), vals.ravel())


def _merged(blocks: list[TermBlocks]) -> list[TermBlocks]:
    """Consecutive terms of one group (the same columns) and role as one block: one
    assembly pass for D and G, one for K and L."""
    out: list[TermBlocks] = []
    for b in blocks:
        last = out[-1] if out else None
        if last is not None and last.cols is b.cols and last.role == b.role:
            out[-1] = TermBlocks(f"{last.name}+{b.name}", b.role,
                                 np.concatenate([last.rows, b.rows], axis=1),
                                 np.concatenate([last.jac, b.jac], axis=1), b.cols)
        else:
            out.append(b)
    return out


def _cost_and_constraints(blocks: list[TermBlocks]) -> tuple[float, np.ndarray]:
    r2 = sum(float(np.sum(b.rows ** 2)) for b in blocks if b.role == "cost")
    c = [b.rows.ravel() for b in blocks if b.role == "constraint"]
    return 0.5 * r2, (np.concatenate(c) if c else np.zeros(0))


def _assemble(ix: _Indexing, blocks: list[TermBlocks], mu: float,
              sysm: _System | None = None, compiled: bool = True
              ) -> tuple[_System, np.ndarray]:
    """The damped KKT system at an iterate; also the cost gradient J^T r (n_x).

    The cost terms and the chain constraints go through the compiled kernels
    (:mod:`tactile_nlp.estimate.kkt_assembly`) where there are (and ``compiled``); else,
    and for the border constraints, NumPy: each statement adds one pose input's (or
    pair's) entries for all items at once (the items of a term read distinct poses, so no
    two of its entries land on one place)."""
    if sysm is None:
        sysm = _System(ix)
    else:  # the last iterate's arrays, zeroed: no fresh pages to fault in
        for a in (sysm.ab, sysm.cb, sysm.bb, sysm.rc, sysm.rb):
            a.fill(0.0)
    h = ix.half_band
    band, cb, bb, rc, rb = sysm.band, sysm.cb, sysm.bb, sysm.rc, sysm.rb
    kern = kkt_assembly.kernels() if compiled else None
    if kern is not None and ix.placement is None:
        ix.placement = kkt_assembly.Placement(ix.x_chain, ix.x_border, ix.fixed,
                                              ix.chain_pos)
    for i, (b, bm) in enumerate(zip(blocks, ix.maps)):
        jac = b.jac
        if bm.held is not None:  # held variables' columns zeroed (in place: a fresh array)
            jac[bm.held[0], :, bm.held[1]] = 0.0
        bl, bp = bm.bl, bm.bp  # slices where they are runs: views, not copies
        nb = len(bm.border_local)
        if kern is not None and b.role == "cost":
            kkt_assembly.add_cost(kern[0], ix.placement, jac, b.rows, b.cols, h, sysm.ab,
                                  cb, rc, rb)
            if nb:
                _add_border_gram(bb, jac[:, :, bl].reshape(-1, nb), bp)
            continue
        if kern is not None and i in ix.chain_pos:
            kkt_assembly.add_chain_constraint(kern[1], ix.placement, i, jac, b.rows, b.cols,
                                              h, sysm.ab, cb, rc)
            continue
        tri = bm.tri or [c3 for c3, _ in bm.triples]
        if b.role == "cost":
            # the pose rows of every item's Gram matrix J_item^T J_item in one batched
            # product: the pose-pose and pose-border blocks; border-border below
            pose_local = np.concatenate([c3 for c3, _ in bm.triples]) if bm.triples else None
            gram = _pair(jac[:, :, pose_local], jac) if pose_local is not None else None
            g = np.einsum("nmc,nm->nc", jac, b.rows)
            n = len(b.rows)
            for t, ((_, pa), sa, ca_) in enumerate(zip(bm.triples, bm.strides, tri)):
                rows = pa[:, None] + _AR3[None, :]  # (n, 3)
                ga = gram[:, 3 * t:3 * t + 3]
                hb = ga[:, :, bl] if nb else None
                if sa is not None:  # evenly spaced: strided views, no index arrays
                    s0, st = sa
                    view = slice(s0, s0 + st * n)
                    rc[view].reshape(n, st)[:, :3] -= g[:, ca_]
                    if hb is not None:
                        cb[view].reshape(n, st, -1)[:, :3, bp] += hb
                else:
                    rc[rows] -= g[:, ca_]
                    if hb is not None:
                        cb[rows[:, :, None], bm.border_pos[None, None, :]] += hb
                for ((_, pb), sb, cb_) in zip(bm.triples, bm.strides, tri):
                    hab = ga[:, :, cb_]
                    d = pa - pb
                    if sb is not None and np.all(d == d[0]):
                        s0, st = sb
                        for a in range(3):
                            for c_ in range(3):
                                band[h + int(d[0]) + a - c_,
                                     s0 + c_ : s0 + c_ + st * n : st] += hab[:, a, c_]
                        continue
                    cols = pb[:, None] + _AR3[None, :]
                    r3, c3 = rows[:, :, None], cols[:, None, :]
                    band[h + r3 - c3, np.broadcast_to(c3, (n, 3, 3))] += hab
            if nb:
                _add_border_gram(bb, jac[:, :, bl].reshape(-1, nb), bp)
                rb[bp] -= g[:, bl].sum(axis=0)
        elif i in ix.chain_pos:
            pos = ix.chain_pos[i]  # (n, m)
            n, m = pos.shape
            rc[pos] = -b.rows
            rs = bm.rows_stride
            for (_, pa), sa, ca_ in zip(bm.triples, bm.strides, tri):
                v = jac[:, :, ca_]  # (n, m, 3)
                if rs is not None and sa is not None and rs[1] == sa[1]:
                    # rows and pose columns evenly spaced alike: one strided view a diagonal
                    (r0, st), (c0, _) = rs, sa
                    for r_ in range(m):
                        for c_ in range(3):
                            d = r0 + r_ - (c0 + c_)
                            band[h + d, c0 + c_ : c0 + c_ + st * n : st] += v[:, r_, c_]
                            band[h - d, r0 + r_ : r0 + r_ + st * n : st] += v[:, r_, c_]
                    continue
                cols = (pa[:, None] + _AR3[None, :])[:, None, :]  # (n, 1, 3)
                r = np.broadcast_to(pos[:, :, None], jac.shape[:2] + (3,))
                c = np.broadcast_to(cols, r.shape)
                band[h + r - c, c] += v
                band[h + c - r, r] += v
            if nb:
                if rs is not None and isinstance(bp, slice):
                    r0, st = rs
                    cb[r0 : r0 + st * n].reshape(n, st, -1)[:, :m, bp] += jac[:, :, bl]
                else:
                    cb[pos[:, :, None], bm.border_pos[None, None, :]] += jac[:, :, bl]
        else:
            pos = (ix.n_border_x + ix.border_rows[i]).ravel()
            rb[pos] = -b.rows.ravel()
            if bm.triples:
                raise NotStructured(f"constraint {b.name}: a border row reads a pose")
            v = jac[:, :, bm.border_local].reshape(-1, nb)
            bb[np.ix_(pos, bm.border_pos)] += v
            bb[np.ix_(bm.border_pos, pos)] += v.T
    # the gradient, and the damping on the primal diagonal (held variables: identity)
    grad = np.zeros(ix.n_x)
    xc, xb = ix.x_chain >= 0, ix.x_border >= 0
    grad[xc], grad[xb] = -rc[ix.x_chain[xc]], -rb[ix.x_border[xb]]
    band[:, ix.n_chain:] = 0.0  # the padding: identity rows, zero right-hand side
    band[h, ix.n_chain:] = 1.0
    dc, db = band[h, ix.primal_chain], bb[ix.primal_border, ix.primal_border]
    scale = max(float(dc.max(initial=0.0)), float(db.max(initial=0.0)), 1.0)
    band[h, ix.primal_chain] += mu * np.maximum(dc, 1e-8 * scale) + 1e-12 * scale
    bb[ix.primal_border, ix.primal_border] += mu * np.maximum(db, 1e-8 * scale) + 1e-12 * scale
    band[h, ix.fixed_chain] = 1.0
    bb[ix.fixed_border, ix.fixed_border] = 1.0
    return sysm, grad


def _add_border_gram(bb: np.ndarray, jb: np.ndarray, bp: slice | np.ndarray) -> None:
    """bb[bp, bp] += jb^T jb: a cost term's border block (jb: its border columns of all
    items' rows)."""
    gb = _tdot(jb, jb)
    if isinstance(bp, slice):
        bb[bp, bp] += gb
    else:
        bb[np.ix_(bp, bp)] += gb


_BLAS_FROM = 200_000  # entries: below, numpy's own loops (a threaded BLAS on a shared
# machine spent 100x the whole factorisation on a 2,400 x 18 product); above, BLAS


def _tdot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a^T b of a tall a."""
    if a.size > _BLAS_FROM:
        return a.T @ b
    return np.einsum("ij,i...->j...", a, b)


class _Factored:
    """The assembled system factorised: the band (LAPACK gbtrf), its solve with the border
    columns, the border's Schur complement (dense LU); solves any right-hand side.

    The band's solve with all border columns, X = A^-1 C, is one pass through the factor
    for every column together (:mod:`tactile_nlp.estimate.band_solve`; LAPACK's gbtrs,
    one triangular solve per column, took 3-4x as long at T = 10,000). X is kept: the band
    is symmetric (the KKT matrix is), so C^T A^-1 r = X^T r, and a solve then takes one
    band solve, not two, and no longer reads C."""

    def __init__(self, sysm: _System) -> None:
        """Factorises ``sysm``'s band in place (its band is then the factor)."""
        ix = sysm.ix
        h = self.h = ix.half_band
        self.n = ix.n_chain
        self.lu, self.piv, info = dgbtrf(sysm.ab, h, h, overwrite_ab=1)
        if info != 0:
            raise LinAlgError(f"the chain's band is singular (gbtrf info {info})")
        self.x_border = lu_solve_rows(self.lu, self.piv, h, h, sysm.cb)  # padded rows: 0
        self.s_lu = lu_factor(sysm.bb - _tdot(sysm.cb, self.x_border), check_finite=False)

    def solve(self, rc: np.ndarray, rb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(chain unknowns, border unknowns) for the right-hand side (rc, rb): the border
        from the Schur complement, then the chain as A^-1 rc less the border's part."""
        r = np.zeros(self.x_border.shape[0])
        r[:min(len(rc), self.n)] = rc[:self.n]  # the padding's right-hand side: zero
        y = lu_solve_rows(self.lu, self.piv, self.h, self.h, r)
        z = lu_solve(self.s_lu, rb - _tdot(self.x_border, r), check_finite=False)
        y -= (self.x_border @ z if z.size * y.size > _BLAS_FROM else
              np.einsum("ij,j->i", self.x_border, z))
        return y[:self.n], z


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


class _Bounds:
    """The bounded free variables of the border (the free globals: c, mu_c, the probe
    offset) handled as an active set: one at its bound whose step points out of the box is
    pinned there (its KKT row and column replaced by the identity), released when its row's
    residual (the force holding it, a bound multiplier's estimate) points inside; a step is
    projected onto the box (``bounds="active"``). Cutting the whole step at 99.5 % of the
    way to the bound (the default) crawls: in one stage of the engine ellipse c neared its
    bound by steps of alpha 0.02 to 0.001 and the stall rule stopped it 45 % above IPOPT's
    cost, and the next stage, started exactly on the bound, got alpha = 0 and a failed line
    search at every damping (IPOPT then solved it)."""

    def __init__(self, ix: _Indexing, lbx: np.ndarray, ubx: np.ndarray,
                 bounded: np.ndarray) -> None:
        self.lbx, self.ubx = lbx, ubx
        self.border = np.flatnonzero(bounded & (ix.x_border >= 0))  # x indices
        self.pos = ix.x_border[self.border]  # their border positions
        self.chain = bounded & (ix.x_border < 0)  # bounded chain variables: step cut

    def at(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(at the upper bound, at the lower bound) of the border's bounded variables."""
        xb = x[self.border]
        return xb >= self.ubx[self.border], xb <= self.lbx[self.border]

    def pin(self, sysm: _System, which: np.ndarray) -> list[tuple[int, np.ndarray,
                                                                    np.ndarray, float]]:
        """Pins the border positions ``self.pos[which]`` in the assembled system; returns
        their rows as they were (chain part, border part, right-hand side)."""
        saved = []
        for j in self.pos[which]:
            saved.append((int(j), sysm.cb[:, j].copy(), sysm.bb[:, j].copy(),
                          float(sysm.rb[j])))
            sysm.cb[:, j] = 0.0
            sysm.bb[j, :] = 0.0
            sysm.bb[:, j] = 0.0
            sysm.bb[j, j] = 1.0
            sysm.rb[j] = 0.0
        return saved

    @staticmethod
    def pushes(saved: list, y: np.ndarray, z: np.ndarray) -> np.ndarray:
        """Per pinned row: the residual of its unpinned KKT row at the pinned solution (> 0:
        the variable would rise if free)."""
        n = len(y)
        return np.array([r - float(cb[:n] @ y) - float(bb @ z) for _, cb, bb, r in saved])

    def project(self, x: np.ndarray, dx: np.ndarray) -> np.ndarray:
        """dx with the border's bounded components cut to the box at the full step."""
        i = self.border
        if len(i):
            dx = dx.copy()
            dx[i] = np.clip(x[i] + dx[i], self.lbx[i], self.ubx[i]) - x[i]
        return dx


def _merit(F: float, c: np.ndarray, rho: float) -> float:
    """The l1 merit (inf where not finite)."""
    m = F + rho * float(np.abs(c).sum())
    return m if np.isfinite(m) else np.inf


def _constraint_rhs(ix: _Indexing, blocks: list[TermBlocks]) -> tuple[np.ndarray, np.ndarray]:
    """The right-hand side (0; -c) of a correction step for the constraint values c."""
    rc, rb = np.zeros(ix.n_chain + ix.pad), np.zeros(ix.n_border)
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
    t0 = clock.now()
    lbx, ubx = np.asarray(lbx, float), np.asarray(ubx, float)
    fixed = lbx == ubx
    x = np.clip(np.where(fixed, lbx, np.asarray(x0, float)), lbx, ubx)
    bounded = ~fixed & (np.isfinite(lbx) | np.isfinite(ubx))
    spent = {"eval": 0.0, "kkt": 0.0}
    evals = [0, 0]

    def evaluate(xv: np.ndarray, jac: bool) -> list[TermBlocks]:
        te = clock.now()
        out = _merged(ib.evaluate(xv, p, jacobians=jac))
        spent["eval"] += clock.now() - te
        evals[0 if jac else 1] += 1
        return out

    blocks = evaluate(x, True)
    ix = _Indexing(ib, blocks, fixed)
    bnd = _Bounds(ix, lbx, ubx, bounded)
    active = opt.bounds == "active"
    cut = bnd.chain if active else bounded  # the variables whose bound cuts the step
    F, c = _cost_and_constraints(blocks)
    mu, rho = opt.mu0, 0.0
    filt = (_Filter(float(np.abs(c).sum()), opt.tol_c if opt.feasible_by_cost else 0.0)
            if opt.globalisation == "filter" else None)
    theta_small = _THETA_MIN * max(1.0, float(np.abs(c).sum()))
    sysm = None  # the KKT arrays, reused from iterate to iterate
    status, it, calm = "Maximum_Iterations_Exceeded", 0, 0

    def _corrected(xt: np.ndarray, at_xt: list[TermBlocks]) -> np.ndarray:
        """xt moved by the second-order correction for the constraint values at xt (the
        last factorisation's solve), where it keeps the bounds; else xt itself."""
        tk = clock.now()
        soc, _ = _unpack(ix, *fac.solve(*_constraint_rhs(ix, at_xt)))
        spent["kkt"] += clock.now() - tk
        if active:
            soc = bnd.project(xt, soc)
        if np.all(np.isfinite(soc)) and _max_step(xt, soc, lbx, ubx, cut) == 1.0:
            return xt + soc
        return xt

    fac = None
    if opt.on_iterate is not None:
        opt.on_iterate(x, clock.now() - t0)
    with interrupts.handling():
        while it < opt.max_iter:
            interrupts.check()
            if blocks is None:  # a rejected step's: re-evaluated at x
                blocks = evaluate(x, True)
            tk = clock.now()
            try:
                fac = None  # the last factor's arrays go before the next one's come
                # the bounded globals on their bound pinned; those whose row then pushes
                # inside released and the system solved again (once)
                up, lo = bnd.at(x)
                pinned = (up | lo) if active else np.zeros(len(bnd.border), dtype=bool)
                for _ in range(2):
                    sysm, grad = _assemble(ix, blocks, mu, sysm)
                    saved = bnd.pin(sysm, pinned) if pinned.any() else []
                    fac = _Factored(sysm)
                    rc, rb = sysm.rc.copy(), sysm.rb.copy()
                    y, z = fac.solve(rc, rb)
                    if not saved:
                        break
                    push, idx = bnd.pushes(saved, y, z), np.flatnonzero(pinned)
                    inward = np.where(up[idx], push < 0, push > 0)
                    if not inward.any():
                        break
                    pinned = pinned.copy()
                    pinned[idx[inward]] = False
                    fac = None
                dx, lam = _unpack(ix, y, z)
                if active:
                    dx = bnd.project(x, dx)
            except (LinAlgError, ValueError) as e:
                status = f"KKT factorisation failed: {e}"
                break
            spent["kkt"] += clock.now() - tk
            if not np.all(np.isfinite(dx)):
                status = "KKT factorisation failed: a non-finite step"
                break
            c_max = float(np.abs(c).max()) if c.size else 0.0
            gd = float(np.dot(grad, dx))
            if c_max <= opt.tol_c and -gd <= opt.tol * (1.0 + F):
                status = CONVERGED
                break
            if c.size:
                rho = max(rho, 1.1 * float(np.abs(lam).max()) + 1e-6)
            theta = float(np.abs(c).sum())
            merit = F + rho * theta
            pred = max(-gd + rho * theta, 0.0)
            if filt is not None:
                filt.at(F, theta, gd)

            def accepts(Ft: float, ctv: np.ndarray, a: float, merit: float = merit,
                        pred: float = pred, rho: float = rho) -> bool:
                if filt is not None:
                    return filt.accepts(Ft, float(np.abs(ctv).sum()), a)
                return _merit(Ft, ctv, rho) <= merit - 1e-4 * a * pred
            alpha = _max_step(x, dx, lbx, ubx, cut)
            accepted, trial = False, None
            # the iterate's Jacobians are not needed for the trial points: released before
            # they are evaluated (one set of item blocks alive, not two: some 0.1 GB at
            # T = 100,000), evaluated again only if no step is accepted
            blocks = None
            if alpha == 1.0:
                # the full step, with its Jacobian (kept if accepted); where it is refused,
                # once more with a second-order correction of the constraints (their
                # curvature, which the Gauss-Newton model leaves out) from the trial's
                # values (``soc="always"``: the correction first, an extra values pass)
                xt = x + dx
                early = opt.soc == "always" or (opt.soc == "auto" and theta > theta_small)
                if c.size and early:
                    xt = _corrected(xt, evaluate(xt, False))
                trial = evaluate(xt, True)
                Ft, ctv = _cost_and_constraints(trial)
                accepted = accepts(Ft, ctv, 1.0)
                if not accepted and c.size and not early:
                    xs = _corrected(xt, trial)
                    trial = None
                    if xs is not xt:
                        trial = evaluate(xs, True)
                        Ft, ctv = _cost_and_constraints(trial)
                        accepted = accepts(Ft, ctv, 1.0)
                        xt = xs
                if not accepted:
                    trial, alpha = None, 0.5
            while not accepted and alpha > 1e-10:
                xt = x + alpha * dx
                Ft, ctv = _cost_and_constraints(evaluate(xt, False))
                if accepts(Ft, ctv, alpha):
                    accepted = True
                    break
                alpha *= 0.5
            it += 1
            if opt.trace is not None:
                opt.trace.append({"it": it, "F": F, "theta": theta, "mu": mu,
                                  "alpha": alpha if accepted else 0.0, "gd": gd,
                                  "full": trial is not None})
            if not accepted:
                if mu >= 1e8:
                    status = ("line search failed: the filter accepted no step, even at "
                              "the largest damping" if filt is not None else
                              "line search failed: no step decreased the l1 merit, even at "
                              "the largest damping")
                    break
                mu *= 100.0
                continue
            if filt is not None:
                filt.record(alpha)
            F_old = F
            x = xt
            blocks = trial if trial is not None else evaluate(x, True)
            F, c = _cost_and_constraints(blocks)
            if opt.on_iterate is not None:
                opt.on_iterate(x, clock.now() - t0)
            mu = max(mu / opt.mu_down, 1e-12) if alpha == 1.0 else min(mu * 10.0, 1e8)
            c_max = float(np.abs(c).max()) if c.size else 0.0
            change = abs(F - F_old) / max(1.0, abs(F))
            # a step whose model predicted a decrease of more than 10x the rule's tolerance
            # does not show that the cost has stopped falling, only that this step realised
            # little of it (T = 100,000: the fine stage's second step predicted 7 % and
            # realised 0.09 %, the next three 2 %); it does not count as stalled
            promise = 1.0 if opt.stall_by_model else _PROMISE
            promised = -gd / max(1.0, abs(F_old)) > promise * opt.acceptable_obj_change_tol
            # (a stop for shortened or damped steps that change the cost little, handing
            # the solve to IPOPT, was tried: it made the simulated ellipse end at IPOPT's
            # cost, but it also fired on the square (the five square rows of
            # results/structured_vs_ipopt.md), where such steps end at or below IPOPT's
            # cost, and IPOPT then ran after every such solve)
            calm = calm + 1 if (change <= opt.acceptable_obj_change_tol and not promised
                                and c_max <= opt.acceptable_constr_viol_tol) else 0
            if calm >= opt.acceptable_iter:
                status = ACCEPTABLE
                break
    success = status in (CONVERGED, ACCEPTABLE)
    at_bound = bounded & ((np.abs(x - lbx) <= 1e-6 * (1 + np.abs(lbx)))
                          | (np.abs(x - ubx) <= 1e-6 * (1 + np.abs(ubx))))
    if success and at_bound.any():
        success, status = False, "a bounded variable ends at its bound"
    t1 = clock.now()
    viol = float(np.abs(c).max()) if c.size else 0.0
    return SolveOutput(
        x=x, f=2.0 * F, status=status, success=success, iterations=it,
        solver_build_s=0.0, solve_s=t1 - t0, constraint_violation=viol,
        stats={"solver": "structured", "iter_count": it, "jacobian_evaluations": evals[0],
               "value_evaluations": evals[1], "t_eval_s": spent["eval"],
               "t_kkt_s": spent["kkt"], "return_status": status,
               "half_band": ix.half_band, "border": ix.n_border})


def structured_options(nlp: object, spec: object) -> StructuredOptions:
    """The stopping rule of IPOPT's options for this NLP (``config.ipopt.ipopt_settings``:
    the stall stop, the user's ``estimation.solver.ipopt`` over it) and the iteration
    limit."""
    opts = ipopt_settings(getattr(nlp, "structure", None), spec)
    return StructuredOptions(
        max_iter=int(opts["ipopt.max_iter"]),
        acceptable_obj_change_tol=float(opts.get("ipopt.acceptable_obj_change_tol", 1e-3)),
        acceptable_iter=int(opts.get("ipopt.acceptable_iter", 3)),
        acceptable_constr_viol_tol=float(opts.get("ipopt.acceptable_constr_viol_tol", 1e-6)))


def structured_solve(nlp: TactileNLP, x0: np.ndarray, p: np.ndarray, lbx: np.ndarray,
                     ubx: np.ndarray, spec: object,
                     on_iterate: Callable[[np.ndarray, float], None] | None = None
                     ) -> SolveOutput:
    """:func:`solve_structured` on a built NLP's structure and terms with the stopping rule
    of ``spec`` (``estimation.solver``); an NLP without the chain structure comes back as
    a failed solve whose status says why (the caller then runs IPOPT). ``on_iterate``: see
    :class:`StructuredOptions`."""
    t0 = clock.now()
    try:
        compile_c = compile_wanted()
        ib = (nlp.item_blocks(compile_c) if hasattr(nlp, "item_blocks")
              else ItemBlocks(nlp.structure, nlp.terms, compile_c=compile_c))
        opt = structured_options(nlp, spec)
        opt.on_iterate = on_iterate
        out = solve_structured(ib, x0, p, lbx, ubx, opt)
    except NotStructured as e:
        return SolveOutput(np.asarray(x0, float), float("nan"), f"not structured: {e}", False,
                           0, 0.0, 0.0, float("nan"), {"solver": "structured"})
    out.solver_build_s = clock.now() - t0 - out.solve_s
    return out

