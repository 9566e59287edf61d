"""Settings of the estimator (YAML section ``estimation``): mode, motion model, physics,
time line, weights, guesses, continuation, solver and uncertainty."""

from __future__ import annotations

from dataclasses import dataclass, make_dataclass
from typing import Any, Literal

import numpy as np

from tactile_nlp.config.limits import (
    MAX_ANGLE_RAD,
    MAX_CONTROL_POINTS,
    MAX_COORD_MM,
    MAX_ITERATIONS,
    MAX_KNOTS,
    MAX_MU,
    MAX_POSITION_MM,
    MAX_RADIUS_MM,
    MAX_SEED,
    MAX_STEPS,
    MAX_WEIGHT,
    MU_C_BOUNDS,
    PROBE_OFFSET_BOUNDS_MM,
    Counting,
    Hessian,
    InitialGuessKind,
    LimitSurface,
    LinearSolver,
    Mode,
    Motion,
    PhysicsMode,
    Prediction,
    Robust,
    SoftminKind,
)
from tactile_nlp.config.schema import KeyPath, setting
from tactile_nlp.config.world_settings import _check_pose
from tactile_nlp.model import geometry
from tactile_nlp.nlp.terms import WEIGHTS

# --------------------------------------------------------------------------------------------
# estimation
# --------------------------------------------------------------------------------------------


# --- what the estimator knows of the physics ---------------------------------------------

PHYSICS_QUANTITIES = ("c", "mu_c", "probe_offset")  # PhysicsSpec keys, in this order


def physics_modes(problem: Any) -> dict[str, str]:
    """How each physics quantity enters the estimate of ``problem``: known | staged | free.

    ``auto`` is staged for a recorded log (``data.log``: the physics of a real rig is
    unknown; solved with the prior physics first, so the estimate cannot end above the
    prior's cost, :mod:`tactile_nlp.estimate.physics_choice`) and known for a simulated one (the
    problem file's physics made the data);
    ``estimation.limit_surface: free | staged`` frees c whatever ``physics.c`` says."""
    est = problem.estimation
    log = problem.data.log is not None
    modes = {}
    for q in PHYSICS_QUANTITIES:
        m = getattr(est.physics, q)
        modes[q] = ("staged" if log else "known") if m == "auto" else m
    if est.limit_surface != "shape":
        modes["c"] = est.limit_surface
    return modes


def _known_here(quantity: str, with_limit_surface: bool = False) -> Any:
    """legacy_when: ``quantity`` is known in the root (what a version that could not estimate
    it computed); with ``with_limit_surface``, as estimation.limit_surface leaves it too."""

    def known(problem: Any) -> bool:
        if with_limit_surface:
            return physics_modes(problem)[quantity] == "known"
        m = getattr(problem.estimation.physics, quantity)
        return m == "known" or (m == "auto" and problem.data.log is None)

    return known


def _no_simulated_gap(problem: Any) -> bool:
    """legacy_when of the gap prior: a simulated log without gaps (a log file may have any)."""
    sim = problem.data.simulate
    return sim is not None and not sim.gaps


def _no_level(problem: Any) -> bool:
    """legacy_when of uncertainty.model_error: no physics profile, or one without a
    model-error level (every profile an older version wrote): profile acts as none."""
    from tactile_nlp.config.physics_profile import ProfileError, level_path, load_profile

    path = level_path(problem)
    if path is None:
        return True
    try:
        return load_profile(path).model_error is None
    except ProfileError:
        return False


def _gaps_all_long(problem: Any) -> bool:
    """legacy_when of the time line: a simulated log whose gaps are all longer than a
    dropout, which an older version cut as the time line does (a log file: unknown)."""
    sim = problem.data.simulate
    n = problem.estimation.time_line.max_dropout_samples
    return sim is not None and all(b - a > n for a, b in sim.gaps)


def _smooth_simulated_normals(problem: Any) -> bool:
    """legacy_when of the glitch test: a simulated log's normals turn a few degrees a step
    (noise of a few degrees at most), never 45 deg away and back; a log file: unknown."""
    sim = problem.data.simulate
    return sim is not None and sim.noise.normal_deg < 10.0


