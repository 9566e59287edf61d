"""The whole job for one problem: data (simulated or loaded), guess, NLP, IPOPT, metrics.

Used alike by ``tactile-nlp solve``, the sweep runner and the benchmarks, so that every
number comes from the same code path.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from tactile_nlp import data_checks, record, stages
from tactile_nlp.contact_log import ContactLog, load_csv
from tactile_nlp.continuation import CoarseStage, interpolate_poses, transfer_shape
from tactile_nlp.exploration import SimulationInfo, add_observation_noise, contour_following
from tactile_nlp.formulation import (
    Structure,
    TactileData,
    TactileNLP,
    build,
    pack_parameters,
    prepare_data,
    start_point,
)
from tactile_nlp.initial_guess import (
    GuessResult,
    boundary_radius,
    circle_shape,
    noisy_truth_guess,
    paper_guess,
    resample_polygon,
    truth_guess,
)
from tactile_nlp.mechanics import limit_surface_c
from tactile_nlp.metrics import G_metric, evaluate
from tactile_nlp.problem import Problem
from tactile_nlp.settings import SolverSpec
from tactile_nlp.solver import SolveOutput, solve
from tactile_nlp.stages import with_estimation  # noqa: F401 (public here: peers, benchmarks)
from tactile_nlp.terms import hard_constraint_flags, weights_of


class PipelineError(ValueError):
    """A problem that cannot be run as configured (e.g. mode P without a known shape)."""


@dataclass
class Truth:
    """Ground truth of a simulated (or annotated) log."""

    vertices: np.ndarray  # (n, 2) true polygon, object frame about its centroid, mm
    poses: np.ndarray  # (R, 3) true pose at every raw sample of the log


def simulate_problem(problem: Problem) -> tuple[ContactLog, SimulationInfo]:
    """The observed contact log of ``data.simulate`` (noise, outliers, gaps applied).

    The log keeps the true poses (columns true_*). Rows inside a contact gap are dropped;
    during a gap the probe glides on without pushing, so the object stays put.
    """
    sim = problem.data.simulate
    if sim is None:
        raise PipelineError(f"{problem.source}: data: no simulate section")
    v = problem.object.vertices()
    c_true = problem.object.pressure_c_scale * float(limit_surface_c(v))
    rng = np.random.default_rng(sim.seed)
    no_push = np.zeros(sim.steps, dtype=bool)
    for a, b in sim.gaps:
        no_push[a:b] = True
    start = sim.start if isinstance(sim.start, str) else tuple(sim.start)
    pp = sim.probe_pushes
    true_log, info = contour_following(
        v,
        problem.probe.radius,
        problem.friction.mu_c,
        sim.steps,
        sim.step_mm,
        sim.push_angle_deg,
        start=start,
        initial_pose=tuple(sim.initial_pose),
        c=c_true,
        motion_pct=sim.noise.motion_pct,
        rng=rng,
        probe_pushes=(pp.every, pp.steps, pp.angle_deg),
        no_push=no_push if no_push.any() else None,
    )
    log = add_observation_noise(true_log, sim.noise, rng)
    if sim.outliers.fraction > 0:
        rows = rng.random(len(log)) < sim.outliers.fraction
        ang = rng.uniform(0, 2 * np.pi, rows.sum())
        log.contact[rows] += sim.outliers.magnitude_mm * np.column_stack([np.cos(ang), np.sin(ang)])
    if no_push.any():
        keep = ~no_push
        keep[-1] = True
        log = ContactLog(
            t=log.t[keep],
            probe=log.probe[keep],
            contact=log.contact[keep],
            normal=log.normal[keep],
            true_pose=None if log.true_pose is None else log.true_pose[keep],
        )
    return log, info


def load_data(problem: Problem) -> tuple[ContactLog, Truth | None, SimulationInfo | None]:
    """The problem's contact log and, where known, its ground truth."""
    if problem.data.simulate is not None:
        log, info = simulate_problem(problem)
        return log, Truth(problem.object.vertices(), log.true_pose), info
    path = problem.log_path()
    # rows without contact are left out (a jump in t) until the estimator reads the time line
    log = load_csv(path).in_contact_rows()
    truth = None
    if log.true_pose is not None:
        truth = Truth(problem.object.vertices(), log.true_pose)
    return log, truth, None


