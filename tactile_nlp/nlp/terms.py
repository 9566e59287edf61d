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
the table (``python -m tactile_nlp.nlp.terms`` prints it; a test compares).
Tests: its residual on a hand-computed case, and its structured derivatives against AD
(tests/test_terms.py runs every registered term through that).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from tactile_nlp.nlp.functions import (
    FREE_SPACE_FIELDS,
    centroid_function,
    convexity_function,
    deviation_function,
    free_space_function,
    free_space_samples,
    gap_function,
    limit_surface_function,
    motion_gap_function,
    motion_gap_jacobian,
    observation_function,
    probe_observation_function,
    scaled_probe_motion_gap_function,
    size_function,
    spacing_function,
)
from tactile_nlp.nlp.layout import (
    C_SCALE,
    MU_FIELD,
    OFFSET_FIELD,
    STEP_FIELDS,
    ParamField,
    Structure,
    global_scalar,
)
from tactile_nlp.nlp.motion_weight import motion_scales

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
    """A global scalar of :data:`tactile_nlp.nlp.layout.GLOBALS` by name (c, mu)."""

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
    # posterior covariance estimates from the residuals (tactile_nlp.posterior.uncertainty)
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

MOTION_SCALE = ParamField(
    "motion_scale", "contacts from the probe: per interval, the factor on the motion rows "
    "(1 / sqrt(1 + (r / s)^2), r the probe's relative speed change beyond 0.05, s "
    "estimation.motion_accel_scale; 1 without it; estimation.motion_still_scale where the "
    "probe stands still) (T-1 values)", per="interval",
    from_data=lambda d: motion_scales(d.steps, getattr(d, "motion_accel_scale", None),
                                      getattr(d, "motion_still_scale", None)),
)

PROBE_R = ParamField("probe_r", "contacts from the probe: the probe radius the estimator "
                     "believes (mm; the distance term's target is it plus the probe offset)",
                     default=0.0)
CONE_MU = ParamField("cone_mu", "contacts from the probe: mu_c of the friction cone around the "
                     "outline's normal that the force direction must lie in", default=0.25)
CONE_SCALE = ParamField("cone_scale", "contacts from the probe: scale (rad) of the robust loss "
                        "on the cone term (unused without one)", default=math.radians(5.0))


def _observation(s: Structure) -> ca.Function:
    return observation_function(s.n_points, s.softmin, s.robust)


def _motion_jacobian(s: Structure, wrt: tuple[int, ...]) -> ca.Function:
    return motion_gap_jacobian(s.steps_per_interval, wrt)


# --- the registry --------------------------------------------------------------------

C, MU, OFFSET = GlobalInput("c"), GlobalInput("mu"), GlobalInput("probe_offset")
_OBSERVATION_INPUTS = (POSE, SHAPE, OBS, TAU, ROBUST_SCALE, OFFSET)
_MOTION_INPUTS = (POSE, NEXT_POSE, C, MU, OFFSET, STEPS)
_LIMIT_SURFACE_INPUTS = (C, SHAPE, C_SCALE)
# contacts from the probe: OBS holds the probe centre and the force direction per knot,
# STEPS the probe's position and displacement per raw step (formulation.probe_data)
_PROBE_INPUTS = (POSE, SHAPE, OBS, TAU, ROBUST_SCALE, OFFSET, PROBE_R, CONE_MU,
                 CONE_SCALE)
_PROBE_MOTION_INPUTS = (POSE, NEXT_POSE, C, MU, SHAPE, TAU, STEPS, MOTION_SCALE)


def _probe_observation(s: Structure) -> ca.Function:
    return probe_observation_function(s.n_points, s.robust, s.cone_robust)


def _probe_motion(s: Structure) -> ca.Function:
    return scaled_probe_motion_gap_function(s.n_points, s.steps_per_interval)


def _probe(s: Structure) -> bool:
    return s.probe_contacts

TERMS: tuple[Term, ...] = (
    Term("D", "softmin distance from the observed contact to the polygon, object frame",
         KNOTS, 1, _OBSERVATION_INPUTS, _observation, output=0, robust=True,
         unless="probe_contacts",
         weight=Weight("D", 10.0, "contact point on the boundary (distance)")),
    Term("G", "observed minus soft-associated edge normal (x, y)",
         KNOTS, 2, _OBSERVATION_INPUTS, _observation, output=1, robust=True,
         unless="probe_contacts",
         weight=Weight("G", 0.5, "normal agreement")),
    Term("K", "q_j+1 minus the motion model's prediction from q_j: x, y (mm)",
         MOTION_INTERVALS, 2, _MOTION_INPUTS, lambda s: motion_gap_function(s.steps_per_interval),
         output=0, hard="hard_linear", jacobian=_motion_jacobian, cse=False,
         unless="probe_contacts",
         weight=Weight("K", 1.0, "linear motion gap (pose j+1 vs the prediction from pose j)")),
    Term("L", "q_j+1 minus the motion model's prediction from q_j: theta (rad)",
         MOTION_INTERVALS, 1, _MOTION_INPUTS, lambda s: motion_gap_function(s.steps_per_interval),
         output=1, hard="hard_angular", jacobian=_motion_jacobian, cse=False,
         unless="probe_contacts",
         weight=Weight("L", 10.0, "angular motion gap")),
    Term("D_probe", "contacts from the probe: softmin signed distance from the probe centre "
         "to the outline at the pose minus the probe radius (r + offset)",
         KNOTS, 1, _PROBE_INPUTS, _probe_observation, output=0, robust=True, active=_probe,
         weight=Weight("D", 10.0, "contact point on the boundary (distance)")),
    Term("cone", "contacts from the probe: angle (rad) by which the force direction lies "
         "outside the friction cone around the outline's normal at the contact (0 inside; "
         "through estimation.cone_robust's loss)",
         KNOTS, 1, _PROBE_INPUTS, _probe_observation, output=1, active=_probe,
         weight=Weight("cone", 100.0, "force direction inside the friction cone around the "
                       "outline's normal (contacts from the probe; rad^-2)", legacy=100.0),
         prior=True),
    Term("K_probe", "contacts from the probe: q_j+1 minus the prediction from q_j, each step "
         "pushing at the outline point closest to the probe at the predicted pose: x, y (mm)",
         MOTION_INTERVALS, 2, _PROBE_MOTION_INPUTS, _probe_motion, output=0,
         hard="hard_linear", cse=False, active=_probe,
         weight=Weight("K", 1.0, "linear motion gap (pose j+1 vs the prediction from pose j)")),
    Term("L_probe", "contacts from the probe: the same, theta (rad)",
         MOTION_INTERVALS, 1, _PROBE_MOTION_INPUTS, _probe_motion, output=1,
         hard="hard_angular", cse=False, active=_probe,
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
    unless = f"; none when `{t.unless}`" if t.unless else ""
    if t.hard is not None:
        return "cost; constraint with `motion: hard`" + unless
    return ("cost; in the NLP only with a positive weight" if t.optional else "cost") + unless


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
