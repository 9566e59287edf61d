"""The force check on real pushes its limit was not chosen on.

The limit of the force check (``estimation.force_check_deg``) was set looking at the 15
held-out pushes of benchmarks/real_truthfree.py (every 4th live-force push). This study
takes other live-force pushes (``live[offset::step]``, by default every 8th from the 3rd:
none of them in that study or in the profile's calibration), imports each truth-free with a
profile (``--profile``: e.g. that study's ``profile_A.yaml``; the import's defaults
otherwise), solves it with the defaults (``tactile-nlp solve``) and lists the solve's exit
code, the check that refused it, the force-motion angle the check read, and the estimate's
RMSE against the Vicon poses (evaluation only). ``--reuse`` keeps what a run left in
``--work``.

    python benchmarks/real_force_check_holdout.py --work /tmp/fch \
        --profile /tmp/rtf/profile_A.yaml --out fch.md
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

H5 = Path("/work/shared/data/mit-push/h5")
CLI = [sys.executable, "-m", "tactile_nlp.cli"]


def shape_of(f: Path) -> str:
    return f.name.split("shape=")[1].split("_")[0]


def one(f: Path, work: Path, profile: Path, reuse: bool) -> dict:
    """Import and solve one push (or read what a run left): its figures."""
    d = work / f.stem
    if not (reuse and (d / "problem.yaml").is_file()):
        subprocess.run(CLI + ["import", "mit-push", str(f), "--out", str(d), "--physics",
                              str(profile)], capture_output=True, check=False)
    if reuse and (d / "out" / "result.json").is_file() and (d / "exit_code").is_file():
        code = int((d / "exit_code").read_text())
    else:
        code = subprocess.run(CLI + ["solve", str(d / "problem.yaml"), "--out", str(d / "out"),
                                     "--no-plots"], capture_output=True, check=False).returncode
        (d / "exit_code").write_text(f"{code}\n")
    j = json.loads((d / "out" / "result.json").read_text())
    p = j.get("plausibility") or {}
    return {"push": f.stem.split("shape=")[1], "code": code,
            "t": float(j["metrics"]["translation_rmse_mm"]),
            "r": float(j["metrics"]["rotation_rmse_deg"]),
            "angle": p.get("force_motion_deg"), "moving": p.get("force_intervals"),
            "codes": p.get("codes") or []}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--work", type=Path, required=True)
    ap.add_argument("--profile", type=Path, required=True)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--offset", type=int, default=2)
    ap.add_argument("--step", type=int, default=8)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--reuse", action="store_true")
    args = ap.parse_args()
    live = [f for f in sorted(H5.glob("*.h5")) if shape_of(f) != "rect1"]
    pick = live[args.offset:: args.step]
    with ThreadPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        rows = list(pool.map(lambda f: one(f, args.work, args.profile, args.reuse), pick))
    lines = ["# The force check on real pushes its limit was not chosen on", "",
             f"Command: `python benchmarks/real_force_check_holdout.py --work {args.work} "
             f"--profile {args.profile} --out {args.out}"
             + (f" --offset {args.offset}" if args.offset != 2 else "")
             + (f" --step {args.step}" if args.step != 8 else "")
             + (" --reuse" if args.reuse else "") + "` (the profile: the one "
             "benchmarks/real_truthfree.py writes into its --work, calibrated on its half A). "
             "Method: the docstring of "
             "benchmarks/real_force_check_holdout.py.", "",
             "| push | exit code | checks that refused it | force-motion angle (deg; - : "
             "fewer than 5 moving intervals) | translation / rotation RMSE (mm / deg) |",
             "|---|---|---|---:|---|"]
    for r in rows:
        a = "-" if r["angle"] is None else f"{r['angle']:.1f}"
        lines.append(f"| {r['push']} | {r['code']} | {', '.join(r['codes']) or '-'} | {a} | "
                     f"{r['t']:.2f} / {r['r']:.2f} |")
    zero = [r for r in rows if r["code"] == 0]
    bad = [r for r in rows if r["t"] > 1.5 or r["r"] > 1.5]
    lines += ["", f"- exit 0: {len(zero)} of {len(rows)}, median "
              + (f"{np.median([r['t'] for r in zero]):.2f} / "
                 f"{np.median([r['r'] for r in zero]):.2f}, worst "
                 f"{max(r['t'] for r in zero):.2f} mm / {max(r['r'] for r in zero):.2f} deg"
                 if zero else "-"),
              f"- beyond 1.5 mm or 1.5 deg: {len(bad)}; of them refused by the force check: "
              f"{sum('force' in r['codes'] for r in bad)}, by any check: "
              f"{sum(r['code'] != 0 for r in bad)}"]
    args.out.write_text("\n".join(lines) + "\n", encoding="utf-8")
    print(args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
