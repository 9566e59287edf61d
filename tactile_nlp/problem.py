"""Problem files: the YAML schema, its validation, and ``key.path=value`` overrides.

A problem file describes the object, probe, friction, where the contact data comes from
(simulation or a recorded log) and how the estimator is configured. Every key is optional
except the ellipse semi-axes; defaults are the dataclass defaults below (the paper's set-up).
Units: mm and radians; names ending ``_deg`` are degrees, ``_pct`` percent.

Validation is strict so that a typo never silently falls back to a default: unknown keys,
wrong types (``True`` is not a number), out-of-range values and malformed YAML all raise
:class:`ProblemError` whose message names the file, the key path and what was expected.
"""

from __future__ import annotations

import copy
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, get_args

import numpy as np
import yaml

from tactile_nlp import geometry
from tactile_nlp.fileio import jsonable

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


class ProblemError(ValueError):
    """Invalid problem file or override; the message names the file, key path and expectation."""

    def __init__(self, source: str, key: str, message: str) -> None:
        self.source = source  # file name (or "<dict>") the problem came from
        self.key = key  # dotted key path of the offending value ("" for file-level errors)
        self.detail = message  # what was wrong / expected
        super().__init__(f"{source}: {key}: {message}" if key else f"{source}: {message}")


# --------------------------------------------------------------------------------------------
# Dataclasses, one per YAML section. Attribute names are exactly the YAML keys.
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class EllipseSpec:
    """An ellipse with semi-axes ``a`` (along x) and ``b`` (along y), discretised CCW."""

    a: float  # semi-axis along the object x axis, mm, > 0
    b: float  # semi-axis along the object y axis, mm, > 0
    n_vertices: int = 64  # number of polygon vertices of the discretisation, >= 8


@dataclass(frozen=True)
class ObjectSpec:
    """The true object shape: exactly one of ``polygon`` / ``ellipse``.

    ``polygon`` is stored as written in the file. The object frame used everywhere else
    (poses, ``vertices()``, ``data.simulate.start`` points) has its origin at the area
    centroid: ``vertices()`` returns the polygon re-centred so that its centroid is (0, 0).
    """

    polygon: tuple[tuple[float, float], ...] | None = _SQUARE  # CCW vertices [x, y], mm
    ellipse: EllipseSpec | None = None  # alternative to polygon
    pressure_c_scale: float = 1.0  # true limit-surface c = scale * c(uniform pressure), > 0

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
        return np.array(geometry.polygon_centroid(self.raw_vertices()))

    def vertices(self) -> np.ndarray:
        """CCW vertices (n, 2) of the object in its centroid frame, mm."""
        v = self.raw_vertices()
        return v - np.array(geometry.polygon_centroid(v))


@dataclass(frozen=True)
class ProbeSpec:
    """The probe: a disc."""

    radius: float = 5.0  # probe radius, mm, > 0


@dataclass(frozen=True)
class FrictionSpec:
    """Friction coefficients."""

    mu_s: float = 0.25  # object-support friction, >= 0 (no effect on quasi-static motion)
    mu_c: float = 0.25  # probe-object friction, >= 0


@dataclass(frozen=True)
class NoiseSpec:
    """Simulated measurement / motion noise (standard deviations)."""

    contact_mm: float = 0.0  # additive Gaussian noise on observed contact points, mm
    normal_deg: float = 0.0  # Gaussian rotation of observed normals, degrees
    motion_pct: float = 0.0  # multiplicative noise on each true motion step, percent
    probe_mm: float = 0.0  # additive Gaussian noise on observed probe positions, mm


@dataclass(frozen=True)
class OutlierSpec:
    """Gross outliers injected into the observed contact points."""

    fraction: float = 0.0  # fraction of rows corrupted, in [0, 1)
    magnitude_mm: float = 20.0  # size of the corruption, mm, > 0


@dataclass(frozen=True)
class ProbePushSpec:
    """Periodic steep pushes: they fall inside the motion cone, so the contact sticks."""

    every: int = 40  # period in steps (0: never)
    steps: int = 4  # steps of each period pushed steeply
    angle_deg: float = 80.0  # their angle from the contact tangent, degrees, [0, 90)


