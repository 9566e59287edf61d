"""The soft-motion plausibility check on real pushes: whom it flags, and what the truth gives.

Method. Every ``--stride``-th push of the shared MIT subset (sorted by file name) is imported
twice with ``tactile-nlp import mit-push``: with the Vicon's contacts (``--contacts vicon``,
the study setting that uses the truth: contacts on the true outline at the true pose, the
good solves) and, where the force stream is live (not rect1), truth-free (the default:
contacts from the probe and its force sensor). Each import is solved as imported (mode P,
soft motion) with ``tactile-nlp solve --no-plots``. Per solve: the exit code, G and the
rotation RMSE against the Vicon (evaluation), and the check's figures from result.json
(``plausibility.motion_excess_rad``: the largest excess, over the knots, of the accumulated
gap between the estimate's rotation and the pushing model's prediction for it over
(MOTION_RATIO - 1) x the smaller of the two; flagged above MOTION_SLACK_RAD). The truth's
own excess: the same figure with the Vicon poses put into the solve's NLP in place of the
estimate (``plausibility.motion_gaps`` at the true poses, the believed physics): how far the
pushing model, with these contacts, departs from what the object really did. A check that
the truth fails says the contacts and the model disagree there, whatever the estimate.

    python benchmarks/motion_check.py --work /tmp/mc --out results/motion_check.md --stride 3
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from tactile_nlp.config.problem import load_problem
from tactile_nlp.estimate import pipeline
from tactile_nlp.estimate.plausibility import (
    FORCE_ANGLE_DEG,
    FORCE_INTERVALS,
    FORCE_STEP_MM,
    MOTION_RATIO,
    MOTION_SLACK_RAD,
    force_motion_angles,
    motion_drift,
    motion_gaps,
)


def _shared() -> Path:
    """TACTILE_SHARED, else <repo>/../shared, else /work/shared (as the tests find it)."""
    env = os.environ.get("TACTILE_SHARED")
    beside = Path(__file__).resolve().parents[1].parent / "shared"
    return Path(env) if env else beside if beside.is_dir() else Path("/work/shared")


H5 = _shared() / "data" / "mit-push" / "h5"
CLI = [sys.executable, "-m", "tactile_nlp.cli"]


def run(args: list[str]) -> int:
    return subprocess.run(CLI + args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                          check=False).returncode


def truth_excess(problem_yaml: Path) -> tuple[float, float]:
    """The motion check's excess (rad) and the force check's mean angle (deg) at the Vicon
    poses: the import's NLP with the true poses at its knots (the outline known, the
    believed physics); nan where the check does not apply."""
    problem = load_problem(problem_yaml)
    log, truth, _ = pipeline.load_data(problem)
    prep = pipeline._prepare(problem, log, truth, None)
    x, _, _, p = pipeline._start(problem, prep, truth, None)
    lay = prep.nlp.layout
    poses = truth.poses[prep.data.knots]
    x[lay.pose_slice] = poses.ravel()
    force_deg = float("nan")
    if log.force is not None:
        ang, step = force_motion_angles(poses, prep.data.motion_intervals,
                                        np.asarray(log.force, dtype=float)[prep.data.knots])
        keep = step >= FORCE_STEP_MM
        if np.sum(keep) >= FORCE_INTERVALS:
            force_deg = float(np.degrees(np.sum(ang[keep] * step[keep]) / np.sum(step[keep])))
    gaps = motion_gaps(prep.nlp, x, p)
    if gaps is None:
        return float("nan"), force_deg
    d, e, m = motion_drift(poses, prep.data.motion_intervals, gaps)
    excess = np.abs(d[:, 2]) - (MOTION_RATIO - 1) * np.minimum(np.abs(m[:, 2]), np.abs(e[:, 2]))
    return float(excess.max()), force_deg


def one(f: Path, folder: Path, extra: list[str]) -> dict | None:
    """Import and solve one push; its row (None: the import failed)."""
    if run(["import", "mit-push", str(f), "--out", str(folder), *extra]) != 0:
        return None
    code = run(["solve", str(folder / "problem.yaml"), "--out", str(folder / "solve"),
                "--no-plots"])
    r = json.loads((folder / "solve" / "result.json").read_text())
    pl = r["plausibility"] or {}
    truth, truth_force = truth_excess(folder / "problem.yaml")
    return {"exit": code, "G": r["G_mm"], "rot": r["metrics"]["rotation_rmse_deg"],
            "excess": pl.get("motion_excess_rad"), "codes": pl.get("codes", []),
            "force": pl.get("force_motion_deg"), "truth": truth, "truth_force": truth_force}


def _g(v: float | None) -> str:
    return "-" if v is None or not np.isfinite(v) else f"{v:.3g}"


def shape_of(f: Path) -> str:
    return f.name.split("shape=")[1].split("_")[0]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--work", type=Path, required=True)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--stride", type=int, default=1, help="every n-th push (CPU)")
    args = ap.parse_args()
    files = sorted(H5.glob("*.h5"))[:: args.stride]
    rows = []
    for f in files:
        for kind, extra in (("vicon", ["--contacts", "vicon"]), ("force", [])):
            if kind == "force" and shape_of(f) == "rect1":
                continue  # frozen force stream: no truth-free import
            row = one(f, args.work / kind / f.stem, extra)
            if row is not None:
                rows.append({"push": f.stem, "shape": shape_of(f), "contacts": kind, **row})
                print(f"{kind} {f.stem}: exit {row['exit']}, G {row['G']:.3g} mm, excess "
                      f"{row['excess']:.3g} rad (truth {row['truth']:.3g})", flush=True)
    cmd = " ".join(["python", "benchmarks/motion_check.py", "--work", str(args.work), "--out",
                    str(args.out), "--stride", str(args.stride)])
    lines = [
        "# The soft-motion check on real pushes", "",
        f"Command: `{cmd}`. Method: the docstring of benchmarks/motion_check.py. A solve is "
        f"flagged (exit 3, `motion`) where its excess is above {MOTION_SLACK_RAD:g} rad "
        f"({MOTION_RATIO:g} x either way); 'truth': the same figure at the Vicon poses. "
        f"force: the force check's mean angle (deg) between the centroid's motion and the "
        f"measured force (exit 3, `force`, above estimation.force_check_deg, default "
        f"{FORCE_ANGLE_DEG:g}), at the estimate and at the Vicon poses; codes: every check "
        f"that fired.", ""]
    for kind, title in (("vicon", "Vicon contacts (the truth's contacts: the good solves)"),
                        ("force", "truth-free contacts (probe and force sensor)")):
        sel = [r for r in rows if r["contacts"] == kind]
        if not sel:
            continue
        flagged = [r for r in sel if "motion" in r["codes"]]
        ok = [r for r in sel if "motion" not in r["codes"]]
        truth_over = [r for r in sel if r["truth"] > MOTION_SLACK_RAD]
        force_flag = [r for r in sel if "force" in r["codes"]]
        truth_force_over = [r for r in sel if r["truth_force"] > FORCE_ANGLE_DEG]
        refused = [r for r in sel if r["exit"] != 0]

        def med(rs: list[dict], k: str) -> str:
            return f"{np.median([r[k] for r in rs]):.3g}" if rs else "-"

        lines += [f"## {title}", "",
                  f"{len(sel)} pushes: {len(flagged)} flagged (median G {med(flagged, 'G')} mm, "
                  f"rotation RMSE {med(flagged, 'rot')} deg), {len(ok)} not (median G "
                  f"{med(ok, 'G')} mm, {med(ok, 'rot')} deg); the truth is over the limit on "
                  f"{len(truth_over)}. The force check flags {len(force_flag)} (median G "
                  f"{med(force_flag, 'G')} mm, rotation RMSE {med(force_flag, 'rot')} deg); "
                  f"the Vicon poses are over its limit on {len(truth_force_over)}. Exit "
                  f"non-zero on {len(refused)} (median G {med(refused, 'G')} mm), exit 0 on "
                  f"{len(sel) - len(refused)} (median G "
                  f"{med([r for r in sel if r['exit'] == 0], 'G')} mm).", "",
                  "| push | exit | G (mm) | rotation RMSE (deg) | excess (rad) | truth's excess "
                  "(rad) | flagged | force (deg) | truth's force (deg) | codes |",
                  "|---|---:|---:|---:|---:|---:|---|---:|---:|---|"]
        for r in sorted(sel, key=lambda r: -(r["excess"] or 0)):
            lines.append(f"| {r['push']} | {r['exit']} | {r['G']:.3g} | {r['rot']:.3g} | "
                         f"{r['excess']:.3g} | {r['truth']:.3g} | "
                         f"{'yes' if 'motion' in r['codes'] else 'no'} | "
                         f"{_g(r['force'])} | {_g(r['truth_force'])} | "
                         f"{' '.join(r['codes']) or '-'} |")
        lines.append("")
    args.out.write_text("\n".join(lines))
    print(args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
