"""The batch estimator on contour following in either sense, from the same start.

Usage: python benchmarks/explore_clockwise.py [LENGTH_MM] [SHAPE]   (default 400, square)
Follows problems/SHAPE.yaml's object for LENGTH_MM counter-clockwise, then clockwise,
with the commanded simulator (1 mm steps, a knot every 5 mm, the first pose known) and
prints the batch solve's status and G for each.
"""

from __future__ import annotations

import sys

import numpy as np

from tactile_nlp.config.problem import load_problem
from tactile_nlp.data.commanded import Follow
from tactile_nlp.estimate.outcome import Truth
from tactile_nlp.estimate.pipeline import estimate
from tactile_nlp.explore import loop


def main(length_mm: float, shape: str = "square") -> None:
    prob = load_problem(f"problems/{shape}.yaml", ["estimation.subsample=5",
                                                   "estimation.initial_guess.pose=[0, 0, 0]"])
    print("| sense | status | G (mm) | object turned (deg) |")
    print("|---|---|---|---|")
    for sense, name in ((1, "counter-clockwise"), (-1, "clockwise")):
        sim = loop.world(prob, 1.0)
        sim.run(Follow(length_mm, sense))
        log = sim.log()
        e = estimate(prob, log, Truth(sim.vertices, log.true_pose))
        print(f"| {name} | {e.solve.status} | {e.metrics['G_mm']:.4g} | "
              f"{np.degrees(log.true_pose[-1, 2]):.1f} |")


if __name__ == "__main__":
    main(float(sys.argv[1]) if len(sys.argv) > 1 else 400.0,
         sys.argv[2] if len(sys.argv) > 2 else "square")
