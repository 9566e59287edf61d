"""The residual terms of the tactile NLP as objects (paper section III, eq. 1 and 2).

Each :class:`Term` declares its name, its weight (YAML key under ``estimation.weights``,
default, one-line doc), its scope (one item per knot, per motion interval, or a single
item for the shape or global scalars), its rows per item, the SX function that computes
them, the variables and parameter fields it reads (``inputs``), and whether it is a cost
(weighted by sqrt(alpha): the cost is the sum of squares of all weighted rows), a
constraint (the centroid gauge), or a cost that ``motion: hard`` turns into an equality
constraint (K and L; a zero weight then removes the constraint). The formulation, its
structured Jacobians, the exported code's documentation and README.md's table of terms
all iterate over ``TERMS``: a new term is one ``Term`` here plus its tests.

Terms whose ``function`` returns the same CasADi Function share one evaluation (D and G
from one softmin association, K and L from one motion prediction); ``output`` says which
of the function's outputs is the term's. Jacobians are CasADi AD of the function with
respect to the term's variables, dense per item, unless the term brings its own
(``jacobian``: the motion chain propagates d pose / d [pose; c] step by step).

To add a term: write its SX function (arguments in the order of its ``inputs``), declare
any new parameter field (a ``ParamField`` with ``from_data``, or a value that
``formulation.pack_parameters`` reads from the settings) or global scalar
(``layout.GLOBALS``), and append a ``Term`` to ``TERMS``. Its weight becomes the YAML key
``estimation.weights.<key>`` (``settings.WeightsSpec`` is made from ``WEIGHTS``; add the
key to problems/square.yaml, whose test lists every key), and README.md gets its row of
the table (``python -m tactile_nlp.terms`` prints it; a test compares).
Tests: its residual on a hand-computed case, and its structured derivatives against AD
(tests/test_terms.py runs every registered term through that).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from functools import cache
from typing import Any

import casadi as ca
import numpy as np

from tactile_nlp.geometry import polygon_centroid, rotate, softmin_closest_point
from tactile_nlp.layout import (
    C_SCALE,
    MU_FIELD,
    OFFSET_FIELD,
    STEP_FIELDS,
    ParamField,
    Structure,
    global_scalar,
)
from tactile_nlp.mechanics import limit_surface_c, push_twist, step_pose

# ``cse`` (merging repeated subexpressions: 10-20 % fewer instructions) is used on the
# per-knot and per-step functions only; the per-interval ones are chains of the per-step
# one, inlined: for 25 raw steps, 7,339 instructions built in 4.5 ms, against 8,683 in
# 27 ms for a CSE pass over the whole interval's Jacobian. The functions are cached: a
# coarse and a fine stage, the NLP and its Jacobians, the solves of a sweep share them.
SX_OPTIONS = {"cse": True}


# --- what a term is made of ----------------------------------------------------------


@dataclass(frozen=True)
class Weight:
    """A cost weight alpha: its key under ``estimation.weights``, default and meaning;
    ``legacy``: the value a version without the key behaved as (None: it always had it),
    for the sweep store's resume rule (``schema.setting(legacy=...)``)."""

    key: str
    default: float
    doc: str
    legacy: float | None = None


@dataclass(frozen=True)
class Scope:
    """What a term's items are: ``per`` names the index space of item-wise inputs ("knot",
    "interval", or None for a single item), ``items`` which indices the structure uses."""

    name: str
    per: str | None
    items: Callable[[Structure], list[int]]
    doc: str


KNOTS = Scope("knot", "knot", lambda s: list(range(s.n_knots)), "one item per knot")
MOTION_INTERVALS = Scope("interval", "interval", lambda s: s.intervals(),
                         "one item per interval with a motion model (none across contact gaps)")
CUT_INTERVALS = Scope("cut", "interval", lambda s: list(s.cut_intervals),
                      "one item per interval across a gap in the log (motion unknown)")
ALL_INTERVALS = Scope("every interval", "interval", lambda s: list(range(s.n_knots - 1)),
                      "one item per interval, across contact gaps too")
SHAPE_ONLY = Scope("shape", None, lambda s: [0], "one item, a function of the shape only")
GLOBAL = Scope("global", None, lambda s: [0], "one item (global scalars, the shape, a pose)")


