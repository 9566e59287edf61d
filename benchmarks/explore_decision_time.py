"""Wall time of one decision of each exploration policy at N = 8 control points.

Usage: python benchmarks/explore_decision_time.py [REPEATS]
A decision is a ``plan`` (candidates, scores, the safety prediction on the estimate) on a
100 mm square estimate, the probe at its lower edge (touching, or 0 mm away having lost the
contact), the posterior a 5 mm standard deviation on every control point; the first call
(building CasADi's one-step Function) is reported apart. "info, every candidate scored" is
the info policy planning a transit for every candidate (its best-first search switched off):
the ratio to "info" is what the search saves, measured in the same run. The CPU columns
are the process's CPU time of a decision (time.process_time): what it costs on one core,
whatever else runs; the wall columns are what it took on the machine as loaded.
"""

from __future__ import annotations

import sys
import time

import numpy as np

from tactile_nlp.explore.policies import make_policy
from tactile_nlp.explore.state import ExploreState

SQUARE = np.array([[-50.0, -50.0], [0.0, -50.0], [50.0, -50.0], [50.0, 0.0], [50.0, 50.0],
                   [0.0, 50.0], [-50.0, 50.0], [-50.0, 0.0]])


def main(repeats: int) -> None:
    print("| policy | probe | first call (ms) | p50 (ms) | p99 (ms) | max (ms) | CPU p50 (ms) "
          "| CPU p99 (ms) | decisions |")
    print("|---|---|---|---|---|---|---|---|---|")
    for touching in (True, False):
        for name in ("contour", "random", "info", "info, every candidate scored"):
            policy = make_policy(name.split(",")[0], seed=0)
            st = ExploreState(shape=SQUARE.copy(), pose=np.zeros(3),
                              shape_cov=25.0 * np.eye(16), physics={"c": 38.0, "mu_c": 0.25},
                              probe=np.array([0.0, -55.0]), probe_radius=5.0,
                              touching=touching)
            every = "every" in name
            times, cpu = [], []
            for _ in range(repeats + 1):
                t0, c0 = time.perf_counter(), time.process_time()
                if every:
                    policy.first_safe(st, [m for _, m in policy.candidates(st)])
                else:
                    policy.plan(st)
                times.append(1e3 * (time.perf_counter() - t0))
                cpu.append(1e3 * (time.process_time() - c0))
            t, c = np.array(times[1:]), np.array(cpu[1:])
            print(f"| {name} | {'touching' if touching else 'contact lost'} | {times[0]:.0f} "
                  f"| {np.median(t):.0f} | {np.percentile(t, 99):.0f} | {t.max():.0f} "
                  f"| {np.median(c):.0f} | {np.percentile(c, 99):.0f} | {len(t)} |")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 100)
