"""A physics profile: the calibrated physics of one surface and probe, reused for every push.

A small YAML file written by ``tactile-nlp calibrate`` (:mod:`tactile_nlp.estimate.calibrate`)::

    profile: tactile-nlp physics profile
    version: 1
    c_scale: 1.12          # limit-surface c / c(uniform pressure) of the outline
    mu_c: 0.21             # probe-object friction
    probe_offset_mm: 1.4   # effective minus nominal probe radius, mm
    sd: {c_scale: 0.01, mu_c: 0.005, probe_offset_mm: 0.02}
    logs: [...]            # the problem files it was calibrated on
    cross_validation: {...}
    rig:                   # optional: rig constants (an extrinsic calibration)
      probe_shift_mm: [0.95, 0.05]   # added to every logged probe position, mm
    calibrated_with:       # the settings the physics was fitted under (config.solve_settings)
      estimation.motion: soft
      estimation.weights.G: 10.0

The rig's probe shift is used by the import (``tactile-nlp import mit-push --physics``):
it moves the probe stream into the frame of the first pose before the contacts are made.

A problem reads it with ``estimation.physics.profile: PROFILE.yaml``: c, mu_c and the probe
offset are then known at the profile's values (:func:`apply_profile`).

``tactile-nlp calibrate --model-error`` adds ``model_error`` (:class:`ModelErrorLevel`): the
rig's model-error level, sized against the calibration logs' reference poses
(:mod:`tactile_nlp.posterior.model_error`); a solve with the profile widens its pose bands
by it (``estimation.uncertainty.model_error``). A profile of ``physics: not calibrated``
holds the level only (logs whose physics is not calibrated, e.g. mode PS).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import yaml

from tactile_nlp.config.limits import C_SCALE_BOUNDS, MU_C_BOUNDS, PROBE_OFFSET_BOUNDS_MM
from tactile_nlp.config.schema import did_you_mean
from tactile_nlp.config.solve_settings import SettingsError, SolveSettings

PROFILE_TAG = "tactile-nlp physics profile"
COMPONENTS = ("x", "y", "theta")  # a model-error level's pose components: mm, mm, rad
PROFILE_VERSION = 1
QUANTITIES = ("c_scale", "mu_c", "probe_offset_mm")
# the widest bounds a profile may record for its fit (solve.bounds): the problem keys' ranges
LIMITS = {"c_scale": (0.0, 3.0), "mu_c": (0.0, 10.0), "probe_offset_mm": (-100.0, 100.0)}
# the estimation settings a profile's physics was calibrated under (a problem using it gets
# them; config.solve_settings)
CALIBRATED_WITH = "calibrated_with"
SHIFT_LIMIT_MM = 50.0  # |each component| of rig.probe_shift_mm a profile may carry


class ProfileError(ValueError):
    """A profile file that cannot be read; the message names the file and the field."""

# the cone scale calibrate measured on real pushes (docs/real-robots.md: 3.7 and 6.8 deg on
# two halves of the live-force pushes); a profile's scale above this is said (calibrate,
# import)
CONE_SCALE_DOUBT_DEG = 15.0
OFFSET_BOUND_SDS = 3.0  # an imported push's own offset: within this many sd of the profile's
# ... and never further than this from it, mm: the estimator's own offset bounds
# (estimation.physics.probe_offset_bounds_mm, -3..3) and the MIT pushes' offsets span about
# 2.6 mm; a calibration whose folds scattered (an offset sd of 6.4 mm between pushes) wrote
# bounds of +-19 mm around a 4.5 mm radius, a probe allowed to turn inside out. A spread
# whose OFFSET_BOUND_SDS sd pass this is said by calibrate and by the import (which clips it)
OFFSET_BOUND_MAX_MM = 3.0

class ModelErrorError(ProfileError):
    """Reference data that cannot size a level; the message says which."""


@dataclass
class ModelErrorLevel:
    """Per pose component (x, y, theta): the robust band's scale k (at least 1), a floor s
    and a growth g (mm, mm, rad): error ~ N(0, k^2 v(t) + s^2 + g^2 f(t)), f(t) the
    knot's fraction of the log (0 at the first knot, 1 at the last: a random walk over the
    log); the standardised errors' correlation length and how many independent errors the
    level rests on."""

    scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    floor: tuple[float, float, float] = (0.0, 0.0, 0.0)
    growth: tuple[float, float, float] = (0.0, 0.0, 0.0)  # sd at the log's end (var ~ t)
    correlation_knots: tuple[float, float, float] = (1.0, 1.0, 1.0)
    effective_errors: tuple[float, float, float] = (0.0, 0.0, 0.0)
    # the level's sd from the spread between logs (each left out in turn), % of its band;
    # NaN where unknown (a component with fewer than 3 logs with variances): the profile
    # stores it as null, never as .nan
    level_sd_pct: tuple[float, float, float] = (0.0, 0.0, 0.0)
    logs: int = 0
    extra: dict[str, Any] = field(default_factory=dict)
    # the settings of the solves it was sized on (empty: not recorded, an older profile):
    # a solve made otherwise is warned (config.solve_settings)
    sized_with: SolveSettings = field(default_factory=SolveSettings)

    def to_dict(self) -> dict[str, Any]:
        """The profile's ``model_error`` mapping (floor of theta in rad and in deg)."""
        d = {"model": "error_q(t) ~ N(0, scale_q^2 robust_var_q(t) + floor_q^2 + growth_q^2 "
                      "f(t)), f(t) the knot's fraction of the log",
             "scale": dict(zip(COMPONENTS, map(float, self.scale))),
             "floor": {"x_mm": float(self.floor[0]), "y_mm": float(self.floor[1]),
                       "theta_rad": float(self.floor[2])},
             "growth": {"x_mm": float(self.growth[0]), "y_mm": float(self.growth[1]),
                        "theta_rad": float(self.growth[2])},
             "correlation_knots": dict(zip(COMPONENTS, map(float, self.correlation_knots))),
             "effective_errors": dict(zip(COMPONENTS, map(float, self.effective_errors))),
             "level_sd_pct": {q: float(v) if math.isfinite(v) else None
                              for q, v in zip(COMPONENTS, self.level_sd_pct)},
             "logs": int(self.logs)}
        if self.sized_with:
            d["sized_with"] = self.sized_with.to_dict()
        d.update(self.extra)
        return d

    @classmethod
    def from_dict(cls, d: Any, source: str) -> ModelErrorLevel:
        """Read a profile's ``model_error`` (errors name ``source`` and the field)."""
        if not isinstance(d, dict):
            raise ModelErrorError(f"{source}: 'model_error': expected a mapping, got {d!r}")

        def triple(key: str, names: tuple[str, ...], lo: float) -> tuple[float, ...]:
            m = d.get(key)
            if not isinstance(m, dict):
                raise ModelErrorError(f"{source}: 'model_error.{key}': expected a mapping "
                                      f"with {', '.join(names)}, got {m!r}")
            out = []
            for n in names:
                v = m.get(n)
                if isinstance(v, bool) or not isinstance(v, (int, float)) \
                        or not math.isfinite(v) or v < lo:
                    raise ModelErrorError(f"{source}: 'model_error.{key}.{n}': expected a "
                                          f"number >= {lo}, got {v!r}")
                out.append(float(v))
            return tuple(out)

        scale = triple("scale", COMPONENTS, 0.0)
        floor = triple("floor", ("x_mm", "y_mm", "theta_rad"), 0.0)
        growth = triple("growth", ("x_mm", "y_mm", "theta_rad"), 0.0)
        try:
            sized_with = SolveSettings.read(d.get("sized_with"), "model_error.sized_with",
                                            pooled=True, short_keys=True)
        except SettingsError as exc:
            raise ModelErrorError(f"{source}: {exc}") from None
        known = {"model", "scale", "floor", "growth", "correlation_knots", "effective_errors",
                 "level_sd_pct", "logs", "sized_with"}

        def optional(key: str, default: float, positive: bool, null_ok: bool = False
                     ) -> tuple[float, ...]:
            """A per-component mapping the level may omit (then ``default``): finite
            numbers > 0 (``positive``) or >= 0; ``null_ok``: null (or .nan) is unknown."""
            m = d.get(key)
            if m is None:
                return (default,) * len(COMPONENTS)
            if not isinstance(m, dict):
                raise ModelErrorError(f"{source}: 'model_error.{key}': expected a mapping "
                                      f"with {', '.join(COMPONENTS)}, got {m!r}")
            out = []
            for q in COMPONENTS:
                v = m.get(q, default)
                if null_ok and (v is None or (_is_number(v) and math.isnan(v))):
                    out.append(math.nan)
                    continue
                if not _is_number(v) or not math.isfinite(v) or v < 0 or (positive and v == 0):
                    what = "> 0" if positive else ">= 0"
                    raise ModelErrorError(
                        f"{source}: 'model_error.{key}.{q}': expected a number {what}"
                        + (" (null: unknown)" if null_ok else "") + f", got {v!r}")
                out.append(float(v))
            return tuple(out)

        n_logs = d.get("logs") or 0
        if not _is_number(n_logs) or not math.isfinite(n_logs) or n_logs != int(n_logs) \
                or n_logs < 0:
            raise ModelErrorError(f"{source}: 'model_error.logs': expected a whole number >= "
                                  f"0 (the logs the level was sized on), got {n_logs!r}")
        return cls(scale=scale, floor=floor, growth=growth,
                   correlation_knots=optional("correlation_knots", 1.0, True),
                   effective_errors=optional("effective_errors", 0.0, False),
                   level_sd_pct=optional("level_sd_pct", 0.0, False, null_ok=True),
                   logs=int(n_logs),
                   extra={k: v for k, v in d.items() if k not in known},
                   sized_with=sized_with)


