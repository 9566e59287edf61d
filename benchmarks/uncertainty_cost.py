"""What the posterior covariance costs (issue 15): its wall time against the solve's, at
T = 400 and T = 10,000 knots (the square of problems/square.yaml, N = 8, hard motion).

Each configuration runs in a fresh process: the solve (``pipeline.estimate`` with the
covariance off; its IPOPT time over all stages, the coarse stage at T = 10,000 included),
then the covariance as the pipeline computes it (``uncertainty.of_estimate`` with the
default settings, ``method: robust``: the block sandwich, the systematic motion error and
the random walk from the residuals; posterior and record) once cold (its CasADi
functions built on first use) and --repeats times warm,
with the time of each step. The dense alternative is timed at T = 400 only: at T = 10,000
its n x n covariance alone would be 30,016^2 doubles, 7.2 GB.

Usage: ``python benchmarks/uncertainty_cost.py [--T 400,10000] [--noise 0,1] [--repeats 5]
[--out results/uncertainty_cost.md] [--clock cpu]``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

CHILD = r"""
import json, sys
import numpy as np
from tactile_nlp.base import clock
from tactile_nlp.posterior import uncertainty as U
from tactile_nlp.estimate.pipeline import estimate, load_data
from tactile_nlp.config.problem import load_problem
from tactile_nlp.config.estimation_settings import UncertaintySpec

T, noise, repeats = int(sys.argv[1]), float(sys.argv[2]), int(sys.argv[3])
sub = {400: 25, 10000: 1}[T] if T in (400, 10000) else 10000 // T
problem = load_problem(sys.argv[4], [f"estimation.subsample={sub}",
                       f"data.simulate.noise.contact_mm={noise}",
                       "estimation.uncertainty.enabled=false"])
log, truth, _ = load_data(problem)
t0 = clock.now()
res = estimate(problem, log, truth)
job = clock.now() - t0
spec = UncertaintySpec()
t0 = clock.now()
post, rec = U.of_estimate(res, spec)
cold = clock.now() - t0
warm, phases = [], []
for _ in range(repeats):
    t0 = clock.now()
    post, rec = U.of_estimate(res, spec)
    warm.append(clock.now() - t0)
    phases.append(post.phases)
dense = None
if res.nlp.layout.n_x <= 3000:
    U.MAX_TANGENT_DIM = 0
    t0 = clock.now()
    U.of_estimate(res, spec)
    dense = clock.now() - t0
print(json.dumps({
    "T": len(res.knots), "n_x": res.nlp.layout.n_x, "noise": noise,
    "iterations": res.total_iterations, "solve_s": res.total_solve_s, "job_s": job,
    "status": res.solve.status, "cold_s": cold, "warm_s": sorted(warm)[len(warm) // 2],
    "phases": {k: float(np.median([p[k] for p in phases])) for k in phases[0]},
    "dense_s": dense, "method": post.method, "dim": int(post.cov.tangent.Z.shape[1]),
}))
"""


def _env() -> str:
    """The BLAS thread setting of the run, as a command prefix (empty: the default)."""
    v = os.environ.get("OPENBLAS_NUM_THREADS")
    return f"OPENBLAS_NUM_THREADS={v} " if v else ""


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--T", default="400,10000")
    ap.add_argument("--noise", default="0,1", help="contact noise levels, mm")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--out", type=Path, default=ROOT / "results" / "uncertainty_cost.md")
    ap.add_argument("--clock", choices=("wall", "cpu"), default="wall",
                    help="the seconds every time is read in: wall, or each process's CPU "
                    "seconds (on a shared machine a wall time grows with everyone's load)")
    a = ap.parse_args(argv)
    env = {**os.environ, "TACTILE_NLP_CLOCK": a.clock}
    rows = []
    for T in [int(t) for t in a.T.split(",")]:
        for noise in [float(v) for v in a.noise.split(",")]:
            proc = subprocess.run(
                [sys.executable, "-c", CHILD, str(T), str(noise), str(a.repeats),
                 str(ROOT / "problems" / "square.yaml")],
                capture_output=True, text=True, cwd=ROOT, env=env)
            if proc.returncode != 0:
                print(proc.stderr[-3000:], file=sys.stderr)
                return 1
            rows.append(json.loads(proc.stdout.strip().splitlines()[-1]))
            print(rows[-1], file=sys.stderr)
    git = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, text=True,
                         capture_output=True).stdout.strip()
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    lines = [
        "# What the posterior covariance costs",
        "",
        f"Command: `{_env()}python benchmarks/uncertainty_cost.py --T {a.T} --noise {a.noise} "
        f"--repeats {a.repeats}{' --clock cpu' if a.clock == 'cpu' else ''}` (times in "
        f"{'CPU' if a.clock == 'cpu' else 'wall'} seconds; a shared {os.cpu_count()}-core "
        f"machine, load average "
        f"{load:.1f} at the end, Python {platform.python_version()}, code at {git}).",
        "",
        __doc__.split("\n\n")[1].strip(),
        "",
        "| T | n_x | contact noise mm | IPOPT it | solve s | covariance s (warm) | warm / solve "
        "| cold s | cold / solve | dense s |",
        "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        dense = "-" if r["dense_s"] is None else f"{r['dense_s']:.3f}"
        lines.append(
            f"| {r['T']:,} | {r['n_x']:,} | {r['noise']:g} | {r['iterations']} "
            f"| {r['solve_s']:.3f} | {r['warm_s']:.3f} | {100 * r['warm_s'] / r['solve_s']:.0f} % "
            f"| {r['cold_s']:.3f} | {100 * r['cold_s'] / r['solve_s']:.0f} % | {dense} |")
    lines += ["", "Where the warm time goes (median, s):", "",
              "| T | contact noise mm | " + " | ".join(rows[0]["phases"]) + " |",
              "|---:|---:|" + "---:|" * len(rows[0]["phases"])]
    for r in rows:
        lines.append(f"| {r['T']:,} | {r['noise']:g} | "
                     + " | ".join(f"{v:.3f}" for v in r["phases"].values()) + " |")
    lines += ["", "Method: " + ", ".join(sorted({f"{r['method']} ({r['dim']} tangent "
                                                 "coordinates)" for r in rows})) + "."]
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text("\n".join(lines) + "\n")
    print(a.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
