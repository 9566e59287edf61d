"""The settings of a problem file: one frozen dataclass per YAML section, and the schema.

Each field is one YAML key (attribute name = key), declared with
:func:`tactile_nlp.schema.setting`: its default, doc, unit, bounds and, where a rule needs
custom code, its check. The reader, the unknown-key check, ``--set`` overrides and the key
documentation (``tactile-nlp keys``) are all derived from these declarations. Units: mm and
radians; names ending ``_deg`` are degrees, ``_pct`` percent.

A new key is one field here (with its doc and, if its default could change the results of
an older version without it, ``legacy=``), a line in ``problems/square.yaml`` and a test.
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
InitialGuessKind = Literal["paper", "truth", "truth+noise"]
LinearSolver = Literal["mumps", "spral", "ma27", "ma57", "ma86", "ma97"]
Corner = Literal["lower-left", "lower-right", "upper-left", "upper-right"]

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


def _check_polygon(pts: tuple[tuple[float, float], ...], at: KeyPath) -> Any:
    """Each vertex once, >= 3 distinct, counter-clockwise, non-zero area."""
    n = len(pts)
    for i in range(n):
        if pts[i] == pts[(i + 1) % n]:
            raise (at / f"[{(i + 1) % n}]").problem(
                f"repeats the previous vertex {list(pts[i])}; list each vertex once "
                "(do not close the polygon)"
            )
    if len(set(pts)) < 3:
        raise at.expected(">= 3 distinct vertices", [list(p) for p in pts])
    area = float(geometry.polygon_area(np.array(pts, dtype=float)))
    if area < 0:
        raise at.problem(
            f"vertices are clockwise (signed area {area:g} mm^2); list vertices counter-clockwise"
        )
    if area < 1e-9:
        raise at.problem("polygon has zero area")
    return pts


@dataclass(frozen=True)
class EllipseSpec:
    """An ellipse with semi-axes ``a`` (along x) and ``b`` (along y), discretised CCW."""

    a: float = setting(doc="semi-axis along the object x axis", unit="mm", gt=0)
    b: float = setting(doc="semi-axis along the object y axis", unit="mm", gt=0)
    n_vertices: int = setting(64, doc="vertices of the polygon that stands for it", ge=8)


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
        expect="a list of >= 3 vertices [x, y] (mm)",
        check=_check_polygon,
    )
    ellipse: EllipseSpec | None = setting(None, doc="an ellipse, discretised as a polygon")
    pressure_c_scale: float = setting(
        1.0, doc="true limit-surface c = scale * c(uniform pressure); 1: uniform", gt=0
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

    radius: float = setting(5.0, doc="probe radius", unit="mm", gt=0)


@dataclass(frozen=True)
class FrictionSpec:
    """Coulomb friction coefficients."""

    mu_s: float = setting(
        0.25, doc="object-support friction (no effect on quasi-static motion)", ge=0
    )
    mu_c: float = setting(0.25, doc="probe-object friction", ge=0)


# --------------------------------------------------------------------------------------------
# data
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class NoiseSpec:
    """Simulated measurement / motion noise (standard deviations; all zero: noise-free)."""

    contact_mm: float = setting(
        0.0, doc="additive Gaussian noise on contact points", unit="mm", ge=0
    )
    normal_deg: float = setting(0.0, doc="Gaussian rotation of the normals", unit="deg", ge=0)
    motion_pct: float = setting(
        0.0, doc="multiplicative noise on each true motion step", unit="%", ge=0
    )
    probe_mm: float = setting(
        0.0, doc="additive Gaussian noise on probe positions", unit="mm", ge=0
    )


@dataclass(frozen=True)
class OutlierSpec:
    """Gross outliers: this fraction of contact points moved by magnitude_mm, random direction."""

    fraction: float = setting(0.0, doc="fraction of rows corrupted", ge=0, lt=1)
    magnitude_mm: float = setting(20.0, doc="size of the corruption", unit="mm", gt=0)


@dataclass(frozen=True)
class ProbePushSpec:
    """Periodic steep pushes: they fall inside the motion cone, so the contact sticks."""

    every: int = setting(40, doc="period of the steep pushes (0: never)", unit="steps", ge=0)
    steps: int = setting(4, doc="steps of each period pushed steeply", ge=0)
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

    steps: int = setting(10000, doc="number of simulation steps", ge=2)
    step_mm: float = setting(0.2, doc="probe travel per step", unit="mm", gt=0)
    push_angle_deg: float = setting(
        10.0, doc="commanded motion angle from the contact tangent", unit="deg", ge=0, lt=90
    )
    start: Corner | tuple[float, float] = setting(
        "lower-left",
        doc="the probe starts in contact nearest this bounding-box corner or object-frame point",
        shape="[x, y] (mm)",
    )
    initial_pose: tuple[float, float, float] = setting(
        (0.0, 0.0, 0.0), doc="true pose at t = 0", shape="[x mm, y mm, theta rad]"
    )
    noise: NoiseSpec = setting(default_factory=NoiseSpec, doc="measurement / motion noise")
    seed: int = setting(0, doc="random seed of the simulation noise", ge=0)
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


# The cost weights: one key per weighted residual term of the registry (tactile_nlp.terms:
# each term declares its weight's key, default and doc), so a new term brings its key here.
WeightsSpec = make_dataclass(
    "WeightsSpec",
    [(w.key, float, setting(w.default, doc=w.doc, ge=0)) for w in WEIGHTS],
    frozen=True,
)
WeightsSpec.__module__ = __name__  # (make_dataclass's module= needs Python 3.12)
WeightsSpec.__doc__ = "Cost weights of the estimator's residual terms (as in the paper)."


@dataclass(frozen=True)
class SoftminSpec:
    """Smooth minimum used for the distance to the polygon's edges."""

    kind: SoftminKind = setting(
        "weighted", doc="weighted: never below the true distance | logsumexp: biased low at ties"
    )
    temperature_mm: float = setting(
        0.3, doc="smoothing of the distance to the nearest edge", unit="mm", gt=0
    )


