"""Benchmark of the estimator's formulations on problems/square.yaml (T = 400, N = 8).

Times build and solve, and reports G, cost and IPOPT iterations for the motion model as hard
constraints or soft penalties, the integrated or the paper's single-step prediction, and the
Gauss-Newton or exact Hessian, all on the same simulated log in one run (compare ratios:
absolute times drift on shared machines). Each row is one solve of that formulation with
the other defaults: no recovery after an implausible solve (``estimation.recover``: it
would restart the formulation from another start and hide what it does), the posterior
covariance off (it runs after the solve and is no part of the comparison); an implausible
or unconverged row is marked "exit 3".

    python benchmarks/estimator.py [--out results/estimator.md] [--max-iter 300]
"""

from __future__ import annotations

import argparse
import itertools
import platform
import sys
import time
from pathlib import Path

import casadi

from tactile_nlp.config.problem import load_problem
from tactile_nlp.estimate.pipeline import estimate, load_data

ROOT = Path(__file__).resolve().parent.parent


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--problem", type=Path, default=ROOT / "problems" / "square.yaml")
    ap.add_argument("--out", type=Path, default=ROOT / "results" / "estimator.md")
    ap.add_argument("--max-iter", type=int, default=300)
    args = ap.parse_args(argv)

    base = load_problem(args.problem)
    t0 = time.perf_counter()
    log, truth, _ = load_data(base)
    print(f"simulated {len(log)} samples in {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    rows = []
    combos = itertools.product(("hard", "soft"), ("integrated", "single"),
                               ("gauss-newton", "exact"))
    for motion, prediction, hessian in combos:
        problem = load_problem(args.problem, [
            f"estimation.motion={motion}", f"estimation.prediction={prediction}",
            f"estimation.hessian={hessian}", f"estimation.solver.max_iter={args.max_iter}",
            "estimation.uncertainty.enabled=false", "estimation.recover=false",
        ])
        r = estimate(problem, log, truth)
        row = dict(motion=motion, prediction=prediction, hessian=hessian,
                   G=r.metrics["G_mm"], cost=r.solve.f, it=r.total_iterations,
                   solves=len(r.stages) + 1, build=r.total_build_s, solve=r.total_solve_s,
                   status=r.solve.status + ("" if r.solve.success else " (exit 3)"))
        rows.append(row)
        print(" ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}"
                       for k, v in row.items()), file=sys.stderr, flush=True)
    ref = rows[0]["build"] + rows[0]["solve"]
    lines = [
        "# Estimator formulations on the paper's square (T = 400, N = 8, noiseless)",
        "",
        f"Command: `python benchmarks/estimator.py --max-iter {args.max_iter}`  ",
        f"Machine: {platform.processor() or platform.machine()}, Python "
        f"{platform.python_version()}, CasADi {casadi.__version__}, IPOPT with MUMPS.  ",
        "Times in seconds, measured in one run on a shared 2-core machine; the last column is "
        "build + solve relative to the first row. Each row is one solve of the formulation "
        "with the other defaults, no recovery after an implausible solve "
        "(`estimation.recover=false`) and the posterior covariance off; exit 3: "
        "implausible or not converged. Paper (MATLAB lsqnonlin): G = 7.1 mm, about 1,900 s.",
        "",
        "| motion | prediction | Hessian | G (mm) | cost | solves | iterations | build (s) "
        "| solve (s) | build+solve / first row | IPOPT status |",
        "|---|---|---|---:|---:|---:|---:|---:|---:|---:|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['motion']} | {r['prediction']} | {r['hessian']} | {r['G']:.3f} | "
            f"{r['cost']:.4g} | {r['solves']} | {r['it']} | {r['build']:.2f} | "
            f"{r['solve']:.2f} | "
            f"{(r['build'] + r['solve']) / ref:.2f} | {r['status']} |"
        )
    text = "\n".join(lines) + "\n"
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
