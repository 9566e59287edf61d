"""IPOPT's or the structured solver's G after every iteration, for ``tactile-nlp bench``: its
time to reach a G measured as the peers' is (:class:`tactile_nlp.bench.peers.base.GTrace`),
on the solver's clock with the time of the G evaluations left out."""

from __future__ import annotations

from typing import Any

import numpy as np

from tactile_nlp.base import clock


class IterationTrace:
    """G after every iteration of the last stage, IPOPT's (CasADi's ``iteration_callback``,
    :meth:`solver`) or the structured solver's (:meth:`structured`), on the solver's clock:
    the time of the G evaluations is kept apart (``paused_s``), so that its time to a G is
    measured as the peers' is (:class:`tactile_nlp.bench.peers.base.GTrace`)."""

    def __init__(self, truth: Any, knots: np.ndarray) -> None:
        self.truth, self.knots = truth, knots
        self.points: list[tuple[float, float]] = []
        self.paused_s = 0.0
        self.t0 = 0.0
        self._keep: Any = None

    def _record(self, layout: Any, x: np.ndarray, solver_s: float) -> None:
        """One iterate x after ``solver_s`` seconds of the solver (the G evaluations before
        it included: they are taken out here)."""
        from tactile_nlp.estimate.metrics import G_metric

        t = clock.now()
        shape, poses, _ = layout.unpack_x(np.asarray(x).ravel())
        g = float(G_metric(shape, poses, self.truth.vertices, self.truth.poses[self.knots]))
        self.points.append((solver_s - self.paused_s, g))
        self.paused_s += clock.now() - t

    def structured(self, nlp: Any, x: np.ndarray, solver_s: float) -> None:
        """The ``on_iterate`` of :func:`tactile_nlp.estimate.pipeline.estimate` (the
        structured solver's iterates, with its time so far)."""
        self._record(nlp.layout, x, solver_s)

    def solver(self, nlp: Any, options: Any) -> Any:
        """The ``solver_factory`` of :func:`tactile_nlp.estimate.pipeline.estimate`."""
        from tactile_nlp.estimate.solve_progress import IterationCallback
        from tactile_nlp.estimate.solver import make_solver

        trace, lay = self, nlp.layout

        class Callback(IterationCallback):
            def on_iteration(self, arg: Any) -> None:
                trace._record(lay, arg[0], clock.now() - trace.t0)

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
