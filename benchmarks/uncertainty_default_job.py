"""The default job's coverage measured over a family of deterministic logs, not argued.

``tactile-nlp solve problems/square.yaml`` has no noise: its one error is the discretised
model's mismatch with the simulator, a drift that grows steadily over the push. Its knots'
coverage is not a frequency over draws of an error (there is one draw, repeated at every
knot in about the same proportion to its band), so one log gives 0 or 100 %. What a
frequency needs is many such logs: here the same deterministic job run along other paths
(the push angle, the start corner) and on the other simulated objects (the triangle, the
hexagon), every log noiseless, each solved once with the defaults
(``benchmarks/uncertainty_collect.solve_case``: the robust covariance; the truth for
evaluation only). Each is one draw of the discretisation error; the fraction of knots
inside 2 sd pooled over them is the default job's coverage as a frequency, and the spread
of each log's z-score (its error over its band) says why.

Cells: pooled % of knots within 2 sd (k95: the factor the bands would still need); target
80-98 %. Per log: % inside, and the z-score's median and 10-90 % range (theta).

Usage: ``python benchmarks/uncertainty_default_job.py [--cache out/udefault] [--jobs 1]
[--out results/uncertainty_default_job.md] [--figures docs/figures]``.
"""

from __future__ import annotations

import argparse
import math
import os
import pickle
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from uncertainty_calibrated import cell, zs  # noqa: E402
from uncertainty_collect import map_jobs, solve_case  # noqa: E402
from uncertainty_robust import figure as robust_figure  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
Q = ("x", "y", "theta")
ZERO = (0.0, 0.0, 0.0)
CORNER = {"lower-left": "ll", "lower-right": "lr", "upper-left": "ul", "upper-right": "ur"}
# (object, start corner, push angle deg, steps: None as the file says); the first is the
# default job itself. The square is symmetric: another start corner gives the same log turned
# by 90 deg (measured: the same coverage and z-scores to the last digit), so its paths differ
# by the push angle and the length
LOGS = [("square", "lower-left", 10.0, None)] + [
    ("square", "lower-left", angle, None) for angle in (5.0, 7.5, 12.5, 15.0, 20.0)] + [
    ("square", "lower-left", 10.0, steps) for steps in (5000, 7500)] + [
    ("triangle", "lower-left", 10.0, None), ("triangle", "lower-left", 5.0, None),
    ("hexagon", "lower-left", 10.0, None), ("hexagon", "lower-left", 5.0, None),
    ("ellipse", "lower-left", 10.0, None)]
# the default job from the other corners of the square: the same log turned by 90 deg, shown
# per log as the check of that (not pooled: they would count one path thrice)
TURNED = [("square", "upper-right", 10.0, None), ("square", "lower-right", 10.0, None)]


def name_of(shape: str, start: str, angle: float, steps: int | None = None) -> str:
    return f"{shape}_{CORNER[start]}{angle:g}" + ("" if steps is None else f"_n{steps}")


def job(spec: tuple) -> tuple:
    """(data set, name, problem, overrides) as uncertainty_collect's solve_case takes."""
    shape, start, angle, steps = spec
    over = [f"data.simulate.start={start}", f"data.simulate.push_angle_deg={angle:g}"]
    if steps is not None:
        over.append(f"data.simulate.steps={steps}")
    return ("default job", name_of(*spec), str(ROOT / "problems" / f"{shape}.yaml"), over)


