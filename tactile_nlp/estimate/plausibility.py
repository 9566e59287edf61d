"""Is an estimate a solution? Checks of the last iterate against what the data allow.

IPOPT's status says whether the iterate satisfies its tests, not whether it means anything:
on a log whose poses are barely constrained (most intervals without a motion term) or seen
from one side, a solve can stop "successfully" at a kilometre-wide shape. A quasi-static
object pushed by a probe cannot do what such iterates do, so an estimate is implausible when

- its shape is much larger than the contacts' extent: the estimated outline is more than
  :data:`SHAPE_FACTOR` times as wide as the larger of the contacts' world extent and the
  initial shape (a push seen from one side may grow the shape past the contacts, not by
  orders of magnitude);
- its poses move more than the probe could move them: the centroid's path is longer than
  :data:`TRAVEL_FACTOR` times the probe's path plus :data:`TRAVEL_SLACK_MM` (a push moves
  the object's contact point with the probe, so the centroid at most about twice as fast:
  sticking twists give |v_centroid| <= 2 |v_probe|), or it turns more than
  :data:`TRAVEL_FACTOR` times probe path / (2 c) plus :data:`TURN_SLACK_RAD` (a push at any
  lever arm turns it at most |v_probe| / (2 c));
- its centroid travels more than :data:`PUSH_FACTOR` times the probe's *push* plus
  :data:`TRAVEL_SLACK_MM`: the push is the probe's motion into the object (along the inward
  normal, rows in contact), the only thing that moves a quasi-static object (the simulated
  and engine logs: centroid path 0.6-1.06 x the push over any 25 rows); the probe's path
  alone bounds nothing on a log that slides around the object;
- (shape estimated) its contacts sit further from its outline than the data's noise allows:
  the RMS distance of the knots' contacts (object frame) from the outline exceeds
  :data:`RESIDUAL_FACTOR` times the contacts' sample-to-sample scatter (the white part of
  the contact noise, :func:`contact_noise_mm`) plus :data:`RESIDUAL_FLOOR_MM` (the model's
  own error on smooth data, slow along the log: up to 0.2 mm on the engine logs measured);
- (soft motion) by some knot it has turned by a factor of more than :data:`MOTION_RATIO`
  more or less than the pushing model predicts for it, beyond :data:`MOTION_SLACK_RAD`:
  accumulated from the first knot, the gap D between the estimate's rotation E and the
  model's prediction M from the same poses and contacts (:func:`motion_drift`: the logged
  ones, or with contacts from the probe those it puts on the outline at the poses)
  exceeds (MOTION_RATIO - 1) x the smaller of |E| and |M| there plus the slack. Soft motion
  trades the motion model against the contacts; where the two disagree by that much it
  settled between them, and neither is the answer (a simulated square with 0.2 mm of
  probe noise: rotations that jitter by up to 2 rad a knot, G 11 mm; a real hexagon push
  with truth-free contacts: 0.57 rad where the model gives 0.14 and the Vicon 0.15, G 7.2
  mm; the simulated square's soft solves of G 7-9 mm: the model turns it 2.9 rad, the
  estimate 0.25). On real pushes (results/motion_check.md, benchmarks/motion_check.py)
  none of 14 solves with the Vicon's contacts is flagged (largest excess 0.05 rad), 4 of 12
  with the force sensor's are (G 2.8-15.7 mm; the 8 others 0.9-7.4 mm), and the Vicon
  poses' own excess is at most 0.04 rad (limit 0.1); on the hexagon push of docs/data.md
  it is 0.13 rad: there contacts and model disagree whatever the poses;
- across an interval cut by a gap in the log (the motion chain has no term there, only the
  weak gap prior), its pose jumps further than the probe could move it: c |dtheta| or
  |dx, dy| exceeds the gap prior's own bound, the probe's travel s over the interval
  (docs/data.md: c |dtheta| <= s, twice what a push over s can turn it), by more than
  :data:`GAP_SLACK_MM` (a noisy hexagon log with a 20-row gap, docs/data.md: the estimate
  turned 52 deg across it, c |dtheta| = 22-32 mm against s = 12 mm, and stayed 55 deg off,
  G 1.5-3.8 mm, exit 0; the right minimum turns 1.2 deg there, c |dtheta| = 0.7 mm);
- (a force stream) its centroid does not move along the force the probe pushes it with:
  the pushing model's limit surface (an ellipsoid about the pose's origin, the centroid)
  moves the centroid parallel to the contact force, whether the contact sticks or slides,
  so the angle between the measured force on the object and the estimate's centroid
  displacement over each motion interval (intervals moving at least
  :data:`FORCE_STEP_MM`, weighted by their displacement) should be the force sensor's
  scatter (its direction's quartiles within about 4 deg while the probe sticks,
  results/real_contact.md). A mean beyond ``estimation.force_check_deg`` (default
  :data:`FORCE_ANGLE_DEG`) over at least
  :data:`FORCE_INTERVALS` intervals says the model's physics do not hold for this push
  (the real object does not move along its force) or the estimate does not: either way
  the model carries the poses where the contacts leave them free, and the answer is
  not to be trusted. On the 15 held-out real pushes of results/real_truthfree.md (truth-free
  contacts, results/real_force_motion.md) the three default estimates within 1.5 mm and
  1.5 deg move 2.4-11.4 deg off the force; the five over the limit are 4.2-6.7 mm and
  2.4-8.1 deg off the Vicon, and the other checks passed all five; the Vicon poses
  themselves lie 19.7-37.2 deg off on three butterfly pushes, so there the model's
  physics do not hold. The limit was chosen on those pushes; on 7 others it refuses only the
  worst of the 7 defaults that miss 1.5 mm / 1.5 deg, and passes estimates 4.2-7.1 mm off
  at 11-14 deg (results/real_force_check_holdout.md): a weak line, not a guarantee. Logs
  without a force stream are not checked;
- (shape estimated) its outline is no outline of an object: it crosses itself, or a control
  point is a needle, the outline turning back at it by more than 180 - :data:`SPIKE_ANGLE_DEG`
  degrees (its inner angle between the two neighbours under that; :func:`outline_spikes`).
  No corner of the shapes of the real-push dataset is that sharp (the sharpest triangle's is
  35.5 deg), and concave outlines pass (the butterfly's, 16 points on it: 120 deg and more);
  ten real hexagon pushes solved at subsample 7 gave a needle of 20.6 deg with the untouched
  sides 20-30 mm inside, and every other check passed it;
- its hard constraints are violated by more than :data:`CONSTRAINT_TOL` (mm, rad);
- it is not finite.

:func:`check` returns the problems found, each as one sentence with the numbers, plus the
figures a reader needs to see why (the share of intervals with a motion term; how much of
the outline the contacts covered: :func:`outline_coverage`). :func:`check_track` makes the
blow-up checks alone (not finite, shape, travel, turn, c, gap, push) on the online
tracker's estimate (:mod:`tactile_nlp.online.track_check`), with the same limits and
messages. Units: mm and rad.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from types import SimpleNamespace
from typing import Any

import numpy as np

from tactile_nlp.model.geometry import (
    point_polygon_distance,
    point_set_diameter,
    polygon_perimeter,
    polygon_self_intersections,
)

SHAPE_FACTOR = 5.0
TRAVEL_FACTOR = 4.0
TRAVEL_SLACK_MM = 2.0
TURN_SLACK_RAD = 0.2
CONSTRAINT_TOL = 1e-4
# no success, but a start for later stages (and no reason for a restart)
NOT_BLOW_UPS = ("constraints", "residual", "motion", "force", "outline")
PUSH_FACTOR = 3.0
RESIDUAL_FACTOR = 3.0
RESIDUAL_FLOOR_MM = 0.3
MOTION_RATIO = 3.0
MOTION_SLACK_RAD = 0.1
FORCE_ANGLE_DEG = 15.0  # the force check's limit on the mean angle of the centroid's motion
FORCE_STEP_MM = 0.3  # ... over the motion intervals that move the centroid at least this
FORCE_INTERVALS = 5  # ... where there are at least this many (else no check)
SPIKE_ANGLE_DEG = 25.0  # a control point whose inner angle is sharper than this: a needle
GAP_SLACK_MM = 2.0  # the gap prior is a soft hinge: a turn or travel this far past its bound


_FEW_MOTION_NOTE = ("only {} of {} intervals have a motion term (t jumps of more than 1.5 x "
                    "the median spacing read as contact losses), so the poses are hardly "
                    "constrained")


@dataclass
class Plausibility:
    """The figures of :func:`check` and the problems found (empty: plausible)."""

    problems: list[str] = field(default_factory=list)
    # per problem: "nonfinite", "shape", "travel", "turn", "c", "push", "gap" (a blow-up),
    # "residual", "motion", "force", "outline" or "constraints"
    codes: list[str] = field(default_factory=list)
    shape_extent_mm: float | None = None  # widest distance between control points
    contact_extent_mm: float | None = None  # widest distance between observed contacts, world
    centroid_path_mm: float | None = None  # the estimated centroid's path length
    turn_path_rad: float | None = None  # sum of |theta_j+1 - theta_j|
    probe_path_mm: float | None = None  # the probe's path length over the knots' rows
    probe_push_mm: float | None = None  # its motion into the object over those rows
    residual_mm: float | None = None  # RMS distance of the closest 90 % of the knots' contacts
    contact_noise_mm: float | None = None  # the contacts' sample-to-sample scatter (white)
    motion_intervals: int = 0  # intervals with a motion term
    intervals: int = 0
    coverage: float | None = None  # fraction of the estimated outline the contacts touched
    # the spacing check (tactile_nlp.estimate.stages.SpacingCheck, mode PS): how far the
    # outline moved with the spacing weight relaxed, the limit, and that re-solve's
    # iterations, status and IPOPT time (s)
    spacing_moved_mm: float | None = None
    spacing_limit_mm: float | None = None
    spacing_check: dict[str, Any] | None = None
    # the outline's sharpest inner angle at a control point (deg; shape estimated)
    outline_min_angle_deg: float | None = None
    # soft motion: the largest accumulated departure of the estimate from the motion model
    # over the motion intervals (rotation, rad; translation, mm) and the largest accumulated
    # motion the model predicts from the same poses (:func:`motion_drift`)
    motion_drift_rad: float | None = None
    model_turn_rad: float | None = None
    estimate_turn_rad: float | None = None  # the estimate's largest accumulated rotation
    # the largest excess of |D| over (MOTION_RATIO - 1) x the smaller accumulated rotation
    # at the same knot (rad; flagged above MOTION_SLACK_RAD)
    motion_excess_rad: float | None = None
    motion_drift_mm: float | None = None
    model_travel_mm: float | None = None
    # soft motion, mode PS: the hard-motion re-solve from the estimate
    # (tactile_nlp.estimate.stages.HardCheck): its status, iterations, IPOPT time (s),
    # whether it passed every check, its largest pose differences (rad, mm) and residual (mm)
    hard_check: dict[str, Any] | None = None
    # the intervals cut by a gap: the largest excess of c |dtheta| or |dx, dy| over the
    # probe's travel across one (mm; flagged above GAP_SLACK_MM), and that interval's figures
    gap_excess_mm: float | None = None
    gap_worst: dict[str, Any] | None = None
    # a force stream: the displacement-weighted mean angle (deg) between the measured force
    # on the object and the estimate's centroid displacement over the motion intervals that
    # move it at least FORCE_STEP_MM, and how many such intervals there were
    force_motion_deg: float | None = None
    force_intervals: int | None = None
    # the centroid's path and the turn are summed over every this-many-th knot (1: every
    # knot; a track: its window, see check_track)
    path_stride_knots: int = 1

    @property
    def ok(self) -> bool:
        return not self.problems

    @property
    def blow_up(self) -> bool:
        """A problem other than violated constraints (which an unconverged iterate has) or a
        poor fit (which a solve with known physics on data it does not fit has: a later
        stage that estimates the physics starts from it)."""
        return any(c not in NOT_BLOW_UPS for c in self.codes)

    def add(self, code: str, text: str) -> None:
        self.codes.append(code)
        self.problems.append(text)

    def drop(self, code: str) -> None:
        """Forget the problems of one kind (e.g. a capped stage's violated constraints)."""
        keep = [(c, p) for c, p in zip(self.codes, self.problems) if c != code]
        self.codes, self.problems = [c for c, _ in keep], [p for _, p in keep]

    def to_dict(self) -> dict[str, Any]:
        return {k: v for k, v in self.__dict__.items()}


def _diameter(points: np.ndarray) -> float:
    """The extent of a point set, mm (its diameter; 0 for none). The pairwise form took
    O(N^2) memory: 1.6 GB at T = 10,000 knots, 149 GB at 100,000."""
    p = np.asarray(points, dtype=float)
    return point_set_diameter(p) if len(p) else 0.0


def _arc_positions(shape: np.ndarray, poses: np.ndarray, contact: np.ndarray,
                   chunk: int = 20_000) -> np.ndarray:
    """(T,) arc length (mm, from the first control point) of each knot's contact projected
    on the outline in its pose's object frame: the closest boundary point (the first
    closest edge, as :func:`closest_boundary_point`), placed on the first edge that holds
    it. Vectorised over the knots in chunks (one Python iteration per knot took 16 s at
    T = 100,000)."""
    nxt = np.roll(shape, -1, axis=0)
    e = nxt - shape
    seg = np.hypot(e[:, 0], e[:, 1])
    start = np.r_[0.0, np.cumsum(seg)[:-1]]
    len2 = e[:, 0] ** 2 + e[:, 1] ** 2
    out = np.empty(len(poses))
    for lo in range(0, len(poses), chunk):
        q, c = poses[lo:lo + chunk], contact[lo:lo + chunk]
        cs, sn = np.cos(q[:, 2]), np.sin(q[:, 2])
        d = c - q[:, :2]
        px = (cs * d[:, 0] + sn * d[:, 1])[:, None]
        py = (-sn * d[:, 0] + cs * d[:, 1])[:, None]
        u = np.fmin(np.fmax(((px - shape[:, 0]) * e[:, 0] + (py - shape[:, 1]) * e[:, 1])
                            / len2, 0.0), 1.0)
        qx, qy = shape[:, 0] + u * e[:, 0], shape[:, 1] + u * e[:, 1]
        dist = np.sqrt((px - qx) ** 2 + (py - qy) ** 2)
        rows = np.arange(len(q))
        k = np.argmin(dist, axis=1)  # the first closest edge
        bx, by = qx[rows, k][:, None], qy[rows, k][:, None]
        on = (np.hypot(bx - shape[:, 0], by - shape[:, 1])
              + np.hypot(bx - nxt[:, 0], by - nxt[:, 1]) - seg)
        i = np.argmin(on, axis=1)
        out[lo:lo + chunk] = start[i] + np.hypot(bx[:, 0] - shape[i, 0], by[:, 0] - shape[i, 1])
    return out


def outline_coverage(shape: np.ndarray, poses: np.ndarray, contact: np.ndarray,
                     max_step_mm: float | None = None) -> float:
    """Fraction (0-1) of the outline's perimeter the contacts touched: each knot's contact,
    in the object frame of its pose, projected on the outline; the arc between the
    projections of consecutive knots counts as touched (the probe slid over it) when it is
    shorter than ``max_step_mm`` (default: 3 x the median arc between knots, at least 1 mm).
    """
    shape = np.asarray(shape, dtype=float)
    perim = float(polygon_perimeter(shape))
    if not np.isfinite(perim) or perim <= 0:
        return 0.0
    s = _arc_positions(shape, np.asarray(poses, dtype=float), np.asarray(contact, dtype=float))
    step = (s[1:] - s[:-1] + perim / 2) % perim - perim / 2  # shortest signed arc
    limit = max_step_mm or max(1.0, 3.0 * float(np.median(np.abs(step)))) if len(step) else 1.0
    bins = np.zeros(720, dtype=bool)  # the perimeter in 720 arcs
    kept = np.abs(step) <= limit
    a, d = s[:-1][kept], step[kept]
    lo = np.floor(np.minimum(a, a + d) / perim * 720).astype(np.int64)
    hi = np.ceil(np.maximum(a, a + d) / perim * 720).astype(np.int64)
    span = np.minimum(hi - lo, 720)
    for off in range(int(span.max()) + 1 if len(span) else 0):  # bins lo .. hi of each step
        bins[(lo[span >= off] + off) % 720] = True
    bins[(s / perim * 720).astype(np.int64) % 720] = True  # every contact: its own arc
    return float(bins.mean())


def constraint_words(nlp: Any) -> str:
    """What the NLP's equality constraints are, for a message: the motion model's when it is
    hard, else only the outline's centroid at the object-frame origin."""
    structure = getattr(nlp, "structure", None)
    if structure is not None and getattr(structure, "motion", "hard") == "soft":
        return "centroid constraints (the outline's centroid at the object origin)"
    return "hard constraints"


def probe_push_mm(probe: np.ndarray, normal: np.ndarray, in_contact: np.ndarray | None,
                  first: int, last: int) -> float:
    """The probe's motion into the object from row ``first`` to ``last``, mm: the sum of
    each step's component along the inward normal of the row it starts from, over steps
    that start in contact."""
    rows = slice(first, last + 1)
    dp = np.diff(probe[rows], axis=0)
    n = normal[rows][:-1]
    push = np.maximum(0.0, -np.einsum("ij,ij->i", dp, n))
    if in_contact is not None:
        push = np.where(in_contact[rows][:-1], push, 0.0)
    return float(np.sum(push[np.isfinite(push)]))


def contact_noise_mm(contact: np.ndarray, normal: np.ndarray,
                     in_contact: np.ndarray | None = None) -> float:
    """The contacts' sample-to-sample scatter, mm: the robust standard deviation (MAD) of
    the second difference of three consecutive contacts along the middle one's normal, over
    sqrt(6) (white noise of sd s gives sd s sqrt(6)). It is the white part of the contact
    noise only: an error that varies slowly along the log (the engine logs' contact sits
    0-1 mm off the probe circle, changing over many rows) cancels in a second difference,
    so a probe sliding along a smooth outline gives nearly none (0 on the simulated logs,
    < 1e-4 mm on the engine's); :data:`RESIDUAL_FLOOR_MM` stands for the slow part."""
    c, n = np.asarray(contact, dtype=float), np.asarray(normal, dtype=float)
    if len(c) < 3:
        return 0.0
    ok = np.ones(len(c) - 2, dtype=bool)
    if in_contact is not None:
        ok = in_contact[2:] & in_contact[1:-1] & in_contact[:-2]
    a = np.einsum("ij,ij->i", c[2:] - 2 * c[1:-1] + c[:-2], n[1:-1])[ok]
    a = a[np.isfinite(a)]
    if not len(a):
        return 0.0
    return float(1.4826 * np.median(np.abs(a - np.median(a))) / np.sqrt(6.0))


RESIDUAL_KEEP = 0.9  # the residual check reads the closest 90 % of the contacts


def fit_residual_mm(shape: np.ndarray, poses: np.ndarray, contact: np.ndarray,
                    keep: float = RESIDUAL_KEEP) -> float:
    """The RMS distance (mm) of the knots' contacts, in the object frame of their poses,
    from the outline through the control points, over the closest ``keep`` of them (a few
    outliers, which a robust loss is there to ignore, do not make a good fit implausible;
    a wrong fit moves most contacts off the outline)."""
    d = np.asarray(contact, dtype=float) - poses[:, :2]
    cs, sn = np.cos(poses[:, 2]), np.sin(poses[:, 2])
    p = np.column_stack([cs * d[:, 0] + sn * d[:, 1], -sn * d[:, 0] + cs * d[:, 1]])
    dist = np.sort(point_polygon_distance(p, shape))
    n = max(1, int(np.ceil(keep * len(dist))))
    return float(np.sqrt(np.mean(dist[:n] ** 2)))


def probe_gaps_mm(shape: np.ndarray, poses: np.ndarray, probe: np.ndarray,
                  radius_mm: float) -> np.ndarray:
    """(T,) each knot's probe centre, in the object frame of its pose, its signed distance
    to the outline (positive outside) minus ``radius_mm`` (the probe radius plus its
    offset): the residual of contacts from the probe (0 where the probe touches the
    outline; the contact they imply always lies on it)."""
    from tactile_nlp.model.geometry import points_in_polygon

    d = np.asarray(probe, dtype=float) - poses[:, :2]
    cs, sn = np.cos(poses[:, 2]), np.sin(poses[:, 2])
    p = np.column_stack([cs * d[:, 0] + sn * d[:, 1], -sn * d[:, 0] + cs * d[:, 1]])
    dist = point_polygon_distance(p, shape)
    return np.where(points_in_polygon(p, shape), -dist, dist) - radius_mm


def probe_fit_residual_mm(shape: np.ndarray, poses: np.ndarray, probe: np.ndarray,
                          radius_mm: float, keep: float = RESIDUAL_KEEP) -> float:
    """:func:`fit_residual_mm` of contacts from the probe: the RMS of the closest ``keep``
    of :func:`probe_gaps_mm` in size."""
    gap = np.sort(np.abs(probe_gaps_mm(shape, poses, probe, radius_mm)))
    n = max(1, int(np.ceil(keep * len(gap))))
    return float(np.sqrt(np.mean(gap[:n] ** 2)))


def _every(out: Plausibility) -> str:
    """How a path was summed, for a message ("" where knot by knot)."""
    k = out.path_stride_knots
    return "" if k <= 1 else f" (every {k}th knot)"


def outline_spikes(shape: np.ndarray) -> tuple[float, int, list[tuple[int, int]]]:
    """The outline's sharpest inner angle at a control point (deg, between the edges to its
    two neighbours: 180 on a straight run, 90 at a square's corner, near 0 at a needle), that
    point's index, and the pairs of edges that cross (:func:`polygon_self_intersections`)."""
    v = np.asarray(shape, dtype=float)
    u, w = np.roll(v, 1, axis=0) - v, np.roll(v, -1, axis=0) - v
    norm = np.hypot(*u.T) * np.hypot(*w.T)
    cos = np.sum(u * w, axis=1) / np.where(norm > 0, norm, 1.0)
    angle = np.degrees(np.arccos(np.clip(np.where(norm > 0, cos, -1.0), -1.0, 1.0)))
    i = int(np.argmin(angle))
    return float(angle[i]), i, polygon_self_intersections(v)


def check_outline(out: Plausibility, shape: np.ndarray) -> None:
    """The outline check (see the module docstring): a self-crossing outline or a needle
    (a control point's inner angle under :data:`SPIKE_ANGLE_DEG`) is a problem "outline"."""
    angle, i, crossings = outline_spikes(shape)
    out.outline_min_angle_deg = angle
    v = np.asarray(shape, dtype=float)
    if crossings:
        a, b = crossings[0]
        out.add("outline", f"the outline crosses itself ({len(crossings)} pair(s) of edges, "
                f"e.g. the edges from control points {a} and {b}): no object's outline")
    if angle < SPIKE_ANGLE_DEG:
        out.add("outline", f"the outline has a needle at control point {i} ({v[i, 0]:.4g}, "
                f"{v[i, 1]:.4g}) mm: it turns back there, an inner angle of {angle:.3g} deg "
                f"(limit {SPIKE_ANGLE_DEG:g} deg; a smooth outline's or a triangle's corner is "
                "wider)")


def _check_push(out: Plausibility, push_mm: float) -> None:
    """The push check (see the module docstring): the centroid's path against
    :data:`PUSH_FACTOR` times the probe's push into the object (``push_mm``)."""
    out.probe_push_mm = push_mm
    limit = PUSH_FACTOR * push_mm + TRAVEL_SLACK_MM
    if out.centroid_path_mm is not None and out.centroid_path_mm > limit:
        out.add("push", f"the object's centroid travels {out.centroid_path_mm:.4g} mm"
                f"{_every(out)} while "
                f"the probe pushes {push_mm:.4g} mm into it (limit {limit:.4g} mm:"
                f" {PUSH_FACTOR:g} x the push + {TRAVEL_SLACK_MM:g} mm)")


def _check_data_fit(out: Plausibility, shape: np.ndarray, poses: np.ndarray, data: Any,
                    rows: Any, residual: bool = True, probe_offset_mm: float = 0.0,
                    probe_radius_mm: float | None = None) -> None:
    """The push and (with ``residual``) residual checks; ``rows``: the estimator log (probe,
    contact, normal and in_contact of every row). With a known outline (mode P) the
    residuals measure the poses' error, and a held first pose measured 0.36 mm off gives
    that much: no check there. The contacts are read as the model reads them: moved by the
    probe offset along their normals (an estimated offset; the engine's square believing a
    5.5 mm probe: offset -0.46 mm, G 0.33 mm, and its contacts as logged 0.44 mm from the
    outline, over the limit). With contacts from the probe (``probe_radius_mm``: the probe
    radius the estimator believes) the residual is the probe centre's distance to the
    outline minus that radius and the offset (:func:`probe_fit_residual_mm`), the noise the
    probe centres' own scatter along the normals: what that NLP measures."""
    probe, contact, normal, in_contact = rows
    k0, k1 = int(data.knots[0]), int(data.knots[-1])
    _check_push(out, probe_push_mm(probe, normal, in_contact, k0, k1))
    sel = slice(k0, k1 + 1)
    measured = contact if probe_radius_mm is None else probe
    out.contact_noise_mm = contact_noise_mm(measured[sel], normal[sel],
                                            None if in_contact is None else in_contact[sel])
    if probe_radius_mm is not None:
        out.residual_mm = probe_fit_residual_mm(shape, poses, probe[np.asarray(data.knots)],
                                                probe_radius_mm + probe_offset_mm)
    else:
        contacts = np.asarray(data.contact, dtype=float)
        if probe_offset_mm:
            contacts = contacts - probe_offset_mm * np.asarray(data.normal, dtype=float)
        out.residual_mm = fit_residual_mm(shape, poses, contacts)
    limit = RESIDUAL_FACTOR * out.contact_noise_mm + RESIDUAL_FLOOR_MM
    if residual and out.residual_mm > limit:
        out.add("residual", f"the contacts sit {out.residual_mm:.3g} mm (RMS of the closest "
                f"{100 * RESIDUAL_KEEP:.0f} %) from the "
                f"estimated outline (limit {limit:.3g} mm: {RESIDUAL_FACTOR:g} x the "
                f"contacts' sample-to-sample scatter {out.contact_noise_mm:.3g} mm + "
                f"{RESIDUAL_FLOOR_MM:g} mm for an error that varies slowly along the log, "
                "which the scatter does not show): the estimate does not fit its data (a "
                "wrong local minimum?)")


def motion_gaps(nlp: Any, x: np.ndarray, p: np.ndarray) -> np.ndarray | None:
    """(M, 3) the motion model's gap on each motion interval at the solution x: pose j+1
    minus the prediction from pose j (x, y mm; theta rad), the soft motion terms K and L
    unweighted; None where they are not costs (hard motion: they are constraints) or a
    weight is 0 (the gap is then not in the residuals)."""
    import casadi as ca

    blocks = getattr(nlp, "residual_blocks", {})
    # the logged contacts' motion terms, or (contacts from the probe) the probe's: the same
    # gap, the same weights (a problem with contacts from the probe had no motion check)
    names = next((kl for kl in (("K", "L"), ("K_probe", "L_probe"))
                  if kl[0] in blocks and kl[1] in blocks), None)
    if names is None:
        return None
    w = dict(zip(nlp.layout.weight_keys, np.asarray(p)[nlp.layout.p_fields["weights"]]))
    keys = {t.name: t.weight.key for t in nlp.terms if t.weight is not None}
    wk, wl = float(w[keys[names[0]]]), float(w[keys[names[1]]])
    if not (wk > 0 and wl > 0):
        return None
    f = ca.Function("motion_rows", [nlp.x, nlp.p],
                    [nlp.residuals[blocks[names[0]]], nlp.residuals[blocks[names[1]]]])
    k, l_ = (np.asarray(v, dtype=float).ravel() for v in f(x, p))
    return np.column_stack([k.reshape(-1, 2) / np.sqrt(wk), l_ / np.sqrt(wl)])


LOGGED_CONTACTS = "the logged contacts"
PROBE_CONTACTS = ("the contacts from the probe at those poses (the logged contacts only "
                  "started the solve)")


def motion_contacts(nlp: Any) -> str:
    """Which contacts the motion model's gaps (:func:`motion_gaps`) were taken with, for the
    soft-motion check's sentence: the logged ones (K, L) or, with contacts from the probe
    (K_probe, L_probe), those the probe puts on the outline at the estimated poses."""
    blocks = getattr(nlp, "residual_blocks", {}) or {}
    return PROBE_CONTACTS if "K_probe" in blocks and "K" not in blocks else LOGGED_CONTACTS


def motion_drift(poses: np.ndarray, intervals: Any, gaps: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(D, E, M), each (M, 3) at the end of every motion interval (``intervals``: interval
    j from knot j to j+1; ``gaps`` (M, 3): :func:`motion_gaps`), accumulated from the first:
    D the gaps (how far the estimate's rotation and translation have run from what the
    motion model predicts from the same poses and the logged contacts), E the estimate's
    own motion, M the model's (E = M + D). The gaps telescope: a pose that jitters about a
    correct path adds its jitter, not a random walk."""
    j = np.asarray(list(intervals), dtype=int)
    dq = poses[j + 1] - poses[j]
    d, e = np.cumsum(gaps, axis=0), np.cumsum(dq, axis=0)
    return d, e, e - d


def _check_motion(out: Plausibility, poses: np.ndarray, data: Any, gaps: np.ndarray,
                  contacts: str = LOGGED_CONTACTS) -> None:
    """The soft-motion check (see the module docstring): the estimate's accumulated rotation
    against the pushing model's for it, knot by knot, a factor MOTION_RATIO either way
    (``contacts``: which contacts the model's prediction used, :func:`motion_contacts`)."""
    d, e, m = motion_drift(poses, data.motion_intervals, gaps)
    out.motion_drift_rad = float(np.max(np.abs(d[:, 2])))
    out.model_turn_rad = float(np.max(np.abs(m[:, 2])))
    out.estimate_turn_rad = float(np.max(np.abs(e[:, 2])))
    out.motion_drift_mm = float(np.max(np.hypot(d[:, 0], d[:, 1])))
    out.model_travel_mm = float(np.max(np.hypot(m[:, 0], m[:, 1])))
    excess = np.abs(d[:, 2]) - (MOTION_RATIO - 1.0) * np.minimum(np.abs(m[:, 2]),
                                                                 np.abs(e[:, 2]))
    i = int(np.argmax(excess))
    out.motion_excess_rad = float(excess[i])
    knot = int(list(data.motion_intervals)[i]) + 1
    if out.motion_excess_rad > MOTION_SLACK_RAD:
        limit = abs(d[i, 2]) - out.motion_excess_rad + MOTION_SLACK_RAD
        out.add("motion", f"by knot {knot} the estimate has turned {e[i, 2]:.3g} rad where "
                f"the pushing model, from the same poses and {contacts}, turns it "
                f"{m[i, 2]:.3g} rad: the two part by {abs(d[i, 2]):.3g} rad (limit "
                f"{limit:.3g} rad: {MOTION_RATIO:g} x either way + {MOTION_SLACK_RAD:g} rad); "
                "the soft motion settled between contacts and a motion model that disagree "
                "(a wrong local minimum, or contacts or physics the model does not fit)")


def _check_gaps(out: Plausibility, poses: np.ndarray, c: float, data: Any) -> None:
    """The cut intervals' check (see the module docstring): each pose change across a gap
    against the gap prior's bound, the probe's travel s over the interval."""
    cuts = [int(j) for j in getattr(data, "cut_intervals", ()) or ()]
    travel = getattr(data, "travel", None)
    if not cuts or travel is None or not c > 0:
        return
    j = np.asarray(cuts)
    dq = poses[j + 1] - poses[j]
    s = np.asarray(travel, dtype=float)[j]
    turn, move = c * np.abs(dq[:, 2]), np.hypot(dq[:, 0], dq[:, 1])
    excess = np.maximum(turn, move) - s
    i = int(np.argmax(excess))
    knots = np.asarray(data.knots)
    rows = (int(knots[j[i]]), int(knots[j[i] + 1]))
    out.gap_excess_mm = float(excess[i])
    out.gap_worst = {"interval": int(j[i]), "rows": list(rows), "travel_mm": float(s[i]),
                     "turn_rad": float(dq[i, 2]), "move_mm": float(move[i])}
    if out.gap_excess_mm <= GAP_SLACK_MM:
        return
    what = (f"turns {np.degrees(dq[i, 2]):.3g} deg (c |dtheta| = {turn[i]:.3g} mm at c = "
            f"{c:.3g} mm) where a push over the probe's travel there turns it at most "
            f"{np.degrees(s[i] / c):.3g} deg (the gap prior's bound c |dtheta| <= s, "
            f"s = {s[i]:.3g} mm)" if turn[i] >= move[i] else
            f"moves {move[i]:.3g} mm where the probe travels {s[i]:.3g} mm (the gap prior's "
            "bound |dx, dy| <= s)")
    out.add("gap", f"across the gap between log rows {rows[0]} and {rows[1]} (knots {j[i]} "
            f"and {j[i] + 1}, an interval the motion model does not cover) the estimate "
            f"{what}, {out.gap_excess_mm:.3g} mm past it (limit {GAP_SLACK_MM:g} mm): its "
            "poses jump across the gap, a wrong local minimum")


def force_motion_angles(poses: np.ndarray, intervals: Any, force: np.ndarray
                        ) -> tuple[np.ndarray, np.ndarray]:
    """(angles in rad, displacements in mm) of the motion intervals (``intervals``: interval
    j from knot j to j+1) between the measured force on the object (minus the logged probe
    force ``force`` (K, 2) at the knots, averaged over the interval's two ends) and the
    centroid's displacement; intervals without a finite, non-zero force are left out."""
    j = np.asarray(list(intervals), dtype=int)
    if not len(j):
        return np.zeros(0), np.zeros(0)
    d = poses[j + 1, :2] - poses[j, :2]
    f = -0.5 * (np.asarray(force[j], dtype=float) + np.asarray(force[j + 1], dtype=float))
    ok = np.all(np.isfinite(f), axis=1) & (np.hypot(f[:, 0], f[:, 1]) > 0)
    d, f = d[ok], f[ok]
    ang = np.arctan2(d[:, 0] * f[:, 1] - d[:, 1] * f[:, 0], d[:, 0] * f[:, 0] + d[:, 1] * f[:, 1])
    return np.abs(ang), np.hypot(d[:, 0], d[:, 1])


def _check_force(out: Plausibility, poses: np.ndarray, data: Any, force: np.ndarray,
                 limit_deg: float = FORCE_ANGLE_DEG) -> None:
    """The force check (see the module docstring): the estimate's centroid moves along the
    measured force on the object, within ``limit_deg`` on the displacement-weighted mean."""
    ang, step = force_motion_angles(poses, data.motion_intervals, force)
    keep = step >= FORCE_STEP_MM
    out.force_intervals = int(np.sum(keep))
    if out.force_intervals < FORCE_INTERVALS:
        return
    out.force_motion_deg = float(np.degrees(np.sum(ang[keep] * step[keep]) / np.sum(step[keep])))
    if out.force_motion_deg > limit_deg:
        out.add("force", f"the estimated centroid moves {out.force_motion_deg:.3g} deg off the "
                f"measured force on the object (mean over {out.force_intervals} intervals "
                f"weighted by their motion; limit {limit_deg:g} deg, estimation.force_check_deg): "
                "the pushing "
                "model moves it along the force, so its physics do not hold for this push "
                "or the estimate does not follow the data")
def _check_poses(shape: np.ndarray, poses: np.ndarray, c: float, data: Any,
                 probe_path_mm: float, initial_shape: np.ndarray,
                 shape_known: bool, stride: int = 1) -> Plausibility:
    """The checks that read the estimate and the probe's path only (not finite, shape,
    travel, turn, c, gap; see the module docstring): the batch's and the tracker's. The
    centroid's path and the turn are summed over every ``stride``-th knot (and the last)."""
    out = Plausibility(intervals=int(data.n_knots - 1),
                       motion_intervals=int(len(data.motion_intervals)))
    x = np.concatenate([np.ravel(shape), np.ravel(poses), [c]])
    if not np.all(np.isfinite(x)):
        out.add("nonfinite", "the estimate is not finite (NaN or infinite values)")
        return out
    out.contact_extent_mm = _diameter(data.contact)
    out.shape_extent_mm = _diameter(shape)
    out.probe_path_mm = probe_path_mm
    idx = np.unique(np.r_[np.arange(0, len(poses), max(1, stride)), len(poses) - 1])
    out.path_stride_knots = max(1, stride)
    dq = np.diff(np.asarray(poses)[idx], axis=0)
    out.centroid_path_mm = float(np.sum(np.hypot(dq[:, 0], dq[:, 1])))
    out.turn_path_rad = float(np.sum(np.abs(dq[:, 2])))
    if not shape_known:
        scale = max(out.contact_extent_mm, _diameter(initial_shape))
        if out.shape_extent_mm > SHAPE_FACTOR * scale:
            out.add("shape",
                f"the shape is {out.shape_extent_mm:.4g} mm across, the contacts span "
                f"{out.contact_extent_mm:.4g} mm (limit {SHAPE_FACTOR:g} x "
                f"{scale:.4g} mm, the larger of that and the initial shape)")
    limit = TRAVEL_FACTOR * out.probe_path_mm + TRAVEL_SLACK_MM
    if out.centroid_path_mm > limit:
        out.add("travel", f"the object's centroid travels {out.centroid_path_mm:.4g} mm"
                f"{_every(out)} "
                f"while the probe travels {out.probe_path_mm:.4g} mm (limit {limit:.4g} mm)")
    if c > 0:
        turn = TRAVEL_FACTOR * out.probe_path_mm / (2 * c) + TURN_SLACK_RAD
        if out.turn_path_rad > turn:
            out.add("turn", f"the object turns {out.turn_path_rad:.4g} rad in all"
                    f"{_every(out)} while the "
                    f"probe travels {out.probe_path_mm:.4g} mm at c = {c:.4g} mm (limit "
                    f"{turn:.4g} rad)")
    else:
        out.add("c", f"the limit-surface constant c = {c:.4g} mm is not positive")
    _check_gaps(out, poses, c, data)
    return out


def strided_force_intervals(poses: np.ndarray, force: np.ndarray, motion_intervals: Any,
                            stride: int) -> tuple[np.ndarray, np.ndarray, tuple[int, ...]]:
    """The poses at every ``stride``-th knot (and the last), the force at each (the mean
    of the finite knot forces from it to the next: :func:`force_motion_angles` averages an
    interval's two ends), and the strided intervals whose knot intervals all have a motion
    term (a gap cuts one out)."""
    n = len(poses)
    idx = np.unique(np.r_[np.arange(0, n, max(1, stride)), n - 1])
    moving = np.zeros(max(n - 1, 0), dtype=bool)
    moving[np.asarray(list(motion_intervals), dtype=int)] = True
    f = np.full((len(idx), 2), np.nan)
    for i, k in enumerate(idx):
        seg = force[k : idx[i + 1] if i + 1 < len(idx) else k + 1]
        ok = np.all(np.isfinite(seg), axis=1)
        if ok.any():
            f[i] = seg[ok].mean(axis=0)
    motion = tuple(i for i in range(len(idx) - 1) if moving[idx[i] : idx[i + 1]].all())
    return np.asarray(poses)[idx], f, motion


def check_track(shape: np.ndarray, poses: np.ndarray, c: float, data: Any,
                probe_path_mm: float, probe_push_mm: float, initial_shape: np.ndarray,
                shape_known: bool = False, window_knots: int = 1,
                force: np.ndarray | None = None,
                force_limit_deg: float | None = FORCE_ANGLE_DEG,
                motion_gap: np.ndarray | None = None) -> Plausibility:
    """The plausibility of a track (the online tracker's final shape and each knot's pose
    as last estimated): the batch's blow-up checks (not finite, shape, travel, turn, c, gap,
    push) with the probe's path and push summed over the knot intervals, as the tracker
    keeps them. The centroid's path and the turn are summed over every ``window_knots``-th
    knot: each knot's pose is the window's estimate as the knot left it, a filtered, not a
    smoothed, path whose knot-to-knot jitter is no motion but adds up knot by knot (a real
    hexagon push, W = 10: 12.7 mm knot by knot, 3.1 mm every 10th, the Vicon's 3.1 mm, for
    a push of 3.4 mm; a run-away or a blow-up is as long at any stride). No residual,
    soft-motion or constraint check: the knots that left the window were fitted to an
    earlier shape, and a window's constraints are its own. ``force``: the logged probe
    force (K, 2) at the knots (None: no force stream, no check): the batch's force check
    (``force_limit_deg``, estimation.force_check_deg) over every ``window_knots``-th knot
    (:func:`strided_force_intervals`), for the same reason as the path. ``motion_gap``: the
    motion model's gap on each of ``data.motion_intervals`` at the track's poses (soft
    motion, as :func:`motion_gaps`; None: no soft-motion check), for the batch's soft-motion
    check (the gaps telescope: a knot's jitter about its path adds its jitter only)."""
    out = _check_poses(shape, poses, c, data, probe_path_mm, initial_shape, shape_known,
                       stride=window_knots)
    if "nonfinite" in out.codes:
        return out
    _check_push(out, probe_push_mm)
    if motion_gap is not None and len(motion_gap):
        _check_motion(out, poses, data, motion_gap)
    if force is not None and force_limit_deg is not None and len(poses) > 1:
        q, f, motion = strided_force_intervals(poses, np.asarray(force, dtype=float),
                                               data.motion_intervals, window_knots)
        _check_force(out, q, SimpleNamespace(motion_intervals=motion), f, force_limit_deg)
    if out.blow_up and out.motion_intervals < 0.5 * out.intervals:
        out.add("note", _FEW_MOTION_NOTE.format(out.motion_intervals, out.intervals))
    out.coverage = outline_coverage(shape, poses, data.contact)
    return out


def check(
    shape: np.ndarray,
    poses: np.ndarray,
    c: float,
    data: Any,
    probe: np.ndarray,
    constraint_violation: float,
    initial_shape: np.ndarray,
    shape_known: bool = False,
    constraints: str = "hard constraints",
    log_rows: Any = None,
    probe_offset_mm: float = 0.0,
    motion_gap: np.ndarray | None = None,
    force: np.ndarray | None = None,
    force_limit_deg: float | None = FORCE_ANGLE_DEG,
    motion_contacts: str = LOGGED_CONTACTS,
    probe_radius_mm: float | None = None,
    outline: bool = True,
) -> Plausibility:
    """The plausibility of an estimate (shape, poses at ``data.knots``, c) of the log whose
    estimator rows have the probe centres ``probe`` (see the module docstring);
    ``constraints`` names the NLP's equality constraints in the message. ``log_rows``: the
    estimator log (probe, contact, normal, in_contact), for the push, noise and residual
    checks (None: not made); ``probe_offset_mm``: the probe offset the estimate uses (contacts
    = probe - (r + offset) n); ``motion_gap``: the soft motion terms' gaps
    (:func:`motion_gaps`; None: hard motion, no motion check); ``force``: the logged probe
    force (N, world) at every row of the estimator log (None: no force sensor, no check);
    ``force_limit_deg``: the force check's limit (None: no force check);
    ``motion_contacts``: which contacts the motion gaps were taken with
    (:func:`motion_contacts`), as the soft-motion check says it; ``probe_radius_mm``: with
    contacts from the probe the probe radius the estimator believes (the residual check then
    reads the probe centres, :func:`_check_data_fit`; None: the logged contacts);
    ``outline``: make the outline check (:func:`check_outline`) where the shape is estimated
    (False: the caller makes it once, e.g. for an outline shared by several logs)."""
    rows = np.arange(int(data.knots[0]), int(data.knots[-1]) + 1)
    probe_path = float(np.sum(np.hypot(*np.diff(probe[rows], axis=0).T)))
    out = _check_poses(shape, poses, c, data, probe_path, initial_shape, shape_known)
    if "nonfinite" in out.codes:
        return out
    if motion_gap is not None and len(motion_gap):
        _check_motion(out, poses, data, motion_gap, motion_contacts)
    if force is not None and force_limit_deg is not None and len(data.knots) > 1:
        _check_force(out, poses, data, np.asarray(force, dtype=float)[np.asarray(data.knots)],
                     force_limit_deg)
    if log_rows is not None:
        _check_data_fit(out, shape, poses, data, log_rows, residual=not shape_known,
                        probe_offset_mm=probe_offset_mm, probe_radius_mm=probe_radius_mm)
    if outline and not shape_known:
        check_outline(out, shape)
    if constraint_violation > CONSTRAINT_TOL:
        out.add("constraints", f"the {constraints} are violated by "
                f"{constraint_violation:.3g} (limit {CONSTRAINT_TOL:g} mm, rad)")
    if out.blow_up and out.motion_intervals < 0.5 * out.intervals:
        out.add("note", _FEW_MOTION_NOTE.format(out.motion_intervals, out.intervals))
    out.coverage = outline_coverage(shape, poses, data.contact)
    return out
