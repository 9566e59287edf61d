"""Imperfect data on the square: contact gaps, outliers, a wrong probe radius.

The same short logs as tests/test_imperfect.py (2500 steps of 0.4 mm, about two
revolutions, subsample 10, T = 250 knots, hard motion), each estimated with and without the
option meant for it; writes results/imperfect.md.

Usage: ``python benchmarks/imperfect.py [--out results/imperfect.md]``
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from tactile_nlp.config.problem import load_problem
from tactile_nlp.estimate.pipeline import estimate, load_data

ROOT = Path(__file__).resolve().parents[1]
SQUARE = ROOT / "problems" / "square.yaml"
SHORT = ["data.simulate.steps=2500", "data.simulate.step_mm=0.4", "estimation.subsample=10"]
GAP = ["data.simulate.gaps=[[1000,1150]]"]
OUTLIERS = ["data.simulate.outliers.fraction=0.05", "data.simulate.outliers.magnitude_mm=20"]

# (group, label, data overrides, estimator overrides, bridge the gap in t)
CASES = [
    ("gap", "no gap (reference)", [], [], False),
    ("gap", "150-step gap, detected from t (default)", GAP, [], False),
    ("gap", "150-step gap, bridged (t renumbered)", GAP, [], True),
    ("outliers", "no outliers (reference)", [], [], False),
    ("outliers", "5 % outliers of 20 mm, plain least squares", OUTLIERS, [], False),
    ("outliers", "5 % outliers, robust: huber", OUTLIERS, ["estimation.robust=huber"], False),
    ("outliers", "5 % outliers, robust: soft_l1", OUTLIERS, ["estimation.robust=soft_l1"], False),
]
for r in (4.5, 4.75, 5.0, 5.25, 5.5, 6.0):
    CASES.append(("radius", f"estimator believes r = {r} mm (truth 5)", [],
                  [f"estimation.probe_radius={r}"], False))
for r in (5.5, 6.0):
    CASES.append(("radius", f"believes r = {r} mm, probe_radius_search (+-1 mm)", [],
                  [f"estimation.probe_radius={r}", "estimation.probe_radius_search.enabled=true"],
                  False))


def run_case(data: list[str], est: list[str], bridge: bool) -> dict:
    problem = load_problem(SQUARE, SHORT + data + est)
    log, truth, _ = load_data(problem)
    if bridge:
        log = replace(log, t=np.arange(len(log), dtype=float))
    t0 = time.perf_counter()
    r = estimate(problem, log, truth)
    m = r.metrics
    return {
        "G": m["G_mm"], "shape": m["shape_error_mm"], "status": r.solve.status,
        "cost": r.solve.f,
        "it": r.total_iterations, "s": time.perf_counter() - t0,
        "motion_terms": f"{len(r.data.motion_intervals)}/{r.data.n_knots - 1}",
        "radius": r.probe_radius,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "results" / "imperfect.md")
    a = ap.parse_args()
    lines = [
        "# Imperfect data (square, hard motion, T = 250)",
        "",
        "Command: `python benchmarks/imperfect.py` (the logs of tests/test_imperfect.py).",
        "G: the paper's metric (mm); shape error: RMS distance of the estimated outline to "
        "the true one (mm); motion terms: intervals with a motion constraint / all; time and "
        "iterations: all stages (a robust loss is a second stage after the plain solve; the "
        "radius search is a solve per radius tried); final cost: of the solve reported (the "
        "radius search compares it across radii).",
        "",
        "| case | G mm | shape err mm | radius used mm | final cost | motion terms | IPOPT it "
        "| time s | status |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---|",
    ]
    group = None
    for g, label, data, est, bridge in CASES:
        if g != group and group is not None:
            lines.append("| | | | | | | | | |")
        group = g
        r = run_case(data, est, bridge)
        print(f"{label}: G {r['G']:.4f} mm", flush=True)
        rad = "logged contacts" if r["radius"] is None else f"{r['radius']:.3f}"
        lines.append(f"| {label} | {r['G']:.3f} | {r['shape']:.3f} | {rad} | {r['cost']:.2f} | "
                     f"{r['motion_terms']} | {r['it']} | {r['s']:.1f} | {r['status']} |")
    a.out.write_text("\n".join(lines) + "\n")
    print(a.out)


if __name__ == "__main__":
    main()