def _lo_below_hi(v: tuple[float, float], at: KeyPath) -> tuple[float, float]:
    if not 0 < v[0] < v[1] <= 10:
        raise at.expected("[lo, hi] with 0 < lo < hi <= 10", list(v))
    return v


def _lo_below_hi_any(v: tuple[float, float], at: KeyPath) -> tuple[float, float]:
    if not v[0] < v[1]:
        raise at.expected("[lo, hi] with lo < hi", list(v))
    return v


@dataclass(frozen=True)
class PhysicsSpec:
    """What the estimator knows of the physics. A quantity not known is estimated: a bounded
    decision variable with a weak prior around the believed value (the prior's weight is
    ``estimation.weights.<quantity>_prior``), ``free`` from the start, or ``staged``: after
    a solve with it known, warm-started. ``auto``: for a recorded log (data.log) staged,
    and also solved free from the start, the lower cost kept; known for a simulated one."""

    c: PhysicsMode = setting(
        "auto",
        doc="limit-surface c: known = c_scale x c(uniform pressure) of the estimated shape; "
        "estimation.limit_surface free/staged frees it too",
        legacy="known", legacy_when=_known_here("c"),
    )
    mu_c: PhysicsMode = setting(
        "auto", doc="probe-object friction: known = estimation.friction_mu_c or friction.mu_c",
        legacy="known", legacy_when=_known_here("mu_c"),
    )
    probe_offset: PhysicsMode = setting(
        "known",
        doc="probe-radius offset delta (contacts = probe - (r + delta) n, r the believed "
        "radius): known = 0",
        legacy="known", legacy_when=_known_here("probe_offset"),
    )
    c_scale: float = setting(
        1.0, doc="c believed, relative to c(uniform pressure) of the estimated shape: its "
        "value when known, its prior mean when estimated", gt=0, le=3, legacy=1.0,
    )
    mu_c_bounds: tuple[float, float] = setting(
        MU_C_BOUNDS, doc="bounds of an estimated mu_c", shape="[lo, hi] with 0 < lo < hi <= 10",
        check=_lo_below_hi, legacy=MU_C_BOUNDS,
    )
    probe_offset_bounds_mm: tuple[float, float] = setting(
        PROBE_OFFSET_BOUNDS_MM, doc="bounds of an estimated probe-radius offset", unit="mm",
        shape="[lo, hi] with lo < hi", check=_lo_below_hi_any, legacy=PROBE_OFFSET_BOUNDS_MM,
    )
    probe_offset_mm: float = setting(
        0.0, doc="probe-radius offset the estimator believes: its value when known, its prior "
        "mean when estimated", unit="mm", ge=-100, le=100, legacy=0.0,
    )
    profile: str | None = setting(
        None, doc="physics profile (tactile-nlp calibrate), relative to the problem file: c "
        "(as c_scale), mu_c and the probe offset known at its values, the limit surface the "
        "shape's, and the estimation settings it was calibrated with (its calibrated_with: "
        "motion, cost weights) where the problem sets none of its own; null: none",
        expect="a path (string) to a physics profile YAML",
        legacy=None,
    )


@dataclass(frozen=True)
class TimeLineSpec:
    """How the log's time line is read (tactile_nlp.data.timeline): which missing samples a push
    bridges (a dropout), which mean the probe left (a loss: the object holds still) and
    which leave the motion unknown (a gap: only a weak prior)."""

    max_dropout_samples: int = setting(
        5, doc="samples without contact (absent rows or rows without contact) between two "
        "contacts that the motion model bridges; longer: a loss (rows) or a gap (no rows)",
        ge=0, le=10_000, legacy=0, legacy_when=_gaps_all_long,
    )
    max_retreat_mm: float = setting(
        1.0, doc="probe motion away from the object during rows without contact that makes "
        "a stretch a loss however short", unit="mm", ge=0, le=1000, legacy=1.0,
    )
    counting: Counting = setting(
        "auto", doc="how missing samples are counted: spacing (round each spacing) | lattice "
        "(fit a sample lattice: jittered stamps) | auto", legacy="auto",
    )
    max_normal_jump_deg: float = setting(
        45.0, doc="a row in contact whose normal is further than this from both neighbouring "
        "contacts' (which agree) is a sensing glitch, read as a row without contact; 180: off",
        unit="deg", gt=0, le=180, legacy=180.0, legacy_when=_smooth_simulated_normals,
    )


