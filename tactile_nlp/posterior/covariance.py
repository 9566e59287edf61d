"""Linear algebra of the Gauss-Newton covariance on the constraint manifold (numbers only:
no CasADi, no NLP; :mod:`tactile_nlp.posterior.uncertainty` feeds it).

At a solution of ``min ||r(x)||^2 s.t. g(x) = 0`` with some variables fixed, the
estimator's first-order error dx solves

    min ||eps + J dx||^2   s.t.   A dx + n = 0,   dx_fixed = 0,

eps the noise of the weighted residuals, n that of the constraints (the hard motion model
driven by noisy data, or a truth that does not follow the model exactly). With Z a basis
of the tangent space {A z = 0, z_fixed = 0}, K = (Z^T J^T J Z)^-1 and x_p a particular
solution of A x_p = -n,

    dx = (I - Z K V^T) x_p - Z K (J Z)^T eps,      V = J^T J Z,

so that, eps and n independent,

    Cov dx = Z K (Z^T J^T Sigma_eps J Z) K Z^T + (I - Z K V^T) Sigma_p (I - Z K V^T)^T.

The first part is the sandwich of the estimator as solved (its weights need not be the
inverse noise variances); with Sigma_eps = s^2 I it is s^2 Z K Z^T, the covariance on the
constraint manifold, i.e. the upper-left block of the inverse KKT matrix (not a
pseudo-inverse that ignores the constraints; tests/test_covariance.py checks both). The
second part does not depend on which particular solution is taken.

``nullspace`` (:class:`NullspaceCovariance`): each constraint row that touches a pose (a
chain row) is solved for its last pose variable (its pivot), the other rows (the centroid
gauge) touch the shape only and get a dense null space. The chain rows that pivot on knot t
touch knots t and t-1 only (:class:`Chain`: blocks D_t, B_t), so solving them is the
recursion x_t = D_t^-1 (b_t - B_t x_t-1), run in chunks of sqrt(T) knots at once
(:func:`~tactile_nlp.posterior.chain_linalg.affine_scan`). With hard motion every pose after
the first is a pivot and Z has 2N + (free globals) columns whatever T. ``banded``
(:class:`BandedCovariance`): without chain rows (soft motion) every pose is a coordinate,
and the block-tridiagonal information with the shape as an arrow is inverted by a Schur
complement onto the arrow and a block-tridiagonal selected inverse. ``dense``
(:class:`DenseCovariance`): the same formulas with dense matrices, for small problems and as
the tests' reference.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from tactile_nlp.posterior.chain_linalg import (
    Sparse,
    affine_scan,
    block_tridiagonal_inverse,
    congruence,
    null_space,
    same_row_pairs,
    times,
)

__all__ = ["BandedCovariance", "Chain", "DenseCovariance", "Linearization",
           "NullspaceCovariance", "Sparse", "Tangent", "arrow_basis", "chain_noise_by_knot",
           "chain_rows", "dense_tangent", "helmert", "make_chain", "reduced_inverse",
           "tangent_space"]

@dataclass
class Linearization:
    """The problem linearised at a solution: weighted residuals and constraints."""

    J: Sparse  # (m, n) Jacobian of the weighted residuals
    r: np.ndarray  # (m,) weighted residuals
    A: Sparse  # (c, n) constraint Jacobian
    free: np.ndarray  # (n,) bool: the variables that vary (not fixed)
    groups: dict[str, slice]  # the rows of each residual group in r
    poses: np.ndarray  # (T, 3) x index of each knot's pose components
    _pose_parts: dict[str, Sparse] = field(default_factory=dict, repr=False)

    @property
    def n(self) -> int:
        return self.J.shape[1]

    def pose_mask(self) -> np.ndarray:
        m = np.zeros(self.n, dtype=bool)
        m[self.poses.ravel()] = True
        return m

    def pose_part(self, which: str) -> Sparse:
        """The nonzeros of J ("J") or A ("A") in the free poses' columns, as triplets
        (kept: the chain, the knots of the rows and the banded information read them)."""
        if which not in self._pose_parts:
            M = self.J if which == "J" else self.A
            self._pose_parts[which] = M.select(cols=self.free & self.pose_mask())
        return self._pose_parts[which]

    def release(self) -> None:
        """Drop the kept :meth:`pose_part` triplets (made again if asked for)."""
        self._pose_parts.clear()

    def knot_of(self) -> tuple[np.ndarray, np.ndarray]:
        """(knot, component) of every variable; -1 for the non-pose ones."""
        T = len(self.poses)
        knot, comp = np.full(self.n, -1), np.full(self.n, -1)
        knot[self.poses.ravel()] = np.repeat(np.arange(T), 3)
        comp[self.poses.ravel()] = np.tile(np.arange(3), T)
        return knot, comp


def _inner(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """sum_t a_t^T b_t of (T, k, p) and (T, k, q) stacks: one matrix product (einsum's
    "tia,tib->ab" is many times slower on long stacks)."""
    rows = int(np.prod(a.shape[:-1]))  # not -1: a stack with no columns (no shape, no
    # free global: mode P with the physics held) has nothing to infer it from
    return a.reshape(rows, a.shape[-1]).T @ b.reshape(rows, b.shape[-1])


# ------------------------------------------------------------------------------------------
# Chains: the constraint rows on the poses, knot by knot
# ------------------------------------------------------------------------------------------


@dataclass
class Chain:
    """The chain rows of A, knot by knot: the rows pivoting on knot t, put in the places
    of their pivot components, are D_t (over knot t's components; identity rows where a
    component is no pivot) and B_t (over knot t-1's). Solving A[rows, pivots] is then the
    recursion x_t = D_t^-1 (b_t - B_t x_t-1), with b_t at the non-pivots the value those
    coordinates hold."""

    rows: np.ndarray  # constraint rows that touch a free pose, in pivot order
    pivots: np.ndarray  # their pivot variables (x indices)
    knot: np.ndarray  # knot of each pivot
    comp: np.ndarray  # pose component (0 x, 1 y, 2 theta) of each pivot
    Dinv: np.ndarray  # (T, 3, 3)
    B: np.ndarray  # (T, 3, 3)

    @property
    def pivot_mask(self) -> np.ndarray:
        m = np.zeros((len(self.Dinv), 3), dtype=bool)
        m[self.knot, self.comp] = True
        return m

    def __post_init__(self) -> None:
        DinvT = np.swapaxes(self.Dinv, 1, 2)
        Bnext = np.zeros_like(self.B)
        Bnext[:-1] = np.swapaxes(self.B[1:], 1, 2)
        self._forward = -self.Dinv @ self.B
        self._backward = -DinvT @ Bnext

    def solve(self, b: np.ndarray) -> np.ndarray:
        """x (T, 3, k) of D_t x_t + B_t x_t-1 = b_t."""
        return affine_scan(self._forward, self.Dinv @ b, times, overwrite=True)

    def solve_transposed(self, c: np.ndarray) -> np.ndarray:
        """y (T, 3, k) of the transposed system, D_t^T y_t + B_t+1^T y_t+1 = c_t; at the
        pivots it is A[rows, pivots]^-T applied to c at the pivots (c zero elsewhere)."""
        return affine_scan(self._backward, np.swapaxes(self.Dinv, 1, 2) @ c, times,
                           reverse=True, overwrite=True)

    def covariance_blocks(self, noise: np.ndarray) -> np.ndarray:
        """Diagonal knot blocks (T, 3, 3) of Cov x_p, x_p = -A_dep^-1 n, for constraint noise
        of covariance ``noise`` (T, 3, 3) by pivot knot and component: the recursion
        S_t = F_t S_t-1 F_t^T + D_t^-1 N_t D_t^-T, F_t = -D_t^-1 B_t."""
        return affine_scan(self._forward, congruence(self.Dinv, noise), congruence,
                           overwrite=True)


def chain_rows(lin: Linearization) -> tuple[np.ndarray, np.ndarray]:
    """(rows, pivots): each constraint row with a free pose column and its last one, in
    pivot order. Raises if two rows share a pivot (no chain to substitute along)."""
    A = lin.pose_part("A")
    rr, cc = A.row, A.col
    order = np.lexsort((cc, rr))  # by row, then column: a row's last entry is its pivot
    rr, cc = rr[order], cc[order]
    last = np.r_[rr[1:] != rr[:-1], True] if len(rr) else np.zeros(0, dtype=bool)
    rows, pivots = rr[last], cc[last]
    order = np.argsort(pivots, kind="stable")
    rows, pivots = rows[order], pivots[order]
    if len(pivots) and np.any(np.bincount(pivots) > 1):
        raise ValueError("the constraints on the poses do not form a chain (two rows end on "
                         "the same pose variable)")
    return rows, pivots


def make_chain(lin: Linearization, rows: np.ndarray, pivots: np.ndarray) -> Chain:
    """The :class:`Chain` of these rows; raises ValueError if a row touches a knot other
    than its pivot's and the one before, or a block is singular."""
    T = len(lin.poses)
    knot, comp = lin.knot_of()
    row_knot = np.full(lin.A.shape[0], -1)
    row_comp = np.full(lin.A.shape[0], -1)
    row_knot[rows], row_comp[rows] = knot[pivots], comp[pivots]
    A = lin.pose_part("A")
    sel = row_knot[A.row] >= 0
    rr, cc, vv = A.row[sel], A.col[sel], A.val[sel]
    dk = knot[cc] - row_knot[rr]
    if np.any((dk != 0) & (dk != -1)):
        raise ValueError("a chain constraint links knots that are not consecutive")
    D = np.zeros((T, 3, 3))
    D[:, range(3), range(3)] = 1.0
    D[knot[pivots], comp[pivots], :] = 0.0
    B = np.zeros((T, 3, 3))
    same = dk == 0
    D[row_knot[rr[same]], row_comp[rr[same]], comp[cc[same]]] = vv[same]
    B[row_knot[rr[~same]], row_comp[rr[~same]], comp[cc[~same]]] = vv[~same]
    try:
        Dinv = np.linalg.inv(D)
    except np.linalg.LinAlgError as e:
        raise ValueError("a knot's chain constraints cannot be solved for its pose") from e
    return Chain(rows, pivots, knot[pivots], comp[pivots], Dinv, B)


def chain_noise_by_knot(lin: Linearization, chain: Chain, rows: np.ndarray,
                        cov: np.ndarray) -> np.ndarray:
    """(T, 3, 3) constraint-noise covariance of the chain rows by pivot knot and component,
    from per-item blocks: ``rows`` (items, k) rows of g, ``cov`` (items, k, k) their
    covariance; an item's rows must pivot on one knot. Other rows carry no noise."""
    pos = np.full(lin.A.shape[0], -1)
    pos[chain.rows] = np.arange(len(chain.rows))
    k = pos[rows]
    if np.any(k < 0):
        raise ValueError("constraint noise on a row that is no chain row")
    knots, comps = chain.knot[k], chain.comp[k]
    if np.any(knots != knots[:, :1]):
        raise ValueError("an item's constraint rows pivot on different knots")
    out = np.zeros((len(lin.poses), 3, 3))
    np.add.at(out, (knots[:, :, None], comps[:, :, None], comps[:, None, :]), cov)
    return out


# ------------------------------------------------------------------------------------------
# The tangent space
# ------------------------------------------------------------------------------------------


@dataclass
class Tangent:
    """An orthonormal basis Z (n, r) of the tangent space, and the chain it was solved
    along (None: no constraint touches a pose)."""

    Z: np.ndarray
    chain: Chain | None


def arrow_basis(lin: Linearization, rows: np.ndarray) -> np.ndarray:
    """(n, a) orthonormal basis of the free non-pose variables (shape, globals) that meets
    the constraint rows other than ``rows`` (the chain's): they must touch no free pose."""
    is_pose = lin.pose_mask()
    arrow = np.flatnonzero(lin.free & ~is_pose)
    is_chain = np.zeros(lin.A.shape[0], dtype=bool)
    is_chain[rows] = True
    is_other = ~is_chain
    other = np.flatnonzero(is_other)
    A = lin.A.select(cols=lin.free, rows=is_other)
    keep = np.ones(len(A.val), dtype=bool)
    if np.any(is_pose[A.col[keep]]):
        raise ValueError("a constraint on the poses that is no chain row")
    M = np.zeros((len(other), len(arrow)))
    np.add.at(M, (np.searchsorted(other, A.row[keep]), np.searchsorted(arrow, A.col[keep])),
              A.val[keep])
    basis = null_space(M)
    Za = np.zeros((lin.n, basis.shape[1]))
    Za[arrow] = basis
    return Za


def orthonormalize(Z: np.ndarray) -> np.ndarray:
    """The same column space with orthonormal columns: Cholesky QR twice (r x r
    factorisations and products with Z only; LAPACK's QR of a tall matrix is many times
    slower on a busy multi-threaded BLAS)."""
    for _ in range(2):
        L = np.linalg.cholesky(Z.T @ Z)
        Z = Z @ np.linalg.inv(L).T  # Z L^-T (r x r inverse: one n x r product, no copies)
    return Z


def tangent_space(lin: Linearization, max_dim: int | None = None) -> Tangent:
    """Z with A Z = 0, zero rows at fixed variables, orthonormal columns.

    Coordinates: the free poses no chain row solves for (the first pose; a knot after a
    contact gap) and a basis of the non-pose variables that meets the constraints on them
    alone (the centroid gauge); the pivots follow from the chain. ``max_dim``: refuse
    (ValueError) a larger tangent space."""
    rows, pivots = chain_rows(lin)
    is_coordinate = lin.free & lin.pose_mask()
    is_coordinate[pivots] = False
    coordinates = np.flatnonzero(is_coordinate)
    Za = arrow_basis(lin, rows)
    dim = len(coordinates) + Za.shape[1]
    if max_dim is not None and dim > max_dim:
        raise ValueError(f"a tangent space of {dim} dimensions (at most {max_dim} handled)")
    Z = np.zeros((lin.n, dim))
    Z[coordinates, np.arange(len(coordinates))] = 1.0
    Z[:, len(coordinates):] = Za
    chain = None
    if len(rows):
        chain = make_chain(lin, rows, pivots)
        rhs = Z[lin.poses]  # the coordinates' values; at the pivots: -A Z (arrow)
        arrow = ~lin.pose_mask()  # the poses enter through D and B; Za is zero on them
        k = len(coordinates)
        rhs[chain.knot, chain.comp, :k] = 0.0
        rhs[chain.knot, chain.comp, k:] = -lin.A.dot(Za, support=arrow)[rows]
        del Za
        Z[lin.poses] = chain.solve(rhs)
    return Tangent(orthonormalize(Z), chain)


# Information below this fraction of the largest counts as none: that direction of the
# estimate is not identified by the data (eigenvalues of the information, which is formed
# in double precision: 1e-12 keeps clear of its round-off).
IDENTIFIED_RTOL = 1e-12


def reduced_inverse(JZ: np.ndarray) -> np.ndarray:
    """K = (Z^T J^T J Z)^-1 for an orthonormal Z; raises ValueError where the data leave
    directions unidentified (eigenvalues below IDENTIFIED_RTOL of the largest)."""
    if JZ.shape[1] == 0:
        return np.zeros((0, 0))
    lam, U = np.linalg.eigh(JZ.T @ JZ)
    n_bad = int(np.sum(lam <= IDENTIFIED_RTOL * lam[-1]))
    if n_bad:
        raise ValueError(f"the information is singular: {n_bad} of {len(lam)} directions of "
                         "the estimate are not identified by the data")
    return (U / lam) @ U.T


# ------------------------------------------------------------------------------------------
# Variance components
# ------------------------------------------------------------------------------------------


def helmert(normals: dict[str, np.ndarray], sq: dict[str, float], rows: dict[str, int],
            K: np.ndarray, fixed: dict[str, float] | None = None) -> dict[str, float]:
    """Variance components s_g^2 of the weighted residual groups from their sums of squares
    r_g^T r_g at the solution, for an estimator with fixed weights (Helmert's equations):

        E r_g^T r_g = sum_h s_h^2 [delta_gh (m_g - 2 tr(K N_g)) + tr(K N_h K N_g)],

    N_g = (J_g Z)^T (J_g Z), K = (sum_g N_g)^-1. The components in ``fixed`` (noise given in
    the settings, priors whose weight is their information) are known: their terms move to
    the right-hand side and only the others are solved for. A group for which the system
    gives no positive value falls back to r_g^T r_g / (m_g - tr(K N_g))."""
    fixed = {g: v for g, v in (fixed or {}).items() if g in normals}
    names = list(normals)
    KN = {g: K @ normals[g] for g in names}
    T = np.array([[(rows[g] - 2 * np.trace(KN[g]) if g == h else 0.0)
                   + float(np.sum(KN[h] * KN[g].T)) for h in names] for g in names])
    simple = {g: sq[g] / max(rows[g] - float(np.trace(KN[g])), 1.0) for g in names}
    free = [i for i, g in enumerate(names) if g not in fixed]
    known = [i for i, g in enumerate(names) if g in fixed]
    rhs = np.array([sq[g] for g in names])
    if known:
        rhs = rhs - T[:, known] @ np.array([fixed[names[i]] for i in known])
    out = dict(fixed)
    try:
        s = np.linalg.solve(T[np.ix_(free, free)], rhs[free]) if free else np.zeros(0)
    except np.linalg.LinAlgError:
        return {**simple, **fixed}
    for i, v in zip(free, s):
        g = names[i]
        out[g] = float(v) if v > 0 and np.isfinite(v) else simple[g]
    return {g: out[g] for g in names}


# ------------------------------------------------------------------------------------------
# The null-space method
# ------------------------------------------------------------------------------------------


@dataclass
class NullspaceCovariance:
    """Cov dx = Z W Z^T + (I - Z K V^T) Sigma_p (I - Z K V^T)^T (module docstring), kept in
    pieces: a block of k variables costs O(k r^2), and two chain solves with constraint
    noise."""

    lin: Linearization
    tangent: Tangent
    K: np.ndarray  # (r, r) (Z^T J^T J Z)^-1
    W: np.ndarray  # (r, r) K (Z^T J^T Sigma_eps J Z) K
    noise: np.ndarray | None = None  # (T, 3, 3) constraint noise (chain_noise_by_knot)
    V: np.ndarray | None = None  # (n, r) J^T J Z
    Y: np.ndarray | None = None  # (n, r) Sigma_p V
    SZ: np.ndarray | None = None  # (n, r) Sigma_p Z
    chain_blocks: np.ndarray | None = None  # (T, 3, 3) diagonal blocks of Sigma_p
    method: str = "nullspace"
    low_rank: np.ndarray | None = None  # (n, k) L: a systematic error's part, L L^T added
    small: tuple[np.ndarray, np.ndarray] | None = None  # (Z^T Sigma_p Z, Y^T Z) without SZ

    @classmethod
    def build(cls, lin: Linearization, tangent: Tangent, JZ: np.ndarray, meat: np.ndarray,
              noise: np.ndarray | None = None) -> NullspaceCovariance:
        """From J Z (m, r), the meat Z^T J^T Sigma_eps J Z (r, r) and the constraint noise
        by knot (None or zero: none)."""
        if noise is not None and tangent.chain is not None and np.any(noise):
            return cls.mixture(lin, tangent, JZ, meat, [noise])[0]
        K = reduced_inverse(JZ)
        return cls(lin, tangent, K, K @ meat @ K)

    @classmethod
    def mixture(cls, lin: Linearization, tangent: Tangent, JZ: np.ndarray, meat: np.ndarray,
                parts: list[np.ndarray]) -> list[NullspaceCovariance]:
        """One covariance per constraint-noise part (by knot, (T, 3, 3) each), sharing
        the bread, V and the transposed chain solve: Sigma_p is linear in the noise, so
        ``combine`` adds them with any weights (the robust posterior scales one part)."""
        K = reduced_inverse(JZ)
        W = K @ meat @ K
        ch = tangent.chain
        if ch is None or not parts:
            return [cls(lin, tangent, K, W) for _ in parts]
        V = lin.J.tdot(JZ)
        P = lin.poses

        def at_pivots(X: np.ndarray) -> np.ndarray:  # A_dep^-T X at the pivots
            c = np.zeros((len(P), 3, X.shape[1]))
            c[ch.knot, ch.comp] = X[ch.pivots]
            u = ch.solve_transposed(c)
            u[~ch.pivot_mask] = 0.0
            return u

        # X^T Sigma_p X = u^T N u, u = A_dep^-T X, for X = V and Z (two solves: no (n, 2r)
        # stack, and contiguous halves for the products)
        uV = at_pivots(V)
        rhs: list[Any] = [N @ uV for N in parts]  # N u_V of every part
        del uV
        uZ = at_pivots(tangent.Z)
        smalls = [(_inner(uZ, N @ uZ), _inner(rhs[k], uZ)) for k, N in enumerate(parts)]
        del uZ
        out = []
        for k, N in enumerate(parts):
            Y = np.zeros_like(V)
            sol = ch.solve(rhs[k])  # Sigma_p V
            rhs[k] = None
            Y[ch.pivots] = sol[ch.knot, ch.comp]
            del sol
            out.append(cls(lin, tangent, K, W, N, V, Y, None, ch.covariance_blocks(N),
                           small=smalls[k]))
        return out

    def combine(self, other: NullspaceCovariance, weight: float) -> NullspaceCovariance:
        """This covariance plus ``weight`` times the constraint-noise part of ``other`` (a
        :meth:`mixture` sibling: same bread and meat)."""
        if other.Y is None or weight == 0:
            return self
        def add(a: Any, b: Any) -> Any:
            return None if b is None else (weight * b if a is None else a + weight * b)

        small = None
        if other.small is not None:
            mine = self.small or (None, None)
            small = (add(mine[0], other.small[0]), add(mine[1], other.small[1]))
        return NullspaceCovariance(self.lin, self.tangent, self.K, self.W,
                                   add(self.noise, other.noise), other.V,
                                   add(self.Y, other.Y), add(self.SZ, other.SZ),
                                   add(self.chain_blocks, other.chain_blocks),
                                   low_rank=self.low_rank, small=small)

    def sigma_p_times(self, X: np.ndarray) -> np.ndarray:
        """Sigma_p X = A_dep^-1 Sigma_n A_dep^-T X (at the pivots; zero elsewhere)."""
        ch, P = self.tangent.chain, self.lin.poses
        assert ch is not None and self.noise is not None
        c = np.zeros((len(P), 3, X.shape[1]))
        c[ch.knot, ch.comp] = X[ch.pivots]
        u = ch.solve_transposed(c)
        u[~ch.pivot_mask] = 0.0
        x = ch.solve(self.noise @ u)
        out = np.zeros_like(X)
        out[ch.pivots] = x[ch.knot, ch.comp]
        return out

    def block(self, idx: np.ndarray) -> np.ndarray:
        """The covariance (k, k) of the variables ``idx`` (x indices)."""
        idx = np.asarray(idx, dtype=int)
        Zi = self.tangent.Z[idx]
        C = Zi @ self.W @ Zi.T
        if self.Y is not None:
            ZKY = Zi @ self.K @ self.Y[idx].T
            C = C - ZKY - ZKY.T + Zi @ self.K @ (self.V.T @ self.Y) @ self.K @ Zi.T
            if np.isin(idx, self.tangent.chain.pivots).any():  # Sigma_p is zero elsewhere
                E = np.zeros((self.lin.n, len(idx)))
                E[idx, np.arange(len(idx))] = 1.0
                C = C + self.sigma_p_times(E)[idx]
        if self.low_rank is not None:
            C = C + self.low_rank[idx] @ self.low_rank[idx].T
        return 0.5 * (C + C.T)

    def tangent_cov(self) -> np.ndarray:
        """(r, r) covariance of the tangent coordinates u = Z^T dx (Z is orthonormal)."""
        C = self.W
        if self.Y is not None:
            Z = self.tangent.Z
            ZSZ, YZ = (Z.T @ self.SZ, self.Y.T @ Z) if self.SZ is not None else self.small
            YZK = self.K @ YZ
            C = C + ZSZ - YZK - YZK.T + self.K @ (self.V.T @ self.Y) @ self.K
        if self.low_rank is not None:
            ZL = self.tangent.Z.T @ self.low_rank
            C = C + ZL @ ZL.T
        return 0.5 * (C + C.T)

    def pose_blocks(self) -> np.ndarray:
        """(T, 3, 3) covariance of each knot's pose."""
        Zp = self.tangent.Z[self.lin.poses]  # (T, 3, r)
        C = congruence(Zp, self.W)
        if self.Y is not None:
            ZKY = Zp @ self.K @ np.swapaxes(self.Y[self.lin.poses], 1, 2)
            C = (C + self.chain_blocks - ZKY - np.swapaxes(ZKY, 1, 2)
                 + congruence(Zp, self.K @ (self.V.T @ self.Y) @ self.K))
        if self.low_rank is not None:
            Lp = self.low_rank[self.lin.poses]  # (T, 3, k)
            C = C + Lp @ np.swapaxes(Lp, 1, 2)
        return 0.5 * (C + np.swapaxes(C, 1, 2))


# ------------------------------------------------------------------------------------------
# Dense reference (small problems, tests)
# ------------------------------------------------------------------------------------------


def dense_tangent(lin: Linearization) -> np.ndarray:
    """(n, r) orthonormal basis of {A z = 0, z_fixed = 0} from a dense SVD."""
    f = np.flatnonzero(lin.free)
    Zf = null_space(lin.A.dense()[:, f])
    Z = np.zeros((lin.n, Zf.shape[1]))
    Z[f] = Zf
    return Z


@dataclass
class DenseCovariance:
    """The same covariance from dense matrices: Z from an SVD of A over the free variables,
    x_p the least-norm particular solution. For small problems and as the reference."""

    C: np.ndarray  # (n, n)
    lin: Linearization
    method: str = "dense"

    @classmethod
    def build(cls, lin: Linearization, row_cov: np.ndarray,
              constraint_cov: np.ndarray | None = None,
              Z: np.ndarray | None = None) -> DenseCovariance:
        """``row_cov`` (m, m): Sigma_eps of the weighted residuals; ``constraint_cov``
        (c, c): Sigma_n of the constraints; ``Z``: :func:`dense_tangent` if given."""
        J, A = lin.J.dense(), lin.A.dense()
        f = np.flatnonzero(lin.free)
        Z = dense_tangent(lin) if Z is None else Z
        JZ = J @ Z
        K = reduced_inverse(JZ)
        C = Z @ K @ (JZ.T @ row_cov @ JZ) @ K @ Z.T
        if constraint_cov is not None and np.any(constraint_cov):
            P = np.zeros((lin.n, A.shape[0]))
            P[f] = -np.linalg.pinv(A[:, f])
            Q = np.eye(lin.n) - Z @ K @ JZ.T @ J
            C = C + Q @ P @ constraint_cov @ P.T @ Q.T
        return cls(0.5 * (C + C.T), lin)

    def block(self, idx: np.ndarray) -> np.ndarray:
        idx = np.asarray(idx, dtype=int)
        return self.C[np.ix_(idx, idx)]

    def pose_blocks(self) -> np.ndarray:
        P = self.lin.poses
        return self.C[P[:, :, None], P[:, None, :]]


# ------------------------------------------------------------------------------------------
# Banded (no constraint on the poses: soft motion)
# ------------------------------------------------------------------------------------------


@dataclass
class BandedCovariance:
    """H^-1 for the information H = J^T diag(w) J when it is block tridiagonal over the
    knots' poses and dense on the arrow (shape, globals; coordinates Za that meet the
    gauge): the pose blocks, the arrow block and the pose-arrow blocks, by the Schur
    complement onto the arrow and the block-tridiagonal selected inverse."""

    lin: Linearization
    Za: np.ndarray  # (n, a) basis of the arrow's tangent space (zero on poses)
    arrow_cov: np.ndarray  # (a, a), in Za coordinates
    pose_cov: np.ndarray  # (T, 3, 3)
    cross: np.ndarray  # (T, 3, a) Cov(pose_t, arrow coordinates)
    method: str = "banded"

    @classmethod
    def build(cls, lin: Linearization, w: np.ndarray, Za: np.ndarray) -> BandedCovariance:
        """``w`` (m,): the weight of each residual row (1 / its variance); fixed pose
        components have no variance."""
        T = len(lin.poses)
        knot, comp = lin.knot_of()
        J = lin.J
        Jp = lin.pose_part("J")
        r, c, v = Jp.row, Jp.col, Jp.val
        # pose-pose blocks: per row, the outer product of its pose entries
        a, b = np.nonzero(r[:, None] == r[None, :]) if len(r) < 2000 else same_row_pairs(r)
        dk = knot[c[b]] - knot[c[a]]
        if np.any(np.abs(dk) > 1):
            raise ValueError("the information couples poses that are not consecutive")
        prod = v[a] * v[b] * w[r[a]]
        diag = np.zeros((T, 3, 3))
        off = np.zeros((max(T - 1, 0), 3, 3))
        d0, up = dk == 0, dk == 1
        np.add.at(diag, (knot[c[a[d0]]], comp[c[a[d0]]], comp[c[b[d0]]]), prod[d0])
        np.add.at(off, (knot[c[a[up]]], comp[c[a[up]]], comp[c[b[up]]]), prod[up])
        fixed = ~lin.free[lin.poses]
        ft, fc = np.nonzero(fixed)
        diag[ft, fc, fc] = 1.0  # a fixed component: decoupled (its variance is set to 0)
        HZa = J.tdot(w[:, None] * J.dot(Za))  # (n, a)
        Hpa = HZa[lin.poses]
        Hpa[fixed] = 0.0
        Sd, solve = block_tridiagonal_inverse(diag, off)
        Wm = solve(Hpa)  # H_pp^-1 H_pa
        arrow_cov = np.linalg.inv(Za.T @ HZa - _inner(Hpa, Wm))
        cross = -Wm @ arrow_cov
        pose_cov = Sd + congruence(Wm, arrow_cov)
        pose_cov = np.where(fixed[:, :, None] | fixed[:, None, :], 0.0, pose_cov)
        cross[fixed] = 0.0
        return cls(lin, Za, arrow_cov, pose_cov, cross)

    def block(self, idx: np.ndarray) -> np.ndarray:
        """Covariance of variables in the arrow and at most one knot."""
        idx = np.asarray(idx, dtype=int)
        knot, comp = self.lin.knot_of()
        at = knot[idx]
        if len(set(at[at >= 0].tolist())) > 1:
            raise NotImplementedError("banded covariance: blocks of one knot and the arrow")
        Zi = self.Za[idx]
        C = Zi @ self.arrow_cov @ Zi.T
        p = np.flatnonzero(at >= 0)
        if len(p):
            t, c = int(at[p[0]]), comp[idx[p]]
            X = self.cross[t][c] @ Zi.T  # (len p, k)
            C[p, :] += X
            C[:, p] += X.T
            C[np.ix_(p, p)] = self.pose_cov[t][np.ix_(c, c)]
        return C

    def pose_blocks(self) -> np.ndarray:
        return self.pose_cov
