"""The real-log parts of benchmarks/online.py: the rough engine logs' table, the MIT pushes
(mode P online against the batch) and ``track --follow`` behind a 250 Hz writer."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def check_root(root: Path) -> None:
    """Fail unless a subprocess run as the runs are imports tactile_nlp from ``root``."""
    env = {**os.environ, "PYTHONPATH": str(root)}
    got = subprocess.run([sys.executable, "-c", "import tactile_nlp; print(tactile_nlp.__file__)"],
                         env=env, cwd=root, capture_output=True, text=True, check=True).stdout
    if not Path(got.strip()).resolve().is_relative_to(root.resolve()):
        raise SystemExit(f"{root}: the runs would import tactile_nlp from {got.strip()}")


def shared_pushes() -> list[Path]:
    env = os.environ.get("TACTILE_SHARED")
    base = Path(env) if env else (ROOT.parent / "shared" if (ROOT.parent / "shared").is_dir()
                                  else Path("/work/shared"))
    return sorted((base / "data" / "mit-push" / "h5").glob("*.h5"))


def _rmse(result: dict) -> float:
    return float(result["metrics"]["translation_rmse_mm"])


def _knots(problem_yaml: str) -> int:
    from tactile_nlp.commands.track import knots_in
    from tactile_nlp.config.problem import load_problem
    from tactile_nlp.estimate.pipeline import load_data

    problem = load_problem(problem_yaml)
    return knots_in(load_data(problem)[0], problem.estimation.subsample)


def pushes_study(n: int, tmp: Path, cli: Callable[[list[str]], tuple[int, float]]) -> dict:
    """Every k-th of the sorted pushes (n of them): import, solve, track."""
    from tactile_nlp.config.problem import load_problem

    files = shared_pushes()
    if not files:
        return {"rows": [], "note": "shared MIT data not found"}
    step = max(1, int(round(len(files) / n)))
    rows: list[dict] = []
    skipped: list[dict] = []
    for h5 in files[::step][:n]:
        d = tmp / "push" / h5.stem[:80]
        try:
            cli(["import", "mit-push", str(h5), "--out", str(d)])
        except RuntimeError as e:  # e.g. rect1's frozen force stream: exit 2, said why
            skipped.append({"push": h5.name, "why": str(e).splitlines()[-1][-300:]})
            print(f"{h5.name}: not imported", file=sys.stderr)
            continue
        pyaml = str(d / "problem.yaml")
        cli(["solve", pyaml, "--out", str(d / "batch"), "--no-plots"])
        # the import's window (10 knots); a push shorter than it: the window is the log
        w = min(load_problem(pyaml).online.window_knots, _knots(pyaml))
        code, _ = cli(["track", pyaml, "--out", str(d / "track"), "--no-plots", "--set",
                       f"online.window_knots={w}"])
        b = json.loads((d / "batch" / "result.json").read_text())
        t = json.loads((d / "track" / "result.json").read_text())
        with open(d / "track" / "track.csv", newline="") as f:
            lat = [float(r["latency_ms"]) for r in csv.DictReader(f)]
        shape = h5.name.split("shape=")[1].split("_")[0]
        rows.append({"push": h5.name, "shape": shape, "knots": t["n_timesteps"],
                     "batch_rmse_mm": _rmse(b), "track_rmse_mm": _rmse(t), "exit": code,
                     "update_ms": lat, "track_success": t["success"]})
        print(f"{h5.name}: batch {_rmse(b):.3f} mm, track {_rmse(t):.3f} mm", file=sys.stderr)
    return {"rows": rows, "every": step, "load": os.getloadavg(), "skipped": skipped}


def push_table(p: dict) -> list[str]:
    rows = p["rows"]
    if not rows:
        return ["## Real pushes, mode P online", "", p.get("note", "")]
    out = ["## Real pushes, mode P online", "",
           f"{len(rows)} of the 67 MIT pushes (the first {len(rows)} of every {p['every']}"
           f"{'nd' if p['every'] == 2 else 'th'} push of the sorted file list; shapes "
           f"{', '.join(sorted({r['shape'] for r in rows}))}), "
           "each `tactile-nlp import mit-push` (mode P, the first recorded pose as "
           "initial_guess.pose, the importer's estimator settings), `solve` and `track` "
           "(the import's window, W = 10, gn, as fast as possible; W = the knots for a push "
           "with fewer). "
           "Translation RMSE against the Vicon at the knots; "
           "update: compute time of each window update (no start-up in mode P).", "",
           "| shape | pushes | batch RMSE median (mm) | online RMSE median (mm) | online / batch "
           "(median ratio) | update p50 / p99 (ms) | tracks exit 0 |",
           "|---|---:|---:|---:|---:|---|---:|"]
    for shape in [*sorted({r["shape"] for r in rows}), "all"]:
        rs = [r for r in rows if shape in ("all", r["shape"])]
        b = np.median([r["batch_rmse_mm"] for r in rs])
        t = np.median([r["track_rmse_mm"] for r in rs])
        ratio = np.median([r["track_rmse_mm"] / r["batch_rmse_mm"] for r in rs])
        lat = np.concatenate([r["update_ms"] for r in rs])
        ok = sum(r["exit"] == 0 for r in rs)
        out.append(f"| {shape} | {len(rs)} | {b:.3f} | {t:.3f} | {ratio:.2f} | "
                   f"{np.percentile(lat, 50):.1f} / {np.percentile(lat, 99):.1f} | {ok} |")
    tb = np.median([r["batch_rmse_mm"] for r in rows])
    tt = np.median([r["track_rmse_mm"] for r in rows])
    out += ["", f"Median translation RMSE online / batch over all pushes: {tt / tb:.2f} "
            "(target at most 1.2)." + "".join(
                f" Not imported: {k['push']} ({k['why']})." for k in p.get("skipped", ())) +
            " The machine's load average (1, 5, 15 minutes, 2 cores) at "
            "the end of this study: " + ", ".join(f"{v:.1f}" for v in p.get("load", ())) + "."]
    return out


def rough_table(rows: list[dict]) -> list[str]:
    out = ["## Rough engine logs", "",
           "`tactile-nlp solve problems/physics_rough_<shape>.yaml` and `tactile-nlp track` of "
           "the same log (W = 20, gn, `--set online.time_unit_s=1.0`: t is in seconds); the "
           "logs have missing rows, rows without contact and stamps jittered by up to +-0.45 "
           "period. Exit: of `track`.", "",
           "| log | batch G (mm) | track G (mm) | track / batch | exit | start-up knots | "
           "tracking update p50 / p99 (ms) | x real time |",
           "|---|---:|---:|---:|---:|---:|---|---:|"]
    for r in rows:
        b, t = r["batch"], r["track"]
        tr = t["tracking_ms"] or {"p50": float("nan"), "p99": float("nan")}
        out.append(f"| {r['label']} | {b['G_mm']:.3g} | {t['G_mm']:.3g} | "
                   f"{t['G_mm'] / b['G_mm']:.2f} | {t['exit']} | {t['start_up_knots']} | "
                   f"{tr['p50']:.1f} / {tr['p99']:.1f} | "
                   f"{t['duration_s'] / t['compute_s']:.1f} |")
    return out


WRITER = """
import sys, time
src, dst = sys.argv[1], sys.argv[2]
lines = open(src).read().splitlines()
out = open(dst, "w")
out.write(lines[0] + "\\n"); out.flush()
start = time.time() + 0.05
for i, line in enumerate(lines[1:]):
    while time.time() < start + i / 250.0:
        time.sleep(0.0003)
    cells = line.split(",")
    cells[0] = repr(time.time())
    out.write(",".join(cells) + "\\n"); out.flush()
