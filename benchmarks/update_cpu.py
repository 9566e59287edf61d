"""The tracker's CPU time an update (thread time: what the update computed, not the time it
waited for a core), for one or more checkouts of the code in turn: on a shared machine the
wall-clock update time is this stretched by the other processes, so this is the figure
that says what the code costs. For each problem file (e.g. imported MIT pushes) and root:
CPU p50 / p99 / max and wall p50 / p99 of every update of a replay as fast as possible, and
in mode PS the start-up's updates, the tracking phase's and the update that ran the start-up
batch ("switch") apart.

    python benchmarks/update_cpu.py --roots BEFORE AFTER --problems IMP1/problem.yaml ...
    python benchmarks/update_cpu.py --lattice   # the lattice search: 25 new rows vs 300 rows

The output names each checkout by its folder's name and commit (``main@58f5ff0``) and each
problem by its path relative to the working folder (or its last two parts), never by a path
that exists only on the machine that ran it.
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np


def measure(problem_yaml: str, window: int | None) -> dict:
    """One replay in this process: the CPU and wall time of each update (ms)."""
    from tactile_nlp.config.problem import load_problem
    from tactile_nlp.estimate.pipeline import load_data
    from tactile_nlp.online.replay import samples_of
    from tactile_nlp.online.tracker import Tracker

    problem = load_problem(problem_yaml, [] if window is None else
                           [f"online.window_knots={window}"])
    log, _, _ = load_data(problem)
    tracker = Tracker(problem)
    cpu, wall, phase = [], [], []
    gc.collect()
    gc.freeze()  # as replay does
    for s in samples_of(log):
        c0, w0 = time.thread_time(), time.perf_counter()
        if tracker.add(s):
            before = tracker.phase
            tracker.solve(w0, s.t)
            cpu.append(1e3 * (time.thread_time() - c0))
            # the update that ran the start-up batch apart: it is neither phase's
            phase.append(before if tracker.phase == before else "switch")
            wall.append(1e3 * (time.perf_counter() - w0))
            tracker.refresh_band()  # after the update, as replay does
    gc.unfreeze()
    import tactile_nlp

    return {"W": tracker.W, "cpu": cpu, "wall": wall, "phase": phase,
            "code": tactile_nlp.__file__}


def root_label(root: Path) -> str:
    """A checkout as a reader can name it: its folder's name and its commit."""
    out = subprocess.run(["git", "-C", str(root), "rev-parse", "--short", "HEAD"],
                         capture_output=True, text=True)
    commit = out.stdout.strip() if out.returncode == 0 else ""
    return f"{root.resolve().name}@{commit}" if commit else root.resolve().name


def problem_label(problem: str) -> str:
    """A problem file relative to the working folder, else its folder and name."""
    path = Path(problem).resolve()
    if path.is_relative_to(Path.cwd()):
        return str(path.relative_to(Path.cwd()))
    return str(Path(*path.parts[-2:]))


def lattice() -> str:
    """CPU time (thread time, median of 20) of the lattice search grown by 25 rows after
    275 against the one-shot search on the 300 rows (stamps at 250 Hz, +-0.475 period)."""
    from tactile_nlp.data.timeline import LatticeSearch, _lattice_start

    rng = np.random.default_rng(0)
    t = 1.7665e9 + 0.004 * np.arange(300) + rng.uniform(-0.0019, 0.0019, 300)
    grown, whole = [], []
    for _ in range(20):
        s = LatticeSearch(float(t[0]), 0.004)
        s.add(t[:275])
        c = time.thread_time()
        s.add(t[275:])
        s.result()
        grown.append(time.thread_time() - c)
        c = time.thread_time()
        _lattice_start(t, 0.004)
        whole.append(time.thread_time() - c)
    return (f"lattice search: 25 new rows {1e3 * np.median(grown):.2f} ms, all 300 rows "
            f"{1e3 * np.median(whole):.2f} ms of CPU time (load "
            f"{', '.join(f'{v:.1f}' for v in os.getloadavg())})")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--roots", nargs="+", type=Path, default=[])
    ap.add_argument("--problems", nargs="+", default=[])
    ap.add_argument("--lattice", action="store_true", help="time the lattice search only")
    ap.add_argument("--window", type=int, default=None,
                    help="online.window_knots for every run (default: each problem's)")
    ap.add_argument("--one", help=argparse.SUPPRESS)  # internal: one measurement, JSON out
    a = ap.parse_args(argv)
    if a.lattice:
        print(lattice())
        return 0
    if a.one:
        print(json.dumps(measure(a.one, a.window)))
        return 0
    print(f"load at the start: {', '.join(f'{v:.1f}' for v in os.getloadavg())}")
    acc = {r: {"cpu": [], "wall": []} for r in a.roots}
    names = {r: root_label(r) for r in a.roots}
    for problem in a.problems:
        for root in a.roots:
            env = {**os.environ, "PYTHONPATH": str(root.resolve())}
            cmd = [sys.executable, str(Path(__file__).resolve()), "--roots", str(root),
                   "--problems", problem, "--one", str(Path(problem).resolve())]
            if a.window is not None:
                cmd += ["--window", str(a.window)]
            out = subprocess.run(cmd, env=env, cwd=root.resolve(), capture_output=True,
                                 text=True, check=True)
            r = json.loads(out.stdout.strip().splitlines()[-1])
            if not Path(r["code"]).resolve().is_relative_to(root.resolve()):
                raise SystemExit(f"{root}: the run imported tactile_nlp from {r['code']}")
            c, w = np.array(r["cpu"]), np.array(r["wall"])
            acc[root]["cpu"] += r["cpu"]
            acc[root]["wall"] += r["wall"]
            print(f"{problem_label(problem)}, {names[root]}: W {r['W']}, {len(c)} updates, "
                  f"CPU p50 / p99 / max "
                  f"{np.median(c):.2f} / {np.percentile(c, 99):.2f} / {c.max():.2f} ms, wall "
                  f"p50 / p99 {np.median(w):.2f} / {np.percentile(w, 99):.2f} ms", flush=True)
            ph = np.array(r.get("phase") or [])
            for name in ("start-up", "tracking", "switch"):  # mode PS: each phase apart
                if (ph == name).any() and (ph != name).any():
                    v = c[ph == name]
                    print(f"  {name}: {len(v)} updates, CPU p50 / p99 / max "
                          f"{np.median(v):.2f} / {np.percentile(v, 99):.2f} / {v.max():.2f} ms",
                          flush=True)
    for root, v in acc.items():
        c, w = np.array(v["cpu"]), np.array(v["wall"])
        print(f"all, {names[root]}: {len(c)} updates, CPU p50 / p99 / max {np.median(c):.2f} / "
              f"{np.percentile(c, 99):.2f} / {c.max():.2f} ms, wall p50 / p99 "
              f"{np.median(w):.2f} / {np.percentile(w, 99):.2f} ms")
    print(f"load at the end: {', '.join(f'{v:.1f}' for v in os.getloadavg())}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
