"""The settings of a problem file: one frozen dataclass per YAML section, and the schema.

Each field is one YAML key (attribute name = key), declared with
:func:`tactile_nlp.schema.setting`: its default, doc, unit, bounds and, where a rule needs
custom code, its check. The reader, the unknown-key check, ``--set`` overrides and the key
documentation (``tactile-nlp keys``) are all derived from these declarations. Units: mm and
radians; names ending ``_deg`` are degrees, ``_pct`` percent.

A new key is one field here (with its doc and, if its default could change the results of
an older version without it, ``legacy=``), a line in ``problems/square.yaml`` and a test.

Every number has a plausible range, upper bounds included (a 1e300 friction coefficient, 1e9
simulation steps or a 1 km probe are refused with the bound in the message, not run): the
limits, :data:`LIMITS` and the ``le``/``lt`` of each field, are far beyond any committed
problem, sweep or import, and far below what would overflow, exhaust memory or run for
hours. Rules that span sections (a polygon the model can handle,
IPOPT options IPOPT accepts) are the ``*_rule`` functions attached to the problem and the
solver section; whether a log gives the estimator enough knots is checked where a problem is
solved (tactile_nlp.data_checks), since a short log is fine to simulate.
"""

from __future__ import annotations

from dataclasses import dataclass, make_dataclass
from typing import Any, Literal

import numpy as np

from tactile_nlp import geometry
from tactile_nlp.schema import Exclusive, KeyPath, rules, setting
from tactile_nlp.terms import WEIGHTS

Mode = Literal["PS", "P", "S"]
Motion = Literal["hard", "soft"]
Prediction = Literal["integrated", "single"]
SoftminKind = Literal["weighted", "logsumexp"]
Hessian = Literal["gauss-newton", "exact"]
Robust = Literal["none", "huber", "soft_l1"]
LimitSurface = Literal["shape", "free", "staged"]
PhysicsMode = Literal["auto", "known", "staged", "free"]
Counting = Literal["auto", "spacing", "lattice"]
InitialGuessKind = Literal["paper", "truth", "truth+noise"]
LinearSolver = Literal["mumps", "spral", "ma27", "ma57", "ma86", "ma97"]
Corner = Literal["lower-left", "lower-right", "upper-left", "upper-right"]

# Plausibility limits of numbers that appear in several keys (mm, rad)
MAX_COORD_MM = 1.0e4  # a vertex or start point within 10 m of the object frame's origin
MAX_POSITION_MM = 1.0e5  # a pose within 100 m of the world origin
MAX_ANGLE_RAD = 1.0e3  # a pose angle within about 160 turns
MAX_VERTICES = 512  # an outline's vertices (the MIT outlines: <= 99; a simulated step: O(n))
MAX_SEED = 2**32 - 1  # a 32-bit random seed
MAX_MU = 2.0  # a friction coefficient (rubber on rough ground is about 1-2)
MAX_RADIUS_MM = 500.0  # a probe radius
MAX_STEPS = 1_000_000  # simulated steps (12 s of simulation), a knot stride
MAX_KNOTS = 100_000  # knots of a solve: a 400 s log at 250 Hz, unsubsampled (issue 16)
MAX_CONTROL_POINTS = 256  # N (N = 32 takes 1 s at T = 400; the NLP's dense block is 2N wide)
MAX_ITERATIONS = 100_000  # IPOPT iterations
MAX_WEIGHT = 1.0e9  # a cost weight (the stiff-penalty studies use 1e6)

_SQUARE: tuple[tuple[float, float], ...] = (
    (-50.0, -50.0),
    (50.0, -50.0),
    (50.0, 50.0),
    (-50.0, 50.0),
)


def polygon_centroid(v: np.ndarray) -> np.ndarray:
    """Area centroid (2,) of a simple polygon given as (n, 2) vertices."""
    return np.array(geometry.polygon_centroid(np.asarray(v, dtype=float)))


# --------------------------------------------------------------------------------------------
# object, probe, friction
# --------------------------------------------------------------------------------------------


def _within(at: KeyPath, values: tuple[float, ...], limits: tuple[float, ...],
            units: tuple[str, ...]) -> None:
    """Each |value| within its limit; the error names the entry and the limit."""
    for i, (v, lim, unit) in enumerate(zip(values, limits, units)):
        if abs(v) > lim:
            raise (at / f"[{i}]").expected(f"a number with |value| <= {lim:g} {unit}", v)


