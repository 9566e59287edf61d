"""The symforce peer: SymForce's Levenberg-Marquardt optimizer (its C++ ``cc_sym.Optimizer``:
sparse Cholesky, dynamic damping) on the pipeline's soft cost.

The same factors as the GTSAM and Ceres peers (:mod:`tactile_nlp.bench.peers.factors`): one per
knot, one per motion interval, one for the shape. Each factor's linearization (residual,
Jacobian, Gauss-Newton Hessian, gradient) is the factor model's compiled CasADi function,
called by SymForce's optimizer through pybind11, one call per factor per linearization: the
time inside these calls is ``callback_s``, of which ``model_s`` inside CasADi. SymForce's own
variables hold at most 9 entries, so a longer one (the shape) is split into chunks.

SymForce's usual form, residuals it differentiates and generates itself, is here too
(:func:`_generate`: the factor kind's SX replayed on SymForce symbols by
:mod:`tactile_nlp.bench.peers.sx_symbolic`; tests/bench/test_symforce.py checks it against the
CasADi linearization), but not used by the peer: SymForce's symbolic differentiation and code
generation of the replayed expressions took 2.3 s for the shape factor (177 operations),
3.4 s for a knot's (378) and did not finish in 4 minutes for an interval of 10 raw steps
(2,893 operations; the coarse stage's intervals have 25), against milliseconds for CasADi;
the generated code would also run as Python, through the same pybind11 call.

Options: the iteration limit, ``early_exit_min_reduction`` at the peers' tolerance (1e-8,
relative), diagonal (Jacobi) damping from lambda 1e-4 with Nielsen's dynamic update, as
Ceres's defaults (from the same start it then takes Ceres's steps). G is traced from
SymForce's per-iteration values (``debug_stats``), timed by the first factor's linearization
of each iterate.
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

_SILENCED = False


def _silence_timing_table_at_exit() -> None:
    """SymForce's C++ library prints its timer table ("SymForce TicToc Results") to stdout
    when its static objects are destroyed, after the interpreter has finished; no log level
    or option turns it off. An exit handler (run before that) points the process's stdout
    at /dev/null once Python's own output is flushed, so the table does not end up in a
    benchmark's or the test suite's output."""
    global _SILENCED
    if _SILENCED:
        return
    import atexit
    import os
    import sys

    def quiet() -> None:
        try:
            sys.stdout.flush()
        except (OSError, ValueError):
            pass
        null = os.open(os.devnull, os.O_WRONLY)
        os.dup2(null, 1)
        os.close(null)

    atexit.register(quiet)
    _SILENCED = True


class SymforceLevenbergMarquardt(StagedPeer):
    """The peer: ``symforce.opt.optimizer.Optimizer`` on generated factors."""

    name = "symforce"

    def __init__(self, centroid_weight: float = 1e6, max_iterations: int = 200,
                 tolerance: float = 1e-8, initial_lambda: float = 1e-4) -> None:
        self.centroid_weight = centroid_weight
        self.max_iterations = max_iterations
        self.tolerance = tolerance
        self.initial_lambda = initial_lambda

    def solve_stage(self, problem: Any, log: Any, truth: Any, warm: Any) -> tuple[PeerStage, Any]:
        """One SymForce solve of the problem's soft cost (from ``warm``, else the guess)."""
        from symforce.opt.numeric_factor import NumericFactor
        from symforce.opt.optimizer import Optimizer
        from symforce.values import Values

        _silence_timing_table_at_exit()

        s = stage_setup(problem, log, truth, warm)
        t1 = clock.now()
        model = FactorModel(s.nlp, s.x0, s.p, s.free, self.centroid_weight)
        calls = {"s": 0.0, "first": []}
        # SymForce's C++ Values hold vectors of at most 9 entries: a longer variable (the
        # shape) is split into chunks, each a key
        chunks = [np.array_split(np.arange(len(idx)), -(-len(idx) // 9))
                  for idx in model.variables]
        keys_of = [[f"v{v}_{j}" for j in range(len(ch))] for v, ch in enumerate(chunks)]
        values = Values()
        for v, idx in enumerate(model.variables):
            for key, ch in zip(keys_of[v], chunks[v]):
                values[key] = np.asarray(s.x0[idx[ch]], dtype=float).reshape(-1, 1)
        optimized = list(values.keys())
        factors = []
        for i, f in enumerate(model.factors):
            keys = [k for v in f.variables for k in keys_of[v]]
            fn = _timed(_casadi_linearization(model, f, [len(chunks[v]) for v in f.variables]),
                        calls, first=(i == 0))
            factors.append(NumericFactor(keys=keys, optimized_keys=keys,
                                         linearization_function=fn))
        params = Optimizer.Params(iterations=self.max_iterations, verbose=False,
                                  early_exit_min_reduction=self.tolerance,
                                  use_diagonal_damping=True, use_unit_damping=False,
                                  initial_lambda=self.initial_lambda,
                                  lambda_update_type=_dynamic(), debug_stats=s.G_of_x is not None)
        optimizer = Optimizer(factors=factors, optimized_keys=optimized, params=params)
        t_build = clock.now() - t1

        def x_of(vals: Any) -> np.ndarray:
            return model.x_of(s.x0, [np.concatenate([np.asarray(vals[k], dtype=float).ravel()
                                                     for k in keys_of[v]])
                                     for v in range(len(model.variables))])

        trace = GTrace(s.G_of_x)
        calls["s"], calls["first"] = 0.0, []
        trace.start()
        result = optimizer.optimize(values)
        solve_s = trace.elapsed()
        iterations = list(result.iterations)
        if s.G_of_x is not None:  # each iterate's G, at the time its linearization began
            starts = [t - trace.t0 for t in calls["first"]]
            for it, t in zip(iterations[1:], starts[1:]):
                x = x_of(optimizer.load_iteration_values(it.values))
                trace.points.append((t, float(s.G_of_x(x))))
        status = str(result.status).rsplit(".", 1)[-1]
        stage = finish_stage(
            s, x_of(result.optimized_values), t_build, solve_s,
            evaluations=len(calls["first"]), jacobian_evaluations=len(calls["first"]),
            iterations=max(len(iterations) - 1, 0), callback_s=calls["s"],
            model_s=model.model_s, status=f"symforce {status}",
            success=status == "SUCCESS",
            trace=trace.points)
        return stage, s.est


def _generate(kd: Any, positions: list[np.ndarray], kd_name: str) -> Any:
    """SymForce's generated linearization of kind ``kd`` with its free entries at
    ``positions`` (per variable) and the rest of the small x and p as one constant input."""
    import symforce.symbolic as sf
    from symforce.opt.factor import Factor
    from symforce.values import Values

    from tactile_nlp.bench.peers.sx_symbolic import replay

    fn = kd.function
    n_x, n_p = fn.nnz_in(0), fn.nnz_in(1)
    inputs = Values()
    for j, pos in enumerate(positions):
        inputs[f"a{j}"] = sf.Matrix(len(pos), 1).symbolic(f"a{j}")
    inputs["c"] = sf.Matrix(n_x + n_p, 1).symbolic("c")
    c = list(inputs["c"])
    x = c[:n_x]
    for j, pos in enumerate(positions):
        for q, e in zip(pos, inputs[f"a{j}"]):
            x[int(q)] = e
    r = replay(fn, [x, c[n_x:]])[0]
    keys = list(inputs.keys())
    factor = Factor.from_inputs_and_residual(keys=keys, inputs=inputs,
                                             residual=sf.Matrix(r), name=f"{kd_name}_residual")
    return factor.to_numeric_factor(optimized_keys=keys[:-1]).linearization_function


def _dynamic() -> Any:
    """SymForce's dynamic (Nielsen) damping update, as Ceres's."""
    from lcmtypes.sym._lambda_update_type_t import lambda_update_type_t

    return lambda_update_type_t.DYNAMIC


def _casadi_linearization(model: FactorModel, f: Any, n_chunks: list[int] | None = None
                          ) -> Any:
    """Factor ``f``'s linearization as SymForce's optimizer takes it (residual, Jacobian,
    Gauss-Newton Hessian, gradient), from the factor model's compiled CasADi function;
    ``n_chunks``: per variable of ``f``, the number of keys it comes in (default one)."""
    cuts = np.cumsum([0, *(n_chunks or [1] * len(f.variables))])

    def linearize(*values: Any) -> tuple[np.ndarray, ...]:
        flat = [np.asarray(v, dtype=float).ravel() for v in values]
        r, blocks = model.evaluate(f, [np.concatenate(flat[a:b])
                                       for a, b in zip(cuts[:-1], cuts[1:])], True)
        J = np.hstack(blocks)
        return r.reshape(-1, 1), J, J.T @ J, (J.T @ r).reshape(-1, 1)

    return linearize


def _timed(fn: Any, calls: dict, first: bool) -> Any:
    """``fn`` with its wall time added to ``calls['s']`` (and, for the first factor, the start
    of each call recorded: one a linearization)."""
    def call(*args: Any) -> Any:
        t0 = clock.now()
        if first:
            calls["first"].append(t0)
        out = fn(*args)
        calls["s"] += clock.now() - t0
        return out

    return call
