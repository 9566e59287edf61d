"""Import time of tactile_nlp.output.report without and with matplotlib (the figures' module).

``tactile-nlp solve`` (with or without --no-plots), the sweep workers and the bench import
tactile_nlp.output.report; it used to import tactile_nlp.output.figures, hence matplotlib, at the
top.
It now imports plotting only where a figure is drawn. Each import is timed inside a fresh
interpreter (``time.perf_counter`` around the import statement), ``--repeat`` times; the
table gives the minimum and the median. "before" is report plus plotting: what importing
report cost when it pulled plotting in.

Usage: ``python benchmarks/import_time.py [--repeat 7] [--out results/import_time.md]``
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
from pathlib import Path

CASES = {
    "tactile_nlp.output.report (now)": "import tactile_nlp.output.report",
    "tactile_nlp.output.report + plotting (before)": (
        "import tactile_nlp.output.report, tactile_nlp.output.figures"),
    "tactile_nlp.estimate.pipeline": "import tactile_nlp.estimate.pipeline",
}


def one(statement: str) -> tuple[float, bool]:
    """(seconds, whether matplotlib got imported) of one import in a fresh interpreter."""
    code = (
        "import time, sys\n"
        f"t = time.perf_counter()\n{statement}\n"
        "print(time.perf_counter() - t, 'matplotlib' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    t, mpl = out.stdout.split()
    return float(t), mpl == "True"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--out", type=Path, default=None)
    a = ap.parse_args()
    load0 = os.getloadavg()[0]
    times: dict[str, list[float]] = {name: [] for name in CASES}
    mpl: dict[str, bool] = {}
    for _ in range(a.repeat):  # interleaved, so that load changes hit every case alike
        for name, statement in CASES.items():
            t, mpl[name] = one(statement)
            times[name].append(t)
    lines = [
        "# Import time: matplotlib only where a figure is drawn",
        "",
        f"Command: `python benchmarks/import_time.py {' '.join(sys.argv[1:])}`".rstrip(),
        "",
        f"Seconds to import, in a fresh interpreter, {a.repeat} runs each.",
        "",
        "| import | matplotlib imported | min s | median s |",
        "|---|---|---:|---:|",
    ]
    for name, ts in times.items():
        lines.append(
            f"| {name} | {'yes' if mpl[name] else 'no'} | {min(ts):.3f} "
            f"| {statistics.median(ts):.3f} |"
        )
    now = statistics.median(times["tactile_nlp.output.report (now)"])
    before = statistics.median(times["tactile_nlp.output.report + plotting (before)"])
    lines += ["", f"Saved by the lazy import (medians): {before - now:.3f} s a process."]
    lines += ["", f"Machine: {os.cpu_count()} cores, load average {load0:.1f} at the start, "
              f"{os.getloadavg()[0]:.1f} at the end (1 min)."]
    text = "\n".join(lines) + "\n"
    print(text)
    if a.out is not None:
        a.out.write_text(text)


if __name__ == "__main__":
    main()
