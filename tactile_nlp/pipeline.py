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

from tactile_nlp import data_checks, plausibility, record, stages
from tactile_nlp.contact_log import ContactLog, load_csv
from tactile_nlp.continuation import CoarseStage, interpolate_poses, transfer_shape
from tactile_nlp.diagnostics import (  # noqa: F401 (public here: the pipeline's findings)
    physics_record,
    physics_warnings,
    time_line_record,
    time_line_text,
    unpinned_knots,
    unpinned_warning,
)
from tactile_nlp.exploration import SimulationInfo, add_observation_noise, contour_following
from tactile_nlp.formulation import (
    GlobalBounds,
    Structure,
    TactileData,
    TactileNLP,
    build,
    pack_parameters,
    prepare_data,
    start_point,
)
from tactile_nlp.free_space import probe_samples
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
from tactile_nlp.partial_logs import is_partial, known_shape_guess, partial_guess
from tactile_nlp.plausibility import Plausibility
from tactile_nlp.problem import Problem
from tactile_nlp.settings import SolverSpec, physics_modes
from tactile_nlp.solver import SolveOutput, solve
from tactile_nlp.stages import with_estimation  # noqa: F401 (public here: peers, benchmarks)
from tactile_nlp.terms import hard_constraint_flags, optional_terms, weights_of
from tactile_nlp.timeline import Timeline, classify, normal_glitches, without_glitches

COVERAGE_WARNING = 0.9  # mode PS: warn when the contacts covered less of the outline
PARTIAL_RADIUS_MM = 30.0  # a partial log's circle guess (mode PS, radius auto): the paper's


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
    log = load_csv(path)  # all rows: the time line reads the rows without contact too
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
    physics: dict[str, float] = field(default_factory=dict)  # c, mu, probe_offset used
    unpinned: list[tuple[int, int, np.ndarray]] = field(default_factory=list)  # runs not pinned
    glitch_rows: list[int] = field(default_factory=list)  # rows read as without contact
    # the checks of the estimate against the data (None: not checked)
    plausibility: Plausibility | None = None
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
    modes = physics_modes(problem)  # a stage's problem has staged quantities resolved
    return Structure(
        n_points=n_points,
        n_knots=data.n_knots,
        steps_per_interval=data.steps.shape[1],
        motion="soft" if est.mode == "S" else est.motion,
        prediction=est.prediction,
        softmin=est.softmin.kind,
        hessian=est.hessian,
        limit_surface="free" if modes["c"] == "free" else "shape",
        friction="free" if modes["mu_c"] == "free" else "known",
        probe_offset="free" if modes["probe_offset"] == "free" else "known",
        lift_c=est.lift_c,
        robust=est.robust,
        **hard_constraint_flags(weights_of(est.weights)),  # a zero weight: no constraint
        motion_intervals=data.motion_intervals,
        cut_intervals=data.cut_intervals,
        threads=est.solver.threads,
        # a zero weight: not built; the size prior only where it has a size (partial logs)
        optional_terms=tuple(t for t in optional_terms(weights_of(est.weights))
                             if t != "R" or data.size_prior_mm),
        frame_fixed=holds_first_pose(problem),  # the centroid gauge is then redundant
    )


def estimator_rows(problem: Problem, log: ContactLog) -> tuple[ContactLog, np.ndarray]:
    """The log with its sensing glitches made rows without contact
    (``estimation.time_line.max_normal_jump_deg``), and those rows."""
    glitches = normal_glitches(log, problem.estimation.time_line.max_normal_jump_deg)
    return without_glitches(log, glitches), glitches


def time_line_of(problem: Problem, log: ContactLog) -> Timeline:
    """The time line of a log (its glitches already out) as ``estimation.time_line`` reads
    it."""
    tl = problem.estimation.time_line
    try:
        return classify(log, max_dropout_samples=tl.max_dropout_samples,
                        max_retreat_mm=tl.max_retreat_mm, counting=tl.counting)
    except ValueError as e:
        raise PipelineError(f"{problem.source}: {e}") from e


