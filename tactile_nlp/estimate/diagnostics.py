"""What the pipeline says about an estimate beside its numbers: the physics it used or
estimated (and estimates far from their prior or on a bound), runs of poses the contacts do
not pin down, and how the log's time line was read (result.json: physics, time_line)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from tactile_nlp.base import record
from tactile_nlp.model.mechanics import limit_surface_c

if TYPE_CHECKING:
    from tactile_nlp.config.problem import Problem
    from tactile_nlp.estimate.outcome import Estimate
    from tactile_nlp.nlp.formulation import TactileData


PRIOR_SDS = 2.0  # an estimate further than this many prior sd from its belief is flagged
# a probe offset within this of minus the free-space margin is pinned there: the free-space
# term keeps the probe centre the believed radius minus the margin from the outline, so an
# offset that wants to go lower stops at about -margin (real pushes: -0.49 to -0.56 mm)
MARGIN_PIN_MM = 0.1


def physics_warnings(problem: Problem, result: Estimate) -> list[str]:
    """Estimated physics that ended on a bound or more than PRIOR_SDS prior sd from the
    belief: the data pulled it there, so the model may not fit them (a wrong start, or
    physics the model lacks, absorbed by c or mu_c)."""
    margin = problem.estimation.free_space_margin_mm
    rec = physics_record(result, margin)
    box = _at_box_bound(result)
    w = problem.estimation.weights
    belief_c = problem.estimation.physics.c_scale * rec.c_uniform_mm
    checks = [
        ("c", rec.c_estimated, rec.c_mm, belief_c, belief_c / np.sqrt(max(w.c_prior, 1e-300)),
         "mm", "c_scale x c(uniform pressure) of the estimated shape"),
        ("mu_c", rec.mu_c_estimated, rec.mu_c, problem.estimator_mu_c(),
         1 / np.sqrt(max(w.mu_prior, 1e-300)), "", "the believed mu_c"),
        ("probe_offset", rec.probe_offset_estimated, rec.probe_offset_mm, 0.0,
         1 / np.sqrt(max(w.offset_prior, 1e-300)), "mm", "0"),
    ]
    out = []
    for name, estimated, value, belief, sd, unit, what in checks:
        if not estimated:
            continue
        z = (value - belief) / sd
        shown = f"{value:.4g}{(' ' + unit) if unit else ''}"
        if name == "probe_offset" and name not in box and _at_margin(result, margin):
            out.append(f"physics: the estimated probe_offset = {shown} is on its bound, the "
                       f"free-space margin (-{margin:g} mm, estimation.free_space_margin_mm): "
                       "the free-space term keeps the probe centre the believed radius minus "
                       "the margin from the outline, so the offset cannot go below it whatever "
                       "the data say; the probe may be smaller than believed by more than the "
                       "margin: check the probe radius (or the profile's probe_offset_mm)")
            continue
        if name in rec.at_bound or abs(z) > PRIOR_SDS:
            where = "on its bound" if name in rec.at_bound else f"{abs(z):.1f} prior sd off"
            out.append(f"physics: the estimated {name} = {shown} is {where} (belief: {what}, "
                       f"{belief:.4g}): the data pulled it there; the motion model may not "
                       "fit them (a wrong start, or physics the model lacks): check the shape "
                       "and poses")
    return out


MIN_PINNING = 1.0  # least information sum (n.u)^2 over a run's contact normals, any u


def unpinned_knots(data: TactileData, poses: np.ndarray) -> list[tuple[int, int, np.ndarray]]:
    """Runs of knots tied together by motion relations whose poses the contacts do not pin
    down: (first knot, last knot, the object-frame direction u it can slide along unseen).

    Within a run the motion relations make every pose a function of the first, which the
    run's contacts must fix: along a direction u that no contact normal has a component in
    (all contacts on one edge, or a single knot), nothing does. The test: the smallest
    eigenvalue of sum n n^T over the run's object-frame normals is below MIN_PINNING."""
    out = []
    for a, b in data.segments():
        th = poses[a : b + 1, 2]
        n = data.normal[a : b + 1]
        c, s = np.cos(th), np.sin(th)
        n_obj = np.column_stack([c * n[:, 0] + s * n[:, 1], -s * n[:, 0] + c * n[:, 1]])
        w, v = np.linalg.eigh(n_obj.T @ n_obj)
        if w[0] < MIN_PINNING:
            out.append((int(a), int(b), v[:, 0]))
    return out