@dataclass(frozen=True)
class PoseInput:
    """The pose (x, y, theta) of one knot per item; ``knot`` maps item indices to knots."""

    name: str
    knot: Callable[[np.ndarray], np.ndarray]


@dataclass(frozen=True)
class ShapeInput:
    """The N x 2 control points."""

    name: str = "shape"


@dataclass(frozen=True)
class GlobalInput:
    """A global scalar of :data:`tactile_nlp.layout.GLOBALS` by name (c, mu)."""

    name: str


Input = PoseInput | ShapeInput | GlobalInput | ParamField

POSE = PoseInput("q", lambda items: items)  # the item's own knot (or an interval's first)
NEXT_POSE = PoseInput("q_next", lambda items: items + 1)  # an interval's second knot
FIRST_POSE = PoseInput("q_first", lambda items: np.zeros_like(items))  # knot 0
SHAPE = ShapeInput()


@dataclass(frozen=True)
class Term:
    """One residual block; see the module docstring."""

    name: str
    doc: str
    scope: Scope
    rows: int | str  # per item: a number or an expression in N, T, k ("N": one per point)
    inputs: tuple[Input, ...]  # the arguments of ``function``, in order
    function: Callable[[Structure], ca.Function]  # -> cached SX Function
    output: int = 0  # which output of ``function`` holds this term's rows
    weight: Weight | None = None  # None: unweighted (scale 1)
    constraint: bool = False  # always an equality constraint g = 0 (no weight)
    hard: str | None = None  # Structure flag: with motion 'hard', constraint if set, else gone
    robust: bool = False  # ``Structure.robust`` applies (inside ``function``)
    # prior: the weight is the information (1 / sd^2) of a belief, not a noise level the
    # posterior covariance estimates from the residuals (tactile_nlp.uncertainty)
    prior: bool = False
    # (structure, indices of the inputs to differentiate) -> SX Function (inputs) ->
    # (function's outputs..., d[all outputs stacked] / d[those inputs stacked]); None: AD
    jacobian: Callable[[Structure, tuple[int, ...]], ca.Function] | None = None
    cse: bool = True  # CSE pass over the term's Jacobian function (False: long chains)
    # structure -> the term is part of this NLP (None: always); e.g. a prior on c only
    # where c is estimated
    active: Callable[[Structure], bool] | None = None
    # optional: part of the NLP only where the structure lists it (``Structure.optional_terms``:
    # the pipeline lists those whose weight is positive), so a zero weight costs nothing
    optional: bool = False
    unless: str | None = None  # Structure flag: when set, the term is not part of the NLP

    def rows_for(self, structure: Structure) -> int:
        if isinstance(self.rows, int):
            return self.rows
        dims = {"N": structure.n_points, "T": structure.n_knots, "k": structure.steps_per_interval}
        return int(eval(self.rows, {"__builtins__": {"min": min}}, dims))  # a declaration

    def role(self, structure: Structure) -> str | None:
        """'cost', 'constraint' or None (not part of this NLP)."""
        if self.active is not None and not self.active(structure):
            return None
        if self.optional and self.name not in structure.optional_terms:
            return None
        if self.unless is not None and getattr(structure, self.unless):
            return None
        if self.constraint:
            return "constraint"
        if self.hard is not None and structure.motion == "hard":
            return "constraint" if getattr(structure, self.hard) else None
        return "cost"


# --- parameter fields ----------------------------------------------------------------

TAU = ParamField("tau", "softmin temperature (mm)")
ROBUST_SCALE = ParamField("robust_scale", "robust-loss scale (mm for D)", default=1.0)
OBS = ParamField(
    "obs", "per knot t: contact x, y (mm, world), normal x, y (4T values, knot-major)",
    per="knot", shape=(4, 1),
    from_data=lambda d: np.column_stack([d.contact, d.normal]).ravel(),
)
TRAVEL = ParamField("travel", "per interval: the probe's travel (mm), the bound of the gap "
                    "prior on an interval across a gap (T-1 values)", per="interval",
                    from_data=lambda d: d.travel)
STEPS = ParamField(
    "steps", "per interval j, raw step s: contact x, y, normal x, y, probe dx, dy "
    "(6 k (T-1) values, interval-major, zero-padded)",
    per="interval", shape=lambda s: (STEP_FIELDS * s.steps_per_interval, 1),
    from_data=lambda d: d.steps.ravel(),
)

