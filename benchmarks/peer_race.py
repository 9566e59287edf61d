"""Where each solver's time to G <= 0.05 mm goes in one bench run (docs/speed.md): the
stages before the last, the last stage's build, its iterations until that G and what each
costs, read from the run's records (tactile_nlp/bench/race.py).

    python benchmarks/peer_race.py results/bench_peers/benchmarks.json \
        --out results/bench_peers/race.md
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def main() -> int:
    from tactile_nlp.base.fileio import write_text_atomic
    from tactile_nlp.bench.race import ceres_lines, leads, table

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("json", type=Path, help="a bench run's benchmarks.json")
    ap.add_argument("--out", type=Path, help="write the markdown here (else stdout)")
    args = ap.parse_args()
    payload = json.loads(args.json.read_text())
    records = payload["records"]
    text = "\n".join([
        f"Command: `python benchmarks/peer_race.py {args.json}"
        + (f" --out {args.out}`" if args.out else "`"),
        "",
        f"From the bench run `{payload['command']}` ({payload.get('clock', 'wall')} "
        "seconds). Earlier stages: the coarse solve (build and solve); the last stage's "
        "iterations until G <= 0.05 mm from its G trace (IPOPT's and the structured "
        "solver's: the time only; a row without one: its whole run stands for its time "
        "to G).",
        "",
        table(records),
        "",
        *[f"- {line}" for line in leads(records) + ceres_lines(records)],
        "",
    ])
    if args.out:
        write_text_atomic(args.out, text)
    else:
        print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
