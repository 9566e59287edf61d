"""IPOPT's derivative callbacks served from one evaluation per iterate.

IPOPT asks for the objective gradient, the constraint Jacobian and the Hessian of the
Lagrangian at the same iterate in three separate calls; as three CasADi Functions, each
evaluates the per-knot observation Jacobians again (the Gauss-Newton Hessian and the
gradient are both built on them). Here one Function (``TactileNLP.derivatives``) computes
all of them once per iterate; three ``casadi.Callback`` objects hand IPOPT its parts.

The callbacks use CasADi's buffer interface (memoryviews of IPOPT's own arrays: no DM
conversion), and the cache is keyed by the exact bytes of x and p, so a call at a new
point, or with other data, always evaluates afresh. Measured in results/benchmarks.md.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from tactile_nlp.formulation import TactileNLP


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

    def at(self, x: memoryview, p: memoryview) -> list[np.ndarray]:
        """The outputs at (x, p), evaluated only if (x, p) differs from the last call."""
        self.requests += 1
        xa = np.frombuffer(x, dtype=float)
        pa = np.frombuffer(p, dtype=float) if p is not None else self.p
        if not (self.valid and np.array_equal(xa, self.x) and np.array_equal(pa, self.p)):
            self.x[:] = xa
            self.p[:] = pa
            self.valid = False
            self._eval()
            if self._buf.ret() != 0:
                raise RuntimeError("evaluation of the NLP derivatives failed")
            self.valid = True
            self.evaluations += 1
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
        out = self.cache.at(arg[0], arg[1])
        scale = 1.0
        if self.scale_by is not None:
            scale = float(np.frombuffer(arg[self.scale_by], dtype=float)[0])
        for r, k in zip(res, self.outputs):
            if r is not None:
                np.frombuffer(r, dtype=float)[:] = out[k] * scale if scale != 1.0 else out[k]
        return 0


def cached_oracles(nlp: TactileNLP) -> dict[str, Any]:
    """nlpsol options ``grad_f``, ``jac_g`` (and ``hess_lag`` with the Gauss-Newton
    Hessian) served by one :class:`IterateCache`. The returned dict also holds the cache
    under ``"cache"``: keep it (and the callbacks) alive as long as the solver."""
    cache = IterateCache(nlp)
    sx, sp = nlp.x.sparsity(), nlp.p.sparsity()
    opts: dict[str, Any] = {
        "grad_f": _Part("nlp_grad_f", cache, ["x", "p"], [sx, sp], ["f", "grad_f_x"], [0, 1]),
        "jac_g": _Part("nlp_jac_g", cache, ["x", "p"], [sx, sp], ["g", "jac_g_x"], [2, 3]),
    }
    if nlp.hess_lag is not None:
        opts["hess_lag"] = _Part(
            "nlp_hess_l", cache, ["x", "p", "lam_f", "lam_g"],
            [sx, sp, ca.Sparsity.dense(1, 1), ca.Sparsity.dense(nlp.g.shape[0], 1)],
            ["triu_hess_gamma_x_x"], [4], scale_by=2,
        )
    return {"cache": cache, **opts}
