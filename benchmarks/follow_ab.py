"""``track --follow`` behind a 250 Hz writer for two or more checkouts of the code,
alternating in one run (same load): behind-the-writer p50 / p99 / max, update p99 and the
slowest updates' knots, for each. The log: the square of the follow study of
benchmarks/online_real.py in mode P (default), or ``--problem YAML``'s log (e.g. an imported
MIT push, mode P), its stamps replaced by the writer's clock (s).

    python benchmarks/follow_ab.py --roots /path/before /path/after --rounds 2 [--problem P]
"""

from __future__ import annotations

import argparse
import csv
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks.online_real import WRITER, check_root  # noqa: E402


def run_once(root: Path, d: Path, problem: Path, tag: str) -> dict:
    """One follow of ``problem``'s log with the code at ``root`` (results in d/out_TAG)."""
    (d / "live.csv").write_text("")
    out = d / f"out_{tag}"
    env = {**os.environ, "PYTHONPATH": str(root)}
    # run in the checkout: `python -m` puts the working directory first on sys.path, ahead
    # of PYTHONPATH (run elsewhere, every root would run the working directory's code)
    track = subprocess.Popen(
        [sys.executable, "-m", "tactile_nlp.cli", "track", str(problem), "--out", str(out),
         "--no-plots", "--follow", "--idle-s", "2", "--source", str(d / "live.csv"),
         "--set", "online.time_unit_s=1.0"],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env, cwd=root)
    while "following" not in track.stderr.readline():
        pass
    subprocess.run([sys.executable, str(d / "writer.py"), str(d / "source.csv"),
                    str(d / "live.csv")], check=True)
    _, err = track.communicate(timeout=600)
    if track.returncode not in (0, 3) or not (out / "track.csv").is_file():
        raise RuntimeError(f"{root}: track --follow exit {track.returncode}: {err[-2000:]}")
    with open(out / "track.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    behind = np.array([1e3 * (float(r["wall_s"]) - float(r["t"])) for r in rows])
    update = np.array([float(r["latency_ms"]) for r in rows])
    knots = np.array([int(r["knot"]) for r in rows])
    worst = np.argsort(-behind)[:6]
    return {"updates": len(rows), "behind": behind, "update": update,
            "worst": [(int(knots[i]), round(float(behind[i]), 1)) for i in worst]}


def square(d: Path) -> Path:
    """The follow study's square (5,000 samples, knots every 25) in mode P from its first
    pose, following d/live.csv; its log written to d/source.csv."""
    from tactile_nlp.config.problem import load_problem
    from tactile_nlp.data.contact_log import save_csv
    from tactile_nlp.estimate.pipeline import load_data

    problem = load_problem(ROOT / "problems" / "square.yaml", ["data.simulate.steps=5000"])
    log, _, _ = load_data(problem)
    save_csv(log, d / "source.csv")
    pose = [float(v) for v in log.true_pose[0]]
    (d / "P.yaml").write_text(
        "object: {polygon: [[-50, -50], [50, -50], [50, 50], [-50, 50]]}\n"
        "probe: {radius: 5.0}\ndata: {log: live.csv}\n"
        f"estimation: {{mode: P, initial_guess: {{pose: {pose}}}, subsample: 25, "
        "physics: {c: known, mu_c: known}}\nonline: {time_unit_s: 1.0}\n")
    return d / "P.yaml"


def _load() -> str:
    return ", ".join(f"{v:.1f}" for v in os.getloadavg())


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--roots", nargs="+", type=Path, required=True)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--problem", type=Path, default=None,
                    help="a problem whose log is followed (default: the square, mode P)")
    ap.add_argument("--out", type=Path, default=None, help="also write this markdown file")
    args = ap.parse_args(argv)
    for root in args.roots:
        check_root(root)
    from tactile_nlp.config.problem import load_problem
    from tactile_nlp.data.contact_log import save_csv
    from tactile_nlp.estimate.pipeline import load_data

    d = Path(tempfile.mkdtemp(prefix="follow_ab_"))
    (d / "writer.py").write_text(WRITER)
    if args.problem is not None:
        save_csv(load_data(load_problem(args.problem))[0], d / "source.csv")
        followed = args.problem.resolve()
    else:
        followed = square(d)
    lines = [f"`python benchmarks/follow_ab.py {' '.join(sys.argv[1:] if argv is None else argv)}`"
             f" ({time.strftime('%Y-%m-%d %H:%M')}): `track --follow` of "
             f"{args.problem or 'the square (5,000 samples, knots every 25, mode P)'} behind a "
             "writer appending it at 250 Hz (stamps: its clock), each checkout in turn. "
             "Behind: publication minus the stamp of the knot's last row (ms). Load: the "
             "1, 5, 15-minute load averages (2 cores).", "",
             f"Load at the start: {_load()}.", ""]
    runs: dict[Path, list[dict]] = {r: [] for r in args.roots}
    for k in range(args.rounds):
        for root in args.roots:
            r = run_once(root.resolve(), d, followed, f"{k}_{args.roots.index(root)}")
            runs[root].append(r)
            b = r["behind"]
            lines.append(f"- round {k}, {root}: behind p50 / p99 / max "
                         f"{np.percentile(b, 50):.1f} / {np.percentile(b, 99):.1f} / "
                         f"{b.max():.0f} ms, update p99 {np.percentile(r['update'], 99):.1f} "
                         f"ms, slowest (knot, ms) {r['worst']}; load {_load()}")
            print(lines[-1], flush=True)
    lines += ["", "| code | updates | behind p50 / p99 / max (ms) | update p50 / p99 (ms) |",
              "|---|---:|---|---|"]
    for root, rs in runs.items():
        b = np.concatenate([r["behind"] for r in rs])
        u = np.concatenate([r["update"] for r in rs])
        lines.append(f"| {root} | {len(b)} | {np.percentile(b, 50):.1f} / "
                     f"{np.percentile(b, 99):.1f} / {b.max():.0f} | {np.percentile(u, 50):.1f} "
                     f"/ {np.percentile(u, 99):.1f} |")
        print(lines[-1], flush=True)
    lines += ["", f"Load at the end: {_load()}."]
    if args.out is not None:
        args.out.write_text("\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
