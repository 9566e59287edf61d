"""IPOPT's G after every iteration, for ``tactile-nlp bench``: its time to reach a G measured
as the peers' is (:class:`tactile_nlp.bench.peers.base.GTrace`), on the solver's clock with the
time of
the G evaluations left out."""

from __future__ import annotations

from typing import Any

import numpy as np

from tactile_nlp.base import clock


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
        from tactile_nlp.estimate.metrics import G_metric
        from tactile_nlp.estimate.solve_progress import IterationCallback
        from tactile_nlp.estimate.solver import make_solver

        trace, lay = self, nlp.layout
        true_poses = self.truth.poses[self.knots]

        class Callback(IterationCallback):
            def on_iteration(self, arg: Any) -> None:
                t = clock.now()
                shape, poses, _ = lay.unpack_x(np.asarray(arg[0]).ravel())
                g = float(G_metric(shape, poses, trace.truth.vertices, true_poses))
                trace.points.append((t - trace.t0 - trace.paused_s, g))
                trace.paused_s += clock.now() - t

        self._keep = Callback(lay.n_x, nlp.g.shape[0], "G_trace")
        solver = make_solver(nlp, options, iteration_callback=self._keep)
        self.t0 = clock.now()  # the pipeline calls the solver next
        return solver

    def time_to_G(self, before_s: float, threshold_mm: float) -> float | None:  # noqa: N802
        """``before_s`` (earlier stages, this stage's build) plus the solve time until an
        iterate first has G <= threshold; None if none does."""
        for t, g in self.points:
            if g <= threshold_mm:
                return before_s + t
        return None
