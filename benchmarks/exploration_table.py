"""The tables of results/exploration.md from the folders of `tactile-nlp explore` runs.

Usage: python benchmarks/exploration_table.py DIR [DIR ...]   (each DIR an --out folder,
named SHAPE-POLICY, or engine-SHAPE-POLICY for a run with --world engine; SHAPE is the
problems/SHAPE.yaml the run explored; POLICY info_ccw: info with --ccw-only).
Prints Markdown: probe travel to the first decision
with G <= 0.5 mm, whether G stayed there, the batch solve of the whole log, and the
decision times; then, per shape and world, the ratio of info's and random's travel to
G <= 0.5 mm to contour following's, beside a lower bound on the travel of any policy that
touches every side of the polygon (:func:`touch_all_sides_bound`, a property of the shape
and the start; "-" for the ellipse).
"""

from __future__ import annotations

import csv
import json
import sys
from pathlib import Path

import numpy as np

from tactile_nlp.config.problem import load_problem

TARGET_MM = 0.5
MAX_SIDES = 12  # polygons with more sides stand for a smooth outline: no "every side"


def touch_all_sides_bound(shape: str, step_mm: float = 0.1) -> float | None:
    """A lower bound (mm) on the probe travel of any policy, from the problem's start, by
    which every side of the true polygon has been touched, the object held still: the probe
    keeps out of the object, so its shortest ways round are along the offset curve (the
    object grown by the probe radius: convex, no chord of it is free); a side counts as
    touched on its straight stretch of that curve and, generously, on the arcs round its end
    vertices (a contact at a vertex). The best of going one way round, or one way and back
    the other (2 X + Y). None for a smooth outline (more than MAX_SIDES sides)."""
    from tactile_nlp.data.simulator import start_probe

    pb = load_problem(Path("problems") / f"{shape}.yaml")
    v = pb.object.vertices()
    if len(v) > MAX_SIDES:
        return None
    r, n_v = pb.probe.radius, len(v)
    e = np.roll(v, -1, axis=0) - v
    nrm = np.column_stack([e[:, 1], -e[:, 0]]) / np.hypot(e[:, 0], e[:, 1])[:, None]
    pts, sides = [], []  # samples of the offset curve, CCW from vertex 0's edge
    for i in range(n_v):
        k = max(2, int(np.hypot(*e[i]) / step_mm))
        for t in np.linspace(0, 1, k, endpoint=False):
            pts.append(v[i] + t * e[i] + r * nrm[i])
            sides.append({i})
        j = (i + 1) % n_v  # the arc round vertex j, from side i's normal to side j's
        a0 = np.arctan2(nrm[i, 1], nrm[i, 0])
        turn = (np.arctan2(nrm[j, 1], nrm[j, 0]) - a0) % (2 * np.pi)
        for a in a0 + np.linspace(0, turn, max(2, int(r * turn / step_mm)), endpoint=False):
            pts.append(v[j] + r * np.array([np.cos(a), np.sin(a)]))
            sides.append({i, j})
    pts = np.array(pts)
    arc = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(pts, axis=0).T))])
    perim = arc[-1] + float(np.hypot(*(pts[0] - pts[-1])))
    sim = pb.data.simulate
    start_w = start_probe(v, sim.start if isinstance(sim.start, str) else tuple(sim.start), r,
                          np.zeros(3))
    i0 = int(np.argmin(np.hypot(*(pts - start_w).T)))
    ccw = (arc - arc[i0]) % perim  # distance going counter-clockwise to each sample
    cw = (perim - ccw) % perim
    need = set(range(n_v)) - sides[i0]
    if not need:
        return 0.0
    first_ccw = {s_: min(ccw[k] for k in range(len(pts)) if s_ in sides[k]) for s_ in need}
    first_cw = {s_: min(cw[k] for k in range(len(pts)) if s_ in sides[k]) for s_ in need}
    def cost(x: float, y: float) -> float:  # x one way, then back and y the other way
        return min(2 * x + y, x + 2 * y) if x > 0 and y > 0 else x + y

    best = float("inf")
    for x in [0.0, *first_ccw.values()]:
        best = min(best, cost(x, max([first_cw[s_] for s_ in need if first_ccw[s_] > x],
                                     default=0.0)))
    for y in [0.0, *first_cw.values()]:
        best = min(best, cost(max([first_ccw[s_] for s_ in need if first_cw[s_] > y],
                                  default=0.0), y))
    return best


