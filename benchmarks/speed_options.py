"""The solver-side speed options of issue 6, each switched off (or on) against the default,
in one process, repeated and interleaved (results/speed_options.md).

Rows, for the noise-free square at T = 400 and T = 10,000 (N = 8, hard, P+S):

- default: the iterate cache, ``fixed_variable_treatment: make_parameter_nodual``, MUMPS
  with the QAMD ordering, one thread;
- no iterate cache: IPOPT's grad_f, jac_g and hess_lag as three CasADi functions (the
  requested-size solve; a coarse stage keeps the cache);
- ``make_parameter``: IPOPT's default treatment of the fixed gauge variable;
- ``mumps_pivot_order: 7``: IPOPT's automatic MUMPS ordering;
- ``threads: 2``: CasADi's thread map over knots and intervals.

Each variant runs ``--repeats`` times, the variants interleaved (A B C ... A B C ...), so
that a change in the machine's load hits all of them; the table gives the best and the
median of the total ``estimate()`` time, the iterations and G (which must not change).

Usage: ``python benchmarks/speed_options.py [--T 400 10000] [--repeats 5]
[--out results/speed_options.md]``
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time
from pathlib import Path
from typing import Any

from tactile_nlp.bench.runner import SUBSAMPLE_FOR_T
from tactile_nlp.config.problem import load_problem
from tactile_nlp.estimate import pipeline, solver

ROOT = Path(__file__).resolve().parents[1]
PROBLEM = ROOT / "problems" / "square.yaml"
VARIANTS: list[tuple[str, list[str], bool]] = [  # label, overrides, iterate cache
    ("default", [], True),
    ("no iterate cache", [], False),
    ("fixed_variable_treatment: make_parameter",
     ["estimation.solver.ipopt={fixed_variable_treatment: make_parameter}"], True),
    ("mumps_pivot_order: 7 (automatic)", ["estimation.solver.ipopt={mumps_pivot_order: 7}"],
     True),
    ("threads: 2", ["estimation.solver.threads=2"], True),
]


def one(problem: Any, log: Any, truth: Any, cached: bool) -> dict[str, Any]:
    factory = None if cached else (lambda nlp, opts: solver.make_solver(nlp, opts, cached=False))
    t0 = time.perf_counter()
    est = pipeline.estimate(problem, log, truth, solver_factory=factory)
    return {"total_s": time.perf_counter() - t0, "iterations": est.total_iterations,
            "G_mm": est.metrics["G_mm"],
            "grad_f_calls": est.solve.stats.get("n_call_nlp_grad_f", -1)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--T", type=int, nargs="+", default=[400, 10000])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--out", type=Path, default=ROOT / "results" / "speed_options.md")
    args = ap.parse_args(argv)

    log, truth, _ = pipeline.load_data(load_problem(PROBLEM))
    load0 = os.getloadavg()[0]
    lines = [
        "# Solver speed options, one at a time against the default",
        "",
        f"Command: `python benchmarks/speed_options.py --T {' '.join(map(str, args.T))} "
        f"--repeats {args.repeats}`",
        "",
        f"Machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores; "
        f"load average {load0:.2f} at the start. Square, noise-free, N = 8, hard, P+S; "
        "seconds: the whole `estimate()` (build, coarse stage if any, solve) in one "
        "process, variants interleaved; best and median of the repeats. grad_f requests: "
        "the last stage's `n_call_nlp_grad_f`, IPOPT's calls of its gradient callback (with "
        "the cache, a second call at the same iterate is a cache read). Differences under "
        "about 10 % are within the run-to-run noise of this shared machine.",
        "",
        "| T | variant | best s | median s | vs default (median) | iterations | G mm "
        "| grad_f requests |",
        "|---:|---|---:|---:|---:|---:|---:|---:|",
    ]
    for T in args.T:
        problems = [(label, load_problem(PROBLEM, [f"estimation.subsample={SUBSAMPLE_FOR_T[T]}",
                                                   *over]), cached)
                    for label, over, cached in VARIANTS]
        runs: dict[str, list[dict[str, Any]]] = {label: [] for label, _, _ in problems}
        one(problems[0][1], log, truth, True)  # warm-up: imports, plugin loading
        for r in range(args.repeats):
            for label, problem, cached in problems:
                runs[label].append(one(problem, log, truth, cached))
            print(f"T={T}: repeat {r + 1}/{args.repeats} done", flush=True)
        base = statistics.median(x["total_s"] for x in runs["default"])
        for label, _, _ in problems:
            xs = runs[label]
            med = statistics.median(x["total_s"] for x in xs)
            last = xs[-1]
            lines.append(
                f"| {T} | {label} | {min(x['total_s'] for x in xs):.3f} | {med:.3f} | "
                f"{med / base:.2f} | {last['iterations']} | {last['G_mm']:.4f} | "
                f"{last['grad_f_calls']} |")
    lines.append("")
    lines.append(f"Load average at the end: {os.getloadavg()[0]:.2f}.")
    args.out.write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