# The cost weights: one key per weighted residual term of the registry (tactile_nlp.nlp.terms:
# each term declares its weight's key, default and doc), so a new term brings its key here.
# Weights of terms an older version did not have: (legacy value, root -> the term is absent).
_WEIGHT_LEGACY: dict[str, tuple[float, Any]] = {
    "c_prior": (0.0, _known_here("c", with_limit_surface=True)),
    "mu_prior": (0.0, _known_here("mu_c", with_limit_surface=True)),
    "offset_prior": (0.0, _known_here("probe_offset", with_limit_surface=True)),
    "gap": (0.0, _no_simulated_gap),
}


def _weight_setting(w: Any) -> Any:
    legacy, when = _WEIGHT_LEGACY.get(w.key, (w.legacy, None))
    extra = {} if legacy is None else {"legacy": legacy}
    extra.update({} if when is None else {"legacy_when": when})
    return setting(w.default, doc=w.doc, ge=0, le=MAX_WEIGHT, **extra)


WeightsSpec = make_dataclass(
    "WeightsSpec", [(w.key, float, _weight_setting(w)) for w in WEIGHTS], frozen=True)
WeightsSpec.__module__ = __name__  # (make_dataclass's module= needs Python 3.12)
WeightsSpec.__doc__ = "Cost weights of the estimator's residual terms (as in the paper)."


@dataclass(frozen=True)
class SoftminSpec:
    """Smooth minimum used for the distance to the polygon's edges."""

    kind: SoftminKind = setting(
        "weighted", doc="weighted: never below the true distance | logsumexp: biased low at ties"
    )
    temperature_mm: float = setting(
        0.3, doc="smoothing of the distance to the nearest edge", unit="mm", gt=0, le=100
    )


@dataclass(frozen=True)
class InitialNoiseSpec:
    """Perturbation of the truth for ``initial_guess.kind: truth+noise`` (std devs)."""

    position_mm: float = setting(2.0, doc="pose position noise", unit="mm", ge=0, le=1000)
    angle_deg: float = setting(2.0, doc="pose angle noise", unit="deg", ge=0, le=180)
    shape_mm: float = setting(2.0, doc="control-point noise", unit="mm", ge=0, le=1000)


def _goes_around(problem: Any) -> bool:
    """A simulated log whose probe travels at least twice the object's perimeter goes
    around it (``partial_logs`` then changes nothing); a log file: unknown here."""
    sim = problem.data.simulate
    if sim is None:
        return False
    perimeter = float(geometry.polygon_perimeter(problem.object.vertices()))
    return sim.steps * sim.step_mm >= 2.0 * perimeter


def _no_pose(problem: Any) -> bool:
    """No first pose is given (``hold_pose`` then changes nothing)."""
    return problem.estimation.initial_guess.pose is None


@dataclass(frozen=True)
class InitialGuessSpec:
    """Initial guess of the NLP."""

    kind: InitialGuessKind = setting(
        "paper", doc="paper: circle at the origin | truth | truth+noise"
    )
    radius_mm: float | Literal["auto"] = setting(
        "auto",
        doc="initial circle radius; auto: from the contacts alone (the paper used 30)",
        unit="mm",
        gt=0,
        le=MAX_COORD_MM,
    )
    noise: InitialNoiseSpec = setting(
        default_factory=InitialNoiseSpec, doc="perturbation for truth+noise"
    )
    seed: int = setting(0, doc="random seed of the truth+noise perturbation", ge=0, le=MAX_SEED)
    pose: tuple[float, float, float] | None = setting(
        None,
        doc="the first knot's pose [x, y, theta] (centroid frame), e.g. from vision at the "
        "start: mode P dead-reckons the guess from it, mode PS starts there",
        shape=f"[x mm, y mm, theta rad] (|x|, |y| <= {MAX_POSITION_MM:g}, |theta| <= "
        f"{MAX_ANGLE_RAD:g})",
        check=_check_pose,
        legacy=None,
    )
    partial_logs: bool = setting(
        True,
        doc="a log whose contacts do not go once around the object (its normals turn less "
        "than 3/4 of a turn) gets a guess that does not assume a revolution; false: the "
        "paper's guess always",
        legacy=False,
        legacy_equivalent=_goes_around,
    )
    hold_pose: bool = setting(
        True,
        doc="mode P: hold the first knot at pose (a measured pose); false: pose only starts "
        "the guess",
        legacy=False,
        legacy_equivalent=_no_pose,
    )