def _check_polygon(pts: tuple[tuple[float, float], ...], at: KeyPath) -> Any:
    """Each vertex once, >= 3 distinct, coordinates within MAX_COORD_MM, a simple polygon (no
    edge crossing or touching another), counter-clockwise, non-zero area."""
    n = len(pts)
    if n > MAX_VERTICES:
        raise at.expected(f"at most {MAX_VERTICES} vertices", f"{n} vertices")
    for i, p in enumerate(pts):
        _within(at / f"[{i}]", p, (MAX_COORD_MM,) * 2, ("mm",) * 2)
    for i in range(n):
        if pts[i] == pts[(i + 1) % n]:
            raise (at / f"[{(i + 1) % n}]").problem(
                f"repeats the previous vertex {list(pts[i])}; list each vertex once "
                "(do not close the polygon)"
            )
    if len(set(pts)) < 3:
        raise at.expected(">= 3 distinct vertices", [list(p) for p in pts])
    first: dict[tuple[float, float], int] = {}
    for i, p in enumerate(pts):
        if p in first:
            raise (at / f"[{i}]").problem(
                f"repeats vertex [{first[p]}] {list(p)}: the outline touches itself there; "
                "a polygon must be simple (each vertex once, no edge meeting another)"
            )
        first[p] = i
    v = np.array(pts, dtype=float)
    area = float(geometry.polygon_area(v))
    if np.linalg.matrix_rank(v - v[0], tol=1e-9 * max(1.0, float(np.abs(v).max()))) < 2:
        raise at.problem("polygon has zero area (its vertices lie on one line)")
    crossing = geometry.polygon_self_intersections(v)
    if crossing:
        i, j = crossing[0]
        raise at.problem(
            f"edge [{i}]-[{(i + 1) % n}] {list(pts[i])}-{list(pts[(i + 1) % n])} crosses or "
            f"touches edge [{j}]-[{(j + 1) % n}] {list(pts[j])}-{list(pts[(j + 1) % n])}: "
            "a polygon must be simple (a bow-tie or a self-touching outline has no inside "
            "the model can use)"
        )
    if abs(area) < 1e-9:
        raise at.problem("polygon has zero area")
    if area < 0:
        raise at.problem(
            f"vertices are clockwise (signed area {area:g} mm^2); list vertices counter-clockwise"
        )
    return pts


def _check_start(start: Any, at: KeyPath) -> Any:
    if not isinstance(start, str):
        _within(at, start, (MAX_COORD_MM,) * 2, ("mm",) * 2)
    return start


def _check_pose(pose: Any, at: KeyPath) -> Any:
    if pose is not None:
        _within(at, pose, (MAX_POSITION_MM, MAX_POSITION_MM, MAX_ANGLE_RAD), ("mm", "mm", "rad"))
    return pose


@dataclass(frozen=True)
class EllipseSpec:
    """An ellipse with semi-axes ``a`` (along x) and ``b`` (along y), discretised CCW."""

    a: float = setting(doc="semi-axis along the object x axis", unit="mm", gt=0, le=MAX_COORD_MM)
    b: float = setting(doc="semi-axis along the object y axis", unit="mm", gt=0, le=MAX_COORD_MM)
    n_vertices: int = setting(
        64, doc="vertices of the polygon that stands for it", ge=8, le=MAX_VERTICES
    )


@rules(Exclusive(("polygon", "ellipse")))
@dataclass(frozen=True)
class ObjectSpec:
    """The true object shape: exactly one of ``polygon`` / ``ellipse``.

    ``polygon`` is stored as written in the file. The object frame used everywhere else
    (poses, ``vertices()``, ``data.simulate.start`` points) has its origin at the area
    centroid: ``vertices()`` returns the polygon re-centred so that its centroid is (0, 0).
    """

    polygon: tuple[tuple[float, float], ...] | None = setting(
        _SQUARE,
        doc="counter-clockwise vertices [x, y], each once; re-centred on the area centroid",
        min_items=3,
        shape="[x, y] (mm)",
        expect=f"a list of >= 3 vertices [x, y] (at most {MAX_VERTICES}; mm, |x|, |y| <= "
        f"{MAX_COORD_MM:g}) of a simple polygon",
        check=_check_polygon,
    )
    ellipse: EllipseSpec | None = setting(None, doc="an ellipse, discretised as a polygon")
    pressure_c_scale: float = setting(
        1.0, doc="true limit-surface c = scale * c(uniform pressure); 1: uniform", gt=0, le=3
    )

    def raw_vertices(self) -> np.ndarray:
        """Vertices (n, 2) as given (polygon) or generated (ellipse), before re-centring."""
        if self.polygon is not None:
            return np.array(self.polygon, dtype=float)
        assert self.ellipse is not None
        e = self.ellipse
        ang = 2.0 * np.pi * np.arange(e.n_vertices) / e.n_vertices
        return np.column_stack([e.a * np.cos(ang), e.b * np.sin(ang)])

    def centroid(self) -> np.ndarray:
        """Area centroid (2,) of ``raw_vertices()`` in the frame the file uses, mm."""
        return polygon_centroid(self.raw_vertices())

    def vertices(self) -> np.ndarray:
        """CCW vertices (n, 2) of the object in its centroid frame, mm."""
        v = self.raw_vertices()
        return v - polygon_centroid(v)


