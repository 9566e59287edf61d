"""``tactile-nlp calibrate PROBLEM.yaml... --out PROFILE.yaml``: the physics of a surface and a
probe from many pushes, in one joint NLP.

Each problem (mode P: a known outline, its own log, its own first pose) gives its own NLP
(:func:`tactile_nlp.nlp.formulation.build`) with c, mu_c and the probe offset free. The joint NLP
stacks them and shares three globals: the pressure model as ``c_scale`` (c = c_scale x
c(uniform pressure) of each log's outline: outlines differ, the pressure distribution of one
surface does not), mu_c and the probe-radius offset. Per log, x_i = M_i X with a constant
sparse M_i (its poses from X, its c = c_i(uniform) X[0], its mu = X[1], offset = X[2]), so the
joint residuals, their Jacobian (each log's structured one times M_i) and the Gauss-Newton
Hessian are those of the logs, stacked. The globals are bounded; their standard deviations
come from the Gauss-Newton covariance ``s^2 (J^T J)^-1`` (s^2 the residual variance; white
noise, so a lower bound where the model is wrong) and, honestly, from the spread of the
leave-one-log-out estimates. The cross-validation re-solves the joint NLP without each log
(warm) and solves that log with the profile of the others: its pose error against the
log's ``true_*`` columns (evaluation only).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from tactile_nlp.config.limits import C_SCALE_BOUNDS
from tactile_nlp.config.physics_profile import PhysicsProfile
from tactile_nlp.config.problem import Problem, load_problem
from tactile_nlp.config.solve_settings import SolveSettings
from tactile_nlp.estimate import calibrate_checks, data_checks
from tactile_nlp.estimate.joint_solver import joint_solver
from tactile_nlp.estimate.outcome import PipelineError
from tactile_nlp.estimate.pipeline import (
    estimate,
    estimator_log,
    estimator_rows,
    hold_first_pose,
    load_data,
    make_guess,
    nlp_data,
    structure_for,
    time_line_of,
    with_free_space,
    with_size_prior,
)
from tactile_nlp.estimate.probe_fit import cone_scale_rad, probe_fit
from tactile_nlp.estimate.rig_shift import (
    LogRows,
    calibrate_shift,
    reference_log,
    reference_rows,
    shifted,
)
from tactile_nlp.estimate.stages import with_estimation
from tactile_nlp.model.mechanics import limit_surface_c
from tactile_nlp.nlp.formulation import (
    GlobalBounds,
    build,
    pack_parameters,
    prepare_data,
    start_point,
)
from tactile_nlp.nlp.joint import selection_map, stack

GLOBALS = ("c_scale", "mu_c", "probe_offset_mm")
PRINT_LEVEL = 0  # IPOPT output of the joint solve


@dataclass
class LogNLP:
    """One log's NLP with c, mu_c and the offset free, its start, bounds and parameters."""

    problem: Problem
    nlp: Any
    x0: np.ndarray
    lbx: np.ndarray
    ubx: np.ndarray
    p: np.ndarray
    c_uniform: float  # c(uniform pressure) of the log's outline, mm
    truth: Any
    log: Any
    knots: np.ndarray | None = None  # the rows of the knots (the estimator's log)
    elog: Any = None  # the estimator's log (probe centres, forces)


def free_physics(problem: Problem) -> Problem:
    """The problem with c, mu_c and the offset free and their per-log priors off (the joint
    NLP shares them; a prior per log would count 67 times)."""
    est = problem.estimation
    ph = replace(est.physics, c="free", mu_c="free", probe_offset="free", profile=None)
    w = replace(est.weights, c_prior=0.0, mu_prior=0.0, offset_prior=0.0)
    return with_estimation(problem, limit_surface="free", physics=ph, weights=w)


