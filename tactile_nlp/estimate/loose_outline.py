"""The loose-outline warning: where the log leaves the estimate's outline loose.

A log that goes around its object about once can solve to a plausible outline that is
still mm off: the contacts are fitted, but the poses and the outline trade against each
other along the unvisited stretch, and the motion model's fitted bias absorbs the
difference. The posterior says so: the outline's control points have a standard deviation
along their normals of several mm. This check reads that (``uncertainty.shape_normal_std``
of result.json) and warns where the typical control point's standard deviation (the
median over the control points: the stretches the contacts did not reach count only where
they are most of the outline) is above :data:`OUTLINE_SD_LIMIT_MM`. It reads no truth.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

# mm; the median posterior sd of the outline's control points along their normals above
# which the log does not pin the outline down: between the engine triangle's first 25 % of
# rows (2.6 mm, G 1.1 mm: the largest of the exit-0 cases without it) and the engine
# hexagon's first 2,000 rows (4.0 to 7.1 mm, G 5.6-6.4 mm; results/short_outline_check.md),
# about their geometric mean (3.2). Right
# estimates reach it too (a simulated triangle at 0.83 revolutions, G 0.20 mm: 4.8 mm), so
# it warns, it does not fail
OUTLINE_SD_LIMIT_MM = 3.3
# the warning's first words (benchmarks/short_outline_check.py finds the check by them)
REASON_START = "the log does not pin down the outline"


def outline_sd_mm(normal_std: Sequence[float] | None) -> float | None:
    """The median posterior sd of the control points along the outline normal (mm), or None
    where there is none (shape not estimated, or no posterior)."""
    if normal_std is None or len(normal_std) == 0:
        return None
    s = np.asarray(normal_std, dtype=float)
    if not np.all(np.isfinite(s)) or float(np.max(s)) <= 0.0:
        return None
    return float(np.median(s))


def loose_outline_reason(normal_std: Sequence[float] | None,
                         motion_drift_pct: Sequence[float] | None = None,
                         limit_mm: float | None = None) -> str | None:
    """What the warning says where the estimate's outline is loose (its median control-point
    sd above ``limit_mm``, default :data:`OUTLINE_SD_LIMIT_MM`), or None.
    ``motion_drift_pct`` (the fitted motion-model bias, % of the twist: x, y, theta) is named
    in the reason where given; it does not decide."""
    if limit_mm is None:
        limit_mm = OUTLINE_SD_LIMIT_MM
    sd = outline_sd_mm(normal_std)
    if sd is None or sd <= limit_mm:
        return None
    s = np.asarray(normal_std, dtype=float)
    bias = ""
    if motion_drift_pct is not None and len(motion_drift_pct) == 3:
        b = "/".join(f"{v:+.0f}" for v in motion_drift_pct)
        bias = f", and the motion model's fitted bias is {b} % of the twist (x/y/theta)"
    return (f"{REASON_START}: its control points have a posterior standard deviation of "
            f"{sd:.3g} mm along the outline normal (median, up to {float(np.max(s)):.3g} mm), "
            f"above the limit {limit_mm:g} mm{bias}: the poses and the outline trade against "
            "each other, so the estimate may be mm off though it fits its contacts, as on a "
            "log that goes around the object about once or less (a longer log pins it "
            "down)")


def apply(result: Any, mode: str, about: str = "") -> str | None:
    """Warn where the outline of ``result`` (an :class:`~tactile_nlp.estimate.outcome.
    Estimate`) is loose (mode PS, with a posterior); the warning (appended to
    ``result.warnings``), or None. ``about``: said after the reason (which estimate it is,
    where the command reports another too). A warning, not exit 3: right estimates reach
    the same signal (a simulated triangle at 0.83 revolutions: G 0.20 mm, 4.8 mm;
    results/short_outline_check.md)."""
    u = getattr(result, "uncertainty", None)
    if mode != "PS" or u is None:
        return None
    reason = loose_outline_reason(u.shape_normal_std, u.motion_drift_pct)
    if reason is not None:
        reason += f"; {about}" if about else ""
        if reason not in result.warnings:  # applied twice (a record made again): said once
            result.warnings.append(reason)
    return reason


def warned(warnings: Sequence[str] | None) -> bool:
    """Whether a result's ``warnings`` (result.json) hold the loose-outline warning."""
    return any(str(w).startswith(REASON_START) for w in warnings or ())
