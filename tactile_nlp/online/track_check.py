"""Is a track plausible? The batch's blow-up checks on the tracker's final estimate.

A window solve can run away (a blown-up outline, poses that outrun the probe) or, across a
gap in the log where only the weak gap prior holds the poses, turn further than the probe
could turn the object; IPOPT's or Gauss-Newton's status says nothing of it. The checks are
the batch's own (:func:`tactile_nlp.estimate.plausibility.check_track`: not finite, shape,
travel, turn, c, gap, push), read from what the tracker keeps per knot: the knots' rows,
contacts and last pose estimates, per interval whether it has a motion term, the probe's
travel and the raw steps (the probe's displacement and normal: its push into the object).
The centroid's path and the turn are summed over every W-th knot (the tracking window):
a knot's pose is the window's estimate as it left, and its knot-to-knot jitter is no motion
(:func:`~tactile_nlp.estimate.plausibility.check_track`). Where the log has a force stream,
the batch's force check too (the centroid moves along the measured force), over the same
stride. They read no truth. Units: mm and rad.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from tactile_nlp.estimate.plausibility import Plausibility, check_track
from tactile_nlp.online.tracker import Tracker


def steps_push_mm(steps: list[np.ndarray]) -> float:
    """The probe's motion into the object over raw steps (each (m, 6): contact x, y,
    normal x, y, probe displacement x, y), mm: each step's displacement along its inward
    normal, pushes only (the batch's :func:`~tactile_nlp.estimate.plausibility.probe_push_mm`
    on the rows the steps came from)."""
    if not steps:
        return 0.0
    s = np.concatenate([np.asarray(st, dtype=float).reshape(-1, 6) for st in steps])
    push = np.maximum(0.0, -np.einsum("ij,ij->i", s[:, 4:6], s[:, 2:4]))
    return float(np.sum(push[np.isfinite(push)]))


def track_plausibility(tracker: Tracker, force: np.ndarray | None = None
                       ) -> Plausibility | None:
    """The plausibility of the tracker's estimate so far (None: fewer than 2 knots).
    ``force``: the log's probe force (rows, 2; N, world) where it has a force stream, for the
    force check (``estimation.force_check_deg``; None: not made)."""
    kn = tracker.knots
    n = len(kn)
    if n < 2:
        return None
    active = list(kn.active)
    data = SimpleNamespace(
        knots=np.asarray(kn.row, dtype=int), n_knots=n, contact=np.asarray(kn.contact),
        normal=np.asarray(kn.normal), travel=np.asarray(kn.travel, dtype=float),
        motion_intervals=tuple(j for j, a in enumerate(active) if a),
        cut_intervals=tuple(j for j, a in enumerate(active) if not a))
    state = tracker.state(0.0)
    return check_track(state.shape, tracker.knot_poses(), float(state.c), data,
                       float(np.sum(kn.travel)), steps_push_mm(kn.steps),
                       tracker.start_shape(), shape_known=tracker.outline is not None,
                       window_knots=tracker.W,
                       force=None if force is None else np.asarray(force)[data.knots],
                       force_limit_deg=None if force is None else
                       tracker.problem.estimation.force_check_deg)
