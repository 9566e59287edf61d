"""The symbolic NLP of tactile shape and pose recovery (paper section III), in CasADi.

Decision variables x and parameters p are laid out by :mod:`tactile_nlp.nlp.layout`; the
residual terms (D, G, K, L, S and the centroid gauge) are the objects of
:mod:`tactile_nlp.nlp.terms`, evaluated and differentiated by :mod:`tactile_nlp.nlp.assembly`.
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
temperature, mu_c when known): one built NLP serves any log of the same structure.

The data come through the log's time line (:mod:`tactile_nlp.data.timeline`,
:func:`prepare_data`): knots are rows in contact; a dropout is bridged by the motion model,
a loss holds the object still, a gap cuts its interval (the weak ``gap`` prior ties the two
poses instead); every knot interval keeps a relation to its neighbours.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import casadi as ca
import numpy as np

from tactile_nlp.data.contact_log import ContactLog
from tactile_nlp.data.timeline import IntervalKind, Timeline, classify
from tactile_nlp.model.mechanics import limit_surface_c, step_normal
from tactile_nlp.nlp.assembly import Group, Symbols, evaluate, group_terms, jacobian_blocks
from tactile_nlp.nlp.item_blocks import ItemBlocks
from tactile_nlp.nlp.layout import STEP_FIELDS, Layout, Structure
from tactile_nlp.nlp.terms import TERMS, Term, parameter_fields, weight_keys, weights_of

__all__ = ["GlobalBounds", "Layout", "Structure", "TactileData", "TactileNLP", "build",
           "force_directions", "pack_parameters", "parameter_values", "prepare_data",
           "probe_data", "raw_steps", "start_point"]


@dataclass
class TactileData:
    """Numerical inputs of the NLP prepared from a contact log and its time line."""

    knots: np.ndarray  # (T,) row indices of the knots (rows in contact)
    contact: np.ndarray  # (T, 2) observed contact points at the knots, world, mm
    normal: np.ndarray  # (T, 2) observed unit normals at the knots
    steps: np.ndarray  # (T-1, k, 6) raw steps per interval (zero-padded)
    motion_intervals: tuple[int, ...]  # intervals with a motion relation (all but the cut)
    cut_intervals: tuple[int, ...] = ()  # intervals across a gap: the gap prior only
    travel: np.ndarray | None = None  # (T-1,) probe travel per interval, mm (gap prior bound)
    bridged_intervals: tuple[int, ...] = ()  # intervals whose motion bridges a dropout
    held_intervals: tuple[int, ...] = ()  # intervals holding the object still over a loss
    timeline: Timeline | None = None  # the log's time line (tactile_nlp.data.timeline)
    # (T-1, m, 5) probe samples of the free-space term (terms.FREE), or None: unused
    free_space: np.ndarray | None = None
    size_prior_mm: float | None = None  # the size term's prior (terms.SIZE): partial logs
    # the scale of the motion rows' down-weighting where the probe's speed changes
    # (terms.MOTION_SCALE, nlp.motion_weight; None: every interval weighted alike)
    motion_accel_scale: float | None = None
    # the factor on the motion rows where the probe stands still (terms.MOTION_SCALE,
    # nlp.motion_weight; None: none)
    motion_still_scale: float | None = None

    def __post_init__(self) -> None:
        if self.travel is None:
            self.travel = np.zeros(len(self.knots) - 1)

    @property
    def n_knots(self) -> int:
        return len(self.knots)

    def segments(self) -> list[tuple[int, int]]:
        """(first, last) knots of each run tied together by motion relations (a cut
        interval ends one)."""
        cuts = sorted(self.cut_intervals)
        starts = [0] + [j + 1 for j in cuts]
        ends = cuts + [self.n_knots - 1]
        return list(zip(starts, ends))


def _lerp_rows(a: np.ndarray, b: np.ndarray, f: np.ndarray) -> np.ndarray:
    return a[None, :] + f[:, None] * (b - a)[None, :]


def _bridge(log: ContactLog, tl: Timeline, lattice: np.ndarray, i: int) -> np.ndarray:
    """The sub-steps (m, 6) of raw interval ``i`` inside a dropout: one per sample period;
    contact and normal interpolated between the contacts on either side (by sample time;
    the normal at mid-step, as :func:`step_normal` does for a seen step), the probe's
    measured displacement split evenly over the periods of absent rows."""
    rows = np.flatnonzero(log.in_contact)
    a = int(rows[np.searchsorted(rows, i, side="right") - 1])
    b = int(rows[np.searchsorted(rows, i + 1, side="left")])
    m = int(tl.periods[i])
    u = lattice[i] + np.arange(m, dtype=float)
    span = float(lattice[b] - lattice[a])
    contact = _lerp_rows(log.contact[a], log.contact[b], (u - lattice[a]) / span)
    normal = _lerp_rows(log.normal[a], log.normal[b], (u + 0.5 - lattice[a]) / span)
    length = np.hypot(normal[:, 0], normal[:, 1])
    normal = np.where(length[:, None] > 1e-9, normal / np.maximum(length, 1e-300)[:, None],
                      log.normal[a][None, :])
    dp = np.repeat(((log.probe[i + 1] - log.probe[i]) / m)[None, :], m, axis=0)
    return np.column_stack([contact, normal, dp])


def raw_steps(log: ContactLog, tl: Timeline) -> tuple[np.ndarray, np.ndarray]:
    """Every raw step the motion model integrates, (M, 6) (contact, step normal, probe
    displacement), and the raw interval each comes from (M,), in time order.

    A contact interval is one step (its contact, the bisector of its two normals, the probe
    step); a dropout is bridged (:func:`_bridge`); a loss and a gap have no steps (nothing
    pushes: the object holds still; across a gap the interval is cut instead)."""
    c = np.flatnonzero(tl.kinds == IntervalKind.CONTACT)
    parts = [np.column_stack([log.contact[c], step_normal(log.normal[c], log.normal[c + 1]),
                              log.probe[c + 1] - log.probe[c]])]
    source = [c]
    lattice = np.concatenate([[0], np.cumsum(tl.periods)])
    for i in np.flatnonzero(tl.kinds == IntervalKind.DROPOUT).tolist():
        parts.append(_bridge(log, tl, lattice, i))
        source.append(np.full(len(parts[-1]), i))
    steps, src = np.concatenate(parts), np.concatenate(source)
    order = np.argsort(src, kind="stable")
    return steps[order], src[order]


def _interval_travel(log: ContactLog, tl: Timeline, knots: np.ndarray) -> np.ndarray:
    """(T-1,) the probe's travel over each knot interval, mm: its path through the rows, and
    across an interval without rows the larger of the straight line and the median probe
    speed over the missing periods (the probe's path there is not known)."""
    step = np.hypot(*np.diff(log.probe, axis=0).T)
    seen = tl.kinds == IntervalKind.CONTACT
    speed = float(np.median(step[seen])) if seen.any() else 0.0
    per = np.where(tl.periods > 1, np.maximum(step, speed * tl.periods), step)
    cum = np.concatenate([[0.0], np.cumsum(per)])
    return cum[knots[1:]] - cum[knots[:-1]]


def _intervals_with(kind: IntervalKind, tl: Timeline, knots: np.ndarray) -> tuple[int, ...]:
    raw = np.flatnonzero(tl.kinds == kind)
    j = np.searchsorted(knots, raw, side="right") - 1
    j = j[(j >= 0) & (j < len(knots) - 1)]
    return tuple(int(v) for v in np.unique(j))


def prepare_data(
    log: ContactLog,
    subsample: int,
    prediction: str = "integrated",
    timeline: Timeline | None = None,
) -> TactileData:
    """Knots every ``subsample`` rows in contact from the first one, and the raw steps
    between them (rows after the last knot are not used: 10,000 rows / 25 give knots 0,
    25, ..., 9975), read through the log's time line (default: :func:`classify` with its
    defaults).

    ``integrated`` keeps every raw step of an interval (:func:`raw_steps`: seen steps with
    their mid-step normal, as the simulator; dropouts bridged; nothing across a loss, the
    object held still); ``single`` collapses the interval to one step (first contact, the
    probe's displacement over the steps that push), the paper's prediction. An interval
    across a gap (rows missing for longer than a dropout) is cut: no motion term, only the
    weak gap prior (the object moved no further than the probe travelled).
    """
    tl = classify(log) if timeline is None else timeline
    rows = np.flatnonzero(log.in_contact)
    knots = rows[::subsample]  # 10,000 rows / 25 -> T = 400, as in the paper
    if len(knots) < 2:
        raise ValueError(f"a log of {len(rows)} rows in contact subsampled by {subsample} "
                         "leaves fewer than 2 knots")
    cut = _intervals_with(IntervalKind.GAP, tl, knots)
    steps_all, src = raw_steps(log, tl)
    j = np.searchsorted(knots, src, side="right") - 1
    use = (j >= 0) & (j < len(knots) - 1) & ~np.isin(j, cut)
    steps_all, j = steps_all[use], j[use]
    counts = np.bincount(j, minlength=len(knots) - 1)
    if prediction == "single":
        steps = np.zeros((len(knots) - 1, 1, STEP_FIELDS))
        steps[:, 0, 2] = 1.0
        steps[:, 0, :4] = np.column_stack([log.contact[knots[:-1]], log.normal[knots[:-1]]])
        held = np.zeros((len(log), 2))  # probe displacement over each raw interval that
        loss = np.flatnonzero(tl.kinds == IntervalKind.LOSS)  # does not push (a loss)
        held[loss] = log.probe[loss + 1] - log.probe[loss]
        cum = np.concatenate([np.zeros((1, 2)), np.cumsum(held, axis=0)])
        steps[:, 0, 4:] = (log.probe[knots[1:]] - log.probe[knots[:-1]]
                           - (cum[knots[1:]] - cum[knots[:-1]]))
        steps[list(cut), 0, 4:] = 0.0
    else:
        k = max(1, int(counts.max()))
        steps = np.zeros((len(knots) - 1, k, STEP_FIELDS))
        steps[:, :, 2] = 1.0  # padding: zero probe displacement, any normal: no motion
        first = np.concatenate([[0], np.cumsum(counts)[:-1]])
        steps[j, np.arange(len(j)) - first[j]] = steps_all
    return TactileData(
        knots=knots,
        contact=log.contact[knots].copy(),
        normal=log.normal[knots].copy(),
        steps=steps,
        motion_intervals=tuple(i for i in range(len(knots) - 1) if i not in set(cut)),
        cut_intervals=cut,
        travel=_interval_travel(log, tl, knots),
        bridged_intervals=_intervals_with(IntervalKind.DROPOUT, tl, knots),
        held_intervals=_intervals_with(IntervalKind.LOSS, tl, knots),
        timeline=tl,
    )


def merge_substeps(data: TactileData, max_substeps: int | None) -> TactileData:
    """``data`` with each interval's integrated motion over fewer sub-steps: runs of
    k // max_substeps consecutive raw steps (k: the most raw steps an interval has) merged
    into one, their probe displacements summed, at the contact and normal of the run's
    middle moving step (a midpoint rule; a run without a moving step stays padding), so an
    interval keeps fewer than 2 x max_substeps sub-steps. Unchanged where k is below
    2 x max_substeps (a run would be one raw step), or ``max_substeps`` is None.

    What for: a coarse stage of a finely sampled log (100,000 rows on 400 knots: 250 raw
    steps an interval) costs as much per iteration as the whole log; merged to 25 sub-steps
    it costs what the 10,000-row log's coarse stage costs, with sub-steps as long as that
    log's raw steps."""
    steps = data.steps
    n, k, f = steps.shape
    g = 1 if max_substeps is None else k // max_substeps  # raw steps a sub-step
    if g < 2:  # not halving the resolution for a few raw steps over (the engine's triangle
        return data  # at 26 raw steps an interval, merged in pairs: its coarse stage failed)
    k2 = -(-k // g)
    pad = np.zeros((n, k2 * g - k, f))
    pad[:, :, 2] = 1.0  # the padding of prepare_data: zero displacement, any normal
    runs = np.concatenate([steps, pad], axis=1).reshape(n, k2, g, f)
    moving = np.hypot(runs[..., 4], runs[..., 5]) > 0  # (n, k2, g)
    count = moving.sum(axis=2)
    rank = np.cumsum(moving, axis=2)  # 1-based rank of each moving step in its run
    mid = np.argmax(moving & (rank == ((count - 1) // 2 + 1)[..., None]), axis=2)
    out = np.take_along_axis(runs, mid[..., None, None], axis=2)[:, :, 0].copy()
    out[..., 4:6] = runs[..., 4:6].sum(axis=2)
    idle = count == 0
    out[idle] = 0.0
    out[idle, 2] = 1.0
    return replace(data, steps=out)


def force_directions(log: ContactLog) -> np.ndarray:
    """(R, 2) the unit force direction per row (object -> probe) where the log has a force,
    else (no force column, or |F| = 0 at the row) the log's normal: what measures the
    normal through the friction cone with contacts from the probe."""
    normal = np.nan_to_num(np.asarray(log.normal, dtype=float))
    if log.force is None:
        return normal
    f = np.asarray(log.force, dtype=float)
    mag = np.hypot(f[:, 0], f[:, 1])
    ok = np.isfinite(mag) & (mag > 0)
    out = normal.copy()
    out[ok] = f[ok] / mag[ok, None]
    return out


def probe_data(log: ContactLog, subsample: int, prediction: str = "integrated",
               timeline: Timeline | None = None, direction: str = "force") -> TactileData:
    """The data of an NLP with contacts from the probe (``Structure.probe_contacts``): as
    :func:`prepare_data`, with the probe centre in place of the contact (OBS and the raw
    steps' first two fields) and the force direction (:func:`force_directions`) in place of
    the normal. No contact point of the log enters; its normal only with ``direction``
    "normal" (``estimation.cone_direction``: the cone term measures the log's normals,
    e.g. from the sensor's torque, instead of the force direction)."""
    if direction not in ("force", "normal"):
        raise ValueError(f"direction: expected force or normal, got {direction!r}")
    measured = (force_directions(log) if direction == "force"
                else np.nan_to_num(np.asarray(log.normal, dtype=float)))
    return prepare_data(replace(log, contact=np.asarray(log.probe, dtype=float).copy(),
                                normal=measured), subsample, prediction, timeline)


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

    def residual_values(self, x: np.ndarray, p: np.ndarray) -> np.ndarray:
        """The weighted residuals r(x, p) as numbers (cost = |r|^2)."""
        return np.asarray(self.residual_function()(x, p), dtype=float).ravel()


def _stack(rows: dict[str, slice], parts: dict[str, ca.MX]) -> ca.MX:
    """Each term's ``parts`` block one under the other, where ``rows`` places it (a block
    of another height is a bug of the term's function or of :func:`term_blocks`)."""
    for name, at in rows.items():
        if parts[name].shape[0] != at.stop - at.start:
            raise AssertionError(f"term {name}: {parts[name].shape[0]} rows, "
                                 f"{at.stop - at.start} placed")
    return ca.vertcat(*[parts[n] for n in rows]) if rows else ca.MX(0, 1)


def build(structure: Structure, terms: tuple[Term, ...] = TERMS,
          symbols: tuple[ca.MX, ca.MX] | None = None) -> TactileNLP:
    """Build the symbolic NLP for a structure; fill in p with ``layout.pack_p`` or
    :func:`pack_parameters`. ``symbols``: the (x, p) symbols to build on (default: new)."""
    if structure.n_knots < 2:
        raise ValueError("the NLP needs at least 2 knots")
    layout = Layout.for_structure(structure, parameter_fields(terms), weight_keys(terms))
    x, p = symbols if symbols is not None else (ca.MX.sym("x", layout.n_x),
                                                 ca.MX.sym("p", layout.n_p))
    sym = Symbols(structure, layout, x, p)
    groups = group_terms(structure, terms)
    offsets, g_offsets = _blocks(groups, terms)  # the rows' one layout (the lazy NLP's too)
    plain: dict[str, ca.MX] = {}
    placed: dict[str, tuple[ca.MX, ca.MX]] = {}
    for group in groups:
        plain.update(evaluate(sym, group))
        placed.update(jacobian_blocks(sym, group))
    cost, cons = list(offsets), list(g_offsets)
    residuals = _stack(offsets, plain)
    g = ca.densify(_stack(g_offsets, plain))  # IPOPT reads g into a dense array (see grad)
    f = ca.sumsqr(residuals)

    # the derivative functions take the values from their own Jacobian evaluations (same
    # numbers: the SX functions are the same), not from a second evaluation of the model
    values = {n: v for n, (v, _) in placed.items()}
    r_j = _stack(offsets, values)
    g_j = ca.densify(_stack(g_offsets, values))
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


def term_blocks(structure: Structure, terms: tuple[Term, ...] = TERMS
                ) -> tuple[dict[str, slice], dict[str, slice]]:
    """Where each cost term sits in the residuals and each constraint term in g (the
    ``residual_blocks`` and ``constraint_blocks`` of :func:`build`), from the term
    functions' sizes alone: registry order, item-major."""
    return _blocks(group_terms(structure, terms), terms)


def _blocks(groups: list[Group], terms: tuple[Term, ...]
            ) -> tuple[dict[str, slice], dict[str, slice]]:
    """:func:`term_blocks` of the ``groups`` (:func:`tactile_nlp.nlp.assembly.group_terms`)."""
    rows: dict[str, tuple[str, int]] = {}
    for g in groups:
        n = len(g.items)
        for t, role in g.terms:
            rows[t.name] = (role, n * g.function.numel_out(t.output))
    out: tuple[dict[str, slice], dict[str, slice]] = ({}, {})
    starts = [0, 0]
    for t in terms:
        if t.name in rows:
            role, m = rows[t.name]
            k = 0 if role == "cost" else 1
            out[k][t.name] = slice(starts[k], starts[k] + m)
            starts[k] += m
    return out


class LazyNLP:
    """A :class:`TactileNLP` whose symbolic graph is built on first use.

    The structured solver and what follows it (the plausibility checks, the posterior
    covariance through :mod:`tactile_nlp.nlp.item_blocks`) need only the structure, the
    layout, the terms and where each term's rows sit; at T = 100,000 the graph takes about
    0.8 GB and 13 s to build. Any other attribute (``f``, ``g``, ``jac_g``...: IPOPT as the
    fallback, a caller that wants the expressions) builds the NLP then, on the same x and p
    symbols, and is served from it; ``is_built`` says whether that happened."""

    def __init__(self, structure: Structure, terms: tuple[Term, ...] = TERMS) -> None:
        if structure.n_knots < 2:
            raise ValueError("the NLP needs at least 2 knots")
        self.structure, self.terms = structure, terms
        self.layout = Layout.for_structure(structure, parameter_fields(terms),
                                           weight_keys(terms))
        self.x = ca.MX.sym("x", self.layout.n_x)
        self.p = ca.MX.sym("p", self.layout.n_p)
        self.residual_blocks, self.constraint_blocks = term_blocks(structure, terms)
        n_g = sum(b.stop - b.start for b in self.constraint_blocks.values())
        self.lbg, self.ubg = np.zeros(n_g), np.zeros(n_g)
        self._built: TactileNLP | None = None
        self._items: dict[bool, ItemBlocks] = {}

    @property
    def is_built(self) -> bool:
        return self._built is not None

    def built(self) -> TactileNLP:
        """The full symbolic NLP (built now if it was not)."""
        if self._built is None:
            self._built = build(self.structure, self.terms, (self.x, self.p))
        return self._built

    def __getattr__(self, name: str) -> Any:
        if name.startswith("__") or name in ("_built", "_items"):
            raise AttributeError(name)
        return getattr(self.built(), name)

    def item_blocks(self, compile_c: bool = False) -> ItemBlocks:
        """The terms' per-item numeric evaluation (one per choice of ``compile_c``)."""
        key = bool(compile_c)
        if key not in self._items:
            self._items[key] = ItemBlocks(self.structure, self.terms, compile_c=key)
        return self._items[key]

    def _evaluated(self, x: np.ndarray, p: np.ndarray, jacobians: bool) -> dict[str, Any]:
        ib = self._items.get(True) or self.item_blocks(False)
        return {b.name: b for b in ib.evaluate(x, p, jacobians=jacobians)}

    def evaluated_blocks(self, x: np.ndarray, p: np.ndarray) -> dict[str, Any]:
        """Every term's rows and item Jacobians at (x, p) (:class:`~tactile_nlp.nlp.
        item_blocks.TermBlocks` by term name), from the item blocks."""
        return self._evaluated(x, p, True)

    def residual_values(self, x: np.ndarray, p: np.ndarray) -> np.ndarray:
        """The weighted residuals r(x, p), from the item blocks (the graph is not built)."""
        if self._built is not None:
            return self._built.residual_values(x, p)
        blocks = self._evaluated(x, p, False)
        return _stacked_rows(blocks, self.residual_blocks)

    def linearization(self, x: np.ndarray, p: np.ndarray
                      ) -> tuple[np.ndarray, tuple, tuple]:
        """r(x, p), and the residual Jacobian J and constraint Jacobian A as (shape, rows,
        cols, values) triplets in the rows of ``residual_blocks`` / ``constraint_blocks``,
        from the item blocks (the structural nonzeros of each item's block)."""
        blocks = self._evaluated(x, p, True)
        r = _stacked_rows(blocks, self.residual_blocks)
        return (r, _triplets(blocks, self.residual_blocks, self.layout.n_x),
                _triplets(blocks, self.constraint_blocks, self.layout.n_x))

    def nlp_dict(self) -> dict[str, ca.MX]:
        return self.built().nlp_dict()

    def residual_function(self) -> ca.Function:
        return self.built().residual_function()


def _stacked_rows(blocks: dict[str, Any], where: dict[str, slice]) -> np.ndarray:
    """The terms' rows (item-major) placed as ``where`` says."""
    n = max((b.stop for b in where.values()), default=0)
    out = np.zeros(n)
    for name, sl in where.items():
        out[sl] = blocks[name].rows.ravel()
    return out


def _triplets(blocks: dict[str, Any], where: dict[str, slice], n_x: int) -> tuple:
    """(shape, rows, cols, values) of the terms' item Jacobians placed as ``where`` says."""
    n = max((b.stop for b in where.values()), default=0)
    rows, cols, vals = [], [], []
    for name, sl in where.items():
        b = blocks[name]
        items, m, c = b.jac.shape
        keep = np.ones((m, c), bool) if b.mask is None else b.mask
        r = sl.start + np.arange(items * m).reshape(items, m)
        rows.append(np.broadcast_to(r[:, :, None], (items, m, c))[:, keep].ravel())
        cols.append(np.broadcast_to(b.cols[:, None, :], (items, m, c))[:, keep].ravel())
        vals.append(b.jac[:, keep].ravel())
    if not rows:
        return (n, n_x), np.zeros(0, int), np.zeros(0, int), np.zeros(0)
    return (n, n_x), np.concatenate(rows), np.concatenate(cols), np.concatenate(vals)


def _hstack(n_rows: int, blocks: list[ca.MX]) -> ca.MX:
    return ca.horzcat(*blocks) if blocks else ca.MX(ca.Sparsity(n_rows, 0))


@dataclass(frozen=True)
class GlobalBounds:
    """Bounds and start values of the global scalars that are estimated."""

    c_bounds_scale: tuple[float, float] = (0.5, 2.0)  # x c of the start shape
    mu: float = 0.25  # the believed mu_c: the start of an estimated one
    mu_bounds: tuple[float, float] = (0.05, 1.0)
    offset_bounds_mm: tuple[float, float] = (-3.0, 3.0)


def start_point(
    nlp: TactileNLP,
    mode: str,
    shape: np.ndarray,
    poses: np.ndarray,
    true_shape: np.ndarray | None = None,
    true_poses: np.ndarray | None = None,
    c_start: float | None = None,
    c_bounds_scale: tuple[float, float] = (0.5, 2.0),
    bounds: GlobalBounds | None = None,
    starts: dict[str, float] | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """x0, lbx, ubx of a solve in ``mode`` (PS: shape and poses, P: poses of the known
    ``true_shape``, S: shape at the known ``true_poses`` of the knots).

    What mode P/S knows is fixed (lbx = ubx); in mode PS the gauge fixes theta of the first
    knot at its start value (the centroid gauge is a constraint of the NLP). c starts at
    ``c_start`` (default: c of the start shape; a c tied to the shape by its constraint
    is not bounded); an estimated c is bounded to ``c_bounds_scale`` times c of the start
    shape. An estimated mu_c or probe offset starts at ``starts`` (e.g. a value carried
    over from an earlier stage; default: the believed mu_c, offset 0), inside ``bounds``.
    """
    lay = nlp.layout
    bounds = bounds or GlobalBounds(c_bounds_scale=c_bounds_scale)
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
    box = {"c": tuple(b * c_shape for b in bounds.c_bounds_scale), "mu": bounds.mu_bounds,
           "probe_offset": bounds.offset_bounds_mm}
    values = {"c": c_shape, "mu": bounds.mu, "probe_offset": 0.0}
    estimated = {"c": nlp.structure.limit_surface == "free",
                 "mu": nlp.structure.friction == "free",
                 "probe_offset": nlp.structure.probe_offset == "free"}
    given = {**(starts or {}), **({} if c_start is None else {"c": c_start})}
    for name in lay.globals:
        i = lay.global_index(name)
        if estimated[name]:
            lbx[i], ubx[i] = box[name]
            if name in given:  # e.g. carried over, inside this stage's bounds
                values[name] = float(np.clip(given[name], lbx[i], ubx[i]))
    return lay.pack_x(shape, poses, **{n: values[n] for n in lay.globals}), lbx, ubx


def parameter_values(
    temperature: float, mu_c: float, robust_scale: float = 1.0, c_scale: float = 1.0,
    probe_offset: float = 0.0, probe_radius: float = 0.0, cone_mu: float = 0.25,
    cone_scale: float = 0.1,
) -> dict[str, float]:
    """The scalar parameter fields by name (``layout.pack_p(data, weights, **values)``)."""
    return {"tau": temperature, "mu": mu_c, "robust_scale": robust_scale, "c_scale": c_scale,
            "probe_offset": probe_offset, "probe_r": probe_radius, "cone_mu": cone_mu,
            "cone_scale": cone_scale}


def pack_parameters(layout: Layout, data: TactileData, estimation: Any, mu_c: float,
                    probe_radius: float = 0.0) -> np.ndarray:
    """p from the estimation settings (``problem.EstimationSpec``: the weights by the
    registry's keys, the softmin temperature, the robust scale, the believed c scale, the
    friction cone of contacts from the probe), the friction mu_c the estimator believes,
    the probe radius it believes (contacts from the probe) and the data."""
    cone = getattr(estimation, "cone_mu_c", None)
    values = parameter_values(estimation.softmin.temperature_mm, mu_c, estimation.robust_scale,
                              estimation.physics.c_scale, estimation.physics.probe_offset_mm,
                              probe_radius, mu_c if cone is None else cone,
                              math.radians(getattr(estimation, "cone_scale_deg", 5.0)))
    return layout.pack_p(data, weights_of(estimation.weights),
                         **{k: v for k, v in values.items() if k in layout.p_fields})