@dataclass(frozen=True)
class SimulateSpec:
    """Simulate a push to generate the contact log."""

    steps: int = 10000  # number of simulation steps, >= 2
    step_mm: float = 0.2  # probe travel per step, mm, > 0
    push_angle_deg: float = 10.0  # commanded motion angle from the contact tangent, [0, 90)
    start: Corner | tuple[float, float] = "lower-left"  # corner name or [x, y] in object frame
    initial_pose: tuple[float, float, float] = (0.0, 0.0, 0.0)  # true [x mm, y mm, theta rad]
    noise: NoiseSpec = field(default_factory=NoiseSpec)  # measurement / motion noise
    seed: int = 0  # random seed of the simulation noise, >= 0
    gaps: tuple[tuple[int, int], ...] = ()  # [start_step, end_step) ranges with no contact
    outliers: OutlierSpec = field(default_factory=OutlierSpec)  # injected outliers
    probe_pushes: ProbePushSpec = field(default_factory=ProbePushSpec)  # steep, sticking pushes

    def start_point(self, vertices: np.ndarray) -> np.ndarray:
        """The start point (2,) in the object frame: a bounding-box corner of ``vertices``."""
        if not isinstance(self.start, str):
            return np.array(self.start, dtype=float)
        v = np.asarray(vertices, dtype=float)
        x = v[:, 0].min() if self.start.endswith("left") else v[:, 0].max()
        y = v[:, 1].min() if self.start.startswith("lower") else v[:, 1].max()
        return np.array([x, y])


@dataclass(frozen=True)
class DataSpec:
    """Where contact data comes from: exactly one of ``simulate`` / ``log``."""

    simulate: SimulateSpec | None = field(default_factory=SimulateSpec)  # simulate a push
    log: str | None = None  # contact-log CSV path, relative to the problem file


@dataclass(frozen=True)
class WeightsSpec:
    """Cost weights of the estimator's residual groups, each >= 0."""

    D: float = 10.0  # contact point on the boundary (distance)
    G: float = 0.5  # normal agreement
    K: float = 1.0  # linear motion gap (pose j+1 vs the model's prediction from pose j)
    L: float = 10.0  # angular motion gap
    S: float = 1.0  # shape regularisation


@dataclass(frozen=True)
class SoftminSpec:
    """Smooth minimum used for the distance to the polygon's edges."""

    kind: SoftminKind = "weighted"  # weighted | logsumexp
    temperature_mm: float = 0.3  # smoothing temperature, mm, > 0


@dataclass(frozen=True)
class InitialNoiseSpec:
    """Perturbation of the truth for ``initial_guess.kind: truth+noise`` (std devs)."""

    position_mm: float = 2.0  # pose position noise, mm, >= 0
    angle_deg: float = 2.0  # pose angle noise, degrees, >= 0
    shape_mm: float = 2.0  # control-point noise, mm, >= 0


@dataclass(frozen=True)
class InitialGuessSpec:
    """Initial guess of the NLP."""

    kind: InitialGuessKind = "paper"  # paper (circle) | truth | truth+noise
    # radius of the initial circle shape, mm, > 0; "auto": the contacts' mean distance from
    # their running centre over one revolution (from data alone); the paper used 30 mm
    radius_mm: float | str = "auto"
    noise: InitialNoiseSpec = field(default_factory=InitialNoiseSpec)  # for truth+noise
    seed: int = 0  # seed of the truth+noise perturbation, >= 0


@dataclass(frozen=True)
class ContinuationSpec:
    """Coarse-to-fine start (mode PS, paper guess): a smaller problem is solved first."""

    enabled: bool = True  # solve the coarse problem first when the requested one is larger
    max_knots: int = 400  # coarse stage: at most this many knots, >= 20
    max_points: int = 8  # coarse stage: at most this many control points, >= 3
    max_iter: int = 50  # coarse stage: IPOPT iteration cap (it only makes the start), >= 1


@dataclass(frozen=True)
class ProbeRadiusSearchSpec:
    """Refine the believed probe radius by the solve's cost (see tactile_nlp.radius_search)."""

    enabled: bool = False  # search (contacts re-derived from probe centre - r * normal)
    half_width_mm: float = 1.0  # search [r - half_width, r + half_width] around the belief, > 0
    tol_mm: float = 0.1  # final bracket width, mm, > 0


@dataclass(frozen=True)
class SolverSpec:
    """IPOPT settings."""

    max_iter: int = 500  # maximum IPOPT iterations, >= 1
    tol: float = 1.0e-8  # IPOPT convergence tolerance, > 0
    linear_solver: LinearSolver = "mumps"  # IPOPT linear solver
    print_level: int = 0  # IPOPT print level, 0..12
    threads: int = 1  # threads evaluating the per-knot / per-interval model functions, >= 1
    ipopt: dict[str, Any] = field(default_factory=dict)  # extra IPOPT options, verbatim


