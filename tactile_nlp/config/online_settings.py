"""Settings of the moving-horizon tracker (YAML section ``online``)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from tactile_nlp.config.limits import MAX_RADIUS_MM
from tactile_nlp.config.schema import setting

# --------------------------------------------------------------------------------------------
# online
# --------------------------------------------------------------------------------------------


def _batch_results(problem: object) -> bool:
    """The drift check runs in ``track`` only, after the replay: a batch solve (what a
    sweep's case is) computes the same without it, so a stored result lacking the key
    counts."""
    return True


@dataclass(frozen=True)
class OnlineSpec:
    """The moving-horizon tracker (``tactile-nlp track``, tactile_nlp.online.tracker): the window
    NLP of the last ``window_knots`` knots with an arrival cost, one solve per knot."""

    window_knots: int = setting(20, doc="knots W in the moving window", ge=2, le=10_000)
    solver: Literal["gn", "ipopt", "sqp"] = setting(
        "gn", doc="window solver: gn (max_iter full Gauss-Newton steps) | ipopt "
        "(warm-started) | sqp (sqpmethod with qrqp)")
    max_iter: int = setting(
        3, doc="iteration budget of each window solve (gn: exactly this many steps)", ge=1,
        le=1000)
    start_radius_mm: float = setting(
        50.0, doc="radius of the start circle when estimation.initial_guess.radius_mm is "
        "auto (no revolution seen yet to measure it)", unit="mm", gt=0, le=MAX_RADIUS_MM)
    start_revolutions: float = setting(
        1.3, doc="the start-up ends once the knots cover this many revolutions of the "
        "probe (by the paper guess's period): the batch solves the data so far", ge=1, le=100)
    start_window_knots: int = setting(
        160, doc="the start-up's window grows with the knots (doubling from window_knots) "
        "up to this many: until the start-up ends it holds every knot so far, so the early "
        "estimate uses all the contacts seen", ge=2, le=10_000)
    shape_prior_mm: float | None = setting(
        20.0, doc="std of the start-up's Gaussian prior holding the control points at the "
        "start circle (null: none); dropped when the start-up ends", unit="mm", gt=0,
        le=1000)
    time_unit_s: float = setting(
        0.004, doc="seconds per unit of the log's t (0.004: t counts samples at 250 Hz)",
        unit="s", gt=0, le=3600)
    drift_check_deg: float | None = setting(
        5.0, doc="at the end of a replay the batch solves the same log with the problem's own "
        "physics; a track whose turn departs from that batch's (one that passed its checks) "
        "by more than this at any knot, relative to the first knot, is not trusted (exit 3; "
        "mode PS only). null: no batch solve, no drift check",
        unit="deg", gt=0, le=180, legacy=None, legacy_equivalent=_batch_results)
