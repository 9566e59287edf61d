"""Each solver started from the other's final point, on the last stage's NLP of one problem:
is the point either ends at a minimum the other accepts? Prints a markdown table (cost, G).

    python benchmarks/structured_cross_start.py problems/physics_ellipse.yaml --out FILE
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from tactile_nlp.base.fileio import write_text_atomic
from tactile_nlp.config.problem import load_problem
from tactile_nlp.estimate import structured_solver as ss
from tactile_nlp.estimate.pipeline import estimate, evaluate, load_data
from tactile_nlp.estimate.solver import solve
from tactile_nlp.nlp.item_blocks import ItemBlocks


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("problem")
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()
    runs = {}
    for method in ("ipopt", "structured"):
        problem = load_problem(args.problem, ["estimation.uncertainty.enabled=false",
                                              f"estimation.solver.method={method}"])
        log, truth, _ = load_data(problem)
        runs[method] = (problem, estimate(problem, log, truth))
    (problem, ip), (_, st) = runs["ipopt"], runs["structured"]
    if ip.nlp.layout.n_x != st.nlp.layout.n_x or not np.array_equal(ip.p, st.p):
        raise SystemExit("the two estimates' last stages are different NLPs")
    _, truth, _ = load_data(problem)
    spec = problem.estimation.solver

    def g_of(x: np.ndarray) -> float:
        shape, poses, _ = ip.nlp.layout.unpack_x(x)
        return float(evaluate(shape, poses, truth.vertices, truth.poses[ip.knots])["G_mm"])

    ib = ItemBlocks(ip.nlp.structure, ip.nlp.terms)
    from_st = solve(ip.nlp, st.solve.x, ip.p, ip.lbx, ip.ubx, spec)
    from_ip = ss.solve_structured(ib, ip.solve.x, ip.p, ip.lbx, ip.ubx,
                                  ss.structured_options(ip.nlp, spec))
    rows = [("IPOPT's estimate", "ipopt", ip.solve),
            ("the structured estimate", "structured", st.solve),
            ("IPOPT from the structured estimate", "ipopt", from_st),
            ("the structured solver from IPOPT's estimate", "structured", from_ip)]
    lines = ["# Each solver from the other's final point (the last stage's NLP)", "",
             f"Command: `python benchmarks/structured_cross_start.py {args.problem}"
             + (f" --out {args.out}" if args.out else "") + "`", "",
             "Both estimates as `solve` makes them (every stage; uncertainty off), then one "
             "solve of the last stage's NLP from the other's final point (cost: IPOPT's f, "
             "twice the half sum of squares).", "",
             "| point | solver | status | iterations | cost | G mm |",
             "|---|---|---|---:|---:|---:|"]
    for name, solver, out in rows:
        lines.append(f"| {name} | {solver} | {out.status} | {out.iterations} | {out.f:.5f} "
                     f"| {g_of(out.x):.4f} |")
        print(lines[-1], flush=True)
    text = "\n".join(lines) + "\n"
    if args.out:
        write_text_atomic(args.out, text)
    else:
        print(text)


if __name__ == "__main__":
    main()
