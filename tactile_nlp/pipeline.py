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

from tactile_nlp.contact_log import ContactLog, load_csv
from tactile_nlp.continuation import (
    CoarseStage,
    interpolate_poses,
    plan_coarse_stage,
    transfer_shape,
)
from tactile_nlp.exploration import Noise, SimulationInfo, add_observation_noise, contour_following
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
from tactile_nlp.radius_search import golden_section
from tactile_nlp.solver import SolveOutput, SolverOptions, solve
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
    n = sim.noise
    log = add_observation_noise(
        true_log, Noise(n.contact_mm, n.normal_deg, n.motion_pct, n.probe_mm), rng
    )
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
    log = load_csv(path)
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
    stages: list[dict[str, Any]] = field(default_factory=list)
    probe_radius: float | None = None  # radius the contacts were re-derived with (None: logged)

    @property
    def total_build_s(self) -> float:
        """Symbolic construction + nlpsol of every stage."""
        return self.build_s + self.solve.solver_build_s + sum(s["build_s"] for s in self.stages)

    @property
    def total_solve_s(self) -> float:
        """IPOPT wall time of every stage."""
        return self.solve.solve_s + sum(s["solve_s"] for s in self.stages)

    @property
    def total_iterations(self) -> int:
        """IPOPT iterations of every stage."""
        return self.solve.iterations + sum(s["iterations"] for s in self.stages)

    def stage_record(self, label: str) -> dict[str, Any]:
        """This solve as one entry of a later stage's ``stages``."""
        return {
            "stage": label,
            "n_knots": int(len(self.knots)),
            "n_control_points": int(len(self.shape)),
            "limit_surface": self.nlp.structure.limit_surface,
            "robust": self.nlp.structure.robust,
            "status": self.solve.status,
            "success": self.solve.success,
            "iterations": self.solve.iterations,
            "build_s": self.build_s + self.solve.solver_build_s,
            "solve_s": self.solve.solve_s,
            "cost": self.solve.f,
            "G_mm": self.metrics.get("G_mm"),
        }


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


def solver_options(problem: Problem) -> SolverOptions:
    """IPOPT settings of ``estimation.solver`` (extra IPOPT options passed through)."""
    s = problem.estimation.solver
    opts = SolverOptions(s.max_iter, s.tol, s.linear_solver, s.print_level)
    opts.ipopt.update(dict(s.ipopt))
    return opts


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
    solver_factory: Callable[[TactileNLP, SolverOptions], Any] | None = None,
    warm: Estimate | None = None,
) -> Estimate:
    """Build, guess and solve; evaluate against the truth when there is one.

    ``solver_factory(nlp, options)`` may supply a prebuilt solver Function (e.g. one loaded
    from a compiled library) for the solves of the requested problem's size: the last stage,
    and every solve of a radius search; coarse, plain-before-robust and shape-c stages get a
    fresh IPOPT nlpsol. ``warm``: start from that estimate's shape and poses instead of the
    initial guess (resampled to this problem's control points, interpolated to its knots);
    a warm start skips the robust, radius-search and coarse stages (it is a start already),
    but not ``staged``, whose first stage ignores it.

    Some settings run more than one solve, each warm-started from the one before (the
    earlier ones are listed in ``Estimate.stages``):

    - ``estimation.limit_surface: staged``: c from the shape first, then c free (a free c
      from the paper guess runs to its bound);
    - ``estimation.robust`` other than ``none``: the plain least-squares solve first, then
      the robust one (from the circle guess a robust loss discounts the very data that
      would pull the shape out of it, see tests/test_imperfect.py);
    - ``estimation.probe_radius_search``: a solve at the believed radius, then a
      golden-section search of the radius by the final cost, each solve warm-started from
      the best so far (see :mod:`tactile_nlp.radius_search`);
    - ``estimation.continuation`` (mode PS, paper guess): a problem with more than
      ``max_knots`` knots or ``max_points`` control points is preceded by one with at most
      that many, capped at ``max_iter`` iterations (see :mod:`tactile_nlp.continuation`).
    """
    est = problem.estimation
    if est.limit_surface == "staged":
        first = estimate(_with(problem, limit_surface="shape"), log, truth)
        later = _carry_radius(_with(problem, limit_surface="free"), first)
        second = estimate(later, log, truth, solver_factory, first)
        return _chain(first, second, "c from the shape")
    if warm is None and est.robust != "none":
        first = estimate(_with(problem, robust="none"), log, truth)
        second = estimate(_carry_radius(problem, first), log, truth, solver_factory, warm=first)
        return _chain(first, second, "without the robust loss")
    if warm is None and est.probe_radius_search.enabled:
        return _search_probe_radius(problem, log, truth, solver_factory)
    coarse = None if warm is not None else coarse_stage_of(problem, len(log))
    if coarse is not None:
        cont = replace(est.continuation, enabled=False)
        cap = min(est.solver.max_iter, est.continuation.max_iter)
        small = _with(
            problem, subsample=coarse.subsample, control_points=coarse.n_points,
            continuation=cont, solver=replace(est.solver, max_iter=cap),
        )
        first = estimate(small, log, truth)
        if first.solve.status == "Maximum_Iterations_Exceeded":  # expected: only a start
            first.warnings = [w for w in first.warnings if "did not converge" not in w]
        second = estimate(problem, log, truth, solver_factory, warm=first)
        label = f"coarse: {len(first.knots)} knots, {coarse.n_points} control points"
        return _chain(first, second, label)
    return _solve_once(problem, log, truth, solver_factory, warm)


