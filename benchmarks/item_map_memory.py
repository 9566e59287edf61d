"""The resident memory of the item functions' evaluation at T knots: one CasADi map over all
items against maps over chunks of ``nlp.item_blocks.CHUNK`` items (results/item_map_memory.md).

Each setting in a fresh process: the square (N = 8, hard, sampled as in ``tactile-nlp bench``)
prepared at T knots, then ``ItemBlocks`` made (compiled C where a compiler is available, as
the structured solver uses it) and evaluated once with Jacobians and once without; resident
memory (VmRSS) after each step with the evaluated arrays dropped, the peak (VmHWM), and the
arrays' own size. What stays above the arrays is CasADi's: a map over n items keeps its dense
input and output patterns (8 bytes an entry) and its evaluation buffer.

Usage: ``python benchmarks/item_map_memory.py [--T 100000] [--out results/item_map_memory.md]``
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

ROOT = Path(__file__).resolve().parents[1]


def _status(key: str) -> float:
    from tactile_nlp.bench.runner import process_memory_mb

    return process_memory_mb(key)


def measure(T: int, chunk: int) -> dict[str, Any]:
    """Resident MB around the item functions' construction and evaluation with ``chunk``
    items a map call."""
    from tactile_nlp.bench.runner import Config
    from tactile_nlp.estimate import pipeline
    from tactile_nlp.nlp import item_blocks
    from tactile_nlp.nlp.compiled import compile_wanted

    item_blocks.CHUNK = chunk
    problem = Config(T, 8, "hard").load(ROOT / "problems" / "square.yaml", [
        "estimation.solver.method=structured", "estimation.continuation.enabled=false"])
    log, truth, _ = pipeline.load_data(problem)
    prep = pipeline._prepare(problem, log, truth, None)
    x0, _, _, p = pipeline._start(problem, prep, truth, None)
    out: dict[str, Any] = {"start": _status("VmRSS")}
    ib = item_blocks.ItemBlocks(prep.nlp.structure, prep.nlp.terms, compile_c=compile_wanted())
    out["made"] = _status("VmRSS")
    blocks = ib.evaluate(x0, p)
    out["arrays"] = sum(b.rows.nbytes + b.jac.nbytes for b in blocks) / 2**20
    del blocks
    out["jacobians"] = _status("VmRSS")
    ib.evaluate(x0, p, jacobians=False)
    out["values"] = _status("VmRSS")
    out["peak"] = _status("VmHWM")
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--T", type=int, default=100000)
    ap.add_argument("--out", type=Path, default=ROOT / "results" / "item_map_memory.md")
    ap.add_argument("--part", type=int, help=argparse.SUPPRESS)  # one chunk size, as JSON
    a = ap.parse_args()
    if a.part:
        print(json.dumps(measure(a.T, a.part)))
        return 0
    from tactile_nlp.nlp.item_blocks import CHUNK

    rows = []
    for label, chunk in (("one map over all items", 10 ** 9), (f"chunks of {CHUNK}", CHUNK)):
        res = subprocess.run([sys.executable, str(Path(__file__).resolve()), "--T", str(a.T),
                              "--part", str(chunk)], capture_output=True, text=True, check=True)
        rows.append((label, json.loads(res.stdout.strip().splitlines()[-1])))
    lines = [f"Command: `python benchmarks/item_map_memory.py --T {a.T}`", "",
             f"The item functions of the square (N = 8, hard) at T = {a.T:,} knots, each "
             "setting in a fresh process. Resident MB (VmRSS) after the data are prepared, "
             "after `ItemBlocks` is made, after one evaluation with Jacobians and one without "
             "(the evaluated arrays dropped), and the process peak; `arrays`: the size of one "
             "evaluation's rows and Jacobians.", "",
             "| setting | prepared | made | after Jacobians | after values | peak | arrays |",
             "|---|---:|---:|---:|---:|---:|---:|"]
    for label, r in rows:
        lines.append(f"| {label} | {r['start']:.0f} | {r['made']:.0f} | {r['jacobians']:.0f} | "
                     f"{r['values']:.0f} | {r['peak']:.0f} | {r['arrays']:.0f} |")
    text = "\n".join(lines) + "\n"
    print(text)
    a.out.write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
