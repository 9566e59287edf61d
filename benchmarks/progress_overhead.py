"""What the solve's progress line costs: the time CasADi spends in the IPOPT iteration
callback (its own statistics, ``t_wall_callback_fun`` / ``t_proc_callback_fun``), against the
whole IPOPT solve, on the default square and a 100-iteration soft-motion triangle.

``python benchmarks/progress_overhead.py`` prints a Markdown table (results/progress_overhead.md).
"""

from __future__ import annotations

import logging
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from tactile_nlp.config.problem import load_problem  # noqa: E402
from tactile_nlp.estimate.pipeline import estimate, load_data  # noqa: E402

CASES = [
    ("square (default job)", "problems/square.yaml", []),
    ("triangle, soft motion, 100 iterations", "problems/triangle.yaml",
     ["estimation.motion=soft", "estimation.solver.max_iter=100"]),
]


def main() -> None:
    """One solve a case with the progress callback attached (logging at INFO, lines
    discarded), the covariance off (it runs after IPOPT)."""
    logger = logging.getLogger("tactile_nlp")
    logger.addHandler(logging.NullHandler())
    logger.setLevel(logging.INFO)
    print("| case | iterations | callback calls | IPOPT solve (s) | in the callback, wall (s) "
          "| in the callback, CPU (s) | wall share |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    for name, path, sets in CASES:
        problem = load_problem(ROOT / path, [*sets, "estimation.uncertainty.enabled=false"])
        log, truth, _ = load_data(problem)
        r = estimate(problem, log, truth)
        st = r.solve.stats
        wall, cpu = st["t_wall_callback_fun"], st["t_proc_callback_fun"]
        print(f"| {name} | {r.solve.iterations} | {st['n_call_callback_fun']} | "
              f"{r.solve.solve_s:.2f} | {wall:.4f} | {cpu:.4f} | "
              f"{100 * wall / r.solve.solve_s:.1f} % |")


if __name__ == "__main__":
    main()