FREE_SPACE_SAMPLES = 5  # probe samples per interval the free-space term checks (at most k)
FREE_SPACE_FIELDS = 5  # per sample: probe x, y, fraction, weight, clearance


def free_space_samples(steps_per_interval: int) -> int:
    """Probe samples per interval of the free-space term: every raw row up to
    FREE_SPACE_SAMPLES, else that many spread over the interval's rows."""
    return min(steps_per_interval, FREE_SPACE_SAMPLES)


def _free_space_values(d: Any) -> np.ndarray:
    """The FREE field from ``TactileData.free_space`` (zeros, i.e. unused samples, without)."""
    m = free_space_samples(d.steps.shape[1])
    v = getattr(d, "free_space", None)
    if v is None:
        return np.zeros(d.steps.shape[0] * m * FREE_SPACE_FIELDS)
    return np.asarray(v, dtype=float).ravel()


FREE = ParamField(
    "free", "per interval j, sample s: probe centre x, y (mm, world), fraction of the way "
    "from knot j to j+1, weight (0: unused), clearance (mm: probe radius - margin) "
    "(5 m (T-1) values, interval-major; m = min(k, 5))",
    per="interval", shape=lambda s: (FREE_SPACE_FIELDS * free_space_samples(s.steps_per_interval),
                                     1),
    from_data=_free_space_values,
)

SIZE = ParamField(
    "size", "size prior: mean distance (mm) of the control points from the centroid that the "
    "size term pulls towards (0: unused)",
    from_data=lambda d: getattr(d, "size_prior_mm", None) or 0.0,
)


# --- the SX functions ----------------------------------------------------------------


def robust_residual(r: ca.SX, kind: str, scale: ca.SX) -> ca.SX:
    """Residual whose square is the robust loss: 2 rho(r) (Huber / soft-L1), sign kept."""
    if kind == "none":
        return r
    a = ca.fabs(r) / scale
    if kind == "huber":  # rho = a^2/2 (a <= 1), a - 1/2 (a > 1)
        return ca.if_else(a <= 1, r, scale * ca.sign(r) * ca.sqrt(2 * a - 1))
    if kind == "soft_l1":
        # rho = sqrt(1 + a^2) - 1 = a^2 / (1 + sqrt(1 + a^2)): written without the
        # cancellation, whose derivative blew up (1e142 at |r| = 1e-8) at near-exact starts
        return r * ca.sqrt(2 / (1 + ca.sqrt(1 + a**2)))
    raise ValueError(f"unknown robust loss {kind!r}")


@cache
def observation_function(n_points: int, softmin: str, robust: str = "none") -> ca.Function:
    """Per-knot SX function (pose, shape, contact and normal, temperature, scale, probe
    offset) -> (D, G).

    The observed contact, moved by the probe offset delta along the normal (contacts =
    probe - (r + delta) n), and the normal are mapped into the object frame of the pose; D
    is the softmin distance to the polygon, G the observed minus the soft-associated edge
    normal.
    """
    q = ca.SX.sym("q", 3)
    shape = ca.SX.sym("shape", n_points, 2)
    z = ca.SX.sym("z", 4)
    tau = ca.SX.sym("tau")
    scale = ca.SX.sym("scale")
    off = ca.SX.sym("offset")
    px, py = rotate(z[0] - off * z[2] - q[0], z[1] - off * z[3] - q[1], -q[2])
    nx, ny = rotate(z[2], z[3], -q[2])
    dist, snx, sny = softmin_closest_point(px, py, shape, tau, kind=softmin)
    d = robust_residual(dist, robust, scale)
    g = ca.vertcat(robust_residual(nx - snx, robust, scale),
                   robust_residual(ny - sny, robust, scale))
    return ca.Function(
        "observation", [q, shape, z, tau, scale, off], [d, g],
        ["q", "shape", "z", "tau", "scale", "offset"], ["D", "G"], SX_OPTIONS,
    )


