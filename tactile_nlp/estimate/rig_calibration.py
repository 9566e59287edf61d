"""A rig calibration of the model error: solve logs that carry reference poses, compare each
estimate with its reference and size the model-error level every later log of the rig
carries (:mod:`tactile_nlp.posterior.model_error`; ``tactile-nlp calibrate --model-error``).

The reference poses (the logs' ``true_*`` columns: a motion capture's, an engine's) are used
on purpose, as a metrologist calibrates an instrument against a reference: only on the
calibration logs, only after their solves (the estimate and its robust covariance are the
user's solve of that log, truth-free), and only to size the level. A log solved later with
the profile never reads its own truth: its bands are its robust covariance widened by the
level (:func:`tactile_nlp.estimate.pipeline.rig_model_error`).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from tactile_nlp.config.physics_profile import ModelErrorError, ModelErrorLevel
from tactile_nlp.config.problem import Problem, load_problem
from tactile_nlp.config.solve_settings import LEVEL_KEYS, SolveSettings
from tactile_nlp.estimate import loose_outline
from tactile_nlp.estimate.pipeline import estimate
from tactile_nlp.estimate.rig_shift import reference_log


@dataclass
class ReferenceErrors:
    """One calibration log's solve against its reference poses."""

    log: str  # the problem file
    errors: np.ndarray  # (T, 3) estimate minus reference at the knots: x mm, y mm, theta rad
    variances: np.ndarray  # (T, 3) the robust pose variances of the same solve
    success: bool  # the solve passed its checks (a solve's exit 0)
    # the solve's settings a level depends on (config.solve_settings.LEVEL_KEYS); None:
    # unknown
    configuration: SolveSettings | None = None
    failure: str | None = None  # why the solve is no success (its exit 3), None: unknown
    # what the solve warns that a level should know of: `solve`'s loose-outline warning
    # (mode PS: the log leaves its estimated outline loose, :mod:`.loose_outline`)
    warnings: list[str] = field(default_factory=list)


MIN_LOGS = 3  # solves that passed their checks: fewer, no level (and no spread between logs)


class TooFewSolves(ModelErrorError):
    """Fewer than MIN_LOGS calibration solves passed their checks: the data do not decide a
    level (``calibrate`` exits 3)."""


def _without_level(problem: Problem) -> Problem:
    """The problem whose bands are the log's own (no model-error level): the calibration
    compares the robust covariance itself with the reference."""
    unc = replace(problem.estimation.uncertainty, model_error="none", enabled=False)
    return replace(problem, estimation=replace(problem.estimation, uncertainty=unc))


def reference_errors(problem: Problem,
                     probe_shift_mm: tuple[float, float] | None = None) -> ReferenceErrors:
    """Solve the problem's log as a solve does (its covariance as
    ``estimation.uncertainty`` says, truth-free), then compare with its reference poses;
    ``probe_shift_mm``: the rig's probe shift added to the log first, as the import of a
    later push with the profile adds it (the profile's offset is sized for shifted logs).
    Raises PipelineError where the log has none."""
    from tactile_nlp.posterior import uncertainty as U

    problem = _without_level(problem)
    log, truth = reference_log(problem, probe_shift_mm,
                               "a model-error calibration (calibrate --model-error)")
    res = estimate(problem, log, truth)
    spec = problem.estimation.uncertainty
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        post = U.posterior(res.nlp, res.solve.x, res.p, res.lbx, res.ubx, spec.noise,
                           spec.method, outline=spec.outline_error)
    ref = U.truth_in_gauge(truth.poses[res.knots], res.poses)
    said = []
    if problem.estimation.mode == "PS":  # the outline estimated: `solve`'s check on it
        lay = res.nlp.layout
        res.uncertainty = U.summary(post, res.shape, {g: lay.global_index(g)
                                                      for g in lay.globals})
        why = loose_outline.apply(res, "PS", about=f"the calibration log "
                                  f"{_short_name(problem.source)}")
        said = [] if why is None else [why]
    return ReferenceErrors(str(problem.source), res.poses - ref,
                           np.diagonal(post.pose_cov(), axis1=1, axis2=2).copy(),
                           bool(res.solve.success), SolveSettings.of(problem, LEVEL_KEYS),
                           res.failure, said)


def left_out_why(item: ReferenceErrors) -> str:
    """Why a calibration solve is left out of a level: the reason it failed its checks."""
    return item.failure or "its solve failed its checks (exit 3)"


