"""The Ceres peer: Levenberg-Marquardt in Ceres Solver (through ``pyceres``) on the pipeline's
soft cost, as residual blocks.

The same factors as the GTSAM peer (:mod:`tactile_nlp.bench.peers.factors`): one residual block
per knot (the knot's pose and the shape), one per motion interval between consecutive poses,
one for the shape; parameter blocks hold the shape and each pose's free entries. Each block
is a ``pyceres.CostFunction`` whose ``Evaluate`` is a Python callback into a small CasADi
function: the time inside the callbacks is reported (``callback_s``, of which ``model_s``
inside CasADi).

Options (the best of those tried on the square, results/benchmarks.md): trust region
Levenberg-Marquardt, ``SPARSE_NORMAL_CHOLESKY`` with SuiteSparse (the Schur solvers need
parameter blocks that no residual links, which consecutive poses are not), Jacobi scaling
(Ceres's default), one thread (the callbacks hold Python's lock), function and parameter
tolerances 1e-8 as trf's. G is traced after each iteration by an ``IterationCallback``; its
time is left out of the solve time.
"""

from __future__ import annotations

from functools import cache
from typing import Any

from tactile_nlp.base import clock
from tactile_nlp.bench.peers.base import (
    GTrace,
    PeerStage,
    StagedPeer,
    finish_stage,
    stage_setup,
)
from tactile_nlp.bench.peers.factors import FactorModel


class CeresLevenbergMarquardt(StagedPeer):
    """The peer: ``pyceres.solve`` with Levenberg-Marquardt."""

    name = "ceres"

    def __init__(self, centroid_weight: float = 1e6, max_iterations: int = 200,
                 tolerance: float = 1e-8) -> None:
        self.centroid_weight = centroid_weight
        self.max_iterations = max_iterations
        self.tolerance = tolerance

    def options(self) -> Any:
        import pyceres

        o = pyceres.SolverOptions()
        o.minimizer_type = pyceres.MinimizerType.TRUST_REGION
        o.trust_region_strategy_type = pyceres.TrustRegionStrategyType.LEVENBERG_MARQUARDT
        o.linear_solver_type = pyceres.LinearSolverType.SPARSE_NORMAL_CHOLESKY
        o.sparse_linear_algebra_library_type = (
            pyceres.SparseLinearAlgebraLibraryType.SUITE_SPARSE)
        o.max_num_iterations = self.max_iterations
        o.function_tolerance = self.tolerance
        o.parameter_tolerance = self.tolerance
        o.num_threads = 1
        o.logging_type = pyceres.LoggingType.SILENT
        o.update_state_every_iteration = True  # the trace reads the parameter blocks
        return o

    def solve_stage(self, problem: Any, log: Any, truth: Any, warm: Any) -> tuple[PeerStage, Any]:
        """One Ceres solve of the problem's soft cost (from ``warm`` if given, else the guess)."""
        import pyceres

        s = stage_setup(problem, log, truth, warm)
        t1 = clock.now()
        model = FactorModel(s.nlp, s.x0, s.p, s.free, self.centroid_weight)
        blocks = model.values_of(s.x0)  # Ceres updates these arrays in place
        timer = {"callback_s": 0.0}
        costs = [_Cost(model, f, [len(blocks[v]) for v in f.variables], timer)
                 for f in model.factors]
        ceres_problem = pyceres.Problem()
        for f, cost in zip(model.factors, costs):
            ceres_problem.add_residual_block(cost, None, [blocks[v] for v in f.variables])
        t_build = clock.now() - t1

        trace = GTrace(s.G_of_x)
        options = self.options()
        options.callbacks = [_Trace(lambda: trace.record(model.x_of(s.x0, blocks)))]
        summary = pyceres.SolverSummary()
        trace.start()
        pyceres.solve(options, ceres_problem, summary)
        solve_s = trace.elapsed()
        ok = summary.termination_type == pyceres.TerminationType.CONVERGENCE
        iterations = summary.num_successful_steps + summary.num_unsuccessful_steps
        stage = finish_stage(
            s, model.x_of(s.x0, blocks), t_build, solve_s,
            evaluations=int(summary.num_residual_evaluations),
            jacobian_evaluations=int(summary.num_jacobian_evaluations), iterations=iterations,
            callback_s=timer["callback_s"], model_s=model.model_s,
            status=f"ceres {summary.termination_type.name}: {summary.message}", success=ok,
            trace=trace.points)
        _ = costs  # the cost functions live as long as the problem that holds them
        return stage, s.est


@cache
def _cost_class() -> type:
    import pyceres

    class Cost(pyceres.CostFunction):
        """One residual block: a factor of the model, evaluated in a Python callback."""

        def __init__(self, model: FactorModel, factor: Any, sizes: list[int],
                     timer: dict[str, float]) -> None:
            super().__init__()
            self.model, self.factor, self.timer = model, factor, timer
            self.set_num_residuals(model.kinds[factor.kind].rows)
            self.set_parameter_block_sizes(sizes)

        def Evaluate(self, parameters: Any, residuals: Any, jacobians: Any) -> bool:  # noqa: N802
            t0 = clock.now()
            want = jacobians is not None
            r, J = self.model.evaluate(self.factor, list(parameters), want)
            residuals[:] = r
            if want:
                for out, block in zip(jacobians, J):
                    if out is not None:
                        out[:] = block.ravel()  # row-major, as Ceres stores it
            self.timer["callback_s"] += clock.now() - t0
            return True

    return Cost


@cache
def _trace_class() -> type:
    import pyceres

    class Trace(pyceres.IterationCallback):
        """Records G after each iteration (the parameter blocks hold the iterate)."""

        def __init__(self, record: Any) -> None:
            super().__init__()
            self.record = record

        def __call__(self, summary: Any) -> Any:
            self.record()
            return pyceres.CallbackReturnType.SOLVER_CONTINUE

    return Trace


def _Cost(*args: Any) -> Any:  # noqa: N802 (a class made on demand: pyceres is optional)
    return _cost_class()(*args)


def _Trace(*args: Any) -> Any:  # noqa: N802
    return _trace_class()(*args)
