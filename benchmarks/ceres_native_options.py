"""The native Ceres peer's linear solver, measured (docs/speed.md): the bench's soft square
(K, L x 1e5, its 10,000-step log) solved by ``ceres_c`` with each of Ceres's sparse normal
Cholesky back ends and CGNR, in this process, on the CPU clock.

    python benchmarks/ceres_native_options.py --T 10000 [--solvers suitesparse eigen cgnr]
        [--tolerances 1e-8 1e-3]

``--tolerances``: Ceres's function and parameter tolerance (the bench's peers use 1e-8);
each linear solver runs with each.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")
os.environ["TACTILE_NLP_CLOCK"] = "cpu"

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def main() -> int:
    import pickle

    from tactile_nlp.bench.peers.base import get_peer
    from tactile_nlp.bench.report import G_TARGET_MM
    from tactile_nlp.bench.runner import RAW_STEPS, Config, simulate_once

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--T", type=int, default=10000)
    ap.add_argument("--solvers", nargs="+", default=["suitesparse", "eigen", "cgnr"])
    ap.add_argument("--tolerances", nargs="+", type=float, default=[1e-8])
    args = ap.parse_args()
    problem_path = ROOT / "problems" / "square.yaml"
    with tempfile.TemporaryDirectory() as tmp:
        pk = Path(tmp) / "log.pkl"
        simulate_once(problem_path, pk, RAW_STEPS)
        log, truth = pickle.loads(pk.read_bytes())
    cfg = Config(args.T, 8, "soft", "ceres_c", stiff=1e5)
    problem = cfg.load(problem_path, ["estimation.motion=soft"])
    print(f"| linear solver | tolerance | time to G <= {G_TARGET_MM} mm s | build+solve s "
          "| iterations | last stage s/iteration | in the evaluation passes s | final G mm |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|")
    for name, tol in [(n, t) for n in args.solvers for t in args.tolerances]:
        run = get_peer("ceres_c", max_iterations=500, linear_solver=name,
                       tolerance=tol).solve(problem, log, truth)
        last = run.last
        t = run.time_to_G(G_TARGET_MM)
        print(f"| {name} | {tol:g} | {'-' if t is None else f'{t:.2f}'} | "
              f"{run.total('build_s') + run.total('solve_s'):.2f} | {run.total('iterations')} "
              f"| {last.solve_s / max(last.iterations, 1):.4f} | {run.total('callback_s'):.2f} "
              f"| {last.G_mm:.4f} |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
