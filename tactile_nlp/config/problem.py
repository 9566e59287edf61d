"""Problem files: a :class:`Problem` read from YAML, with ``key.path=value`` overrides.

A problem file describes the object, probe, friction, where the contact data comes from
(simulation or a recorded log) and how the estimator is configured. Every key is optional
except the ellipse semi-axes; the sections and their keys, defaults, units and bounds are
declared once, in :mod:`tactile_nlp.config.estimation_settings` (list them with ``tactile-nlp
keys``).
Units: mm and radians; names ending ``_deg`` are degrees, ``_pct`` percent.

Validation is strict so that a typo never silently falls back to a default: unknown keys,
wrong types (``True`` is not a number), out-of-range values and malformed YAML all raise
:class:`ProblemError` whose message names the file, the key path and what was expected.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from tactile_nlp.config import schema
from tactile_nlp.config.data_settings import (
    DataSpec,
    NoiseSpec,
    OutlierSpec,
    ProbePushSpec,
    SimulateSpec,
)
from tactile_nlp.config.estimation_settings import (
    ContinuationSpec,
    EstimationSpec,
    InitialGuessSpec,
    InitialNoiseSpec,
    ProbeRadiusSearchSpec,
    SoftminSpec,
    SolverSpec,
    WeightsSpec,
)
from tactile_nlp.config.ipopt import ipopt_accepts_rule
from tactile_nlp.config.limits import (
    Corner,
    Hessian,
    InitialGuessKind,
    LimitSurface,
    LinearSolver,
    Mode,
    Motion,
    Prediction,
    Robust,
    SoftminKind,
)
from tactile_nlp.config.online_settings import OnlineSpec
from tactile_nlp.config.schema import KeyPath, rules, setting
from tactile_nlp.config.world_settings import (
    EllipseSpec,
    FrictionSpec,
    ObjectSpec,
    ProbeSpec,
    polygon_centroid,
)
from tactile_nlp.config.yaml_io import ProblemError, read_yaml_mapping
from tactile_nlp.config.yaml_io import got as _got
from tactile_nlp.model import geometry

# The sections (tactile_nlp.config.estimation_settings) and the file reading
# (tactile_nlp.config.yaml_io) are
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
    if data.logs is not None:  # several recorded logs: the outline is the evaluation's only
        return
    i = int(reflex[0])
    use = "data.simulate" if data.simulate is not None else f"estimation.mode {est.mode}"
    raise (at / "object" / "polygon").problem(
        f"not convex: the outline turns inwards at vertex [{i}] {list(obj.polygon[i])}"
        + (f" (and {len(reflex) - 1} more)" if len(reflex) > 1 else "")
        + f"; {use} needs a convex object (the simulator and the estimated shape assume one: "
        "a round probe cannot follow a concavity narrower than itself); a non-convex outline "
        "is accepted as the known shape of a recorded log (data.log with estimation.mode P) "
        "and as the truth that several recorded logs (data.logs) are evaluated against"
    )


def logs_are_mode_ps_rule(values: dict[str, Any], at: KeyPath) -> None:
    """``data.logs`` (one shape from several logs) estimates the shape: mode PS."""
    data, est = values["data"], values["estimation"]
    if data.logs is None or est.mode == "PS":
        return
    raise (at / "estimation" / "mode").problem(
        f"data.logs (several logs, one shared shape) needs estimation.mode PS (shape and "
        f"poses), got {est.mode}; solve each log alone with data.log for mode {est.mode}")


def probe_contacts_are_mode_p_rule(values: dict[str, Any], at: KeyPath) -> None:
    """``estimation.contacts: probe`` makes the contacts functions of the pose of a known
    outline (mode P), or of the shared outline of several logs (``data.logs``, mode PS)."""
    est = values["estimation"]
    if est.contacts == "probe" and est.outline_normals.passes > 0:
        raise (at / "estimation" / "outline_normals" / "passes").problem(
            "contacts probe has no fixed normals to re-derive: the normal is the outline's at "
            "the pose inside the NLP; give passes 0 (or contacts fixed)")
    if est.contacts != "probe" or est.mode == "P" or values["data"].logs is not None:
        return
    raise (at / "estimation" / "contacts").problem(
        f"probe (the contacts from the probe centre and a known outline at the pose) needs "
        f"estimation.mode P, or several logs of one shape (data.logs, mode PS), got mode "
        f"{est.mode} on one log")


PROBLEM_RULES = (polygon_fits_the_model_rule, logs_are_mode_ps_rule,
                 probe_contacts_are_mode_p_rule)


@rules(*PROBLEM_RULES, ipopt_accepts_rule)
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
    # whether the file gives ``object`` (False: the default square, which mode P on a log
    # without truth must not take for the user's outline)
    object_given: bool = field(default=True, compare=False)
    source: str = field(default="<dict>", compare=False)  # file name used in error messages
    # said with the result: the estimation settings a physics profile gave the problem, and
    # where the problem's own differ from those the profile was calibrated with
    profile_notes: tuple[str, ...] = field(default=(), compare=False)
    profile_warnings: tuple[str, ...] = field(default=(), compare=False)

    def log_path(self) -> Path | None:
        """Path of ``data.log`` resolved relative to ``base_dir``; None when simulating."""
        if self.data.log is None:
            return None
        p = Path(self.data.log).expanduser()
        return p if p.is_absolute() else self.base_dir / p

    def log_paths(self) -> list[Path]:
        """Paths of ``data.logs`` resolved relative to ``base_dir`` ([] without them)."""
        out = []
        for name in self.data.logs or ():
            p = Path(name).expanduser()
            out.append(p if p.is_absolute() else self.base_dir / p)
        return out

    def checked_log_paths(self) -> list[Path]:
        """:meth:`log_paths`, each an existing file; else a ProblemError naming the entry."""
        paths = self.log_paths()
        for i, p in enumerate(paths):
            if not p.exists() or p.is_dir():  # a device or a pipe: the reader says
                raise ProblemError(self.source, f"data.logs[{i}]",
                                   self._no_log(p, self.data.logs[i]))
        return paths

    def checked_log_path(self) -> Path | None:
        """:meth:`log_path`, an existing file (None when simulating); else a ProblemError
        naming data.log and the path it was looked for at."""
        p = self.log_path()
        if p is not None and (not p.exists() or p.is_dir()):  # a device: the reader says
            raise ProblemError(self.source, "data.log", self._no_log(p, self.data.log))
        return p

    def _no_log(self, path: Path, given: str | None) -> str:
        """What a missing log's error says: the path resolved, and from where."""
        where = ("" if Path(str(given)).expanduser().is_absolute() else
                 f" ({given!r} relative to the problem file's folder "
                 f"{str(self.base_dir.resolve())!r})")
        what = "is a folder, not a contact log" if path.is_dir() else "does not exist"
        return f"{str(path.resolve())!r} {what}{where}"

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
    def read(d: Any) -> Problem:
        return schema.read_section(
            Problem,
            d,
            KeyPath(source),
            base_dir=Path(base_dir) if base_dir is not None else Path("."),
            source=source,
            object_given=not isinstance(d, dict) or d.get("object") is not None,
        )

    problem = read(d)
    profile = _read_profile(problem, source)  # read once: its settings, then its physics
    settings = profile.calibrated_with if profile is not None and profile.physics else {}
    notes, warnings = [], []
    if settings:
        given = {k: _given(d, k) for k in settings}
        unset = [k for k, v in given.items() if v is _UNSET]
        if unset:
            try:
                d = apply_overrides(d, [f"{k}={json.dumps(settings[k])}" for k in unset],
                                    source)
                problem = read(d)
            except ProblemError as exc:  # a profile's key this version does not have
                raise ProblemError(source, "estimation.physics.profile",
                                   f"{problem.estimation.physics.profile}: calibrated_with: "
                                   f"{exc}") from None
            notes.append(
                f"{', '.join(f'{k} {settings[k]}' for k in unset)} from the physics "
                f"profile ({problem.estimation.physics.profile}): its physics was fitted under "
                "these settings, not the schema's defaults (set a key in the problem file to "
                "use your own)")
        differ = [k for k, v in given.items()
                  if v is not _UNSET and not settings.holds_for(k, v)]
        if differ:
            warnings.append(
                "the physics profile was calibrated with "
                + ", ".join(f"{k} {settings[k]}" for k in differ) + "; this problem sets "
                + ", ".join(f"{k} {given[k]}" for k in differ) + ": the profile's physics "
                "(c_scale, mu_c, probe offset) was fitted under the profile's cost and motion "
                "model, not these, and may not hold (remove the key to use the profile's)")
    if profile is not None and profile.physics and profile.undecided():
        notes.append(profile.undecided_note())
    out = _with_profile(problem, profile, source)
    if notes or warnings:
        out = replace(out, profile_notes=tuple(notes), profile_warnings=tuple(warnings))
    return out