@dataclass(frozen=True)
class EstimationSpec:
    """Estimator configuration."""

    mode: Mode = "PS"  # PS: pose and shape, P: pose only (true shape), S: shape only (true poses)
    motion: Motion = "hard"  # motion model as constraints (hard) or cost (soft)
    prediction: Prediction = "integrated"  # integrate motion between samples or single step
    subsample: int = 25  # keep every n-th contact-log row, >= 1
    control_points: int = 8  # number of shape control points N, >= 3
    weights: WeightsSpec = field(default_factory=WeightsSpec)  # cost weights
    softmin: SoftminSpec = field(default_factory=SoftminSpec)  # smooth distance to edges
    hessian: Hessian = "gauss-newton"  # Hessian approximation
    robust: Robust = "none"  # robust loss on D and G residuals
    robust_scale: float = 1.0  # robust loss scale (mm for D, unit-normal units for G), > 0
    probe_radius: float | None = None  # radius the estimator believes, mm; None: probe.radius
    probe_radius_search: ProbeRadiusSearchSpec = field(default_factory=ProbeRadiusSearchSpec)
    friction_mu_c: float | None = None  # mu_c the estimator believes; None: friction.mu_c
    # c from the estimated shape, c free (bounded), or staged: shape first, then free warm-started
    limit_surface: LimitSurface = "shape"
    c_bounds_scale: tuple[float, float] = (0.5, 1.5)  # free-c bounds relative to initial c
    initial_guess: InitialGuessSpec = field(default_factory=InitialGuessSpec)  # initial guess
    # coarse-to-fine start for large T or N (see tactile_nlp.continuation)
    continuation: ContinuationSpec = field(default_factory=ContinuationSpec)
    solver: SolverSpec = field(default_factory=SolverSpec)  # IPOPT settings


