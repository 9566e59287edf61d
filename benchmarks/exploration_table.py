"""The tables of results/exploration.md from the folders of `tactile-nlp explore` runs.

Usage: python benchmarks/exploration_table.py DIR [DIR ...]   (each DIR an --out folder,
named SHAPE-POLICY, or engine-SHAPE-POLICY for a run with --world engine; SHAPE is the
problems/SHAPE.yaml the run explored).
Prints Markdown: probe travel to the first decision
with G <= 0.5 mm, whether G stayed there, the batch solve of the whole log, and the
decision times; then, per shape and world, the ratio of info's and random's travel to
G <= 0.5 mm to contour following's, beside a lower bound on the travel of any policy that
touches every side of the polygon (:mod:`tactile_nlp.bench.exploration_bound`, a property of
the shape and the start; "-" for the ellipse); then the bound made explicit per shape and
world, with its assumptions checked on the runs.
"""

from __future__ import annotations

import csv
import json
import sys
from pathlib import Path

import numpy as np

from tactile_nlp.bench.exploration_bound import log_geometry as bound_geometry
from tactile_nlp.bench.exploration_bound import problem_bound
from tactile_nlp.config.problem import load_problem
from tactile_nlp.data.contact_log import load_csv

TARGET_MM = 0.5


def log_geometry(folder: Path, shape: str) -> tuple[float | None, float]:
    """:func:`tactile_nlp.bench.exploration_bound.log_geometry` of a run's contacts.csv."""
    log = load_csv(folder / "contacts.csv")
    return bound_geometry(log, load_problem(Path("problems") / f"{shape}.yaml").object
                          .vertices())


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
    bounds: dict[str, float | None] = {}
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
    print("| shape | world | contour: travel to G <= 0.5 (mm) | info / contour | random / "
          "contour | touching every side, any policy: at least (mm) | that / contour | "
          "target: info / contour <= 0.5 |")
    print("|---|---|---|---|---|---|---|---|")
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
        bound = bounds.setdefault(shape, problem_bound(Path("problems") / f"{shape}.yaml"))
        frac = "-" if bound is None or base is None else f"{bound / base:.2f}"
        print(f"| {shape} | {world} | {fmt(base)} | {ratio('info')} | {ratio('random')} | "
              f"{fmt(bound, 0, '-')} | {frac} | {met} |")
    print()
    bound_table(rows, bounds)


def bound_table(rows: list[dict], bounds: dict[str, float | None]) -> None:
    """Per polygon and world: the bound L (object frame), A (the most any run's object-frame
    path ran ahead of its travel), L - A (the least world travel of any run that touches
    every side), half of contour following's travel to G <= 0.5 mm, and whether every run
    that reached G <= 0.5 mm had touched every side by then (the second assumption)."""
    print("| shape | world | touching every side: object-frame path at least, L (mm) | runs "
          "| A: object-frame path ahead of the travel, most of any run (mm) | world travel "
          "at least, L - A (mm) | half of contour's travel to G <= 0.5 (mm) | half ruled out "
          "| runs reaching G <= 0.5: every side touched first |")
    print("|---|---|---|---|---|---|---|---|---|")
    seen = sorted({(r["shape"], r["world"]) for r in rows}, key=lambda k: (k[1], k[0]))
    for shape, world in seen:
        mine = [r for r in rows if r["shape"] == shape and r["world"] == world]
        L = bounds.get(shape)
        if L is None:
            continue
        A = max(r["ahead"] for r in mine)
        base = next((r["to_target"] for r in mine if r["policy"] == "contour"), None)
        half = None if base is None else 0.5 * base
        hit = [r for r in mine if r["to_target"] is not None]
        first = sum(r["touched"] is not None and r["touched"] <= r["to_target"] for r in hit)
        ruled = "-" if half is None else ("yes" if L - A > half else "no")
        print(f"| {shape} | {world} | {L:.1f} | {len(mine)} | {A:.1f} | {L - A:.1f} | "
              f"{fmt(half, 1, '-')} | {ruled} | {first} of {len(hit)} |")


if __name__ == "__main__":
    main(sys.argv[1:])