def run(args: tuple) -> str:
    spec, cache = args
    f = cache / f"{name_of(*spec)}.pkl"
    if not f.exists():
        r = solve_case(job(spec))
        tmp = f.with_suffix(".partial")
        tmp.write_bytes(pickle.dumps(r))
        tmp.replace(f)
        print(f"{f.stem}: solved in {r['solve_s']:.0f} s, success {r['success']}", flush=True)
    return f.stem


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cache", type=Path, default=ROOT / "out" / "udefault")
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--out", type=Path, default=ROOT / "results" / "uncertainty_default_job.md")
    ap.add_argument("--figures", type=Path, default=ROOT / "docs" / "figures")
    a = ap.parse_args(argv)
    a.cache.mkdir(parents=True, exist_ok=True)
    jobs = [(s, a.cache) for s in LOGS + TURNED]
    map_jobs(run, jobs, a.jobs)
    rows = [pickle.loads((a.cache / f"{name_of(*s)}.pkl").read_bytes()) for s in LOGS]
    rows = [r for r in rows if "var" in r.get("robust", {})]
    z = [zs(r, None, ZERO) for r in rows]
    lines = ["# The default job's coverage over deterministic logs", "",
             "Command: `nice -n 10 python benchmarks/uncertainty_default_job.py`. Every number "
             "below comes from it.", "", __doc__.split("\n\n", 1)[1].split("Usage:")[0].strip(),
             "", "| logs | solves (exit 0) | bands | x | y | theta |",
             "|---|---:|---|---:|---:|---:|"]
    ok_idx = [i for i, r in enumerate(rows) if r["success"]]
    groups = [("the default job", [0]), ("the square, other paths",
                                          [i for i, r in enumerate(rows) if i and
                                           r["name"].startswith("square")]),
              ("all deterministic logs", list(range(len(rows)))),
              ("all deterministic logs, solves that passed", ok_idx)]
    pooled = {}
    for label, idx in groups:
        zz = {q: np.concatenate([z[i][q] for i in idx]) for q in Q}
        pooled[label] = zz
        ok = sum(bool(rows[i]["success"]) for i in idx)
        lines.append(f"| {label} | {len(idx)} ({ok}) | robust | "
                     + " | ".join(cell(zz[q]) for q in Q) + " |")
    zo = [z[i] for i in ok_idx]
    inside = {q: sum(bool(np.all(zi[q] < 2)) for zi in zo) for q in Q}
    outside = {q: sum(bool(np.all(zi[q] >= 2)) for zi in zo) for q in Q}
    lines += ["", f"Of the {len(zo)} solves that passed their checks, logs wholly inside 2 sd "
              f"(x / y / theta): {inside['x']} / {inside['y']} / {inside['theta']}; wholly "
              f"outside: {outside['x']} / {outside['y']} / {outside['theta']}.", "",
              "Per log: % within 2 sd, x / y / theta; the theta z-score |error| / sd, median "
              "and 10-90 % range over the knots; the error's RMS (x / y mm, theta deg) and "
              "the robust k95; result.json's motion_drift_pct (the fitted drift: x / y / theta "
              "% of the twist; none: the drift test found none).", "",
              "| log | exit | x / y / theta % | theta z median (10-90 %) | RMS error | k95 | "
              "drift % |", "|---|---:|---|---|---|---|---|"]
    for r, zi in zip(rows, z):
        e = r["err"][1:]
        rms = np.sqrt(np.mean(e ** 2, axis=0))
        t = zi["theta"]
        d = r["robust"].get("drift")
        lines.append(
            f"| {r['name']} | {0 if r['success'] else 3} | "
            + " / ".join(f"{100 * np.mean(zi[q] < 2):.0f}" for q in Q)
            + f" | {np.median(t):.2f} ({np.quantile(t, 0.1):.2f}-{np.quantile(t, 0.9):.2f}) | "
            f"{rms[0]:.3f} / {rms[1]:.3f} / {math.degrees(rms[2]):.3f} | "
            + " / ".join(f"{np.quantile(zi[q], 0.9545) / 2:.2f}" for q in Q) + " | "
            + ("none" if d is None else " / ".join(f"{100 * v:.2f}" for v in np.ravel(d)))
            + " |")
    for spec in TURNED:  # the symmetry check
        r = pickle.loads((a.cache / f"{name_of(*spec)}.pkl").read_bytes())
        zi = zs(r, None, ZERO)
        lines.append(f"| {r['name']} (the default job turned: not pooled) | "
                     f"{0 if r['success'] else 3} | "
                     + " / ".join(f"{100 * np.mean(zi[q] < 2):.0f}" for q in Q)
                     + f" | {np.median(zi['theta']):.2f} | | | |")
    fig = robust_figure("deterministic logs", {"robust, the default job":
                                               pooled["the default job"],
                                               "robust, the solves that passed":
                                               pooled["all deterministic logs, solves that "
                                                      "passed"]},
                        a.figures, stem="reliability_default_job", legend="lower right",
                        title_size=9)
    lines += ["", f"Figure: `{os.path.relpath(fig, ROOT)}`.", ""]
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
