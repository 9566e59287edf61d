"""The peers' common parts: the result records, the stage set-up from the pipeline's NLP,
the G trace and the registry (:func:`get_peer`)."""

from __future__ import annotations

import importlib
import importlib.util
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any, Protocol

import numpy as np

from tactile_nlp.base import clock


@dataclass
class PeerStage:
    """One solve of a peer (a coarse stage, or the final solve)."""

    n_knots: int
    n_points: int
    symbolic_s: float  # the pipeline's symbolic NLP construction (as in IPOPT's build)
    build_s: float  # symbolic_s plus the peer's own set-up of functions and structures
    solve_s: float  # the optimiser's wall time (without the G trace's own evaluations)
    evaluations: int  # residual (cost) evaluations
    jacobian_evaluations: int
    callback_s: float  # wall time inside the residual and Jacobian callbacks (in solve_s)
    G_mm: float | None  # the paper's metric at the answer (None without truth)
    G_initial_mm: float | None  # G of the start
    cost: float  # the pipeline's cost at the answer (sum of squared residuals)
    constraint_violation: float  # max |g| of the pipeline's constraints at the answer
    status: str
    success: bool
    shape: np.ndarray  # (N, 2) control points, object frame, mm
    poses: np.ndarray  # (T, 3) poses at the knots, mm and rad
    model_s: float = 0.0  # of callback_s: inside the CasADi evaluations of the model
    # (seconds into this stage's solve, G in mm) after each iteration; empty without truth
    trace: list[tuple[float, float]] = field(default_factory=list)
    iterations: int = 0  # the optimiser's iterations (trf: Jacobian evaluations)


@dataclass
class PeerResult:
    """A peer's whole solve: its stages, coarse first, the last the answer."""

    stages: list[PeerStage]
    wall_s: float  # from the first stage's set-up to the last stage's answer
    extra: dict[str, Any] = field(default_factory=dict)  # peer-specific figures

    @property
    def last(self) -> PeerStage:
        return self.stages[-1]

    def total(self, name: str) -> float:
        """A stage figure summed over the stages: ``build_s``, ``solve_s``, ``evaluations``,
        ``jacobian_evaluations``, ``callback_s`` or ``model_s``."""
        return sum(getattr(s, name) for s in self.stages)

    def time_to_G(self, threshold_mm: float) -> float | None:  # noqa: N802 (the paper's G)
        """Seconds from the start (earlier stages' build and solve, the last stage's build,
        then its solve) until an iterate of the last stage first has G <= threshold; None
        if none does (the start of the last stage counts as its iterate 0)."""
        before = sum(s.build_s + s.solve_s for s in self.stages[:-1]) + self.last.build_s
        if self.last.G_initial_mm is not None and self.last.G_initial_mm <= threshold_mm:
            return before
        for t, g in self.last.trace:
            if g <= threshold_mm:
                return before + t
        return None


class Peer(Protocol):
    """What a peer offers: a name and a solve of the problem on a log."""

    name: str

    def solve(self, problem: Any, log: Any, truth: Any, start: Any = None) -> PeerResult:
        """Solve ``problem`` on ``log``; G against ``truth`` (None: unknown). ``start``: an
        estimate to start from (None: the problem's initial guess)."""
        ...


class GTrace:
    """G after each iteration, timed on the optimiser's clock: the time spent computing G
    is kept apart (``paused_s``) and left out of the recorded times."""

    def __init__(self, G_of_x: Callable[[np.ndarray], float] | None) -> None:  # noqa: N803
        self.G_of_x = G_of_x
        self.points: list[tuple[float, float]] = []
        self.paused_s = 0.0
        self.t0 = clock.now()

    def start(self) -> None:
        self.t0 = clock.now()
        self.paused_s = 0.0

    def record(self, x: np.ndarray) -> None:
        if self.G_of_x is None:
            return
        t = clock.now()
        self.points.append((t - self.t0 - self.paused_s, float(self.G_of_x(x))))
        self.paused_s += clock.now() - t

    def elapsed(self) -> float:
        """Optimiser seconds since ``start`` (G evaluations left out)."""
        return clock.now() - self.t0 - self.paused_s


