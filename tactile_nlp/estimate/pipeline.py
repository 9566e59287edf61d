"""The whole job for one problem: data (simulated or loaded), guess, NLP, IPOPT, metrics.

Used alike by ``tactile-nlp solve``, the sweep runner and the benchmarks, so that every
number comes from the same code path.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from contextvars import ContextVar
from dataclasses import dataclass, replace
from functools import partial
from typing import Any

import numpy as np

from tactile_nlp.base import clock, record
from tactile_nlp.config.estimation_settings import SolverSpec, physics_modes
from tactile_nlp.config.problem import Problem
from tactile_nlp.data.contact_log import ContactLog, load_csv
from tactile_nlp.data.force_contacts import (
    ForceContactSettings,
    cone_outline_normals,
    rows_poses,
)
from tactile_nlp.data.simulator import SimulationInfo, add_observation_noise, contour_following
from tactile_nlp.data.timeline import (
    Timeline,
    classify,
    glitch_rows_text,
    normal_glitches,
    pushed_losses,
    without_glitches,
)
from tactile_nlp.estimate import data_checks, plausibility, solve_progress, stages
from tactile_nlp.estimate.continuation import interpolate_poses, transfer_shape
from tactile_nlp.estimate.diagnostics import (  # noqa: F401 (public here: the pipeline's findings)
    physics_record,
    physics_warnings,
    time_line_record,
    time_line_text,
    unpinned_knots,
    unpinned_warning,
)
from tactile_nlp.estimate.initial_guess import (
    GuessResult,
    boundary_radius,
    circle_shape,
    noisy_truth_guess,
    paper_guess,
    resample_polygon,
    truth_guess,
)
from tactile_nlp.estimate.metrics import (
    G_metric,
    evaluate,
    guess_closer_note,
    pose_errors,
    truth_in_degrees_warning,
)
from tactile_nlp.estimate.outcome import Estimate, PipelineError, Truth, _finite
from tactile_nlp.estimate.partial_logs import is_partial, known_shape_guess, partial_guess
from tactile_nlp.estimate.solver import SolveOutput, make_solver, solve
from tactile_nlp.estimate.stages import (  # noqa: F401 (public here: peers, benchmarks)
    blown_up,
    with_estimation,
)
from tactile_nlp.estimate.structured_solver import structured_solve
from tactile_nlp.model.geometry import rotate, softmin_probe_contact, to_object_xy, to_world_xy
from tactile_nlp.model.mechanics import limit_surface_c
from tactile_nlp.nlp.formulation import (
    GlobalBounds,
    LazyNLP,
    TactileData,
    TactileNLP,
    build,
    merge_substeps,
    pack_parameters,
    prepare_data,
    probe_data,
    start_point,
)
from tactile_nlp.nlp.free_space import probe_samples
from tactile_nlp.nlp.layout import Structure
from tactile_nlp.nlp.terms import hard_constraint_flags, optional_terms, weights_of

COVERAGE_WARNING = 0.9  # mode PS: warn when the contacts covered less of the outline
PARTIAL_RADIUS_MM = 30.0  # a partial log's circle guess (mode PS, radius auto): the paper's

# called with (the NLP, an iterate x, the solver's seconds so far) after every iterate
IterateHook = Callable[[Any, np.ndarray, float], None]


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
    if problem.data.logs is not None:
        raise PipelineError(f"{problem.source}: data.logs: several logs make one joint NLP "
                            "(tactile-nlp solve); this reads one log (data.log)")
    if problem.data.simulate is not None:
        log, info = simulate_problem(problem)
        return log, Truth(problem.object.vertices(), log.true_pose), info
    path = problem.checked_log_path()
    log = load_csv(path)  # all rows: the time line reads the rows without contact too
    return log, truth_of_log(problem, log.true_pose), None


def truth_of_log(problem: Problem, true_pose: np.ndarray | None) -> Truth | None:
    """The ground truth of a read log: its true poses with the outline the problem gives.
    None without true poses, and None when the problem gives no ``object`` (the default
    square is not the logged object's outline: an evaluation against it would be wrong;
    :func:`no_truth_note` says so)."""
    if true_pose is None or not problem.object_given:
        return None
    return Truth(problem.object.vertices(), true_pose)


def no_truth_note(problem: Problem, log: ContactLog, poses_evaluated: bool = False
                  ) -> str | None:
    """A note when the log has true poses but the problem gives no outline to evaluate the
    estimate against (no G; ``poses_evaluated``: the pose errors are, as solve's are);
    None otherwise."""
    if log.true_pose is None or problem.object_given or problem.data.simulate is not None:
        return None
    what = ("only its poses are evaluated (result.json metrics, poses.png), not its shape "
            "(no G)" if poses_evaluated else "the estimate is not evaluated (no G)")
    return ("note: the log has true poses (true_x, true_y, true_theta) but the problem file "
            f"gives no object outline, so {what}: give the true outline as object.polygon "
            "(or object.ellipse) to evaluate it")


def structure_for(problem: Problem, n_points: int, data: TactileData,
                  weights: dict[str, float] | None = None) -> Structure:
    """The NLP structure a problem asks for.

    In mode S the poses are fixed, so hard motion constraints would over-determine the
    problem (the true poses satisfy the discretised model only approximately): there the
    motion model is always a soft penalty, which informs the shape through c.
    """
    est = problem.estimation
    weights = weights_of(est.weights) if weights is None else weights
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
        **hard_constraint_flags(weights),  # a zero weight: no constraint
        motion_intervals=data.motion_intervals,
        cut_intervals=data.cut_intervals,
        threads=est.solver.threads,
        # a zero weight: not built; the size prior only where it has a size (partial logs)
        optional_terms=tuple(t for t in optional_terms(weights)
                             if t != "R" or data.size_prior_mm),
        frame_fixed=holds_first_pose(problem),  # the centroid gauge is then redundant
        probe_contacts=est.contacts == "probe",
        cone_robust=est.cone_robust if est.contacts == "probe" else "none",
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


def with_free_space(problem: Problem, log: ContactLog, data: TactileData,
                    weights: dict[str, float] | None = None) -> TactileData:
    """The data with the free-space term's probe samples (:mod:`tactile_nlp.nlp.free_space`)
    when its weight is positive: clearance = the believed radius minus the margin."""
    weights = weights_of(problem.estimation.weights) if weights is None else weights
    if "F" not in optional_terms(weights):
        return data
    clearance = problem.estimator_probe_radius() - problem.estimation.free_space_margin_mm
    samples = probe_samples(log.probe, log.normal, data.knots, data.steps.shape[1],
                            data.motion_intervals, clearance)
    return replace(data, free_space=samples)


def nlp_data(problem: Problem, log: ContactLog, data: TactileData,
             timeline: Timeline | None) -> TactileData:
    """The data the NLP's parameters are packed from: ``data`` itself, or with
    ``estimation.contacts: probe`` the probe centres and force directions on the same knots
    (:func:`tactile_nlp.nlp.formulation.probe_data`; the free-space samples and the size
    prior of ``data`` kept)."""
    est = problem.estimation
    if est.contacts != "probe":
        return data
    pd = merge_substeps(probe_data(log, est.subsample, est.prediction, timeline,
                                   direction=est.cone_direction), est.max_substeps)
    return replace(pd, free_space=data.free_space, size_prior_mm=data.size_prior_mm,
                   motion_accel_scale=est.motion_accel_scale,
                   motion_still_scale=est.motion_still_scale)


def probe_contact_rows(shape: np.ndarray, poses: np.ndarray, probe: np.ndarray,
                       temperature: float) -> tuple[np.ndarray, np.ndarray]:
    """The contact points and normals (world, (m, 2) each) that contacts from the probe
    imply at poses (m, 3): the outline point closest to each probe centre (the NLP's softmin
    association) and the outline's normal there."""
    ox, oy = to_object_xy(probe[:, 0], probe[:, 1], (poses[:, 0], poses[:, 1], poses[:, 2]))
    _, qx, qy, nx, ny = softmin_probe_contact(ox, oy, shape, temperature)
    cx, cy = to_world_xy(qx, qy, (poses[:, 0], poses[:, 1], poses[:, 2]))
    wx, wy = rotate(nx, ny, poses[:, 2])
    return np.column_stack([cx, cy]), np.column_stack([wx, wy])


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
            "truth: the log's true_x, true_y, true_theta and the object's outline "
            "(object.polygon or object.ellipse)"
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
    if est.mode == "P" and (pose is not None or partial):
        v = known_shape(problem, truth)
        assert v is not None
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


def known_shape(problem: Problem, truth: Truth | None) -> np.ndarray | None:
    """The outline mode P holds fixed: ``object.polygon`` (or ``object.ellipse``), the
    object's shape as the user knows it, also on a log without ground truth (a real
    recording: the truth columns are for evaluation only). None in modes PS and S; mode S
    (the poses fixed) needs the log's true poses."""
    est = problem.estimation
    if est.mode == "S" and truth is None:
        raise PipelineError(f"{problem.source}: estimation.mode: S fixes the true poses and "
                            "evaluates the outline against the true one: it needs the log's "
                            "true_x, true_y, true_theta and the object's outline "
                            "(object.polygon or object.ellipse)")
    if est.mode != "P":
        return None
    if truth is None and not problem.object_given:
        raise PipelineError(f"{problem.source}: {data_checks.MODE_P_NEEDS_OUTLINE}")
    return problem.object.vertices() if truth is None else truth.vertices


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


_progress = logging.getLogger("tactile_nlp.estimate.pipeline")  # the time line before the solve


def estimate(
    problem: Problem,
    log: ContactLog,
    truth: Truth | None = None,
    solver_factory: Callable[[TactileNLP, SolverSpec], Any] | None = None,
    warm: Estimate | None = None,
    on_iterate: IterateHook | None = None,
) -> Estimate:
    """Build, guess and solve, in the stages the settings ask for
    (:mod:`tactile_nlp.estimate.stages`:
    coarse, main, radius search, robust, free c); evaluate against the truth when known.

    ``solver_factory(nlp, options)`` may supply a prebuilt solver Function (e.g. one loaded
    from a compiled library) for the solves with the requested problem's NLP structure (the
    last stage, and a radius search that is last but for nothing else); earlier stages get a
    fresh IPOPT nlpsol. The log is first checked against the model
    (:mod:`tactile_nlp.estimate.data_checks`): a contradiction raises ``DataError``, doubts become
    warnings of the result. ``warm``: start from that estimate's shape and poses instead of the
    initial guess (resampled to this problem's control points, interpolated to its knots);
    a warm start replaces the coarse, radius-search and robust stages, not ``staged`` c.
    ``on_iterate(nlp, x, seconds)``: called after every iterate of the last stage's
    structured solve (``estimation.solver.method: structured``; the bench's G trace), with
    the solver's time so far; IPOPT's iterates reach a ``solver_factory``'s callback instead.

    Within one call, solves of one NLP structure share its NLP (built once: the spacing
    check's re-solve, a second start, the free-c stage from the same knots).
    """
    token = _NLP_CACHE.set({})
    try:
        return _estimate(problem, log, truth, solver_factory, warm, on_iterate)
    finally:
        _NLP_CACHE.reset(token)


# the estimate() call in progress (its context: a nested call or another thread has its
# own): the NLPs built in it, by structure (weights and data are parameters: the graph of
# one structure serves every solve of it). At T = 10,000 the IPOPT path's spacing check
# rebuilt the fine stage's NLP: 0.35 s of graph, the same.
_NLP_CACHE: ContextVar[dict[tuple[str, bool], Any] | None] = ContextVar("nlps", default=None)


def _nlp_for(structure: Structure, lazy: bool) -> TactileNLP:
    """The NLP of ``structure`` (lazy: a :class:`LazyNLP`), from this estimate's cache."""
    key = (repr(structure), lazy)
    cache = _NLP_CACHE.get()
    if cache is None:  # outside estimate(): nothing shared
        cache = {}
    if key not in cache:
        cache.clear()  # only the last structure kept: the coarse stage's graph goes
        cache[key] = LazyNLP(structure) if lazy else build(structure)
    return cache[key]


def _estimate(problem: Problem, log: ContactLog, truth: Truth | None,
              solver_factory: Callable[[TactileNLP, SolverSpec], Any] | None,
              warm: Estimate | None, on_iterate: IterateHook | None = None) -> Estimate:
    check_data_weights(problem)
    found = data_checks.check_problem_log(problem, log)
    log, glitches = estimator_rows(problem, log)
    timeline = time_line_of(problem, log)
    # DataError: nothing to solve
    data_warnings = data_checks.enforce(found, problem.source, problem.log_path())
    data_warnings += pushed_losses(log, timeline)
    setting_warnings = inert_setting_warnings(problem)
    glitched = f"; {glitch_rows_text(glitches)} read as without contact"
    _progress.info("%s: %s%s", problem.name, timeline.summary(), glitched if len(glitches) else "")

    def solve_stage(p: Problem, start: Estimate | None, final: bool) -> Estimate:
        solve_progress.solve_begins(start is not None)  # a stage's further solve is said
        return _solve_once(p, log, truth, solver_factory if final else None, start, timeline,
                           on_iterate if final else None)

    n_rows = int(np.sum(log.in_contact))  # knots are rows in contact
    first = None
    if problem.estimation.contacts == "probe" and warm is None:
        first = _fixed_contacts_start(problem, log, truth, timeline, n_rows)
        warm = first
    plan = stages.plan(problem, n_rows, warm=warm is not None)
    prefix = "contacts from the probe: " if first is not None else ""
    result = stages.run(plan, stages.StageContext(log, truth, solve_stage, label_prefix=prefix),
                        problem, warm)
    if first is not None:
        result.stages = first.stages + [first.stage_record(
            "contacts fixed (the log's); next: contacts from the probe, from this estimate")
            ] + result.stages
    result = _outline_normal_passes(problem, log, truth, result, n_rows)
    result.warnings = ([f"data: {w}" for w in data_warnings] + setting_warnings
                       + list(problem.profile_warnings) + result.warnings)
    result.notes = list(problem.profile_notes) + result.notes
    result.glitch_rows = [int(i) for i in glitches]
    result.warnings += physics_warnings(problem, result)
    result.unpinned = unpinned_knots(result.data, result.poses)
    if holds_first_pose(problem):  # the held (measured) first pose pins its run
        result.unpinned = [r for r in result.unpinned if r[0] != 0]
    result.warnings += [unpinned_warning(result, a, b, u) for a, b, u in result.unpinned]
    if problem.estimation.uncertainty.enabled:
        attach_uncertainty(result, problem)
    if sum(b - a + 1 for a, b, _ in result.unpinned) >= len(result.knots):
        result.fail("no pose is pinned down by the data: the result is not an estimate of "
                    "the trajectory (give the first pose, estimation.initial_guess.pose with "
                    "hold_pose, or push more than one face)", first=True)  # exit 3: the
        # reason and what to do lead the failure (IPOPT's status, if any, is its symptom)
    closer = guess_closer_note(result.metrics.get("G_mm"), result.metrics_initial.get("G_mm"))
    if closer:
        result.notes.append(closer)
    return result


def _fixed_contacts_start(problem: Problem, log: ContactLog, truth: Truth | None,
                          timeline: Timeline, n_rows: int) -> Estimate | None:
    """``estimation.contacts: probe``: the start is the estimate with the log's own (fixed)
    contacts, solved as configured otherwise; None where that is implausible (the probe
    NLP then starts from its initial guess). From the guess alone the probe NLP can land in
    another minimum (the simulated square with its force turned by 6 deg: 13.6 mm from the
    guess, 0.2 mm from the fixed-contact estimate)."""
    fixed = with_estimation(problem, contacts="fixed")

    def solve_stage(p: Problem, start: Estimate | None, final: bool) -> Estimate:
        solve_progress.solve_begins(start is not None)  # a stage's further solve is said
        return _solve_once(p, log, truth, None, start, timeline)

    first = stages.run(stages.plan(fixed, n_rows),
                       stages.StageContext(log, truth, solve_stage,
                                           label_prefix="the start, contacts fixed: "),
                       fixed, None)
    return None if blown_up(first) else first


def outline_normal_log(problem: Problem, log: ContactLog, result: Estimate) -> ContactLog:
    """The log with each contact's normal from the estimate's outline at its pose
    (interpolated between knots), measured by the log's force through the friction cone
    where it has one (:func:`tactile_nlp.data.force_contacts.cone_outline_normals`), and
    contact = probe - radius * normal."""
    rows = np.arange(len(log), dtype=float)
    poses = rows_poses(rows, result.knots.astype(float), result.poses)
    # the cone's mu_c is the nominal, as the importer's, not the motion model's (a profile's
    # 0.45 turns the sliding normals 10 deg more than the forces on the MIT pushes show)
    spec = problem.estimation.outline_normals
    s = ForceContactSettings(slide_mm=math.inf if spec.slide_mm is None else spec.slide_mm)
    normal, _ = cone_outline_normals(log.probe, log.force, result.shape, poses, s.mu_c, s,
                                     logged=log.normal if spec.agree else None)
    on = log.in_contact
    r = problem.estimator_probe_radius()
    contact, new = log.contact.copy(), log.normal.copy()
    new[on] = normal[on]
    contact[on] = log.probe[on] - r * normal[on]
    return replace(log, contact=contact, normal=new)


def _outline_normal_passes(problem: Problem, log: ContactLog, truth: Truth | None,
                           result: Estimate, n_rows: int) -> Estimate:
    """``estimation.outline_normals`` passes (mode P): normals from the outline at the
    estimated poses, then a warm-started solve with G at ``outline_normals_G``."""
    est = problem.estimation
    spec = est.outline_normals
    if spec.passes == 0 or est.mode != "P" or blown_up(result):
        return result
    refined = with_estimation(problem, outline_normals=replace(spec, passes=0),
                              weights=replace(est.weights, G=spec.G))
    first = log  # each pass re-derives the log's own (force) normals
    for k in range(spec.passes):
        log = outline_normal_log(problem, first, result)
        timeline = time_line_of(problem, log)

        def solve_stage(p: Problem, start: Estimate | None, final: bool,
                        log: ContactLog = log, timeline: Timeline = timeline) -> Estimate:
            return _solve_once(p, log, truth, None, start, timeline)

        plan = stages.plan(refined, n_rows, warm=True)
        prev = result
        result = stages.run(plan, stages.StageContext(log, truth, solve_stage), refined, prev)
        if blown_up(result):
            prev.warnings.append(f"outline normals, pass {k + 1}: implausible estimate; "
                                 "the estimate before it is the result")
            return prev
        result.stages = prev.stages + [prev.stage_record(
            f"normals from the log ({'force' if k == 0 else 'outline'}); next: outline "
            "normals at this estimate")] + result.stages
    return result


def inert_setting_warnings(problem: Problem) -> list[str]:
    """Warnings for settings that are set but change nothing in this problem, so a user
    does not read a run as having used them: the motion term's interval factors
    (``estimation.motion_accel_scale``, ``motion_still_scale``) weight soft motion rows of
    contacts from the probe only (hard rows are constraints, which a factor does not
    change; fixed contacts have no probe track to classify the intervals by)."""
    est = problem.estimation
    why = ("the contacts are the log's (estimation.contacts: fixed), not from the probe"
           if est.contacts != "probe" else
           "the motion model is hard constraints (estimation.motion: hard), which a factor "
           "does not change" if est.motion == "hard" and est.mode != "S" else None)
    if why is None:
        return []
    return [f"estimation.{key} = {getattr(est, key):g} is ignored: {why}; it weights the "
            f"soft motion rows of contacts from the probe only"
            for key in ("motion_accel_scale", "motion_still_scale")
            if getattr(est, key) is not None]


def check_data_weights(problem: Problem) -> None:
    """Raise PipelineError where no contact enters the cost (weights D = G = 0) but the
    shape is estimated (modes PS, S): the estimate would follow the regularisation alone
    (G 10.6 mm, exit 0, on the square). Mode P may dead-reckon the poses from the motion
    model alone."""
    w = problem.estimation.weights
    if problem.estimation.mode != "P" and w.D == 0 and w.G == 0:
        raise PipelineError(
            f"{problem.source}: estimation.weights.D and estimation.weights.G are both 0: no "
            f"contact enters the cost, so nothing the data say estimates the shape (mode "
            f"{problem.estimation.mode}); give D or G a positive weight")


def rig_model_error(problem: Problem) -> tuple[Any, str]:
    """The model-error level ``estimation.uncertainty.model_error`` names (the physics
    profile's, or another profile's) and that profile's path, where it holds one; else
    (None, ""). A level calibrated on other logs of the rig: it reads nothing of this log."""
    from tactile_nlp.config.physics_profile import level_path, load_profile

    path = level_path(problem)
    if path is None:
        return None, ""
    level = load_profile(path).model_error
    return (level, str(path)) if level is not None else (None, "")


def attach_uncertainty(result: Estimate, problem: Problem) -> None:
    """The posterior covariance at the last stage's solution (``estimation.uncertainty``),
    into ``result.posterior`` and ``result.uncertainty``; where it cannot be computed (the
    data leave the estimate unidentified) a warning says why."""
    from tactile_nlp.posterior import uncertainty

    level, source = rig_model_error(problem)
    try:
        result.posterior, result.uncertainty = uncertainty.of_estimate(
            result, problem.estimation.uncertainty, model_error=level,
            model_error_source=source)
    except ValueError as e:
        result.warnings.append(f"uncertainty not computed: {e}")
        return
    result.warnings += [f"uncertainty: {w}" for w in result.posterior.warnings]
    differ = [] if level is None else level.sized_with.differences(problem)
    if differ:
        result.uncertainty.model_error["configuration_differs"] = differ
        result.warnings.append(
            f"uncertainty: the model-error level of {source} was sized on solves made "
            f"otherwise ({'; '.join(differ)}): a level holds only for solves made as its "
            "calibration's were, and its bands need not hold here (size one on logs solved "
            "as this one: docs/uncertainty.md, *A level for solves with a physics profile*)")
    note = narrow_bands_note(problem, level)
    if note:
        result.notes.append(note)


def narrow_bands_note(problem: Problem, level: Any) -> str | None:
    """What the pose bands of a recorded log leave out where no model-error level widens
    them (None: a simulated log, where the model is the simulator's, or a level in use, or
    one switched off on purpose with ``model_error: none``). The robust bands count the
    data's noise; on recorded logs the model is wrong too (2-sigma coverage 77-81 % on 57
    real pushes, results/uncertainty_calibrated.md; 67-87 % pooled over 14 physics-engine
    logs, and on one exit-0 log 4 % of its knots in theta, results/uncertainty_calibrated_
    engine.md, whose rerun replaces that file's engine rows; target 80-98 %; one real push's
    error stayed outside its band for half the push, exit 0). The pooled figures are what
    many logs give: one log's may be far lower, which the note says too."""
    if level is not None or problem.data.simulate is not None \
            or problem.estimation.uncertainty.model_error == "none":
        return None
    return ("the pose bands count the data's noise, not the model's error: on recorded logs "
            "they are too narrow (77-81 % of knots within 2 sd of the reference over 57 real "
            "pushes, 67-87 % over 14 physics-engine logs, against 95 %; on one log, far "
            "fewer: 4 % in theta on an engine log that exits 0); a rig's model-error "
            "level sized once on logs with reference poses widens them (tactile-nlp "
            "calibrate ... --model-error, then estimation.physics.profile; "
            "docs/uncertainty.md)")



@dataclass
class _Prepared:
    """What one solve is built from: the estimator's log and data, the known outline (mode
    P), the NLP and the initial guess, with their build times."""

    log: ContactLog
    data: TactileData
    known: np.ndarray | None
    nlp: TactileNLP
    guess: GuessResult
    build_s: float
    guess_s: float
    packed: TactileData | None = None  # the data p is packed from (None: ``data``)


def _prepare(problem: Problem, log: ContactLog, truth: Truth | None,
             timeline: Timeline | None) -> _Prepared:
    """The data on the time line, the NLP (built symbolically) and the initial guess."""
    est = problem.estimation
    weights = weights_of(est.weights)
    timeline = time_line_of(problem, log) if timeline is None else timeline
    log = estimator_log(problem, log)
    data = merge_substeps(prepare_data(log, est.subsample, est.prediction, timeline),
                          est.max_substeps)
    data = with_size_prior(problem, with_free_space(problem, log, data, weights))
    known = known_shape(problem, truth)
    n_points = len(known) if known is not None else est.control_points
    t0 = clock.now()
    structure = structure_for(problem, n_points, data, weights)
    # the structured solver needs no symbolic graph: built only if IPOPT (the fallback) or a
    # later step asks for it
    nlp = _nlp_for(structure, est.solver.method == "structured")
    t1 = clock.now()
    guess = replace(make_guess(problem, data, n_points, truth), knots=data.knots)
    packed = nlp_data(problem, log, data, timeline)
    return _Prepared(log, data, known, nlp, guess, t1 - t0, clock.now() - t1, packed)


def _start(problem: Problem, prep: _Prepared, truth: Truth | None,
           warm: Estimate | None) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """x0 (from the guess, or a warm start mapped onto these knots and points), its bounds
    and the parameters p."""
    est, data, lay = problem.estimation, prep.data, prep.nlp.layout
    shape0, poses0 = prep.guess.shape.copy(), prep.guess.poses.copy()
    if warm is not None:
        shape0 = transfer_shape(warm.shape, len(prep.guess.shape))
        same_knots = np.array_equal(warm.knots, data.knots)
        poses0 = (warm.poses.copy() if same_knots
                  else interpolate_poses(warm.knots, warm.poses, data.knots))
    mu_c = problem.estimator_mu_c()
    ph = est.physics
    bounds = GlobalBounds(est.c_bounds_scale, mu_c, ph.mu_c_bounds, ph.probe_offset_bounds_mm)
    x0, lbx, ubx = start_point(
        prep.nlp, est.mode, shape0, poses0,
        true_shape=prep.known,
        true_poses=None if truth is None else truth.poses[data.knots],
        c_start=None if warm is None else warm.c, bounds=bounds,
        starts=None if warm is None else {k: v for k, v in warm.physics.items() if k != "c"},
    )
    hold_first_pose(problem, lay, x0, lbx, ubx)
    packed = data if prep.packed is None else prep.packed
    return x0, lbx, ubx, pack_parameters(lay, packed, est, mu_c,
                                         problem.estimator_probe_radius())


def _run_solver(problem: Problem, prep: _Prepared, truth: Truth | None,
                solver_factory: Callable[[TactileNLP, SolverSpec], Any] | None,
                x0: np.ndarray, p: np.ndarray, lbx: np.ndarray, ubx: np.ndarray,
                on_iterate: IterateHook | None = None) -> SolveOutput:
    """IPOPT from x0 (a supplied solver, else one built here, with a progress line every
    second or two when the command line shows progress)."""
    options = problem.estimation.solver
    if options.method == "structured" and solver_factory is None:
        hook = None if on_iterate is None else partial(on_iterate, prep.nlp)
        out = structured_solve(prep.nlp, x0, p, lbx, ubx, options, on_iterate=hook)
        if out.success:
            return out
        fallback = solve(prep.nlp, x0, p, lbx, ubx, options)
        fallback.stats["structured_status"] = out.status
        fallback.solve_s += out.solve_s  # the failed attempt's time counts
        return fallback
    solver = None if solver_factory is None else solver_factory(prep.nlp, options)
    if solver is None and solve_progress.wanted():
        solver = make_solver(prep.nlp, options,
                             iteration_callback=solve_progress.progress_callback(
                                 prep.nlp, truth, prep.data.knots))
    return solve(prep.nlp, x0, p, lbx, ubx, options, solver=solver)


def _assess(problem: Problem, prep: _Prepared, truth: Truth | None, out: SolveOutput,
            x0: np.ndarray, p: np.ndarray, lbx: np.ndarray, ubx: np.ndarray) -> Estimate:
    """The estimate of a solve: unpacked, evaluated against the truth when known, and
    checked against the data."""
    est, lay, data = problem.estimation, prep.nlp.layout, prep.data
    shape, poses, c_x = lay.unpack_x(out.x)
    c = c_x if c_x is not None else est.physics.c_scale * float(limit_surface_c(shape))
    if est.contacts == "probe":  # the checks read the contacts the estimate implies
        contact, normal = probe_contact_rows(shape, poses, prep.log.probe[data.knots],
                                             est.softmin.temperature_mm)
        data = replace(data, contact=contact, normal=normal)
    result = Estimate(shape, poses, data.knots, c, prep.guess, out, prep.nlp, data, x0, p, lbx,
                      ubx, prep.build_s, prep.guess_s, probe_radius=est.probe_radius,
                      physics={"c": c, "mu": problem.estimator_mu_c(),
                               "probe_offset": est.physics.probe_offset_mm,
                               **lay.global_values(out.x)})
    if truth is not None:
        true_poses = truth.poses[data.knots]
        shape0, poses0, _ = lay.unpack_x(x0)
        result.metrics = evaluate(shape, poses, truth.vertices, true_poses)
        result.metrics["c_true_uniform_mm"] = float(limit_surface_c(truth.vertices))
        result.metrics_initial = {"G_mm": G_metric(shape0, poses0, truth.vertices, true_poses)}
        degrees = truth_in_degrees_warning(poses[:, 2], true_poses[:, 2])
        if degrees:
            result.warnings.append(degrees)
    elif prep.log.true_pose is not None:  # the log's true poses without an outline: no G,
        # but the pose errors need the poses only (evaluation, never an input)
        result.metrics = pose_errors(poses, np.asarray(prep.log.true_pose)[data.knots])
    if not out.success:
        result.fail(
            f"IPOPT did not converge: status {out.status} after {out.iterations} iterations; "
            "the result is its last iterate"
        )
    _check_plausibility(result, est.mode, prep.log, prep.guess.shape,
                        problem.estimator_probe_radius(), est.force_check_deg,
                        bool(problem.profile_warnings))
    return result


def _solve_once(
    problem: Problem,
    log: ContactLog,
    truth: Truth | None,
    solver_factory: Callable[[TactileNLP, SolverSpec], Any] | None,
    warm: Estimate | None,
    timeline: Timeline | None = None,
    on_iterate: IterateHook | None = None,
) -> Estimate:
    """One IPOPT solve of the problem as configured (no stages): prepare, start, solve,
    assess."""
    prep = _prepare(problem, log, truth, timeline)
    x0, lbx, ubx, p = _start(problem, prep, truth, warm)
    out = _run_solver(problem, prep, truth, solver_factory, x0, p, lbx, ubx, on_iterate)
    result = _assess(problem, prep, truth, out, x0, p, lbx, ubx)
    result.supplied_solver = solver_factory is not None
    return result


def _check_plausibility(result: Estimate, mode: str, log: ContactLog,
                        initial_shape: np.ndarray, probe_radius: float | None = None,
                        force_limit_deg: float | None = None,
                        profile_differs: bool = False) -> None:
    """Check the estimate against the data (:mod:`tactile_nlp.estimate.plausibility`); an
    implausible
    one is no success, whatever IPOPT's status, and its warning says what is wrong.
    ``profile_differs``: the problem sets estimation settings other than those its physics
    profile was calibrated with (said first: a real push solved so went 30 deg off, with them
    6.5 deg)."""
    if mode == "S":  # the poses are the truth's; the shape alone is checked by G and S
        return
    s = result.solve
    pl = plausibility.check(result.shape, result.poses, result.c, result.data, log.probe,
                            s.constraint_violation, initial_shape, shape_known=mode == "P",
                            constraints=plausibility.constraint_words(result.nlp),
                            log_rows=(log.probe, log.contact, log.normal, log.in_contact),
                            probe_offset_mm=float(result.physics.get("probe_offset") or 0.0),
                            motion_gap=plausibility.motion_gaps(result.nlp, s.x, result.p),
                            force=log.force, force_limit_deg=force_limit_deg,
                            motion_contacts=plausibility.motion_contacts(result.nlp))
    result.plausibility = pl
    if mode == "PS" and pl.coverage is not None and pl.coverage < COVERAGE_WARNING:
        result.warnings.append(
            f"the contacts covered {100 * pl.coverage:.0f} % of the estimated outline; the rest "
            "is unobserved: its shape there comes from the priors (even spacing S, the size "
            "prior R, the probe's free space F), not from contacts")
    if not pl.ok:
        hint = implausible_hint(log, probe_radius,
                                float(result.physics.get("probe_offset") or 0.0),
                                profile_differs)
        result.fail(f"implausible estimate (IPOPT: {s.status}): " + "; ".join(pl.problems)
                    + hint)


def implausible_hint(log: ContactLog, probe_radius: float | None, offset_mm: float,
                     profile_differs: bool = False) -> str:
    """What to look at first when an estimate is implausible (" (...)", or ""): estimation
    settings other than its physics profile's; contacts off the model's radius (probe.radius
    plus the probe offset ``offset_mm``), where it is the offset, not probe.radius, that moves
    the model off contacts that fit probe.radius (the message blamed probe.radius there,
    though the same contacts solved to 1.5 mm with the profile's settings)."""
    hint = ""
    r = None if probe_radius is None else probe_radius + offset_mm
    off = None if r is None else data_checks.radius_offset_mm(log, r)
    if probe_radius is not None and off is not None and \
            abs(off) > data_checks.radius_doubt_mm(probe_radius):
        nominal = data_checks.radius_offset_mm(log, probe_radius)
        if offset_mm and nominal is not None and \
                abs(nominal) <= data_checks.radius_doubt_mm(probe_radius):
            hint = (f" (the contacts sit {probe_radius + nominal:.3g} mm from the probe "
                    f"centre along the normal, as probe.radius {probe_radius:g} mm says; "
                    f"the probe offset {offset_mm:+.3g} mm makes the model's radius "
                    f"{r:.3g} mm: contacts made at the nominal radius, where an import "
                    "with the profile makes them at the model's)")
        else:
            hint = (f" (check probe.radius first: the contacts sit {r + off:.3g} mm from "
                    f"the probe centre along the normal, the model's radius is {r:.3g} mm)")
    if profile_differs:
        hint = (" (first: this problem sets estimation settings other than those its "
                "physics profile was calibrated with; see the warning)" + hint)
    return hint


def compiled_record(result: Estimate, library: str) -> record.Compiled:
    """Which solves of ``result`` used the supplied solver (``library``: solve --compiled)."""
    return record.Compiled(library=library, result=bool(result.supplied_solver),
                           stages=[st.stage for st in result.stages if st.supplied_solver],
                           not_used=[st.stage for st in result.stages
                                     if not st.supplied_solver])


def result_record(problem: Problem, result: Estimate, total_s: float,
                  compiled: str | None = None) -> record.Result:
    """The result record of a job (what result.json holds); ``compiled``: the library
    ``solve --compiled`` loaded."""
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
        notes=list(result.notes),
        settings=problem.to_dict(),
        failure=result.failure,
        physics=physics_record(result, problem.estimation.free_space_margin_mm),
        time_line=time_line_record(result),
        plausibility=None if result.plausibility is None else {
            k: (_finite(v) if isinstance(v, float) else v)
            for k, v in result.plausibility.to_dict().items()},
        uncertainty=result.uncertainty,
        compiled=None if compiled is None else compiled_record(result, compiled),
    )


def summary(problem: Problem, result: Estimate, total_s: float,
            compiled: str | None = None) -> dict[str, Any]:
    """The result.json content (:func:`result_record` as a dict)."""
    return result_record(problem, result, total_s, compiled).to_dict()
