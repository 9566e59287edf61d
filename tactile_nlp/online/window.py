"""The window NLP of the moving-horizon tracker: the batch NLP's terms on a window of W
knots, plus an arrival cost, as one parametric problem of fixed size.

The window is built by :func:`tactile_nlp.nlp.formulation.build` from the registry's terms
(tactile_nlp.nlp.terms), not from a copy of the formulation: knot-scope terms (D, G and any
new one) get a per-knot scale, a parameter that is 1 at observed knots and 0 at the
window's not-yet-observed tail (the growing start: until W knots exist the window holds
the knots so far and the tail repeats the last pose, its motion padded with zero probe
displacement, which predicts no motion); and one more term, the arrival cost
``R (z - z_bar)`` on z = (shape, first pose, free global scalars) with R and z_bar
parameters (tactile_nlp.online.arrival makes them). The shape and the free globals (c with
``limit_surface: free``) are window-global variables; the motion model, the gauge (the
centroid constraint) and the hard/soft choice are those of the batch problem.

``x`` and ``p`` are laid out by :mod:`tactile_nlp.nlp.layout` as in the batch (x: shape, W
poses, free globals; p: its fields, in order). :class:`Window` adds what the tracker needs
from the built NLP: where z sits in x, and the dense residual and constraint Jacobians at a
point (the Gauss-Newton information the arrival cost is marginalised from).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from functools import cache

import casadi as ca
import numpy as np

from tactile_nlp.nlp.formulation import TactileData, TactileNLP, build
from tactile_nlp.nlp.layout import GLOBALS, Layout, ParamField, Structure
from tactile_nlp.nlp.terms import FIRST_POSE, GLOBAL, SHAPE, TERMS, GlobalInput, Term
from tactile_nlp.online.arrival import GaussianPrior, marginalize, null_space

ARRIVAL = "arrival"
HOUSEHOLDER_TINY = 1e-250  # squared column norm below which a Householder step is skipped


@dataclass
class WindowData(TactileData):
    """The window's data: the batch's fields for W knots, and the per-knot scale."""

    knot_scale: np.ndarray | None = None  # (W,) 1 observed, 0 not yet observed


KNOT_SCALE = ParamField(
    "knot_scale", "per window knot: 1 observed, 0 not yet observed (the growing start)",
    per="knot", from_data=lambda d: d.knot_scale)


@cache
def _scaled(f: ca.Function) -> ca.Function:
    """f with one more input, a scale multiplying every output (cached: terms sharing f
    still share one evaluation)."""
    args = [ca.SX.sym(f.name_in(i), f.sparsity_in(i)) for i in range(f.n_in())]
    scale = ca.SX.sym("knot_scale")
    outs = [scale * o for o in f.call(args)]
    return ca.Function(f"{f.name()}_scaled", [*args, scale], outs,
                       [f.name_in(i) for i in range(f.n_in())] + ["knot_scale"],
                       [f.name_out(i) for i in range(f.n_out())], {"cse": True})


def scaled_term(t: Term) -> Term:
    """The knot-scope term ``t`` with its rows multiplied by the knot scale."""
    return dataclasses.replace(t, inputs=(*t.inputs, KNOT_SCALE),
                               function=lambda s, f=t.function: _scaled(f(s)))


def free_globals(structure: Structure) -> tuple[str, ...]:
    """The global scalars that are decision variables in this structure (x order)."""
    return tuple(g.name for g in GLOBALS if g.free(structure))


def arrival_size(structure: Structure, shape: bool = True) -> int:
    """Length of z: 2N shape coordinates (``shape``: the outline is estimated), 3 pose
    coordinates, the free globals."""
    return 2 * structure.n_points * shape + 3 + len(free_globals(structure))


@cache
def _arrival_function(n_points: int, n_globals: int, with_shape: bool = True) -> ca.Function:
    k = 2 * n_points * with_shape + 3 + n_globals
    shape, q0 = ca.SX.sym("shape", n_points, 2), ca.SX.sym("q0", 3)
    g = [ca.SX.sym(f"g{i}") for i in range(n_globals)]
    r, offset = ca.SX.sym("R", k, k), ca.SX.sym("offset", k)
    z = ca.vertcat(*([ca.vec(shape)] if with_shape else []), q0, *g)
    head = [shape] if with_shape else []
    return ca.Function("arrival", [*head, q0, *g, r, offset], [ca.mtimes(r, z) - offset],
                       [*(["shape"] if with_shape else []), "q0",
                        *[f"g{i}" for i in range(n_globals)], "R", "offset"], ["arrival"])


def arrival_term(structure: Structure, shape: bool = True) -> Term:
    """The arrival cost ``R z - offset`` (= R (z - mean)), z = (vec shape, first pose, free
    globals): the offset, not the mean, so that an R that informs only some directions
    (a start-up prior) is exact too. ``shape`` False (a known outline, mode P): z = (first
    pose, free globals), the shape being constant."""
    names = free_globals(structure)
    k = arrival_size(structure, shape)
    what = "shape, first pose" if shape else "first pose"
    return Term(
        ARRIVAL, f"arrival cost: R z - R z_bar, z = ({what}, free globals)", GLOBAL,
        k, (*([SHAPE] if shape else []), FIRST_POSE, *[GlobalInput(n) for n in names],
            ParamField("arrival_R", "square-root information of the arrival cost (k x k)",
                       shape=(k, k)),
            ParamField("arrival_offset", "R times the mean of the arrival cost (k)",
                       shape=(k, 1))),
        lambda s: _arrival_function(s.n_points, len(names), shape))


def window_terms(structure: Structure, shape: bool = True) -> tuple[Term, ...]:
    """The registry's terms (knot-scope ones scaled per knot) and the arrival cost."""
    out = [scaled_term(t) if t.scope.per == "knot" else t for t in TERMS]
    return (*out, arrival_term(structure, shape))