@cache
def step_function() -> ca.Function:
    """SX function (pose, c, mu, probe offset, one raw step) -> (pose after it, its Jacobian
    with respect to [pose; c; mu; offset], 3 x 6, sparse: theta enters nothing but itself).

    The step's contact is moved by the probe offset delta along the step normal (contacts
    = probe - (r + delta) n: the lever arm of the push)."""
    q = ca.SX.sym("q", 3)
    c = ca.SX.sym("c")
    mu = ca.SX.sym("mu")
    off = ca.SX.sym("offset")
    step = ca.SX.sym("step", STEP_FIELDS)
    px, py, nx, ny, vx, vy = (step[i] for i in range(STEP_FIELDS))
    res = push_twist(px - off * nx - q[0], py - off * ny - q[1], nx, ny, vx, vy, c, mu)
    q_next = ca.vertcat(*step_pose(q[0], q[1], q[2], res.twist))
    # the [q; c] block as one Jacobian, as before mu and the offset were inputs: the same
    # expression graph, so the same rounding (hard solves without part of the motion model,
    # Table I's -K and -L rows, land elsewhere on rounding-level changes)
    jac = ca.horzcat(ca.jacobian(q_next, ca.vertcat(q, c)), ca.jacobian(q_next, mu),
                     ca.jacobian(q_next, off))
    return ca.Function("step", [q, c, mu, off, step], [q_next, jac],
                       ["q", "c", "mu", "offset", "step"], ["q_next", "jac"], SX_OPTIONS)


MOTION_GLOBALS = ("c", "mu", "probe_offset")  # the global inputs of the motion chain, in order


def _chain(steps_per_interval: int, globals_wrt: tuple[int, ...] | None) -> ca.Function:
    """The step function composed over an interval's raw steps (inlined: calling an SX
    function on SX arguments copies its expression graph), with, unless ``globals_wrt`` is
    None, the forward-propagated Jacobian d q_end / d[q; globals ``globals_wrt`` (indices
    into MOTION_GLOBALS)] = A_k (... (A_1 [I 0] + [0 b_1]) ...) + [0 b_k]."""
    q = ca.SX.sym("q", 3)
    c = ca.SX.sym("c")
    mu = ca.SX.sym("mu")
    off = ca.SX.sym("offset")
    data = ca.SX.sym("steps", STEP_FIELDS * steps_per_interval)
    step = step_function()
    q_end = q
    jac = ca.SX.eye(3)  # d q / d q_0; the global columns are kept apart
    cols = [ca.SX(3, 1) for _ in globals_wrt or ()]
    for s in range(steps_per_interval):
        q_end, js = step(q_end, c, mu, off, data[STEP_FIELDS * s : STEP_FIELDS * (s + 1)])
        if globals_wrt is not None:
            a = js[:, 0:3]
            jac = ca.mtimes(a, jac)
            cols = [ca.mtimes(a, col) + js[:, 3 + g] for col, g in zip(cols, globals_wrt)]
    names_in = ["q", "c", "mu", "offset", "steps"]
    if globals_wrt is not None:
        return ca.Function("prediction_jac", [q, c, mu, off, data],
                           [q_end, ca.densify(ca.horzcat(jac, *cols))], names_in,
                           ["q_next", "jac"])
    return ca.Function("prediction", [q, c, mu, off, data], [q_end], names_in, ["q_next"])


@cache
def prediction_function(steps_per_interval: int) -> ca.Function:
    """Per-interval SX function (pose, c, mu, offset, raw steps) -> predicted next pose.

    Integrates :func:`tactile_nlp.mechanics.push_twist` through every raw step, each with
    its own observed contact, normal and probe displacement, the contact lever arm taken
    from the current predicted centroid.
    """
    return _chain(steps_per_interval, None)


@cache
def prediction_jacobian(steps_per_interval: int,
                        globals_wrt: tuple[int, ...] = (0,)) -> ca.Function:
    """(q, c, mu, offset, steps) -> (q_next, d q_next / d[q; the globals ``globals_wrt``]),
    3 x (3 + len(globals_wrt)) dense; the default is the c column alone."""
    return _chain(steps_per_interval, tuple(globals_wrt))


def _motion_symbols(steps_per_interval: int) -> list[ca.SX]:
    return [ca.SX.sym("q", 3), ca.SX.sym("q_next", 3), ca.SX.sym("c"), ca.SX.sym("mu"),
            ca.SX.sym("offset"), ca.SX.sym("steps", STEP_FIELDS * steps_per_interval)]


_MOTION_NAMES = ["q", "q_next", "c", "mu", "offset", "steps"]