@dataclass
class StageSetup:
    """What one peer stage starts from: the pipeline's NLP (soft cost) and start."""

    est: Any  # the pipeline's Estimate of the set-up (one unused IPOPT iteration)
    nlp: Any
    x0: np.ndarray
    p: np.ndarray
    free: np.ndarray  # indices of the free variables (lbx < ubx)
    G_of_x: Callable[[np.ndarray], float] | None  # G of a whole variable vector


class _NoSolve:
    """A stand-in for IPOPT that returns its start (the lazy set-up solves nothing)."""

    def __init__(self, n_g: int) -> None:
        self.n_g = n_g

    def __call__(self, **kw: Any) -> dict[str, Any]:
        return {"x": kw["x0"], "f": 0.0, "g": np.zeros(self.n_g)}

    def stats(self) -> dict[str, Any]:
        return {"return_status": "Solve_Succeeded", "iter_count": 0}


def stage_setup(problem: Any, log: Any, truth: Any, warm: Any,
                lazy: bool = False) -> StageSetup:
    """The pipeline's soft NLP and start for one stage (from ``warm`` if given, else the
    problem's guess): one IPOPT iteration, unused, and no stages of its own.

    ``lazy``: the NLP's symbolic graph is not built (the pipeline's lazy NLP, which knows the
    layout, terms and row blocks) and nothing is solved: for a peer that evaluates the terms
    itself, so that its build is not charged with IPOPT's (``est.build_s`` is then only the
    lazy NLP's set-up)."""
    from tactile_nlp.estimate.metrics import G_metric
    from tactile_nlp.estimate.pipeline import estimate
    from tactile_nlp.estimate.stages import with_estimation

    e = problem.estimation
    solver = replace(e.solver, max_iter=1, method="structured") if lazy else replace(
        e.solver, max_iter=1)
    setup = with_estimation(problem, motion="soft", recover=False,
                            uncertainty=replace(e.uncertainty, enabled=False),
                            continuation=replace(e.continuation, enabled=False),
                            solver=solver)
    factory = (lambda nlp, _: _NoSolve(len(nlp.lbg))) if lazy else None
    est = estimate(setup, log, truth, warm=warm, solver_factory=factory)
    free = np.flatnonzero(est.lbx != est.ubx)
    G_of_x = None  # noqa: N806
    if truth is not None:
        true_poses = truth.poses[est.knots]
        lay = est.nlp.layout

        def G_of_x(x: np.ndarray) -> float:  # noqa: N802
            shape, poses, _ = lay.unpack_x(x)
            return float(G_metric(shape, poses, truth.vertices, true_poses))

    return StageSetup(est, est.nlp, est.x0, est.p, free, G_of_x)


def nlp_g(nlp: Any, x: np.ndarray, p: np.ndarray) -> np.ndarray:
    """The NLP's constraint vector at x (for a peer's violation)."""
    import casadi as ca

    return np.asarray(ca.Function("g", [nlp.x, nlp.p], [nlp.g])(x, p)).ravel()


def nlp_cost(nlp: Any, x: np.ndarray, p: np.ndarray) -> float:
    """The pipeline's cost (sum of squared weighted residuals) at x."""
    import casadi as ca

    return float(ca.Function("f", [nlp.x, nlp.p], [nlp.f])(x, p))


