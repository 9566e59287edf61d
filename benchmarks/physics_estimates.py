"""Estimates on the MuJoCo contact logs (problems/physics_*.yaml): the table of results/physics.md.

For every physics problem and formulation (hard / soft motion, c from the shape / staged c)
this runs ``tactile-nlp solve problems/physics_<shape>.yaml --out DIR --no-plots [--set ...]``
one after the other (one heavy process at a time), reads DIR/result.json and prints a
markdown table: G, pose errors (aligned), shape error, Hausdorff distance, estimated c beside
c of the true shape (uniform pressure). A case whose result.json exists is not solved again
(``--force`` redoes it). Before the table, the model-vs-engine step figures of each log
(``benchmarks/physics_compare.py``).

Usage: ``python benchmarks/physics_estimates.py [--out out/physics] [--force] [square ...]``.
Units: mm, rad (rotations in the table in degrees).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

from tactile_nlp.mechanics import limit_surface_c
from tactile_nlp.problem import load_problem

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))

from physics_compare import check_problem  # noqa: E402

FORMULATIONS = {
    "hard": [],
    "soft": ["estimation.motion=soft"],
    "hard, staged c": ["estimation.limit_surface=staged"],
    "soft, staged c": ["estimation.motion=soft", "estimation.limit_surface=staged"],
}


def solve(problem: Path, overrides: list[str], out: Path, force: bool) -> dict:
    """result.json of one solve (run by the CLI unless it exists)."""
    res = out / "result.json"
    if force or not res.exists():
        cmd = ["tactile-nlp", "solve", str(problem), "--out", str(out), "--no-plots"]
        for o in overrides:
            cmd += ["--set", o]
        print("$", " ".join(cmd), file=sys.stderr, flush=True)
        subprocess.run(cmd, check=False, stdout=subprocess.DEVNULL)
    return json.loads(res.read_text())


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("shapes", nargs="*", default=None)
    ap.add_argument("--out", type=Path, default=ROOT / "out" / "physics")
    ap.add_argument("--force", action="store_true")
    a = ap.parse_args(argv)
    paths = (
        [ROOT / "problems" / f"physics_{s}.yaml" for s in a.shapes]
        if a.shapes
        else sorted(p for p in (ROOT / "problems").glob("physics_*.yaml") if "rough" not in p.stem)
    )
    print("Model vs engine, step by step (benchmarks/physics_compare.py):\n")
    keys = ["pushing", "omega_ratio", "omega_slope", "omega_sign", "lin_ratio", "dir_err_deg",
            "stick_engine", "stick_model", "stick_agree", "net_rot_engine", "net_rot_model"]
    print("| shape | " + " | ".join(keys) + " |")
    print("|---" * (len(keys) + 1) + "|")
    for p in paths:
        mm = check_problem(p)
        cells = [f"{mm[k]:.3g}" if isinstance(mm[k], float) else str(mm[k]) for k in keys]
        print(f"| {p.stem.removeprefix('physics_')} | " + " | ".join(cells) + " |")
    print("\nEstimates (tactile-nlp solve; aligned pose errors):\n")
    print("| shape | formulation | status | G mm | G initial mm | pos RMSE mm | rot RMSE deg "
          "| shape err mm | Hausdorff mm | c est / c true shape mm |")
    print("|---|---|---|---:|---:|---:|---:|---:|---:|---|")
    for p in paths:
        shape = p.stem.removeprefix("physics_")
        c_true = float(limit_surface_c(load_problem(p).object.vertices()))
        for name, ov in FORMULATIONS.items():
            tag = name.replace(", ", "_").replace(" ", "_")
            r = solve(p, ov, a.out / f"{shape}_{tag}", a.force)
            m = r["metrics"]
            print(
                f"| {shape} | {name} | {r['status']} | {r['G_mm']:.3g} | "
                f"{r['G_initial_mm']:.3g} | {m['aligned_translation_rmse_mm']:.3g} | "
                f"{m['aligned_rotation_rmse_deg']:.3g} | {m['shape_error_mm']:.3g} | "
                f"{m['hausdorff_mm']:.3g} | {r['c_mm']:.1f} / {c_true:.1f} |",
                flush=True,
            )


if __name__ == "__main__":
    main()