def _simulated(problem: Any) -> bool:
    """The problem simulates its log (the simulator logs no force: no force check runs, so
    estimation.force_check_deg acts as its legacy null); not several logs (data.logs), whose
    files may have a force stream, checked per log."""
    return problem.data.log is None and not problem.data.logs


def _no_coarse_stage(problem: Any) -> bool:
    """No coarse stage would run for this problem (its default then does what a version
    without ``estimation.continuation`` did)."""
    sim = problem.data.simulate
    if sim is None:  # the log's length is unknown here: do not guess
        return False
    from tactile_nlp.config.coarse import coarse_stage_of

    return coarse_stage_of(problem, sim.steps) is None  # steps >= rows: conservative


@dataclass(frozen=True)
class ContinuationSpec:
    """Coarse-to-fine start (mode PS, paper guess): a smaller problem is solved first."""

    enabled: bool = setting(
        True,
        doc="with more knots than max_knots or more control points than max_points, solve "
        "a coarse problem first (mode PS, paper guess)",
        legacy=False,
        legacy_equivalent=_no_coarse_stage,
    )
    max_knots: int = setting(
        400, doc="coarse stage: at most this many knots", ge=20, le=MAX_KNOTS
    )
    max_points: int = setting(
        8, doc="coarse stage: at most this many control points", ge=3, le=MAX_CONTROL_POINTS
    )
    max_iter: int = setting(
        50, doc="coarse stage: IPOPT iteration cap (it only makes the start)", ge=1,
        le=MAX_ITERATIONS,
    )
    max_substeps: int | None = setting(
        25, doc="coarse stage: estimation.max_substeps (a log sampled finely has many raw "
        "steps a coarse interval: 250 at 100,000 rows on 400 knots, joined into 25); "
        "null: every raw step", ge=1, le=MAX_STEPS, legacy=None, legacy_when=_no_coarse_stage,
    )
    fine_stall_iter: int | None = setting(
        1, doc="the stage after a coarse stage stops once the cost has stalled for this "
        "many iterations (null: the solver's own stall rule, estimation.solver.ipopt's "
        "acceptable_iter, 3 by default): its start is already a converged coarse solve",
        ge=1, le=MAX_ITERATIONS, legacy=None, legacy_when=_no_coarse_stage,
    )


@dataclass(frozen=True)
class ProbeRadiusSearchSpec:
    """Refine the believed probe radius by the solve's cost (see
    tactile_nlp.estimate.radius_search)."""

    enabled: bool = setting(
        False, doc="golden-section search, one warm-started solve per radius tried"
    )
    half_width_mm: float = setting(
        1.0, doc="search [r - half_width, r + half_width] around the belief", unit="mm", gt=0,
        le=100,
    )
    tol_mm: float = setting(
        0.1, doc="final bracket width (each halving of it costs about 1.4 solves)", unit="mm",
        ge=0.001, le=100,
    )


@dataclass(frozen=True)
class OutlineNormalsSpec:
    """Mode P, a known outline: after the solve, each contact's normal is re-derived from
    the outline at the estimated pose (interpolated between knots), clipped into the
    friction cone around the log's force where it has one (force_x, force_y), the contact
    is probe centre - radius * normal, and the problem is solved again warm-started
    (tactile_nlp.data.force_contacts.cone_outline_normals). A logged normal from the force
    is turned by friction while the probe slides; the outline's at the pose is not."""

    passes: int = setting(0, doc="re-derivations (each one more solve); 0: the log's normals",
                          ge=0, le=10, legacy=0)
    G: float = setting(10.0, doc="weight G of the solves with these normals", ge=0, le=1e6,
                       legacy=10.0)
    slide_mm: float | None = setting(
        None, doc="slip of the probe over the object (estimated poses, +-5 rows) at which "
        "the normal goes to the cone's edge; null: never (the normal only kept inside the "
        "cone: the slip read from estimated poses flips sides)", unit="mm", gt=0, le=1000,
        legacy=None)
    agree: bool = setting(
        False, doc="slide only where the log's normals (the import's cone model, its slip "
        "side from the probe's motion) slip to the same side as the estimated poses",
        legacy=False)


