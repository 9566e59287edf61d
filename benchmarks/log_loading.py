"""Reading a large contact log: numpy's parser (the path ``load_csv`` takes for a log of
numbers only) against the checking reader (the path for logs with words or empty cells, and
for every error message), each in a fresh process: wall time and peak resident memory.

The log: the square's 10,000-step simulated log (with the true poses) repeated 100 times, t
continued, 1,000,000 rows written with 6 decimals (95 MB). Peak memory is ru_maxrss of the
reading process (the interpreter, numpy and the log included); the log is written by another
fresh process, so that no reader inherits the writer's memory (ru_maxrss counts the pages a
child shares with its parent).

Usage: ``python benchmarks/log_loading.py [--rows 1000000] [--out results/log_loading.md]``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

READ = """
import json, resource, sys, time
from tactile_nlp.data import contact_log
if sys.argv[2] == "checking":
    contact_log._load_numeric = lambda path, text: None
t0 = time.perf_counter()
log = contact_log.load_csv(sys.argv[1])
s = time.perf_counter() - t0
print(json.dumps({"rows": len(log), "s": s,
                  "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""


def write_log(path: Path, rows: int) -> None:
    """The square's simulated log, repeated to ``rows`` rows."""
    from tactile_nlp.config.problem import load_problem
    from tactile_nlp.data.contact_log import ContactLog, save_csv
    from tactile_nlp.estimate.pipeline import load_data

    log, _, _ = load_data(load_problem(ROOT / "problems" / "square.yaml"))
    idx = np.arange(rows) % len(log)
    t = np.arange(rows, dtype=float)
    big = ContactLog(t=t, probe=log.probe[idx],
                     contact=log.contact[idx], normal=log.normal[idx],
                     true_pose=log.true_pose[idx])
    save_csv(big, path, decimals=6)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rows", type=int, default=1_000_000)
    p.add_argument("--out", type=Path, default=None, help="also write this Markdown file")
    p.add_argument("--write", type=Path, default=None, help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.write is not None:  # the writer process
        write_log(args.write, args.rows)
        return 0
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "big.csv"
        subprocess.run([sys.executable, __file__, "--rows", str(args.rows), "--write", str(path)],
                       check=True, env={**os.environ, "PYTHONPATH": str(ROOT)})
        mb = path.stat().st_size / 1e6
        runs = {}
        for reader in ("numeric", "checking"):
            out = subprocess.run([sys.executable, "-c", READ, str(path), reader], cwd=ROOT,
                                 capture_output=True, text=True, check=True,
                                 env={**os.environ, "PYTHONPATH": str(ROOT)})
            runs[reader] = json.loads(out.stdout.splitlines()[-1])
    lines = [
        "# Reading a large contact log",
        "",
        f"`python benchmarks/log_loading.py --rows {args.rows}`: {args.rows:,} rows, "
        f"{mb:.0f} MB (the square's simulated log repeated), each reader in a fresh process; "
        f"load average {os.getloadavg()[0]:.1f}.",
        "",
        "| reader | rows | s | peak MB |",
        "|---|---:|---:|---:|",
    ]
    for reader, r in runs.items():
        lines.append(f"| {reader} | {r['rows']:,} | {r['s']:.2f} | {r['peak_mb']:.0f} |")
    n, c = runs["numeric"], runs["checking"]
    lines += ["", f"numpy's parser: {c['s'] / n['s']:.1f}x faster, "
              f"{c['peak_mb'] / n['peak_mb']:.1f}x less memory.", ""]
    text = "\n".join(lines)
    print(text)
    if args.out is not None:
        from tactile_nlp.base.fileio import write_text_atomic

        write_text_atomic(args.out, text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