"""


def follow_study(tmp: Path) -> dict:
    """``track --follow`` of the square (mode P from the first pose; and mode PS) behind a
    writer appending its log at 250 Hz."""
    from tactile_nlp.config.problem import load_problem
    from tactile_nlp.data.contact_log import save_csv
    from tactile_nlp.estimate.pipeline import load_data

    d = tmp / "follow"
    d.mkdir(parents=True, exist_ok=True)
    problem = load_problem(ROOT / "problems" / "square.yaml", ["data.simulate.steps=5000"])
    log, _, _ = load_data(problem)
    save_csv(log, d / "source.csv")
    (d / "writer.py").write_text(WRITER)
    pose = [float(v) for v in log.true_pose[0]]
    out = {}
    for mode, extra in (("P", f"mode: P, initial_guess: {{pose: {pose}}}, "), ("PS", "")):
        (d / f"{mode}.yaml").write_text(
            "object: {polygon: [[-50, -50], [50, -50], [50, 50], [-50, 50]]}\n"
            "probe: {radius: 5.0}\ndata: {log: live.csv}\n"
            f"estimation: {{{extra}subsample: 25, physics: {{c: known, mu_c: known}}}}\n"
            "online: {time_unit_s: 1.0}\n")
        (d / "live.csv").write_text("")
        env = {**os.environ, "PYTHONPATH": str(ROOT)}
        track = subprocess.Popen(
            [sys.executable, "-m", "tactile_nlp.cli", "track", str(d / f"{mode}.yaml"), "--out",
             str(d / f"out_{mode}"), "--no-plots", "--follow", "--idle-s", "2"],
            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env)
        while "following" not in track.stderr.readline():
            pass
        subprocess.run([sys.executable, str(d / "writer.py"), str(d / "source.csv"),
                        str(d / "live.csv")], check=True)
        track.communicate(timeout=600)
        with open(d / f"out_{mode}" / "track.csv", newline="") as f:
            rows = list(csv.DictReader(f))
        behind = np.array([1e3 * (float(r["wall_s"]) - float(r["t"])) for r in rows])
        update = np.array([float(r["latency_ms"]) for r in rows])
        tracking = np.array([r["phase"] == "tracking" for r in rows])
        if mode == "PS" and tracking.any():  # from the batch solve that ends the start-up on
            after = np.flatnonzero(tracking)[0]
            settled = behind[after:][behind[after:] < 1e9]
            catch = int(np.argmax(settled < 50)) if (settled < 50).any() else len(settled)
            settled = settled[catch:]
        else:
            settled = behind
        r = json.loads((d / f"out_{mode}" / "result.json").read_text())
        out[mode] = {"updates": len(rows), "rows": len(log), "G_mm": r["G_mm"],
                     "behind_ms": _pct(behind), "settled_ms": _pct(settled),
                     "update_ms": _pct(update),
                     "load": os.getloadavg(),
                     "settled_updates": int(len(settled)), "faults": r["online"]["faults"]}
        print(f"follow {mode}: behind p99 {out[mode]['behind_ms']['p99']:.1f} ms, settled "
              f"p99 {out[mode]['settled_ms']['p99']:.1f} ms", file=sys.stderr)
        time.sleep(0.5)
    return out


def _pct(v: np.ndarray) -> dict:
    if not len(v):
        return {"p50": float("nan"), "p99": float("nan"), "max": float("nan")}
    return {"p50": float(np.percentile(v, 50)), "p99": float(np.percentile(v, 99)),
            "max": float(v.max())}


def follow_table(f: dict) -> list[str]:
    out = ["## Following a live file", "",
           "A writer process appends the square's log (5,000 samples, knots every 25) to a file "
           "at 250 Hz, stamping each row with its clock (s); `tactile-nlp track P.yaml "
           "--follow --idle-s 2` follows it. Behind the writer: publication of a knot's "
           "estimate minus the stamp of its last row (wall clock, ms; includes the 1 ms poll). "
           "Mode P: the known square from the first pose (no start-up). Mode PS: the start-up "
           "batch solve holds the tracker for a while; 'settled' counts the updates after it "
           "has caught up (the first update less than 50 ms behind after the start-up ended). "
           "Update: the compute time of each update (track.csv latency_ms). Load: the "
           "machine's 1-minute load average when the run ended (2 cores).",
           "", "| mode | updates | behind p50 / p99 / max (ms) | settled: updates, p50 / p99 / "
           "max (ms) | update p50 / p99 / max (ms) | G (mm) | stalls | load |",
           "|---|---:|---|---|---|---:|---:|---:|"]
    for mode, r in f.items():
        b, s, u = r["behind_ms"], r["settled_ms"], r["update_ms"]
        g = "-" if r["G_mm"] is None else f"{r['G_mm']:.3g}"
        out.append(f"| {mode} | {r['updates']} | {b['p50']:.1f} / {b['p99']:.1f} / "
                   f"{b['max']:.0f} | {r['settled_updates']}, {s['p50']:.1f} / {s['p99']:.1f} "
                   f"/ {s['max']:.0f} | {u['p50']:.1f} / {u['p99']:.1f} / {u['max']:.0f} | {g} "
                   f"| {r['faults']['stalls']} | {r['load'][0]:.1f} |")
    return out
