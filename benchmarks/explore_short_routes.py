"""Can any route of a given travel reach G <= 0.5 mm? The batch G of designed short logs.

Usage: python benchmarks/explore_short_routes.py SHAPE BUDGET [X ...]   (problems/SHAPE.yaml,
the own world; BUDGET mm of probe travel; X the first legs, mm, default every 25 mm).
Every route follows the contour from the start x mm one way, back over it, and on the other
way to the end of the budget (x from 0 to BUDGET / 2, either sense first: the shortest
routes to the arcs of the outline that a route of that travel can touch, by the projection
argument of :mod:`tactile_nlp.bench.exploration_bound`; a jump through free space reaches no
more outline for its travel and logs no contacts on the way). Each log is made with the
explorer's settings (1 mm probe steps, a knot every 5 mm, the first pose known) and solved
once by the batch estimator with the full settings (cold). Prints a Markdown table: the
route, the travel by which every side was touched (the true pose: evaluation only), G.
"""

from __future__ import annotations

import sys
import time

import numpy as np

from tactile_nlp.bench.exploration_bound import log_geometry
from tactile_nlp.data.commanded import Follow
from tactile_nlp.estimate.outcome import Truth
from tactile_nlp.estimate.pipeline import estimate
from tactile_nlp.explore.loop import world

sys.path.insert(0, "benchmarks")
from explore_floor import problem_of  # noqa: E402


def route_log(problem, first: int, x: float, budget: float):  # noqa: ANN001, ANN201
    """The log of: follow ``x`` mm in sense ``first``, back, on the other way to ``budget``."""
    sim = world(problem, 1.0)
    if x > 0:
        sim.run(Follow(x, first))
    rest = budget - sim.travel_mm
    if rest > 0:
        sim.run(Follow(rest, -first))
    return sim


def main(shape: str, budget: float, legs: list[float] | None = None) -> None:
    problem = problem_of(shape)
    print(f"| route ({shape}, {budget:.0f} mm) | travel (mm) | every side touched at (mm) | "
          "batch G (mm) | status | time (s) |")
    print("|---|---|---|---|---|---|")
    best = None
    for first in (1, -1):
        for x in legs if legs else np.arange(0.0, 0.5 * budget + 1e-9, 25.0):
            sim = route_log(problem, first, float(x), budget)
            log = sim.log()
            touched, _ = log_geometry(log, sim.vertices)
            t0 = time.perf_counter()
            try:
                est = estimate(problem, log, Truth(sim.vertices, log.true_pose))
                g, status = est.metrics.get("G_mm"), est.solve.status
            except (ValueError, RuntimeError) as e:
                g, status = None, f"{type(e).__name__}"
            a, b = ("ccw", "cw") if first == 1 else ("cw", "ccw")
            name = (f"{b} {budget:.0f}" if x == 0 else f"{a} {x:.0f}, back, {b} "
                    f"{budget - 2 * x:.0f}")
            print(f"| {name} | {sim.travel_mm:.0f} | "
                  f"{'never' if touched is None else f'{touched:.0f}'} | "
                  f"{'-' if g is None else f'{g:.3f}'} | {status} | "
                  f"{time.perf_counter() - t0:.0f} |", flush=True)
            if g is not None and (best is None or g < best[0]):
                best = (g, name)
    if best is not None:
        print(f"\nbest: {best[1]}, G = {best[0]:.3f} mm")


if __name__ == "__main__":
    main(sys.argv[1], float(sys.argv[2]), [float(a) for a in sys.argv[3:]])