@dataclass
class PhysicsProfile:
    """Calibrated c scale, mu_c and probe offset, with their standard deviations."""

    c_scale: float = 1.0
    mu_c: float = 0.25
    probe_offset_mm: float = 0.0
    sd: dict[str, float] = field(default_factory=dict)
    logs: list[str] = field(default_factory=list)
    extra: dict[str, Any] = field(default_factory=dict)  # cross-validation, solve summary
    physics: bool = True  # c_scale, mu_c, probe_offset_mm calibrated (False: a level only)
    model_error: ModelErrorLevel | None = None  # the rig's model-error level, if sized
    # the estimation settings the physics was calibrated under (empty for a profile an
    # older version wrote): a problem that uses the profile gets them unless it sets its own
    calibrated_with: SolveSettings = field(default_factory=SolveSettings)

    def _between_pushes(self, key: str, upper: float = math.inf) -> float | None:
        """calibrate's ``between_pushes[key]`` when it is a number in (0, upper], else None
        (an older profile, or one without the cross-validation)."""
        v = (self.extra.get("between_pushes") or {}).get(key)
        ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) \
            and 0 < v <= upper
        return float(v) if ok else None

    def undecided(self) -> list[str]:
        """Why ``tactile-nlp calibrate`` judged this profile's physics undecided (it exited
        3 and wrote the profile all the same, the reasons under ``checks.undecided``); []
        where it decided them or the profile does not say."""
        checks = self.extra.get("checks") or {}
        found = checks.get("undecided") if isinstance(checks, dict) else None
        return [str(r) for r in found] if isinstance(found, list) else []

    def undecided_note(self) -> str:
        """What a profile whose calibration exited 3 means for a push that uses it."""
        return ("the physics profile was judged undecided by its calibration (calibrate "
                f"exited 3: {'; '.join(self.undecided())}): its values are used as known all "
                "the same; calibrate on more logs, or of more shapes, before trusting them")

    def offset_spread_mm(self) -> float | None:
        """The sd of the probe offset between pushes (calibrate's ``between_pushes``), or
        None where the profile does not give it (an older profile)."""
        return self._between_pushes("probe_offset_sd_mm")

    def cone_scale_deg(self) -> float | None:
        """The scale of the cone term's robust loss (calibrate's ``between_pushes``), or
        None where the profile does not give it."""
        return self._between_pushes("cone_scale_deg", 90.0)

    def probe_shift_mm(self) -> tuple[float, float]:
        """The rig's probe shift (``rig.probe_shift_mm``: added to every logged probe
        position, mm; checked by :func:`load_profile`), (0, 0) where the profile has none."""
        v = (self.extra.get("rig") or {}).get("probe_shift_mm")
        return (0.0, 0.0) if v is None else (float(v[0]), float(v[1]))

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"profile": PROFILE_TAG, "version": PROFILE_VERSION}
        if self.physics:
            d.update({q: float(getattr(self, q)) for q in QUANTITIES})
        else:
            d["physics"] = "not calibrated"
        d["sd"] = {k: float(v) for k, v in self.sd.items()}
        if self.model_error is not None:
            d["model_error"] = self.model_error.to_dict()
        d["logs"] = list(self.logs)
        if self.calibrated_with:
            d[CALIBRATED_WITH] = self.calibrated_with.to_dict()
        d.update(self.extra)
        return d


