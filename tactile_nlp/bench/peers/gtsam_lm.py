"""The GTSAM peer: Levenberg-Marquardt on a GTSAM factor graph (the library of Tactile SLAM
systems) of the pipeline's soft cost.

The graph is what a GTSAM user would write for this problem
(:mod:`tactile_nlp.bench.peers.factors`):
one ``CustomFactor`` per knot (observation: the knot's pose and the shape), one per motion
interval between consecutive poses (the motion model's gap, as an odometry factor sits),
and one for the shape (spacing, centroid gauge); vector variables (the shape, each pose's
free entries); unit noise models, since the residuals are already weighted by sqrt(alpha),
so that GTSAM minimises the same sum of squares as trf and IPOPT soft. The factors are
Python callbacks that evaluate their rows through small CasADi functions: the time inside
them is reported (``callback_s``, of which ``model_s`` inside CasADi), since a C++ factor
would not pay the Python part.

Options (the defaults are the best of those tried on the square, results/benchmarks.md):
``LevenbergMarquardtParams.CeresDefaults()`` (diagonal damping: the variables are mm and
radians of very different scales), COLAMD ordering, multifrontal Cholesky; the stop is
GTSAM's ``checkConvergence`` with relative and absolute error tolerances of 1e-8, as
trf's ``ftol``. G is traced after each iteration, outside the timed part.

``driver``: ``"python"`` (default) runs GTSAM's Levenberg-Marquardt iteration
(LevenbergMarquardtOptimizer::iterate and its lambda policy, ported line by line: linearise
the graph, damp it with the Hessian diagonal, eliminate, retract, evaluate) from Python, on
GTSAM's own linearisation, elimination and retraction; ``"gtsam"`` calls
``LevenbergMarquardtOptimizer.iterate`` itself. Why the port: inside GTSAM's optimiser the
Values a CustomFactor receives are a C++ object that pybind11 copies into Python for every
factor call, so each call costs time in proportion to the number of variables and an
iteration grows as their square (2,000 one-variable factors: 1.9 s an iteration, against
25 ms for the same linearisation called from Python on a Values object Python owns, which
pybind11 passes without a copy). With plain damping the port takes GTSAM's steps exactly;
with diagonal damping the first ones, after which GTSAM 4.3's optimiser (which damps inside
its own in-place multifrontal solver) takes slightly different lambdas, to the same cost
(tests/peers/test_gtsam.py).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from tactile_nlp.base import clock
from tactile_nlp.bench.peers.base import (
    GTrace,
    PeerStage,
    StagedPeer,
    finish_stage,
    stage_setup,
)
from tactile_nlp.bench.peers.factors import FactorModel


class GtsamLevenbergMarquardt(StagedPeer):
    """The peer: GTSAM's ``LevenbergMarquardtOptimizer`` on the factor graph."""

    name = "gtsam"

    def __init__(self, centroid_weight: float = 1e6, max_iterations: int = 200,
                 relative_error_tol: float = 1e-8, ordering: str = "COLAMD",
                 ceres_defaults: bool = True, driver: str = "python") -> None:
        if driver not in ("python", "gtsam"):
            raise ValueError(f"driver must be 'python' or 'gtsam', got {driver!r}")
        self.driver = driver
        self.centroid_weight = centroid_weight
        self.max_iterations = max_iterations
        self.relative_error_tol = relative_error_tol
        self.ordering = ordering
        self.ceres_defaults = ceres_defaults

    def params(self) -> Any:
        import gtsam

        lm = gtsam.LevenbergMarquardtParams
        params = lm.CeresDefaults() if self.ceres_defaults else lm()
        params.setMaxIterations(self.max_iterations)
        params.setRelativeErrorTol(self.relative_error_tol)
        params.setAbsoluteErrorTol(self.relative_error_tol)
        params.setOrderingType(self.ordering)
        return params

    def solve_stage(self, problem: Any, log: Any, truth: Any, warm: Any) -> tuple[PeerStage, Any]:
        """One LM solve of the problem's soft cost (from ``warm`` if given, else the guess)."""
        import gtsam

        s = stage_setup(problem, log, truth, warm)
        t1 = clock.now()
        model = FactorModel(s.nlp, s.x0, s.p, s.free, self.centroid_weight)
        timer = {"callback_s": 0.0}
        diagonal = [np.zeros(len(v)) for v in model.variables]  # diag(J^T J), per variable
        graph = gtsam.NonlinearFactorGraph()
        for f in model.factors:
            noise = gtsam.noiseModel.Unit.Create(model.kinds[f.kind].rows)
            graph.add(gtsam.CustomFactor(noise, list(f.variables),
                                         _error(model, f, timer, diagonal)))
        values = gtsam.Values()
        for v, x in enumerate(model.values_of(s.x0)):
            values.insert(v, x)
        t_build = clock.now() - t1

        def x_of(vals: Any) -> np.ndarray:
            return model.x_of(s.x0, [vals.atVector(v) for v in range(len(model.variables))])

        trace = GTrace(s.G_of_x)
        trace.start()
        params = self.params()
        if self.driver == "gtsam":
            optimizer = gtsam.LevenbergMarquardtOptimizer(graph, values, params)
        else:
            optimizer = PortedLevenbergMarquardt(graph, values, params, diagonal)
        error = optimizer.error()
        converged, iterations = False, 0
        for _ in range(self.max_iterations):
            optimizer.iterate()
            iterations += 1
            new_error = optimizer.error()
            trace.record(x_of(optimizer.values()))
            converged = gtsam.checkConvergence(self.relative_error_tol, self.relative_error_tol,
                                               0.0, error, new_error)
            error = new_error
            if converged or getattr(optimizer, "gave_up", False):
                break
        solve_s = trace.elapsed()
        x = x_of(optimizer.values())
        status = (f"gtsam LM converged after {iterations} iterations" if converged else
                  f"gtsam LM stopped at the iteration limit ({iterations})")
        stage = finish_stage(
            s, x, t_build, solve_s, evaluations=model.calls["r"] // max(len(model.factors), 1),
            jacobian_evaluations=model.calls["rj"] // max(len(model.factors), 1),
            iterations=iterations, callback_s=timer["callback_s"], model_s=model.model_s,
            status=status, success=converged, trace=trace.points)
        return stage, s.est