def _check_ipopt(options: dict, at: KeyPath) -> dict:
    for k, v in options.items():
        if not isinstance(k, str):
            raise at.expected("option names (strings)", k)
        if isinstance(v, bool) or not isinstance(v, (str, int, float)):
            raise (at / k).expected("a string or number", v)
        if isinstance(v, float) and not np.isfinite(v):
            raise (at / k).expected("a finite number", v)
    return options


@dataclass(frozen=True)
class SolverSpec:
    """IPOPT settings (the YAML's ``estimation.solver``)."""

    method: Literal["ipopt", "structured"] = setting(
        "ipopt", doc="ipopt: IPOPT with MUMPS | structured: a Gauss-Newton SQP that "
        "factorises the KKT system along the pose chain with the shape as a border (the "
        "same NLP and IPOPT's stall rule, except that a step whose model promised over 10x the "
        "stall tolerance does not count as stalled; IPOPT takes over where it fails)",
        legacy="ipopt")
    max_iter: int = setting(500, doc="maximum IPOPT iterations", ge=1, le=MAX_ITERATIONS)
    tol: float = setting(1.0e-8, doc="IPOPT convergence tolerance", gt=0, le=1)
    linear_solver: LinearSolver = setting(
        "mumps", doc="IPOPT linear solver (the wheel ships mumps and spral; HSL: ipopt.hsllib)"
    )
    print_level: int = setting(0, doc="IPOPT verbosity", ge=0, le=12)
    threads: int = setting(
        1,
        doc="threads evaluating the per-knot / per-interval model functions",
        ge=1,
        le=64,
        resource=True,
    )
    ipopt: dict[str, Any] = setting(
        default_factory=dict,
        doc="extra IPOPT options, passed through verbatim",
        expect="a mapping of IPOPT option names to values",
        check=_check_ipopt,
    )


@dataclass(frozen=True)
class SensorNoiseSpec:
    """Noise the posterior covariance assumes (standard deviations); null: from the data."""

    contact_mm: float | None = setting(
        None, doc="contact-point noise (null: estimated from the D residuals)", unit="mm",
        ge=0, le=100, legacy=None)
    normal_deg: float | None = setting(
        None, doc="normal-direction noise (null: estimated from the G residuals)", unit="deg",
        ge=0, le=180, legacy=None)
    motion_pct: float | None = setting(
        None, doc="per-step error of the motion model, % of each step's twist component "
        "(null: method robust estimates it from the residuals, plain takes none)",
        unit="%", ge=0, le=100, legacy=None)


@dataclass(frozen=True)
class UncertaintySpec:
    """Posterior covariance of shape and poses at the solution
    (tactile_nlp.posterior.uncertainty)."""

    # the estimate does not depend on these keys: results of a version without them are
    # kept (legacy: what it computed is what enabled=true computes, without the covariance)
    enabled: bool = setting(
        True, doc="compute the covariance after the last stage (result.json: uncertainty)",
        legacy=True)
    noise: SensorNoiseSpec = setting(
        default_factory=SensorNoiseSpec, doc="sensor noise assumed (null: from the data)")
    method: Literal["robust", "plain"] = setting(
        "robust", doc="robust: the block sandwich (HAC) with the motion model's error "
        "estimated from the residuals, for a model that is wrong | plain: white noise of "
        "the residuals' size, right only where the model is exact", legacy="plain")
    outline_error: bool = setting(
        False, doc="method robust, hard motion: add a motion-model error indexed by the "
        "position on the outline (the same at every visit of a stretch), its size from the "
        "contacts' residuals (docs/uncertainty.md)", legacy=False)
    model_error: str = setting(
        "profile", doc="profile: where estimation.physics.profile holds a model-error level "
        "(tactile-nlp calibrate --model-error: sized against reference poses of other logs "
        "of the same rig), the pose bands are widened by it (docs/uncertainty.md) | a path "
        "(relative to the problem file) to a profile whose level is used, its physics not | "
        "none: the covariance of this log alone",
        expect="profile, none, or a path (string) to a physics profile YAML",
        legacy="none", legacy_when=_no_level)