def with_free_space(problem: Problem, log: ContactLog, data: TactileData) -> TactileData:
    """The data with the free-space term's probe samples (:mod:`tactile_nlp.free_space`)
    when its weight is positive: clearance = the believed radius minus the margin."""
    if "F" not in optional_terms(weights_of(problem.estimation.weights)):
        return data
    clearance = problem.estimator_probe_radius() - problem.estimation.free_space_margin_mm
    samples = probe_samples(log.probe, log.normal, data.knots, data.steps.shape[1],
                            data.motion_intervals, clearance)
    return replace(data, free_space=samples)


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
    """The initial guess the problem asks for: the paper's (a log that goes once around),
    the known outline dead-reckoned from the first pose (mode P with a pose, or a partial
    log), a circle behind the first contact (mode PS, a partial log), or the truth for
    experiments."""
    ig = problem.estimation.initial_guess
    if ig.kind == "paper":
        return _data_guess(problem, data, n_points, truth)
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


def _data_guess(
    problem: Problem, data: TactileData, n_points: int, truth: Truth | None
) -> GuessResult:
    """The guess from the data (``initial_guess.kind: paper``), see :func:`make_guess`."""
    est = problem.estimation
    ig = est.initial_guess
    pose = None if ig.pose is None else np.asarray(ig.pose, dtype=float)
    partial = ig.partial_logs and is_partial(data.normal)
    if est.mode == "P" and truth is not None and (pose is not None or partial):
        v = truth.vertices
        w = est.weights
        return known_shape_guess(v, data.contact, data.normal, data.steps,
                                 data.motion_intervals, float(limit_surface_c(v)),
                                 problem.estimator_mu_c(), pose, weights=(w.D, w.G))
    radius = None if ig.radius_mm == "auto" else float(ig.radius_mm)
    if partial and est.mode == "PS":
        return partial_guess(data.contact, data.normal, data.steps, data.motion_intervals,
                             n_points, partial_radius(problem, data), problem.estimator_mu_c(),
                             pose)
    g = paper_guess(data.contact, data.normal, n_points, 30.0 if radius is None else radius)
    if radius is None:
        g.shape = circle_shape(n_points, boundary_radius(data.contact, g.period))
    if pose is not None:  # the guess moved rigidly so that its first knot is at the pose
        g.poses[:, :2] += pose[:2] - g.poses[0, :2]
        g.poses[:, 2] += pose[2] - g.poses[0, 2]
    return g


def holds_first_pose(problem: Problem) -> bool:
    """Mode P with a first pose to hold (``initial_guess.pose`` and ``hold_pose``)."""
    ig = problem.estimation.initial_guess
    return problem.estimation.mode == "P" and ig.pose is not None and ig.hold_pose


def partial_radius(problem: Problem, data: TactileData) -> float:
    """The size of a partial log's circle guess (mode PS): ``initial_guess.radius_mm``, or
    with ``auto`` the paper's 30 mm unless the contacts span more than twice that (one side
    seen: the size is a prior)."""
    r = problem.estimation.initial_guess.radius_mm
    if r != "auto":
        return float(r)
    return max(PARTIAL_RADIUS_MM, 0.5 * float(np.max(np.ptp(data.contact, axis=0))))


def with_size_prior(problem: Problem, data: TactileData) -> TactileData:
    """A partial log in mode PS gets the size term's prior (the circle guess's radius): the
    contacts seen from one side cannot tell how large the rest is."""
    ig = problem.estimation.initial_guess
    if (problem.estimation.mode != "PS" or ig.kind != "paper" or not ig.partial_logs
            or not is_partial(data.normal)):
        return data
    return replace(data, size_prior_mm=partial_radius(problem, data))