def save_profile(profile: PhysicsProfile, path: str | Path, header: str = "") -> None:
    """Write the profile as YAML (``header``: comment lines on top)."""
    text = "".join(f"# {line}\n" for line in header.splitlines())
    text += yaml.safe_dump(profile.to_dict(), sort_keys=False, width=100)
    Path(path).write_text(text, encoding="utf-8")


def _is_number(v: Any) -> bool:
    """A YAML number (an int or a float, NaN and inf included; not a bool)."""
    return isinstance(v, (int, float)) and not isinstance(v, bool)


# the top-level keys a profile may hold (calibrate writes them); another key is kept as is,
# unless it is a misspelling of one of these (then it is refused with the fix)
KNOWN_KEYS = ("profile", "version", "physics", *QUANTITIES, "sd", "model_error", "logs",
              CALIBRATED_WITH, "solve", "between_pushes", "rig", "cross_validation", "checks")


def _misspelt(keys: Any, known: tuple[str, ...], key: str | None = None) -> list[str]:
    """The keys among ``keys`` that are not in ``known`` but near one of them (``key``:
    near that one only), each as "'k' is not a known key: did you mean 'x'?"."""
    out = []
    for k in keys:
        if k in known:
            continue
        hint = did_you_mean(str(k), list(known) if key is None else [key])
        if hint:
            out.append(f"{str(k)!r} is not a known key: {hint.strip()}")
    return out


