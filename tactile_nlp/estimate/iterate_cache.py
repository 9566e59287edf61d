"""IPOPT's derivative callbacks served from one evaluation per iterate.

IPOPT asks for the objective gradient, the constraint Jacobian and the Hessian of the
Lagrangian at the same iterate in three separate calls; as three CasADi Functions, each
evaluates the per-knot observation Jacobians again (the Gauss-Newton Hessian and the
gradient are both built on them). Here one Function (``TactileNLP.derivatives``) computes
all of them once per iterate; three ``casadi.Callback`` objects hand IPOPT its parts.

The callbacks use CasADi's buffer interface (memoryviews of IPOPT's own arrays: no DM
conversion), and the cache is keyed by the values of x and p (compared in full), so a call
at a new point, or with other data, always evaluates afresh. Measured in
results/benchmarks.md and results/speed_options.md.

Limits: the callbacks are Python objects and live as long as the solver Function that
:func:`tactile_nlp.estimate.solver.make_solver` returns (it holds them); a solver kept only on the
C++ side (e.g. inside another CasADi Function) raises "Callback object has been deleted"
once that Python object is gone. Calls are serialised by a lock (one cache per solver).
"""

from __future__ import annotations

import logging
import threading
import time
from typing import Any

import casadi as ca
import numpy as np

from tactile_nlp.estimate.solve_progress import stage_prefix
from tactile_nlp.nlp.formulation import TactileNLP

PROGRESS_S = 15.0  # a long solve says how far it is every this many seconds
_log = logging.getLogger("tactile_nlp.estimate.solver")


class IterateCache:
    """Evaluates ``nlp.derivatives`` at most once per (x, p) and keeps the outputs."""

    def __init__(self, nlp: TactileNLP) -> None:
        if nlp.derivatives is None:
            raise ValueError("the NLP has no combined derivative function")
        f = nlp.derivatives
        self.function = f
        self.x = np.zeros(f.nnz_in(0))
        self.p = np.zeros(f.nnz_in(1))
        self.out = [np.zeros(f.nnz_out(i)) for i in range(f.n_out())]
        self._buf, self._eval = f.buffer()
        self._buf.set_arg(0, memoryview(self.x))
        self._buf.set_arg(1, memoryview(self.p))
        for i, o in enumerate(self.out):
            self._buf.set_res(i, memoryview(o))
        self.valid = False
        self.evaluations = 0  # how often the combined function ran
        self.requests = 0  # how often a callback asked for it
        self.lock = threading.Lock()
        self.start_clock()

    def start_clock(self) -> None:
        """A solve begins: its progress is reported from now (every PROGRESS_S seconds)."""
        self._started = self._noted = time.monotonic()
        self._first = self.evaluations

    def _progress(self) -> None:
        """Log how far a long solve is (a large N or T can take minutes an iteration)."""
        now = time.monotonic()
        if now - self._noted >= PROGRESS_S:
            self._noted = now
            _log.info("  %sIPOPT: %d iterates in %.0f s, cost %.6g ...", stage_prefix(),
                      self.evaluations - self._first, now - self._started,
                      float(self.out[0][0]))

    def at(self, x: memoryview | None, p: memoryview | None) -> list[np.ndarray]:
        """The outputs at (x, p), evaluated only if (x, p) differs from the last call (a
        missing input is zeros, as CasADi passes it). Call under ``self.lock``."""
        self.requests += 1
        xa = np.zeros_like(self.x) if x is None else np.frombuffer(x, dtype=float)
        pa = np.zeros_like(self.p) if p is None else np.frombuffer(p, dtype=float)
        if not (self.valid and np.array_equal(xa, self.x) and np.array_equal(pa, self.p)):
            self.x[:] = xa
            self.p[:] = pa
            self.valid = False
            self._eval()
            if self._buf.ret() != 0:
                raise RuntimeError("evaluation of the NLP derivatives failed")
            self.valid = True
            self.evaluations += 1
            self._progress()
        return self.out


class _Part(ca.Callback):
    """One IPOPT oracle (grad_f, jac_g or hess_lag) read from the shared cache."""

    def __init__(self, name: str, cache: IterateCache, names_in: list[str],
                 sparsity_in: list[ca.Sparsity], names_out: list[str],
                 outputs: list[int], scale_by: int | None = None) -> None:
        ca.Callback.__init__(self)
        self.cache = cache
        self.names_in, self.sp_in = names_in, sparsity_in
        self.names_out, self.outputs = names_out, outputs
        self.scale_by = scale_by  # input index of a scalar factor (lam_f of the Hessian)
        self.construct(name, {})

    def get_n_in(self) -> int:
        return len(self.names_in)

    def get_n_out(self) -> int:
        return len(self.names_out)

    def get_name_in(self, i: int) -> str:
        return self.names_in[i]

    def get_name_out(self, i: int) -> str:
        return self.names_out[i]

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        return self.sp_in[i]

    def get_sparsity_out(self, i: int) -> ca.Sparsity:
        return self.cache.function.sparsity_out(self.outputs[i])

    def has_eval_buffer(self) -> bool:
        return True

    def eval_buffer(self, arg: list[Any], res: list[Any]) -> int:
        scale = 1.0
        if self.scale_by is not None:
            a = arg[self.scale_by]
            scale = 0.0 if a is None else float(np.frombuffer(a, dtype=float)[0])
        with self.cache.lock:
            out = self.cache.at(arg[0], arg[1])
            for r, k in zip(res, self.outputs):
                if r is not None:
                    np.multiply(out[k], scale, out=np.frombuffer(r, dtype=float))
        return 0


def can_cache(nlp: TactileNLP) -> bool:
    """The NLP's grad_f and jac_g are still the ones its ``derivatives`` reproduces."""
    src = nlp.derivative_sources
    return (nlp.derivatives is not None and len(src) == 3 and nlp.grad_f is src[0]
            and nlp.jac_g is src[1])


def cached_oracles(nlp: TactileNLP) -> dict[str, Any]:
    """nlpsol options ``grad_f``, ``jac_g`` (and ``hess_lag`` when it is the built
    Gauss-Newton Hessian; another one is left to the caller) served by one
    :class:`IterateCache`. The returned dict also holds the cache under ``"cache"``: keep
    it (and the callbacks) alive as long as the solver."""
    if not can_cache(nlp):
        raise ValueError("the NLP's derivative functions were replaced: nothing to cache")
    cache = IterateCache(nlp)
    sx, sp = nlp.x.sparsity(), nlp.p.sparsity()
    opts: dict[str, Any] = {
        "grad_f": _Part("nlp_grad_f", cache, ["x", "p"], [sx, sp], ["f", "grad_f_x"], [0, 1]),
        "jac_g": _Part("nlp_jac_g", cache, ["x", "p"], [sx, sp], ["g", "jac_g_x"], [2, 3]),
    }
    if nlp.hess_lag is not None and nlp.hess_lag is nlp.derivative_sources[2]:
        opts["hess_lag"] = _Part(
            "nlp_hess_l", cache, ["x", "p", "lam_f", "lam_g"],
            [sx, sp, ca.Sparsity.dense(1, 1), ca.Sparsity.dense(nlp.g.shape[0], 1)],
            ["triu_hess_gamma_x_x"], [4], scale_by=2,
        )
    return {"cache": cache, **opts}