@dataclass
class Estimate:
    """Everything one solve produced."""

    shape: np.ndarray  # (N, 2) estimated control points, object frame, mm
    poses: np.ndarray  # (T, 3) estimated poses at the knots
    knots: np.ndarray  # (T,) row indices of the knots in the log
    c: float  # limit-surface constant of the estimate (mm)
    guess: GuessResult
    solve: SolveOutput
    nlp: TactileNLP
    data: TactileData
    x0: np.ndarray
    p: np.ndarray
    lbx: np.ndarray
    ubx: np.ndarray
    build_s: float  # symbolic construction
    guess_s: float
    metrics: dict[str, float] = field(default_factory=dict)  # empty without truth
    metrics_initial: dict[str, float] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    # earlier solves that led to this one (coarse-to-fine, robust, staged c, radius search)
    stages: list[record.Stage] = field(default_factory=list)
    probe_radius: float | None = None  # radius the contacts were re-derived with (None: logged)
    # the posterior covariance of the last stage (estimation.uncertainty) and its record
    posterior: Any = None  # tactile_nlp.uncertainty.Posterior
    uncertainty: record.Uncertainty | None = None

    @property
    def total_build_s(self) -> float:
        """Symbolic construction + nlpsol of every stage."""
        return self.build_s + self.solve.solver_build_s + sum(s.build_s for s in self.stages)

    @property
    def total_solve_s(self) -> float:
        """IPOPT wall time of every stage."""
        return self.solve.solve_s + sum(s.solve_s for s in self.stages)

    @property
    def total_iterations(self) -> int:
        """IPOPT iterations of every stage."""
        return self.solve.iterations + sum(s.iterations for s in self.stages)

    def stage_record(self, label: str) -> record.Stage:
        """This solve as one entry of a later stage's ``stages``."""
        return record.Stage(
            stage=label,
            n_knots=int(len(self.knots)),
            n_control_points=int(len(self.shape)),
            limit_surface=self.nlp.structure.limit_surface,
            robust=self.nlp.structure.robust,
            status=self.solve.status,
            success=self.solve.success,
            iterations=self.solve.iterations,
            build_s=self.build_s + self.solve.solver_build_s,
            solve_s=self.solve.solve_s,
            cost=_finite(self.solve.f),
            G_mm=self.metrics.get("G_mm"),
        )


def structure_for(problem: Problem, n_points: int, data: TactileData) -> Structure:
    """The NLP structure a problem asks for.

    In mode S the poses are fixed, so hard motion constraints would over-determine the
    problem (the true poses satisfy the discretised model only approximately): there the
    motion model is always a soft penalty, which informs the shape through c.
    """
    est = problem.estimation
    return Structure(
        n_points=n_points,
        n_knots=data.n_knots,
        steps_per_interval=data.steps.shape[1],
        motion="soft" if est.mode == "S" else est.motion,
        prediction=est.prediction,
        softmin=est.softmin.kind,
        hessian=est.hessian,
        limit_surface=est.limit_surface,
        robust=est.robust,
        **hard_constraint_flags(weights_of(est.weights)),  # a zero weight: no constraint
        motion_intervals=data.motion_intervals,
        threads=est.solver.threads,
    )


def estimator_log(problem: Problem, log: ContactLog) -> ContactLog:
    """The log as the estimator sees it: with ``estimation.probe_radius`` set, contacts are
    re-derived from probe centre and normal with that radius (a probe without a skin)."""
    r = problem.estimation.probe_radius
    if r is None:
        return log
    return replace(log, contact=log.probe - r * log.normal)


