"""The estimator's floor on a world: the batch G of ever longer contour-following logs.

Usage: python benchmarks/explore_floor.py SHAPE WORLD L [L ...] [--set KEY=VALUE ...]   (WORLD
own | engine; the lengths in mm of probe travel; ``--set`` as the command line's, e.g.
``estimation.control_points=32``). One log of contour following counter-clockwise in 25 mm
follows (as ``tactile-nlp explore --policy contour --follow-mm 25`` makes it, the same
settings: 1 mm probe steps, a knot every 5 mm, the first pose known) is made to the largest
L; the batch estimator with the full settings solves its first L mm for each L. Where G
stays above 0.5 mm however long the log, no exploration policy can bring the estimator
below it on that world: the floor is the estimator's (its outline model or the world's
pushing), not the exploration's. Prints a Markdown table.
"""

from __future__ import annotations

import sys
import time

import numpy as np

from tactile_nlp.config.problem import load_problem
from tactile_nlp.data.commanded import Approach, Follow
from tactile_nlp.estimate.outcome import Truth
from tactile_nlp.estimate.pipeline import estimate
from tactile_nlp.explore.loop import world


def problem_of(shape: str, knot_mm: float = 5.0, step_mm: float = 1.0,
               sets: list[str] | None = None):  # noqa: ANN201
    """The problem as ``explore`` sets it: a knot every ``knot_mm``, the first pose known;
    then ``sets``."""
    first = load_problem(f"problems/{shape}.yaml")
    p = list(first.data.simulate.initial_pose)
    return load_problem(f"problems/{shape}.yaml", [
        f"estimation.subsample={max(1, round(knot_mm / step_mm))}",
        f"estimation.initial_guess.pose=[{p[0]}, {p[1]}, {p[2]}]", *(sets or [])])


def main(shape: str, kind: str, lengths: list[float], sets: list[str]) -> None:
    problem = problem_of(shape, sets=sets)
    if kind == "engine":
        from tactile_nlp.bench.engine_world import engine_world

        sim = engine_world(problem, 1.0)
    else:
        sim = world(problem, 1.0)
    t0 = time.perf_counter()
    travel = [0.0]
    while sim.travel_mm < max(lengths):
        if not sim.touching():  # lost (the engine): back along the last sensed normal
            log = sim.log()
            hit = np.flatnonzero(log.in_contact) if log.in_contact is not None \
                else np.arange(len(log))
            if len(hit):
                q, d = log.contact[hit[-1]], -log.normal[hit[-1]]
            else:  # no contact yet: towards the first pose (vision gives it)
                q = np.asarray(problem.data.simulate.initial_pose[:2], dtype=float)
                d = (q - sim.probe) / np.hypot(*(q - sim.probe))
                q = sim.probe + 5.0 * d  # the approach starts where the probe is
            rows = sim.run(Approach(tuple(q), tuple(d), standoff_mm=5.0, reach_mm=200.0))
            travel += [sim.travel_mm] * rows
            continue
        rows = sim.run(Follow(25.0, 1))
        travel += [sim.travel_mm] * rows  # the travel at the end of each row's follow
    full = sim.log()
    travel = np.asarray(travel[: len(full)])
    what = f" ({' '.join(sets)})" if sets else ""
    print(f"{shape}, {kind} world{what}: {len(full)} rows, {sim.travel_mm:.0f} mm of contour "
          f"following in {time.perf_counter() - t0:.0f} s")
    print()
    print("| shape | world | log (mm of travel) | rows | batch G (mm) | status | time (s) |")
    print("|---|---|---|---|---|---|---|")
    for L in sorted(lengths):
        n = int(np.searchsorted(travel, L + 1e-6, side="right"))
        log = full.slice(0, n)
        t1 = time.perf_counter()
        est = estimate(problem, log, Truth(sim.vertices, log.true_pose))  # truth: evaluation
        g = est.metrics.get("G_mm")
        print(f"| {shape} | {kind} | {L:.0f} | {n} | "
              f"{'-' if g is None else f'{g:.3f}'} | {est.solve.status} | "
              f"{time.perf_counter() - t1:.0f} |", flush=True)


if __name__ == "__main__":
    args = sys.argv[3:]
    cut = args.index("--set") if "--set" in args else len(args)
    main(sys.argv[1], sys.argv[2], [float(x) for x in args[:cut]],
         [a for a in args[cut:] if a != "--set"])
