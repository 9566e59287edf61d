"""Does a calibration decide its globals? Checks of calibrate's joint solution against its
start and its own leave-one-log-out folds, and of its between-push numbers against what real
pushes give.

A joint solve can stop where it started, and the folds (the same NLP without one log) can
end in another minimum than the full solve: seven real pushes gave c_scale 1.015 and mu_c
0.48 from the default start, every fold 0.53-0.76 and 0.28-0.34, and ``--warm`` the believed
1, 0.25 and 0 to eight digits after 5 iterations; all three exited 0. Dropping one log of n
moves a global by about 1/n of its spread between logs, so the full solution sits among its
folds (for a mean exactly at their mean); outside all of them by more than their own range,
the solves did not find the same optimum and the logs do not decide the globals from these
starts: no success (exit 3). The profile is still written, with the reasons under
``checks``. Units: mm, deg.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from tactile_nlp.config.physics_profile import CONE_SCALE_DOUBT_DEG

STALL_SDS = 1e-3  # every global closer than this many sd to its start: the solve stalled
FOLD_OUTSIDE = 0.5  # the full value outside the folds' range by this much of the range ...
FOLD_SLACK = 0.02  # ... plus this fraction of the value (simulated logs: folds within 1 %)
MIN_FOLDS = 3  # fewer folds have no range to speak of
# the folds' offsets are checked for a spread between pushes, the rest for agreement
FOLD_GLOBALS = ("c_scale", "mu_c")


def _fmt(values: dict[str, float]) -> str:
    return ", ".join(f"{k} {v:.4g}" for k, v in values.items())


def stalled(values: dict[str, float], start: dict[str, float], sd: dict[str, float],
            iterations: int) -> str | None:
    """Why the joint solve did not move from its start (None: it moved)."""
    moved = {k: abs(values[k] - start[k]) / max(sd.get(k, 0.0), 1e-12) for k in values}
    if max(moved.values()) >= STALL_SDS:
        return None
    return (f"the joint solve ended at its start: after {iterations} iterations every global "
            f"is within {STALL_SDS:g} sd of the believed start ({_fmt(start)}): the solve "
            "stalled there and the logs did not move it; these values are the belief, not a "
            "calibration (from another start, e.g. without --warm, it may end elsewhere)")


def fold_disagreement(values: dict[str, float], folds: list[dict[str, Any]]) -> str | None:
    """Why the folds do not support the full solution (None: they do, or too few folds)."""
    if len(folds) < MIN_FOLDS:
        return None
    out = []
    for k in FOLD_GLOBALS:
        f = np.array([fold[k] for fold in folds], dtype=float)
        lo, hi = float(np.min(f)), float(np.max(f))
        past = max(lo - values[k], values[k] - hi)
        if past > FOLD_OUTSIDE * (hi - lo) + FOLD_SLACK * abs(values[k]):
            out.append(f"{k} {values[k]:.4g} lies outside all {len(f)} folds' {lo:.4g} .. "
                       f"{hi:.4g}")
    if not out:
        return None
    return ("the leave-one-log-out folds do not support the joint solution: "
            + "; ".join(out) + f" (dropping one log of {len(folds)} moves a global by about "
            "1/n of its spread between logs, not past every fold): the full solve and the "
            "folds stopped in different minima, so these logs do not decide the globals from "
            "these starts (more, or more varied, pushes; compare the folds' values in "
            "cross_validation)")


def between_push_warnings(spread: dict[str, Any],
                          offset_bounds: tuple[float, float]) -> list[str]:
    """The between-push numbers out of what real pushes give."""
    out = []
    sd = spread.get("probe_offset_sd_mm")
    half = 0.5 * (offset_bounds[1] - offset_bounds[0])
    if sd is not None and np.isfinite(sd) and sd > half:
        out.append(f"the probe offset's spread between pushes, {sd:.3g} mm (the folds' "
                   f"jackknife), is wider than the offset bounds [{offset_bounds[0]:g}, "
                   f"{offset_bounds[1]:g}] mm: the folds' offsets scatter as their minima do, "
                   "not as pushes do (an import clips its bounds)")
    cone = spread.get("cone_scale_deg")
    if cone is not None and np.isfinite(cone) and cone > CONE_SCALE_DOUBT_DEG:
        out.append(f"the cone scale {cone:.3g} deg is far above the 3.7-6.8 deg calibrated on "
                   "real pushes (docs/real-robots.md): at the joint solution many rows lie far "
                   "outside the friction cone of its mu_c")
    return out


def checks(values: dict[str, float], start: dict[str, float], sd: dict[str, float],
           iterations: int, folds: list[dict[str, Any]], spread: dict[str, Any],
           offset_bounds: tuple[float, float], cv: bool) -> dict[str, list[str]]:
    """``undecided`` (reasons for exit 3) and ``warnings`` of a calibration."""
    undecided = [r for r in (stalled(values, start, sd, iterations),
                             fold_disagreement(values, folds)) if r is not None]
    warnings = between_push_warnings(spread, offset_bounds)
    if not cv or len(folds) < MIN_FOLDS:
        warnings.append(f"no cross-check of the start: {len(folds)} leave-one-log-out folds "
                        f"(at least {MIN_FOLDS} test whether the globals depend on where the "
                        "solve started)")
    return {"undecided": undecided, "warnings": warnings}