def make_guess(
    problem: Problem, data: TactileData, n_points: int, truth: Truth | None
) -> GuessResult:
    """The initial guess the problem asks for (the paper's, or the truth for experiments)."""
    ig = problem.estimation.initial_guess
    if ig.kind == "paper":
        radius = 30.0 if ig.radius_mm == "auto" else float(ig.radius_mm)
        g = paper_guess(data.contact, data.normal, n_points, radius)
        if ig.radius_mm == "auto":
            g.shape = circle_shape(n_points, boundary_radius(data.contact, g.period))
        return g
    if truth is None:
        raise PipelineError(
            f"{problem.source}: estimation.initial_guess.kind: {ig.kind!r} needs the ground "
            "truth, which this log does not have"
        )
    shape = resample_polygon(truth.vertices, n_points)
    poses = truth.poses[data.knots]
    if ig.kind == "truth":
        return truth_guess(shape, poses)
    rng = np.random.default_rng(ig.seed)
    n = ig.noise
    return noisy_truth_guess(shape, poses, n.position_mm, n.angle_deg, n.shape_mm, rng)


def estimate(
    problem: Problem,
    log: ContactLog,
    truth: Truth | None = None,
    solver_factory: Callable[[TactileNLP, SolverSpec], Any] | None = None,
    warm: Estimate | None = None,
) -> Estimate:
    """Build, guess and solve, in the stages the settings ask for (:mod:`tactile_nlp.stages`:
    coarse, main, radius search, robust, free c); evaluate against the truth when known.

    ``solver_factory(nlp, options)`` may supply a prebuilt solver Function (e.g. one loaded
    from a compiled library) for the solves with the requested problem's NLP structure (the
    last stage, and a radius search that is last but for nothing else); earlier stages get a
    fresh IPOPT nlpsol. The log is first checked against the model
    (:mod:`tactile_nlp.data_checks`): a contradiction raises ``DataError``, doubts become
    warnings of the result. ``warm``: start from that estimate's shape and poses instead of the
    initial guess (resampled to this problem's control points, interpolated to its knots);
    a warm start replaces the coarse, radius-search and robust stages, not ``staged`` c.
    """
    found = data_checks.check_log(log, problem.estimator_probe_radius())
    data_warnings = data_checks.enforce(found, problem.source)  # DataError: nothing to solve

    def solve_stage(p: Problem, start: Estimate | None, final: bool) -> Estimate:
        return _solve_once(p, log, truth, solver_factory if final else None, start)

    plan = stages.plan(problem, len(log), warm=warm is not None)
    result = stages.run(plan, stages.StageContext(log, truth, solve_stage), problem, warm)
    result.warnings = [f"data: {w}" for w in data_warnings] + result.warnings
    if problem.estimation.uncertainty.enabled:
        attach_uncertainty(result, problem)
    return result


def attach_uncertainty(result: Estimate, problem: Problem) -> None:
    """The posterior covariance at the last stage's solution (``estimation.uncertainty``),
    into ``result.posterior`` and ``result.uncertainty``; where it cannot be computed (the
    data leave the estimate unidentified) a warning says why."""
    from tactile_nlp import uncertainty

    try:
        result.posterior, result.uncertainty = uncertainty.of_estimate(
            result, problem.estimation.uncertainty)
    except ValueError as e:
        result.warnings.append(f"uncertainty not computed: {e}")
        return
    result.warnings += [f"uncertainty: {w}" for w in result.posterior.warnings]


def coarse_stage_of(problem: Problem, n_rows: int) -> CoarseStage | None:
    """The coarse stage ``estimation.continuation`` asks for on a log of ``n_rows``, if any."""
    return stages.coarse_stage_of(problem, n_rows)


