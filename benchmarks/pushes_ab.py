"""The real MIT pushes tracked in mode P by two or more checkouts of the code, alternating
push by push in one run (same load): each checkout's per-update compute time p50 / p99 /
max over all updates (none left out) and the median translation RMSE of its tracks. The
pushes are those of benchmarks/online.py ``--pushes N`` (every k-th of the sorted list),
each imported by each checkout (its importer's settings, the tracker's window among them;
a push shorter than the window: the window is the log).

    python benchmarks/pushes_ab.py --roots /path/before /path/after --pushes 12 [--rounds 1]
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks.online_real import check_root, shared_pushes  # noqa: E402


def _load() -> str:
    return ", ".join(f"{v:.1f}" for v in os.getloadavg())


def run(root: Path, args: list[str]) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(root)}
    # in the checkout: `python -m` puts the working directory first on sys.path
    return subprocess.run([sys.executable, "-m", "tactile_nlp.cli", *args], env=env,
                          capture_output=True, text=True, cwd=root)


def _window(root: Path, problem: Path) -> int:
    """The problem's online.window_knots, at most its knots (as benchmarks/online.py)."""
    code = ("import sys; from tactile_nlp.config.problem import load_problem; "
            "from tactile_nlp.estimate.pipeline import load_data; "
            "from tactile_nlp.online.track_check import knots_in; p = load_problem(sys.argv[1]); "
            "print(min(p.online.window_knots, knots_in(load_data(p)[0], "
            "p.estimation.subsample)))")
    env = {**os.environ, "PYTHONPATH": str(root)}
    out = subprocess.run([sys.executable, "-c", code, str(problem)], env=env,
                         capture_output=True, text=True, check=True, cwd=root)
    return int(out.stdout.strip())


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--roots", nargs="+", type=Path, required=True)
    ap.add_argument("--pushes", type=int, default=12)
    ap.add_argument("--rounds", type=int, default=1)
    ap.add_argument("--realtime", action="store_true", help="replay each push at its "
                    "recorded rate (track --realtime: the samples as a sensor delivers them) "
                    "instead of as fast as possible")
    ap.add_argument("--out", type=Path, default=None, help="also write this markdown file")
    a = ap.parse_args(argv)
    a.roots = [r.resolve() for r in a.roots]
    for root in a.roots:
        check_root(root)
    files = shared_pushes()
    if not files:
        print("shared MIT data not found", file=sys.stderr)
        return 2
    step = max(1, int(round(len(files) / a.pushes)))
    tmp = Path(tempfile.mkdtemp(prefix="pushes_ab_"))
    rate = "at the recorded rate" if a.realtime else "as fast as possible"
    lines = [f"`python benchmarks/pushes_ab.py {' '.join(sys.argv[1:] if argv is None else argv)}`"
             f" ({time.strftime('%Y-%m-%d %H:%M')}): `tactile-nlp track` (mode P, gn, the "
             f"import's window W, {rate}) "
             f"of every {step}th MIT push (the "
             f"first {a.pushes}), each checkout in turn on each push. Update: track.csv "
             "latency_ms, every update. "
             "Load: the 1, 5, 15-minute load averages (2 cores).", "",
             f"Load at the start: {_load()}.", ""]
    lat: dict[Path, list[float]] = {r: [] for r in a.roots}
    rmse: dict[Path, list[float]] = {r: [] for r in a.roots}
    for h5 in files[::step][: a.pushes]:
        d = tmp / h5.stem[:60]
        windows = []
        for i, root in enumerate(a.roots):
            imp = run(root, ["import", "mit-push", str(h5), "--out", str(d / f"imp_{i}")])
            if imp.returncode != 0:
                break
            windows.append(_window(root, d / f"imp_{i}" / "problem.yaml"))
        if len(windows) < len(a.roots):
            lines.append(f"- {h5.name}: not imported (exit {imp.returncode})")
            continue
        for k in range(a.rounds):
            for i, root in enumerate(a.roots):
                out = d / f"track_{k}_{i}"
                r = run(root, ["track", str(d / f"imp_{i}" / "problem.yaml"), "--out",
                               str(out), "--no-plots", "--set",
                               f"online.window_knots={windows[i]}",
                               *(["--realtime"] if a.realtime else [])])
                if r.returncode not in (0, 3):
                    raise RuntimeError(f"{root}: track exit {r.returncode}: {r.stderr[-2000:]}")
                with open(out / "track.csv", newline="") as f:
                    v = [float(row["latency_ms"]) for row in csv.DictReader(f)]
                lat[root] += v
                res = json.loads((out / "result.json").read_text())
                rmse[root].append(float(res["metrics"]["translation_rmse_mm"]))
                lines.append(f"- {h5.name[22:]}, {root}: W {windows[i]}, {len(v)} updates, "
                             "p50 / p99 / max "
                             f"{np.percentile(v, 50):.1f} / {np.percentile(v, 99):.1f} / "
                             f"{max(v):.1f} ms, RMSE {rmse[root][-1]:.3f} mm; load {_load()}")
                print(lines[-1], flush=True)
    lines += ["", "| code | updates | update p50 / p99 / max (ms) | median RMSE (mm) |",
              "|---|---:|---|---:|"]
    for root in a.roots:
        v = np.array(lat[root])
        lines.append(f"| {root} | {len(v)} | {np.percentile(v, 50):.1f} / "
                     f"{np.percentile(v, 99):.1f} / {v.max():.1f} | "
                     f"{np.median(rmse[root]):.3f} |")
        print(lines[-1], flush=True)
    lines += ["", f"Load at the end: {_load()}."]
    if a.out is not None:
        a.out.write_text("\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