@dataclass(frozen=True)
class InitialNoiseSpec:
    """Perturbation of the truth for ``initial_guess.kind: truth+noise`` (std devs)."""

    position_mm: float = setting(2.0, doc="pose position noise", unit="mm", ge=0)
    angle_deg: float = setting(2.0, doc="pose angle noise", unit="deg", ge=0)
    shape_mm: float = setting(2.0, doc="control-point noise", unit="mm", ge=0)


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
    )
    noise: InitialNoiseSpec = setting(
        default_factory=InitialNoiseSpec, doc="perturbation for truth+noise"
    )
    seed: int = setting(0, doc="random seed of the truth+noise perturbation", ge=0)
    pose: tuple[float, float, float] | None = setting(
        None,
        doc="the first knot's pose for a guess; used by mode P/PS guesses when given",
        shape="[x mm, y mm, theta rad]",
        legacy=None,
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
    max_knots: int = setting(400, doc="coarse stage: at most this many knots", ge=20)
    max_points: int = setting(8, doc="coarse stage: at most this many control points", ge=3)
    max_iter: int = setting(
        50, doc="coarse stage: IPOPT iteration cap (it only makes the start)", ge=1
    )


@dataclass(frozen=True)
class ProbeRadiusSearchSpec:
    """Refine the believed probe radius by the solve's cost (see tactile_nlp.radius_search)."""

    enabled: bool = setting(
        False, doc="golden-section search, one warm-started solve per radius tried"
    )
    half_width_mm: float = setting(
        1.0, doc="search [r - half_width, r + half_width] around the belief", unit="mm", gt=0
    )
    tol_mm: float = setting(0.1, doc="final bracket width", unit="mm", gt=0)


def _check_ipopt(options: dict, at: KeyPath) -> dict:
    for k, v in options.items():
        if not isinstance(k, str):
            raise at.expected("option names (strings)", k)
        if not isinstance(v, (str, int, float)):
            raise (at / k).expected("a string or number", v)
    return options


@dataclass(frozen=True)
class SolverSpec:
    """IPOPT settings (the YAML's ``estimation.solver``)."""

    max_iter: int = setting(500, doc="maximum IPOPT iterations", ge=1)
    tol: float = setting(1.0e-8, doc="IPOPT convergence tolerance", gt=0)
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


def _lo_below_hi(v: tuple[float, float], at: KeyPath) -> tuple[float, float]:
    if not 0 < v[0] < v[1]:
        raise at.expected("[lo, hi] with 0 < lo < hi", list(v))
    return v


@dataclass(frozen=True)
class EstimationSpec:
    """Estimator configuration (the NLP solved by IPOPT)."""

    mode: Mode = setting("PS", doc="PS: pose and shape | P: pose only | S: shape only")
    motion: Motion = setting("hard", doc="motion model as hard constraints or soft cost")
    prediction: Prediction = setting(
        "integrated", doc="integrate the motion between samples, or one step"
    )
    subsample: int = setting(25, doc="keep every n-th contact-log row (a knot)", ge=1)
    control_points: int = setting(8, doc="number of shape control points N", ge=3)
    weights: WeightsSpec = setting(default_factory=WeightsSpec, doc="cost weights")
    softmin: SoftminSpec = setting(default_factory=SoftminSpec, doc="smooth distance to edges")
    hessian: Hessian = setting("gauss-newton", doc="Hessian approximation")
    robust: Robust = setting("none", doc="robust loss on the D and G residuals")
    robust_scale: float = setting(
        1.0, doc="robust loss scale (mm for D, unit-normal units for G)", gt=0
    )
    probe_radius: float | None = setting(
        None,
        doc="radius the estimator believes (null: probe.radius); when set, contacts are "
        "re-derived as probe centre - radius * normal",
        unit="mm",
        gt=0,
    )
    probe_radius_search: ProbeRadiusSearchSpec = setting(
        default_factory=ProbeRadiusSearchSpec, doc="refine that radius by the solve's cost"
    )
    friction_mu_c: float | None = setting(
        None, doc="mu_c the estimator believes (null: friction.mu_c)", ge=0
    )
    limit_surface: LimitSurface = setting(
        "shape",
        doc="shape: c of the estimated shape (uniform pressure) | free: c a bounded "
        "variable | staged: shape first, then free",
    )
    c_bounds_scale: tuple[float, float] = setting(
        (0.5, 1.5),
        doc="bounds of a free c relative to c of the initial shape",
        shape="[lo, hi] with 0 < lo < hi",
        check=_lo_below_hi,
    )
    initial_guess: InitialGuessSpec = setting(
        default_factory=InitialGuessSpec, doc="initial guess of the NLP"
    )
    continuation: ContinuationSpec = setting(
        default_factory=ContinuationSpec, doc="coarse-to-fine start for large T or N"
    )
    solver: SolverSpec = setting(default_factory=SolverSpec, doc="IPOPT settings")


# --------------------------------------------------------------------------------------------
# online
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class OnlineSpec:
    """The moving-horizon tracker (``tactile-nlp track``, tactile_nlp.online): the window
    NLP of the last ``window_knots`` knots with an arrival cost, one solve per knot."""

    window_knots: int = setting(20, doc="knots W in the moving window", ge=2)
    solver: Literal["gn", "ipopt", "sqp"] = setting(
        "gn", doc="window solver: gn (max_iter full Gauss-Newton steps) | ipopt "
        "(warm-started) | sqp (sqpmethod with qrqp)")
    max_iter: int = setting(
        3, doc="iteration budget of each window solve (gn: exactly this many steps)", ge=1)
    start_radius_mm: float = setting(
        50.0, doc="radius of the start circle when estimation.initial_guess.radius_mm is "
        "auto (no revolution seen yet to measure it)", unit="mm", gt=0)
    start_revolutions: float = setting(
        1.3, doc="the start-up ends once the knots cover this many revolutions of the "
        "probe (by the paper guess's period): the batch solves the data so far", ge=1)
    shape_prior_mm: float | None = setting(
        20.0, doc="std of the start-up's Gaussian prior holding the control points at the "
        "start circle (null: none); dropped when the start-up ends", unit="mm", gt=0)
    time_unit_s: float = setting(
        0.004, doc="seconds per unit of the log's t (0.004: t counts samples at 250 Hz)",
        unit="s", gt=0)
