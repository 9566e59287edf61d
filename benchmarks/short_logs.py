"""Short logs: G against the log's length for the simulated square, triangle and hexagon,
physics known and estimated (the library: tactile_nlp/bench/short_logs.py).

Each case simulates ``problems/<shape>.yaml`` for the given steps, writes the log and a
problem that solves it as ``data.log``, and runs ``tactile-nlp solve`` on it (exit code,
G from the true poses). Usage: ``python benchmarks/short_logs.py [--shapes square ...]
[--steps 1500 2000 ...] [--physics estimated known] [--set KEY=VALUE ...] [--work DIR]
[--out results/short_logs.md]``; ``--set`` changes the simulation (e.g.
``data.simulate.seed=3``, ``data.simulate.noise.contact_mm=0.05``) for cases not studied
before (held out).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from tactile_nlp.bench.short_logs import PHYSICS, markdown, run_case

ROOT = Path(__file__).resolve().parents[1]
STEPS = [1500, 2000, 2500, 3000, 4000, 5000, 6000, 8000, 10000]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--shapes", nargs="+", default=["square", "triangle", "hexagon"])
    ap.add_argument("--steps", nargs="+", type=int, default=STEPS)
    ap.add_argument("--physics", nargs="+", default=list(PHYSICS), choices=list(PHYSICS))
    ap.add_argument("--set", dest="overrides", action="append", default=[],
                    metavar="KEY=VALUE", help="a change to the simulated problems")
    ap.add_argument("--work", type=Path, default=Path("/tmp/short_logs"))
    ap.add_argument("--out", type=Path, default=ROOT / "results" / "short_logs.md")
    args = ap.parse_args()
    cases = []
    for shape in args.shapes:
        for steps in args.steps:
            for physics in args.physics:
                c = run_case(ROOT / "problems" / f"{shape}.yaml", shape, steps, physics,
                             args.work, args.overrides)
                print(f"{shape} {steps} ({c.revolutions:.2f} rev) {physics}: exit "
                      f"{c.exit_code}, G {c.G_mm}, {c.verdict()} {c.reason[:100]}",
                      file=sys.stderr, flush=True)
                cases.append(c)
    command = "python benchmarks/short_logs.py " + " ".join(sys.argv[1:])
    args.out.write_text(markdown(cases, command.strip()))
    print(args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