def _solve_once(
    problem: Problem,
    log: ContactLog,
    truth: Truth | None,
    solver_factory: Callable[[TactileNLP, SolverSpec], Any] | None,
    warm: Estimate | None,
) -> Estimate:
    """One IPOPT solve of the problem as configured (no stages)."""
    est = problem.estimation
    log = estimator_log(problem, log)
    data = prepare_data(log, est.subsample, est.prediction)
    if est.mode in ("P", "S") and truth is None:
        raise PipelineError(
            f"{problem.source}: estimation.mode: {est.mode} fixes the true "
            f"{'shape' if est.mode == 'P' else 'poses'}, but the log has no ground truth"
        )
    n_points = len(truth.vertices) if est.mode == "P" else est.control_points

    t0 = time.perf_counter()
    nlp = build(structure_for(problem, n_points, data))
    t1 = time.perf_counter()
    guess = replace(make_guess(problem, data, n_points, truth), knots=data.knots)
    t2 = time.perf_counter()

    lay = nlp.layout
    shape0, poses0 = guess.shape.copy(), guess.poses.copy()
    if warm is not None:
        shape0 = transfer_shape(warm.shape, n_points)
        same_knots = np.array_equal(warm.knots, data.knots)
        poses0 = (
            warm.poses.copy()
            if same_knots
            else interpolate_poses(warm.knots, warm.poses, data.knots)
        )
    x0, lbx, ubx = start_point(
        nlp, est.mode, shape0, poses0,
        true_shape=None if truth is None else truth.vertices,
        true_poses=None if truth is None else truth.poses[data.knots],
        c_start=None if warm is None else warm.c, c_bounds_scale=est.c_bounds_scale,
    )
    shape0, poses0, _ = lay.unpack_x(x0)
    p = pack_parameters(lay, data, est, problem.estimator_mu_c())
    options = est.solver
    solver = None if solver_factory is None else solver_factory(nlp, options)
    out = solve(nlp, x0, p, lbx, ubx, options, solver=solver)
    shape, poses, c_free = lay.unpack_x(out.x)
    c = c_free if c_free is not None else float(limit_surface_c(shape))
    result = Estimate(shape, poses, data.knots, c, guess, out, nlp, data, x0, p, lbx, ubx,
                      t1 - t0, t2 - t1, probe_radius=est.probe_radius)
    if truth is not None:
        true_poses = truth.poses[data.knots]
        result.metrics = evaluate(shape, poses, truth.vertices, true_poses)
        result.metrics["c_true_uniform_mm"] = float(limit_surface_c(truth.vertices))
        result.metrics_initial = {"G_mm": G_metric(shape0, poses0, truth.vertices, true_poses)}
    if not out.success:
        result.warnings.append(
            f"IPOPT did not converge: status {out.status} after {out.iterations} iterations; "
            "the result is its last iterate"
        )
    return result


def result_record(problem: Problem, result: Estimate, total_s: float) -> record.Result:
    """The result record of a job (what result.json holds)."""
    s = result.solve
    m = result.metrics
    return record.Result(
        problem=problem.name,
        source=problem.source,
        mode=problem.estimation.mode,
        motion=result.nlp.structure.motion,
        motion_requested=problem.estimation.motion,
        prediction=problem.estimation.prediction,
        hessian=problem.estimation.hessian,
        success=s.success,
        status=s.status,
        iterations=result.total_iterations,
        iterations_last_stage=s.iterations,
        G_mm=m.get("G_mm"),
        G_initial_mm=result.metrics_initial.get("G_mm"),
        metrics={k: _finite(v) for k, v in m.items()},
        cost=_finite(s.f),
        constraint_violation=_finite(s.constraint_violation),
        n_timesteps=int(len(result.knots)),
        n_control_points=int(len(result.shape)),
        c_mm=_finite(result.c),
        probe_radius_mm=result.probe_radius,
        guess=record.Guess(
            method=result.guess.method,
            n_corners=result.guess.n_corners,
            period_knots=_finite(result.guess.period),
            dtheta_per_rev_rad=_finite(result.guess.dtheta_per_rev),
            n_knots=None if result.guess.knots is None else int(len(result.guess.knots)),
        ),
        time=record.Timing(
            build_s=result.total_build_s,
            symbolic_s=result.build_s,
            nlpsol_s=s.solver_build_s,
            guess_s=result.guess_s,
            solve_s=result.total_solve_s,
            total_s=total_s,
        ),
        stages=list(result.stages),
        shape=result.shape.tolist(),
        poses=result.poses.tolist(),
        knots=result.knots.tolist(),
        warnings=list(result.warnings),
        settings=problem.to_dict(),
        uncertainty=result.uncertainty,
    )


def summary(problem: Problem, result: Estimate, total_s: float) -> dict[str, Any]:
    """The result.json content (:func:`result_record` as a dict)."""
    return result_record(problem, result, total_s).to_dict()


def _finite(v: Any) -> float | None:
    """A number for the record: None where it is missing or not finite (JSON has no nan)."""
    if v is None:
        return None
    v = float(v)
    return v if np.isfinite(v) else None
