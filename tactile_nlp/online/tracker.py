"""Online estimation: a moving-horizon (fixed-lag) tracker of shape and pose while the
probe is still pushing.

``Tracker(problem).update(sample) -> TrackState``: samples (t, probe, contact, normal,
in_contact) arrive one at a time; every ``estimation.subsample`` rows in contact complete a
knot, as in the batch (knots at rows 0, s, 2s, ...; the motion between two knots integrates
every raw step: :func:`tactile_nlp.nlp.formulation.prepare_data` on the interval's rows; rows
without contact are left out, a jump in t, as the batch does). Each completed knot
triggers one update of the window of the last W knots (:mod:`tactile_nlp.online.window`): the
window shifts, the new knot's pose is predicted by the motion model from the last one, and
the window NLP is solved from the previous solution with a fixed iteration budget.

What left the window is summarised by the arrival cost
(:func:`tactile_nlp.online.window.leaving_prior`): at each shift the residual rows and hard
constraints that reach the leaving knots' poses, linearised at the last solution, are
marginalised onto (shape, first kept pose, free globals).

The start. Before the probe has gone once around the object the problem is ill-posed (the
batch itself diverges on the square's first 3/4 revolution): the tracker runs the window
from a circle tangent to the first contact (radius ``estimation.initial_guess.radius_mm``,
or ``online.start_radius_mm`` when that is auto) held by a weak prior
(``online.shape_prior_mm``), theta of the first knot fixed (the batch's gauge)
(``TrackState.phase == "start-up"``). The start-up window grows with the data (doubling from
W to ``online.start_window_knots``), so until it is full it holds every knot so far: the
early estimate is the Gauss-Newton solution of all the contacts seen, not of the last W
(on the square: within 0.3 mm of the truth where touched after half a revolution, G 0.02
mm after one). Each estimate carries its posterior band (:meth:`Tracker.band`): the
window's Gauss-Newton covariance, wide (the prior's 20 mm) where nothing has touched the
outline, so the band, not the phase, says how much is known. Once the contact normal has
turned by ``online.start_revolutions`` revolutions, the batch estimator
(:func:`tactile_nlp.estimate.pipeline.estimate`: the paper's guess, IPOPT, its stages)
solves the data so far, once; its solution is the estimate of every knot so far and,
marginalised onto the last W knots, starts the tracking phase (the start-up prior is
dropped). A window longer than the log is therefore the batch solve (tests/test_online.py).
Where the problem stages c (a recorded log), that batch runs twice: with c free from the
start (mu_c and the probe offset known: what the window estimates) and with the physics
staged and gated as ``solve`` does; the tracking phase starts from the gated one where its
gate held c and mu_c at their belief (the window then ties c to the shape) and it passed its
checks or neither did, else from the c-free one (:meth:`Tracker._gate`).

Units: mm and rad; ``t`` in the log's unit (``online.time_unit_s`` seconds each).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import casadi as ca
import numpy as np

from tactile_nlp.config.estimation_settings import physics_modes
from tactile_nlp.config.limits import MIN_KNOTS
from tactile_nlp.config.problem import Problem
from tactile_nlp.data.contact_log import ContactLog
from tactile_nlp.data.timeline import nominal_period
from tactile_nlp.estimate.initial_guess import circle_shape, paper_guess
from tactile_nlp.estimate.outcome import Estimate, PipelineError
from tactile_nlp.estimate.pipeline import estimate, structure_for
from tactile_nlp.estimate.stages import with_estimation
from tactile_nlp.model.mechanics import limit_surface_c
from tactile_nlp.nlp.formulation import parameter_values
from tactile_nlp.nlp.functions import prediction_function
from tactile_nlp.nlp.layout import STEP_FIELDS, Structure, limit_surface_function
from tactile_nlp.nlp.terms import weights_of
from tactile_nlp.online.arrival import GaussianPrior
from tactile_nlp.online.stream import KnotInterval, KnotStream, StreamFaults
from tactile_nlp.online.window import (
    Linearization,
    Window,
    WindowData,
    build_window,
    last_knot_covariance,
    leaving_prior,
    shift_function,
    z_index,
)
from tactile_nlp.online.window_solvers import (
    Buffered,
    WindowSolve,
    WindowSolver,
    band_function,
    make_window_solver,
)

# The rotation gauge once the first knot has left: a residual row GAUGE_WEIGHT * (theta_0 -
# its fixed value) in the arrival cost (1/rad): stiff next to the data (a D row moves by
# about sqrt(10) * 50 mm per rad), and well inside double precision in the QR.
GAUGE_WEIGHT = 1e4
# The posterior band (the window's Gauss-Newton covariance) costs about a Gauss-Newton
# step at W = 20 and 0.25 s for the start-up's 160 knots: it is recomputed after the
# estimate is published (never in its delay), in the start-up once the knots have grown by
# BAND_FRACTION since the last (every knot at first), in the tracking phase every BAND_EVERY
# knots and at the phase change; between, the last band is published with its knot (a band
# from fewer data is the wider: information only accumulates).
BAND_FRACTION = 0.1
BAND_EVERY = 10
# a variance above this (mm^2, rad^2) is the KKT regularisation's, not the data's: nothing
# informs that direction, its sd is published as inf
UNINFORMED_VARIANCE = 1e6
# up to this many window knots the band is one sparse QR solve of the window's KKT system
# (6 ms on a 99-vertex outline, W = 20); beyond, the QR grows faster than the numpy
# marginalisation (0.25 s at 160 knots, against 2 s)
BAND_KKT_KNOTS = 40
START_UP, TRACKING = "start-up", "tracking"


@dataclass
class Sample:
    """One raw sample of the stream (world frame, mm; t in the log's unit)."""

    t: float
    probe: np.ndarray
    contact: np.ndarray
    normal: np.ndarray
    in_contact: bool = True


@dataclass
class TrackState:
    """What the tracker publishes after a sample (solved: it completed a knot)."""

    t: float  # time of the newest sample
    knot: int  # index of the newest estimated knot (-1: none yet)
    pose: np.ndarray  # (3,) its estimated pose (x mm, y mm, theta rad)
    shape: np.ndarray  # (N, 2) current shape estimate, object frame, mm
    c: float  # limit-surface constant of the estimate, mm
    phase: str  # "start-up" (the growing window, before the batch) | "tracking"
    solved: bool = False
    iterations: int = 0
    status: str = ""
    success: bool = True
    latency_ms: float = 0.0  # wall time from taking the sample to returning this state
    window_knots: int = 0  # knots in the window (grows to W)
    # the posterior band of this estimate (the window's Gauss-Newton covariance, the
    # weights read as inverse variances; None when not computed at this update): per
    # control point the largest sd of its two coordinates' covariance (mm; inf: nothing
    # informs it), and the newest pose's sd (x mm, y mm, theta rad)
    shape_sd_mm: np.ndarray | None = None
    pose_sd: np.ndarray | None = None
    band_knot: int = -1  # the knot at which the band was computed (-1: none yet)


@dataclass
class _Knots:
    """Per knot: the data the window reads and the last estimate of its pose."""

    t: list[float] = field(default_factory=list)
    row: list[int] = field(default_factory=list)  # the knot's row among the samples given
    contact: list[np.ndarray] = field(default_factory=list)
    normal: list[np.ndarray] = field(default_factory=list)
    steps: list[np.ndarray] = field(default_factory=list)  # per interval (k, 6)
    active: list[bool] = field(default_factory=list)  # per interval: a motion term
    travel: list[float] = field(default_factory=list)  # per interval: probe travel, mm
    poses: list[np.ndarray] = field(default_factory=list)  # last estimate

    def __len__(self) -> int:
        return len(self.t)


class TrackerError(PipelineError):
    """A tracker that cannot run as configured, or a stream it cannot take."""


class Tracker:
    """The moving-horizon estimator of shape and pose (see the module docstring).

    ``steps_per_interval``: raw steps a window interval holds (default ``subsample`` plus
    room for two dropouts, as the exported C program's; grown when an interval needs more,
    except with ``compiled``)."""

    def __init__(self, problem: Problem, window_knots: int | None = None,
                 solver: str | None = None, max_iter: int | None = None,
                 compiled: Callable[[Window], dict[str, ca.Function]] | None = None,
                 steps_per_interval: int | None = None) -> None:
        est, online = problem.estimation, problem.online
        if est.mode not in ("PS", "P"):
            raise TrackerError(f"{problem.source}: the tracker estimates shape and pose "
                               f"(estimation.mode: PS) or the pose of a known outline (P), "
                               f"not mode {est.mode}")
        if est.mode == "P" and est.initial_guess.pose is None:
            raise TrackerError(f"{problem.source}: mode P online starts from the first pose: "
                               "set estimation.initial_guess.pose [x mm, y mm, theta rad] (e.g. "
                               "from vision; `import mit-push` writes the first recorded pose)")
        self.mode = est.mode
        # the known outline (mode P), centred on its centroid as the batch's truth is
        self.outline = problem.object.vertices() if est.mode == "P" else None
        # the tracker estimates c at most (free or staged: free from the start); mu_c and the
        # probe offset stay at their believed values, in the window and the start-up batch;
        # where c is staged the start-up also solves with the problem's physics through the
        # batch's gate (_reinitialise), and where that gate holds them the window ties c
        # to the shape
        modes = physics_modes(problem)
        c_mode = modes["c"]
        self.limit_surface = "shape" if c_mode == "known" else "free"
        # and it reads every row in contact as a contact (no normal-glitch test: the batch
        # would drop a row the tracker keeps, and their knots would differ); its stream
        # carries the logged contacts and normals, so contacts from the probe (a batch
        # setting, the import's default with a profile) become the logged ones here
        problem = with_estimation(problem, limit_surface="shape", physics=replace(
            est.physics, c="known" if c_mode == "known" else "free", mu_c="known",
            probe_offset="known"), time_line=replace(est.time_line, max_normal_jump_deg=180.0),
            contacts="fixed", cone_robust="none")
        est = problem.estimation
        self.problem = problem
        # the start-up batch as `solve` stages and gates the physics (c and mu_c as the
        # problem has them; the probe offset known: the tracker has none)
        self.gated_problem = None if c_mode != "staged" or est.mode != "PS" else \
            with_estimation(problem, physics=replace(est.physics, c="staged", mu_c=(
                "staged" if modes["mu_c"] != "known" else "known")))
        # the other start-up batch (not the one the tracking phase starts from), and what
        # the choice between them was (None: one batch, c not staged or not yet run)
        self.start_up_other: Estimate | None = None
        self.start_up_note: str | None = None
        self.start_up_gated = False  # the tracking started from the gated batch
        self.W = int(window_knots or online.window_knots)
        if self.W < 2:
            raise TrackerError(f"{problem.source}: online.window_knots: need >= 2, got {self.W}")
        # the tracking window; the start-up's grows from it (doubling) to start_window_knots
        self.W_track = self.W
        self.W_start = max(self.W, int(online.start_window_knots)) if est.mode == "PS" \
            else self.W
        self.subsample = est.subsample
        self.solver_name = solver or online.solver
        self.max_iter = int(max_iter or online.max_iter)
        self.mu_c = problem.estimator_mu_c()
        radius = est.initial_guess.radius_mm
        self.start_radius = float(online.start_radius_mm if radius == "auto" else radius)
        pose0 = est.initial_guess.pose
        self.theta0 = 0.0 if pose0 is None else float(pose0[2])
        self.hold_pose = est.mode == "P" and bool(est.initial_guess.hold_pose)
        self.compiled = compiled  # window -> its functions from a compiled library
        self.knots = _Knots()
        self.phase = START_UP if est.mode == "PS" else TRACKING
        self.updates = 0
        self.reinit: Estimate | None = None  # the batch solve that ended the start-up
        # why that batch solve is no success (None: it is, or it has not run)
        self.start_up_failure: str | None = None
        tl = est.time_line
        self.stream = KnotStream(self.subsample, est.prediction, tl.max_dropout_samples,
                                 tl.max_retreat_mm, tl.counting, est.probe_radius)
        self.stream.keep_history = self.phase == START_UP  # the start-up batch reads them
        # raw steps a window interval holds: a knot interval with dropouts has more than
        # ``subsample``; a longer one rebuilds the windows with room for it
        self.k_steps = steps_per_interval or (1 if est.prediction == "single" else (
            self.subsample + 2 * tl.max_dropout_samples))
        self._turn = 0.0  # accumulated turn of the knots' contact normals, rad
        self._windows: dict[tuple, tuple[Window, WindowSolver]] = {}
        self._shift_functions: dict[int, Buffered | bool] = {}
        self._c_function: Buffered | None = None
        self._band: tuple[np.ndarray | None, np.ndarray | None, int] = (None, None, -1)
        self._band_due = False
        self._band_functions: dict[int, Buffered] = {}
        self._residual_functions: dict[int, Buffered] = {}
        self.build_s = 0.0  # building the window NLPs and their solvers
        self.cost = float("nan")  # of the last window solve
        self.constraint_violation = float("nan")
        self._window(0)  # built before the stream starts (every interval with a motion term)
        self.warm_up()
        self.first = 0  # global index of the window's first knot
        self.n_valid = 0  # knots of the window with data: first..first + n_valid - 1
        self.x: np.ndarray | None = None  # the last window solution (W-knot layout)
        self.prior: GaussianPrior | None = None  # the arrival cost on z at knot ``first``
        self.c_bounds = (0.0, np.inf)
        self._published: TrackState | None = None

    def warm_up(self) -> None:
        """Build and evaluate once, before the first row, what the first updates would
        otherwise build or touch for the first time on the critical path: the stream's
        period and the first np.median (it imports numpy.ma: 13 ms), the motion prediction of a
        full knot interval (8 ms to build) and each function of the first window (the
        solver's step and merit, the shift, the band and its residuals, the linearization
        where the first pose is held; a first evaluation is the slowest). Evaluated at
        zeros: nothing is kept (the estimates do not change), only the functions and their
        work memory."""
        t0 = time.perf_counter()
        nominal_period(np.arange(8.0))
        np.median(np.arange(8.0))  # the knot interval's probe speed (prepare_data)
        prediction_function(1 if self.problem.estimation.prediction == "single"
                            else self.subsample)
        w, solver = self._window(0)
        fs = [self._shift_functions.get(id(w)), self._band_functions.get(id(w)),
              self._residual_functions.get(id(w)), getattr(solver, "step", None),
              getattr(solver, "merit", None)]
        if self.hold_pose:  # the held first pose's leaving prior reads the linearization
            lin = w.linearization.function
            lin(np.zeros(lin.nnz_in(0)), np.zeros(lin.nnz_in(1)))
        for f in fs:
            if isinstance(f, Buffered):
                try:
                    f(*(np.zeros_like(a) for a in f.inputs))
                except RuntimeError:  # a failed evaluation at zeros still warmed it
                    pass
        self.build_s += time.perf_counter() - t0

    @property
    def faults(self) -> StreamFaults:
        """The stream's faults so far (rows refused, samples missing, dropouts ...)."""
        return self.stream.faults

    # --- the stream ----------------------------------------------------------------------

    def update(self, sample: Sample) -> TrackState:
        """Take one sample; solve the window if it completed a knot."""
        t0 = time.perf_counter()
        if not self.add(sample):
            return self.state(sample.t)
        state = self.solve(t0, sample.t)
        self.refresh_band()  # after latency_ms: the band follows the estimate
        return state

    def state(self, t: float) -> TrackState:
        """The last published estimate, at time t (no solve)."""
        if self._published is None:
            shape = self.start_shape()
            self._published = TrackState(t, -1, np.full(3, np.nan), shape,
                                         self._c_of(shape), self.phase)
        return replace(self._published, t=t, solved=False, iterations=0, status="",
                       success=True, latency_ms=0.0)

    def start_shape(self) -> np.ndarray:
        """The outline the tracker starts from: the known one (mode P) or the start circle."""
        if self.outline is not None:
            return self.outline.copy()
        return circle_shape(self.problem.estimation.control_points, self.start_radius)

    def add(self, sample: Sample) -> int:
        """Buffer a sample without solving; returns the knots it completed (0 or 1). A row
        that cannot be a sample (a time stamp not after the last, non-finite values) is
        dropped and counted (:attr:`faults`), never raised."""
        iv = self.stream.push(sample.t, sample.probe, sample.contact, sample.normal,
                              sample.in_contact)
        if iv is None:
            return 0
        kn = self.knots
        if len(kn):
            self._turn += _angle_step(kn.normal[-1], iv.normal)
            self._add_interval(iv)
        kn.t.append(iv.t)
        kn.row.append(iv.row)
        kn.contact.append(iv.contact)
        kn.normal.append(iv.normal)
        kn.poses.append(np.full(3, np.nan))
        return 1

    def _add_interval(self, iv: KnotInterval) -> None:
        """The raw steps from the last knot to this one (:mod:`tactile_nlp.online.stream`: the
        batch's time line and preparation); a window with room for them."""
        steps = iv.steps
        assert steps is not None
        if len(steps) > self.k_steps:
            if self.compiled is not None:
                raise TrackerError(
                    f"knot interval ending at t = {iv.t!r} has {len(steps)} raw steps; the "
                    f"compiled window holds {self.k_steps}: export it with more room")
            self.k_steps = max(len(steps), int(np.ceil(1.5 * self.k_steps)))
            self._windows.clear()
            self._shift_functions.clear()
            self._band_functions.clear()
            self._residual_functions.clear()
        self.knots.steps.append(steps)
        self.knots.active.append(iv.motion)
        self.knots.travel.append(iv.travel)

    # --- one update --------------------------------------------------------------------

    def solve(self, t_start: float | None = None, t_now: float | None = None) -> TrackState:
        """Bring the estimate up to the newest knot: one window solve (or a few, if several
        knots are pending), or the batch solve that ends the start-up."""
        t_start = time.perf_counter() if t_start is None else t_start
        n = len(self.knots)
        if n < 2:
            return self.state(self.knots.t[-1] if n else 0.0)
        if self.x is None:
            self._start()
        was = self.phase
        if self.phase == START_UP and self.first == 0 and n > self.W < self.W_start:
            self._grow(n)
        if self.phase == START_UP and self._seen_revolutions() >= \
                self.problem.online.start_revolutions:
            out = self._reinitialise()
        else:
            while True:  # the kept pose must be in the last solution: <= W - 1 knots a solve
                target = min(n - 1, self.first + self.n_valid + self.W - 2)
                out = self._solve_window(target)
                if target == n - 1:
                    break
        self.updates += 1
        state = self._estimate(self.knots.t[-1] if t_now is None else t_now)
        state.solved = True
        state.iterations, state.status, state.success = out.iterations, out.status, out.success
        since = state.knot - self._band[2]
        self._band_due = self._band_due or was != self.phase or since >= (
            max(1, int(BAND_FRACTION * (state.knot + 1))) if self.phase == START_UP
            else BAND_EVERY)
        state.shape_sd_mm, state.pose_sd, state.band_knot = self._band
        state.latency_ms = 1e3 * (time.perf_counter() - t_start)
        self._published = state
        return state

    def refresh_band(self) -> bool:
        """Compute the posterior band of the last published estimate if it is due (see
        BAND_FRACTION) and attach it to that state; True if computed. Called after the
        estimate is published (replay, ``--follow``, :meth:`update`), so that it never
        delays an estimate."""
        if not self._band_due or self._published is None or self.x is None:
            return False
        self._band_due = False
        s = self._published
        self._band = (*self.band(), s.knot)
        s.shape_sd_mm, s.pose_sd, s.band_knot = self._band
        return True

    def band(self) -> tuple[np.ndarray | None, np.ndarray]:
        """The posterior band of the current window solution (see :class:`TrackState`):
        per control point the sd along its worse axis (mm; None: a known outline), and
        the newest knot's pose sd (x mm, y mm, theta rad); inf where nothing informs it.
        :func:`tactile_nlp.online.window_solvers.band_function` at the window's solution,
        its fixed variables (the gauge, a held pose, a known outline) without variance."""
        w = self._window(self.first)[0]
        p = self._parameters(w, self.first)
        if self.W <= BAND_KKT_KNOTS:
            f = self._band_functions.get(id(w))
            if f is None:
                t0 = time.perf_counter()
                f = self._band_functions[id(w)] = Buffered(band_function(w))
                self.build_s += time.perf_counter() - t0
            lbx, ubx = self.bounds(w)
            k = len(z_index(w.nlp.layout, 0, self.outline is None))
            cov = f(self.x, p, (lbx == ubx).astype(float))[0].reshape(k, k, order="F")
        else:  # the start-up's long window: marginalised one knot at a time (numpy)
            if self.first == 0 and self.hold_pose:
                gauge, axes = GAUGE_WEIGHT, (0, 1, 2)
            elif self.first == 0 and self.mode == "PS":
                gauge, axes = GAUGE_WEIGHT, (2,)
            else:
                gauge, axes = None, (2,)
            cov = last_knot_covariance(w.linearization, self.x, p, gauge, axes,
                                       self.outline is None)
        cov = cov * self._fit_scale(w, p)
        var = np.diag(cov).copy()
        var[var > UNINFORMED_VARIANCE] = np.inf
        n = w.nlp.layout.n_points if self.outline is None else 0
        pose_sd = np.sqrt(np.maximum(var[2 * n : 2 * n + 3], 0.0))
        if self.outline is not None:
            return None, pose_sd
        sd = np.empty(n)
        for i in range(n):
            block = cov[np.ix_([i, n + i], [i, n + i])]
            sd[i] = np.inf if not np.isfinite(var[[i, n + i]]).all() else \
                float(np.sqrt(max(np.linalg.eigvalsh(0.5 * (block + block.T)).max(), 0.0)))
        return sd, pose_sd

    def _fit_scale(self, w: Window, p: np.ndarray) -> float:
        """max(1, s^2): the window's residuals over their degrees of freedom (the rows at
        observed knots and the priors', less the free variables the constraints leave).
        The weights as inverse variances claim s^2 = 1; a fit that misses its data by more
        (noise larger than the weights say, or a solution caught in a wrong minimum)
        widens the band by the factor its residuals show; a fit better than its weights
        never narrows it."""
        f = self._residual_functions.get(id(w))
        if f is None:
            f = self._residual_functions[id(w)] = Buffered(w.nlp.residual_function())
        r = f(self.x, p)[0]
        rows = int(np.count_nonzero(np.abs(r) > 0.0))
        lbx, ubx = self.bounds(w)
        dof = rows - (int(np.count_nonzero(lbx < ubx)) - len(w.nlp.lbg))
        return max(1.0, float(r @ r) / max(dof, 1))

    def _grow(self, n: int) -> None:
        """The start-up window grows (doubling, at most ``W_start``) to hold the n knots so
        far: the same solution in the larger layout, the new tail repeating the last pose
        (the arrival cost, on the first knot, is unchanged)."""
        lay = self._window(0)[0].nlp.layout
        shape, poses, _ = lay.unpack_x(self.x)
        glob = lay.global_values(self.x)
        W = self.W
        while W < n and W < self.W_start:
            W = min(2 * W, self.W_start)
        self.W = W
        poses = np.vstack([poses, np.tile(poses[-1], (W - len(poses), 1))])
        self.x = self._window(0)[0].nlp.layout.pack_x(shape, poses, **glob)

    def _seen_revolutions(self) -> float:
        """Revolutions of the probe around the object so far: the knots over the period
        the paper's guess finds in them (its corners or normals), once the contact normal
        has turned by 0.9 of a turn (before, too few knots for a period)."""
        if abs(self._turn) < 0.9 * 2 * np.pi or len(self.knots) < MIN_KNOTS:
            return 0.0
        g = paper_guess(np.asarray(self.knots.contact), np.asarray(self.knots.normal), 3, 1.0)
        return len(self.knots) / g.period

    def _window(self, first: int) -> tuple[Window, WindowSolver]:
        """The window NLP (built once per pattern of intervals with a motion term or cut by
        a gap, and per room for raw steps)."""
        act = self.knots.active[first : first + self.W - 1]
        active = tuple(j for j in range(self.W - 1) if j >= len(act) or act[j])
        cut = tuple(j for j in range(len(act)) if not act[j])
        key = (self.W, active, cut, self.k_steps, self.limit_surface)
        if key not in self._windows:
            est = self.problem.estimation
            n_points = est.control_points if self.outline is None else len(self.outline)
            probe = WindowData(np.arange(self.W), np.zeros((self.W, 2)), np.zeros((self.W, 2)),
                               np.zeros((self.W - 1, self.k_steps, STEP_FIELDS)), active,
                               cut_intervals=cut)
            # the window has no free-space samples nor a size prior: no optional terms
            s = replace(structure_for(self.problem, n_points, probe),
                        limit_surface=self.limit_surface, threads=1, optional_terms=())
            t0 = time.perf_counter()
            w = build_window(s, shape_in_prior=self.outline is None)
            # the compiled library holds the tracking window (W); the start-up's larger
            # growing windows are built here
            functions = None if self.compiled is None or self.W != self.W_track else \
                self.compiled(w)
            self._windows[key] = (w, make_window_solver(w, self.solver_name, self.max_iter,
                                                        est.solver, functions))
            if functions is not None:
                self._shift_functions[id(w)] = Buffered(functions["window_shift"])
            else:  # built with the window, not at its first shift (7 ms in an update)
                try:
                    self._shift_functions[id(w)] = Buffered(shift_function(w))
                except ValueError:  # e.g. hard motion with only K or L: the general path
                    self._shift_functions[id(w)] = False
            if self.W <= BAND_KKT_KNOTS:  # built with the window, not at its first band
                self._band_functions[id(w)] = Buffered(band_function(w))
                self._residual_functions[id(w)] = Buffered(w.nlp.residual_function())
            self.build_s += time.perf_counter() - t0
        return self._windows[key]

    def _start(self) -> None:
        """The start. Mode PS: a provisional circle tangent to the first contact, theta_0
        fixed, the circle held by a weak prior. Mode P: the known outline at the given first
        pose (held there with ``initial_guess.hold_pose``), no prior."""
        est = self.problem.estimation
        if self.outline is not None:
            shape = self.outline.copy()
            pose = np.asarray(est.initial_guess.pose, dtype=float)
        else:
            shape = circle_shape(est.control_points, self.start_radius)
            centre = self.knots.contact[0] - self.start_radius * self.knots.normal[0]
            pose = np.array([centre[0], centre[1], self.theta0])
        self.knots.poses[0] = pose
        c = float(limit_surface_c(shape))
        self.c_bounds = (est.c_bounds_scale[0] * c, est.c_bounds_scale[1] * c)
        lay = self._window(0)[0].nlp.layout
        self.x = lay.pack_x(shape, np.tile(pose, (self.W, 1)), c)
        self.first, self.n_valid = 0, 1
        z = z_index(lay, 0, self.outline is None)
        self.prior = GaussianPrior.none(len(z), self.x[z])
        sigma = self.problem.online.shape_prior_mm
        if sigma is not None and self.outline is None:
            k = 2 * est.control_points
            self.prior.R[np.arange(k), np.arange(k)] = 1.0 / sigma

    def _shift(self, first: int) -> None:
        """Move the window's first knot to ``first``: marginalise the knots that leave."""
        m = first - self.first
        if m <= 0:
            return
        for _ in range(m):  # one knot at a time, all linearised at the same solution
            w, _ = self._window(self.first)
            p = self._parameters(w, self.first)
            gauge = GAUGE_WEIGHT if self.first == 0 and self.mode == "PS" else 0.0
            if self.first == 0 and self.hold_pose:  # the held first pose leaves, once:
                # stiff rows on all three coordinates (the numpy marginalisation)
                self.prior = leaving_prior(w.linearization, self.x, p, 1, GAUGE_WEIGHT,
                                           axes=(0, 1, 2), shape=False)
                self._drop_first(w)
                continue
            shift = self._shift_functions.get(id(w))
            if shift is None:
                try:
                    shift = Buffered(shift_function(w))
                except ValueError:  # e.g. hard motion with only K or L: the general path
                    shift = False
                self._shift_functions[id(w)] = shift
            r, offset = shift(self.x, p, gauge) if shift else (None, None)
            if shift and np.isfinite(r).all() and np.isfinite(offset).all():
                k = len(offset)
                self.prior = GaussianPrior.from_offset(r.reshape(k, k, order="F"), offset)
            else:  # the general path (also if the compiled QR met a non-finite value)
                self.prior = leaving_prior(w.linearization, self.x, p, 1, gauge or None,
                                           shape=self.outline is None)
            self._drop_first(w)

    def _drop_first(self, w: Window) -> None:
        """Move the window's poses one knot on (its prior already the leaving one)."""
        lay = w.nlp.layout
        shape, poses, _ = lay.unpack_x(self.x)
        poses = np.vstack([poses[1:], poses[-1:]])
        self.x = lay.pack_x(shape, poses, **lay.global_values(self.x))
        self.first, self.n_valid = self.first + 1, self.n_valid - 1

    def _solve_window(self, last: int) -> WindowSolve:
        """Solve the window ending at knot ``last`` from the shifted solution, the new
        knots' poses predicted by the motion model."""
        self._shift(max(self.first, last - self.W + 1))
        w, solver = self._window(self.first)
        lay = w.nlp.layout
        shape, poses, _ = lay.unpack_x(self.x)
        glob = lay.global_values(self.x)
        c = glob["c"] if "c" in glob else self._c_of(shape)
        n_valid = last - self.first + 1
        for j in range(self.n_valid, n_valid):
            q = poses[j - 1]
            if self.knots.active[self.first + j - 1]:
                steps = self.knots.steps[self.first + j - 1].ravel()
                q = np.asarray(prediction_function(steps.size // STEP_FIELDS)(
                    q, c, self.mu_c, 0.0, steps)).ravel()  # no probe offset online
            poses[j:] = q
        self.n_valid = n_valid
        x0 = lay.pack_x(shape, poses, **glob)
        out = solver.solve(x0, self._parameters(w, self.first), *self.bounds(w))
        self.x = out.x
        self.cost, self.constraint_violation = out.f, out.constraint_violation
        _, poses, _ = lay.unpack_x(self.x)
        for j in range(n_valid):
            self.knots.poses[self.first + j] = poses[j].copy()
        return out

    def bounds(self, w: Window) -> tuple[np.ndarray, np.ndarray]:
        """lbx, ubx of the window now: theta of knot 0 fixed while it is in the window (the
        gauge; mode P: the known outline fixed, and the first pose where it is held), a free
        c inside its bounds."""
        lay = w.nlp.layout
        lbx, ubx = np.full(lay.n_x, -np.inf), np.full(lay.n_x, np.inf)
        if self.outline is not None:  # mode P: the outline is known
            sl = lay.shape_slice
            lbx[sl] = ubx[sl] = lay.pack_x(self.outline, np.zeros((self.W, 3)),
                                           **lay.global_values(self.x))[sl]
            if self.first == 0 and self.hold_pose:
                i = lay.pose_slice.start
                lbx[i : i + 3] = ubx[i : i + 3] = self.problem.estimation.initial_guess.pose
        elif self.first == 0:
            lbx[lay.pose_slice.start + 2] = ubx[lay.pose_slice.start + 2] = self.theta0
        if lay.free_c:
            i = lay.global_index("c")
            lbx[i], ubx[i] = self.c_bounds
        return lbx, ubx

    def _reinitialise(self) -> WindowSolve:
        """End the start-up: the batch solve of the data so far, marginalised onto the
        last W knots."""
        rows = [r for _, r in self.stream.history]
        log = ContactLog(t=np.array([r.t for r in rows]), probe=np.array([r.probe for r in rows]),
                         contact=np.array([r.contact for r in rows]),
                         normal=np.array([r.normal for r in rows]),
                         in_contact=np.array([r.on for r in rows]))
        t0 = time.perf_counter()
        result = estimate(self.problem, log)
        if self.gated_problem is not None:
            try:
                gated = estimate(self.gated_problem, log)
            except PipelineError:  # the c-free batch solved: it stays the start
                gated = None
            result = result if gated is None else self._gate(result, gated)
        self.limit_surface = "free" if result.nlp.layout.free_c else "shape"
        if not result.solve.success:
            self.start_up_failure = result.failure
        n = len(self.knots)
        if len(result.knots) != n:
            raise TrackerError(f"the batch solve has {len(result.knots)} knots, the tracker {n}")
        self.reinit = result
        self.W = self.W_track  # the tracking window from here on
        x, lay = result.solve.x, result.nlp.layout
        self.theta0 = float(result.poses[0, 2])
        if lay.free_c:
            i = lay.global_index("c")
            self.c_bounds = (float(result.lbx[i]), float(result.ubx[i]))
        first = max(0, n - self.W)
        if first:
            lin = Linearization.of(result.nlp)
            self.prior = leaving_prior(lin, x, result.p, first, GAUGE_WEIGHT)
        else:
            self.prior = GaussianPrior.none(len(z_index(lay, 0)), x[z_index(lay, 0)])
        for j in range(n):
            self.knots.poses[j] = result.poses[j].copy()
        self.first, self.n_valid = first, n - first
        self.stream.history, self.stream.keep_history = [], False
        self.phase = TRACKING
        wlay = self._window(first)[0].nlp.layout
        poses = np.vstack([result.poses[first:], np.tile(result.poses[-1], (self.W - n + first,
                                                                               1))])
        self.x = wlay.pack_x(result.shape, poses, **lay.global_values(x))
        s = result.solve
        self.cost, self.constraint_violation = s.f, s.constraint_violation
        return WindowSolve(self.x, s.f, s.status, s.success, result.total_iterations,
                           time.perf_counter() - t0, s.constraint_violation)

    def _gate(self, free: Estimate, gated: Estimate) -> Estimate:
        """The start-up batch the tracking phase starts from: ``free`` (c free from the
        start, mu_c known: what the window can estimate) unless the batch's physics gate,
        in ``gated`` (the problem's physics staged as `solve` stages them), held c and mu_c
        at their belief and ``gated`` passed its checks (or neither batch did): then
        ``gated``, whose c the window ties to the shape as it does (the free c is the
        model's error pulling it: a noisy probe's log, c 20.2 mm free against the outline's
        23.0, tracked 7.8 deg off the truth with c free and 0.8 with c tied). Where the gate
        frees c or mu_c, ``free``: the window cannot estimate mu_c, and where c is freed the
        gate found the data identify it (on the engine logs and their 2-revolution cuts it
        frees c at the start-up, so nothing changes there). Where the gate held the physics
        but only ``free`` passed its checks, ``free``, with a note saying so."""
        lay = gated.nlp.layout
        held = not lay.free_c and "mu" not in lay.globals
        if not held:
            self.start_up_other = gated
            return free
        d = np.unwrap(free.poses[:, 2]) - np.unwrap(gated.poses[:, 2])
        turn = float(np.degrees(np.max(np.abs(d - d[0]))))
        held_at = (f"the start-up batch: the physics gate held c at the belief "
                   f"({gated.c:.2f} mm, c_scale {self.problem.estimation.physics.c_scale:g} x "
                   f"c(uniform pressure) of the outline) where c free from the start took "
                   f"{free.c:.2f} mm (the two batches' turns up to {turn:.2f} deg apart)")
        if free.solve.success and not gated.solve.success:
            self.start_up_other = gated
            self.start_up_note = (
                f"{held_at}, but that batch failed its checks ({gated.failure}) where the "
                f"c-free one passed: the tracking starts from the c-free batch, c free")
            return free
        self.start_up_other, self.start_up_gated = free, True
        self.start_up_note = f"{held_at}: the tracking window ties c to the shape"
        return gated

    def _parameters(self, w: Window, first: int) -> np.ndarray:
        """p of the window starting at knot ``first``, with the knots received so far."""
        W, kn = self.W, self.knots
        idx = np.minimum(np.arange(first, first + W), len(kn) - 1)
        k = w.structure.steps_per_interval
        steps = np.zeros((W - 1, k, STEP_FIELDS))
        steps[:, :, 2] = 1.0  # padding: no probe displacement, predicts no motion
        travel = np.zeros(W - 1)
        for j, st in enumerate(kn.steps[first : first + W - 1]):
            steps[j, : len(st)] = st
            travel[j] = kn.travel[first + j]
        data = WindowData(idx, np.array([kn.contact[i] for i in idx]),
                          np.array([kn.normal[i] for i in idx]), steps, (), travel=travel,
                          knot_scale=(np.arange(first, first + W) < len(kn)).astype(float))
        est = self.problem.estimation
        values = parameter_values(est.softmin.temperature_mm, self.mu_c, est.robust_scale,
                                  est.physics.c_scale)
        lay = w.nlp.layout
        return lay.pack_p(data, weights_of(est.weights),
                          **{k: v for k, v in values.items() if k in lay.p_fields},
                          arrival_R=self.prior.R.T.ravel(), arrival_offset=self.prior.offset)

    # --- what is published -------------------------------------------------------------

    def _estimate(self, t: float) -> TrackState:
        """The current solution as a state: the newest knot's pose, the shape, c."""
        lay = self._window(self.first)[0].nlp.layout
        shape, poses, c = lay.unpack_x(self.x)
        c = self._c_of(shape) if c is None else c
        last = self.first + self.n_valid - 1
        return TrackState(t, last, poses[self.n_valid - 1].copy(), shape, c, self.phase,
                          window_knots=self.n_valid)

    def _c_of(self, shape: np.ndarray) -> float:
        """The believed c of the shape: ``estimation.physics.c_scale`` x c(uniform
        pressure) (the compiled function of the layout), as the window's limit-surface term
        ties it (c known) and the batch publishes it."""
        if self._c_function is None:
            self._c_function = Buffered(limit_surface_function(len(shape)))
        return self.problem.estimation.physics.c_scale * float(self._c_function(shape)[0][0])

    @property
    def structure(self) -> Structure:
        """The window NLP's structure (motion model, sizes...)."""
        return self._window(self.first)[0].structure

    def knot_poses(self) -> np.ndarray:
        """(T, 3): each knot's pose as last estimated (final once it left the window)."""
        return np.array(self.knots.poses)

    def knot_rows(self) -> np.ndarray:
        """Row of each knot among the samples given to the tracker (the batch's
        ``data.knots`` when the stream is the log)."""
        return np.array(self.knots.row, dtype=int)


def _angle_step(n0: np.ndarray, n1: np.ndarray) -> float:
    """Signed angle (rad) from unit vector n0 to n1, in (-pi, pi]."""
    return float(np.arctan2(n0[0] * n1[1] - n0[1] * n1[0], n0 @ n1))
