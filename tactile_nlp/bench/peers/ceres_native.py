"""The Ceres peer in its fastest fair form: Ceres Solver's C++ library with the residual
blocks compiled, no Python in the solve.

The problem is the Python Ceres peer's (:mod:`tactile_nlp.bench.peers.ceres_lm`): the same
factors (:mod:`tactile_nlp.bench.peers.factors`: one residual block per knot, per motion
interval and for the shape), the same parameter blocks, the same options
(Levenberg-Marquardt, ``SPARSE_NORMAL_CHOLESKY`` with SuiteSparse, Jacobi scaling, one
thread, function and parameter tolerance 1e-8). What changes is the evaluation: each
residual block is a ``ceres::CostFunction`` written in C++ (``native/ceres_driver.cpp``)
that calls its kind's CasADi functions generated as C (residuals; residuals and the dense
Jacobian), so Ceres runs its whole solve without returning to Python. This is what a Ceres
user writing the model by hand in C++ would run, with CasADi's generated derivatives in
place of Ceres's automatic differentiation.

It needs Ceres's headers and library (Debian/Ubuntu: ``apt-get install libceres-dev``) and a
C++ compiler; the driver is compiled once and cached (:mod:`tactile_nlp.bench.peers.native`).
Times on the bench's clock (``TACTILE_NLP_CLOCK``): the solve, and of it the evaluation
passes (``callback_s``; the generated code and the copies into Ceres's arrays: ``model_s``
is the same figure, there is no interpreter in it); Ceres's own summary (its wall-clock
residual, Jacobian and linear-solver times) goes to ``extra``. The G trace comes from the
iterates Ceres leaves after each iteration, copied out in C++ and evaluated afterwards.
"""

from __future__ import annotations

import ctypes
from functools import cache
from typing import Any

import numpy as np

from tactile_nlp.base import clock
from tactile_nlp.bench.peers.base import PeerStage, StagedPeer, finish_stage, stage_setup
from tactile_nlp.bench.peers.factors import FactorModel
from tactile_nlp.bench.peers.native import (
    NativeUnavailable,
    addresses,
    dense,
    driver,
    pointer,
)
from tactile_nlp.nlp import compiled

CERES_FLAGS = ["-I/usr/include/eigen3", "-lceres", "-lglog"]
LINEAR_SOLVERS = {"suitesparse": 0, "eigen": 1, "cgnr": 2}


@cache
def _driver() -> ctypes.CDLL:
    lib = driver("ceres_driver", CERES_FLAGS)
    i32, f64, u64 = ctypes.c_int, ctypes.c_double, ctypes.c_uint64
    p = ctypes.POINTER
    lib.tactile_ceres_solve.restype = i32
    lib.tactile_ceres_solve.argtypes = [
        i32, p(i32), p(u64), p(u64), i32, p(i32), p(i32), p(i32), p(i32), p(i32), p(i32),
        p(i32), i32, p(i32), p(i32), p(f64), p(f64), p(f64), p(f64), p(f64), ctypes.c_char_p,
        i32]
    return lib


def unavailable() -> str | None:
    """Why the native Ceres peer cannot run here (no C compiler for the residual blocks, or
    its driver does not compile: no C++ compiler, or Ceres's headers missing), or None."""
    from tactile_nlp.base.compiler import NoCompiler, compiler_path

    try:
        compiler_path()  # the residual blocks' generated C
        _driver()
    except NoCompiler as e:
        return f"peer ceres_c: {e}"
    except NativeUnavailable as e:
        return f"peer ceres_c: {e} (Debian/Ubuntu: apt-get install libceres-dev)"
    except OSError as e:  # the library does not load
        return f"peer ceres_c: the compiled driver does not load: {e}"
    return None


@cache
def _kind_addresses(rf: Any, rjf: Any) -> tuple[int, int, int, int]:
    return (*addresses(dense(rf)), *addresses(dense(rjf)))


class FactorTables:
    """A :class:`FactorModel` flattened into the arrays the C++ driver reads (all but the
    kinds' function addresses)."""

    def __init__(self, model: FactorModel) -> None:
        names = list(model.kinds)
        self.kinds = [model.kinds[k] for k in names]
        index = {k: i for i, k in enumerate(names)}
        self.kind_sizes = np.array([[kd.x.size, kd.p.size, kd.rows, kd.n_cols]
                                    for kd in self.kinds], dtype=np.int32).ravel()
        self.templates = [np.ascontiguousarray(kd.x_template, dtype=float) for kd in self.kinds]
        self.params = [np.ascontiguousarray(kd.params, dtype=float) for kd in self.kinds]
        self.tables = np.array([a.ctypes.data for pair in zip(self.templates, self.params)
                                for a in pair], dtype=np.uint64)
        kind_of, item, counts, var, pos, col = [], [], [], [], [], []
        for t in model.tables:  # factor by factor, as FactorModel.factors lists them
            n_vars, v, ps, cs = t.pairs()
            kind_of.append(np.full(len(t.rows), index[t.kind]))
            item.append(t.rows)
            counts.append(n_vars)
            var.append(v)
            pos.append(ps)
            col.append(cs)
        self.factor_kind = np.concatenate(kind_of).astype(np.int32)
        self.factor_item = np.concatenate(item).astype(np.int32)
        self.pair_var = np.concatenate(var).astype(np.int32)
        self.pair_start = np.concatenate([[0], np.cumsum(np.concatenate(counts))]
                                         ).astype(np.int32)
        self.entries_pos = np.concatenate(pos).astype(np.int32)
        self.entries_col = np.concatenate(col).astype(np.int32)
        self.var_size = np.array([len(v) for v in model.variables], dtype=np.int32)
        # a pair's entries are its variable's (a block's free entries are the same in every
        # factor that reads it)
        lengths = self.var_size[self.pair_var]
        self.pair_offset = np.concatenate([[0], np.cumsum(lengths)[:-1]]).astype(np.int32)
        if int(lengths.sum()) != len(self.entries_pos):
            raise ValueError("factor tables: a pair's entries differ from its variable's")
        self.var_offset = np.concatenate([[0], np.cumsum(self.var_size)[:-1]]).astype(np.int32)
        self.n_factors = len(self.factor_kind)


