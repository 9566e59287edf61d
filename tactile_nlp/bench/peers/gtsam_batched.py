"""The GTSAM peer in its fastest fair form here: GTSAM's Levenberg-Marquardt steps on a
linear factor graph whose factors come from one compiled, batched evaluation per
linearisation.

The problem, the factors, the damping and the steps are the GTSAM peer's
(:mod:`tactile_nlp.bench.peers.gtsam_lm`: its port of GTSAM's LM iteration, diagonal
damping, COLAMD, multifrontal elimination, GTSAM's convergence test). What changes is where
the residuals come from: instead of a Python ``CustomFactor`` per factor, each factor kind's
residual-and-Jacobian function (the same expanded SX function, generated as C and compiled,
:mod:`tactile_nlp.bench.peers.native`) is mapped over all factors of the kind and called
once per linearisation, and the error of a trial point once per kind likewise. GTSAM's
Python interface still needs one ``JacobianFactor`` per factor, so the linear graph is
built in Python from the batched blocks: that, not the model, is the Python left in the loop
(``extra['graph_s']``). Why not C++ as for Ceres: the gtsam wheel ships no headers, Debian
has no GTSAM package, and GTSAM from source needs Boost and a long build.

Times on the bench's clock: ``callback_s`` the batched evaluations plus the linear graph's
construction, ``model_s`` the compiled calls alone.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from tactile_nlp.base import clock
from tactile_nlp.bench.peers.base import GTrace, PeerStage, finish_stage, stage_setup
from tactile_nlp.bench.peers.factors import FactorModel
from tactile_nlp.bench.peers.gtsam_lm import GtsamLevenbergMarquardt, PortedLevenbergMarquardt
from tactile_nlp.bench.peers.native import NativeUnavailable, dense
from tactile_nlp.nlp import compiled


class _BatchedKind:
    """One kind's factors: their small x and p as arrays, the compiled functions mapped over
    them, and where each variable's entries go."""

    def __init__(self, model: FactorModel, table: Any, kd: Any) -> None:
        n = len(table.rows)
        self.n, self.rows, self.cols = n, kd.rows, kd.n_cols
        self.X = np.ascontiguousarray(kd.x_template[table.rows])  # (n, nx)
        self.P = np.ascontiguousarray(kd.params[table.rows])
        counts, self.pair_var, pos, col = table.pairs()
        self.counts = counts
        var_x = np.concatenate(model.variables)
        var_offset = np.concatenate([[0], np.cumsum([len(v) for v in model.variables])[:-1]])
        lengths = np.array([len(model.variables[v]) for v in self.pair_var], dtype=int)
        rank = np.arange(lengths.sum()) - np.repeat(np.cumsum(lengths) - lengths, lengths)
        self.gather_x = var_x[np.repeat(var_offset[self.pair_var], lengths) + rank]
        self.gather_row = np.repeat(np.repeat(np.arange(n), counts), lengths)
        self.gather_pos = pos
        self.pair_cols = np.split(col, np.cumsum(lengths)[:-1])
        self.pair_first = np.concatenate([[0], np.cumsum(counts)[:-1]])
        self.f_r = _mapped(dense(kd.function), n)
        self.f_rj = _mapped(dense(kd.jac_function), n)

    def load(self, x: np.ndarray) -> None:
        self.X[self.gather_row, self.gather_pos] = x[self.gather_x]

    def residuals(self, x: np.ndarray) -> np.ndarray:
        self.load(x)
        return _call(self.f_r, self.X, self.P, [self.rows * self.n])[0].reshape(self.n,
                                                                                self.rows)

    def jacobians(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(n, rows) residuals and (n, rows, cols) Jacobians."""
        self.load(x)
        r, j = _call(self.f_rj, self.X, self.P,
                     [self.rows * self.n, self.rows * self.cols * self.n])
        return (r.reshape(self.n, self.rows),
                j.reshape(self.n, self.cols, self.rows).transpose(0, 2, 1))


def _mapped(f: ca.Function, n: int) -> ca.Function:
    lib = compiled.library(f)
    if lib is None:
        raise NativeUnavailable(f"could not compile {f.name()} to C (no C compiler?)")
    return ca.external(f.name(), str(lib)).map(n, "serial")


_KEEP: list[Any] = []


def _call(f: ca.Function, X: np.ndarray, P: np.ndarray, sizes: list[int]  # noqa: N803
          ) -> list[np.ndarray]:
    """``f`` mapped over the rows of X and P (each row an item's input: column-major
    (n_x, n) is row-major (n, n_x)), through CasADi's buffer interface."""
    buf, trigger = f.buffer()
    buf.set_arg(0, memoryview(X.reshape(-1)))
    buf.set_arg(1, memoryview(P.reshape(-1)))
    outs = [np.empty(s) for s in sizes]
    for i, o in enumerate(outs):
        buf.set_res(i, memoryview(o))
    trigger()
    _KEEP[:] = [buf]
    return outs


class BatchedGraph:
    """What :class:`PortedLevenbergMarquardt` asks of a nonlinear graph (``linearize``,
    ``error``), from batched compiled evaluations; fills ``diagonal`` (diag J^T J per
    variable) as the graph's factors do in the GTSAM peer."""

    def __init__(self, model: FactorModel, diagonal: list[np.ndarray], x0: np.ndarray) -> None:
        import gtsam

        self.gtsam = gtsam
        self.x0 = x0  # the fixed entries
        self.kinds = [_BatchedKind(model, t, model.kinds[t.kind]) for t in model.tables
                      if len(t.rows)]
        self.noise = {}
        for b in self.kinds:
            if int(b.counts.max()) > 3:
                raise ValueError("gtsam_c: a factor of more than 3 variables (GTSAM's Python "
                                 "JacobianFactor takes at most 3)")
            self.noise[b.rows] = gtsam.noiseModel.Unit.Create(b.rows)
        self.model = model
        self.diagonal = diagonal
        self.offsets = np.concatenate([[0], np.cumsum([len(v) for v in model.variables])])
        self.model_s = 0.0
        self.graph_s = 0.0
        self.linearizations = 0
        self.errors = 0

    def x_of(self, values: Any) -> np.ndarray:
        x = np.zeros(self.offsets[-1])
        for v in range(len(self.model.variables)):
            x[self.offsets[v]:self.offsets[v + 1]] = values.atVector(v)
        return self.model.x_of(self.x0, np.split(x, self.offsets[1:-1]))

    def error(self, values: Any) -> float:
        x = self.x_of(values)
        t0 = clock.now()
        e = 0.5 * sum(float(np.sum(b.residuals(x) ** 2)) for b in self.kinds)
        self.model_s += clock.now() - t0
        self.errors += 1
        return e

    def ordering(self, colamd: bool) -> Any:
        """COLAMD (or METIS) on the factors' keys."""
        g = self.gtsam
        sym = g.SymbolicFactorGraph()
        for b in self.kinds:
            for k in range(b.n):
                keys = b.pair_var[b.pair_first[k]:b.pair_first[k] + b.counts[k]].tolist()
                sym.push_back(g.SymbolicFactor(*keys))
        return (g.Ordering.ColamdSymbolicFactorGraph(sym) if colamd
                else g.Ordering.MetisSymbolicFactorGraph(sym))

    def linearize(self, values: Any) -> Any:
        g = self.gtsam
        x = self.x_of(values)
        t0 = clock.now()
        blocks = [b.jacobians(x) for b in self.kinds]
        t1 = clock.now()
        self.model_s += t1 - t0
        graph = g.GaussianFactorGraph()
        JF = g.JacobianFactor  # noqa: N806
        for b, (r, J) in zip(self.kinds, blocks):
            noise = self.noise[b.rows]
            neg = -r
            for k in range(b.n):
                first, cnt = b.pair_first[k], b.counts[k]
                args: list[Any] = []
                for j in range(first, first + cnt):
                    v = int(b.pair_var[j])
                    A = J[k][:, b.pair_cols[j]]  # noqa: N806
                    self.diagonal[v] += np.einsum("ij,ij->j", A, A)
                    args += [v, A]
                graph.push_back(JF(*args, neg[k], noise))
        self.graph_s += clock.now() - t1
        self.linearizations += 1
        return graph


class _Ported(PortedLevenbergMarquardt):
    """The GTSAM peer's LM port with the ordering from the batched graph's keys."""

    def __init__(self, graph: BatchedGraph, values: Any, params: Any,
                 diagonal: list[np.ndarray]) -> None:
        import gtsam

        self.gtsam, self.graph, self.params = gtsam, graph, params
        self.diagonal = diagonal
        self._values = values
        self._error = graph.error(values)
        self.lam = params.getlambdaInitial()
        self.factor = params.getlambdaFactor()
        self.ordering = graph.ordering(params.getOrderingType() == "COLAMD")
        self.keys = list(values.keys())
        self.gave_up = False


class GtsamBatched(GtsamLevenbergMarquardt):
    """The peer: the GTSAM peer's LM on batched compiled linearisations."""

    name = "gtsam_c"

    def solve_stage(self, problem: Any, log: Any, truth: Any, warm: Any) -> tuple[PeerStage, Any]:
        """One LM solve of the problem's soft cost (from ``warm`` if given, else the guess)."""
        import gtsam

        s = stage_setup(problem, log, truth, warm, lazy=True)
        t1 = clock.now()
        model = FactorModel(s.nlp, s.x0, s.p, s.free, self.centroid_weight)
        c0 = compiled.compile_seconds[0]
        t_c = clock.now()
        diagonal = [np.zeros(len(v)) for v in model.variables]
        graph = BatchedGraph(model, diagonal, s.x0)
        skip = clock.now() - t_c if compiled.compile_seconds[0] > c0 else 0.0
        values = gtsam.Values()
        for v, x in enumerate(model.values_of(s.x0)):
            values.insert(v, x)
        params = self.params()
        optimizer = _Ported(graph, values, params, diagonal)
        t_build = clock.now() - t1 - skip
        graph.model_s = 0.0  # the start's error belongs to the build

        trace = GTrace(s.G_of_x)
        trace.start()
        error = optimizer.error()
        converged, iterations = False, 0
        for _ in range(self.max_iterations):
            optimizer.iterate()
            iterations += 1
            new_error = optimizer.error()
            trace.record(graph.x_of(optimizer.values()))
            converged = gtsam.checkConvergence(self.relative_error_tol, self.relative_error_tol,
                                               0.0, error, new_error)
            error = new_error
            if converged or optimizer.gave_up:
                break
        solve_s = trace.elapsed()
        x = graph.x_of(optimizer.values())
        status = (f"gtsam-c LM converged after {iterations} iterations" if converged else
                  f"gtsam-c LM stopped at the iteration limit ({iterations})")
        stage = finish_stage(
            s, x, t_build, solve_s, evaluations=graph.errors,
            jacobian_evaluations=graph.linearizations, iterations=iterations,
            callback_s=graph.model_s + graph.graph_s, model_s=graph.model_s, status=status,
            success=converged, trace=trace.points)
        self.extra = {"graph_s": graph.graph_s}
        return stage, s.est
