"""The online tracker against the batch solve of the same log: latency, update rate, G.

For each problem: the batch solve (``tactile-nlp solve``) and the tracker
(``tactile-nlp track``, as fast as possible) for each window size W and solver; every run
is the CLI in a fresh process, the figures are read back from its result.json and
track.csv. Then the cost growth: the square pushed 4x longer (40,000 samples, 1,600
knots), the time of an update against the knot index. Writes results/online.md and
results/online.json (and results/online_growth.png).

Real logs (``--rough``, ``--pushes``, ``--follow``): the rough engine logs
(``problems/physics_rough_<shape>.yaml``, t in seconds) tracked with W = 20 against their batch
solve; the real MIT pushes (``<shared>/data/mit-push/h5``, imported with ``tactile-nlp import
mit-push``: mode P from the first recorded pose) tracked and solved, translation RMSE and
update times; and ``track --follow`` on a file a writer process appends at 250 Hz (stamps:
the writer's clock), the delay from writing a knot's last row to publishing its estimate.

Usage: ``python benchmarks/online.py [--problems square hexagon ...] [--windows 10 20 40]
[--solvers gn ipopt sqp] [--sqp-problems square] [--growth-steps 40000] [--rough square ...]
[--pushes N] [--follow] [--out results]``
"""

from __future__ import annotations

import argparse
import csv
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = ["square", "hexagon", "ellipse", "physics_square", "physics_triangle",
            "physics_hexagon", "physics_ellipse"]
NOISY = ("square", ["data.simulate.noise.contact_mm=0.5"], "square, contact noise 0.5 mm")


def cli(args: list[str]) -> tuple[int, float]:
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "tactile_nlp.cli", *args], cwd=ROOT,
                          capture_output=True, text=True)
    if proc.returncode not in (0, 3):
        raise RuntimeError(f"{' '.join(args)}: exit {proc.returncode}\n{proc.stderr[-2000:]}")
    return proc.returncode, time.perf_counter() - t0


def sets(overrides: list[str]) -> list[str]:
    return [a for o in overrides for a in ("--set", o)]


def batch(problem: str, overrides: list[str], out: Path) -> dict:
    code, wall = cli(["solve", f"problems/{problem}.yaml", "--out", str(out), "--no-plots",
                      *sets(overrides)])
    r = json.loads((out / "result.json").read_text())
    return {"G_mm": r["G_mm"], "success": r["success"], "time_s": r["time"]["build_s"]
            + r["time"]["guess_s"] + r["time"]["solve_s"], "knots": r["n_timesteps"]}


