"""Wall time of one decision of each exploration policy at N = 8 control points.

Usage: python benchmarks/explore_decision_time.py [REPEATS]
A decision is a ``plan`` (candidates, scores, the safety prediction on the estimate) on a
100 mm square estimate touched at its lower edge, the posterior a 5 mm standard deviation on
every control point; the first call (building CasADi's one-step Function) is reported apart.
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
    print("| policy | first call (ms) | p50 (ms) | p99 (ms) | max (ms) | decisions |")
    print("|---|---|---|---|---|---|")
    for name in ("contour", "random", "info"):
        policy = make_policy(name, seed=0)
        st = ExploreState(shape=SQUARE.copy(), pose=np.zeros(3), shape_cov=25.0 * np.eye(16),
                          physics={"c": 38.0, "mu_c": 0.25}, probe=np.array([0.0, -55.0]),
                          probe_radius=5.0, touching=True)
        times = []
        for _ in range(repeats + 1):
            t0 = time.perf_counter()
            policy.plan(st)
            times.append(1e3 * (time.perf_counter() - t0))
        t = np.array(times[1:])
        print(f"| {name} | {times[0]:.0f} | {np.median(t):.0f} | {np.percentile(t, 99):.0f} "
              f"| {t.max():.0f} | {len(t)} |")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 100)
