"""The coarse stage of coarse-to-fine continuation, planned from the settings alone.

``estimation.continuation`` asks for a smaller problem (fewer knots, fewer control points)
solved first when the requested one is large; which one depends on the settings and the log's
length only, so the plan sits beside the settings it reads (the settings' legacy rule for
``continuation`` uses it too). The stages that run it are :mod:`tactile_nlp.estimate.stages`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from tactile_nlp.config.limits import MIN_KNOTS


@dataclass(frozen=True)
class CoarseStage:
    """Settings of the coarse stage."""

    subsample: int  # knot stride of the coarse problem (>= the requested one)
    n_points: int  # control points of the coarse problem (<= the requested ones)


def plan_coarse_stage(
    n_rows: int,
    subsample: int,
    n_points: int,
    max_knots: int,
    max_points: int,
    min_knots: int = MIN_KNOTS,
) -> CoarseStage | None:
    """The coarse stage for a log of ``n_rows`` rows, or None when the problem is small already.

    The coarse problem keeps at most ``max_knots`` knots (a larger knot stride; its knots need
    not be among the fine ones, the warm start interpolates) and at most ``max_points``
    control points. A stride that would leave fewer than ``min_knots`` knots (the initial
    guess needs them) is not used.
    """
    coarse_sub = max(subsample, math.ceil(n_rows / max_knots))
    if len(range(0, n_rows, coarse_sub)) < min_knots:
        coarse_sub = subsample
    coarse_n = min(n_points, max_points)
    if coarse_sub == subsample and coarse_n == n_points:
        return None
    return CoarseStage(coarse_sub, coarse_n)


def coarse_stage_of(problem: Any, n_rows: int) -> CoarseStage | None:
    """The coarse stage ``estimation.continuation`` asks for on a log of ``n_rows``, if any."""
    est = problem.estimation
    c = est.continuation
    if not c.enabled or est.mode != "PS" or est.initial_guess.kind != "paper":
        return None
    return plan_coarse_stage(n_rows, est.subsample, est.control_points, c.max_knots, c.max_points)