@cache
def motion_gap_function(steps_per_interval: int) -> ca.Function:
    """Per-interval SX function (q_j, q_j+1, c, mu, offset, raw steps) -> (K, L): the linear
    and the angular gap between q_j+1 and the prediction from q_j."""
    q, q_next, c, mu, off, steps = args = _motion_symbols(steps_per_interval)
    gap = q_next - prediction_function(steps_per_interval)(q, c, mu, off, steps)
    return ca.Function("motion_gap", args, [gap[0:2], gap[2]], _MOTION_NAMES, ["K", "L"])


@cache
def motion_gap_jacobian(steps_per_interval: int, wrt: tuple[int, ...]) -> ca.Function:
    """(q_j, q_j+1, c, mu, offset, steps) -> (K, L, d[K; L] / d[inputs ``wrt``]) from the
    forward-propagated chain: [-dpred/dq, I, -dpred/dc, -dpred/dmu, -dpred/doffset]."""
    if not set(wrt) <= {0, 1, 2, 3, 4}:
        raise NotImplementedError("the motion chain differentiates by q, q_next and the globals")
    q, q_next, c, mu, off, steps = args = _motion_symbols(steps_per_interval)
    globals_wrt = tuple(i - 2 for i in wrt if i >= 2)
    pred, jac = prediction_jacobian(steps_per_interval, globals_wrt)(q, c, mu, off, steps)
    gap = q_next - pred
    blocks = {0: -jac[:, 0:3], 1: ca.SX.eye(3)}
    for k, g in enumerate(globals_wrt):
        blocks[2 + g] = -jac[:, 3 + k]
    return ca.Function("motion_gap_jac", args,
                       [gap[0:2], gap[2], ca.horzcat(*[blocks[i] for i in wrt])])


def spacing_residuals(shape: ca.MX | ca.SX) -> ca.MX | ca.SX:
    """Eq. (2): mean edge length minus each edge length."""
    nxt = ca.vertcat(shape[1:, :], shape[0, :])
    lengths = ca.sqrt(ca.sum2((nxt - shape) ** 2))
    return ca.sum1(lengths) / shape.shape[0] - lengths


@cache
def spacing_function(n_points: int) -> ca.Function:
    """SX function shape -> the N spacing residuals of eq. (2)."""
    s = ca.SX.sym("shape", n_points, 2)
    return ca.Function("spacing", [s], [spacing_residuals(s)], ["shape"], ["S"])


@cache
def centroid_function(n_points: int) -> ca.Function:
    """SX function shape -> its area centroid (the gauge: constrained to the origin)."""
    s = ca.SX.sym("shape", n_points, 2)
    return ca.Function("centroid", [s], [ca.vertcat(*polygon_centroid(s))], ["shape"],
                       ["centroid"])


@cache
def limit_surface_function(n_points: int) -> ca.Function:
    """SX function (c, shape, scale) -> (c - scale c(shape) in mm: the constraint of a known
    c; c / (scale c(shape)) - 1: the relative deviation a prior on an estimated c weighs),
    with c(shape) the uniform-pressure constant of the polygon."""
    c, scale = ca.SX.sym("c"), ca.SX.sym("c_scale")
    shape = ca.SX.sym("shape", n_points, 2)
    c_shape = scale * limit_surface_c(shape)
    return ca.Function("limit_surface", [c, shape, scale], [c - c_shape, c / c_shape - 1],
                       ["c", "shape", "c_scale"], ["constraint", "prior"], SX_OPTIONS)


@cache
def deviation_function(name: str) -> ca.Function:
    """SX function (value, prior mean) -> value - mean (a scalar prior's residual)."""
    v, m = ca.SX.sym("value"), ca.SX.sym("mean")
    return ca.Function(name, [v, m], [v - m], ["value", "mean"], ["deviation"])


GAP_EPS = 1e-6  # smooths |.| at zero in the gap prior (mm, rad)


