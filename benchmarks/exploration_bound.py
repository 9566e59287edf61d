"""The least object-frame probe path, from each problem's start, that touches every side.

Usage: python benchmarks/exploration_bound.py [SHAPE ...]   (default: square triangle
hexagon; problems/SHAPE.yaml). Prints a Markdown table of
:func:`tactile_nlp.bench.exploration_bound.problem_bound` (what it bounds and why: that
module's docstring). ``benchmarks/exploration_table.py`` puts it beside the runs, with A,
the most a run's object-frame path ran ahead of its travel, and L - A, the least world travel.
"""

from __future__ import annotations

import sys
from pathlib import Path

from tactile_nlp.bench.exploration_bound import TOUCH_TOL_MM, problem_bound
from tactile_nlp.config.problem import load_problem


def main(shapes: list[str]) -> None:
    print(f"| shape | sides | probe radius (mm) | start | touching every side (a contact within "
          f"{TOUCH_TOL_MM} mm): object-frame path at least, L (mm) |")
    print("|---|---|---|---|---|")
    for s in shapes:
        f = Path("problems") / f"{s}.yaml"
        pb = load_problem(f)
        L = problem_bound(f)
        print(f"| {s} | {len(pb.object.vertices())} | {pb.probe.radius:g} | "
              f"{pb.data.simulate.start} | {'-' if L is None else f'{L:.1f}'} |")


if __name__ == "__main__":
    main(sys.argv[1:] or ["square", "triangle", "hexagon"])
