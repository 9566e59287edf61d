"""IPOPT's G after every iteration, for ``tactile-nlp bench``: its time to reach a G measured
as the peers' is (:class:`tactile_nlp.bench.peers.base.GTrace`), on the solver's clock with the
time of
the G evaluations left out."""

from __future__ import annotations

import time
from typing import Any

import numpy as np


class IterationTrace:
    """G after every IPOPT iteration of the last stage (CasADi's ``iteration_callback``), on
    IPOPT's clock: the time of the G evaluations is kept apart (``paused_s``), so that
    IPOPT's time to a G is measured as the peers' is
    (:class:`tactile_nlp.bench.peers.base.GTrace`)."""

    def __init__(self, truth: Any, knots: np.ndarray) -> None:
        self.truth, self.knots = truth, knots
        self.points: list[tuple[float, float]] = []
        self.paused_s = 0.0
        self.t0 = 0.0
        self._keep: Any = None

    def solver(self, nlp: Any, options: Any) -> Any:
        """The ``solver_factory`` of :func:`tactile_nlp.estimate.pipeline.estimate`."""
        import casadi as ca

        from tactile_nlp.estimate.metrics import G_metric
        from tactile_nlp.estimate.solver import make_solver

        trace, lay = self, nlp.layout
        true_poses = self.truth.poses[self.knots]
        sizes = {"x": lay.n_x, "lam_x": lay.n_x, "g": nlp.g.shape[0], "lam_g": nlp.g.shape[0],
                 "f": 1, "lam_p": 0}

        class Callback(ca.Callback):
            def __init__(self) -> None:
                ca.Callback.__init__(self)
                self.construct("G_trace", {})

            def get_n_in(self) -> int:
                return ca.nlpsol_n_out()

            def get_n_out(self) -> int:
                return 1

            def get_name_in(self, i: int) -> str:
                return ca.nlpsol_out(i)

            def get_name_out(self, i: int) -> str:
                return "ret"

            def get_sparsity_in(self, i: int) -> Any:
                n = sizes.get(ca.nlpsol_out(i), 0)
                return ca.Sparsity.dense(n, 1) if n else ca.Sparsity(0, 0)

            def eval(self, arg: Any) -> list:
                t = time.perf_counter()
                shape, poses, _ = lay.unpack_x(np.asarray(arg[0]).ravel())
                g = float(G_metric(shape, poses, trace.truth.vertices, true_poses))
                trace.points.append((t - trace.t0 - trace.paused_s, g))
                trace.paused_s += time.perf_counter() - t
                return [0]

        self._keep = Callback()
        solver = make_solver(nlp, options, iteration_callback=self._keep)
        self.t0 = time.perf_counter()  # the pipeline calls the solver next
        return solver

    def time_to_G(self, before_s: float, threshold_mm: float) -> float | None:  # noqa: N802
        """``before_s`` (earlier stages, this stage's build) plus the solve time until an
        iterate first has G <= threshold; None if none does."""
        for t, g in self.points:
            if g <= threshold_mm:
                return before_s + t
        return None