def _error(model: FactorModel, f: Any, timer: dict[str, float],
           diagonal: list[np.ndarray]) -> Any:
    """The CustomFactor error function of factor ``f``: its Jacobians into H when asked,
    their squared columns added to ``diagonal`` (the Hessian diagonal GTSAM's diagonal
    damping uses, which its Python interface does not offer)."""
    keys = list(f.variables)

    def error(_: Any, values: Any, H: Any) -> np.ndarray:  # noqa: N803 (GTSAM's name)
        t0 = clock.now()
        r, J = model.evaluate(f, [values.atVector(k) for k in keys], H is not None)
        if H is not None:
            for i, block in enumerate(J):
                H[i] = block
                diagonal[keys[i]] += np.einsum("ij,ij->j", block, block)
        timer["callback_s"] += clock.now() - t0
        return r

    return error


# GTSAM's defaults for what its Python parameters do not expose (LevenbergMarquardtParams.h)
MIN_DIAGONAL, MAX_DIAGONAL, MIN_MODEL_FIDELITY = 1e-6, 1e32, 1e-3


class PortedLevenbergMarquardt:
    """GTSAM's LevenbergMarquardtOptimizer::iterate, driven from Python (see the module
    docstring): the same damped system (a prior per variable, diag sqrt(lambda) sqrt(diag
    H) clamped to [MIN_DIAGONAL, MAX_DIAGONAL], or sqrt(lambda) I without diagonal
    damping), the same step test (model fidelity above MIN_MODEL_FIDELITY) and the same
    lambda policy (LevenbergMarquardtState), on GTSAM's linearisation, multifrontal
    elimination in the given ordering, retraction and error."""

    def __init__(self, graph: Any, values: Any, params: Any,
                 diagonal: list[np.ndarray]) -> None:
        import gtsam

        self.gtsam, self.graph, self.params = gtsam, graph, params
        self.diagonal = diagonal  # filled by the factors while the graph is linearised
        self._values = values
        self._error = graph.error(values)
        self.lam = params.getlambdaInitial()
        self.factor = params.getlambdaFactor()
        self.ordering = gtsam.Ordering.ColamdNonlinearFactorGraph(graph) \
            if params.getOrderingType() == "COLAMD" \
            else gtsam.Ordering.MetisNonlinearFactorGraph(graph)
        self.keys = list(values.keys())
        self.gave_up = False

    def values(self) -> Any:
        return self._values

    def error(self) -> float:
        return self._error

    def _damped(self, linear: Any, sqrt_diag: dict[int, np.ndarray]) -> Any:
        g = self.gtsam
        damped = linear.clone()
        root = np.sqrt(self.lam)
        for k in self.keys:
            d = sqrt_diag[k]
            damped.push_back(g.JacobianFactor(k, np.diag(root * d), np.zeros(len(d)),
                                              g.noiseModel.Unit.Create(len(d))))
        return damped

    def iterate(self) -> None:
        """One outer iteration: linearise once, try lambdas until a step is taken (or the
        cost change is too small to go on, or lambda reaches its upper bound)."""
        p = self.params
        for d in self.diagonal:
            d[:] = 0.0
        linear = self.graph.linearize(self._values)
        if p.getDiagonalDamping():
            sqrt_diag = {k: np.sqrt(np.clip(self.diagonal[k], MIN_DIAGONAL, MAX_DIAGONAL))
                         for k in self.keys}
        else:
            sqrt_diag = {k: np.ones(len(self._values.atVector(k))) for k in self.keys}
        while True:
            delta = self._damped(linear, sqrt_diag).optimize(self.ordering)
            old_lin = self._error  # Gaussian noise models: the linearised error at delta = 0
            lin_change = old_lin - linear.error(delta)
            taken, stop = False, False
            if lin_change >= 0:
                new_values = self._values.retract(delta)
                new_error = self.graph.error(new_values)
                change = self._error - new_error
                if lin_change > np.finfo(float).eps * old_lin:
                    fidelity = change / lin_change
                    taken = fidelity > MIN_MODEL_FIDELITY
                stop = abs(change) < p.getRelativeErrorTol() * self._error
            if taken:
                if p.getUseFixedLambdaFactor():
                    self.lam /= self.factor
                else:
                    self.lam *= max(1.0 / 3.0, 1.0 - (2.0 * fidelity - 1.0) ** 3)
                    self.factor *= 2.0
                self.lam = max(p.getlambdaLowerBound(), self.lam)
                self._values, self._error = new_values, new_error
                return
            if stop:
                return
            self.lam *= self.factor
            if not p.getUseFixedLambdaFactor():
                self.factor *= 2.0
            if self.lam >= p.getlambdaUpperBound():
                self.gave_up = True
                return