def fit_bounds(d: dict) -> dict[str, tuple[float, float]]:
    """Per quantity, the bounds its calibration fitted it within: the profile's
    ``solve.bounds`` (calibrate records them) where a valid [lo, hi] inside LIMITS, else
    the estimator's defaults (config.limits)."""
    out = dict(zip(QUANTITIES, (C_SCALE_BOUNDS, MU_C_BOUNDS, PROBE_OFFSET_BOUNDS_MM)))
    solve = d.get("solve")
    rec = solve.get("bounds") if isinstance(solve, dict) else None
    for q in QUANTITIES:
        b = rec.get(q) if isinstance(rec, dict) else None
        if isinstance(b, list) and len(b) == 2 and all(_is_number(x) for x in b) \
                and LIMITS[q][0] <= b[0] < b[1] <= LIMITS[q][1]:
            out[q] = (float(b[0]), float(b[1]))
    return out


def _number(d: dict, key: str, source: str) -> float:
    v = d.get(key)
    lo, hi = fit_bounds(d)[key]
    if key not in d:
        near = _misspelt(d, KNOWN_KEYS, key)
        raise ProfileError(f"{source}: missing key {key!r} (expected a number in [{lo}, {hi}])"
                           + "".join(f"; {n}" for n in near))
    if not _is_number(v) or not math.isfinite(v):
        raise ProfileError(f"{source}: '{key}': expected a number in [{lo}, {hi}], got {v!r}")
    if not lo <= v <= hi:
        raise ProfileError(f"{source}: '{key}': {v!r} is outside [{lo}, {hi}], the bounds "
                           "calibrate fits it within (a calibrated profile cannot hold it; "
                           "check the value, or calibrate again)")
    return float(v)