@cache
def gap_function() -> ca.Function:
    """SX function (q_j, q_j+1, c, probe travel s) -> the hinges max(0, |dx, dy| - s) and
    max(0, c |dtheta| - s) (mm): zero while the object moved no further than the probe
    travelled, and turned no more than a push over s can turn it (|omega| <= |v| / (2c) for
    a push anywhere; bounded here by s / c, a factor 2 of slack)."""
    q, q1 = ca.SX.sym("q", 3), ca.SX.sym("q_next", 3)
    c, s = ca.SX.sym("c"), ca.SX.sym("travel")
    d = q1 - q
    lin = ca.sqrt(d[0] ** 2 + d[1] ** 2 + GAP_EPS**2)
    ang = c * ca.sqrt(d[2] ** 2 + GAP_EPS**2)
    return ca.Function("gap", [q, q1, c, s], [ca.vertcat(ca.fmax(lin - s, 0), ca.fmax(ang - s, 0))],
                       ["q", "q_next", "c", "travel"], ["gap"])


@cache
def free_space_function(n_points: int, samples: int, softmin: str) -> ca.Function:
    """Per-interval SX function (q_j, q_j+1, shape, probe samples, temperature) -> the
    free-space rows: w * max(0, clearance - d) per probe sample, with d the softmin signed
    distance (negative inside) of the probe centre to the polygon, in the object frame of
    the pose interpolated linearly between the two knots at the sample's fraction.

    The probe disc never overlaps the object: its centre stays at least the probe radius
    from the outline at every sample, not only where the contact is logged; a control point
    that no contact pins (a spike past a corner the probe rounded) is pushed back out of
    the probe's path.
    """
    q, q_next = ca.SX.sym("q", 3), ca.SX.sym("q_next", 3)
    shape = ca.SX.sym("shape", n_points, 2)
    z = ca.SX.sym("free", FREE_SPACE_FIELDS * samples)
    tau = ca.SX.sym("tau")
    rows = []
    for i in range(samples):
        px, py, lam, w, clearance = (z[FREE_SPACE_FIELDS * i + j] for j in range(5))
        qi = q + lam * (q_next - q)
        ox, oy = rotate(px - qi[0], py - qi[1], -qi[2])
        dist, _, _ = softmin_closest_point(ox, oy, shape, tau, kind=softmin)
        rows.append(w * ca.fmax(0.0, clearance - dist))
    return ca.Function("free_space", [q, q_next, shape, z, tau], [ca.vertcat(*rows)],
                       ["q", "q_next", "shape", "free", "tau"], ["F"], SX_OPTIONS)


def turn_angles(shape: ca.SX | ca.MX) -> ca.SX | ca.MX:
    """Signed turn (rad) of the outline at each control point, from edge i-1 into edge i:
    positive at a convex corner of a counter-clockwise polygon, negative at a dent."""
    nxt = ca.vertcat(shape[1:, :], shape[0, :])
    prev = ca.vertcat(shape[-1, :], shape[:-1, :])
    a, b = shape - prev, nxt - shape
    cross = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    dot = a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1]
    return ca.atan2(cross, dot)


@cache
def convexity_function(n_points: int) -> ca.Function:
    """SX function shape -> max(0, -turn) at each control point (rad): the objects are
    convex, so a dent is penalised and a straight or convex corner costs nothing."""
    s = ca.SX.sym("shape", n_points, 2)
    return ca.Function("convexity", [s], [ca.fmax(0.0, -turn_angles(s))], ["shape"], ["V"],
                       SX_OPTIONS)


@cache
def size_function(n_points: int) -> ca.Function:
    """SX function (shape, prior mean radius) -> mean distance of the control points from
    the centroid (the object frame's origin) minus the prior: a weak pull on the size where
    the contacts cannot tell it (a log seen from one side)."""
    s = ca.SX.sym("shape", n_points, 2)
    r0 = ca.SX.sym("size")
    mean = ca.sum1(ca.sqrt(ca.sum2(s**2))) / n_points
    return ca.Function("size", [s, r0], [mean - r0], ["shape", "size"], ["R"], SX_OPTIONS)


def _observation(s: Structure) -> ca.Function:
    return observation_function(s.n_points, s.softmin, s.robust)


def _motion_jacobian(s: Structure, wrt: tuple[int, ...]) -> ca.Function:
    return motion_gap_jacobian(s.steps_per_interval, wrt)


# --- the registry --------------------------------------------------------------------

C, MU, OFFSET = GlobalInput("c"), GlobalInput("mu"), GlobalInput("probe_offset")
_OBSERVATION_INPUTS = (POSE, SHAPE, OBS, TAU, ROBUST_SCALE, OFFSET)
_MOTION_INPUTS = (POSE, NEXT_POSE, C, MU, OFFSET, STEPS)
_LIMIT_SURFACE_INPUTS = (C, SHAPE, C_SCALE)

