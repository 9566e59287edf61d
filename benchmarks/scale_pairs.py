"""The scale ratios of the speed targets (T = 10,000 / T = 400 and T = 100,000 / T = 10,000
build + solve) measured as repeated rounds: in each round the bench's rows (square, hard
motion, N = 8, each in a fresh process, the worker's CPU seconds) run one after the other,
and each round gives its own ratios. On a shared machine one bench run gives one ratio
whose spread is unknown (two runs minutes apart have differed by 1.5x); the rounds give
the spread, and the median of ratios taken within a round.

    python benchmarks/scale_pairs.py --T 400,10000,100000 --rounds 5 --out results/scale_pairs.md
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def main() -> int:
    from tactile_nlp.base import clock
    from tactile_nlp.base.fileio import write_text_atomic
    from tactile_nlp.bench.runner import (
        Config,
        blas_env,
        machine_info,
        run_config,
        simulate_once,
    )

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--T", default="400,10000,100000", help="knot counts, comma-separated")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--solver", default="structured", help="ipopt or structured")
    ap.add_argument("--problem", type=Path, default=ROOT / "problems" / "square.yaml")
    ap.add_argument("--timeout", type=float, default=900.0)
    ap.add_argument("--out", type=Path)
    args = ap.parse_args()
    ts = [int(t) for t in args.T.split(",")]
    cmd = "python benchmarks/scale_pairs.py " + " ".join(sys.argv[1:])
    info = machine_info()
    env = {**blas_env(1), clock.CLOCK_ENV: "cpu"}
    times: dict[int, list[float]] = {t: [] for t in ts}
    rows: list[str] = []
    with tempfile.TemporaryDirectory() as tmp:
        pickles = {}
        for t in ts:
            cfg = Config(t, 8, "hard", args.solver)
            if cfg.rows not in pickles:
                pickles[cfg.rows] = Path(tmp) / f"log_{cfg.rows}.pkl"
                simulate_once(args.problem, pickles[cfg.rows], cfg.rows)
        for r in range(args.rounds):
            got = {}
            for t in ts:
                cfg = Config(t, 8, "hard", args.solver)
                rec = run_config(cfg, pickles[cfg.rows], args.problem, args.timeout, env=env)
                if not rec.get("success"):
                    print(f"round {r + 1}, T = {t}: {rec.get('status')}", file=sys.stderr)
                    return 3
                got[t] = rec
                times[t].append(rec["build_solve_s"])
            cells = " | ".join(f"{got[t]['build_solve_s']:.2f} ({got[t]['iterations']} it, "
                               f"G {got[t]['G_mm']:.4f})" for t in ts)
            ratios = " | ".join(f"{got[b]['build_solve_s'] / got[a]['build_solve_s']:.2f}x"
                                for a, b in zip(ts, ts[1:]))
            rows.append(f"| {r + 1} | {cells} | {ratios} |")
            print(rows[-1], file=sys.stderr, flush=True)
    head = " | ".join(f"T = {t:,} s" for t in ts)
    rhead = " | ".join(f"T = {b:,} / {a:,}" for a, b in zip(ts, ts[1:]))
    lines = [f"# Scale ratios in rounds ({args.solver})", "", f"Command: `{cmd}`", "",
             f"Machine: {info['cpu']}, {info['cores']} cores; each row a fresh process, the "
             "worker's CPU seconds of build + solve (every stage), the bench's rows "
             "(`tactile-nlp bench`: the square, noiseless, hard motion, N = 8); the rows of "
             "a round run one after the other, the rounds in turn.", "",
             f"| round | {head} | {rhead} |",
             "|---:|" + "---:|" * (len(ts) + len(ts) - 1)]
    lines += rows
    lines += ["", "| ratio | min | median | max |", "|---|---:|---:|---:|"]
    for a, b in zip(ts, ts[1:]):
        q = np.array(times[b]) / np.array(times[a])
        lines.append(f"| T = {b:,} / {a:,} | {q.min():.2f}x | {np.median(q):.2f}x | "
                     f"{q.max():.2f}x |")
    text = "\n".join(lines) + "\n"
    if args.out:
        write_text_atomic(args.out, text)
    print(text)
    return 0


if __name__ == "__main__":
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    raise SystemExit(main())
