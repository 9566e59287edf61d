"""The shape of one object from several logs (``data.logs``, mode PS): one outline shared,
each log its own poses (estimated physics each log's own or shared, ``data.log_physics``;
or known from a profile).

Each log gets the NLP a single-log solve builds (:func:`tactile_nlp.nlp.formulation.build`:
its time line, knots, contact, motion and free-space terms); the joint NLP
(:mod:`tactile_nlp.nlp.joint`) maps one outline into every log's shape block and keeps the
rest (poses, any free c, mu_c, probe offset) per log, or maps the free physics of every log
to one shared value. What is shared is counted once: the shape terms (S, V, R), and with
shared physics its priors, weigh in the first log only, the others get weight 0. Where a
log is partial the size prior R holds the parts of the outline no contact touched. With
each log its own free probe offset, ``data.log_offset_mean: held`` adds one linear
constraint: the offsets' mean is the believed one (a common offset is the outline's
dilation, :func:`offset_mean_constraint`).

The gauge (the object frame) has two forms, ``data.first_poses``:

- ``recorded``: each log's first pose is its first ``true_*`` row (a vision system's pose
  before the push, the only use of those columns besides evaluation), held. The frame is then
  the recording's; no centroid constraint.
- ``unknown``: every pose is estimated; the first log fixes the frame as a single-log PS solve
  does (the outline's centroid at the origin, theta of its first knot); the other logs are
  placed by the outline alone.

The start: a circle (the median distance from each log's first pose to its first contact;
with unknown poses the partial-log radius) centred on the frame's origin, and each log's
poses dead-reckoned with its c from its first pose (unknown: the circle behind its first
contact). One joint IPOPT solve (Gauss-Newton Hessian, Levenberg-Marquardt damped:
:data:`DAMPING`); no stages.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np
import scipy.sparse as sp

from tactile_nlp.config.problem import Problem
from tactile_nlp.data.contact_log import ContactLog, load_csv
from tactile_nlp.data.timeline import Timeline
from tactile_nlp.estimate import data_checks
from tactile_nlp.estimate.initial_guess import circle_shape
from tactile_nlp.estimate.joint_solver import joint_solver
from tactile_nlp.estimate.metrics import evaluate, touched_outline_error
from tactile_nlp.estimate.outcome import PipelineError, Truth
from tactile_nlp.estimate.partial_logs import dead_reckoning_knots, is_partial
from tactile_nlp.estimate.pipeline import (
    PARTIAL_RADIUS_MM,
    estimator_log,
    estimator_rows,
    nlp_data,
    structure_for,
    time_line_of,
    truth_of_log,
    with_free_space,
)
from tactile_nlp.estimate.plausibility import CONSTRAINT_TOL
from tactile_nlp.estimate.stages import with_estimation
from tactile_nlp.model.geometry import to_world
from tactile_nlp.model.mechanics import limit_surface_c
from tactile_nlp.nlp.formulation import (
    GlobalBounds,
    TactileData,
    TactileNLP,
    build,
    pack_parameters,
    prepare_data,
    start_point,
)
from tactile_nlp.nlp.joint import selection_map, stack
from tactile_nlp.nlp.terms import SHAPE_ONLY, TERMS, optional_terms, weights_of

# the cost terms that depend on the outline alone: counted once (in the first log)
SHAPE_TERMS = tuple(t.weight.key for t in TERMS if t.weight is not None and t.scope == SHAPE_ONLY)
PHYSICS_PRIORS = ("c_prior", "mu_prior", "offset_prior")  # the priors of estimated physics
TOUCHED_WITHIN_MM = 3.0  # a dataset outline point within this of a contact was touched
PRINT_LEVEL = 0  # IPOPT output of the joint solve
# the single-log stall stop (STALL_TERMINATION: 0.1 % for 3 iterations): at the motion
# model's stick/slide kinks the iterates cycle near the optimum (3 simulated square pushes:
# 500 iterations within 5e-5 of the cost, the outline 0.01 mm from the truth)
SHARED_OUTLINE_STALL: dict[str, Any] = {}
# contacts from the probe: the same stop with the constraints met to the per-log check's
# tolerance (plausibility.CONSTRAINT_TOL) instead of 1e-6. The probe's association moves
# with the outline inside every motion step, and the iterates cycle at its kinks: two
# simulated partial square pushes cycled with period 5 from iteration ~100 to the
# 500-iteration limit, the cost within 0.015 % and the violation 1e-6 to 1.1e-4 along
# each cycle, so the 1e-6 stop never held three iterates running
PROBE_STALL: dict[str, Any] = {"acceptable_constr_viol_tol": CONSTRAINT_TOL}
# Levenberg-Marquardt damping of the joint solve's Gauss-Newton Hessian. Without it the
# Hessian of many partial logs is singular (directions no log's residual sees) and the
# steps run away: 10 real hexagon pushes took steps of 1e6-6e7 with line-search steps of
# 1e-9 from the second iteration on and stopped at 4 iterations with the outline at its
# start, cost 33,049. At 0.1 the steps stayed 15-25 long (mm, rad) to the end: the hard
# motion solves of the real pushes cycled (cost 4,000-4,800 on the hexagon) to the
# 500-iteration limit with the constraints violated by 1e-5 to 1e-2, the same with the
# stick/slide kinks of the motion model smoothed (tanh, 0.05 wide: still cycling after 300),
# so the kinks were not the cause. At 10 the steps are 0.3-0.5 and the same solve converges
# (72 iterations, violation 3e-7, results/shape_from_pushes.md); the simulated partial
# pushes take 0-1 more iterations to the same outline. Not enough for every log set: the
# 30 butter and 10 ellip1 pushes still stop at 500 iterations at 10, and ellip1 at 100 too
# (violation 9e-6, the cost still moving). It moves the steps only, not the optimum (the
# cost's scale: thousands on the real pushes).
# Tried in its place (scratch runs on the truth-free real pushes, not a default because
# none ends butter's or ellip1's cycling and none does better on hex):
# - joint_solver.AdaptiveDamping (the damping from each step's gain ratio on the l1 merit,
#   Nielsen's update, from 1e-3 of the largest diagonal entry of 2 J'J): hex 200
#   iterations unfinished, cost 3,645 (10: 4,043 at the stall stop), outline 1.41 mm, the
#   last steps 3e-3 long with the violation after them alternating between 1e-3 and 1e-7
#   (so it never meets the stall stop's 1e-6 three times running); ellip1 500 iterations
#   with steps of 5-70 and
#   the violation 0.16 (the ratio measures the merit's model, and the feasibility part of
#   IPOPT's steps does not go through the damping). With Marquardt's diagonal scaling:
#   hex 149 iterations (stall stop, 3,895, 1.50 mm), ellip1 steps of 60-390. With a floor
#   of 10: hex 77 (3,964, 1.59 mm), ellip1 500 (violation 0.30, 1.06 mm).
# - the constraints' curvature in the Hessian (GN + lam' d2g, damping 10): hex 386
#   iterations (3,943, 1.66 mm), still cycling; the stick/slide switch smoothed (a tanh
#   blend of the sticking and each edge's sliding twist, 0.02 wide in the sine of the
#   angle past the edge) at 10: hex 125 (3,975, 1.53 mm); a smoother association
#   (estimation.softmin.temperature_mm 3 instead of 0.3) at 10: hex 103 (4,604, 1.87 mm).
#   So neither the Hessian's missing curvature, the switch's kinks nor the association's
#   sharpness alone make the cycling.
# - hex at 10 without the stall stop: 496 iterations, the cost 3,950-3,980 throughout,
#   the outline 1.60 mm against 1.56 at the stall stop (72): the stall stop ends a cycle
#   among iterates whose outlines differ by a few hundredths of a mm, not a descent.
DAMPING = 10.0


@dataclass
class PushLog:
    """One log of a multi-log problem: its sub-problem, data, NLP, start and bounds."""

    path: Path
    problem: Problem  # the multi-log problem with data.log = this log
    log: ContactLog  # the estimator's rows (glitches out)
    truth: Truth | None
    data: TactileData
    first_pose: np.ndarray | None  # held (first_poses: recorded), else None
    nlp: TactileNLP | None = None
    x0: np.ndarray | None = None
    lbx: np.ndarray | None = None
    ubx: np.ndarray | None = None
    p: np.ndarray | None = None
    timeline: Timeline | None = None  # the log's time line (its glitches out)
    # contacts from the probe (estimation.contacts: probe): the data the NLP's parameters
    # are packed from (the probe centres and force directions on the same knots)
    probe_data: TactileData | None = None


@dataclass
class ManyPushes:
    """The joint estimate: the outline, each log's poses and physics, the solver's report."""

    problem: Problem
    logs: list[PushLog]
    shape: np.ndarray  # (N, 2) object frame, mm
    guess_shape: np.ndarray
    poses: list[np.ndarray]  # per log (T_i, 3)
    guess_poses: list[np.ndarray]
    physics: list[dict[str, float]]  # per log: c (mm) and any estimated mu_c, probe offset
    success: bool
    status: str
    iterations: int
    cost: float
    constraint_violation: float
    build_s: float
    solve_s: float
    metrics: list[dict[str, float]] = field(default_factory=list)  # per log, with truth
    outline: dict[str, Any] | None = None  # the outline near the contacts vs the truth
    warnings: list[str] = field(default_factory=list)
    contact_rms: list[float] = field(default_factory=list)  # per log: contacts to outline, mm
    failures: list[str] = field(default_factory=list)  # why no success (each also a warning)
    xs: list[np.ndarray] = field(default_factory=list)  # per log: its NLP's variables
    x_joint: np.ndarray | None = None  # the joint vector X of the solution
    # contacts from the probe: the joint solve with the logs' fixed contacts it started from
    fixed_start: ManyPushes | None = None

    def fail(self, reason: str) -> None:
        """No success for ``reason`` (a warning, and the failure result.json reports)."""
        self.success = False
        self.failures.append(reason)
        self.warnings.append(reason)

    @property
    def failure(self) -> str | None:
        """Why the joint solve is no success; None on success."""
        if self.success:
            return None
        return "; ".join(self.failures) or f"IPOPT: {self.status}"


def shape_terms_off(problem: Problem) -> Problem:
    """The problem with the outline-only cost terms' weights 0 (a log after the first), and
    with shared physics the physics priors' too (the shared values' priors count once)."""
    keys = SHAPE_TERMS + (PHYSICS_PRIORS if problem.data.log_physics == "shared" else ())
    w = replace(problem.estimation.weights, **{k: 0.0 for k in keys})
    return with_estimation(problem, weights=w)


def log_problem(problem: Problem, index: int, path: Path) -> Problem:
    """The multi-log problem as a single-log problem of its log ``index``."""
    data = replace(problem.data, log=str(path), logs=None, simulate=None)
    return replace(problem, data=data, source=f"{problem.source}: data.logs[{index}]")


def read_logs(problem: Problem) -> list[PushLog]:
    """Each log of ``data.logs`` read, checked against the model and put on its time line;
    its first recorded pose where ``data.first_poses`` is ``recorded``."""
    est = problem.estimation
    out = []
    for i, path in enumerate(problem.checked_log_paths()):
        sub = log_problem(problem, i, path)
        raw = load_csv(path)
        truth = truth_of_log(problem, raw.true_pose)  # None without a given outline
        first = None
        if problem.data.first_poses == "recorded":
            if raw.true_pose is None:
                raise PipelineError(
                    f"{problem.source}: data.logs[{i}]: {path} has no true_x, true_y, "
                    "true_theta columns, so no first recorded pose: record the pose before "
                    "the push in its first row, or set data.first_poses: unknown")
            first = np.asarray(raw.true_pose[0], dtype=float)
        # each log's checks as a log of a known outline: one log may touch one face only;
        # what the logs cover together is checked by cover_check
        found = data_checks.check_problem_log(with_estimation(sub, mode="P"), raw)
        log, _ = estimator_rows(sub, raw)
        tl = time_line_of(sub, log)
        data_checks.enforce(found, sub.source, path)
        elog = estimator_log(sub, log)
        data = prepare_data(elog, est.subsample, est.prediction, tl)
        out.append(PushLog(path, sub, log, truth, with_free_space(sub, elog, data), first,
                           timeline=tl))
    return out


def cover_check(problem: Problem, logs: list[PushLog]) -> None:
    """The logs together must touch more than one face: their normals, turned into each
    log's first object frame (recorded first poses; unknown: the world frame of each), span
    at least data_checks.MIN_NORMAL_TURN_DEG of directions; else a DataError."""
    parts = []
    for item in logs:
        n = item.data.normal
        if item.first_pose is not None:
            c, s = math.cos(item.first_pose[2]), math.sin(item.first_pose[2])
            n = np.column_stack([c * n[:, 0] + s * n[:, 1], -s * n[:, 0] + c * n[:, 1]])
        parts.append(n)
    turn = data_checks.normal_coverage_deg(np.concatenate(parts))
    if turn < data_checks.MIN_NORMAL_TURN_DEG:
        raise data_checks.DataError(
            f"{problem.source}: data.logs: the normals of all {len(logs)} logs together cover "
            f"only {turn:.1f} deg of directions: the probe touched one face only, which cannot "
            "determine a closed outline; push other faces")


def start_radius(logs: list[PushLog]) -> float:
    """The start circle's radius: the median distance from each log's first pose to its
    first contact (recorded poses), else the partial-log radius (the paper's 30 mm unless
    the contacts span more)."""
    if all(item.first_pose is not None for item in logs):
        return float(np.median([np.hypot(*(item.data.contact[0] - item.first_pose[:2]))
                                for item in logs]))
    span = max(float(np.max(np.ptp(item.data.contact, axis=0))) for item in logs)
    return max(PARTIAL_RADIUS_MM, 0.5 * span)


def partial_logs(logs: list[PushLog]) -> bool:
    """Whether the size prior holds the outline where no log touched it: where any log
    alone is partial. Whether the logs together went around cannot be told from their
    normals (a non-convex outline turns its normals through every direction on one side:
    30 MIT butter pushes of one side cover all twelve 30-deg bins, and without the prior the
    untouched outline ran 300 mm away); where the contacts cover the outline the prior
    costs nothing measurable (3 simulated square pushes: 0.013 mm with it, 0.012 without)."""
    return any(is_partial(item.data.normal) for item in logs)


def build_logs(problem: Problem, logs: list[PushLog], size_mm: float | None = None
               ) -> tuple[np.ndarray, float | None]:
    """Each log's NLP, start, bounds and parameters, in place; the start outline and the
    size prior (the first log's, where every log alone is partial; else none): the start
    circle's radius, or ``size_mm`` where given (contacts from the probe: the size of the
    outline the fixed contacts gave)."""
    est = problem.estimation
    n_points = est.control_points
    radius = start_radius(logs)
    shape0 = circle_shape(n_points, radius)
    c0 = float(limit_surface_c(shape0))
    size = ((radius if size_mm is None else float(size_mm))
            if partial_logs(logs) and est.initial_guess.partial_logs else None)
    known = all(item.first_pose is not None for item in logs)
    for i, item in enumerate(logs):
        sub = item.problem if i == 0 else shape_terms_off(item.problem)
        data = replace(item.data, size_prior_mm=size if i == 0 else None)
        item.data = data
        weights = weights_of(sub.estimation.weights)
        # contacts from the probe: the NLP's data are the probe centres and force
        # directions on the same knots (the start's dead reckoning keeps the logged contacts)
        probe = (nlp_data(sub, estimator_log(sub, item.log), data, item.timeline)
                 if est.contacts == "probe" else None)
        item.probe_data = probe
        structure = structure_for(sub, n_points, data if probe is None else probe, weights)
        # the frame: held first poses fix it; else the first log's centroid and theta
        structure = replace(structure, frame_fixed=known or i > 0,
                            optional_terms=tuple(t for t in optional_terms(weights)
                                                 if t != "R" or data.size_prior_mm))
        nlp = build(structure)
        mu_c = sub.estimator_mu_c()
        start = (item.first_pose if item.first_pose is not None
                 else np.r_[data.contact[0] - radius * data.normal[0], 0.0])
        poses0 = dead_reckoning_knots(data.steps, data.motion_intervals, start,
                                      est.physics.c_scale * c0, mu_c)
        ph = est.physics
        bounds = GlobalBounds(est.c_bounds_scale, mu_c, ph.mu_c_bounds,
                              ph.probe_offset_bounds_mm)
        # held offsets start at their mean (which the constraint holds), else at 0
        starts = ({"probe_offset": ph.probe_offset_mm}
                  if problem.data.log_offset_mean == "held"
                  and problem.data.log_physics == "own" else None)
        x0, lbx, ubx = start_point(nlp, "PS", shape0, poses0, bounds=bounds, starts=starts)
        j = nlp.layout.pose_slice.start
        if item.first_pose is not None:  # held: the recorded pose
            x0[j:j + 3] = lbx[j:j + 3] = ubx[j:j + 3] = item.first_pose
        elif i > 0:  # placed by the outline: its first theta free too
            lbx[j + 2], ubx[j + 2] = -np.inf, np.inf
        item.problem = sub
        item.nlp, item.x0, item.lbx, item.ubx = nlp, x0, lbx, ubx
        item.p = pack_parameters(nlp.layout, data if probe is None else probe, sub.estimation,
                                 mu_c, sub.estimator_probe_radius())
    return shape0, size


def joint_maps(logs: list[PushLog], shared_physics: bool
               ) -> tuple[list[sp.csr_matrix], int]:
    """x_i = M_i X with X = [outline (2N); the shared free globals (c, mu, probe offset:
    with ``shared_physics``, those the logs estimate); log 0's poses (and own globals);
    log 1's; ...]."""
    lay0 = logs[0].nlp.layout
    n_shape = lay0.shape_slice.stop
    shared = {name: n_shape + k for k, name in enumerate(lay0.globals)} if shared_physics \
        else {}
    pairs, start = [], n_shape + len(shared)
    for item in logs:
        lay = item.nlp.layout
        rows = [(k, k, 1.0) for k in range(n_shape)]
        n_poses = lay.pose_slice.stop - n_shape
        rows += [(n_shape + k, start + k, 1.0) for k in range(n_poses)]
        start += n_poses
        for name in lay.globals:
            if name in shared:
                rows.append((lay.global_index(name), shared[name], 1.0))
            else:
                rows.append((lay.global_index(name), start, 1.0))
                start += 1
        pairs.append((rows, lay.n_x))
    return [selection_map(n_x, start, rows) for rows, n_x in pairs], start


def offset_mean_held(problem: Problem, logs: list[PushLog]) -> bool:
    """Whether the logs' own probe offsets average to the believed one
    (``data.log_offset_mean: held`` with each log its own free offset)."""
    return (problem.data.log_offset_mean == "held" and problem.data.log_physics == "own"
            and len(logs) > 1 and all(item.nlp.structure.probe_offset == "free"
                                      for item in logs))


def offset_mean_constraint(problem: Problem, logs: list[PushLog], maps: list[sp.csr_matrix],
                           n: int) -> tuple[sp.csr_matrix, np.ndarray] | None:
    """``data.log_offset_mean: held``: one row A X = b, the mean of the logs' own probe
    offsets equal to ``estimation.physics.probe_offset_mm``; None where it does not apply.

    Why: an offset common to every log moves every contact along its normal as a dilated
    outline does, so the contacts do not decide it; left to the priors, the size prior R
    decides it with the outline (two simulated partial square pushes with offsets 1.1 and
    -0.1 mm, prior mean 0.5: estimated 0.65 and -0.53, the outline 0.51 mm RMS off; held:
    0.20 mm, tests/estimate/test_many_pushes.py). Held, each log's offset is its deviation
    from the believed radius (or a profile's)."""
    if not offset_mean_held(problem, logs):
        return None
    cols = []
    for item, m in zip(logs, maps):
        row = item.nlp.layout.global_index("probe_offset")
        cols.append(int(sp.csr_matrix(m)[row].indices[0]))
    a = sp.csr_matrix((np.full(len(cols), 1.0 / len(cols)), ([0] * len(cols), cols)),
                      shape=(1, n))
    return a, np.array([problem.estimation.physics.probe_offset_mm])


def joint_start(logs: list[PushLog], maps: list[sp.csr_matrix], n: int
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """X0 and its bounds from the logs' own (what they share: the first log's)."""
    x0, lb, ub = np.zeros(n), np.full(n, -np.inf), np.full(n, np.inf)
    for item, m in reversed(list(zip(logs, maps))):  # the first log's written last
        cols = sp.csr_matrix(m).indices  # one column per row of M_i, in row order
        x0[cols], lb[cols], ub[cols] = item.x0, item.lbx, item.ubx
    return x0, lb, ub


def solve_many(problem: Problem, progress: Any = None) -> ManyPushes:
    """Read the logs, build the joint NLP, solve it, evaluate where the logs have truth.

    With contacts from the probe (``estimation.contacts: probe``) first the same joint solve
    with the logs' own (fixed) contacts, then the probe's from that estimate (as mode P
    starts its probe NLP), unless the first is not finite (the probe's then starts from
    the circle)."""
    say = progress or (lambda msg: None)
    if problem.estimation.mode != "PS":  # the schema's rule; a programmatic problem too
        raise PipelineError(f"{problem.source}: estimation.mode: data.logs needs mode PS")
    if problem.estimation.contacts != "probe":
        return _solve_joint(problem, say)
    first = _solve_joint(with_estimation(problem, contacts="fixed"), say)
    start = first.x_joint if np.all(np.isfinite(first.x_joint)) else None
    say(f"{problem.name}: contacts fixed: {first.status}, {first.iterations} iterations; "
        "next: contacts from the probe" + (", from that estimate" if start is not None
                                           else ", from the circle"))
    # the size prior about the first outline's size: about the start circle's it shrank
    # the outline against contacts from the probe, which hold it less than the logs'
    # normals do (two simulated partial square pushes: 2.8 mm off, against 0.39 mm)
    size = (float(np.mean(np.hypot(first.shape[:, 0], first.shape[:, 1])))
            if start is not None else None)
    result = _solve_joint(problem, say, start, size)
    result.fixed_start = first
    result.build_s += first.build_s
    result.solve_s += first.solve_s
    return result


def _solve_joint(problem: Problem, say: Any, start: np.ndarray | None = None,
                 size_mm: float | None = None) -> ManyPushes:
    """One joint solve of ``problem`` (:func:`solve_many`); ``start``: the joint vector to
    start from (clipped into this NLP's bounds; None: the circle and dead reckoning);
    ``size_mm``: the size prior's mean (None: the start circle's radius)."""
    t0 = time.perf_counter()
    logs = read_logs(problem)
    cover_check(problem, logs)
    shape0, size = build_logs(problem, logs, size_mm)
    maps, n = joint_maps(logs, problem.data.log_physics == "shared")
    joint = stack([item.nlp for item in logs], [item.p for item in logs], maps,
                  linear=offset_mean_constraint(problem, logs, maps, n))
    probe = problem.estimation.contacts == "probe"
    solver, keep = joint_solver(joint, problem.estimation.solver.max_iter, PRINT_LEVEL,
                                 "many_pushes",
                                 stall=PROBE_STALL if probe else SHARED_OUTLINE_STALL,
                                 damping=DAMPING)
    x0, lb, ub = joint_start(logs, maps, n)
    if start is not None:
        x0 = np.clip(np.asarray(start, dtype=float), lb, ub)
    build_s = time.perf_counter() - t0
    say(f"{problem.name}: {len(logs)} logs, {sum(item.data.n_knots for item in logs)} knots, "
        f"{n} variables (built in {build_s:.1f} s); solving ...")
    zeros = np.zeros(joint.g.shape[0])
    t1 = time.perf_counter()
    out = solver(x0=x0, lbx=lb, ubx=ub, lbg=zeros, ubg=zeros)
    solve_s = time.perf_counter() - t1
    del keep
    x = np.asarray(out["x"]).ravel()
    stats = solver.stats()
    status = str(stats.get("return_status"))
    g = np.asarray(ca.Function("g", [joint.X], [joint.g])(x)).ravel()
    viol = float(np.max(np.abs(g))) if len(g) else 0.0
    shapes, poses, guesses, physics, metrics = [], [], [], [], []
    for item, m in zip(logs, maps):
        lay = item.nlp.layout
        s, q, c_x = lay.unpack_x(m @ x)
        _, q0, _ = lay.unpack_x(item.x0)
        c = c_x if c_x is not None else (item.problem.estimation.physics.c_scale
                                         * float(limit_surface_c(s)))
        shapes.append(s)
        poses.append(q)
        guesses.append(q0)
        physics.append({"c": c, **{k: v for k, v in lay.global_values(m @ x).items()
                                   if k != "c"}})
        if item.truth is not None:
            metrics.append(evaluate(s, q, item.truth.vertices, item.truth.poses[item.data.knots]))
    result = ManyPushes(problem, logs, shapes[0], shape0, poses, guesses, physics,
                        status in ("Solve_Succeeded", "Solved_To_Acceptable_Level"), status,
                        int(stats.get("iter_count", -1)), float(out["f"]), viol, build_s,
                        solve_s, metrics, xs=[m @ x for m in maps], x_joint=x)
    check_logs(result)
    placed = [i for i, item in enumerate(logs) if item.first_pose is None and i > 0]
    if placed and all(is_partial(item.data.normal) for item in logs):
        result.fail(  # exit 3: the data do not decide where the logs sit
            "no recorded first poses (data.first_poses: unknown) and every log alone sees "
            "only part of the outline: where each log touched the object is decided by the "
            "outline alone, and a wrong outline fits the contacts as well (three simulated "
            "partial pushes of a square: contacts 0.2-0.4 mm from the estimate, the estimate "
            "15 mm from the square); record each log's first pose (data.first_poses: "
            "recorded)")
    if size is not None:
        alone = sum(is_partial(item.data.normal) for item in logs)
        result.warnings.append(  # each log alone, not the logs together (they may cover it)
            f"{alone} of {len(logs)} logs alone see only part of the outline, so the size "
            f"prior (R, {size:.1f} mm) is on: it holds whatever part of the outline no log "
            "touched")
    if all(item.truth is not None for item in logs):
        result.outline = outline_against_truth(result)
    return result


def contact_rms(shape: np.ndarray, poses: np.ndarray, data: TactileData) -> float:
    """RMS distance (mm) of a log's contacts at its knots to the outline at its poses (the
    probe offset aside): how well the shared outline explains this log."""
    from tactile_nlp.estimate.metrics import to_frames
    from tactile_nlp.model.geometry import point_polygon_distance

    local = to_frames(data.contact[:, None, :], poses)[:, 0]
    return float(np.sqrt(np.mean(point_polygon_distance(local, shape) ** 2)))


def check_logs(result: ManyPushes) -> None:
    """Each log's estimate against its data (:func:`tactile_nlp.estimate.plausibility.check`,
    as a single-log solve: its fit, its soft motion terms' drift, the measured force where
    the log has a force stream, ``estimation.force_check_deg``) and the shared outline once
    (:func:`tactile_nlp.estimate.plausibility.check_outline`: it crosses itself or has a
    needle): an implausible log or outline makes the joint estimate no success."""
    from tactile_nlp.estimate import plausibility

    if not result.success:
        result.fail(f"IPOPT did not converge: status {result.status} after "
                    f"{result.iterations} iterations; the result is its last iterate")
    outline = plausibility.Plausibility()
    plausibility.check_outline(outline, result.shape)
    for problem in outline.problems:
        result.fail(f"implausible outline: {problem}")
    for i, item in enumerate(result.logs):
        elog = estimator_log(item.problem, item.log)
        result.contact_rms.append(contact_rms(result.shape, result.poses[i], item.data))
        pl = plausibility.check(result.shape, result.poses[i], result.physics[i]["c"],
                                item.data, elog.probe, result.constraint_violation,
                                result.guess_shape, shape_known=False,
                                constraints=plausibility.constraint_words(item.nlp),
                                log_rows=(elog.probe, elog.contact, elog.normal,
                                          elog.in_contact),
                                probe_offset_mm=float(
                                    result.physics[i].get("probe_offset", item.problem.estimation
                                                          .physics.probe_offset_mm) or 0.0),
                                motion_gap=(plausibility.motion_gaps(item.nlp, result.xs[i],
                                                                     item.p)
                                            if result.xs else None),
                                force=elog.force,
                                force_limit_deg=item.problem.estimation.force_check_deg,
                                motion_contacts=plausibility.motion_contacts(item.nlp),
                                probe_radius_mm=(item.problem.estimator_probe_radius()
                                                 if item.probe_data is not None else None),
                                outline=False)
        if not pl.ok:
            result.fail(f"data.logs[{i}] ({result.problem.data.logs[i]}): implausible "
                        "estimate: " + "; ".join(pl.problems))


def to_true_frame(result: ManyPushes, points: np.ndarray,
                  pose: np.ndarray | None = None) -> np.ndarray:
    """Object-frame points of the estimate in the true object frame, the two frames made
    one at the first log's first knot (its estimated pose and its true one; identity where
    that pose is held at the recorded one; ``pose``: another estimate of it, e.g. the
    start's)."""
    first = result.logs[0]
    world = to_world(np.asarray(points, dtype=float),
                     result.poses[0][0] if pose is None else pose)
    true0 = first.truth.poses[int(first.data.knots[0])]
    c, s = math.cos(true0[2]), math.sin(true0[2])
    return (world - true0[:2]) @ np.array([[c, -s], [s, c]])


def contacts_in_true_frame(result: ManyPushes) -> np.ndarray:
    """Every log's contact rows mapped into the object frame by that log's true poses
    (evaluation only), one (M, 2) array in mm."""
    contacts = []
    for item in result.logs:
        rows = np.flatnonzero(item.log.in_contact)
        q = item.truth.poses[rows]
        d = item.log.contact[rows] - q[:, :2]
        cq, sq = np.cos(q[:, 2]), np.sin(q[:, 2])
        contacts.append(np.column_stack([cq * d[:, 0] + sq * d[:, 1],
                                         -sq * d[:, 0] + cq * d[:, 1]]))
    return np.concatenate(contacts)


def outline_against_truth(result: ManyPushes, within_mm: float = TOUCHED_WITHIN_MM
                          ) -> dict[str, Any]:
    """The estimated outline against the truth's (evaluation only): the outline placed by the
    first log's first pose as its truth gives it (held ``recorded`` poses: as estimated), the
    contacts of every log mapped into the true object frame by their true poses, and the
    distance of the true outline's points within ``within_mm`` of a contact to the
    estimated outline (:func:`tactile_nlp.estimate.metrics.touched_outline_error`)."""
    first = result.logs[0]
    aligned = to_true_frame(result, result.shape)
    every = contacts_in_true_frame(result)
    start = to_true_frame(result, result.guess_shape, result.guess_poses[0][0])
    at_start = touched_outline_error(start, first.truth.vertices, every, within_mm)
    return {"within_mm": within_mm, "aligned_by": "the first log's first pose (truth)",
            **touched_outline_error(aligned, first.truth.vertices, every, within_mm),
            "start_touched_rms_mm": at_start["touched_rms_mm"],  # the start circle's
            "aligned_shape": aligned.tolist()}


def result_dict(result: ManyPushes, total_s: float) -> dict[str, Any]:
    """result.json of a multi-log solve."""
    from tactile_nlp.base.fileio import jsonable

    logs = []
    for i, item in enumerate(result.logs):
        entry: dict[str, Any] = {
            "log": str(result.problem.data.logs[i]), "n_knots": int(item.data.n_knots),
            "knots": item.data.knots.tolist(), "poses": result.poses[i].tolist(),
            "first_pose_held": None if item.first_pose is None else item.first_pose.tolist(),
            "physics": result.physics[i]}
        if result.metrics:
            entry["metrics"] = result.metrics[i]
        logs.append(entry)
    return jsonable({
        "problem": result.problem.name, "source": result.problem.source, "mode": "PS",
        "kind": "one shape from several logs (data.logs)",
        "first_poses": result.problem.data.first_poses,
        "success": result.success, "status": result.status, "iterations": result.iterations,
        "cost": result.cost, "constraint_violation": result.constraint_violation,
        "n_control_points": int(len(result.shape)), "shape": result.shape.tolist(),
        "guess_shape": result.guess_shape.tolist(),
        "outline_near_contacts": result.outline, "logs": logs,
        "time": {"build_s": result.build_s, "solve_s": result.solve_s, "total_s": total_s},
        "warnings": result.warnings, "settings": result.problem.to_dict(),
        **({} if result.success else {"failure": result.failure})})