@dataclass(frozen=True)
class ProbeSpec:
    """The probe: a disc."""

    radius: float = setting(5.0, doc="probe radius", unit="mm", gt=0, le=MAX_RADIUS_MM)


@dataclass(frozen=True)
class FrictionSpec:
    """Coulomb friction coefficients."""

    mu_s: float = setting(
        0.25, doc="object-support friction (no effect on quasi-static motion)", ge=0, le=MAX_MU
    )
    mu_c: float = setting(0.25, doc="probe-object friction", ge=0, le=MAX_MU)


# --------------------------------------------------------------------------------------------
# data
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class NoiseSpec:
    """Simulated measurement / motion noise (standard deviations; all zero: noise-free)."""

    contact_mm: float = setting(
        0.0, doc="additive Gaussian noise on contact points", unit="mm", ge=0, le=100
    )
    normal_deg: float = setting(
        0.0, doc="Gaussian rotation of the normals", unit="deg", ge=0, le=180
    )
    motion_pct: float = setting(
        0.0, doc="multiplicative noise on each true motion step", unit="%", ge=0, le=100
    )
    probe_mm: float = setting(
        0.0, doc="additive Gaussian noise on probe positions", unit="mm", ge=0, le=100
    )


@dataclass(frozen=True)
class OutlierSpec:
    """Gross outliers: this fraction of contact points moved by magnitude_mm, random direction."""

    fraction: float = setting(0.0, doc="fraction of rows corrupted", ge=0, lt=1)
    magnitude_mm: float = setting(
        20.0, doc="size of the corruption", unit="mm", gt=0, le=MAX_COORD_MM
    )


@dataclass(frozen=True)
class ProbePushSpec:
    """Periodic steep pushes: they fall inside the motion cone, so the contact sticks."""

    every: int = setting(
        40, doc="period of the steep pushes (0: never)", unit="steps", ge=0, le=MAX_STEPS
    )
    steps: int = setting(4, doc="steps of each period pushed steeply", ge=0, le=MAX_STEPS)
    angle_deg: float = setting(
        80.0, doc="their angle from the contact tangent", unit="deg", ge=0, lt=90
    )


def _gaps_within_steps(values: dict[str, Any], at: KeyPath) -> None:
    steps = values["steps"]
    for i, (a, b) in enumerate(values["gaps"]):
        if not 0 <= a < b <= steps:
            raise (at / "gaps" / f"[{i}]").expected(
                f"[start_step, end_step] integers with 0 <= start < end <= steps ({steps})",
                [a, b],
            )


@rules(_gaps_within_steps)
@dataclass(frozen=True)
class SimulateSpec:
    """Simulate a push to generate the contact log."""

    steps: int = setting(10000, doc="number of simulation steps", ge=2, le=MAX_STEPS)
    step_mm: float = setting(0.2, doc="probe travel per step", unit="mm", gt=0, le=10)
    push_angle_deg: float = setting(
        10.0, doc="commanded motion angle from the contact tangent", unit="deg", ge=0, lt=90
    )
    start: Corner | tuple[float, float] = setting(
        "lower-left",
        doc="the probe starts in contact nearest this bounding-box corner or object-frame point",
        shape=f"[x, y] (mm, |x|, |y| <= {MAX_COORD_MM:g})",
        check=_check_start,
    )
    initial_pose: tuple[float, float, float] = setting(
        (0.0, 0.0, 0.0),
        doc="true pose at t = 0",
        shape=f"[x mm, y mm, theta rad] (|x|, |y| <= {MAX_POSITION_MM:g}, |theta| <= "
        f"{MAX_ANGLE_RAD:g})",
        check=_check_pose,
    )
    noise: NoiseSpec = setting(default_factory=NoiseSpec, doc="measurement / motion noise")
    seed: int = setting(0, doc="random seed of the simulation noise", ge=0, le=MAX_SEED)
    gaps: tuple[tuple[int, int], ...] = setting(
        (),
        doc="[start_step, end_step) ranges without contact (the probe glides, nothing moves)",
        shape="[start_step, end_step]",
        expect="a list of [start_step, end_step] pairs",
    )
    outliers: OutlierSpec = setting(default_factory=OutlierSpec, doc="injected outliers")
    probe_pushes: ProbePushSpec = setting(
        default_factory=ProbePushSpec, doc="periodic steep, sticking pushes"
    )

    def start_point(self, vertices: np.ndarray) -> np.ndarray:
        """The start point (2,) in the object frame: a bounding-box corner of ``vertices``."""
        if not isinstance(self.start, str):
            return np.array(self.start, dtype=float)
        v = np.asarray(vertices, dtype=float)
        x = v[:, 0].min() if self.start.endswith("left") else v[:, 0].max()
        y = v[:, 1].min() if self.start.startswith("lower") else v[:, 1].max()
        return np.array([x, y])