def size_model_error(items: list[ReferenceErrors],
                     reference_sd: tuple[float, float, float] = (0.0, 0.0, 0.0),
                     include_failed: bool = False) -> ModelErrorLevel:
    """The level from the calibration logs' errors (see :func:`posterior.model_error.
    fit_level`), with the reference's own error ``reference_sd`` (mm, mm, rad), sized on the
    solves that passed their checks only: a failed solve's last iterate is no estimate a
    user keeps (it exits 3), and its error, often far beyond its bands, would size the
    level for solves that succeed (``extra["left_out"]`` names each left out and why;
    ``include_failed``: all of them, for a comparison only). Raises TooFewSolves where fewer
    than MIN_LOGS remain. The level records the settings of the solves it was sized on
    (``sized_with``: a later solve made otherwise is warned,
    :meth:`config.solve_settings.SolveSettings.differences`)."""
    from tactile_nlp.posterior.model_error import fit_level

    used = [i for i in items if i.success or include_failed]
    left = [i for i in items if not (i.success or include_failed)]
    if len(used) < MIN_LOGS:
        why = "; ".join(f"{_short_name(i.log)}: {left_out_why(i)}" for i in left)
        raise TooFewSolves(
            f"model error: {len(used)} of {len(items)} calibration solves passed their checks, "
            f"fewer than {MIN_LOGS}: no level sized (a level from failed solves would size "
            f"the bands of solves that succeed by errors they do not make)"
            + (f"; left out: {why}" if why else ""))
    level = fit_level([i.errors for i in used], [i.variances for i in used], reference_sd)
    level.extra.update({
        "reference": "the calibration logs' true_* poses (a rig calibration); a log solved "
                     "with this profile does not read its own",
        "reference_sd": {"x_mm": float(reference_sd[0]), "y_mm": float(reference_sd[1]),
                         "theta_deg": math.degrees(reference_sd[2])},
        "calibration_logs": [i.log for i in used],
        "left_out": [{"log": i.log, "why": left_out_why(i)} for i in left],
        "calibration_coverage_2sd": coverage(used, level, reference_sd)})
    said = [w for i in used for w in i.warnings]
    if said:  # as a solve's result.json keeps them (its warnings)
        level.extra["warnings"] = said
    if include_failed:
        level.extra["includes_failed_solves"] = sum(not i.success for i in used)
    configs = [i.configuration for i in used if i.configuration is not None]
    if configs:
        level.sized_with = SolveSettings.shared(configs, pool=True)[0]
    return level


def coverage(items: list[ReferenceErrors], level: ModelErrorLevel | None,
             reference_sd: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> dict[str, float]:
    """Pooled fraction of knots whose error lies within 2 sd (the level's bands, the
    reference's error in quadrature), per component."""
    from tactile_nlp.posterior.model_error import inflate_pose_cov

    out = {}
    for q, name in enumerate(("x", "y", "theta")):
        z = []
        for i in items:
            v = i.variances
            if level is not None:
                c = np.zeros((len(v), 3, 3))
                c[:, range(3), range(3)] = v
                v = np.diagonal(inflate_pose_cov(c, level), axis1=1, axis2=2)
            keep = v[:, q] > 0
            z.append(np.abs(i.errors[keep, q]) / np.sqrt(v[keep, q] + reference_sd[q] ** 2))
        z = np.concatenate(z)
        out[name] = float(np.mean(z < 2)) if len(z) else math.nan
    return out


def _short_name(path: Path | str) -> str:
    """``folder/file`` for a path in a folder, ``file`` in the working directory (an
    imported push's problem files are all called problem.yaml: the folder names it)."""
    p = Path(path)
    return f"{p.parent.name}/{p.name}" if p.parent.name else p.name


def calibrate_model_error(paths: list[Path], overrides: list[str] | None = None,
                          reference_sd: tuple[float, float, float] = (0.0, 0.0, 0.0),
                          physics: Any = None, progress: Any = None,
                          probe_shift_mm: tuple[float, float] | None = None
                          ) -> tuple[ModelErrorLevel, list[ReferenceErrors]]:
    """Solve each calibration log (with ``physics``, a function problem -> problem, e.g. the
    physics just calibrated; None: as the file says; ``probe_shift_mm``: the rig's probe
    shift that physics was sized with, added to each log) and size the level on the solves
    that passed their checks (raises TooFewSolves where fewer than MIN_LOGS did)."""
    say = progress or (lambda msg: None)
    items = []
    for p in paths:
        problem = load_problem(p, list(overrides or []))
        if physics is not None:
            problem = physics(problem)
        item = reference_errors(problem, probe_shift_mm)
        say(f"  reference {_short_name(p)}: {len(item.errors)} knots"
            + ("" if item.success else f"; left out, its solve failed its checks: "
               f"{left_out_why(item)}"))
        for w in item.warnings:
            say(f"WARNING: {w}")
        items.append(item)
    return size_model_error(items, reference_sd), items


__all__ = ["MIN_LOGS", "ReferenceErrors", "TooFewSolves", "calibrate_model_error", "coverage",
           "left_out_why", "reference_errors", "size_model_error"]
