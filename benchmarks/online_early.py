"""The early estimate part of benchmarks/online.py: how good the tracker's published
estimate is after a fraction of a revolution, and what its band says.

``tactile-nlp track problems/square.yaml --out DIR`` in a fresh process; its track.csv is
read back (each update's shape, newest pose and band) and compared with the simulation's
truth (evaluation only): G so far (track.csv's G_mm), and the error where the contacts have
touched the outline (:func:`tactile_nlp.estimate.metrics.touched_error`: the largest
distance from the true outline, sampled every 0.5 mm within 3 mm of a knot's contact
point, to the published outline, both posed at the newest knot). Revolutions: the angle
of the contact point about the centroid in the true object frame, over 2 pi
(:func:`tactile_nlp.estimate.metrics.revolutions`).
"""

from __future__ import annotations

import csv
import json
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

MARKS = (0.25, 0.5, 0.75, 1.0, 1.3)  # revolutions at which the estimate is reported


def early_study(cases: list[tuple[str, list[str], str]], tmp: Path,
                cli: Callable[[list[str]], tuple[int, float]]) -> list[dict]:
    """For each (problem, overrides, label): the track's updates at MARKS revolutions, and
    the first update with G at most 0.2 mm."""
    from tactile_nlp.config.problem import load_problem
    from tactile_nlp.estimate.metrics import revolutions, to_frames, touched_error, touched_outline
    from tactile_nlp.estimate.pipeline import load_data

    out = []
    for name, overrides, label in cases:
        d = tmp / f"early_{len(out)}"
        sets = [a for o in overrides for a in ("--set", o)]
        code, _ = cli(["track", f"problems/{name}.yaml", "--out", str(d), "--no-plots", *sets])
        problem = load_problem(ROOT / "problems" / f"{name}.yaml", overrides)
        log, truth, _ = load_data(problem)
        result = json.loads((d / "result.json").read_text())
        knots = np.asarray(result["knots"], dtype=int)
        with open(d / "track.csv", newline="") as f:
            rows = list(csv.DictReader(f))
        n = result["n_control_points"]
        contacts = to_frames(log.contact[knots][:, None, :], truth.poses[knots])[:, 0]
        rev = revolutions(contacts)
        updates = []
        for r in rows:
            k = int(r["knot"])
            shape = np.array([[float(r[f"s{i}_x"]), float(r[f"s{i}_y"])] for i in range(n)])
            pose = np.array([float(r["x"]), float(r["y"]), float(r["theta"])])
            touched = touched_error(shape, pose, touched_outline(truth.vertices,
                                                                 contacts[: k + 1]),
                                    truth.poses[knots[k]])
            band = [float(r[f"s{i}_sd"]) for i in range(n) if r[f"s{i}_sd"] != ""]
            updates.append({"knot": k, "time_s": float(r["time_s"]), "phase": r["phase"],
                            "rev": float(rev[k]), "G_mm": float(r["G_mm"]),
                            "touched_mm": touched,
                            "band_median_mm": float(np.median(band)) if band else None,
                            "band_max_mm": float(np.max(band)) if band else None})
        marks = []
        for m in MARKS:
            u = next((u for u in updates if u["rev"] >= m), None)
            if u is not None:
                # the worst touched error from this mark on, to the end of the start-up
                start = [v["touched_mm"] for v in updates if v["rev"] >= m and
                         v["phase"] == "start-up"]
                marks.append({"rev_mark": m, **u, "touched_worst_mm": max(start, default=None)})
        first = next((u for u in updates if u["G_mm"] <= 0.2), None)
        out.append({"label": label, "exit": code, "marks": marks, "first_G_0_2": first,
                    "start_up_knots": result["online"]["start_up_knots"]})
        print(f"early {label}: " + ", ".join(
            f"{m['rev_mark']} rev G {m['G_mm']:.3g} touched {m['touched_mm']:.3g}"
            for m in marks), file=sys.stderr)
    return out


def early_table(rows: list[dict]) -> list[str]:
    out = ["## The early estimate", "",
           "`tactile-nlp track problems/square.yaml --out DIR` (W = 20; the start-up window "
           "grows to 160 knots, holding every knot so far), its track.csv against the "
           "simulation's truth. At the first update after each number of revolutions (the "
           "angle of the contact point about the centroid, in the true object frame, over 2 "
           "pi): G so far, the error "
           "where the contacts have touched the outline (the largest distance from the true "
           "outline, sampled every 0.5 mm within 3 mm of a knot's contact point, to the "
           "published outline, both posed at the newest knot; worst: its largest value from "
           "that update to the end of the start-up), and the published band (each control "
           "point's sd, median and largest over the points).", "",
           "| log | revolutions | time (s) | knot | phase | G (mm) | touched: now / worst "
           "after (mm) | band median / max (mm) |", "|---|---:|---:|---:|---|---:|---|---|"]
    for r in rows:
        for m in r["marks"]:
            w = "-" if m["touched_worst_mm"] is None else f"{m['touched_worst_mm']:.3f}"
            band = "-" if m["band_median_mm"] is None else \
                f"{m['band_median_mm']:.3g} / {m['band_max_mm']:.3g}"
            out.append(f"| {r['label']} | {m['rev_mark']} ({m['rev']:.2f}) | "
                       f"{m['time_s']:.1f} | {m['knot']} | {m['phase']} | {m['G_mm']:.3g} | "
                       f"{m['touched_mm']:.3f} / {w} | {band} |")
    out.append("")
    for r in rows:
        f = r["first_G_0_2"]
        txt = "never" if f is None else (f"at {f['rev']:.2f} revolutions ({f['time_s']:.1f} s, "
                                         f"knot {f['knot']}, {f['phase']})")
        out.append(f"- {r['label']}: the first estimate with G at most 0.2 mm {txt}; the "
                   f"start-up batch at {r['start_up_knots']} knots; track exit {r['exit']}.")
    return out