@dataclass
class Linearization:
    """A built NLP's residuals and constraints with their dense Jacobians at a point, and
    their structural patterns (which variables each row can reach)."""

    layout: Layout
    function: ca.Function  # (x, p) -> (r, J, g, Jg), dense
    pattern_r: np.ndarray  # (rows of r, n_x) bool
    pattern_g: np.ndarray  # (rows of g, n_x) bool

    @classmethod
    def of(cls, nlp: TactileNLP) -> Linearization:
        jg = nlp.jac_g(nlp.x, nlp.p)[1]
        f = ca.Function("linearization", [nlp.x, nlp.p],
                        [nlp.residuals, ca.densify(nlp.residual_jacobian), nlp.g,
                         ca.densify(jg)], ["x", "p"], ["r", "J", "g", "Jg"])
        return cls(nlp.layout, f, _pattern(nlp.residual_jacobian.sparsity()),
                   _pattern(nlp.jac_g.sparsity_out(1)))

    def at(self, x: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, ...]:
        """r, J, g, Jg at (x, p)."""
        return tuple(np.asarray(v.full()) for v in self.function(x, p))


def _pattern(sp: ca.Sparsity) -> np.ndarray:
    out = np.zeros((sp.size1(), sp.size2()), dtype=bool)
    rows, cols = sp.get_triplet()
    out[rows, cols] = True
    return out


def z_index(layout: Layout, knot: int, shape: bool = True) -> np.ndarray:
    """Indices in x of z = (vec shape unless not ``shape``, pose of knot ``knot``, free
    globals)."""
    pose = layout.pose_slice.start + 3 * knot + np.arange(3)
    globs = [layout.global_index(n) for n in layout.globals]
    return np.r_[np.arange(2 * layout.n_points * shape), pose, globs].astype(int)


