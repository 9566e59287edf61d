"""Problem files: a :class:`Problem` read from YAML, with ``key.path=value`` overrides.

A problem file describes the object, probe, friction, where the contact data comes from
(simulation or a recorded log) and how the estimator is configured. Every key is optional
except the ellipse semi-axes; the sections and their keys, defaults, units and bounds are
declared once, in :mod:`tactile_nlp.settings` (list them with ``tactile-nlp keys``).
Units: mm and radians; names ending ``_deg`` are degrees, ``_pct`` percent.

Validation is strict so that a typo never silently falls back to a default: unknown keys,
wrong types (``True`` is not a number), out-of-range values and malformed YAML all raise
:class:`ProblemError` whose message names the file, the key path and what was expected.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from tactile_nlp import schema
from tactile_nlp.schema import KeyPath, rules, setting
from tactile_nlp.settings import (
    PROBLEM_RULES,
    ContinuationSpec,
    Corner,
    DataSpec,
    EllipseSpec,
    EstimationSpec,
    FrictionSpec,
    Hessian,
    InitialGuessKind,
    InitialGuessSpec,
    InitialNoiseSpec,
    LimitSurface,
    LinearSolver,
    Mode,
    Motion,
    NoiseSpec,
    ObjectSpec,
    OnlineSpec,
    OutlierSpec,
    Prediction,
    ProbePushSpec,
    ProbeRadiusSearchSpec,
    ProbeSpec,
    Robust,
    SimulateSpec,
    SoftminKind,
    SoftminSpec,
    SolverSpec,
    WeightsSpec,
    polygon_centroid,
)
from tactile_nlp.yaml_io import ProblemError, read_yaml_mapping
from tactile_nlp.yaml_io import got as _got

# The sections (tactile_nlp.settings) and the file reading (tactile_nlp.yaml_io) are
# importable from here too, as they were before they had modules of their own.
__all__ = [
    "ContinuationSpec", "Corner", "DataSpec", "EllipseSpec", "EstimationSpec", "FrictionSpec",
    "Hessian", "InitialGuessKind", "InitialGuessSpec", "InitialNoiseSpec", "LimitSurface",
    "LinearSolver", "Mode", "Motion", "NoiseSpec", "ObjectSpec", "OutlierSpec", "Prediction",
    "Problem", "ProblemError", "ProbePushSpec", "ProbeRadiusSearchSpec", "ProbeSpec", "Robust",
    "SimulateSpec", "SoftminKind", "SoftminSpec", "SolverSpec", "WeightsSpec", "_got",
    "apply_overrides", "load_problem", "polygon_centroid", "problem_from_dict",
    "read_yaml_mapping", "render_keys",
]


@rules(*PROBLEM_RULES)
@dataclass(frozen=True)
class Problem:
    """A validated problem: true object, probe, friction, data source and estimator settings."""

    name: str = setting(doc="problem name", default_doc="the file's stem")
    object: ObjectSpec = setting(default_factory=ObjectSpec, doc="the true object")
    probe: ProbeSpec = setting(default_factory=ProbeSpec, doc="the true probe (a disc)")
    friction: FrictionSpec = setting(default_factory=FrictionSpec, doc="true friction")
    data: DataSpec = setting(default_factory=DataSpec, doc="where the contact data come from")
    estimation: EstimationSpec = setting(
        default_factory=EstimationSpec, doc="the estimator (the NLP solved by IPOPT)"
    )
    online: OnlineSpec = setting(  # the batch never reads it: at its defaults a sweep
        default_factory=OnlineSpec,  # case's identity leaves it out (older results keep
        doc="the moving-horizon tracker (tactile-nlp track)",  # their ids)
        legacy=OnlineSpec(),
    )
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
        return schema.plain(self)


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
    return schema.apply_overrides(Problem, d, overrides, source)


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
    if default_name is None:
        default_name = "problem" if source.startswith("<") else Path(source).stem
    if isinstance(d, dict) and "name" not in d:
        d = {"name": default_name, **d}
    problem = schema.read_section(
        Problem,
        d,
        KeyPath(source),
        base_dir=Path(base_dir) if base_dir is not None else Path("."),
        source=source,
    )
    return _with_profile(problem, source)


def _with_profile(problem: Problem, source: str) -> Problem:
    """``estimation.physics.profile`` resolved (:func:`tactile_nlp.physics_profile.apply_profile`);
    a profile that cannot be read is a problem-file error naming the key."""
    from tactile_nlp.physics_profile import ProfileError, apply_profile

    try:
        return apply_profile(problem)
    except ProfileError as exc:
        raise ProblemError(source, "estimation.physics.profile", str(exc)) from None


def render_keys(prefix: str = "") -> str:
    """The documentation of every problem-file key under ``prefix`` (``tactile-nlp keys``)."""
    return schema.render_keys(Problem, prefix)
