"""A second start from the estimate's own outline, its control points spaced evenly.

The spacing term S (eq. 2: each edge's length against the mean) pulls the control points
apart; a solve can still stop where they bunch up, because moving one along the outline
past a corner costs more data fit on the way than it gains at the end. On a 3,000-step
simulated square (1.1 revolutions) the main solve stopped at cost 3,247, 3,160 of it the
spacing term's (edges of 2 to 80 mm, G 0.25 mm); the same outline resampled evenly
(:func:`tactile_nlp.estimate.initial_guess.resample_polygon`) with the same poses solves to
cost 1.29 (G 0.016 mm). The restart is tried when the even spacing would remove at least
:data:`TRY_SHARE` of the estimate's cost; the lower-cost solve is kept (the stages compare
costs, :mod:`tactile_nlp.estimate.stages`).

The spacing check (below; :class:`tactile_nlp.estimate.stages.SpacingCheck`) asks the
converse: does the spacing term, rather than the contacts, place the outline? With S
relaxed the outline moves; where the relaxed estimate fits the contacts better
(:func:`data_prefer_relaxed`) it is the result, where it does not and the move is large the
log does not decide the outline. Units: mm.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from tactile_nlp.estimate.initial_guess import resample_polygon

TRY_SHARE = 0.25  # the restart is tried when even spacing removes this share of the cost
KEEP_GAIN = 1e-3  # and kept when it costs at least this share less than the first solve


def lower_enough(restart_cost: float, cost: float) -> bool:
    """The restart replaces the first solve only where it costs at least KEEP_GAIN less
    (the same minimum reached again, as on the 10,000-step hexagon, keeps the first)."""
    return bool(np.isfinite(restart_cost) and restart_cost < (1.0 - KEEP_GAIN) * cost)


def spacing_sum_of_squares(shape: np.ndarray) -> float:
    """Eq. (2)'s residuals (mean edge length minus each edge's), summed squared, mm^2."""
    s = np.asarray(shape, dtype=float)
    lengths = np.hypot(*(np.roll(s, -1, axis=0) - s).T)
    return float(np.sum((lengths.mean() - lengths) ** 2))


def evenly_spaced(shape: np.ndarray) -> np.ndarray:
    """The outline through ``shape`` with as many control points spaced evenly by arc
    length (the centroid moves by a fraction of a mm where corners are cut; the solve
    restores the gauge)."""
    return resample_polygon(np.asarray(shape, dtype=float), len(shape))


def spacing_gain(shape: np.ndarray, weight_S: float) -> float:
    """What spacing ``shape``'s points evenly would remove from the spacing term (weight
    ``weight_S``), in cost units (0 where there is nothing to respace)."""
    if weight_S <= 0 or len(shape) < 4 or not np.all(np.isfinite(shape)):
        return 0.0
    return weight_S * (spacing_sum_of_squares(shape)
                       - spacing_sum_of_squares(evenly_spaced(shape)))


def worth_trying(gain: float, cost: float) -> bool:
    """Whether a restart that removes ``gain`` of the spacing term is tried on an estimate
    of ``cost``: at least TRY_SHARE of it."""
    return gain > 0 and np.isfinite(cost) and gain >= TRY_SHARE * cost


# --- does the spacing term, rather than the data, place the outline? ------------------------

RELAX = 0.1  # the check re-solves with the spacing weight times this
DECIDED_MM = 0.2  # the outline may move this much (plus the contact noise's share)
NOISE_FACTOR = 3.0  # ... plus this many times the contact noise the data show
CHECK_MAX_ITER = 50  # the re-solve starts at the result (3-11 iterations measured); an
# unfinished one gives no verdict


def decided_limit_mm(contact_noise_mm: float | None, knots_per_point: float = 1.0) -> float:
    """How far the outline may move when the spacing weight is relaxed, mm:
    :data:`DECIDED_MM` plus :data:`NOISE_FACTOR` times the contact noise the data show over
    the square root of the knots per control point (freed from the regulariser, a stretch
    of outline follows the mean of its own contacts' noise, no more)."""
    noise = contact_noise_mm if contact_noise_mm is not None and np.isfinite(
        contact_noise_mm) else 0.0
    return DECIDED_MM + NOISE_FACTOR * noise / np.sqrt(max(knots_per_point, 1.0))


ADOPT_SHARE = 0.5  # the relaxed estimate is the result where the outline moved more than
# this share of DECIDED_MM (plus the noise allowance) and the data fit it better


def adopt_limit_mm(contact_noise_mm: float | None, knots_per_point: float = 1.0) -> float:
    """How far the outline must move, with the spacing weight relaxed, for the relaxed
    estimate to replace the result (where the data fit it better), mm: ADOPT_SHARE x
    DECIDED_MM plus the same noise allowance as :func:`decided_limit_mm`. Below it the
    regulariser's pull is a small share of the error the limit allows, and the result is
    kept as it is (the shipped 10,000-step triangle and hexagon: 0.035 and 0.077 mm)."""
    return decided_limit_mm(contact_noise_mm, knots_per_point) - (1.0 - ADOPT_SHARE) * DECIDED_MM


MISFIT_SHARE = 0.5  # the relaxed estimate must remove at least this share of the misfit


def excess_misfit_mm(residual_mm: float, noise_mm: float | None) -> float:
    """The contacts' RMS distance from the outline beyond what their own noise explains
    (the sample-to-sample scatter), mm: sqrt(max(residual^2 - noise^2, 0))."""
    n = noise_mm if noise_mm is not None and np.isfinite(noise_mm) else 0.0
    return float(np.sqrt(max(residual_mm ** 2 - n ** 2, 0.0)))


def data_prefer_relaxed(result: Any, relaxed: Any) -> tuple[bool, str]:
    """Whether the contacts prefer the estimate with the spacing weight relaxed: it
    converged, is plausible, its data terms (D+G+F+K+L) are lower, and it removes at least
    MISFIT_SHARE of the result's misfit beyond the contact noise
    (:func:`excess_misfit_mm`). Where the spacing term pulls the outline off its contacts,
    relaxing it removes most of that misfit (simulated triangles and hexagons: 71-100 %);
    where the misfit is the motion model's (the engine's rough triangle: contacts 0.082 to
    0.081 mm, 2 %), the freed outline only bends to absorb it (G 0.34 to 0.50 mm). Returns
    the verdict and its numbers."""
    from tactile_nlp.estimate import physics_choice as choice
    from tactile_nlp.estimate.solver import SUCCESS_STATUSES

    pr, pe = result.plausibility, relaxed.plausibility
    if relaxed.solve.status not in SUCCESS_STATUSES or (pe is not None and not pe.ok):
        return False, "the relaxed solve did not converge to a plausible estimate"
    if pr is None or pe is None or pr.residual_mm is None or pe.residual_mm is None:
        return False, "the contacts' distances from the outline are not known"
    tr, te = choice.term_costs(result), choice.term_costs(relaxed)
    if not tr or not te:
        return False, "the terms' costs are not known"
    dr, de = choice.data_cost(tr), choice.data_cost(te)
    noise = pr.contact_noise_mm
    xr, xe = excess_misfit_mm(pr.residual_mm, noise), excess_misfit_mm(pe.residual_mm, noise)
    text = (f"data terms {dr:.4g} -> {de:.4g}, contacts {pr.residual_mm:.3g} -> "
            f"{pe.residual_mm:.3g} mm RMS from the outline, {xr:.3g} -> {xe:.3g} mm beyond "
            f"their noise; the spacing term {tr.get('S', 0.0):.4g} of the cost "
            f"{result.solve.f:.4g}")
    return bool(de < dr and xr > 0 and xe <= (1.0 - MISFIT_SHARE) * xr), text


SEEN_SHARE = 0.9  # the relaxed estimate only where the contacts covered this share of the
# outline (the coverage warning's): elsewhere the spacing term fills in what no contact saw


def well_seen(coverage: float | None) -> bool:
    """Whether the contacts covered the estimated outline (at least SEEN_SHARE of it)."""
    return coverage is None or coverage >= SEEN_SHARE


def unconfirmed_warning(moved_mm: float, weight_S: float, moved_again_mm: float | None,
                        limit_mm: float) -> str:
    """The note where the relaxed estimate fitted better but its own check did not confirm
    it (the result stays, judged by its own move)."""
    again = ("gave no verdict (the re-solve did not finish)" if moved_again_mm is None else
             f"moved it {moved_again_mm:.3g} mm, over the limit {limit_mm:.3g} mm")
    return (f"the spacing check: with the spacing weight S {RELAX:g} x {weight_S:g} the "
            f"outline moves {moved_mm:.3g} mm and fits the contacts better, but relaxing S "
            f"once more {again}: that estimate is not confirmed and is not the result")


def adopted_warning(moved_mm: float, weight_S: float, why: str) -> str:
    """The note on a result whose spacing weight was relaxed."""
    return (f"the spacing term pulled the outline off its contacts: with the spacing weight S "
            f"{RELAX:g} x {weight_S:g} the estimate moves {moved_mm:.3g} mm and fits the data "
            f"better ({why}); that estimate (S {RELAX * weight_S:g}) is the result")


def undecided_warning(moved_mm: float, limit_mm: float, weight_S: float) -> str:
    """The reason a result is no success when the spacing term places its outline."""
    return (f"the log does not decide the outline: with the spacing weight S {RELAX:g} x "
            f"{weight_S:g} instead of {weight_S:g}, the estimate moves {moved_mm:.3g} mm (G "
            f"of one against the other; limit {limit_mm:.3g} mm: {DECIDED_MM:g} mm + "
            f"{NOISE_FACTOR:g} x the contact noise the data show / sqrt(knots per control "
            "point)): the regularisation, not "
            "the contacts, places the outline (a longer log, more turns around the object, "
            "decides it)")