def log_nlp(problem: Problem, warm: bool = False,
            probe_shift_mm: tuple[float, float] | None = None) -> LogNLP:
    """Build one log's NLP as a solve would (time line, knots, guess, first pose held);
    ``warm``: start its poses at a solve with the believed physics (on three simulated logs
    the joint optimum is the same without it, and the build 3x faster); ``probe_shift_mm``:
    the rig's probe shift added to the log's probe centres and contacts first."""
    if problem.estimation.mode != "P":
        raise PipelineError(f"{problem.source}: estimation.mode: calibrate needs mode P (a "
                            f"known outline), got {problem.estimation.mode}")
    problem = free_physics(problem)
    log, truth = reference_log(problem, probe_shift_mm, "calibrate (mode P)")
    found = data_checks.check_problem_log(problem, log)
    log, _ = estimator_rows(problem, log)
    tl = time_line_of(problem, log)
    data_checks.enforce(found, problem.source, problem.log_path())
    est = problem.estimation
    elog = estimator_log(problem, log)
    data = prepare_data(elog, est.subsample, est.prediction, tl)
    data = with_size_prior(problem, with_free_space(problem, elog, data))
    n_points = len(truth.vertices)
    nlp = build(structure_for(problem, n_points, data))
    guess = make_guess(problem, data, n_points, truth)
    mu_c = problem.estimator_mu_c()
    ph = est.physics
    bounds = GlobalBounds(C_SCALE_BOUNDS, mu_c, ph.mu_c_bounds, ph.probe_offset_bounds_mm)
    x0, lbx, ubx = start_point(nlp, "P", guess.shape, guess.poses, true_shape=truth.vertices,
                               bounds=bounds)
    hold_first_pose(problem, nlp.layout, x0, lbx, ubx)
    p = pack_parameters(nlp.layout, nlp_data(problem, elog, data, tl), est, mu_c,
                        problem.estimator_probe_radius())
    if warm:  # the poses of a solve with the believed physics: a start near the optimum
        believed = {"c_scale": ph.c_scale, "mu_c": mu_c, "probe_offset_mm": ph.probe_offset_mm}
        res = estimate(profile_problem(problem, believed), log, truth)
        if np.array_equal(res.knots, data.knots):
            k = nlp.layout.n_x - len(nlp.layout.globals)
            x0[:k] = np.clip(res.solve.x[:k], lbx[:k], ubx[:k])
    return LogNLP(problem, nlp, x0, lbx, ubx, p, float(limit_surface_c(truth.vertices)),
                  truth, log, np.asarray(data.knots), elog)


def _maps(logs: list[LogNLP]) -> tuple[list[sp.csr_matrix], int]:
    """M_i (x_i = M_i X) for every log, and the length of X = [globals; locals...]."""
    pairs, start = [], len(GLOBALS)
    for item in logs:
        lay = item.nlp.layout
        n_local = lay.n_x - len(lay.globals)
        rows = [(k, start + k, 1.0) for k in range(n_local)]
        for name, g, scale in (("c", 0, item.c_uniform), ("mu", 1, 1.0),
                               ("probe_offset", 2, 1.0)):
            rows.append((lay.global_index(name), g, scale))
        pairs.append((rows, lay.n_x))
        start += n_local
    return [selection_map(n_x, start, rows) for rows, n_x in pairs], start


@dataclass
class JointSolve:
    """The joint solution: the globals, their sd, the solver's report."""

    values: dict[str, float]
    sd: dict[str, float]
    x: np.ndarray
    success: bool
    status: str
    iterations: int
    solve_s: float
    cost: float
    at_bound: list[str] = field(default_factory=list)  # globals on (within 1 % of) a bound
    start: dict[str, float] = field(default_factory=dict)  # the globals' start (the belief)


AT_BOUND_FRACTION = 0.01  # a global this close to a bound (of the bounds' width) sits on it


