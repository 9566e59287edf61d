"""The defaults on engine logs made with other pushes: the table of results/engine_variants.md.

The logs are not committed (about 6 MB); make them with the engine benchmarks' start options:

    python benchmarks/physics_logs.py square triangle hexagon --start upper-right \\
        --push-angle 15 --steps 3000 --problems-dir out/more
    python benchmarks/physics_rough.py square triangle hexagon --start upper-right \\
        --push-angle 15 --samples 12000 --problems-dir out/more

Each problem is solved with ``python -m tactile_nlp solve FILE --out DIR --no-plots`` (and
any ``--set`` given), one after the other (under ``nice -n 10``), and the table gives per
log: the exit code, the check behind an exit 3 (the last line of stderr, shortened), G, the
pose errors against the log's truth (evaluation only: nothing computed from the truth goes
into a solve), the residual check's figures and the physics used.

Usage: ``python benchmarks/engine_variants.py FILE.yaml ... --work DIR [--set key=value ...]
[--label TEXT] [--out results/engine_variants.md] [--append] [--code DIR] [--reuse]``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def solve(problem: Path, out: Path, sets: list[str], code: Path = ROOT) -> tuple[int, str]:
    """Solve one problem with the CLI; (exit code, last line of stderr)."""
    cmd = ["nice", "-n", "10", sys.executable, "-m", "tactile_nlp", "solve", str(problem),
           "--out", str(out), "--no-plots"]
    for s in sets:
        cmd += ["--set", s]
    env = dict(os.environ, PYTHONPATH=str(code))
    # run from the code's folder: python -m puts the working directory first on sys.path
    p = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=code)
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    return p.returncode, lines[-1] if lines else ""


def check_name(code: int, last: str, r: dict) -> str:
    """The check behind an exit 3, in a few words."""
    if code == 0:
        return ""
    text = (r.get("failure") or last).lower()
    for key, name in (("contacts sit", "residual"), ("does not decide the outline", "spacing"),
                      ("did not converge", "IPOPT"), ("constraints", "constraints")):
        if key in text:
            return name
    return last[:60]


def max_turn_error_deg(problem: Path, r: dict) -> float:
    """The largest |estimated - true theta| over the knots, deg (evaluation only: the log's
    true_theta column at the knots' rows)."""
    import csv

    import numpy as np
    import yaml

    log = yaml.safe_load(problem.read_text()).get("data", {}).get("log")
    if not log or not r.get("poses"):
        return float("nan")
    with open(problem.parent / log) as fh:
        rows = csv.DictReader(line for line in fh if not line.startswith("#"))
        true = np.array([float(x["true_theta"]) for x in rows])
    theta = np.array(r["poses"], dtype=float)[:, 2]
    knots = np.asarray(r["knots"], dtype=int)
    return float(np.degrees(np.max(np.abs(theta - true[knots]))))


def row(name: str, code: int, last: str, r: dict, turn_deg: float = float("nan")) -> str:
    """One markdown row of a solved problem."""
    m, pl, ph = r.get("metrics", {}), r.get("plausibility") or {}, r.get("physics") or {}
    c = ph.get("c_mm")
    scale = None if not c or not ph.get("c_uniform_mm") else c / ph["c_uniform_mm"]
    phys = (f"c {scale:.3f} x, mu_c {ph.get('mu_c', float('nan')):.3f}"
            + (" (estimated)" if ph.get("c_estimated") or ph.get("mu_c_estimated") else
               " (belief)")) if scale else ""
    return (f"| {name} | {code} | {check_name(code, last, r)} | {m.get('G_mm', float('nan')):.3g} "
            f"| {m.get('translation_rmse_mm', float('nan')):.3g} "
            f"| {m.get('rotation_rmse_deg', float('nan')):.3g} | {turn_deg:.3g} "
            f"| {pl.get('residual_mm') or float('nan'):.3g} | {phys} |")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("problems", nargs="+", type=Path)
    ap.add_argument("--work", type=Path, default=Path("out/engine_variants"))
    ap.add_argument("--set", dest="sets", action="append", default=[])
    ap.add_argument("--label", default="defaults")
    ap.add_argument("--out", type=Path, default=None, help="markdown file for the table")
    ap.add_argument("--append", action="store_true", help="append to --out")
    ap.add_argument("--reuse", action="store_true",
                    help="a problem whose result.json exists is not solved again")
    ap.add_argument("--code", type=Path, default=ROOT,
                    help="the tactile_nlp to run (PYTHONPATH; e.g. an earlier commit's "
                    "`git archive` unpacked), default this repository")
    args = ap.parse_args(argv)
    lines = [f"### {args.label}" + (" (--set " + " ".join(args.sets) + ")" if args.sets else ""),
             "",
             "| log | exit | check (exit 3) | G mm | translation RMSE mm | rotation RMSE deg "
             "| largest rotation error deg | contacts from outline mm | physics |",
             "|---|---:|---|---:|---:|---:|---:|---:|---|"]
    for problem in args.problems:
        name = problem.stem
        out = args.work / args.label.replace(" ", "_") / name
        f = out / "result.json"
        if args.reuse and f.exists():  # the table again from the solves on disk
            r = json.loads(f.read_text())
            code, last = (0 if r.get("success") else 3), r.get("failure") or ""
        else:
            code, last = solve(problem.resolve(), out.resolve(), args.sets, args.code.resolve())
            r = json.loads(f.read_text()) if f.exists() else {}
        lines.append(row(name, code, last, r, max_turn_error_deg(problem, r)))
        print(lines[-1], flush=True)
    text = "\n".join(lines) + "\n\n"
    if args.out is not None:
        mode = "a" if args.append else "w"
        with open(args.out, mode) as fh:
            fh.write(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