def hold_first_pose(problem: Problem, lay: Any, x0: np.ndarray, lbx: np.ndarray,
                    ubx: np.ndarray) -> None:
    """Mode P with ``initial_guess.pose`` and ``hold_pose``: the first knot is held at the
    given (measured) pose, in place. With a known outline on a one-sided push the pose
    along the pushed face is otherwise pinned by nothing but the motion model."""
    if not holds_first_pose(problem):
        return
    i = lay.pose_slice.start
    x0[i : i + 3] = lbx[i : i + 3] = ubx[i : i + 3] = np.asarray(
        problem.estimation.initial_guess.pose, dtype=float)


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
    found = data_checks.check_problem_log(problem, log)
    log, glitches = estimator_rows(problem, log)
    timeline = time_line_of(problem, log)
    data_warnings = data_checks.enforce(found, problem.source)  # DataError: nothing to solve

    def solve_stage(p: Problem, start: Estimate | None, final: bool) -> Estimate:
        return _solve_once(p, log, truth, solver_factory if final else None, start, timeline)

    n_rows = int(np.sum(log.in_contact))  # knots are rows in contact
    plan = stages.plan(problem, n_rows, warm=warm is not None)
    result = stages.run(plan, stages.StageContext(log, truth, solve_stage), problem, warm)
    result.warnings = [f"data: {w}" for w in data_warnings] + result.warnings
    result.glitch_rows = [int(i) for i in glitches]
    result.warnings += physics_warnings(problem, result)
    result.unpinned = unpinned_knots(result.data, result.poses)
    result.warnings += [unpinned_warning(result, a, b, u) for a, b, u in result.unpinned]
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
    timeline: Timeline | None = None,
) -> Estimate:
    """One IPOPT solve of the problem as configured (no stages)."""
    est = problem.estimation
    timeline = time_line_of(problem, log) if timeline is None else timeline
    log = estimator_log(problem, log)
    data = prepare_data(log, est.subsample, est.prediction, timeline)
    data = with_size_prior(problem, with_free_space(problem, log, data))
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
    mu_c = problem.estimator_mu_c()
    ph = est.physics
    bounds = GlobalBounds(est.c_bounds_scale, mu_c, ph.mu_c_bounds, ph.probe_offset_bounds_mm)
    x0, lbx, ubx = start_point(
        nlp, est.mode, shape0, poses0,
        true_shape=None if truth is None else truth.vertices,
        true_poses=None if truth is None else truth.poses[data.knots],
        c_start=None if warm is None else warm.c, bounds=bounds,
        starts=None if warm is None else {k: v for k, v in warm.physics.items() if k != "c"},
    )
    hold_first_pose(problem, lay, x0, lbx, ubx)
    shape0, poses0, _ = lay.unpack_x(x0)
    p = pack_parameters(lay, data, est, mu_c)
    options = est.solver
    solver = None if solver_factory is None else solver_factory(nlp, options)
    out = solve(nlp, x0, p, lbx, ubx, options, solver=solver)
    shape, poses, c_x = lay.unpack_x(out.x)
    c = c_x if c_x is not None else ph.c_scale * float(limit_surface_c(shape))
    result = Estimate(shape, poses, data.knots, c, guess, out, nlp, data, x0, p, lbx, ubx,
                      t1 - t0, t2 - t1, probe_radius=est.probe_radius,
                      physics={"c": c, "mu": mu_c, "probe_offset": ph.probe_offset_mm,
                               **lay.global_values(out.x)})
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
    _check_plausibility(result, est.mode, log, guess.shape)
    return result


def _check_plausibility(result: Estimate, mode: str, log: ContactLog,
                        initial_shape: np.ndarray) -> None:
    """Check the estimate against the data (:mod:`tactile_nlp.plausibility`); an implausible
    one is no success, whatever IPOPT's status, and its warning says what is wrong."""
    if mode == "S":  # the poses are the truth's; the shape alone is checked by G and S
        return
    s = result.solve
    pl = plausibility.check(result.shape, result.poses, result.c, result.data, log.probe,
                            s.constraint_violation, initial_shape, shape_known=mode == "P")
    result.plausibility = pl
    if mode == "PS" and pl.coverage is not None and pl.coverage < COVERAGE_WARNING:
        result.warnings.append(
            f"the contacts covered {100 * pl.coverage:.0f} % of the estimated outline; the rest "
            "is unobserved: its shape there comes from the priors (even spacing S, the size "
            "prior R, the probe's free space F), not from contacts")
    if not pl.ok:
        s.success = False
        result.warnings.append(f"implausible estimate (IPOPT: {s.status}): "
                               + "; ".join(pl.problems))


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
        physics=physics_record(result),
        time_line=time_line_record(result),
        plausibility=None if result.plausibility is None else {
            k: (_finite(v) if isinstance(v, float) else v)
            for k, v in result.plausibility.to_dict().items()},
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