def track(problem: str, overrides: list[str], out: Path) -> dict:
    code, wall = cli(["track", f"problems/{problem}.yaml", "--out", str(out), "--no-plots",
                      *sets(overrides)])
    r = json.loads((out / "result.json").read_text())
    with open(out / "track.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    lat = np.array([float(x["latency_ms"]) for x in rows])
    # the tracking phase's updates, without its first (the batch solve that began it)
    tracking = np.array([x["phase"] == "tracking" for x in rows])
    tracking[np.argmax(tracking)] = False
    o = r["online"]
    return {"G_mm": r["G_mm"], "success": r["success"], "exit": code,
            "compute_s": o["compute_s"], "duration_s": o["duration_s"],
            "rate_hz": o["rate_hz"], "delay_ms": o["latency_ms"],
            "tracking_ms": {"p50": float(np.percentile(lat[tracking], 50)),
                            "p99": float(np.percentile(lat[tracking], 99))}
            if tracking.any() else None,
            "start_up_knots": o["start_up_knots"], "build_s": r["time"]["build_s"],
            "latency_by_knot": [[int(x["knot"]), float(x["latency_ms"]), x["phase"]]
                                for x in rows]}


def compiled(problem: str, w: int, tmp: Path) -> dict:
    """export-tracker, then track --compiled, and the C program against the Python
    reference of the same tracking phase."""
    folder = tmp / f"export_{problem}_{w}"
    ov = [f"online.window_knots={w}"]
    _, export_s = cli(["export-tracker", f"problems/{problem}.yaml", "--out", str(folder),
                       *sets(ov)])
    t = track(problem, ov, tmp / f"compiled_{problem}_{w}")
    t0 = time.perf_counter()
    subprocess.run([str(folder / "tactile_track"), str(folder / "start"),
                    str(folder / "samples.csv"), str(folder / "out")], check=True)
    c_wall = time.perf_counter() - t0
    c = np.genfromtxt(folder / "out" / "track.csv", delimiter=",", names=True)
    py = np.genfromtxt(folder / "reference" / "track.csv", delimiter=",", names=True)
    cols = [n for n in c.dtype.names if n not in ("knot", "t", "iterations", "update_us")]
    m = json.loads((folder / "manifest.json").read_text())
    return {"export_s": export_s, "compile_s": m["time_s"].get("library_s"),
            "track": t, "c_updates": len(c), "c_wall_s": c_wall,
            "c_update_us": {"p50": float(np.percentile(c["update_us"], 50)),
                            "p99": float(np.percentile(c["update_us"], 99))},
            "py_update_us": {"p50": float(np.percentile(py["update_us"], 50)),
                             "p99": float(np.percentile(py["update_us"], 99))},
            "max_diff": float(max(np.max(np.abs(c[k] - py[k])) for k in cols)),
            "same_iterations": bool(np.array_equal(c["iterations"], py["iterations"]))}


def growth(steps: int, tmp: Path) -> dict:
    """The square pushed ``steps`` samples: update time against the knot index."""
    res = track("square", [f"data.simulate.steps={steps}"], tmp / "growth")
    rows = [(k, ms) for k, ms, ph in res["latency_by_knot"] if ph == "tracking"][1:]
    k, ms = np.array(rows).T
    quarter = len(k) // 4
    slope = np.polyfit(k, ms, 1)[0]
    return {"steps": steps, "knots": int(k.max()) + 1, "first_quarter_ms": float(np.mean(
        ms[:quarter])), "last_quarter_ms": float(np.mean(ms[-quarter:])),
        "slope_ms_per_1000_knots": float(1000 * slope), "G_mm": res["G_mm"],
        "compute_s": res["compute_s"], "duration_s": res["duration_s"], "knot": k.tolist(),
        "ms": ms.tolist()}


from online_early import early_study, early_table  # noqa: E402,I001
from online_real import follow_study, follow_table, push_table, pushes_study, rough_table  # noqa: E402,I001


def fmt(v: float | None, spec: str = ".3g") -> str:
    return "-" if v is None else format(v, spec)


def table(rows: list[dict]) -> list[str]:
    out = ["| problem | W | solver | G (mm) | G / batch | delay p50 / p99 / max (ms) | "
           "tracking update p50 / p99 (ms) | all updates (s) | x real time | "
           "/ batch time |",
           "|---|---:|---|---:|---:|---|---|---:|---:|---:|"]
    for r in rows:
        t, b = r["track"], r["batch"]
        d, tr = t["delay_ms"], t["tracking_ms"] or {"p50": None, "p99": None}
        ok = "" if t["success"] else " (not converged)"
        out.append(
            f"| {r['label']} | {r['W']} | {r['solver']} | {fmt(t['G_mm'])}{ok} | "
            f"{fmt(t['G_mm'] / b['G_mm'], '.2f')} | {d['p50']:.1f} / {d['p99']:.1f} / "
            f"{d['max']:.0f} | {fmt(tr['p50'], '.1f')} / {fmt(tr['p99'], '.1f')} | "
            f"{t['compute_s']:.2f} | {t['duration_s'] / t['compute_s']:.1f} | "
            f"{t['compute_s'] / b['time_s']:.1f} |")
    return out


def plot_growth(g: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 3.5))
    ax.plot(g["knot"], g["ms"], ".", ms=2)
    ax.set(xlabel="knot", ylabel="update time (ms)", yscale="log",
           title=f"square, {g['steps']:,} samples: the time of an update against the knot")
    ax.grid(True, lw=0.4, alpha=0.4)
    fig.savefig(path, dpi=120, bbox_inches="tight")
    plt.close(fig)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--problems", nargs="*", default=PROBLEMS)
    ap.add_argument("--windows", nargs="*", type=int, default=[10, 20, 40])
    ap.add_argument("--solvers", nargs="*", default=["gn", "ipopt"])
    ap.add_argument("--sqp-problems", nargs="*", default=["square"])
    ap.add_argument("--growth-steps", type=int, default=40000)
    ap.add_argument("--compiled-problems", nargs="*", default=["square"])
    ap.add_argument("--rough", nargs="*", default=["square", "triangle", "hexagon", "ellipse"],
                    help="rough engine logs (problems/physics_rough_<shape>.yaml)")
    ap.add_argument("--pushes", type=int, default=67, help="real pushes (every k-th of the "
                    "sorted list, so that each shape is in)")
    ap.add_argument("--follow", action=argparse.BooleanOptionalAction, default=True)
    ap.add_argument("--early", action=argparse.BooleanOptionalAction, default=True,
                    help="the early estimate on the square (and with contact noise)")
    ap.add_argument("--out", type=Path, default=ROOT / "results")
    a = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="online_"))
    cases = [(p, [], p) for p in a.problems]
    if "square" in a.problems:
        cases.insert(1, NOISY)
    rows = []
    for name, overrides, label in cases:
        b = batch(name, overrides, tmp / f"{label}_batch")
        print(f"{label}: batch G {b['G_mm']:.4g} mm in {b['time_s']:.2f} s", file=sys.stderr)
        solvers = a.solvers + (["sqp"] if name in a.sqp_problems and not overrides else [])
        for solver in solvers:
            for w in a.windows:
                ov = overrides + [f"online.window_knots={w}", f"online.solver={solver}"]
                if solver != "gn":
                    ov.append("online.max_iter=10")
                t = track(name, ov, tmp / f"{label}_{solver}_{w}")
                rows.append({"label": label, "W": w, "solver": solver, "batch": b, "track": t})
                print(f"  W {w} {solver}: G {t['G_mm']:.4g} mm, {t['compute_s']:.2f} s, delay "
                      f"p99 {t['delay_ms']['p99']:.1f} ms", file=sys.stderr)
    exported = []
    for name in a.compiled_problems:
        b = next(r["batch"] for r in rows if r["label"] == name)
        for w in a.windows:
            e = compiled(name, w, tmp)
            exported.append({"label": name, "W": w, "batch": b, **e})
            rows.append({"label": name, "W": w, "solver": "gn, compiled", "batch": b,
                         "track": e["track"]})
            print(f"  W {w} compiled: {e['track']['compute_s']:.2f} s; C tracker "
                  f"{e['c_update_us']['p50']:.0f} us an update, differs by {e['max_diff']:.1e}",
                  file=sys.stderr)
    g = growth(a.growth_steps, tmp) if a.growth_steps else None
    rough = []
    for shape in a.rough:
        name, ov = f"physics_rough_{shape}", ["online.time_unit_s=1.0"]
        b = batch(name, [], tmp / f"{name}_batch")
        t = track(name, ov, tmp / f"{name}_track")
        t.pop("latency_by_knot")
        rough.append({"label": name, "batch": b, "track": t})
        print(f"{name}: batch G {b['G_mm']:.4g}, track G {t['G_mm']:.4g} (exit {t['exit']})",
              file=sys.stderr)
    early = early_study([("square", [], "square"), NOISY], tmp, cli) if a.early else None
    pushes = pushes_study(a.pushes, tmp, cli) if a.pushes else None
    followed = follow_study(tmp) if a.follow else None
    a.out.mkdir(parents=True, exist_ok=True)
    for r in rows:
        r["track"].pop("latency_by_knot")
    for e in exported:
        e["track"].pop("latency_by_knot", None)
    (a.out / "online.json").write_text(json.dumps({"rows": rows, "growth": g,
                                                   "exported": exported, "rough": rough,
                                                   "pushes": pushes, "follow": followed,
                                                   "early": early},
                                                  indent=1) + "\n")
    lines = ["# Online tracker against the batch solve", "",
             "`python benchmarks/online.py` (" + time.strftime("%Y-%m-%d") + "): every run is "
             "`tactile-nlp track PROBLEM --no-plots --set online.window_knots=W --set "
             "online.solver=S` (gn: 3 steps an update; ipopt, sqp: at most 10 iterations) in a "
             "fresh process, replayed as fast as possible, against `tactile-nlp solve` of the "
             "same log in the same run. G: the final shape with each knot's pose as it was "
             "last estimated. Delay: a knot's last sample to its estimate; the max is the "
             "update that ends the start-up (one batch solve of the data so far). x real time: "
             "the recording's duration (250 Hz samples) over all updates together; / batch "
             "time: all updates together over the batch's build + guess + solve.", ""]
    lines += table(rows)
    lines += ["", "Command of this run: `python benchmarks/online.py " + " ".join(sys.argv[1:])
              + "`."]
    if early:
        lines += ["", *early_table(early)]
    if rough:
        lines += ["", *rough_table(rough)]
    if pushes:
        lines += ["", *push_table(pushes)]
    if followed:
        lines += ["", *follow_table(followed)]
    if exported:
        lines += ["", "## The tracker as C", "",
                  "`tactile-nlp export-tracker PROBLEM --out DIR --set online.window_knots=W` "
                  "(generate and compile at -O1), then `DIR/tactile_track DIR/start "
                  "DIR/samples.csv DIR/out`: the tracking phase from the Python tracker's state "
                  "when it began, against the Python tracker's updates from that state "
                  "(DIR/reference/track.csv). Update time: shift, predict, Gauss-Newton steps.",
                  "", "| problem | W | compile (s) | updates | C update p50 / p99 (us) | "
                  "Python update p50 / p99 (us) | C program, all (s) | max difference "
                  "(mm, rad) | same iterations |", "|---|---:|---:|---:|---|---|---:|---:|---|"]
        for e in exported:
            lines.append(
                f"| {e['label']} | {e['W']} | {fmt(e['compile_s'], '.1f')} | {e['c_updates']} "
                f"| {e['c_update_us']['p50']:.0f} / {e['c_update_us']['p99']:.0f} | "
                f"{e['py_update_us']['p50']:.0f} / {e['py_update_us']['p99']:.0f} | "
                f"{e['c_wall_s']:.2f} | {e['max_diff']:.1e} | {e['same_iterations']} |")
    if g is not None:
        plot_growth(g, a.out / "online_growth.png")
        lines += ["", "## Cost growth", "",
                  f"The square pushed {g['steps']:,} samples ({g['knots']} knots, "
                  f"{g['duration_s']:.0f} s at 250 Hz), W = 20, gn: tracking updates took "
                  f"{g['first_quarter_ms']:.2f} ms on average in the first quarter of the "
                  f"log and {g['last_quarter_ms']:.2f} ms in the last (least-squares slope "
                  f"{g['slope_ms_per_1000_knots']:+.3f} ms per 1,000 knots); all updates "
                  f"{g['compute_s']:.1f} s, G = {g['G_mm']:.4g} mm.", "",
                  "![update time against the knot](online_growth.png)"]
    (a.out / "online.md").write_text("\n".join(lines) + "\n")
    print(a.out / "online.md")


if __name__ == "__main__":
    main()