def unpinned_warning(result: Estimate, a: int, b: int, u: np.ndarray) -> str:
    """The warning naming the knots (and log rows) of an unpinned run."""
    rows = result.knots
    which = f"knot {a} (log row {rows[a]})" if a == b else (
        f"knots {a}-{b} (log rows {rows[a]}-{rows[b]})")
    return (f"the data do not pin down the pose of {which}: no contact normal there has a "
            f"component along ({u[0]:.2f}, {u[1]:.2f}) (object frame), so the object may "
            "have slid that way unseen; treat these poses as unknown")


def physics_record(result: Estimate, free_space_margin_mm: float | None) -> record.Physics:
    """What the motion model used, and which quantities were estimated. An estimated probe
    offset within MARGIN_PIN_MM of minus ``free_space_margin_mm`` (the problem's
    ``estimation.free_space_margin_mm``; None: no such test) is on a bound too where the
    free-space term is on (its samples in ``result.data``): that term keeps it from going
    lower."""
    free = _free(result)
    ph = result.physics
    at_bound = _at_box_bound(result)
    if "probe_offset" not in at_bound and _at_margin(result, free_space_margin_mm):
        at_bound.append("probe_offset")
    return record.Physics(
        c_mm=float(ph["c"]), c_estimated=free["c"],
        c_uniform_mm=float(limit_surface_c(result.shape)),
        mu_c=float(ph["mu"]), mu_c_estimated=free["mu"],
        probe_offset_mm=float(ph["probe_offset"]), probe_offset_estimated=free["probe_offset"],
        at_bound=at_bound)


def _free(result: Estimate) -> dict[str, bool]:
    """Which physics globals were decision variables."""
    s = result.nlp.structure
    return {"c": s.limit_surface == "free", "mu": s.friction == "free",
            "probe_offset": s.probe_offset == "free"}


def _at_box_bound(result: Estimate) -> list[str]:
    """The estimated globals on (within 1e-6 of the range of) their variable bounds."""
    names = {"c": "c", "mu": "mu_c", "probe_offset": "probe_offset"}
    lay, out = result.nlp.layout, []
    for g, is_free in _free(result).items():
        if is_free:
            i = lay.global_index(g)
            lo, hi = result.lbx[i], result.ubx[i]
            if min(result.physics[g] - lo, hi - result.physics[g]) <= 1e-6 * max(1.0, abs(hi - lo)):
                out.append(names[g])
    return out


def _at_margin(result: Estimate, margin_mm: float | None) -> bool:
    """An estimated probe offset stopped by the free-space term: within MARGIN_PIN_MM of minus
    the margin, with the term on (its samples in the data)."""
    return (margin_mm is not None and _free(result)["probe_offset"]
            and getattr(result.data, "free_space", None) is not None
            and abs(result.physics["probe_offset"] + margin_mm) <= MARGIN_PIN_MM)


def time_line_record(result: Estimate) -> record.TimeLine | None:
    """How the log's time line was read (None: no time line, e.g. a hand-made TactileData)."""
    d = result.data
    if d.timeline is None:
        return None
    return record.TimeLine(
        summary=d.timeline.summary(), counts=d.timeline.counts(),
        knot_intervals=d.n_knots - 1, intervals_bridged=len(d.bridged_intervals),
        intervals_held=len(d.held_intervals), intervals_cut=len(d.cut_intervals),
        unpinned_knots=[[a, b] for a, b, _ in result.unpinned],
        glitch_rows=list(result.glitch_rows))


def time_line_text(result: Estimate) -> str:
    """One line for stderr: what the time line gave the knot intervals."""
    t = time_line_record(result)
    if t is None:
        return "time line: none"
    from tactile_nlp.data.timeline import glitch_rows_text

    glitches = f"{glitch_rows_text(t.glitch_rows)} read as without contact; "
    return (f"{glitches if t.glitch_rows else ''}{t.summary}; of {t.knot_intervals} knot "
            f"intervals {t.intervals_bridged} bridge "
            f"a dropout, {t.intervals_held} hold the object still over a loss, "
            f"{t.intervals_cut} are cut by a gap (weak prior only)")


def knot_intervals_text(result: Estimate) -> str:
    """One line for stderr after the solve: what the time line gave the knot intervals (the
    time line itself is reported before the solve)."""
    t = time_line_record(result)
    if t is None:
        return "time line: none"
    return (f"of {t.knot_intervals} knot intervals {t.intervals_bridged} bridge a dropout, "
            f"{t.intervals_held} hold the object still over a loss, {t.intervals_cut} are "
            "cut by a gap (weak prior only)")
