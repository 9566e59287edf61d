"""The structured Gauss-Newton solver against IPOPT/MUMPS on the same NLP: the short square
and the same log with a contact gap, with IPOPT's stall stop (the default, relative cost
change 1e-3) and a tighter one (1e-5). Prints a markdown table (cost, iterations, G, CPU s,
the difference of the solutions).

    python benchmarks/structured_vs_ipopt.py --out results/structured_vs_ipopt.md
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from tactile_nlp.base.fileio import write_text_atomic
from tactile_nlp.config.problem import load_problem
from tactile_nlp.estimate.pipeline import estimate, load_data

SHORT = ["data.simulate.steps=2500", "data.simulate.step_mm=0.4", "estimation.subsample=10",
         "estimation.uncertainty.enabled=false"]
CASES = {"square": [], "square with a gap": ["data.simulate.gaps=[[1000,1150]]"]}
RULES = {"1e-3 (default)": [], "1e-5": ["estimation.solver.ipopt.acceptable_obj_change_tol=1e-5"]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--problem", default="problems/square.yaml")
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--engine", nargs="*", default=[],
                    help="also these problem files as they are (e.g. the physics-engine logs), "
                    "the default stall rule only; PATH:key=value,key=value with overrides")
    args = ap.parse_args()
    lines = ["# The structured solver against IPOPT/MUMPS (the same NLP)", "",
             "Command: `python benchmarks/structured_vs_ipopt.py"
             + (f" --out {args.out}" if args.out else "")
             + (" --engine " + " ".join(args.engine) if args.engine else "") + "`", "",
             "The short square (2,500 steps of 0.4 mm, T = 250, hard motion), noiseless; "
             "stall rule: the relative change of the cost below which 3 iterations stop the "
             "solve (both solvers). CPU s: the whole estimate (one process, one after the "
             "other). Differences: structured minus IPOPT. Rows named by a problem file: "
             "that problem as it is (its own log, physics estimated where it says so).", "",
             "| case | stall rule | solver | status | iterations | cost | G mm | CPU s "
             "| max pose diff mm | max shape diff mm | cost diff % |",
             "|---|---|---|---|---:|---:|---:|---:|---:|---:|---:|"]
    cases = [(args.problem, case, SHORT + extra, rule, more) for case, extra in CASES.items()
             for rule, more in RULES.items()]
    for spec in args.engine:  # PATH or PATH:key=value,key=value
        path, _, sets = spec.partition(":")
        cases.append((path, spec.replace(":", " ").replace(",", " "),
                      ["estimation.uncertainty.enabled=false"] + [s for s in sets.split(",")
                                                                   if s],
                      "1e-3 (default)", []))
    for path, case, extra, rule, more in cases:
        runs = {}
        for method in ("ipopt", "structured"):
            problem = load_problem(path, extra + more
                                   + [f"estimation.solver.method={method}"])
            log, truth, _ = load_data(problem)
            c0 = time.process_time()
            runs[method] = (estimate(problem, log, truth), time.process_time() - c0)
        ip = runs["ipopt"][0]
        for method, (e, cpu) in runs.items():
            diff = ["-", "-", "-"]
            if method == "structured":
                diff = [f"{np.abs(e.poses[:, :2] - ip.poses[:, :2]).max():.4f}",
                        f"{np.abs(e.shape - ip.shape).max():.4f}",
                        f"{100 * (e.solve.f - ip.solve.f) / ip.solve.f:+.2f}"]
            fell = e.solve.stats.get("structured_status")
            status = e.solve.status + (f" (IPOPT after: {fell})" if fell else "")
            lines.append(f"| {case} | {rule} | {method} | {status} | {e.total_iterations} "
                         f"| {e.solve.f:.5f} | {e.metrics.get('G_mm', float('nan')):.4f} "
                         f"| {cpu:.2f} | "
                         + " | ".join(diff) + " |")
            print(lines[-1], flush=True)
    text = "\n".join(lines) + "\n"
    if args.out:
        write_text_atomic(args.out, text)
    else:
        print(text)


if __name__ == "__main__":
    main()