def _check_sd(sd: Any, source: str) -> dict[str, float]:
    """A profile's ``sd``: a mapping of numbers >= 0 (calibrate writes .inf where the logs
    carry no information on a quantity; .nan is unknown too)."""
    if sd is None:
        return {}
    if not isinstance(sd, dict):
        raise ProfileError(f"{source}: 'sd': expected a mapping, got {sd!r}")
    for k, v in sd.items():
        if k not in QUANTITIES:
            raise ProfileError(f"{source}: 'sd.{k}': unknown key; "
                               f"{did_you_mean(str(k), list(QUANTITIES))}"
                               f"allowed keys: {', '.join(QUANTITIES)}")
        if not _is_number(v) or v < 0:
            raise ProfileError(f"{source}: 'sd.{k}': expected a number >= 0 (the standard "
                               f"deviation; .inf or .nan: unknown), got {v!r}")
    return {str(k): float(v) for k, v in sd.items()}


def _check_rig(rig: Any, source: str) -> None:
    """A profile's ``rig`` section: absent, or a mapping whose ``probe_shift_mm`` (if any)
    is two finite numbers within +-SHIFT_LIMIT_MM."""
    if rig is None:
        return
    if not isinstance(rig, dict):
        raise ProfileError(f"{source}: 'rig': expected a mapping, got {rig!r}")
    v = rig.get("probe_shift_mm")
    if v is None:
        return
    ok = isinstance(v, list) and len(v) == 2 and all(
        isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)
        and abs(x) <= SHIFT_LIMIT_MM for x in v)
    if not ok:
        raise ProfileError(f"{source}: 'rig.probe_shift_mm': expected two numbers (x, y mm) "
                           f"within +-{SHIFT_LIMIT_MM:g}, got {v!r}")


# calibrate's between_pushes: key -> (what it is, lowest, highest, lowest allowed)
BETWEEN_PUSHES = {
    "cone_scale_deg": ("the scale of the cone term's robust loss, deg", 0.0, 90.0, False),
    "probe_offset_sd_mm": ("the probe offset's sd between pushes, mm", 0.0, 100.0, True),
}


def _check_between_pushes(bp: Any, source: str) -> None:
    """A profile's ``between_pushes``: absent, or a mapping whose known keys (if given) are
    finite numbers in their range (a malformed one is refused, not replaced by a default)."""
    if bp is None:
        return
    if not isinstance(bp, dict):
        raise ProfileError(f"{source}: 'between_pushes': expected a mapping, got {bp!r}")
    for key, (what, lo, hi, lo_ok) in BETWEEN_PUSHES.items():
        v = bp.get(key)
        if v is None:
            continue
        if not _is_number(v) or not math.isfinite(v) or not (lo <= v if lo_ok else lo < v) \
                or v > hi:
            rng = f"[{lo:g}, {hi:g}]" if lo_ok else f"({lo:g}, {hi:g}]"
            raise ProfileError(f"{source}: 'between_pushes.{key}': expected a number in {rng} "
                               f"({what}), got {v!r}")