class StagedPeer:
    """A peer that runs the pipeline's stages: where the pipeline would solve a coarse
    stage first (``estimation.continuation``), the peer solves it too, from the paper's
    guess, and starts the requested solve from its answer (interpolated to the knots)."""

    name = "peer"

    def solve(self, problem: Any, log: Any, truth: Any, start: Any = None) -> PeerResult:
        """Solve the problem's soft cost (a coarse stage first where the pipeline has one;
        none from a given ``start``, as in the pipeline)."""
        from tactile_nlp.config.coarse import coarse_stage_of
        from tactile_nlp.estimate.stages import with_estimation

        coarse = None if start is not None else coarse_stage_of(problem, len(log))
        t0 = clock.now()
        stages = []
        warm = start
        if coarse is not None:
            small = with_estimation(problem, subsample=coarse.subsample,
                                    control_points=coarse.n_points)
            first, est = self.solve_stage(small, log, truth, None)
            stages.append(first)
            warm = replace(est, shape=first.shape, poses=first.poses)
        last, _ = self.solve_stage(problem, log, truth, warm)
        stages.append(last)
        return PeerResult(stages, clock.now() - t0)

    def solve_stage(self, problem: Any, log: Any, truth: Any, warm: Any) -> tuple[PeerStage, Any]:
        """One solve; returns the stage and the pipeline's estimate it started from."""
        raise NotImplementedError


def finish_stage(s: StageSetup, x: np.ndarray, build_s: float, solve_s: float,
                 **figures: Any) -> PeerStage:
    """The stage record of a peer's answer ``x`` (a whole variable vector): G, the
    pipeline's cost and constraint violation there; ``figures``: the other fields."""
    shape, poses, _ = s.nlp.layout.unpack_x(x)
    return PeerStage(
        n_knots=int(len(s.est.knots)), n_points=int(len(shape)), symbolic_s=s.est.build_s,
        build_s=s.est.build_s + build_s, solve_s=solve_s,
        G_mm=None if s.G_of_x is None else s.G_of_x(x),
        G_initial_mm=s.est.metrics_initial.get("G_mm"), cost=nlp_cost(s.nlp, x, s.p),
        constraint_violation=float(np.max(np.abs(nlp_g(s.nlp, x, s.p)))),
        shape=shape, poses=poses, **figures)


# name -> (module, class, the optional library it needs): loaded on demand, so that a peer's
# library (scipy, gtsam, pyceres) is imported only when that peer runs
PEERS: dict[str, tuple[str, str, str]] = {
    "trf": ("tactile_nlp.bench.peers.trf", "TrustRegionReflective", "scipy"),
    "gtsam": ("tactile_nlp.bench.peers.gtsam_lm", "GtsamLevenbergMarquardt", "gtsam"),
    "ceres": ("tactile_nlp.bench.peers.ceres_lm", "CeresLevenbergMarquardt", "pyceres"),
    "ceres_c": ("tactile_nlp.bench.peers.ceres_native", "CeresNative", "casadi"),
    "gtsam_c": ("tactile_nlp.bench.peers.gtsam_batched", "GtsamBatched", "gtsam"),
    "symforce": ("tactile_nlp.bench.peers.symforce_lm", "SymforceLevenbergMarquardt", "symforce"),
}


# a native peer: the function of its module that says why its C++ driver cannot be built
NATIVE: dict[str, str] = {"ceres_c": "unavailable"}


def missing_library(name: str) -> str | None:
    """Why peer ``name`` cannot run here (its library is not installed), or None."""
    if name not in PEERS:
        raise ValueError(f"unknown peer {name!r}; known: {', '.join(PEERS)}")
    lib = PEERS[name][2]
    if importlib.util.find_spec(lib) is None:
        return (f"peer {name} needs the Python package {lib!r}, which is not installed "
                f'(pip install -e ".[peers]" in the repository)')
    native = NATIVE.get(name)
    if native is not None:
        return getattr(importlib.import_module(PEERS[name][0]), native)()
    return None


def get_peer(name: str, **options: Any) -> Peer:
    """The peer called ``name`` (a key of :data:`PEERS`), made with ``options``."""
    if name not in PEERS:
        raise ValueError(f"unknown peer {name!r}; known: {', '.join(PEERS)}")
    why = missing_library(name)
    if why is not None:
        raise ImportError(why)
    module, cls, _ = PEERS[name]
    return getattr(importlib.import_module(module), cls)(**options)
