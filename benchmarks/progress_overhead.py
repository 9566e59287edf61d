"""What the solve's progress line costs: the time CasADi spends in the IPOPT iteration
callback (its own statistics, ``t_wall_callback_fun`` / ``t_proc_callback_fun``), against the
whole IPOPT solve, on the default square and a 100-iteration soft-motion triangle.

``python benchmarks/progress_overhead.py [--out results/progress_overhead.md]`` prints the
Markdown report (and writes it to --out).
"""

from __future__ import annotations

import argparse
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


HEADER = """# What the solve's progress line costs

Command: `python benchmarks/progress_overhead.py --out results/progress_overhead.md` (one \
run a case, two cores shared with other work). CasADi's own statistics of the IPOPT \
iteration callback (`t_wall_callback_fun`, `t_proc_callback_fun`) against the IPOPT solve: \
the callback reads the clock every iteration and writes a line (cost, constraint \
violation, G so far) every {every:g} s; the last case wrote {lines} lines in its {solve:.1f} \
s, each with a G evaluation.
"""


def main() -> None:
    """One solve a case with the progress callback attached (logging at INFO, lines
    discarded), the covariance off (it runs after IPOPT)."""
    from tactile_nlp.estimate import solve_progress

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=None, help="also write the report here")
    args = ap.parse_args()
    logger = logging.getLogger("tactile_nlp")
    logger.addHandler(logging.NullHandler())
    logger.setLevel(logging.INFO)
    lines = 0

    class Count(logging.Handler):
        def emit(self, record: logging.LogRecord) -> None:
            nonlocal lines
            lines += "IPOPT iteration" in record.getMessage()

    logging.getLogger("tactile_nlp.estimate.solver").addHandler(Count())
    rows = ["| case | iterations | callback calls | IPOPT solve (s) | in the callback, wall (s) "
            "| in the callback, CPU (s) | wall share |", "|---|---:|---:|---:|---:|---:|---:|"]
    solve_s = 0.0
    for name, path, sets in CASES:
        problem = load_problem(ROOT / path, [*sets, "estimation.uncertainty.enabled=false"])
        log, truth, _ = load_data(problem)
        lines = 0
        r = estimate(problem, log, truth)
        st = r.solve.stats
        wall, cpu = st["t_wall_callback_fun"], st["t_proc_callback_fun"]
        solve_s = r.solve.solve_s
        rows.append(f"| {name} | {r.solve.iterations} | {st['n_call_callback_fun']} | "
                    f"{r.solve.solve_s:.2f} | {wall:.4f} | {cpu:.4f} | "
                    f"{100 * wall / r.solve.solve_s:.1f} % |")
    text = (HEADER.format(every=solve_progress.EVERY_S, lines=lines, solve=solve_s) + "\n"
            + "\n".join(rows) + "\n")
    print(text, end="")
    if args.out is not None:
        args.out.write_text(text)


if __name__ == "__main__":
    main()
