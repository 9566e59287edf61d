"""The coarse-to-fine defaults against the old ones, on logs we did not make ourselves and on
short ones (docs/speed.md): each case solved with the old settings (A: every raw step in
the coarse stage, the solver's own stall rule after it) and the new defaults (B), one
after the other in this process, on the CPU clock.

    python benchmarks/continuation_ab.py --out results/continuation_ab.md \
        --solver ipopt structured [--case FILE:OVERRIDE,OVERRIDE ...]

A case is a problem file and its overrides (comma-separated), e.g.
``problems/physics_square.yaml:estimation.subsample=5`` (the engine's 10,000 rows on 2,000
knots: a coarse stage of 400 knots runs first). The covariance is off (it does not change
the solve).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")
os.environ["TACTILE_NLP_CLOCK"] = "cpu"

ROOT = Path(__file__).resolve().parents[1]
OLD = ["estimation.continuation.fine_stall_iter=null",
       "estimation.continuation.max_substeps=null"]
DEFAULT_CASES = [
    "problems/physics_square.yaml:estimation.subsample=5",
    "problems/physics_triangle.yaml:estimation.subsample=5",
    "problems/physics_rough_square.yaml:estimation.subsample=4",
    "problems/physics_rough_triangle.yaml:estimation.subsample=4",
    "problems/square.yaml:data.simulate.steps=2500,estimation.subsample=2",
]


def _one(path: str, over: list[str]) -> dict:
    from tactile_nlp.config.problem import load_problem
    from tactile_nlp.estimate.pipeline import estimate, load_data

    problem = load_problem(path, over)
    log, truth, _ = load_data(problem)
    t0 = time.process_time()
    e = estimate(problem, log, truth)
    s = e.solve
    return {"knots": len(e.knots), "G": (e.metrics or {}).get("G_mm"), "cost": s.f,
            "success": bool(s.success), "iterations": e.total_iterations,
            "cpu": time.process_time() - t0,
            "stages": ", ".join(f"{st.n_knots}: {st.iterations}" for st in e.stages),
            "fallback": s.stats.get("structured_status")}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--solver", nargs="+", default=["ipopt"])
    ap.add_argument("--case", nargs="+", default=DEFAULT_CASES)
    a = ap.parse_args()
    os.chdir(ROOT)
    cmd = "python benchmarks/continuation_ab.py " + " ".join(sys.argv[1:])
    lines = [
        "# Coarse-to-fine: the old settings (A) against the new defaults (B)", "",
        f"Command: `{cmd}`", "",
        "A: `" + " ".join(OLD) + "` (every raw step in the coarse stage; after it, the "
        "solver's stall rule, 3 stalled iterations). B: the defaults (a coarse interval of k raw "
        "steps in runs of k // 25; the stage after the coarse one stops at its first stalled "
        "iteration). CPU s: the whole estimate (covariance off), one process, A and B in "
        "turn. Stages: knots: iterations of each stage before the last.", "",
        "| case | solver | settings | knots | G mm | cost | success | iterations | CPU s "
        "| stages | structured solver's fallback |",
        "|---|---|---|---:|---:|---:|---|---:|---:|---|---|",
    ]
    for case in a.case:
        path, _, extra = case.partition(":")
        extra_over = [o for o in extra.split(",") if o]
        for solver in a.solver:
            for name, over in (("A", OLD), ("B", [])):
                r = _one(path, [f"estimation.solver.method={solver}",
                                "estimation.uncertainty.enabled=false", *extra_over, *over])
                g = "-" if r["G"] is None else f"{r['G']:.4f}"
                lines.append(
                    f"| {Path(path).name} {' '.join(extra_over)} | {solver} | {name} | "
                    f"{r['knots']} | {g} | {r['cost']:.4f} | {r['success']} | "
                    f"{r['iterations']} | {r['cpu']:.2f} | {r['stages']} | "
                    f"{r['fallback'] or '-'} |")
                print(lines[-1], flush=True)
    a.out.write_text("\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