def leaving_prior(lin: Linearization, x: np.ndarray, p: np.ndarray, m: int,
                  gauge_weight: float | None = None,
                  axes: tuple[int, ...] = (2,), shape: bool = True) -> GaussianPrior:
    """The arrival cost on z at knot ``m`` when knots 0..m-1 leave the NLP solved at x.

    The leaving rows are those whose pattern reaches a leaving pose (their observations,
    their motion intervals, the old arrival cost); the hard constraints among them are
    kept as constraints of the marginalisation. The knots are marginalised one at a time
    (exact: the rows of knot j reach no earlier knot), so the cost is linear in m.
    ``gauge_weight``: theta of knot 0 was fixed (the batch's gauge): it leaves as a stiff
    row ``gauge_weight (theta_0 - value)`` (``axes``: the pose coordinates x 0, y 1, theta 2
    held so; mode P holds all three of a measured first pose). ``shape`` False: the outline
    is a constant (mode P): z leaves it out and its columns are ignored.
    """
    return _leave(lin, x, p, m, gauge_weight, axes, shape)[0]


def _leave(lin: Linearization, x: np.ndarray, p: np.ndarray, m: int,
           gauge_weight: float | None, axes: tuple[int, ...], shape: bool
           ) -> tuple[GaussianPrior, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`leaving_prior`, and what is left: the rows and constraints not marginalised
    (bool masks), the residual and constraint Jacobians at x."""
    lay = lin.layout
    r, jac, _, jg = lin.at(x, p)
    r = r.ravel()
    free_r = np.ones(len(r), dtype=bool)
    free_g = np.ones(jg.shape[0], dtype=bool)
    prior: GaussianPrior | None = None
    constant = set() if shape else set(range(2 * lay.n_points))
    for j in range(m):
        hidden = lay.pose_slice.start + 3 * j + np.arange(3)
        keep = z_index(lay, j + 1, shape)
        v = np.r_[hidden, keep]
        rows = np.flatnonzero(free_r & lin.pattern_r[:, hidden].any(axis=1))
        crows = np.flatnonzero(free_g & lin.pattern_g[:, hidden].any(axis=1))
        free_r[rows], free_g[crows] = False, False
        reach = lin.pattern_r[rows].any(axis=0) | lin.pattern_g[crows].any(axis=0)
        beyond = sorted(set(np.flatnonzero(reach)) - set(v) - constant)
        if beyond:
            raise ValueError(f"leaving rows of knot {j} reach variables {beyond} beyond "
                             "the kept ones")
        blocks = [(jac[np.ix_(rows, v)], r[rows])]
        if prior is not None:  # the prior so far, on z_j = (shape, q_j, globals)
            at = {int(c): i for i, c in enumerate(v)}
            m_rows = np.zeros((prior.R.shape[0], len(v)))
            m_rows[:, [at[int(c)] for c in z_index(lay, j, shape)]] = prior.R
            blocks.append((m_rows, prior.residual(x[z_index(lay, j, shape)])))
        if gauge_weight is not None and j == 0:
            row = np.zeros((len(axes), len(v)))
            row[np.arange(len(axes)), list(axes)] = gauge_weight
            blocks.append((row, np.zeros(len(axes))))
        step = marginalize(np.vstack([b[0] for b in blocks]),
                           np.concatenate([b[1] for b in blocks]),
                           jg[np.ix_(crows, v)], np.arange(3, len(v)))
        prior = GaussianPrior(step.R, x[keep] + step.mean)
    assert prior is not None, "nothing leaves"
    return prior, free_r, free_g, jac, jg


def last_knot_covariance(lin: Linearization, x: np.ndarray, p: np.ndarray,
                         gauge_weight: float | None = None, axes: tuple[int, ...] = (2,),
                         shape: bool = True) -> np.ndarray:
    """The Gauss-Newton posterior covariance of z = (vec shape unless not ``shape``, the
    window's last pose, free globals) at the window solution x: every other pose
    marginalised (:func:`leaving_prior` through the whole window), the rows left (the last
    knot's observations, the shape prior S) added, on the manifold of the constraints
    left (the centroid gauge). The weights are read as inverse variances (a D weight of 10:
    a contact sd of 0.32 mm); a direction nothing informs gets an infinite variance."""
    lay = lin.layout
    n = lay.n_knots
    prior, free_r, free_g, jac, jg = _leave(lin, x, p, n - 1, gauge_weight, axes, shape)
    keep = z_index(lay, n - 1, shape)
    constant = set() if shape else set(range(2 * lay.n_points))
    rows = np.flatnonzero(free_r & lin.pattern_r.any(axis=1))
    crows = np.flatnonzero(free_g & lin.pattern_g.any(axis=1))
    reach = lin.pattern_r[rows].any(axis=0) | lin.pattern_g[crows].any(axis=0)
    beyond = sorted(set(np.flatnonzero(reach)) - set(keep.tolist()) - constant)
    if beyond:
        raise ValueError(f"rows left reach variables {beyond} beyond the last knot's")
    j = jac[np.ix_(rows, keep)]
    info = prior.information + j.T @ j
    z = null_space(jg[np.ix_(crows, keep)])
    reduced = z.T @ info @ z
    w, v = np.linalg.eigh(0.5 * (reduced + reduced.T))
    informed = w > 1e-12 * max(float(w.max()) if w.size else 0.0, 1.0)
    out = z @ ((v[:, informed] / w[informed]) @ v[:, informed].T) @ z.T
    unknown = np.flatnonzero((np.abs(z @ v[:, ~informed]) > 1e-9).any(axis=1))
    out[unknown, unknown] = np.inf  # along a direction nothing informs
    return out


def householder_r(m: ca.SX, r: ca.SX) -> tuple[ca.SX, ca.SX]:
    """(R, Q^T r)[:k] of the QR factorisation of m (rows x k, rows >= k) by Householder
    reflections, as SX expressions (fixed sizes, code-generable); a zero column stays
    zero."""
    rows, k = m.shape
    a, b = ca.SX(m), ca.SX(r)
    for j in range(k):
        x = a[j:, j]
        norm = ca.sqrt(ca.sumsqr(x))
        alpha = -ca.if_else(x[0] >= 0, 1, -1) * norm
        v = ca.vertcat(x[0] - alpha, x[1:])
        vv = ca.sumsqr(v)
        # a column that is zero to double precision (a softmin weight of 1e-200 on an edge
        # far from the contact) is left as it is: 2 / vv would overflow, and inf * 0 is NaN
        tiny = vv <= HOUSEHOLDER_TINY
        scale = ca.if_else(tiny, 0, 2 / (vv + tiny))
        a[j:, j:] = a[j:, j:] - scale * ca.mtimes(v, ca.mtimes(v.T, a[j:, j:]))
        b[j:] = b[j:] - scale * v * ca.dot(v, b[j:])
    return ca.triu(a[:k, :]), b[:k]


@cache
def _eliminate(n_rows: int, n_cons: int, k: int) -> ca.Function:
    """SX (M, r, A) -> (R, b): the arrival cost ||R dy + b||^2 (+ a constant) on the k
    kept variables left by ||M dv + r||^2 over v = (3 hidden, k kept) with A dv = 0
    (n_cons = 3: the hidden pose is determined by the kept ones, hard motion; 0: it is
    minimised over, soft motion)."""
    m, r = ca.SX.sym("M", n_rows, 3 + k), ca.SX.sym("r", n_rows)
    a = ca.SX.sym("A", n_cons, 3 + k)
    mh, my = m[:, :3], m[:, 3:]
    if n_cons == 3:  # dq = -A_h^-1 A_y dy
        m_eff, r_eff = my - ca.mtimes(mh, ca.solve(a[:, :3], a[:, 3:])), r
    else:  # project out what the hidden pose can absorb
        q, _ = _householder_q(mh)
        m_eff = my - ca.mtimes(q, ca.mtimes(q.T, my))
        r_eff = r - ca.mtimes(q, ca.mtimes(q.T, r))
    if n_rows < k:
        m_eff = ca.vertcat(m_eff, ca.SX(k - n_rows, k))
        r_eff = ca.vertcat(r_eff, ca.SX(k - n_rows, 1))
    rr, b = householder_r(m_eff, r_eff)
    return ca.Function("eliminate", [m, r, a], [rr, b], ["M", "r", "A"], ["R", "b"])


def _householder_q(m: ca.SX) -> tuple[ca.SX, ca.SX]:
    """Orthonormal columns spanning m's columns (rows x c, full column rank), via
    Gram-Schmidt twice (enough for the 3 hidden pose columns)."""
    cols = []
    for j in range(m.shape[1]):
        v = m[:, j]
        for _ in range(2):
            for c in cols:
                v = v - c * ca.dot(c, v)
        cols.append(v / ca.sqrt(ca.sumsqr(v)))
    return ca.horzcat(*cols), ca.SX(0)


def shift_function(window: Window) -> ca.Function:
    """(x, p, gauge) -> (R, offset): the arrival cost of the window's next position when its
    first knot leaves: :func:`leaving_prior` with m = 1 as one CasADi Function (the
    elimination and QR in SX, code-generable), for hard motion (both K and L constrained)
    or soft motion. ``gauge``: the weight of the row on theta of the first knot (0: none)."""
    nlp, lin = window.nlp, window.linearization
    lay = nlp.layout
    hidden = lay.pose_slice.start + np.arange(3)
    keep = z_index(lay, 1, window.shape_in_prior)
    constant = set() if window.shape_in_prior else set(range(2 * lay.n_points))
    v = np.r_[hidden, keep].tolist()
    rows = np.flatnonzero(lin.pattern_r[:, hidden].any(axis=1)).tolist()
    crows = np.flatnonzero(lin.pattern_g[:, hidden].any(axis=1)).tolist()
    reach = lin.pattern_r[rows].any(axis=0) | lin.pattern_g[crows].any(axis=0)
    if set(np.flatnonzero(reach)) - set(v) - constant or len(crows) not in (0, 3):
        raise ValueError("the window's first knot is not separable as a hard (3 constraints) "
                         "or soft (none) motion knot")
    e = np.zeros((1, len(v)))
    e[0, 2] = 1.0
    if window.shape_in_prior:
        x, p, gauge = nlp.x, nlp.p, ca.MX.sym("gauge")
        jr, res = nlp.residual_jacobian[rows, v], nlp.residuals[rows]
        jg = nlp.jac_g(nlp.x, nlp.p)[1][crows, v]
    else:  # a known outline: only the leaving rows, differentiated in the kept columns, as
        # one flat SX graph (the MX Jacobian formed every row and the outline's columns:
        # 4-11 ms an update on a 99-vertex outline, most of the update)
        x, p = ca.SX.sym("x", lay.n_x), ca.SX.sym("p", lay.n_p)
        gauge = ca.SX.sym("gauge")
        res = nlp.residual_function().expand()(x, p)[rows]
        jr = ca.jacobian(res, x[v])
        g = ca.Function("g", [nlp.x, nlp.p], [nlp.g]).expand()(x, p)
        jg = ca.jacobian(g[crows], x[v]) if crows else ca.SX(0, len(v))
    m = ca.vertcat(jr, gauge * ca.DM(e))
    r = ca.vertcat(res, 0)
    rr, b = _eliminate(len(rows) + 1, len(crows), len(keep))(m, r, jg)
    rr = ca.densify(rr)
    return ca.Function("window_shift", [x, p, gauge],
                       [rr, ca.mtimes(rr, x[keep.tolist()]) - b],
                       ["x", "p", "gauge"], ["R", "offset"])


@dataclass
class Window:
    """A built window NLP and its linearization."""

    nlp: TactileNLP
    linearization: Linearization
    shape_in_prior: bool = True  # z holds the shape (False: a known outline, mode P)
    # functions built from this window once, by name (tactile_nlp.online.window_solvers)
    functions: dict[str, ca.Function] = dataclasses.field(default_factory=dict)

    @property
    def structure(self) -> Structure:
        return self.nlp.structure

    @property
    def n_knots(self) -> int:
        return self.nlp.structure.n_knots


def build_window(structure: Structure, shape_in_prior: bool = True) -> Window:
    """The window NLP for a structure with ``n_knots`` = W (see the module docstring);
    ``shape_in_prior`` False: the outline is known (mode P), the arrival cost leaves it out."""
    nlp = build(structure, window_terms(structure, shape_in_prior))
    return Window(nlp, Linearization.of(nlp), shape_in_prior)
