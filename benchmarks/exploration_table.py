"""The table of results/exploration.md from the folders of `tactile-nlp explore` runs.

Usage: python benchmarks/exploration_table.py DIR [DIR ...]   (each DIR an --out folder,
named SHAPE-POLICY). Prints Markdown: probe travel to the first decision with G <= 0.5 mm,
whether G stayed there, the batch solve of the whole log, and the decision times.
"""

from __future__ import annotations

import csv
import json
import sys
from pathlib import Path

import numpy as np

TARGET_MM = 0.5


def row(folder: Path) -> dict:
    """The numbers of one run."""
    rows = list(csv.DictReader(open(folder / "exploration.csv")))
    travel = np.array([float(r["travel_mm"]) for r in rows])
    g = np.array([float(r["G_mm"]) if r["G_mm"] else np.nan for r in rows])
    ms = np.array([float(r["decide_ms"]) for r in rows])
    hit = np.flatnonzero(g <= TARGET_MM)
    rec = json.loads((folder / "result.json").read_text())
    return {
        "run": folder.name,
        "to_target": float(travel[hit[0]]) if len(hit) else None,
        "stays": bool(len(hit) and np.all(g[hit[0]:] <= TARGET_MM)),
        "G_last": float(g[-1]) if np.isfinite(g[-1]) else None,
        "travel": float(travel[-1]),
        "batch_G": rec.get("G_mm"),
        "batch_status": rec.get("status", "?"),
        "p99": float(np.percentile(ms, 99)),
        "p99_after_first": float(np.percentile(ms[1:], 99)) if len(ms) > 1 else float("nan"),
        "decisions": len(rows),
        "stopped": [w for w in rec.get("exploration", {}).get("warnings", []) if "stopped" in w],
    }


def fmt(x: float | None, d: int = 1) -> str:
    return "not reached" if x is None else f"{x:.{d}f}"


def main(folders: list[str]) -> None:
    print("| run | travel to G <= 0.5 mm (mm) | stays <= 0.5 | G at the end (mm) | travel "
          "(mm) | batch solve of the log: G (mm), status | decision p99 (ms) | p99 without "
          "the first (ms) | decisions |")
    print("|---|---|---|---|---|---|---|---|---|")
    for f in folders:
        r = row(Path(f))
        batch = "-" if r["batch_G"] is None else f"{r['batch_G']:.3f}"
        stop = " (stopped: no safe action)" if r["stopped"] else ""
        print(f"| {r['run']} | {fmt(r['to_target'])} | {'yes' if r['stays'] else 'no'} | "
              f"{fmt(r['G_last'], 3)} | {r['travel']:.0f}{stop} | {batch}, "
              f"{r['batch_status']} | {r['p99']:.0f} | {r['p99_after_first']:.0f} | "
              f"{r['decisions']} |")


if __name__ == "__main__":
    main(sys.argv[1:])