@rules(Exclusive(("simulate", "log")))
@dataclass(frozen=True)
class DataSpec:
    """Where contact data comes from: exactly one of ``simulate`` / ``log``."""

    simulate: SimulateSpec | None = setting(
        default_factory=SimulateSpec, doc="simulate a push (the default)"
    )
    log: str | None = setting(
        None,
        doc="contact-log CSV, relative to the problem file",
        expect="a path (string) to a contact-log CSV",
    )


# --------------------------------------------------------------------------------------------
# estimation
# --------------------------------------------------------------------------------------------


# --- what the estimator knows of the physics ---------------------------------------------

PHYSICS_QUANTITIES = ("c", "mu_c", "probe_offset")  # PhysicsSpec keys, in this order


def physics_modes(problem: Any) -> dict[str, str]:
    """How each physics quantity enters the estimate of ``problem``: known | staged | free.

    ``auto`` is free for a recorded log (``data.log``: the physics of a real rig is unknown;
    with its prior, an estimated c no longer runs to its bound from the paper's guess) and
    known for a simulated one (the problem file's physics made the data);
    ``estimation.limit_surface: free | staged`` frees c whatever ``physics.c`` says."""
    est = problem.estimation
    log = problem.data.log is not None
    modes = {}
    for q in PHYSICS_QUANTITIES:
        m = getattr(est.physics, q)
        modes[q] = ("free" if log else "known") if m == "auto" else m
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
    a solve with it known, warm-started. ``auto``: free for a recorded log (data.log), known
    for a simulated one."""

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
        (0.05, 1.0), doc="bounds of an estimated mu_c", shape="[lo, hi] with 0 < lo < hi <= 10",
        check=_lo_below_hi, legacy=(0.05, 1.0),
    )
    probe_offset_bounds_mm: tuple[float, float] = setting(
        (-3.0, 3.0), doc="bounds of an estimated probe-radius offset", unit="mm",
        shape="[lo, hi] with lo < hi", check=_lo_below_hi_any, legacy=(-3.0, 3.0),
    )
    probe_offset_mm: float = setting(
        0.0, doc="probe-radius offset the estimator believes: its value when known, its prior "
        "mean when estimated", unit="mm", ge=-100, le=100, legacy=0.0,
    )
    profile: str | None = setting(
        None, doc="physics profile (tactile-nlp calibrate), relative to the problem file: c "
        "(as c_scale), mu_c and the probe offset known at its values, the limit surface the "
        "shape's; null: none", expect="a path (string) to a physics profile YAML",
        legacy=None,
    )


@dataclass(frozen=True)
class TimeLineSpec:
    """How the log's time line is read (tactile_nlp.timeline): which missing samples a push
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


# The cost weights: one key per weighted residual term of the registry (tactile_nlp.terms:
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


def _no_coarse_stage(problem: Any) -> bool:
    """No coarse stage would run for this problem (its default then does what a version
    without ``estimation.continuation`` did)."""
    sim = problem.data.simulate
    if sim is None:  # the log's length is unknown here: do not guess
        return False
    from tactile_nlp.pipeline import coarse_stage_of  # (pipeline imports these settings)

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


@dataclass(frozen=True)
class ProbeRadiusSearchSpec:
    """Refine the believed probe radius by the solve's cost (see tactile_nlp.radius_search)."""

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


def _check_ipopt(options: dict, at: KeyPath) -> dict:
    for k, v in options.items():
        if not isinstance(k, str):
            raise at.expected("option names (strings)", k)
        if isinstance(v, bool) or not isinstance(v, (str, int, float)):
            raise (at / k).expected("a string or number", v)
        if isinstance(v, float) and not np.isfinite(v):
            raise (at / k).expected("a finite number", v)
    return options


