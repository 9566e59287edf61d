"""One estimate of the square (N = 8, hard) at T knots with problem overrides, as one JSON
line (times, iterations, G, peak memory): for timing a solver option as a whole process
(e.g. ``/usr/bin/time -v python benchmarks/solve_once.py 10000
estimation.solver.ipopt.mumps_pivot_order=5``, alternated with the default).

Usage: ``python benchmarks/solve_once.py T [OVERRIDE ...]``
"""

from __future__ import annotations

import json
import os
import resource
import sys
import time
from pathlib import Path

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

ROOT = Path(__file__).resolve().parents[1]


def main() -> int:
    from tactile_nlp.bench.runner import Config
    from tactile_nlp.estimate import pipeline

    T, over = int(sys.argv[1]), sys.argv[2:]
    problem = Config(T, 8, "hard", overrides=over).load(ROOT / "problems" / "square.yaml")
    log, truth, _ = pipeline.load_data(problem)
    t0 = time.perf_counter()
    est = pipeline.estimate(problem, log, truth)
    s = est.solve
    print(json.dumps({"T": T, "overrides": over, "estimate_s": time.perf_counter() - t0,
                      "build_s": est.total_build_s, "solve_s": est.total_solve_s,
                      "iterations": est.total_iterations, "G_mm": est.metrics.get("G_mm"),
                      "cost": s.f, "status": s.status,
                      "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
