"""The soft-motion check on tracks of real pushes (mode P), beside the batch solve's.

Method. Every push folder under ``--imports`` (a ``benchmarks/real_truthfree.py --nominal``
run's ``WORK/nominal``: each push imported without a profile, ``tactile-nlp import mit-push``,
and solved as imported into ``out0``) is tracked as imported (``tactile-nlp track
problem.yaml --no-plots``). Per push: the solve's exit code, the checks that refused it and its
soft-motion excess (result.json ``plausibility.motion_excess_rad``: flagged above 0.1 rad),
beside the track's; and both estimates' RMSE against the Vicon (evaluation only). The track's
soft-motion check is said as a warning, not a failure: the track's exit code comes from its
other checks. Reads no truth but for the RMSE.

    python benchmarks/track_soft_motion.py --imports WORK/nominal --work DIR --out FILE.md
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

CLI = [sys.executable, "-m", "tactile_nlp.cli"]
LIMIT_RAD = 0.1  # estimate.plausibility.MOTION_SLACK_RAD


def row(push: Path, work: Path) -> list[str] | None:
    """One push's table row (None: no solve to compare with)."""
    solve = push / "out0" / "result.json"
    if not solve.is_file():
        return None
    out = work / push.name
    code = subprocess.run(CLI + ["track", str(push / "problem.yaml"), "--out", str(out),
                                 "--no-plots"], stdout=subprocess.DEVNULL,
                          stderr=subprocess.DEVNULL, check=False).returncode
    s = json.loads(solve.read_text())
    t = json.loads((out / "result.json").read_text())
    said = any(w.startswith("the track fails the soft-motion check") for w in t["warnings"])

    def cells(r: dict, code: int) -> list[str]:
        pl, m = r.get("plausibility") or {}, r.get("metrics") or {}
        ex = pl.get("motion_excess_rad")
        return [str(code), " ".join(pl.get("codes") or []) or "-",
                "-" if ex is None else f"{ex:.3f}",
                f"{m.get('translation_rmse_mm', float('nan')):.2f} / "
                f"{m.get('rotation_rmse_deg', float('nan')):.2f}"]

    name = push.name.split("shape=")[-1]
    return [name, *cells(s, 0 if s["success"] else 3), *cells(t, code),
            "yes" if said else "no"]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--imports", type=Path, required=True)
    ap.add_argument("--work", type=Path, required=True)
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args()
    rows = [r for p in sorted(args.imports.iterdir()) if p.is_dir()
            for r in [row(p, args.work)] if r is not None]
    for r in rows:
        print(" | ".join(r), flush=True)
    flagged = [r for r in rows if float(r[7]) > LIMIT_RAD] if rows else []
    lines = [
        "# The soft-motion check on tracks of real pushes (mode P)", "",
        f"Command: `python benchmarks/track_soft_motion.py --imports {args.imports} --work "
        f"{args.work} --out {args.out}`. Method: the docstring of "
        "benchmarks/track_soft_motion.py. Excess: the largest, over the knots, of the gap "
        "between the estimate's accumulated rotation and the pushing model's for it beyond 2 x "
        f"the smaller of the two (flagged above {LIMIT_RAD:g} rad); RMSE against the Vicon, "
        "mm / deg.", "",
        f"{len(rows)} pushes; the track's check flags {len(flagged)}: "
        + ", ".join(f"{r[0]} (track {r[8]}, solve exit {r[1]} {r[2]})" for r in flagged)
        + ".", "",
        "| push | solve: exit | its checks failed | excess (rad) | RMSE | track: exit | its "
        "checks failed (the soft-motion one not a failure) | excess (rad) | RMSE | warned |",
        "|---|---:|---|---:|---|---:|---|---:|---|---|",
        *("| " + " | ".join(r) + " |" for r in rows), ""]
    args.out.write_text("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
