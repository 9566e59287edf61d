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
starts: no success (exit 3). So is a physics global whose own sd exceeds its value, and one
that ends on its bound: the logs push it past the range the model allows, so its value is
the bound's, not theirs (before this check such a profile exited 0 with a warning). The
profile is still written, with the reasons under
``checks``. Units: mm, deg.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from tactile_nlp.config.physics_profile import (
    CONE_SCALE_DOUBT_DEG,
    OFFSET_BOUND_MAX_MM,
    OFFSET_BOUND_SDS,
)

STALL_SDS = 1e-3  # every global closer than this many sd to its start: the solve stalled
FOLD_OUTSIDE = 0.5  # the full value outside the folds' range by this much of the range ...
FOLD_SLACK = 0.02  # ... plus this fraction of the value (simulated logs: folds within 1 %)
MIN_FOLDS = 3  # fewer folds have no range to speak of
# the folds' offsets are checked for a spread between pushes, the rest for agreement
FOLD_GLOBALS = ("c_scale", "mu_c")
# the physics globals (positive) whose Gauss-Newton sd, a lower bound under model error, may
# not exceed this fraction of the value: past it the 1-sd interval holds zero and the logs
# do not decide the global (one one-sided push gave mu_c 0.26, sd 0.34)
LOOSE_GLOBALS = ("c_scale", "mu_c")
LOOSE_FRACTION = 1.0
# a held-out log missing its reference poses by more than this many times the other folds'
# median (and by more than the floors) is said: the others' physics does not carry to it
HELD_OUT_RATIO = 3.0
HELD_OUT_FLOOR = (2.0, 2.0)  # mm, deg


def _fmt(values: dict[str, float]) -> str:
    return ", ".join(f"{k} {v:.4g}" for k, v in values.items())


def unidentified(sd: dict[str, float]) -> str | None:
    """Why globals the logs carry no information on are not calibrated (None: every global
    has a finite sd)."""
    none = [k for k, v in sd.items() if not math.isfinite(v)]
    if not none:
        return None
    return (f"the logs carry no information on {', '.join(none)} (the joint solve's "
            "information matrix is singular in them: pushes that only translate the object, "
            "for one, say nothing of c and mu_c); their values are not the logs'; calibrate "
            "on pushes that turn the object")


def stalled(values: dict[str, float], start: dict[str, float], sd: dict[str, float],
            iterations: int) -> str | None:
    """Why the joint solve did not move from its start (None: it moved, or a global's sd is
    unknown: :func:`unidentified` says so)."""
    if not all(math.isfinite(sd.get(k, 0.0)) for k in values):
        return None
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


def loose(values: dict[str, float], sd: dict[str, float]) -> str | None:
    """Why the logs do not decide a physics global: its sd above LOOSE_FRACTION of its value
    (None: every one is decided that far)."""
    out = [f"{k} {values[k]:.3g} (sd {sd[k]:.3g})" for k in LOOSE_GLOBALS
           if k in values and np.isfinite(sd.get(k, np.nan))
           and sd[k] > LOOSE_FRACTION * abs(values[k])]
    if not out:
        return None
    return ("the logs do not decide " + ", ".join(out) + ": a standard deviation larger "
            "than the value (and a lower bound: the white-noise one) leaves zero inside one "
            "sd; calibrate on more, and more varied, pushes (pushes from several sides and "
            "angles)")


def on_bound(values: dict[str, float], at_bound: list[str],
             bounds: dict[str, tuple[float, float]]) -> str | None:
    """Why a global on (within 1 % of the width of) its bound is not decided by the logs
    (None: none is on its bound)."""
    if not at_bound:
        return None
    out = []
    for k in at_bound:
        lo, hi = bounds.get(k, (math.nan, math.nan))
        side = lo if abs(values[k] - lo) <= abs(values[k] - hi) else hi
        out.append(f"{k} {values[k]:.4g} on its bound {side:g} (of [{lo:g}, {hi:g}])")
    return ("the logs do not determine " + ", ".join(out) + ": the joint solve pushed it "
            "to the edge of what the model allows, so the profile's value is the bound's, not "
            "the logs' (its sd and the folds' agreement say nothing there); calibrate on more, "
            "and more varied, pushes (several shapes, sides and angles), and see "
            "solve.at_bound in the profile")