TERMS: tuple[Term, ...] = (
    Term("D", "softmin distance from the observed contact to the polygon, object frame",
         KNOTS, 1, _OBSERVATION_INPUTS, _observation, output=0, robust=True,
         weight=Weight("D", 10.0, "contact point on the boundary (distance)")),
    Term("G", "observed minus soft-associated edge normal (x, y)",
         KNOTS, 2, _OBSERVATION_INPUTS, _observation, output=1, robust=True,
         weight=Weight("G", 0.5, "normal agreement")),
    Term("K", "q_j+1 minus the motion model's prediction from q_j: x, y (mm)",
         MOTION_INTERVALS, 2, _MOTION_INPUTS, lambda s: motion_gap_function(s.steps_per_interval),
         output=0, hard="hard_linear", jacobian=_motion_jacobian, cse=False,
         weight=Weight("K", 1.0, "linear motion gap (pose j+1 vs the prediction from pose j)")),
    Term("L", "q_j+1 minus the motion model's prediction from q_j: theta (rad)",
         MOTION_INTERVALS, 1, _MOTION_INPUTS, lambda s: motion_gap_function(s.steps_per_interval),
         output=1, hard="hard_angular", jacobian=_motion_jacobian, cse=False,
         weight=Weight("L", 10.0, "angular motion gap")),
    Term("S", "mean edge length minus each edge length (eq. 2)",
         SHAPE_ONLY, "N", (SHAPE,), lambda s: spacing_function(s.n_points),
         weight=Weight("S", 1.0, "shape regularisation")),
    Term("F", "probe centre inside the polygon or closer than the probe radius (free space)",
         ALL_INTERVALS, "min(k, 5)", (POSE, NEXT_POSE, SHAPE, FREE, TAU),
         lambda s: free_space_function(s.n_points, free_space_samples(s.steps_per_interval),
                                       s.softmin),
         optional=True,
         weight=Weight("F", 10.0, "free space: the probe's path never overlaps the object",
                       legacy=0.0), prior=True),
    Term("V", "dent at a control point: max(0, -turn angle) (the objects are convex)",
         SHAPE_ONLY, "N", (SHAPE,), lambda s: convexity_function(s.n_points), optional=True,
         weight=Weight("V", 0.0, "convexity of the outline", legacy=0.0), prior=True),
    Term("R", "mean distance of the control points from the centroid minus the prior size "
         "(mm; partial logs only)",
         SHAPE_ONLY, 1, (SHAPE, SIZE), lambda s: size_function(s.n_points), optional=True,
         weight=Weight("R", 1.0, "size prior where the contacts do not go around the object",
                       legacy=0.0), prior=True),
    Term("centroid", "area centroid of the polygon (gauge: the object frame's origin)",
         SHAPE_ONLY, 2, (SHAPE,), lambda s: centroid_function(s.n_points), constraint=True,
         unless="frame_fixed"),
    Term("limit_surface", "c minus c_scale x c(uniform pressure) of the shape (mm): c known",
         GLOBAL, 1, _LIMIT_SURFACE_INPUTS, lambda s: limit_surface_function(s.n_points),
         output=0, constraint=True,
         active=lambda s: s.lift_c and s.limit_surface == "shape"),
    Term("c_prior", "c / (c_scale x c(uniform pressure) of the shape) - 1: c estimated",
         GLOBAL, 1, _LIMIT_SURFACE_INPUTS, lambda s: limit_surface_function(s.n_points),
         output=1, active=lambda s: s.limit_surface == "free",
         weight=Weight("c_prior", 25.0, "weak prior on an estimated c: 1 / sd^2 of its "
                       "relative deviation from c_scale x c(uniform pressure)"), prior=True),
    Term("mu_prior", "mu_c minus the mu_c believed: mu_c estimated",
         GLOBAL, 1, (MU, MU_FIELD), lambda s: deviation_function("mu_prior"),
         active=lambda s: s.friction == "free",
         weight=Weight("mu_prior", 100.0, "weak prior on an estimated mu_c: 1 / sd^2 of its "
                       "deviation from the believed mu_c"), prior=True),
    Term("offset_prior", "probe offset minus the one believed (mm): offset estimated",
         GLOBAL, 1, (OFFSET, OFFSET_FIELD), lambda s: deviation_function("offset_prior"),
         active=lambda s: s.probe_offset == "free",
         weight=Weight("offset_prior", 1.0, "weak prior on an estimated probe-radius offset: "
                       "1 / sd^2 (mm^-2)"), prior=True),
    Term("gap", "hinges: pose change beyond the probe's travel across a gap (mm)",
         CUT_INTERVALS, 2, (POSE, NEXT_POSE, C, TRAVEL), lambda s: gap_function(),
         weight=Weight("gap", 1.0, "weak prior across a gap in the log: the object moved "
                       "no further than the probe travelled (mm^-2)"), prior=True),
)