@dataclass(frozen=True)
class Problem:
    """A validated problem: true object, probe, friction, data source and estimator settings."""

    name: str  # problem name (default: the file stem)
    object: ObjectSpec = field(default_factory=ObjectSpec)  # true object
    probe: ProbeSpec = field(default_factory=ProbeSpec)  # true probe
    friction: FrictionSpec = field(default_factory=FrictionSpec)  # true friction
    data: DataSpec = field(default_factory=DataSpec)  # data source
    estimation: EstimationSpec = field(default_factory=EstimationSpec)  # estimator settings
    base_dir: Path = field(default=Path("."), compare=False)  # directory of the YAML file
    source: str = field(default="<dict>", compare=False)  # file name used in error messages

    def log_path(self) -> Path | None:
        """Path of ``data.log`` resolved relative to ``base_dir``; None when simulating."""
        if self.data.log is None:
            return None
        p = Path(self.data.log).expanduser()
        return p if p.is_absolute() else self.base_dir / p

    def estimator_probe_radius(self) -> float:
        """Probe radius the estimator uses (``estimation.probe_radius`` or ``probe.radius``)."""
        r = self.estimation.probe_radius
        return self.probe.radius if r is None else r

    def estimator_mu_c(self) -> float:
        """Probe-object friction the estimator uses (``estimation.friction_mu_c`` or true)."""
        m = self.estimation.friction_mu_c
        return self.friction.mu_c if m is None else m

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-able dict with all defaults filled in; round-trips via problem_from_dict."""
        obj: dict[str, Any] = {}
        if self.object.polygon is not None:
            obj["polygon"] = _plain(self.object.polygon)
        else:
            obj["ellipse"] = _plain(self.object.ellipse)
        obj["pressure_c_scale"] = self.object.pressure_c_scale
        data: dict[str, Any] = {}
        if self.data.simulate is not None:
            data["simulate"] = _plain(self.data.simulate)
        else:
            data["log"] = self.data.log
        return {
            "name": self.name,
            "object": obj,
            "probe": _plain(self.probe),
            "friction": _plain(self.friction),
            "data": data,
            "estimation": _plain(self.estimation),
        }


def _signed_area(v: np.ndarray) -> float:
    return float(geometry.polygon_area(np.asarray(v, dtype=float)))


def _plain(x: Any) -> Any:
    """Dataclasses / tuples / Paths -> dicts / lists / str, recursively (JSON-able); an
    ``.inf`` a file gave stays a float, so that the dict round-trips."""
    return jsonable(x, finite=False)


# --------------------------------------------------------------------------------------------
# Schema of allowed keys (single source of truth for unknown-key checks and overrides).
# None: a leaf value; dict: a section; _FREE: a mapping with arbitrary keys.
# --------------------------------------------------------------------------------------------

_FREE = "<free mapping>"
_NOISE_KEYS = {"contact_mm": None, "normal_deg": None, "motion_pct": None, "probe_mm": None}
_SCHEMA: dict[str, Any] = {
    "name": None,
    "object": {
        "polygon": None,
        "ellipse": {"a": None, "b": None, "n_vertices": None},
        "pressure_c_scale": None,
    },
    "probe": {"radius": None},
    "friction": {"mu_s": None, "mu_c": None},
    "data": {
        "simulate": {
            "steps": None,
            "step_mm": None,
            "push_angle_deg": None,
            "start": None,
            "initial_pose": None,
            "noise": _NOISE_KEYS,
            "seed": None,
            "gaps": None,
            "outliers": {"fraction": None, "magnitude_mm": None},
            "probe_pushes": {"every": None, "steps": None, "angle_deg": None},
        },
        "log": None,
    },
    "estimation": {
        "mode": None,
        "motion": None,
        "prediction": None,
        "subsample": None,
        "control_points": None,
        "weights": {"D": None, "G": None, "K": None, "L": None, "S": None},
        "softmin": {"kind": None, "temperature_mm": None},
        "hessian": None,
        "robust": None,
        "robust_scale": None,
        "probe_radius": None,
        "probe_radius_search": {"enabled": None, "half_width_mm": None, "tol_mm": None},
        "friction_mu_c": None,
        "limit_surface": None,
        "c_bounds_scale": None,
        "initial_guess": {
            "kind": None,
            "radius_mm": None,
            "noise": {"position_mm": None, "angle_deg": None, "shape_mm": None},
            "seed": None,
        },
        "continuation": {"enabled": None, "max_knots": None, "max_points": None, "max_iter": None},
        "solver": {
            "max_iter": None,
            "tol": None,
            "linear_solver": None,
            "print_level": None,
            "threads": None,
            "ipopt": _FREE,
        },
    },
}
# Sections where exactly one of two keys may be given (an override replacing one drops the other).
_EXCLUSIVE = {("object",): ("polygon", "ellipse"), ("data",): ("simulate", "log")}


def _schema_at(path: tuple[str, ...]) -> Any:
    node: Any = _SCHEMA
    for k in path:
        node = node[k]
    return node


# --------------------------------------------------------------------------------------------
# YAML loading: reject duplicate keys, accept YAML 1.2 floats such as 1e-8.
# --------------------------------------------------------------------------------------------


class _Loader(yaml.SafeLoader):
    """SafeLoader that rejects duplicate keys and reads ``1e-8`` as a float (YAML 1.2)."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        seen: set[Any] = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            if key in seen:
                raise yaml.constructor.ConstructorError(
                    None, None, f"duplicate key {key!r}", key_node.start_mark
                )
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(
        r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
        |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
        |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
        |[-+]?\.(?:inf|Inf|INF)
        |\.(?:nan|NaN|NAN))$""",
        re.X,
    ),
    list("-+0123456789."),
)


def _yaml_load(text: str) -> Any:
    return yaml.load(text, Loader=_Loader)  # noqa: S506 - _Loader is a SafeLoader


def _yaml_error(source: str, exc: yaml.YAMLError, what: str = "invalid YAML") -> ProblemError:
    mark = getattr(exc, "problem_mark", None)
    problem = getattr(exc, "problem", None) or str(exc)
    if mark is not None:
        return ProblemError(source, "", f"line {mark.line + 1}: {what}: {problem}")
    return ProblemError(source, "", f"{what}: {problem}")


# --------------------------------------------------------------------------------------------
# Public entry points
# --------------------------------------------------------------------------------------------


def read_yaml_mapping(
    path: str | Path, *, source: str | None = None, key: str = "", what: str = "file"
) -> dict:
    """Read a YAML file whose top level must be a mapping (problem and sweep files).

    Errors are :class:`ProblemError`: an unreadable file is reported under ``source`` and
    ``key`` (default: the file itself) as "cannot read {what}"; bad YAML and a non-mapping
    top level are reported against the file itself.
    """
    path = Path(path)
    file = str(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        where = f"cannot read {what}" if source is None else f"cannot read {what} {file!r}"
        raise ProblemError(
            file if source is None else source, key, f"{where}: {exc.strerror or exc}"
        ) from exc
    try:
        d = _yaml_load(text)
    except yaml.YAMLError as exc:
        raise _yaml_error(file, exc) from exc
    if not isinstance(d, dict):
        raise ProblemError(file, "", f"expected a mapping at the top level, got {_got(d)}")
    return d


def load_problem(path: str | Path, overrides: list[str] | None = None) -> Problem:
    """Read a problem YAML file, apply ``key.path=value`` overrides, and validate it."""
    path = Path(path)
    source = str(path)
    d = read_yaml_mapping(path)
    if overrides:
        d = apply_overrides(d, overrides, source)
    return problem_from_dict(d, source, base_dir=path.parent, default_name=path.stem)


def apply_overrides(d: dict, overrides: list[str], source: str) -> dict:
    """Return a deep copy of ``d`` with ``key.path=value`` overrides applied (YAML values).

    Setting one of a mutually exclusive pair as a whole (``data.log=x.csv``,
    ``object.ellipse={a: 60, b: 40}``) drops the other (``data.simulate``, ``object.polygon``).
    """
    out = copy.deepcopy(d)
    for ov in overrides:
        key, sep, text = ov.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ProblemError(source, "", f"override {ov!r}: expected key.path=value")
        parts = tuple(key.split("."))
        node: Any = _SCHEMA
        for i, k in enumerate(parts):
            if node is _FREE:
                break
            if not isinstance(node, dict) or k not in node:
                where = ".".join(parts[:i]) or "top level"
                allowed = ", ".join(node) if isinstance(node, dict) else "none (a value)"
                raise ProblemError(
                    source,
                    ".".join(parts[: i + 1]),
                    f"override {ov!r}: unknown key {k!r} under {where}; allowed: {allowed}",
                )
            node = node[k]
        try:
            value = _yaml_load(text) if text.strip() else None
        except yaml.YAMLError as exc:
            raise ProblemError(source, key, f"override {ov!r}: invalid YAML value") from exc
        target: Any = out
        for i, k in enumerate(parts[:-1]):
            nxt = target.get(k)
            if not isinstance(nxt, dict):
                if nxt is not None:
                    raise ProblemError(
                        source,
                        ".".join(parts[: i + 1]),
                        f"override {ov!r}: expected a mapping here, got {_got(nxt)}",
                    )
                nxt = target[k] = {}
            target = nxt
        target[parts[-1]] = value
        pair = _EXCLUSIVE.get(parts[:-1])
        if pair and parts[-1] in pair:
            target.pop(pair[1] if parts[-1] == pair[0] else pair[0], None)
    return out


def problem_from_dict(
    d: dict,
    source: str = "<dict>",
    *,
    base_dir: str | Path | None = None,
    default_name: str | None = None,
) -> Problem:
    """Validate a problem dict (as read from YAML) and build a :class:`Problem`.

    ``base_dir`` resolves relative paths (default: the current directory); ``default_name``
    is used when ``name`` is absent (default: the stem of ``source`` or ``"problem"``).
    """
    r = _Reader(source, d, ())
    if default_name is None:
        default_name = "problem" if source.startswith("<") else Path(source).stem
    name = r.get("name", default_name)
    if not isinstance(name, str) or not name.strip():
        raise r.error("name", "expected a non-empty string", name)
    return Problem(
        name=name,
        object=_parse_object(r.sub("object")),
        probe=ProbeSpec(radius=r.sub("probe").num("radius", ProbeSpec.radius, gt=0)),
        friction=_parse_friction(r.sub("friction")),
        data=_parse_data(r.sub("data")),
        estimation=_parse_estimation(r.sub("estimation")),
        base_dir=Path(base_dir) if base_dir is not None else Path("."),
        source=source,
    )


# --------------------------------------------------------------------------------------------
# Validation helpers
# --------------------------------------------------------------------------------------------


def _got(v: Any) -> str:
    s = repr(v)
    return s if len(s) <= 60 else s[:57] + "..."


def _is_num(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _range_text(gt: float | None, ge: float | None, lt: float | None, le: float | None) -> str:
    parts = []
    if gt is not None:
        parts.append(f"> {gt:g}")
    if ge is not None:
        parts.append(f">= {ge:g}")
    if lt is not None:
        parts.append(f"< {lt:g}")
    if le is not None:
        parts.append(f"<= {le:g}")
    return " and ".join(parts)


class _Reader:
    """Reads one mapping section, checking keys against the schema; errors carry the path."""

    def __init__(self, source: str, d: Any, path: tuple[str, ...]) -> None:
        self.source = source
        self.path = path
        self.schema = _schema_at(path)
        if d is None:
            d = {}
        if not isinstance(d, dict):
            raise ProblemError(source, self.key(), f"expected a mapping, got {_got(d)}")
        unknown = [k for k in d if k not in self.schema]
        if unknown:
            k = unknown[0]
            raise ProblemError(
                source,
                self.key(str(k)),
                f"unknown key {str(k)!r}; allowed keys: {', '.join(self.schema)}",
            )
        self.d = d

    def key(self, k: str | None = None) -> str:
        parts = self.path + ((k,) if k is not None else ())
        return ".".join(parts) if parts else "top level"

    def error(self, k: str, expected: str, got: Any) -> ProblemError:
        return ProblemError(self.source, self.key(k), f"{expected}, got {_got(got)}")

    def has(self, k: str) -> bool:
        return self.d.get(k) is not None

    def get(self, k: str, default: Any) -> Any:
        return self.d.get(k, default)

    def sub(self, k: str) -> _Reader:
        return _Reader(self.source, self.d.get(k), self.path + (k,))

    def num(
        self,
        k: str,
        default: float | None,
        *,
        gt: float | None = None,
        ge: float | None = None,
        lt: float | None = None,
        le: float | None = None,
        nullable: bool = False,
    ) -> Any:
        v = self.d.get(k, default)
        if v is None and nullable:
            return None
        return _check_num(self, k, v, gt=gt, ge=ge, lt=lt, le=le, nullable=nullable)

    def int(self, k: str, default: int, *, ge: int | None = None, le: int | None = None) -> int:
        v = self.d.get(k, default)
        rng = _range_text(None, ge, None, le)
        expected = "expected an integer" + (f" {rng}" if rng else "")
        if not isinstance(v, int) or isinstance(v, bool):
            raise self.error(k, expected, v)
        if (ge is not None and v < ge) or (le is not None and v > le):
            raise self.error(k, expected, v)
        return v

    def flag(self, k: str, default: bool) -> bool:
        v = self.d.get(k, default)
        if not isinstance(v, bool):
            raise self.error(k, "expected true or false", v)
        return v

    def choice(self, k: str, default: str, lit: Any) -> Any:
        choices = get_args(lit)
        v = self.d.get(k, default)
        if v not in choices or not isinstance(v, str):
            raise self.error(k, f"expected one of {' | '.join(choices)}", v)
        return v


def _check_num(
    r: _Reader,
    k: str,
    v: Any,
    *,
    gt: float | None = None,
    ge: float | None = None,
    lt: float | None = None,
    le: float | None = None,
    nullable: bool = False,
    label: str | None = None,
) -> float:
    rng = _range_text(gt, ge, lt, le)
    expected = ("expected null or a number" if nullable else "expected a number") + (
        f" {rng}" if rng else ""
    )
    key = label or k
    if not _is_num(v) or not math.isfinite(v):
        raise r.error(key, expected, v)
    bad = (
        (gt is not None and not v > gt)
        or (ge is not None and not v >= ge)
        or (lt is not None and not v < lt)
        or (le is not None and not v <= le)
    )
    if bad:
        raise r.error(key, expected, v)
    return float(v)


def _num_list(r: _Reader, k: str, v: Any, n: int, what: str) -> tuple[float, ...]:
    if not isinstance(v, (list, tuple)) or len(v) != n:
        raise r.error(k, f"expected a list of {n} numbers {what}", v)
    return tuple(_check_num(r, k, x, label=f"{k}[{i}]") for i, x in enumerate(v))


def _exclusive(r: _Reader, a: str, b: str, default: str) -> str:
    has_a, has_b = r.has(a), r.has(b)
    if has_a and has_b:
        raise ProblemError(r.source, r.key(), f"give exactly one of {a!r} / {b!r}, not both")
    if has_a:
        return a
    if has_b:
        return b
    return default


# --------------------------------------------------------------------------------------------
# Section parsers
# --------------------------------------------------------------------------------------------


def _parse_object(r: _Reader) -> ObjectSpec:
    scale = r.num("pressure_c_scale", ObjectSpec.pressure_c_scale, gt=0)
    if _exclusive(r, "polygon", "ellipse", "polygon") == "ellipse":
        e = r.sub("ellipse")
        for req in ("a", "b"):
            if not e.has(req):
                raise ProblemError(r.source, e.key(req), "missing required key (semi-axis, mm > 0)")
        ell = EllipseSpec(
            a=e.num("a", None, gt=0),
            b=e.num("b", None, gt=0),
            n_vertices=e.int("n_vertices", EllipseSpec.n_vertices, ge=8),
        )
        return ObjectSpec(polygon=None, ellipse=ell, pressure_c_scale=scale)
    raw = r.get("polygon", None)
    if raw is None:
        return ObjectSpec(pressure_c_scale=scale)
    expected = "expected a list of >= 3 vertices [x, y] (mm)"
    if not isinstance(raw, (list, tuple)) or len(raw) < 3:
        raise r.error("polygon", expected, raw)
    pts = []
    for i, p in enumerate(raw):
        xy = _num_list(r, f"polygon[{i}]", p, 2, "[x, y] (mm)")
        pts.append((xy[0], xy[1]))
    for i in range(len(pts)):
        if pts[i] == pts[(i + 1) % len(pts)]:
            raise ProblemError(
                r.source,
                r.key(f"polygon[{(i + 1) % len(pts)}]"),
                f"repeats the previous vertex {list(pts[i])}; list each vertex once "
                "(do not close the polygon)",
            )
    if len(set(pts)) < 3:
        raise r.error("polygon", "expected >= 3 distinct vertices", raw)
    area = _signed_area(np.array(pts))
    if area < 0:
        raise ProblemError(
            r.source,
            r.key("polygon"),
            f"vertices are clockwise (signed area {area:g} mm^2); list vertices counter-clockwise",
        )
    if area < 1e-9:
        raise ProblemError(r.source, r.key("polygon"), "polygon has zero area")
    return ObjectSpec(polygon=tuple(pts), ellipse=None, pressure_c_scale=scale)


def _parse_friction(r: _Reader) -> FrictionSpec:
    return FrictionSpec(
        mu_s=r.num("mu_s", FrictionSpec.mu_s, ge=0), mu_c=r.num("mu_c", FrictionSpec.mu_c, ge=0)
    )


def _parse_data(r: _Reader) -> DataSpec:
    if _exclusive(r, "simulate", "log", "simulate") == "log":
        log = r.get("log", None)
        if not isinstance(log, str) or not log.strip():
            raise r.error("log", "expected a path (string) to a contact-log CSV", log)
        return DataSpec(simulate=None, log=log)
    s = r.sub("simulate")
    d = SimulateSpec()
    steps = s.int("steps", d.steps, ge=2)
    start_raw = s.get("start", d.start)
    corners = get_args(Corner)
    start: Any
    if isinstance(start_raw, str):
        if start_raw not in corners:
            raise s.error("start", f"expected one of {' | '.join(corners)} or [x, y]", start_raw)
        start = start_raw
    elif isinstance(start_raw, (list, tuple)):
        start = _num_list(s, "start", start_raw, 2, "[x, y] (mm)")
    else:
        raise s.error("start", f"expected one of {' | '.join(corners)} or [x, y]", start_raw)
    gaps_raw = s.get("gaps", [])
    if gaps_raw is None:
        gaps_raw = []
    if not isinstance(gaps_raw, (list, tuple)):
        raise s.error("gaps", "expected a list of [start_step, end_step] pairs", gaps_raw)
    gaps = []
    for i, g in enumerate(gaps_raw):
        exp = f"expected [start_step, end_step] integers with 0 <= start < end <= steps ({steps})"
        ok = (
            isinstance(g, (list, tuple))
            and len(g) == 2
            and all(isinstance(x, int) and not isinstance(x, bool) for x in g)
            and 0 <= g[0] < g[1] <= steps
        )
        if not ok:
            raise s.error(f"gaps[{i}]", exp, g)
        gaps.append((int(g[0]), int(g[1])))
    n = s.sub("noise")
    o = s.sub("outliers")
    pp = s.sub("probe_pushes")
    sim = SimulateSpec(
        steps=steps,
        step_mm=s.num("step_mm", d.step_mm, gt=0),
        push_angle_deg=s.num("push_angle_deg", d.push_angle_deg, ge=0, lt=90),
        start=start,
        initial_pose=_num_list(
            s, "initial_pose", s.get("initial_pose", d.initial_pose), 3, "[x mm, y mm, theta rad]"
        ),
        noise=NoiseSpec(**{k: n.num(k, getattr(d.noise, k), ge=0) for k in _NOISE_KEYS}),
        seed=s.int("seed", d.seed, ge=0),
        gaps=tuple(gaps),
        outliers=OutlierSpec(
            fraction=o.num("fraction", d.outliers.fraction, ge=0, lt=1),
            magnitude_mm=o.num("magnitude_mm", d.outliers.magnitude_mm, gt=0),
        ),
        probe_pushes=ProbePushSpec(
            every=pp.int("every", d.probe_pushes.every, ge=0),
            steps=pp.int("steps", d.probe_pushes.steps, ge=0),
            angle_deg=pp.num("angle_deg", d.probe_pushes.angle_deg, ge=0, lt=90),
        ),
    )
    return DataSpec(simulate=sim, log=None)


def _radius_or_auto(r: _Reader, default: float | str) -> float | str:
    """``initial_guess.radius_mm``: a number > 0 (mm) or ``auto``."""
    v = r.get("radius_mm", default)
    if v == "auto":
        return "auto"
    if not _is_num(v) or not math.isfinite(v) or v <= 0:
        raise r.error("radius_mm", "expected a number > 0 or 'auto'", v)
    return float(v)


def _parse_estimation(r: _Reader) -> EstimationSpec:
    d = EstimationSpec()
    w = r.sub("weights")
    sm = r.sub("softmin")
    cb_raw = r.get("c_bounds_scale", d.c_bounds_scale)
    cb = _num_list(r, "c_bounds_scale", cb_raw, 2, "[lo, hi] with 0 < lo < hi")
    if not 0 < cb[0] < cb[1]:
        raise r.error("c_bounds_scale", "expected [lo, hi] with 0 < lo < hi", cb_raw)
    ig = r.sub("initial_guess")
    ign = ig.sub("noise")
    dig = d.initial_guess
    cont = r.sub("continuation")
    dc = d.continuation
    prs = r.sub("probe_radius_search")
    dprs = d.probe_radius_search
    sv = r.sub("solver")
    ipopt = sv.get("ipopt", {})
    if ipopt is None:
        ipopt = {}
    if not isinstance(ipopt, dict):
        raise sv.error("ipopt", "expected a mapping of IPOPT option names to values", ipopt)
    for k, v in ipopt.items():
        if not isinstance(k, str):
            raise sv.error("ipopt", "expected option names (strings)", k)
        if not isinstance(v, (str, int, float)):
            raise sv.error(f"ipopt.{k}", "expected a string or number", v)
    return EstimationSpec(
        mode=r.choice("mode", d.mode, Mode),
        motion=r.choice("motion", d.motion, Motion),
        prediction=r.choice("prediction", d.prediction, Prediction),
        subsample=r.int("subsample", d.subsample, ge=1),
        control_points=r.int("control_points", d.control_points, ge=3),
        weights=WeightsSpec(**{k: w.num(k, getattr(d.weights, k), ge=0) for k in "DGKLS"}),
        softmin=SoftminSpec(
            kind=sm.choice("kind", d.softmin.kind, SoftminKind),
            temperature_mm=sm.num("temperature_mm", d.softmin.temperature_mm, gt=0),
        ),
        hessian=r.choice("hessian", d.hessian, Hessian),
        robust=r.choice("robust", d.robust, Robust),
        robust_scale=r.num("robust_scale", d.robust_scale, gt=0),
        probe_radius=r.num("probe_radius", None, gt=0, nullable=True),
        probe_radius_search=ProbeRadiusSearchSpec(
            enabled=prs.flag("enabled", dprs.enabled),
            half_width_mm=prs.num("half_width_mm", dprs.half_width_mm, gt=0),
            tol_mm=prs.num("tol_mm", dprs.tol_mm, gt=0),
        ),
        friction_mu_c=r.num("friction_mu_c", None, ge=0, nullable=True),
        limit_surface=r.choice("limit_surface", d.limit_surface, LimitSurface),
        c_bounds_scale=(cb[0], cb[1]),
        initial_guess=InitialGuessSpec(
            kind=ig.choice("kind", dig.kind, InitialGuessKind),
            radius_mm=_radius_or_auto(ig, dig.radius_mm),
            noise=InitialNoiseSpec(
                **{
                    k: ign.num(k, getattr(dig.noise, k), ge=0)
                    for k in ("position_mm", "angle_deg", "shape_mm")
                }
            ),
            seed=ig.int("seed", dig.seed, ge=0),
        ),
        continuation=ContinuationSpec(
            enabled=cont.flag("enabled", dc.enabled),
            max_knots=cont.int("max_knots", dc.max_knots, ge=20),
            max_points=cont.int("max_points", dc.max_points, ge=3),
            max_iter=cont.int("max_iter", dc.max_iter, ge=1),
        ),
        solver=SolverSpec(
            max_iter=sv.int("max_iter", d.solver.max_iter, ge=1),
            tol=sv.num("tol", d.solver.tol, gt=0),
            linear_solver=sv.choice("linear_solver", d.solver.linear_solver, LinearSolver),
            print_level=sv.int("print_level", d.solver.print_level, ge=0, le=12),
            threads=sv.int("threads", d.solver.threads, ge=1, le=64),
            ipopt=dict(ipopt),
        ),
    )