def _carry_radius(problem: Problem, first: Estimate) -> Problem:
    """A later stage keeps the radius an earlier stage's search settled on."""
    if not problem.estimation.probe_radius_search.enabled:
        return problem
    off = replace(problem.estimation.probe_radius_search, enabled=False)
    return _with(problem, probe_radius=first.probe_radius, probe_radius_search=off)


def _search_probe_radius(
    problem: Problem,
    log: ContactLog,
    truth: Truth | None,
    solver_factory: Callable[[TactileNLP, SolverOptions], Any] | None,
) -> Estimate:
    """The lowest-cost solve over believed probe radii (golden section), the others recorded
    as stages. All solves have the same size, so a solver factory serves each of them."""
    spec = problem.estimation.probe_radius_search
    r0 = problem.estimator_probe_radius()
    off = replace(spec, enabled=False)

    def at(r: float) -> Problem:
        return _with(problem, probe_radius=r, probe_radius_search=off)

    runs = [(r0, estimate(at(r0), log, truth, solver_factory))]
    best = runs[0][1]

    def cost(r: float) -> float:
        nonlocal best
        e = estimate(at(r), log, truth, solver_factory, warm=best)
        runs.append((r, e))
        if e.solve.f < best.solve.f:
            best = e
        return e.solve.f

    lo = max(r0 - spec.half_width_mm, 1e-3)
    golden_section(cost, lo, max(r0 + spec.half_width_mm, lo + 2 * spec.tol_mm), spec.tol_mm)
    stages: list[dict[str, Any]] = []
    for r, e in runs:
        if e is not best:
            stages += e.stages + [e.stage_record(f"radius {r:.3f} mm")]
    best.stages = stages + best.stages
    first = runs[0][1]
    best.guess, best.metrics_initial = first.guess, first.metrics_initial
    best.guess_s = sum(e.guess_s for _, e in runs)
    return best  # (warnings of the solves at other radii are theirs, not this result's)


def coarse_stage_of(problem: Problem, n_rows: int) -> CoarseStage | None:
    """The coarse stage ``estimation.continuation`` asks for on a log of ``n_rows``, if any."""
    est = problem.estimation
    c = est.continuation
    if not c.enabled or est.mode != "PS" or est.initial_guess.kind != "paper":
        return None
    return plan_coarse_stage(n_rows, est.subsample, est.control_points, c.max_knots, c.max_points)


def _chain(first: Estimate, second: Estimate, label: str) -> Estimate:
    """``second`` with ``first`` recorded as its earlier stage (guess and warnings carried)."""
    second.stages = first.stages + [first.stage_record(label)]
    second.guess, second.metrics_initial = first.guess, first.metrics_initial
    second.guess_s += first.guess_s
    second.warnings = [f"stage '{label}': {w}" for w in first.warnings] + second.warnings
    return second


def _solve_once(
    problem: Problem,
    log: ContactLog,
    truth: Truth | None,
    solver_factory: Callable[[TactileNLP, SolverOptions], Any] | None,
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
    guess = make_guess(problem, data, n_points, truth)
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
    options = solver_options(problem)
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


def _with(problem: Problem, **estimation: Any) -> Problem:
    """The problem with some ``estimation`` settings replaced (one stage of a staged solve)."""
    return replace(problem, estimation=replace(problem.estimation, **estimation))


def summary(problem: Problem, result: Estimate, total_s: float) -> dict[str, Any]:
    """The result.json content."""
    s = result.solve
    m = result.metrics
    return {
        "problem": problem.name,
        "source": problem.source,
        "mode": problem.estimation.mode,
        "motion": result.nlp.structure.motion,
        "motion_requested": problem.estimation.motion,
        "prediction": problem.estimation.prediction,
        "hessian": problem.estimation.hessian,
        "success": s.success,
        "status": s.status,
        "iterations": result.total_iterations,  # all stages
        "iterations_last_stage": s.iterations,
        "G_mm": m.get("G_mm"),
        "G_initial_mm": result.metrics_initial.get("G_mm"),
        "metrics": m,
        "cost": s.f,
        "constraint_violation": s.constraint_violation,
        "n_timesteps": int(len(result.knots)),
        "n_control_points": int(len(result.shape)),
        "c_mm": result.c,
        "probe_radius_mm": result.probe_radius,  # contacts re-derived with it (None: logged)
        "guess": {
            "method": result.guess.method,
            "n_corners": result.guess.n_corners,
            "period_knots": result.guess.period,
            "dtheta_per_rev_rad": result.guess.dtheta_per_rev,
        },
        "time": {  # build_s and solve_s: all stages; symbolic_s, nlpsol_s: the last one
            "build_s": result.total_build_s,
            "symbolic_s": result.build_s,
            "nlpsol_s": s.solver_build_s,
            "guess_s": result.guess_s,
            "solve_s": result.total_solve_s,
            "total_s": total_s,
        },
        "stages": result.stages,
        "shape": result.shape.tolist(),
        "poses": result.poses.tolist(),
        "knots": result.knots.tolist(),
        "warnings": result.warnings,
        "settings": problem.to_dict(),
    }
