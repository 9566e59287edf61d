"""Old vs new simulator on the committed problems' full logs, in one run: time and the
largest difference of the logs, column by column; and the T = 400 solve it has to beat.

"old" is the step-by-step numpy loop this version replaced (benchmarks/reference_simulator.py),
"new" is ``tactile_nlp.data.simulator.contour_following`` (all steps in CasADi calls): "cold"
includes building its CasADi Functions (a fresh process, e.g. ``tactile-nlp simulate``),
"warm" reuses them (a sweep worker's later cases). Both run through
``pipeline.simulate_problem``, so noise, outliers and gaps are applied the same way.
Times are wall clock (``time.perf_counter``) and, in brackets, this process's CPU time,
which a loaded machine inflates less. The target: the square's 10,000 steps (cold) in at
most twice the T = 400 build + solve of the same problem, measured in this run.

Usage: ``python benchmarks/simulator_speed.py [--problems square hexagon ...] [--perturbed]
[--out results/simulator.md]``. ``--perturbed`` adds each problem with every perturbation
(observation and motion noise, gaps, outliers) as a second case.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

from tactile_nlp.bench import reference_simulator
from tactile_nlp.config.problem import load_problem
from tactile_nlp.data import simulator as exploration
from tactile_nlp.estimate import pipeline

ROOT = Path(__file__).resolve().parents[1]


PROBLEMS = ["square", "hexagon", "triangle", "ellipse"]
COLUMNS = ["t", "probe", "contact", "normal", "true_pose"]
PERTURBED = [
    "data.simulate.noise.contact_mm=0.5",
    "data.simulate.noise.normal_deg=2.0",
    "data.simulate.noise.motion_pct=10.0",
    "data.simulate.noise.probe_mm=0.2",
    "data.simulate.gaps=[[1000, 1100], [6000, 6050]]",
    "data.simulate.outliers.fraction=0.05",
    "data.simulate.seed=3",
]


def timed(f, *args):
    """(result, wall s, CPU s) of one call."""
    w, c = time.perf_counter(), time.process_time()
    out = f(*args)
    return out, time.perf_counter() - w, time.process_time() - c


def old_simulation(problem):
    """pipeline.simulate_problem with the reference loop in place of the simulator."""
    new = pipeline.contour_following
    pipeline.contour_following = reference_simulator.contour_following
    try:
        return pipeline.simulate_problem(problem)
    finally:
        pipeline.contour_following = new


def new_simulation(problem, cold: bool):
    if cold:
        exploration.contour_step.cache_clear()
        exploration._steps_function.cache_clear()
    return pipeline.simulate_problem(problem)


def compare(name: str, problem) -> dict:
    (old, old_info), t_old, c_old = timed(old_simulation, problem)
    (new, new_info), t_cold, c_cold = timed(new_simulation, problem, True)
    _, t_warm, c_warm = timed(new_simulation, problem, False)
    diff = {col: float(np.abs(getattr(new, col) - getattr(old, col)).max()) for col in COLUMNS}
    return {
        "case": name, "rows": len(new), "old": (t_old, c_old), "cold": (t_cold, c_cold),
        "warm": (t_warm, c_warm), "diff": diff,
        "sticking_mismatches": int(np.sum(new_info.sticking != old_info.sticking)),
        "contact_error": new_info.max_contact_error_mm,
    }


def solve_t400(problem, log, truth) -> tuple[float, float, int]:
    """(build + solve s, wall s of the whole estimate, knots) of the problem as configured."""
    est, wall, _ = timed(pipeline.estimate, problem, log, truth)
    return est.total_build_s + est.total_solve_s, wall, len(est.knots)


def s(t: tuple[float, float]) -> str:
    return f"{t[0]:.3f} ({t[1]:.3f})"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--problems", nargs="*", default=PROBLEMS)
    ap.add_argument("--perturbed", action="store_true")
    ap.add_argument("--out", type=Path, default=None, help="write the report here too")
    a = ap.parse_args()
    load0 = os.getloadavg()[0]
    rows = []
    for name in a.problems:
        path = ROOT / "problems" / f"{name}.yaml"
        rows.append(compare(name, load_problem(path)))
        print(f"{name}: done", file=sys.stderr)
        if a.perturbed:
            rows.append(compare(f"{name}, perturbed", load_problem(path, PERTURBED)))
            print(f"{name}, perturbed: done", file=sys.stderr)
    square = load_problem(ROOT / "problems" / "square.yaml")
    log, truth, _ = pipeline.load_data(square)
    solve_s, solve_wall, knots = solve_t400(square, log, truth)

    lines = [
        "# Simulator speed: the step-by-step loop vs one CasADi call",
        "",
        f"Command: `python benchmarks/simulator_speed.py {' '.join(sys.argv[1:])}`".rstrip(),
        "",
        "Each case: the problem's full simulated log through `pipeline.simulate_problem`, by "
        "the old numpy loop (benchmarks/reference_simulator.py) and by the new simulator "
        "(cold: building its CasADi Functions included; warm: reused). Seconds wall clock "
        "(CPU of this process in brackets); the differences are max |new - old| over all "
        "rows, mm (normals: unit vectors). Perturbed: " + ", ".join(f"`{p}`" for p in PERTURBED)
        + ".",
        "",
        "| case | rows | old s | new cold s | new warm s | speed-up cold | speed-up warm "
        "| t | probe | contact | normal | true_pose | sticking differs | max contact error mm |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        d = r["diff"]
        lines.append(
            f"| {r['case']} | {r['rows']} | {s(r['old'])} | {s(r['cold'])} | {s(r['warm'])} | "
            f"{r['old'][0] / r['cold'][0]:.0f}x | {r['old'][0] / r['warm'][0]:.0f}x | "
            + " | ".join(f"{d[col]:.1e}" for col in COLUMNS)
            + f" | {r['sticking_mismatches']} | {r['contact_error']:.1e} |"
        )
    sq = next((r for r in rows if r["case"] == "square"), None)
    lines += [
        "",
        f"The T = {knots} solve of problems/square.yaml in the same run: build + solve "
        f"{solve_s:.3f} s (the whole estimate {solve_wall:.3f} s).",
    ]
    if sq is not None:
        lines.append(
            f"Simulating its {sq['rows']:,} steps (new, cold) took {sq['cold'][0]:.3f} s: "
            f"{sq['cold'][0] / solve_s:.2f} x that solve (target: at most 2 x); "
            f"the old loop {sq['old'][0] / solve_s:.0f} x."
        )
    lines += ["", f"Machine: {os.cpu_count()} cores, load average {load0:.1f} at the start, "
              f"{os.getloadavg()[0]:.1f} at the end (1 min)."]
    text = "\n".join(lines) + "\n"
    print(text)
    if a.out is not None:
        a.out.parent.mkdir(parents=True, exist_ok=True)
        a.out.write_text(text)


if __name__ == "__main__":
    main()
