"""Does down-weighting the motion term where the probe accelerates help the held-out real pushes?

Method. The real pushes move furthest off the quasi-static pushing model where the probe speeds
up or slows down (results/real_limit_surface.md, by speed and phase). The probe's speed change
is known from the probe track alone, so ``estimation.motion_accel_scale`` (tactile_nlp/nlp/
motion_weight.py) lets the motion term's noise grow with it: its variance times
1 + (r / s)^2 on a knot interval, r the probe's relative speed change beyond the steady 0.05.
This study takes the held-out imports of a ``benchmarks/real_truthfree.py`` run (``--study``:
its ``tf_A`` and ``tf_B`` folders, each push imported truth-free with the other half's
profile; column (4), the import's defaults, solved in ``out3``), copies each chosen push's
problem and log into ``--work`` and solves it as imported (``legacy``: the key null, which
must reproduce the study's ``out3``) and once per ``--scale`` s (``--set
estimation.motion_accel_scale=s``). Errors: translation and rotation RMSE over the knots
against the Vicon poses (evaluation only); each solve's exit code and the checks behind it.

Second, the force check (estimation.force_check_deg) with the accelerating intervals left out
or down-weighted, recomputed at every column-(4) estimate of the study (no solve): the
displacement-weighted mean angle between the measured force and the estimate's centroid motion
as the solve computes it, on the steady intervals only (r at most 0.05), and with each
interval's weight times the motion term's factor squared at s = 0.02 and 0.1. The intervals
are the solve's own knots (poses.csv), every interval counted (the solve leaves out intervals
across a gap, so the first column may differ slightly from the solve's own figure, given
beside it). Whether any exit code would change: a push the check refused that falls under
its limit, or one it passed that rises over.

    python benchmarks/real_accel_weight.py --study /tmp/rtf --work /tmp/accel \
        --out results/real_accel_weight.md --scale 0.02 --scale 0.1 --jobs 2
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from tactile_nlp.config.problem import load_problem
from tactile_nlp.estimate.pipeline import load_data
from tactile_nlp.estimate.plausibility import FORCE_STEP_MM, force_motion_angles
from tactile_nlp.nlp.motion_weight import (
    STEADY,
    interval_speeds,
    motion_scales,
    relative_speed_change,
)

CLI = [sys.executable, "-m", "tactile_nlp.cli"]
PREFIX = "motion_surface=abs_shape="


def solve(problem: Path, out: Path, sets: list[str], reuse: bool) -> tuple[float, float, int, str]:
    """(translation RMSE mm, rotation RMSE deg, exit code, the checks that refused it)."""
    rc_file = out.parent / f"{out.name}.rc"
    if not (reuse and (out / "result.json").is_file() and rc_file.is_file()):
        code = subprocess.run(CLI + ["solve", str(problem), "--out", str(out), "--no-plots",
                                     *sum((["--set", s] for s in sets), [])],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                              check=False).returncode
        rc_file.write_text(f"{code}\n")
    code = int(rc_file.read_text())
    d = json.loads((out / "result.json").read_text())
    m = d["metrics"]
    codes = ",".join((d.get("plausibility") or {}).get("codes") or [])
    return float(m["translation_rmse_mm"]), float(m["rotation_rmse_deg"]), code, codes


def study_metrics(out: Path) -> tuple[float, float, int, str]:
    d = json.loads((out / "result.json").read_text())
    m = d["metrics"]
    code = int((out / "exit_code").read_text()) if (out / "exit_code").is_file() else -1
    codes = ",".join((d.get("plausibility") or {}).get("codes") or [])
    return float(m["translation_rmse_mm"]), float(m["rotation_rmse_deg"]), code, codes


def force_angles(out: Path) -> dict[str, float | int | None]:
    """The force check's mean angle (deg) at the estimate in ``out``: as the solve reported
    it, recomputed on every interval, on the steady ones only, and down-weighted at s =
    0.02 and 0.1 (see the module docstring)."""
    res = json.loads((out / "result.json").read_text())
    problem = load_problem(out.parent / "problem.yaml")
    log, _, _ = load_data(problem)
    a = np.genfromtxt(out / "poses.csv", delimiter=",", names=True)
    t = a["t"].astype(int)
    poses = np.column_stack([a["x"], a["y"], a["theta"]])
    probe = np.asarray(log.probe, dtype=float)
    steps = np.zeros((len(t) - 1, int(np.diff(t).max()), 6))
    for i in range(len(t) - 1):
        dd = np.diff(probe[t[i]:t[i + 1] + 1], axis=0)
        steps[i, :len(dd), 4:6] = dd
    j = np.arange(len(t) - 1)
    force = np.asarray(log.force, dtype=float)[t]
    f = -0.5 * (force[j] + force[j + 1])
    ok = np.all(np.isfinite(f), axis=1) & (np.hypot(f[:, 0], f[:, 1]) > 0)
    ang, step = force_motion_angles(poses, j, force)
    keep = step >= FORCE_STEP_MM
    r = np.maximum(relative_speed_change(interval_speeds(steps)) - STEADY, 0.0)[ok]

    def mean(w: np.ndarray) -> float | None:
        w = w * keep
        return float(np.degrees(np.sum(ang * w) / np.sum(w))) if np.sum(w) > 0 else None

    vicon = np.asarray(log.true_pose, dtype=float)[t]  # evaluation only
    vang, vstep = force_motion_angles(vicon, j, force)
    vkeep = (vstep >= FORCE_STEP_MM).astype(float)

    def vmean(w: np.ndarray) -> float | None:
        w = w * vkeep
        return float(np.degrees(np.sum(vang * w) / np.sum(w))) if np.sum(w) > 0 else None

    pl = res.get("plausibility") or {}
    return {"vicon": vmean(vstep), "vicon steady": vmean(vstep * (r == 0)),
            "vicon accelerating": vmean(vstep * (r > 0)),
            "solve": pl.get("force_motion_deg"), "all": mean(step),
            "steady": mean(step * (r == 0)),
            "s0.02": mean(step * motion_scales(steps, 0.02)[ok] ** 2),
            "s0.1": mean(step * motion_scales(steps, 0.1)[ok] ** 2),
            "intervals": int(keep.sum()), "accelerating": int((keep & (r > 0)).sum())}


def fmt(v: float | None) -> str:
    return "-" if v is None else f"{v:.2f}"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--study", type=Path, required=True, help="a real_truthfree.py --work")
    ap.add_argument("--work", type=Path, required=True)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--scale", type=float, action="append", default=[])
    ap.add_argument("--push", action="append", default=[],
                    help="a push to re-solve (name without the prefix; default: all)")
    ap.add_argument("--skip-legacy", action="store_true",
                    help="do not re-solve with the key null (the study's column stands in)")
    ap.add_argument("--reuse", action="store_true")
    ap.add_argument("--jobs", type=int, default=1, help="pushes solved in parallel")
    args = ap.parse_args()
    folders = sorted(p.parent.parent for p in args.study.glob("tf_[AB]/*/out3/result.json"))
    chosen = [f for f in folders
              if not args.push or f.name.replace(PREFIX, "") in args.push]
    lines = ["# Down-weighting the motion term where the probe accelerates: held-out real "
             "pushes", "",
             "Command: `python benchmarks/real_accel_weight.py --study " + str(args.study)
             + f" --work {args.work} --out {args.out}"
             + "".join(f" --scale {s:g}" for s in args.scale)
             + "".join(f" --push {p}" for p in args.push)
             + (" --skip-legacy" if args.skip_legacy else "")
             + (f" --jobs {args.jobs}" if args.jobs != 1 else "")
             + (" --reuse" if args.reuse else "")
             + "`. Method: the docstring of benchmarks/real_accel_weight.py.", "",
             "## Re-solved with estimation.motion_accel_scale", "",
             "Translation / rotation RMSE (mm / deg) against the Vicon poses, exit code and "
             "the checks that refused the estimate; 'study': the real_truthfree run's column "
             "(4); 'legacy': re-solved here with the key null (must equal it).", "",
             "| push | study | " + ("" if args.skip_legacy else "legacy | ")
             + " | ".join(f"s = {s:g}" for s in args.scale) + " |",
             "|---|---|" + ("" if args.skip_legacy else "---|") + "---|" * len(args.scale)]
    table: dict[str, list] = {}

    def one(f: Path) -> tuple[Path, list]:
        dest = args.work / f.parent.name / f.name
        dest.mkdir(parents=True, exist_ok=True)
        for name in ("problem.yaml", "contacts.csv"):
            shutil.copy2(f / name, dest / name)
        cells = [study_metrics(f / "out3")]
        if not args.skip_legacy:
            cells.append(solve(dest / "problem.yaml", dest / "legacy", [], args.reuse))
        for s in args.scale:
            cells.append(solve(dest / "problem.yaml", dest / f"accel_{s:g}",
                               [f"estimation.motion_accel_scale={s:g}"], args.reuse))
        print(f.name, cells, flush=True)
        return f, cells

    with ThreadPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        done = list(pool.map(one, chosen))
    for f, cells in done:
        table[f.name] = cells
        lines.append(f"| {f.name.replace(PREFIX, '')} | " + " | ".join(
            f"{c[0]:.2f} / {c[1]:.2f} (exit {c[2]}" + (f": {c[3]}" if c[3] else "") + ")"
            for c in cells) + " |")
    if table:
        lines += ["", "Per shape: the median translation / rotation RMSE, and the pushes that "
                  "exit 0, per column:", "",
                  lines[-len(table) - 2].replace("| push |", "| shape |", 1),
                  lines[-len(table) - 1]]
        shapes = sorted({n.replace(PREFIX, "").split("_")[0] for n in table})
        for shape in [*shapes, "all"]:
            rows = [cells for n, cells in table.items()
                    if shape == "all" or n.replace(PREFIX, "").split("_")[0] == shape]
            arr = np.array([[c[:2] for c in cells] for cells in rows])
            med = np.median(arr, axis=0)
            zero = [sum(cells[k][2] == 0 for cells in rows) for k in range(arr.shape[1])]
            lines.append(f"| {shape} ({len(rows)}) | " + " | ".join(
                f"{m[0]:.2f} / {m[1]:.2f}, exit 0: {z} / {len(rows)}"
                for m, z in zip(med, zero)) + " |")
    lines += ["", "## The force check with the accelerating intervals left out or "
              "down-weighted", "",
              "At each column-(4) estimate of the study (no solve). Mean angle (deg) between "
              "the measured force and the centroid's motion, weighted by the displacement: "
              "as the solve reported it, recomputed on every interval, steady intervals only, "
              "and with the motion term's factor squared at s = 0.02 and 0.1; the intervals "
              "checked (moving 0.3 mm or more) and how many of them accelerate; the checks "
              "that refused the estimate ('-' in 'solve': fewer than 5 intervals move, the "
              "check does not run; at the Vicon poses: none moves 0.3 mm). First, the same "
              "angle at the Vicon poses (the truth, "
              "a study column: does the quasi-static premise hold on the steady intervals?): "
              "all intervals, steady, accelerating.", "",
              "| push | Vicon: all | steady | accelerating | estimate: solve | all | steady "
              "only | s = 0.02 | s = 0.1 | intervals | accelerating | checks |",
              "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|"]
    for f in folders:
        a = force_angles(f / "out3")
        codes = study_metrics(f / "out3")[3]
        lines.append(f"| {f.name.replace(PREFIX, '')} | " + " | ".join(
            fmt(a[k]) for k in ("vicon", "vicon steady", "vicon accelerating", "solve", "all",
                                "steady", "s0.02", "s0.1"))
            + f" | {a['intervals']} | {a['accelerating']} | {codes or '-'} |")
    args.out.write_text("\n".join(lines) + "\n", encoding="utf-8")
    print(args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