def log_geometry(folder: Path, shape: str) -> tuple[float | None, float]:
    """From a run's contacts.csv (its true poses, evaluation only): the probe travel (mm) by
    which its contacts had touched every side of the true polygon (within 0.5 mm of it; a
    vertex contact counts for both sides; None for a smooth outline or never), and the most
    the probe's path in the object frame ran ahead of its travel in the world (mm): the bound
    above assumes the object held still, a push that turns the object towards the probe
    could beat it by that much."""
    a = np.genfromtxt(folder / "contacts.csv", delimiter=",", names=True)
    p = np.column_stack([a["probe_x"], a["probe_y"]])
    t, th = np.column_stack([a["true_x"], a["true_y"]]), a["true_theta"]

    def local(q: np.ndarray) -> np.ndarray:
        d, c, s_ = q - t, np.cos(th), np.sin(th)
        return np.column_stack([c * d[:, 0] + s_ * d[:, 1], -s_ * d[:, 0] + c * d[:, 1]])

    world = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(p, axis=0).T))])
    rel = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(local(p), axis=0).T))])
    ahead = float(np.max(rel - world))
    v = load_problem(Path("problems") / f"{shape}.yaml").object.vertices()
    if len(v) > MAX_SIDES:
        return None, ahead
    ok = np.isfinite(a["contact_x"])
    q = local(np.column_stack([a["contact_x"], a["contact_y"]]))
    e = np.roll(v, -1, axis=0) - v
    seen: set[int] = set()
    for k in np.flatnonzero(ok):
        w = q[k] - v
        lam = np.clip(np.einsum("ij,ij->i", w, e) / np.einsum("ij,ij->i", e, e), 0.0, 1.0)
        seen |= set(np.flatnonzero(np.hypot(*(w - lam[:, None] * e).T) <= 0.5).tolist())
        if len(seen) == len(v):
            return float(world[k]), ahead
    return None, ahead


def row(folder: Path) -> dict:
    """The numbers of one run."""
    parts = folder.name.split("-")
    world = "engine" if parts[0] == "engine" else "own"
    shape, policy = (parts[1], parts[2]) if world == "engine" else (parts[0], parts[1])
    rows = list(csv.DictReader(open(folder / "exploration.csv")))
    travel = np.array([float(r["travel_mm"]) for r in rows])
    g = np.array([float(r["G_mm"]) if r["G_mm"] else np.nan for r in rows])
    ms = np.array([float(r["decide_ms"]) for r in rows])
    hit = np.flatnonzero(g <= TARGET_MM)
    rec = json.loads((folder / "result.json").read_text())
    touched, ahead = log_geometry(folder, shape)
    return {
        "touched": touched, "ahead": ahead,
        "run": folder.name, "world": world, "shape": shape, "policy": policy,
        "to_target": float(travel[hit[0]]) if len(hit) else None,
        "stays": bool(len(hit) and np.all(g[hit[0]:] <= TARGET_MM)),
        "G_last": float(g[-1]) if np.isfinite(g[-1]) else None,
        "travel": float(travel[-1]),
        "batch_G": rec.get("G_mm"),
        "batch_status": rec.get("status", "?"),
        "p99": float(np.percentile(ms, 99)),
        "decisions": len(rows),
        "stopped": [w for w in rec.get("exploration", {}).get("warnings", []) if "stopped" in w],
    }


def fmt(x: float | None, d: int = 1, none: str = "not reached") -> str:
    return none if x is None else f"{x:.{d}f}"


def main(folders: list[str]) -> None:
    rows = [row(Path(f)) for f in folders]
    print("| run | world | travel to G <= 0.5 mm (mm) | stays <= 0.5 | G at the end (mm) | "
          "travel (mm) | batch solve of the log: G (mm), status "
          "| decision p99 (ms) | decisions | every side touched at (mm) | object-frame path "
          "ahead of the travel, at most (mm) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        batch = "-" if r["batch_G"] is None else f"{r['batch_G']:.3f}"
        stop = " (stopped: no safe action)" if r["stopped"] else ""
        touched = fmt(r["touched"], 1, "-" if r["shape"] == "ellipse" else "never")
        print(f"| {r['shape']}-{r['policy']} | {r['world']} | {fmt(r['to_target'])} | "
              f"{'yes' if r['stays'] else 'no'} | {fmt(r['G_last'], 3)} | "
              f"{r['travel']:.0f}{stop} | {batch}, {r['batch_status']} | {r['p99']:.0f} | "
              f"{r['decisions']} | {touched} | {r['ahead']:.1f} |")
    print()
    print("| shape | world | contour: travel to G <= 0.5 (mm) | info / contour | info, "
          "counter-clockwise only / contour | random / contour | touching every side, any "
          "policy: at least (mm) | that / contour | target: info / contour <= 0.5 |")
    print("|---|---|---|---|---|---|---|---|---|")
    seen = sorted({(r["shape"], r["world"]) for r in rows}, key=lambda k: (k[1], k[0]))
    for shape, world in seen:
        by = {r["policy"]: r for r in rows if r["shape"] == shape and r["world"] == world}
        base = by.get("contour", {}).get("to_target")

        def ratio(p: str, base: float | None = base, by: dict = by) -> str:
            t = by.get(p, {}).get("to_target")
            if p not in by:
                return "not run"
            if t is None:
                return "not reached"
            return "-" if base is None else f"{t / base:.2f}"

        info = by.get("info", {}).get("to_target")
        met = "-" if base is None or "info" not in by else (
            "yes" if info is not None and info <= 0.5 * base else "no")
        bound = touch_all_sides_bound(shape)
        frac = "-" if bound is None or base is None else f"{bound / base:.2f}"
        print(f"| {shape} | {world} | {fmt(base)} | {ratio('info')} | {ratio('info_ccw')} | "
              f"{ratio('random')} | "
              f"{fmt(bound, 0, '-')} | {frac} | {met} |")


if __name__ == "__main__":
    main(sys.argv[1:])