_UNSET = object()


def _given(d: Any, key: str) -> Any:
    """The value the problem dict gives at dotted ``key`` (_UNSET: not given)."""
    node = d
    for part in key.split("."):
        if not isinstance(node, dict) or part not in node:
            return _UNSET
        node = node[part]
    return node


def _read_profile(problem: Problem, source: str) -> Any:
    """The problem's physics profile (``estimation.physics.profile``; None without one); a
    profile that cannot be read is a problem-file error naming the key, the profile file
    and its field."""
    from tactile_nlp.config.physics_profile import ProfileError, load_profile, profile_path

    path = profile_path(problem)
    if path is None:
        return None
    try:
        return load_profile(path)
    except ProfileError as exc:
        raise ProblemError(source, "estimation.physics.profile", str(exc)) from None


def _with_profile(problem: Problem, profile: Any, source: str) -> Problem:
    """The problem with its physics profile (read by :func:`_read_profile`) resolved
    (:func:`tactile_nlp.config.physics_profile.apply_profile`); a model-error level named
    by its own file is checked to exist (errors name the key)."""
    from tactile_nlp.config.physics_profile import (
        ProfileError,
        apply_profile,
        level_path,
        load_profile,
    )

    out = problem if profile is None else apply_profile(problem, profile)
    if problem.estimation.uncertainty.model_error not in ("profile", "none"):
        key = "estimation.uncertainty.model_error"
        try:
            prof = load_profile(level_path(problem))
        except ProfileError as exc:
            raise ProblemError(source, key, str(exc)) from None
        if prof.model_error is None:
            raise ProblemError(source, key, f"{level_path(problem)}: the profile holds no "
                               "model_error (tactile-nlp calibrate --model-error writes one)")
    return out


def render_keys(prefix: str = "") -> str:
    """The documentation of every problem-file key under ``prefix`` (``tactile-nlp keys``)."""
    return schema.render_keys(Problem, prefix)
