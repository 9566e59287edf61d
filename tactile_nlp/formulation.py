"""The symbolic NLP of tactile shape and pose recovery (paper section III), in CasADi.

Decision variables x and parameters p are laid out by :mod:`tactile_nlp.layout`; the
residual terms (D, G, K, L, S and the centroid gauge) are the objects of
:mod:`tactile_nlp.terms`, evaluated and differentiated by :mod:`tactile_nlp.assembly`.
The cost is the sum of squares of the weighted cost rows (eq. 1); the constraints g = 0
are the constraint terms in registry order. With ``motion='hard'`` K and L become
equality constraints ``q_{j+1} = prediction(q_j)`` (the linear part when alpha_K > 0, the
angular part when alpha_L > 0) and leave the cost.

Gauge: the object frame is pinned to the estimated polygon: its area centroid is the
origin (the centroid term, two equality constraints), and, when both shape and poses are
estimated, theta of the first knot is fixed at its initial value (a bound, set by
:func:`start_point`). The motion model therefore sees poses of the centroid, as the
limit-surface model requires.

Everything that can change without rebuilding is a parameter (data, weights, softmin
temperature, mu_c): one built NLP serves any log of the same structure.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from tactile_nlp.assembly import Symbols, evaluate, group_terms, jacobian_blocks
from tactile_nlp.contact_log import ContactLog
from tactile_nlp.layout import STEP_FIELDS, Layout, Structure
from tactile_nlp.mechanics import limit_surface_c, step_normal
from tactile_nlp.terms import TERMS, Term, parameter_fields, weight_keys, weights_of

__all__ = ["Layout", "Structure", "TactileData", "TactileNLP", "build", "pack_parameters",
           "parameter_values", "prepare_data", "start_point"]


@dataclass
class TactileData:
    """Numerical inputs of the NLP prepared from a contact log."""

    knots: np.ndarray  # (T,) indices of the kept raw samples
    contact: np.ndarray  # (T, 2) observed contact points at the knots, world, mm
    normal: np.ndarray  # (T, 2) observed unit normals at the knots
    steps: np.ndarray  # (T-1, k, 6) raw steps per interval (zero-padded)
    motion_intervals: tuple[int, ...]  # intervals whose motion is predicted (no contact gap)
    # (T-1, m, 5) probe samples of the free-space term (terms.FREE), or None: unused
    free_space: np.ndarray | None = None
    size_prior_mm: float | None = None  # the size term's prior (terms.SIZE): partial logs

    @property
    def n_knots(self) -> int:
        return len(self.knots)


def prepare_data(
    log: ContactLog,
    subsample: int,
    prediction: str = "integrated",
    max_gap: float | None = None,
) -> TactileData:
    """Knots every ``subsample`` rows from row 0, and the raw steps between them (rows after
    the last knot are not used: 10,000 rows / 25 give knots 0, 25, ..., 9975).

    ``integrated`` keeps every raw step of an interval, each with its mid-step normal
    (:func:`~tactile_nlp.mechanics.step_normal`, as the simulator); ``single`` collapses the
    interval to one step (first contact, whole probe displacement), the paper's prediction. An
    interval whose raw samples are further apart in ``t`` than ``max_gap`` (default: 1.5 x the
    median spacing) crosses a contact loss: it gets no motion term.
    """
    n = len(log)
    knots = np.arange(0, n, subsample)  # 10,000 rows / 25 -> T = 400, as in the paper
    if len(knots) < 2:
        raise ValueError(f"a log of {n} rows subsampled by {subsample} leaves fewer than 2 knots")
    dt = np.diff(log.t)
    gap_limit = 1.5 * float(np.median(dt)) if max_gap is None else max_gap
    k = 1 if prediction == "single" else int(np.max(np.diff(knots)))
    steps = np.zeros((len(knots) - 1, k, STEP_FIELDS))
    active = []
    for j, (a, b) in enumerate(zip(knots[:-1], knots[1:])):
        if np.all(dt[a:b] <= gap_limit):
            active.append(j)
        if prediction == "single":
            steps[j, 0, :4] = np.r_[log.contact[a], log.normal[a]]
            steps[j, 0, 4:] = log.probe[b] - log.probe[a]
        else:
            m = b - a
            steps[j, :m, 0:2] = log.contact[a:b]
            steps[j, :m, 2:4] = step_normal(log.normal[a:b], log.normal[a + 1 : b + 1])
            steps[j, :m, 4:6] = log.probe[a + 1 : b + 1] - log.probe[a:b]
            # padding: zero probe displacement, any normal: predicts no motion
            steps[j, m:, 2] = 1.0
    return TactileData(
        knots=knots,
        contact=log.contact[knots].copy(),
        normal=log.normal[knots].copy(),
        steps=steps,
        motion_intervals=tuple(active),
    )


@dataclass
class TactileNLP:
    """The built NLP: CasADi expressions plus everything a solver needs."""

    structure: Structure
    layout: Layout
    x: ca.MX
    p: ca.MX
    f: ca.MX
    g: ca.MX
    lbg: np.ndarray
    ubg: np.ndarray
    residuals: ca.MX  # r(x, p), cost = sum r^2
    residual_blocks: dict[str, slice]  # where each cost term sits in residuals
    hess_lag: ca.Function | None  # Gauss-Newton Hessian of the Lagrangian, if chosen
    c_expr: ca.MX  # the limit-surface constant the motion model uses
    residual_jacobian: ca.MX | None = None  # d residuals / dx, assembled from mapped SX blocks
    jac_g: ca.Function | None = None  # (x, p) -> (g, jac_g_x), from the same blocks
    grad_f: ca.Function | None = None  # (x, p) -> (f, grad_f_x) = 2 J^T r
    # (x, p) -> (f, grad_f_x, g, jac_g_x, triu(2 J^T J) or an empty matrix): every
    # derivative IPOPT asks for at an iterate, from one evaluation of the mapped Jacobians
    derivatives: ca.Function | None = None
    # the (grad_f, jac_g, hess_lag) that ``derivatives`` reproduces: a caller that replaces
    # one of them (e.g. another Hessian) must not be served the built one from the cache
    derivative_sources: tuple = ()
    constraint_blocks: dict[str, slice] | None = None  # where each constraint term sits in g
    terms: tuple[Term, ...] = ()  # the registry the NLP was built from

    def nlp_dict(self) -> dict[str, ca.MX]:
        return {"x": self.x, "p": self.p, "f": self.f, "g": self.g}

    def residual_function(self) -> ca.Function:
        return ca.Function("residuals", [self.x, self.p], [self.residuals], ["x", "p"], ["r"])


def _stack(blocks: list[tuple[str, ca.MX]]) -> tuple[ca.MX, dict[str, slice]]:
    """The blocks one under the other, and where each sits."""
    offsets, start = {}, 0
    for name, b in blocks:
        offsets[name] = slice(start, start + b.shape[0])
        start += b.shape[0]
    return (ca.vertcat(*[b for _, b in blocks]) if blocks else ca.MX(0, 1)), offsets


def build(structure: Structure, terms: tuple[Term, ...] = TERMS) -> TactileNLP:
    """Build the symbolic NLP for a structure; fill in p with ``layout.pack_p`` or
    :func:`pack_parameters`."""
    if structure.n_knots < 2:
        raise ValueError("the NLP needs at least 2 knots")
    layout = Layout.for_structure(structure, parameter_fields(terms), weight_keys(terms))
    x = ca.MX.sym("x", layout.n_x)
    p = ca.MX.sym("p", layout.n_p)
    sym = Symbols(structure, layout, x, p)
    groups = group_terms(structure, terms)
    roles = {t.name: role for g in groups for t, role in g.terms}
    order = [t.name for t in terms if t.name in roles]  # registry order
    plain: dict[str, ca.MX] = {}
    placed: dict[str, tuple[ca.MX, ca.MX]] = {}
    for group in groups:
        plain.update(evaluate(sym, group))
        placed.update(jacobian_blocks(sym, group))
    cost = [n for n in order if roles[n] == "cost"]
    cons = [n for n in order if roles[n] == "constraint"]
    residuals, offsets = _stack([(n, plain[n]) for n in cost])
    g, g_offsets = _stack([(n, plain[n]) for n in cons])
    g = ca.densify(g)  # IPOPT reads g into a dense array (see grad below)
    f = ca.sumsqr(residuals)

    # the derivative functions take the values from their own Jacobian evaluations (same
    # numbers: the SX functions are the same), not from a second evaluation of the model
    r_j = _stack([(n, placed[n][0]) for n in cost])[0]
    g_j = ca.densify(_stack([(n, placed[n][0]) for n in cons])[0])
    JT = _hstack(layout.n_x, [placed[n][1] for n in cost])
    JgT = _hstack(layout.n_x, [placed[n][1] for n in cons])
    J, Jg = JT.T, JgT.T
    # dense: a variable that does not enter f (a free c with hard motion) is a structural
    # zero of the gradient, and IPOPT's dense gradient array would keep garbage there
    f_j, grad = ca.sumsqr(r_j), ca.densify(2 * ca.mtimes(JT, r_j))
    jac_g = ca.Function("nlp_jac_g", [x, p], [g_j, Jg], ["x", "p"], ["g", "jac_g_x"])
    grad_f = ca.Function("nlp_grad_f", [x, p], [f_j, grad], ["x", "p"], ["f", "grad_f_x"])
    hess_lag = None
    gn = ca.MX(0, 0)
    if structure.hessian == "gauss-newton":
        lam_f = ca.MX.sym("lam_f")
        lam_g = ca.MX.sym("lam_g", g.shape[0])
        gn = ca.triu(2 * ca.mtimes(JT, J))  # J: the structured Jacobian
        hess_lag = ca.Function(
            "nlp_hess_l", [x, p, lam_f, lam_g], [lam_f * gn],
            ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"],
        )
    derivatives = ca.Function("nlp_derivatives", [x, p], [f_j, grad, g_j, Jg, gn],
                              ["x", "p"], ["f", "grad_f", "g", "jac_g", "hess_gn"])
    zeros = np.zeros(g.shape[0])
    return TactileNLP(structure, layout, x, p, f, g, zeros, zeros.copy(), residuals, offsets,
                      hess_lag, sym.global_value("c"), J, jac_g, grad_f, derivatives,
                      (grad_f, jac_g, hess_lag), g_offsets, terms)


def _hstack(n_rows: int, blocks: list[ca.MX]) -> ca.MX:
    return ca.horzcat(*blocks) if blocks else ca.MX(ca.Sparsity(n_rows, 0))


def start_point(
    nlp: TactileNLP,
    mode: str,
    shape: np.ndarray,
    poses: np.ndarray,
    true_shape: np.ndarray | None = None,
    true_poses: np.ndarray | None = None,
    c_start: float | None = None,
    c_bounds_scale: tuple[float, float] = (0.5, 2.0),
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """x0, lbx, ubx of a solve in ``mode`` (PS: shape and poses, P: poses of the known
    ``true_shape``, S: shape at the known ``true_poses`` of the knots).

    What mode P/S knows is fixed (lbx = ubx); in mode PS the gauge fixes theta of the first
    knot at its start value (the centroid gauge is a constraint of the NLP). A free c
    starts at ``c_start`` (default: c of the start shape), inside bounds that are
    ``c_bounds_scale`` times c of the start shape.
    """
    lay = nlp.layout
    lbx = np.full(lay.n_x, -np.inf)
    ubx = np.full(lay.n_x, np.inf)
    if mode in ("P", "S") and (true_shape if mode == "P" else true_poses) is None:
        raise ValueError(f"mode {mode} fixes the true {'shape' if mode == 'P' else 'poses'}: "
                         "give them")
    if mode == "P":
        shape = np.asarray(true_shape, dtype=float).copy()
        lbx[lay.shape_slice] = ubx[lay.shape_slice] = lay.pack_x(shape, poses)[lay.shape_slice]
    if mode == "S":
        poses = np.asarray(true_poses, dtype=float).copy()
        lbx[lay.pose_slice] = ubx[lay.pose_slice] = poses.ravel()
    if mode == "PS":
        i = lay.pose_slice.start + 2  # gauge: theta of the first knot
        lbx[i] = ubx[i] = poses[0, 2]
    c_shape = float(limit_surface_c(shape))
    c0 = c_shape
    if lay.free_c:
        i = lay.global_index("c")
        lo, hi = c_bounds_scale
        lbx[i], ubx[i] = lo * c_shape, hi * c_shape
        if c_start is not None:  # e.g. a free c carried over, inside this stage's bounds
            c0 = float(np.clip(c_start, lbx[i], ubx[i]))
    return lay.pack_x(shape, poses, c0), lbx, ubx


def parameter_values(
    temperature: float, mu_c: float, robust_scale: float = 1.0
) -> dict[str, float]:
    """The scalar parameter fields by name (``layout.pack_p(data, weights, **values)``)."""
    return {"tau": temperature, "mu": mu_c, "robust_scale": robust_scale}


def pack_parameters(layout: Layout, data: TactileData, estimation: Any, mu_c: float) -> np.ndarray:
    """p from the estimation settings (``problem.EstimationSpec``: the weights by the
    registry's keys, the softmin temperature, the robust scale), the friction mu_c the
    estimator uses and the data."""
    values = parameter_values(estimation.softmin.temperature_mm, mu_c, estimation.robust_scale)
    return layout.pack_p(data, weights_of(estimation.weights),
                         **{k: v for k, v in values.items() if k in layout.p_fields})