def held_out_warnings(folds: list[dict[str, Any]]) -> list[str]:
    """A held-out log whose pose error is HELD_OUT_RATIO times the other folds' median (and
    past HELD_OUT_FLOOR): the others' profile does not carry to it."""
    out = []
    keys = ("translation_rmse_mm", "rotation_rmse_deg")
    if len(folds) < MIN_FOLDS or not all(k in f for f in folds for k in keys):
        return out
    err = np.array([[f[k] for k in keys] for f in folds], dtype=float)
    for i, f in enumerate(folds):
        med = np.nanmedian(np.delete(err, i, axis=0), axis=0)
        far = (err[i] > HELD_OUT_RATIO * med) & (err[i] > HELD_OUT_FLOOR)
        if np.any(far):
            out.append(f"held out {f.get('log', i)}: {err[i, 0]:.3g} mm, {err[i, 1]:.3g} deg, "
                       f"over {HELD_OUT_RATIO:g} x the other folds' median ({med[0]:.3g} mm, "
                       f"{med[1]:.3g} deg): the other pushes' physics (c_scale "
                       f"{f['c_scale']:.3g}, mu_c {f['mu_c']:.3g}) does not carry to this "
                       "push, so the profile is unlikely to carry to pushes like it (check "
                       "that log, or calibrate on more pushes like it)")
    return out


def between_push_warnings(spread: dict[str, Any],
                          offset_bounds: tuple[float, float]) -> list[str]:
    """The between-push numbers out of what real pushes give (the offset's by the import's
    own rule: OFFSET_BOUND_SDS sd past OFFSET_BOUND_MAX_MM)."""
    out = []
    sd = spread.get("probe_offset_sd_mm")
    if sd is not None and np.isfinite(sd) and OFFSET_BOUND_SDS * sd > OFFSET_BOUND_MAX_MM:
        out.append(f"the probe offset's spread between pushes, {sd:.3g} mm (the folds' "
                   f"jackknife): {OFFSET_BOUND_SDS:g} sd ({OFFSET_BOUND_SDS * sd:.3g} mm) "
                   f"pass the +-{OFFSET_BOUND_MAX_MM:g} mm an import allows a push's own "
                   f"offset (offset bounds [{offset_bounds[0]:g}, {offset_bounds[1]:g}] mm; "
                   "real offsets span about 2.6 mm): the folds' offsets scatter as their "
                   "minima do, not as pushes do, so the calibration folds disagree; an "
                   "import clips the bounds (compare the folds in cross_validation)")
    cone = spread.get("cone_scale_deg")
    if cone is not None and np.isfinite(cone) and cone > CONE_SCALE_DOUBT_DEG:
        out.append(f"the cone scale {cone:.3g} deg is far above the 3.7-6.8 deg calibrated on "
                   "real pushes (docs/real-robots.md): at the joint solution many rows lie far "
                   "outside the friction cone of its mu_c")
    return out


def checks(values: dict[str, float], start: dict[str, float], sd: dict[str, float],
           iterations: int, folds: list[dict[str, Any]], spread: dict[str, Any],
           offset_bounds: tuple[float, float], cv: bool, at_bound: list[str] | None = None,
           bounds: dict[str, tuple[float, float]] | None = None) -> dict[str, list[str]]:
    """``undecided`` (reasons for exit 3) and ``warnings`` of a calibration (``at_bound``:
    the globals on their ``bounds``)."""
    undecided = [r for r in (unidentified(sd), stalled(values, start, sd, iterations),
                             loose(values, sd),
                             on_bound(values, at_bound or [], bounds or {}),
                             fold_disagreement(values, folds)) if r is not None]
    warnings = between_push_warnings(spread, offset_bounds) + held_out_warnings(folds)
    if not cv or len(folds) < MIN_FOLDS:
        warnings.append(f"no cross-check of the start: {len(folds)} leave-one-log-out folds "
                        f"(at least {MIN_FOLDS} test whether the globals depend on where the "
                        "solve started)")
    return {"undecided": undecided, "warnings": warnings}
