"""What a solve produced, in memory: :class:`Estimate` (shape, poses, the NLP, the solve, the
checks), :class:`Truth` (the ground truth of a simulated or annotated log) and
:class:`PipelineError`. Apart from the orchestrator (:mod:`tactile_nlp.estimate.pipeline`) so
that stages, diagnostics, the tracker, the report and the export read them without it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from tactile_nlp.base import record
from tactile_nlp.estimate.initial_guess import GuessResult
from tactile_nlp.estimate.plausibility import Plausibility
from tactile_nlp.estimate.solver import SolveOutput
from tactile_nlp.nlp.formulation import TactileData, TactileNLP


class PipelineError(ValueError):
    """A problem that cannot be run as configured (e.g. mode P without a known shape)."""


@dataclass
class Truth:
    """Ground truth of a simulated (or annotated) log."""

    vertices: np.ndarray  # (n, 2) true polygon, object frame about its centroid, mm
    poses: np.ndarray  # (R, 3) true pose at every raw sample of the log


@dataclass
class Estimate:
    """Everything one solve produced."""

    shape: np.ndarray  # (N, 2) estimated control points, object frame, mm
    poses: np.ndarray  # (T, 3) estimated poses at the knots
    knots: np.ndarray  # (T,) row indices of the knots in the log
    c: float  # limit-surface constant of the estimate (mm)
    guess: GuessResult
    solve: SolveOutput
    nlp: TactileNLP
    data: TactileData
    x0: np.ndarray
    p: np.ndarray
    lbx: np.ndarray
    ubx: np.ndarray
    build_s: float  # symbolic construction
    guess_s: float
    metrics: dict[str, float] = field(default_factory=dict)  # empty without truth
    metrics_initial: dict[str, float] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)  # information: nothing to act on
    # earlier solves that led to this one (coarse-to-fine, robust, staged c, radius search)
    stages: list[record.Stage] = field(default_factory=list)
    probe_radius: float | None = None  # radius the contacts were re-derived with (None: logged)
    physics: dict[str, float] = field(default_factory=dict)  # c, mu, probe_offset used
    unpinned: list[tuple[int, int, np.ndarray]] = field(default_factory=list)  # runs not pinned
    glitch_rows: list[int] = field(default_factory=list)  # rows read as without contact
    # the checks of the estimate against the data (None: not checked)
    plausibility: Plausibility | None = None
    # the posterior covariance of the last stage (estimation.uncertainty) and its record
    posterior: Any = None  # tactile_nlp.posterior.uncertainty.Posterior
    uncertainty: record.Uncertainty | None = None
    # why the job is no success (exit 3), in the order found; each is also a warning
    failures: list[str] = field(default_factory=list)
    supplied_solver: bool = False  # solved with the caller's solver (solve --compiled)

    def fail(self, reason: str, first: bool = False) -> None:
        """Make this estimate no success for ``reason`` (said as a warning and kept as the
        failure the command line and result.json report). ``first``: the reason leads the
        failure (what the data cannot decide, with what to do, before a solver status that
        is its symptom)."""
        self.solve.success = False
        if first:
            self.failures.insert(0, reason)
        else:
            self.failures.append(reason)
        self.warnings.append(reason)

    @property
    def failure(self) -> str | None:
        """Why the job is no success: the reasons found, or IPOPT's status when no check
        named one; None on success."""
        if self.solve.success:
            return None
        return "; ".join(self.failures) or f"IPOPT: {self.solve.status}"

    @property
    def total_build_s(self) -> float:
        """Symbolic construction + nlpsol of every stage."""
        return self.build_s + self.solve.solver_build_s + sum(s.build_s for s in self.stages)

    @property
    def total_solve_s(self) -> float:
        """IPOPT wall time of every stage."""
        return self.solve.solve_s + sum(s.solve_s for s in self.stages)

    @property
    def total_iterations(self) -> int:
        """IPOPT iterations of every stage."""
        return self.solve.iterations + sum(s.iterations for s in self.stages)

    def stage_record(self, label: str) -> record.Stage:
        """This solve as one entry of a later stage's ``stages``."""
        return record.Stage(
            stage=label,
            n_knots=int(len(self.knots)),
            n_control_points=int(len(self.shape)),
            limit_surface=self.nlp.structure.limit_surface,
            robust=self.nlp.structure.robust,
            status=self.solve.status,
            success=self.solve.success,
            iterations=self.solve.iterations,
            build_s=self.build_s + self.solve.solver_build_s,
            solve_s=self.solve.solve_s,
            cost=_finite(self.solve.f),
            G_mm=self.metrics.get("G_mm"),
            plausible=None if self.plausibility is None else bool(self.plausibility.ok),
            check_failed=(self.plausibility.problems[0] if self.plausibility is not None
                          and self.plausibility.problems else None),
            supplied_solver=bool(self.supplied_solver),
        )


def _finite(v: Any) -> float | None:
    """A number for the record: None where it is missing or not finite (JSON has no nan)."""
    if v is None:
        return None
    v = float(v)
    return v if np.isfinite(v) else None