class CeresNative(StagedPeer):
    """The peer: Ceres's C++ Levenberg-Marquardt on compiled residual blocks."""

    name = "ceres_c"

    def __init__(self, centroid_weight: float = 1e6, max_iterations: int = 200,
                 tolerance: float = 1e-8, linear_solver: str = "suitesparse") -> None:
        if linear_solver not in LINEAR_SOLVERS:
            raise ValueError(f"linear_solver must be one of {', '.join(LINEAR_SOLVERS)}")
        self.centroid_weight = centroid_weight
        self.max_iterations = max_iterations
        self.tolerance = tolerance
        self.linear_solver = linear_solver

    def solve_stage(self, problem: Any, log: Any, truth: Any, warm: Any) -> tuple[PeerStage, Any]:
        """One Ceres solve of the problem's soft cost (from ``warm`` if given, else the guess)."""
        s = stage_setup(problem, log, truth, warm, lazy=True)
        lib = _driver()
        t1 = clock.now()
        model = FactorModel(s.nlp, s.x0, s.p, s.free, self.centroid_weight)
        tab = FactorTables(model)
        compile_before, t_fn = compiled.compile_seconds[0], clock.now()
        # the kinds' functions: compiled once per structure, then loaded
        fns = np.array([a for kd in tab.kinds
                        for a in _kind_addresses(kd.function, kd.jac_function)],
                       dtype=np.uint64)
        compile_s = compiled.compile_seconds[0] - compile_before
        # a first run of a structure compiles: that time is left out (as for the
        # structured solver's item functions), loading the libraries is counted
        skip = clock.now() - t_fn if compile_s > 0 else 0.0
        values = np.concatenate(model.values_of(s.x0)).astype(float)
        total = values.size
        cap = self.max_iterations + 2
        snaps = np.zeros((cap, total))
        times = np.zeros(cap)
        stats = np.zeros(16)
        msg = ctypes.create_string_buffer(512)
        options = np.array([self.max_iterations, self.tolerance, self.tolerance,
                            1.0 if clock.kind() == "cpu" else 0.0,
                            LINEAR_SOLVERS[self.linear_solver], cap], dtype=float)
        t_build = clock.now() - t1 - skip
        i32, f64, u64 = ctypes.c_int, ctypes.c_double, ctypes.c_uint64
        lib.tactile_ceres_solve(
            len(tab.kinds), pointer(tab.kind_sizes, i32), pointer(fns, u64),
            pointer(tab.tables, u64), tab.n_factors, pointer(tab.factor_kind, i32),
            pointer(tab.factor_item, i32), pointer(tab.pair_start, i32),
            pointer(tab.pair_var, i32), pointer(tab.pair_offset, i32),
            pointer(tab.entries_pos, i32), pointer(tab.entries_col, i32), len(tab.var_size),
            pointer(tab.var_size, i32), pointer(tab.var_offset, i32), pointer(values, f64),
            pointer(options, f64), pointer(snaps, f64), pointer(times, f64),
            pointer(stats, f64), msg, len(msg))
        (iterations, successful, n_res, n_jac, solve_s, pass_s, passes, res_s, jac_s, lin_s,
         minimizer_s, pre_s, term, n_snaps, cost0, cost1) = stats.tolist()

        def x_of(v: np.ndarray) -> np.ndarray:
            return model.x_of(s.x0, np.split(v, tab.var_offset[1:]))

        trace = ([] if s.G_of_x is None else
                 [(float(times[i]), float(s.G_of_x(x_of(snaps[i]))))
                  for i in range(int(n_snaps))])
        status = f"ceres-c {msg.value.decode()}"
        stage = finish_stage(
            s, x_of(values), t_build, solve_s, evaluations=int(n_res),
            jacobian_evaluations=int(n_jac), iterations=int(iterations), callback_s=pass_s,
            model_s=pass_s, status=status, success=status.startswith("ceres-c CONVERGENCE"),
            trace=trace)
        self.extra = {"ceres_residual_s": res_s, "ceres_jacobian_s": jac_s,
                      "ceres_linear_solver_s": lin_s, "ceres_minimizer_s": minimizer_s,
                      "ceres_preprocessor_s": pre_s, "passes": passes, "compile_s": compile_s,
                      "successful_steps": successful, "termination": term,
                      "initial_cost": cost0, "final_cost": cost1}
        return stage, s.est