def ipopt_accepts_rule(values: dict[str, Any], at: KeyPath) -> None:
    """IPOPT accepts the options (names, types, ranges, the linear solver): tried on a
    one-variable problem now, not found out after the simulation (tactile_nlp.ipopt_check)."""
    if not values["ipopt"] and values["linear_solver"] == "mumps":
        return  # the defaults: IPOPT takes them
    from tactile_nlp.ipopt_check import option_problem

    found = option_problem(values["linear_solver"], values["ipopt"])
    if found is not None:
        key, message = found
        raise (at / key).problem(message)


@rules(ipopt_accepts_rule)
@dataclass(frozen=True)
class SolverSpec:
    """IPOPT settings (the YAML's ``estimation.solver``)."""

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
        "(null: none; the residuals cannot tell it)", unit="%", ge=0, le=100, legacy=None)


@dataclass(frozen=True)
class UncertaintySpec:
    """Posterior covariance of shape and poses at the solution (tactile_nlp.uncertainty)."""

    # the estimate does not depend on these keys: results of a version without them are
    # kept (legacy: what it computed is what enabled=true computes, without the covariance)
    enabled: bool = setting(
        True, doc="compute the covariance after the last stage (result.json: uncertainty)",
        legacy=True)
    noise: SensorNoiseSpec = setting(
        default_factory=SensorNoiseSpec, doc="sensor noise assumed (null: from the data)")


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
        doc="when the main solve's estimate is implausible (tactile_nlp.plausibility), try a "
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


# --------------------------------------------------------------------------------------------
# Rules that span sections (attached to the problem in tactile_nlp.problem)
# --------------------------------------------------------------------------------------------


def polygon_fits_the_model_rule(values: dict[str, Any], at: KeyPath) -> None:
    """A non-convex outline only as the known shape of a recorded log (mode P): the
    simulator and the estimated shape (modes PS, S) assume a convex object, which a round
    probe touches everywhere; into a concavity narrower than the probe it cannot reach."""
    obj, data, est = values["object"], values["data"], values["estimation"]
    if obj.polygon is None:
        return
    reflex = geometry.reflex_vertices(np.array(obj.polygon, dtype=float))
    if not len(reflex) or (data.log is not None and est.mode == "P"):
        return
    i = int(reflex[0])
    use = "data.simulate" if data.simulate is not None else f"estimation.mode {est.mode}"
    raise (at / "object" / "polygon").problem(
        f"not convex: the outline turns inwards at vertex [{i}] {list(obj.polygon[i])}"
        + (f" (and {len(reflex) - 1} more)" if len(reflex) > 1 else "")
        + f"; {use} needs a convex object (the simulator and the estimated shape assume one: "
        "a round probe cannot follow a concavity narrower than itself); a non-convex outline "
        "is accepted as the known shape of a recorded log (data.log with estimation.mode P)"
    )


def simulated_rows(sim: SimulateSpec) -> int:
    """Rows of the log ``sim`` makes: its steps less those inside gaps (the last is kept)."""
    inside = np.zeros(sim.steps, dtype=bool)
    for a, b in sim.gaps:
        inside[a:b] = True
    inside[-1] = False
    return int(sim.steps - inside.sum())


PROBLEM_RULES = (polygon_fits_the_model_rule,)


# --------------------------------------------------------------------------------------------
# online
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class OnlineSpec:
    """The moving-horizon tracker (``tactile-nlp track``, tactile_nlp.online): the window
    NLP of the last ``window_knots`` knots with an arrival cost, one solve per knot."""

    window_knots: int = setting(20, doc="knots W in the moving window", ge=2, le=10_000)
    solver: Literal["gn", "ipopt", "sqp"] = setting(
        "gn", doc="window solver: gn (max_iter full Gauss-Newton steps) | ipopt "
        "(warm-started) | sqp (sqpmethod with qrqp)")
    max_iter: int = setting(
        3, doc="iteration budget of each window solve (gn: exactly this many steps)", ge=1,
        le=1000)
    start_radius_mm: float = setting(
        50.0, doc="radius of the start circle when estimation.initial_guess.radius_mm is "
        "auto (no revolution seen yet to measure it)", unit="mm", gt=0, le=MAX_RADIUS_MM)
    start_revolutions: float = setting(
        1.3, doc="the start-up ends once the knots cover this many revolutions of the "
        "probe (by the paper guess's period): the batch solves the data so far", ge=1, le=100)
    shape_prior_mm: float | None = setting(
        20.0, doc="std of the start-up's Gaussian prior holding the control points at the "
        "start circle (null: none); dropped when the start-up ends", unit="mm", gt=0,
        le=1000)
    time_unit_s: float = setting(
        0.004, doc="seconds per unit of the log's t (0.004: t counts samples at 250 Hz)",
        unit="s", gt=0, le=3600)