def weight_keys(terms: tuple[Term, ...]) -> tuple[str, ...]:
    """The weight keys of the terms, in order (the layout of p's "weights" field)."""
    return tuple(dict.fromkeys(t.weight.key for t in terms if t.weight is not None))


WEIGHT_KEYS: tuple[str, ...] = weight_keys(TERMS)
WEIGHTS: tuple[Weight, ...] = tuple(
    next(t.weight for t in TERMS if t.weight is not None and t.weight.key == k)
    for k in WEIGHT_KEYS)


def term(name: str) -> Term:
    """The registered term of that name."""
    for t in TERMS:
        if t.name == name:
            return t
    raise KeyError(f"no term {name!r} (terms: {', '.join(t.name for t in TERMS)})")


def weights_of(spec: Any) -> dict[str, float]:
    """The weights of a settings object with one attribute per weight key (WeightsSpec)."""
    return {k: float(getattr(spec, k)) for k in WEIGHT_KEYS}


def hard_constraint_flags(weights: Mapping[str, float]) -> dict[str, bool]:
    """Structure flags of the terms that ``motion: hard`` constrains: set when the weight is
    positive (a zero weight removes the constraint)."""
    return {t.hard: weights[t.weight.key] > 0 for t in TERMS
            if t.hard is not None and t.weight is not None}


def optional_terms(weights: Mapping[str, float]) -> tuple[str, ...]:
    """The optional terms a structure includes: those whose weight is positive."""
    return tuple(t.name for t in TERMS if t.optional and t.weight is not None
                 and weights[t.weight.key] > 0)


def parameter_fields(terms: tuple[Term, ...] = TERMS) -> tuple[ParamField, ...]:
    """The fields of p: the weights, then every field the terms read (directly or through
    a global scalar that is a parameter): shared ones, then per-knot, then per-interval
    ones, each in the order of first use."""
    keys = weight_keys(terms)
    out: dict[str, ParamField] = {"weights": ParamField(
        "weights", "cost weights " + ", ".join(f"alpha_{k}" for k in keys) + ", in this order",
        shape=(len(keys), 1))}
    for t in terms:
        for inp in t.inputs:
            if isinstance(inp, GlobalInput):
                g = global_scalar(inp.name)
                fields = [g.parameter, g.scale]
            else:
                fields = [inp]
            for f in fields:
                if isinstance(f, ParamField) and out.setdefault(f.name, f) is not f:
                    raise ValueError(f"two parameter fields named {f.name!r}")
    rank = {None: 0, "knot": 1, "interval": 2}
    return tuple(sorted(out.values(), key=lambda f: rank[f.per]))


def _role_text(t: Term) -> str:
    if t.constraint:
        return "constraint" + (f"; none when `{t.unless}`" if t.unless else "")
    if t.hard is not None:
        return "cost; constraint with `motion: hard`"
    return "cost; in the NLP only with a positive weight" if t.optional else "cost"


def terms_table() -> str:
    """Markdown table of the registry (README.md's copy is checked against it)."""
    lines = ["| term | weight key (default) | scope | rows per item | depends on | role | what |",
             "|---|---|---|---:|---|---|---|"]
    for t in TERMS:
        w = f"`{t.weight.key}` ({t.weight.default:g})" if t.weight else "-"
        robust = "; robust loss applies" if t.robust else ""
        reads = ", ".join(inp.name for inp in t.inputs)
        lines.append(f"| {t.name} | {w} | {t.scope.name} | {t.rows} | {reads} "
                     f"| {_role_text(t)}{robust} | {t.doc} |")
    return "\n".join(lines)


if __name__ == "__main__":
    print(terms_table())
