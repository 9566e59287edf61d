"""The closed loop of active exploration: action -> simulated contacts -> estimate -> action.

The estimate is updated after every action by the batch estimator on the whole log so far
(:func:`tactile_nlp.estimate.pipeline.estimate`, warm-started from the previous estimate,
cold when the warm start fails; at most :data:`UPDATE_MAX_ITER` IPOPT iterations, no
recovery restarts); its posterior covariance (``estimation.uncertainty``) is
the shape uncertainty the ``info`` policy steers by. Before the first estimate the state is
a circle at the first pose (vision gives it) with a broad prior on every control point.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from tactile_nlp.config.problem import Problem
from tactile_nlp.data.commanded import CommandedSimulator, describe
from tactile_nlp.data.simulator import start_probe
from tactile_nlp.estimate.outcome import Estimate, Truth
from tactile_nlp.estimate.pipeline import estimate
from tactile_nlp.estimate.stages import with_estimation
from tactile_nlp.explore.information import (
    arc_fraction,
    contact_jacobian,
    outline_point,
    updated_covariance,
)
from tactile_nlp.explore.policies import MacroPolicy, NoSafeAction
from tactile_nlp.explore.state import ExploreState, Workspace
from tactile_nlp.model.geometry import polygon_area, polygon_self_intersections, to_object
from tactile_nlp.model.mechanics import limit_surface_c

PRIOR_STD_MM = 20.0  # the prior's standard deviation of every control point coordinate


@dataclass
class Decision:
    """One row of exploration.csv."""

    decision: int
    travel_mm: float
    G_mm: float | None  # noqa: N815 (the paper's name)
    shape_std_mm: float
    action: str
    decide_ms: float
    estimate_s: float
    rows: int
    converged: bool  # False: not converged (used if finite) or an earlier estimate kept
    shape: np.ndarray | None = None  # (N, 2) the estimate the next decision steers by
    pose: np.ndarray | None = None  # (3,) its pose (world, mm, rad)


@dataclass
class ExploreRun:
    """What a closed loop produced."""

    sim: CommandedSimulator
    decisions: list[Decision] = field(default_factory=list)
    estimate: Estimate | None = None
    warnings: list[str] = field(default_factory=list)


def world(problem: Problem, step_mm: float) -> CommandedSimulator:
    """The true world of a simulated problem: its object, first pose and start contact."""
    sim = problem.data.simulate
    if sim is None:
        raise ValueError(f"{problem.source}: explore needs data.simulate (the true world)")
    v = problem.object.vertices()
    c = problem.object.pressure_c_scale * float(limit_surface_c(v))
    pose = np.asarray(sim.initial_pose, dtype=float)
    start = sim.start if isinstance(sim.start, str) else tuple(sim.start)
    probe = start_probe(v, start, problem.probe.radius, pose)
    return CommandedSimulator(v, problem.probe.radius, problem.friction.mu_c, pose, probe,
                              step_mm=step_mm, c=c)


def prior_state(problem: Problem, sim: CommandedSimulator, workspace: Workspace
                ) -> ExploreState:
    """The state before any estimate: a circle through the first contact about the first
    pose, each control point coordinate with standard deviation ``PRIOR_STD_MM``."""
    N = problem.estimation.control_points
    a = 2 * np.pi * (np.arange(N) + 0.5) / N
    q, _, _ = sim.contact()  # the first contact, sensed: the circle passes through it
    radius = float(np.hypot(*(q - sim.pose[:2])))
    shape = radius * np.column_stack([np.cos(a), np.sin(a)])
    mu = problem.estimation.friction_mu_c
    return ExploreState(
        shape=shape, pose=sim.pose.copy(), shape_cov=PRIOR_STD_MM**2 * np.eye(2 * N),
        physics={"c": float(limit_surface_c(shape)),
                 "mu_c": problem.friction.mu_c if mu is None else mu},
        probe=sim.probe.copy(), probe_radius=problem.probe.radius, touching=sim.touching(),
        workspace=workspace, prior=True)


def state_of(est: Estimate, prev: ExploreState, sim: CommandedSimulator,
             problem: Problem | None = None) -> ExploreState:
    """The state of a new estimate. The policy steers by the information-form ("plain")
    posterior of the estimate, whose covariance shrinks as the linearised Fisher information
    of the contacts says (benchmarks/explore_information_check.py: a follow's predicted
    log-det gain within a few per cent of the plain posterior's, while the robust posterior
    widened with more data); the band reported (``band_std_mm``) is the configured
    posterior's (``estimation.uncertainty.method``). Without ``problem`` the configured
    posterior is steered by."""
    N = len(est.shape)
    idx = np.r_[np.arange(N), N + np.arange(N)]
    cov, band, contact_mm = prev.shape_cov, None, prev.contact_mm
    if est.posterior is not None:
        cov = est.posterior.covariance(idx)
        d = (est.uncertainty.residual_std or {}).get("D") if est.uncertainty else None
        contact_mm = max(float(d), 1e-3) if d else contact_mm
        if problem is not None and problem.estimation.uncertainty.method != "plain":
            band = ExploreState(shape=np.asarray(est.shape, dtype=float), pose=np.zeros(3),
                                shape_cov=cov, physics={}, probe=np.zeros(2),
                                probe_radius=0.0).shape_std_mm()
            plain = information_posterior(est, problem)
            if plain is not None:
                cov = plain
    return ExploreState(
        shape=np.asarray(est.shape, dtype=float), pose=np.asarray(est.poses[-1], dtype=float),
        shape_cov=cov, physics={"c": float(est.c), "mu_c": est.physics.get("mu", prev.physics[
            "mu_c"])},
        probe=sim.probe.copy(), probe_radius=prev.probe_radius, log=sim.log(),
        touching=sim.touching(), contact_mm=contact_mm, workspace=prev.workspace,
        travel_mm=sim.travel_mm, band_std_mm=band)


def information_posterior(est: Estimate, problem: Problem) -> np.ndarray | None:
    """The shape block (2N, 2N) of the estimate's plain posterior (white noise from the
    residuals: the inverse of the Gauss-Newton information); None where it cannot be had."""
    from tactile_nlp.posterior import uncertainty

    spec = replace(problem.estimation.uncertainty, method="plain")
    try:
        post, _ = uncertainty.of_estimate(est, spec)
    except (ValueError, np.linalg.LinAlgError):
        return None
    N = len(est.shape)
    return post.covariance(np.r_[np.arange(N), N + np.arange(N)])


UPDATE_MAX_ITER = 200  # IPOPT iterations of a decision's update (a partial log rarely converges)


def decision_problem(problem: Problem, max_iter: int = UPDATE_MAX_ITER) -> Problem:
    """The problem a decision's update solves: at most ``max_iter`` IPOPT iterations and no
    recovery restarts (a partial log that does not converge is steered by through
    :func:`informed` anyway; the batch of the whole log at the end solves ``problem``)."""
    est = problem.estimation
    return with_estimation(problem, recover=False, solver=replace(
        est.solver, max_iter=min(int(max_iter), int(est.solver.max_iter))))


def update(problem: Problem, sim: CommandedSimulator, warm: Estimate | None
           ) -> tuple[Estimate | None, str | None]:
    """The batch estimate of the log so far: warm-started, else cold; a solve that stopped
    at IPOPT's iteration limit with a finite estimate is kept (partial logs often do), the
    converged one preferred. None and why when none is usable."""
    problem = decision_problem(problem)
    log = sim.log()
    truth = Truth(sim.vertices, log.true_pose)  # evaluation only
    why, fallback = None, None
    for start in ([warm, None] if warm is not None else [None]):
        try:
            est = estimate(problem, log, truth, warm=start)
        except (ValueError, RuntimeError) as e:  # too little data yet, a failed solve
            why = f"{type(e).__name__}: {e}"
            continue
        if not usable(est.shape):
            why = "an unusable estimate (not finite, or a self-intersecting outline)"
            continue
        if est.solve.success:
            return est, None
        why = f"IPOPT: {est.solve.status}"
        fallback = fallback or est
    return fallback, why


def update_warning(k: int, why: str, reported: bool) -> str:
    """The warning of decision ``k``'s update that did not converge (``why``): its estimate
    is ``reported`` (G, result) but the policy does not steer by it; without one the last
    estimate stays."""
    return f"decision {k}: {why}" + (" (reported, not steered by)" if reported
                                     else " (no usable estimate: the last one stays)")


def usable(shape: np.ndarray) -> bool:
    """Whether an outline can be steered by: finite, counter-clockwise, not crossing itself
    (a partial log's estimate sometimes folds the unseen side over the seen one)."""
    s = np.asarray(shape, dtype=float)
    return bool(np.all(np.isfinite(s)) and float(polygon_area(s)) > 0
                and not polygon_self_intersections(s))


def informed(state: ExploreState, sim: CommandedSimulator, rows: int, knot_mm: float
             ) -> ExploreState:
    """The state with the new rows' contacts (one a ``knot_mm`` of travel) added to its
    shape information (:func:`~tactile_nlp.explore.information.updated_covariance`), the
    shape held: the estimate of a partial log that did not converge is not steered by."""
    log = sim.log()
    new = np.flatnonzero(log.in_contact[len(log) - rows:]) + len(log) - rows
    every = max(1, int(round(knot_mm / sim.step_mm)))
    cov = state.shape_cov
    if len(new):
        local = to_object(log.contact[new[::every]], state.pose)
        u = np.array([arc_fraction(state.shape, q) for q in local])
        _, nrm, edge, lam = outline_point(state.shape, u)
        J = contact_jacobian(state.n_points, edge, lam, nrm)
        cov = updated_covariance(cov, J, max(state.contact_mm, 0.1))
    out = replace(state, shape_cov=cov, probe=sim.probe.copy(), touching=sim.touching(),
                  log=log, travel_mm=sim.travel_mm, held=True)
    if state.band_std_mm is not None:  # the reported band shrinks as the steering one
        out.band_std_mm = state.band_std_mm * out.shape_std_mm() / max(state.shape_std_mm(),
                                                                       1e-12)
    return out


def run(problem: Problem, policy: MacroPolicy, budget_mm: float, step_mm: float = 1.0,
        workspace: Workspace | None = None, knot_mm: float = 5.0,
        progress: Callable[[Decision], Any] | None = None,
        true_world: Any = None) -> ExploreRun:
    """Explore until the probe has travelled ``budget_mm``, in ``true_world`` (the commanded
    simulator's API: ``run``, ``log``, ``contact``, ``touching``, ``probe``, ``pose``,
    ``travel_mm``, ``vertices``, ``step_mm``; e.g. the physics engine's) or, by default, the
    commanded simulator of the problem (:func:`world`)."""
    sim = world(problem, step_mm) if true_world is None else true_world
    state = prior_state(problem, sim, workspace or Workspace())
    out = ExploreRun(sim)
    k, warm = 0, None  # warm starts from the last converged estimate only
    while sim.travel_mm < budget_mm:
        t0 = time.perf_counter()
        try:
            action = policy.next_action(state)
        except NoSafeAction as e:
            out.warnings.append(f"decision {k}: stopped, {e}")
            break
        decide_ms = 1e3 * (time.perf_counter() - t0)
        rows = sim.run(action)
        t1 = time.perf_counter()
        est, why = update(problem, sim, warm)
        if why is not None:
            out.warnings.append(update_warning(k, why, est is not None))
        if est is not None:
            out.estimate = est
        if est is not None and why is None:
            state, warm = state_of(est, state, sim, problem), est
        else:  # steer by the last state, informed by the new contacts (linearised)
            state = informed(state, sim, rows, knot_mm)
        g = est.metrics.get("G_mm") if est is not None else None
        d = Decision(k, sim.travel_mm, g, state.band_mm(), describe(action), decide_ms,
                     time.perf_counter() - t1, rows, est is not None and why is None,
                     np.asarray(state.shape, dtype=float).copy(),
                     np.asarray(state.pose, dtype=float).copy())
        out.decisions.append(d)
        if progress is not None:
            progress(d)
        k += 1
    return out