def load_profile(path: str | Path) -> PhysicsProfile:
    """Read and check a profile file (errors name the file and the field)."""
    path = Path(path)
    if not path.is_file():
        what = "is a folder, not a profile" if path.is_dir() else "does not exist"
        raise ProfileError(f"{path}: physics profile not found: {str(path.resolve())!r} {what}")
    try:
        d = yaml.safe_load(path.read_text(encoding="utf-8"))
    except yaml.YAMLError as exc:
        raise ProfileError(f"{path}: not valid YAML: {exc}") from None
    if not isinstance(d, dict) or d.get("profile") != PROFILE_TAG:
        raise ProfileError(f"{path}: not a physics profile (expected 'profile: {PROFILE_TAG}')")
    if d.get("version") != PROFILE_VERSION:
        raise ProfileError(f"{path}: 'version': expected {PROFILE_VERSION}, "
                           f"got {d.get('version')!r}")
    level = None if d.get("model_error") is None else \
        ModelErrorLevel.from_dict(d["model_error"], str(path))
    physics = d.get("physics") != "not calibrated"
    if not physics and level is None:
        raise ProfileError(f"{path}: 'physics: not calibrated' and no 'model_error': the "
                           "profile holds nothing")
    values = {q: _number(d, q, str(path)) for q in QUANTITIES} if physics else {}
    near = _misspelt(d, KNOWN_KEYS)
    if near:
        raise ProfileError(f"{path}: {'; '.join(near)}")
    sd = _check_sd(d.get("sd"), str(path))
    logs = d.get("logs")
    if logs is not None and not isinstance(logs, list):
        raise ProfileError(f"{path}: 'logs': expected a list of the problem files it was "
                           f"calibrated on, got {logs!r}")
    _check_rig(d.get("rig"), str(path))
    _check_between_pushes(d.get("between_pushes"), str(path))
    try:
        settings = SolveSettings.read(d.get(CALIBRATED_WITH), CALIBRATED_WITH)
    except SettingsError as exc:
        raise ProfileError(f"{path}: {exc}") from None
    extra = {k: v for k, v in d.items()
             if k not in {"profile", "version", "sd", "logs", "physics", "model_error",
                          CALIBRATED_WITH, *QUANTITIES}}
    return PhysicsProfile(**values, sd=sd, logs=[str(x) for x in logs or []], extra=extra,
                          physics=physics, model_error=level, calibrated_with=settings)


def level_path(problem: Any) -> Path | None:
    """The profile whose model-error level ``estimation.uncertainty.model_error`` names:
    ``profile`` the physics profile's, ``none`` none, else that path (relative to the
    problem file)."""
    ref = problem.estimation.uncertainty.model_error
    if ref == "none":
        return None
    if ref == "profile":
        return profile_path(problem)
    path = Path(ref).expanduser()
    return path if path.is_absolute() else problem.base_dir / path


def profile_path(problem: Any) -> Path | None:
    """The file of ``estimation.physics.profile`` (relative to the problem file), or None."""
    ref = problem.estimation.physics.profile
    if ref is None:
        return None
    path = Path(ref).expanduser()
    return path if path.is_absolute() else problem.base_dir / path


def apply_profile(problem: Any, profile: PhysicsProfile | None = None) -> Any:
    """The problem with ``estimation.physics.profile`` resolved: c, mu_c and the probe
    offset known at the profile's values (c as c_scale x c of the outline), the limit
    surface that of the shape. ``profile``: that file as already read (else it is read
    here). A problem without a profile, or whose profile calibrated no physics (a
    model-error level only), is returned as is."""
    est = problem.estimation
    path = profile_path(problem)
    if path is None:
        return problem
    prof = load_profile(path) if profile is None else profile
    if not prof.physics:
        return problem
    physics = replace(est.physics, c="known", mu_c="known", probe_offset="known",
                      c_scale=prof.c_scale, probe_offset_mm=prof.probe_offset_mm)
    est = replace(est, physics=physics, friction_mu_c=prof.mu_c, limit_surface="shape")
    return replace(problem, estimation=est)