def globals_at_bound(x: np.ndarray, lb: np.ndarray, ub: np.ndarray) -> list[str]:
    """The globals (the first entries of x, in GLOBALS' order) within AT_BOUND_FRACTION of
    their bounds' width from a finite bound: the data do not determine them inside it."""
    k = len(GLOBALS)
    near = AT_BOUND_FRACTION * (ub[:k] - lb[:k])
    return [g for i, g in enumerate(GLOBALS)
            if np.isfinite(near[i]) and min(x[i] - lb[i], ub[i] - x[i]) <= near[i]]


def global_bounds(logs: list[LogNLP]) -> dict[str, tuple[float, float]]:
    """Each global's bounds in the joint NLP (those :func:`joint_start` sets)."""
    lay = logs[0].nlp.layout
    out = {"c_scale": C_SCALE_BOUNDS}
    for g, name in zip(GLOBALS[1:], ("mu", "probe_offset")):
        i = lay.global_index(name)
        out[g] = (float(logs[0].lbx[i]), float(logs[0].ubx[i]))
    return out


def joint_start(logs: list[LogNLP], maps: list[sp.csr_matrix], n: int
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """X0, lbX, ubX from the logs' own starts and bounds (the globals: the first log's)."""
    x0, lb, ub = np.zeros(n), np.full(n, -np.inf), np.full(n, np.inf)
    lay = logs[0].nlp.layout
    bounds = [(C_SCALE_BOUNDS, 1.0), None, None]
    for g, name in enumerate(("c", "mu", "probe_offset")):
        i = lay.global_index(name)
        if g == 0:
            (lo, hi), v = bounds[0]
            x0[0], lb[0], ub[0] = v, lo, hi
        else:
            x0[g], lb[g], ub[g] = logs[0].x0[i], logs[0].lbx[i], logs[0].ubx[i]
    for item, m in zip(logs, maps):
        cols = m[: item.nlp.layout.n_x - len(GLOBALS)].indices
        k = len(cols)
        x0[cols], lb[cols], ub[cols] = item.x0[:k], item.lbx[:k], item.ubx[:k]
    return x0, lb, ub


def joint_solve(logs: list[LogNLP], x_start: np.ndarray | None = None,
                max_iter: int = 300) -> JointSolve:
    """Solve the joint NLP (IPOPT, Gauss-Newton Hessian, structured Jacobians); ``x_start``:
    a warm start of the logs' poses (the globals start at the believed values)."""
    maps, n = _maps(logs)
    joint = stack([item.nlp for item in logs], [item.p for item in logs], maps)
    solver, keep = joint_solver(joint, max_iter, PRINT_LEVEL, "calibrate")
    x0, lb, ub = joint_start(logs, maps, n)
    if x_start is not None:  # the locals only: warm-started globals stalled at the start
        # (two of four folds of a leave-one-out on real pushes ended at the full solution's
        # values to 7 digits); the globals start at the believed values
        x0[len(GLOBALS):] = np.clip(x_start[len(GLOBALS):], lb[len(GLOBALS):],
                                    ub[len(GLOBALS):])
    zeros = np.zeros(joint.g.shape[0])
    t0 = time.perf_counter()
    out = solver(x0=x0, lbx=lb, ubx=ub, lbg=zeros, ubg=zeros)
    solve_s = time.perf_counter() - t0
    x = np.asarray(out["x"]).ravel()
    stats = solver.stats()
    status = str(stats.get("return_status"))
    rJ = ca.Function("rJ", [joint.X], [joint.r, joint.J, joint.Jg])
    rv, Jv, Jgv = rJ(x)
    sd = _global_sd(np.asarray(rv).ravel(), Jv.sparse(), lb, ub, x, Jgv.sparse())
    at_bound = globals_at_bound(x, lb, ub)
    return JointSolve(dict(zip(GLOBALS, (float(v) for v in x[:3]))), sd, x,
                      status in ("Solve_Succeeded", "Solved_To_Acceptable_Level"), status,
                      int(stats.get("iter_count", -1)), solve_s, float(out["f"]), at_bound,
                      dict(zip(GLOBALS, (float(v) for v in x0[:3]))))


def _global_sd(r: np.ndarray, J: sp.spmatrix, lb: np.ndarray, ub: np.ndarray,
               x: np.ndarray, Jg: sp.spmatrix | None = None) -> dict[str, float]:
    """sd of the globals: sqrt(diag(s^2 (J^T J)^-1)) on the free variables (Schur
    complement onto the globals); s^2 = cost / (rows - free variables + constraints). With
    equality constraints ``Jg`` (hard motion), the globals' block of the inverse of the KKT
    matrix [[J^T J, A^T], [A, 0]] instead: with the motion hard, c and mu_c enter only the
    constraints, and J^T J alone is singular in them. A global at its bound gets sd 0 and
    the key ``at_bound``."""
    free = np.flatnonzero(lb < ub)
    Jf = sp.csc_matrix(J)[:, free]
    H = (Jf.T @ Jf).tocsc()
    g = np.flatnonzero(free < len(GLOBALS))
    loc = np.flatnonzero(free >= len(GLOBALS))
    m = 0 if Jg is None else Jg.shape[0]
    s2 = float(r @ r) / max(1, len(r) - len(free) + m)
    try:
        if m == 0:
            H_ll = H[loc][:, loc].tocsc() + sp.identity(len(loc)) * 1e-12
            H_lg = H[loc][:, g].toarray()
            schur = H[g][:, g].toarray() - H_lg.T @ spla.splu(H_ll).solve(H_lg)
            cov = s2 * np.linalg.inv(schur)
        else:
            A = sp.csc_matrix(Jg)[:, free]
            reg = sp.diags(np.where(free >= len(GLOBALS), 1e-12, 0.0))
            K = sp.bmat([[H + reg, A.T], [A, None]], format="csc")
            E = np.zeros((K.shape[0], len(g)))
            E[g, np.arange(len(g))] = 1.0
            cov = s2 * spla.splu(K).solve(E)[g]
    except (np.linalg.LinAlgError, RuntimeError):
        # a singular information: the logs carry none on some global (a push that only
        # translates the object says nothing of c or mu_c); every free global unknown
        cov = np.full((len(g), len(g)), np.inf)
    sd = {name: 0.0 for name in GLOBALS}
    for k, i in enumerate(free[g]):
        sd[GLOBALS[i]] = float(math.sqrt(max(cov[k, k], 0.0)))
    return sd


def profile_problem(problem: Problem, values: dict[str, float]) -> Problem:
    """The problem with the physics known at ``values`` (what a profile does)."""
    est = problem.estimation
    ph = replace(est.physics, c="known", mu_c="known", probe_offset="known", profile=None,
                 c_scale=values["c_scale"], probe_offset_mm=values["probe_offset_mm"])
    return with_estimation(problem, physics=ph, friction_mu_c=values["mu_c"],
                           limit_surface="shape")


def held_out_error(item: LogNLP, values: dict[str, float], log: Any = None
                   ) -> dict[str, float]:
    """Solve the log (``log``: in place of the item's) with the physics at ``values``: pose
    RMSE against its true_* columns."""
    res = estimate(profile_problem(item.problem, values),
                   item.log if log is None else log, item.truth)
    m = res.metrics or {}
    return {"translation_rmse_mm": float(m.get("translation_rmse_mm", math.nan)),
            "rotation_rmse_deg": float(m.get("rotation_rmse_deg", math.nan))}


def _without(x: np.ndarray, maps: list[sp.csr_matrix], k: int) -> np.ndarray:
    """The joint X without log k's locals (a warm start of the fold)."""
    drop = maps[k][: maps[k].shape[0] - len(GLOBALS)].indices
    keep = np.ones(len(x), bool)
    keep[drop] = False
    return x[keep]


def cross_validate(logs: list[LogNLP], full: JointSolve,
                   offsets: list[float] | None = None,
                   shifts: list[Any] | None = None, progress: Any = None
                   ) -> list[dict[str, Any]]:
    """Leave one log out: joint solve on the others (warm), that log with their profile
    (``progress``: told which fold is going, since each one's solves print their own lines);
    ``offsets``: per fold, the probe offset sized without that log at the reference poses
    (with the rig's shift), in place of the fold's NLP's; ``shifts``: per fold, what to add
    to the held-out log's probe (the fold's rig shift less any the log already carries), as
    the import of a push with the fold's profile would."""
    say = progress or (lambda msg: None)
    maps, _ = _maps(logs)
    rows = []
    for k, item in enumerate(logs):
        others = logs[:k] + logs[k + 1:]
        src = Path(str(item.problem.source))
        say(f"leave-one-out {k + 1} of {len(logs)}: the joint solve without "
            f"{src.parent.name if src.stem == 'problem' else src.stem}, then that log with "
            "its physics")
        fold = joint_solve(others, _without(full.x, maps, k))
        if offsets is not None:
            fold.values["probe_offset_mm"] = offsets[k]
        err = held_out_error(item, fold.values,
                             None if shifts is None else shifted(item.log, shifts[k]))
        rows.append({"log": str(item.problem.source), **fold.values, **err,
                     "fold_success": fold.success})
    return rows


def between_pushes(logs: list[LogNLP], full: JointSolve) -> dict[str, Any]:
    """The scale of the cone term's robust loss for contacts from the probe
    (:func:`cone_scale_rad` over all rows of all logs at the joint solution: the median angle
    of the rows outside the cone of the calibrated mu_c)."""
    maps, _ = _maps(logs)
    excess = []
    for item, m in zip(logs, maps):
        _, poses, _ = item.nlp.layout.unpack_x(m @ full.x)
        k = item.knots
        force = (np.asarray(item.elog.force, dtype=float)[k] if item.elog.force is not None
                 else np.full((len(k), 2), np.nan))
        fit = probe_fit(item.truth.vertices, poses, np.asarray(item.elog.probe, float)[k], force,
                        item.problem.estimator_probe_radius(), full.values["mu_c"],
                        item.problem.estimation.softmin.temperature_mm)
        excess.append(fit.cone_excess_rad)
    return {"cone_scale_deg": math.degrees(cone_scale_rad(np.concatenate(excess)))}


def offset_spread(folds: list[dict[str, Any]]) -> float:
    """The probe offset's sd between pushes from the leave-one-log-out folds: the jackknife
    sd of the shared offset times sqrt(n) (for a mean of n pushes' offsets, the spread of
    the pushes). The joint solution alone cannot give it: with fixed contacts each log's
    poses absorb its own offset (on 8 real pushes its rows' median offsets agreed within
    0.04 mm, while the two halves' profiles differ by 1.5 mm)."""
    o = np.array([f["probe_offset_mm"] for f in folds], dtype=float)
    n = len(o)
    return float(np.std(o) * math.sqrt(n - 1) * math.sqrt(n)) if n > 2 else math.nan


def rig_of(problems: list[Problem]) -> dict[str, Any]:
    """The rig's probe shift (:func:`calibrate_shift`) from the problems' logs at their
    reference poses (an extrinsic calibration: it reads their true_* columns)."""
    rows = []
    for pr in problems:
        log, truth, _ = load_data(pr)
        if truth is None:  # log_nlp refuses it with the reason; a row-less fold keeps order
            rows.append(LogRows(str(pr.source), np.zeros(0), np.zeros((0, 2))))
            continue
        inc = np.ones(len(log.t), bool) if log.in_contact is None else log.in_contact
        rows.append(reference_rows(str(pr.source), truth.vertices, truth.poses, log.probe, inc,
                                   pr.estimator_probe_radius(),
                                   pr.estimation.softmin.temperature_mm))
    return calibrate_shift(rows)


# the physics priors' weights do not act where the profile holds the physics known
PRIOR_WEIGHTS = ("c_prior", "mu_prior", "offset_prior")


def physics_keys() -> tuple[str, ...]:
    """The settings a physics fit depends on, as problem-file keys: the motion model and
    every cost weight but the priors on the physics (sorted)."""
    from tactile_nlp.config.estimation_settings import WeightsSpec

    return tuple(sorted(["estimation.motion"] + [
        f"estimation.weights.{f.name}" for f in fields(WeightsSpec)
        if f.name not in PRIOR_WEIGHTS]))


def weight_defaults() -> dict[str, float]:
    """The schema's default of each cost weight, by problem-file key."""
    from tactile_nlp.config.estimation_settings import WeightsSpec

    return {f"estimation.weights.{f.name}": float(f.default) for f in fields(WeightsSpec)}


def calibrated_with(problems: list[Problem]) -> tuple[SolveSettings, list[str]]:
    """The estimation settings the joint NLP's cost and motion model used, as problem-file
    keys: the motion model, and each cost weight off the schema's default (the priors on
    the physics aside), where every log's problem agrees (the profile's
    ``calibrated_with``); and the keys on which they disagree (not recorded)."""
    each = [SolveSettings.of(pr, physics_keys()) for pr in problems]
    agreed, disagree = SolveSettings.shared(each, pool=False)
    return agreed.without(weight_defaults()), disagree


def calibrate(paths: list[Path], overrides: list[str] | None = None, cv: bool = True,
              progress: Any = None, warm: bool = False, probe_shift: bool = False,
              shift_logs: bool = False
              ) -> tuple[PhysicsProfile, JointSolve, list[dict[str, Any]]]:
    """Load the problems, size the rig's probe shift (``probe_shift``: from the logs'
    reference poses), solve the joint NLP (on the logs as imported; ``shift_logs``: with the
    shift applied), cross-validate; the profile.

    The joint NLP's physics on the logs as imported held out better on the MIT pushes than on
    the shifted logs (results/real_truthfree_probe_shift.md against
    real_truthfree_shifted_logs.md); the shift then serves the import's contacts. The shift
    is off by default: on the held-out MIT pushes it did not improve the median translation
    nor the worst push (docs/real-robots.md)."""
    say = progress or (lambda msg: None)
    t0 = time.perf_counter()
    problems = [load_problem(p, overrides) for p in paths]
    for p, pr in zip(paths, problems):
        if pr.estimation.physics.profile:
            raise PipelineError(
                f"{p}: estimation.physics.profile is {pr.estimation.physics.profile}: a log "
                "solved with a profile already carries its physics (its probe radius the "
                "profile's offset, its logged probe its shift): calibrating on it counts them "
                "twice; calibrate on the logs imported without --physics")
    rig = rig_of(problems) if probe_shift else None
    shift = None
    if rig is not None and "probe_shift_mm" in rig:
        shift = tuple(rig["probe_shift_mm"])
        sd = rig["probe_shift_sd_mm"]
        cvr = rig["cross_validation"]
        say(f"rig probe shift ({shift[0]:+.3f}, {shift[1]:+.3f}) mm (sd {sd[0]:.2g}, "
            f"{sd[1]:.2g}; from the logs' reference poses): held-out logs' median offsets "
            f"missed by {cvr['rms_miss_with_shift_mm']:.3g} mm RMS with it, "
            f"{cvr['rms_miss_without_shift_mm']:.3g} without")
    elif rig is not None:
        say(f"no rig probe shift: {rig['reason']}")
    logs = [log_nlp(pr, warm, shift if shift_logs else None) for pr in problems]
    build_s = time.perf_counter() - t0
    say(f"built {len(logs)} log NLPs in {build_s:.1f} s")
    full = joint_solve(logs)
    nlp_offset = full.values["probe_offset_mm"]
    if shift is not None:
        # with the shift, the probe's offset is sized in the same fit at the reference poses:
        # the joint NLP cannot size it (each log's poses absorb it), so there it stays free
        # as a nuisance that c_scale and mu_c are solved with (held at the reference's, the
        # NLP's c_scale fell from 0.89 to 0.67 on 8 real pushes and a held-out butterfly
        # push went from 2.0 to 5.9 mm)
        full.values["probe_offset_mm"] = rig["offset_at_reference_mm"]
        say(f"probe offset {rig['offset_at_reference_mm']:+.3f} mm, sized with the shift "
            f"(the joint NLP's nuisance offset: {nlp_offset:+.3f} mm)")
    say(f"joint solve: {full.status}, {full.iterations} iterations, {full.solve_s:.1f} s: "
        + ", ".join(f"{k} {v:.4g} (sd {full.sd[k]:.2g})" for k, v in full.values.items()))
    spread = between_pushes(logs, full)
    fold_offsets = fold_shifts = None
    if shift is not None:  # each held-out log as the import with its fold's profile makes it
        rig_folds = rig["cross_validation"]["folds"]
        fold_offsets = [f["offset_at_reference_mm"] for f in rig_folds]
        fold_shifts = [np.subtract(f["probe_shift_mm"], shift if shift_logs else 0.0)
                       for f in rig_folds]
    folds = (cross_validate(logs, full, fold_offsets, fold_shifts, say)
             if cv and len(logs) > 1 else [])
    if len(folds) > 2:
        spread["probe_offset_sd_mm"] = offset_spread(folds)
    say("between pushes: cone scale " + f"{spread['cone_scale_deg']:.3g} deg"
        + (f", offset sd {spread['probe_offset_sd_mm']:.3g} mm"
           if "probe_offset_sd_mm" in spread else ""))
    if rig is not None:
        rig["physics_on_shifted_logs"] = bool(shift_logs and shift is not None)
    extra: dict[str, Any] = {"solve": {
        "success": full.success, "status": full.status, "iterations": full.iterations,
        "build_s": round(build_s, 2), "solve_s": round(full.solve_s, 2),
        "cost": full.cost,
        "bounds": {k: [float(lo), float(hi)] for k, (lo, hi) in global_bounds(logs).items()},
        "at_bound": full.at_bound, "probe_offset_nlp_mm": nlp_offset,
        "sd_is": "Gauss-Newton s^2 (J^T J)^-1: white-noise, a lower bound under model error"},
        "between_pushes": spread}
    if rig is not None:
        extra["rig"] = rig
    if folds:
        spread = {k: float(np.std([f[k] for f in folds]) * math.sqrt(len(folds) - 1))
                  for k in GLOBALS}  # the jackknife sd of each global
        extra["cross_validation"] = {
            "kind": "leave one log out", "jackknife_sd": spread,
            "median_translation_rmse_mm": float(np.nanmedian(
                [f["translation_rmse_mm"] for f in folds])),
            "median_rotation_rmse_deg": float(np.nanmedian(
                [f["rotation_rmse_deg"] for f in folds])),
            "folds": folds}
    sd = dict(full.sd)
    if shift is not None:  # the offset was sized with the shift: its jackknife sd there
        sd["probe_offset_mm"] = rig["offset_at_reference_sd_mm"]
    # the checks read the joint NLP's own solution: with the shift, the profile's offset is
    # the reference fit's, which never equals the start, so a stalled NLP would pass as moved
    extra["checks"] = calibrate_checks.checks(
        {**full.values, "probe_offset_mm": nlp_offset}, full.start, full.sd, full.iterations,
        folds, extra["between_pushes"],
        logs[0].problem.estimation.physics.probe_offset_bounds_mm, cv,
        at_bound=full.at_bound, bounds=global_bounds(logs))
    settings, disagree = calibrated_with(problems)
    if disagree:
        extra["checks"]["warnings"].append(
            f"the logs' problems differ in {', '.join(disagree)}: the profile records the "
            "settings they share only, so a problem that uses it gets none of these (set "
            "them as the calibration logs had them)")
    prof = PhysicsProfile(**full.values, sd=sd, logs=[str(p) for p in paths], extra=extra,
                          calibrated_with=settings)
    return prof, full, folds
