"""A lower bound on the probe travel of any exploration policy: touching every side.

What it bounds. From a given start (the probe touching the object, the first pose), any
probe path that ends having touched every side of a convex polygon (a contact within
``tol_mm`` of the side) is at least :func:`touch_all_sides_bound` long *in the object frame*.
Why: the probe's centre stays outside the object grown by the probe radius, K (convex); the
nearest-point projection onto a convex set is 1-Lipschitz and maps every point outside K onto
its boundary, so it maps the probe's path onto a path along the boundary of K (the offset
curve) from the same start, through points whose contacts touch the same sides, and no
longer. A path along a closed curve from a start that reaches the arc points at distance x
one way round and y the other way is at least x + y + min(x, y) long (one way, back, the
other way); the bound is the least of that over the arcs that touch every side.

In the world, the probe's travel W and its object-frame path L differ only where the object
moves under it: W >= L - A, with A the most the object-frame path ran ahead of the world
travel (:func:`log_geometry` measures A on a log). So every run that has touched every side
has travelled at least ``bound - A`` mm. If, besides, an estimate cannot reach G <= 0.5 mm
before every side has been touched (:func:`log_geometry` gives the travel by which a log had
touched them, to compare with the travel at which G first reached 0.5 mm), no policy reaches
G <= 0.5 mm in less travel than ``bound - A``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from tactile_nlp.data.contact_log import ContactLog

TOUCH_TOL_MM = 0.5  # a contact within this distance of a side touches it
MAX_SIDES = 12  # polygons with more sides stand for a smooth outline: no "every side"


def _segment_distances(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(m, n) distance of each point q (m, 2) to each side i (v_i, v_i+1) of polygon v."""
    e = np.roll(v, -1, axis=0) - v
    w = q[:, None, :] - v[None, :, :]
    lam = np.clip(np.einsum("mij,ij->mi", w, e) / np.einsum("ij,ij->i", e, e), 0.0, 1.0)
    return np.hypot(*(w - lam[..., None] * e[None]).transpose(2, 0, 1))


def offset_curve(vertices: np.ndarray, radius: float, step_mm: float = 0.1
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Samples (m, 2) of the boundary of the polygon grown by ``radius``, counter-clockwise
    from vertex 0's side, and each sample's contact point on the polygon (m, 2)."""
    v = np.asarray(vertices, dtype=float)
    e = np.roll(v, -1, axis=0) - v
    nrm = np.column_stack([e[:, 1], -e[:, 0]]) / np.hypot(e[:, 0], e[:, 1])[:, None]
    pts, contacts = [], []
    for i in range(len(v)):
        k = max(2, int(np.hypot(*e[i]) / step_mm))
        for t in np.linspace(0, 1, k, endpoint=False):
            pts.append(v[i] + t * e[i] + radius * nrm[i])
            contacts.append(v[i] + t * e[i])
        j = (i + 1) % len(v)  # the arc round vertex j, from side i's normal to side j's
        a0 = np.arctan2(nrm[i, 1], nrm[i, 0])
        turn = (np.arctan2(nrm[j, 1], nrm[j, 0]) - a0) % (2 * np.pi)
        for a in a0 + np.linspace(0, turn, max(2, int(radius * turn / step_mm)),
                                  endpoint=False):
            pts.append(v[j] + radius * np.array([np.cos(a), np.sin(a)]))
            contacts.append(v[j])
    return np.array(pts), np.array(contacts)


def touch_all_sides_bound(vertices: np.ndarray, radius: float, start: np.ndarray,
                          tol_mm: float = TOUCH_TOL_MM, step_mm: float = 0.1) -> float:
    """The least object-frame path (mm) of the probe from ``start`` (object frame, the probe
    touching) that touches every side of the convex polygon ``vertices`` (a contact within
    ``tol_mm`` of it), the probe of ``radius`` kept outside the polygon (module docstring)."""
    v = np.asarray(vertices, dtype=float)
    pts, q = offset_curve(v, radius, step_mm)
    touches = _segment_distances(q, v) <= tol_mm  # (m, n)
    arc = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(pts, axis=0).T))])
    perim = arc[-1] + float(np.hypot(*(pts[0] - pts[-1])))
    i0 = int(np.argmin(np.hypot(*(pts - np.asarray(start, dtype=float)).T)))
    ccw = (arc - arc[i0]) % perim  # distance going counter-clockwise to each sample
    cw = (perim - ccw) % perim
    need = [s for s in range(len(v)) if not touches[i0, s]]
    if not need:
        return 0.0
    first_ccw = {s: float(ccw[touches[:, s]].min()) for s in need}
    first_cw = {s: float(cw[touches[:, s]].min()) for s in need}

    def cost(x: float, y: float) -> float:  # x one way and y the other, the shorter first
        return x + y + min(x, y)

    best = float("inf")
    for x in [0.0, *first_ccw.values()]:  # ccw as far as x, the rest clockwise
        best = min(best, cost(x, max([first_cw[s] for s in need if first_ccw[s] > x],
                                     default=0.0)))
    for y in [0.0, *first_cw.values()]:
        best = min(best, cost(max([first_ccw[s] for s in need if first_cw[s] > y],
                                  default=0.0), y))
    return best


def problem_bound(problem_file: str | Path) -> float | None:
    """:func:`touch_all_sides_bound` for a problem file's object, probe and start (the
    start of ``data.simulate``, the first pose); None for a smooth outline (more than
    ``MAX_SIDES`` sides)."""
    from tactile_nlp.config.problem import load_problem
    from tactile_nlp.data.simulator import start_probe

    pb = load_problem(problem_file)
    v = pb.object.vertices()
    if len(v) > MAX_SIDES:
        return None
    sim = pb.data.simulate
    start = start_probe(v, sim.start if isinstance(sim.start, str) else tuple(sim.start),
                        pb.probe.radius, np.zeros(3))
    return touch_all_sides_bound(v, pb.probe.radius, start)


def log_geometry(log: ContactLog, vertices: np.ndarray, tol_mm: float = TOUCH_TOL_MM
                 ) -> tuple[float | None, float]:
    """From a log's true poses (evaluation only): the probe travel (mm) by which its
    contacts had touched every side of the true polygon (a contact within ``tol_mm``, as the
    bound counts it; None for a smooth outline or never), and A, the most the probe's path
    in the object frame ran ahead of its travel in the world (mm) over the log."""
    p, t, th = log.probe, log.true_pose[:, :2], log.true_pose[:, 2]

    def local(x: np.ndarray) -> np.ndarray:
        d, c, s_ = x - t, np.cos(th), np.sin(th)
        return np.column_stack([c * d[:, 0] + s_ * d[:, 1], -s_ * d[:, 0] + c * d[:, 1]])

    world = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(p, axis=0).T))])
    rel = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(local(p), axis=0).T))])
    ahead = float(np.max(rel - world))
    v = np.asarray(vertices, dtype=float)
    if len(v) > MAX_SIDES:
        return None, ahead
    ok = np.flatnonzero(log.in_contact if log.in_contact is not None
                        else np.ones(len(log), bool))
    hit = _segment_distances(local(log.contact)[ok], v) <= tol_mm
    seen = np.maximum.accumulate(hit, axis=0).all(axis=1)
    return (float(world[ok[np.argmax(seen)]]) if seen.any() else None), ahead