@dataclass(frozen=True)
class EstimationSpec:
    """Estimator configuration (the NLP solved by IPOPT)."""

    mode: Mode = setting("PS", doc="PS: pose and shape | P: pose only | S: shape only")
    motion: Motion = setting("hard", doc="motion model as hard constraints or soft cost")
    prediction: Prediction = setting(
        "integrated", doc="integrate the motion between samples, or one step"
    )
    subsample: int = setting(
        25, doc="keep every n-th contact-log row (a knot)", ge=1, le=MAX_STEPS
    )
    max_substeps: int | None = setting(
        None, doc="integrated prediction: with k raw steps an interval, runs of "
        "k // max_substeps consecutive raw steps joined into one sub-step (their probe "
        "displacements summed, the middle one's contact and normal): fewer than 2 x "
        "max_substeps sub-steps; null: every raw step", ge=1, le=MAX_STEPS, legacy=None,
    )
    control_points: int = setting(
        8, doc="number of shape control points N", ge=3, le=MAX_CONTROL_POINTS
    )
    weights: WeightsSpec = setting(default_factory=WeightsSpec, doc="cost weights")
    softmin: SoftminSpec = setting(default_factory=SoftminSpec, doc="smooth distance to edges")
    hessian: Hessian = setting("gauss-newton", doc="Hessian approximation")
    robust: Robust = setting("none", doc="robust loss on the D and G residuals")
    robust_scale: float = setting(
        1.0, doc="robust loss scale (mm for D, unit-normal units for G)", gt=0, le=1000
    )
    probe_radius: float | None = setting(
        None,
        doc="radius the estimator believes (null: probe.radius); when set, contacts are "
        "re-derived as probe centre - radius * normal",
        unit="mm",
        gt=0,
        le=MAX_RADIUS_MM,
    )
    probe_radius_search: ProbeRadiusSearchSpec = setting(
        default_factory=ProbeRadiusSearchSpec, doc="refine that radius by the solve's cost"
    )
    free_space_margin_mm: float = setting(
        0.5,
        doc="free-space term (weight F): the probe centre may come this much closer to the "
        "outline than the probe radius before it costs (contact noise, radius error)",
        unit="mm",
        ge=0,
        le=100,
    )
    friction_mu_c: float | None = setting(
        None, doc="mu_c the estimator believes (null: friction.mu_c)", ge=0, le=MAX_MU
    )
    contacts: Literal["fixed", "probe"] = setting(
        "fixed", doc="fixed: the log's contact points and normals are the measurements (D, "
        "G) and the motion model's inputs | probe (mode P, or mode PS over data.logs): the "
        "contact point and normal are functions of the pose (and of the estimated outline), "
        "the outline point closest to the probe centre and the outline's normal there; "
        "measured: the probe centre at the probe radius from the outline (D), the force "
        "direction inside the friction cone around the normal "
        "(weight cone); the motion model pushes at that point along that normal",
        legacy="fixed")
    cone_mu_c: float | None = setting(
        None, doc="contacts probe: mu_c of the friction cone the force direction must lie in "
        "(null: the mu_c the motion model believes)", ge=0, le=MAX_MU, legacy=None)
    cone_direction: Literal["force", "normal"] = setting(
        "force", doc="contacts probe: what the cone term measures against the outline's "
        "normal at the pose: force (the force direction, inside the friction cone of "
        "cone_mu_c) | normal (the log's normals, e.g. an import's normals from the sensor's "
        "torque, which carry the friction angle already: with cone_mu_c 0 the term is a "
        "normal measurement)", legacy="force")
    cone_robust: Literal["none", "huber", "cauchy"] = setting(
        "none", doc="contacts probe: robust loss on the cone term (the angle outside the "
        "friction cone), so that rows far outside it (a force that is not the contact's) do "
        "not drag the pose: none | huber (linear beyond the scale) | cauchy (logarithmic)",
        legacy="none")
    force_check_deg: float | None = setting(
        15.0, doc="a log with a force stream: the estimate is refused (exit 3) where its "
        "centroid moves further than this off the measured force on the object (the "
        "displacement-weighted mean angle over the knot intervals; the pushing model moves "
        "it along the force); null: no such check", unit="deg", gt=0, le=180, legacy=None,
        legacy_when=_simulated)
    motion_accel_scale: float | None = setting(
        None, doc="contacts probe: the motion term's noise grows where the probe speeds up or "
        "slows down (the quasi-static pushing model ignores the object's inertia): its "
        "variance times 1 + (r / this)^2 on a knot interval, r the probe's speed change to "
        "the neighbouring intervals over its median speed, less 0.05 (steady; from the probe "
        "track alone); soft motion only (with hard motion the rows are constraints, which a "
        "factor does not change; set otherwise it is ignored with a warning); on the "
        "held-out real pushes it does not help (docs/real-robots.md); null: every interval "
        "weighted alike", gt=0, le=100, legacy=None)
    motion_still_scale: float | None = setting(
        None, doc="contacts probe: the factor on the motion term's rows on a knot interval "
        "where the probe stands still (it travels under 5 % of the median travel of the "
        "moving intervals, those travelling over 10 % of the largest interval's travel; "
        "from the probe track alone): nothing pushes the object there, so the model's "
        "prediction, no motion, holds whatever the physics, and a large factor keeps the "
        "estimate from drifting where the probe is still (docs/real-robots.md); soft motion "
        "only (set otherwise: ignored with a warning); null: no such factor", gt=0, le=1e4,
        legacy=None)
    cone_scale_deg: float = setting(
        5.0, doc="contacts probe: scale of cone_robust, the angle outside the cone up to which "
        "the cone term stays quadratic", unit="deg", gt=0, le=90, legacy=5.0)
    outline_normals: OutlineNormalsSpec = setting(
        default_factory=OutlineNormalsSpec, doc="mode P: contact normals from the known "
        "outline at the estimated pose, measured by the force through the friction cone")
    limit_surface: LimitSurface = setting(
        "shape",
        doc="shape: c of the estimated shape (uniform pressure), unless estimation.physics.c "
        "estimates it (auto does on a recorded log) | free: c a bounded variable | staged: "
        "shape first, then free",
    )
    c_bounds_scale: tuple[float, float] = setting(
        (0.5, 1.5),
        doc="bounds of a free c relative to c of the initial shape",
        shape="[lo, hi] with 0 < lo < hi <= 10",
        check=_lo_below_hi,
    )
    physics: PhysicsSpec = setting(
        default_factory=PhysicsSpec, doc="what the estimator knows of c, mu_c, the probe offset"
    )
    lift_c: bool = setting(
        False, doc="c a decision variable tied to c(shape) by one constraint instead of a "
        "function of the shape: 40 % fewer KKT nonzeros at T = 10,000, the same optimum, "
        "another path from the guess", legacy=False,
    )
    time_line: TimeLineSpec = setting(
        default_factory=TimeLineSpec, doc="how the log's time line is read (dropouts, losses, gaps)"
    )
    recover: bool = setting(
        True,
        doc="when the main solve's estimate is implausible (tactile_nlp.estimate.plausibility), "
        "try a "
        "coarse restart and a robust restart before giving up",
        legacy=False,
    )
    initial_guess: InitialGuessSpec = setting(
        default_factory=InitialGuessSpec, doc="initial guess of the NLP"
    )
    continuation: ContinuationSpec = setting(
        default_factory=ContinuationSpec, doc="coarse-to-fine start for large T or N"
    )
    solver: SolverSpec = setting(default_factory=SolverSpec, doc="IPOPT settings")
    uncertainty: UncertaintySpec = setting(
        default_factory=UncertaintySpec, doc="posterior covariance at the solution")
