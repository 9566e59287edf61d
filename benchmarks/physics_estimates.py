"""Estimates on the MuJoCo contact logs: the tables of results/physics.md.

Logs: the clean engine logs (problems/physics_<shape>.yaml: every row in contact, uniform
support, 2 mm/s) and the rough ones (problems/physics_rough_<shape>.yaml: 50 Hz with flicker
as absent rows and as rows without contact, jittered stamps, a rim-heavy support whose c is
12-17 % above uniform pressure's; see benchmarks/physics_rough.py). For every log and
formulation this runs ``tactile-nlp solve <yaml> --out DIR --no-plots [--set ...]`` one after
the other (one heavy process at a time), reads DIR/result.json and prints markdown tables:
status, G, pose errors (aligned), shape error, Hausdorff distance, the estimated c beside the
engine's (uniform pressure's c of the true shape x the log's measured scale), the estimated
mu_c (the engine's is 0.25) and the time (build + guess + IPOPT, all stages) beside the
same shape's noiseless simulated solve (problems/<shape>.yaml, same control points), solved
in the same run. A case whose result.json exists is not solved again (``--force`` redoes it).

Formulations:

- ``defaults``: nothing but the YAML (whose subsample gives about 400 knots): on a log, c and
  mu_c are estimated (``estimation.physics: auto``), the time line is read;
- ``defaults, start near the truth``: the same from the true shape and poses perturbed by 2 mm
  and 2 deg (``initial_guess.kind: truth+noise``): what the estimator does where the paper's
  guess is not the problem (the rough logs cover 1.4-1.6 revolutions only);
- ``physics known``: c from the shape, mu_c = 0.25 (what the table's ``hard`` row meant before
  physics was estimated by default);
- ``staged c, mu_c known``: the previous table's ``hard, staged c``.

Usage: ``python benchmarks/physics_estimates.py [--out out/physics] [--force] [--steps]
[square ...]`` (``--steps``: also the step-by-step model-vs-engine table of the clean logs,
benchmarks/physics_compare.py). Units: mm, rad (rotations in degrees).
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

SHAPES = ("square", "triangle", "hexagon", "ellipse")
FORMULATIONS = {
    "defaults": [],
    "defaults, start near the truth": ["estimation.initial_guess.kind=truth+noise"],
    "physics known": ["estimation.physics.c=known", "estimation.physics.mu_c=known"],
    "staged c, mu_c known": ["estimation.physics.mu_c=known", "estimation.limit_surface=staged"],
}
ROUGH_FORMULATIONS = ("defaults", "defaults, start near the truth", "physics known")


def solve(problem: Path, overrides: list[str], out: Path, force: bool) -> dict:
    """result.json of one solve (run by the CLI unless it exists)."""
    res = out / "result.json"
    if force or not res.exists():
        cmd = ["tactile-nlp", "solve", str(problem), "--out", str(out), "--no-plots"]
        for o in overrides:
            cmd += ["--set", o]
        print("$", " ".join(cmd), file=sys.stderr, flush=True)
        subprocess.run(cmd, check=False, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return json.loads(res.read_text())


def time_s(r: dict) -> float:
    """Build + guess + IPOPT of every stage, s (what the sweep tables report)."""
    t = r["time"]
    return t["build_s"] + t["guess_s"] + t["solve_s"]


def simulated_times(shapes: list[str], out: Path, force: bool) -> dict[str, float]:
    """The noiseless simulated solve of each shape (problems/<shape>.yaml with the control
    points of its physics logs), s."""
    times = {}
    for s in shapes:
        n = load_problem(ROOT / "problems" / f"physics_{s}.yaml").estimation.control_points
        r = solve(ROOT / "problems" / f"{s}.yaml", [f"estimation.control_points={n}"],
                  out / f"sim_{s}", force)
        times[s] = time_s(r)
        print(f"| {s} | {n} | {r['G_mm']:.3g} | {r['iterations']} | {times[s]:.2f} |", flush=True)
    return times


def row(shape: str, log: str, name: str, r: dict, c_engine: float, sim_s: float) -> str:
    m, ph = r["metrics"], r.get("physics") or {}
    flagged = "; flagged" if any(w.startswith("physics:") for w in r["warnings"]) else ""
    mu = f"{ph['mu_c']:.3f}" if ph.get("mu_c_estimated") else "0.25 (known)"
    return (f"| {shape} | {log} | {name} | {r['status']}{flagged} | {r['G_mm']:.3g} | "
            f"{m['aligned_translation_rmse_mm']:.3g} | {m['aligned_rotation_rmse_deg']:.3g} | "
            f"{m['shape_error_mm']:.3g} | {m['hausdorff_mm']:.3g} | "
            f"{r['c_mm']:.1f} / {c_engine:.1f} | {mu} | {time_s(r):.1f} | "
            f"{time_s(r) / sim_s:.1f} |")


def step_table(shapes: list[str]) -> None:
    """The model-vs-engine step figures of the clean logs (benchmarks/physics_compare.py)."""
    from physics_compare import check_problem

    keys = ["pushing", "omega_ratio", "omega_slope", "omega_sign", "lin_ratio", "dir_err_deg",
            "stick_engine", "stick_model", "stick_agree", "net_rot_engine", "net_rot_model"]
    print("\nModel vs engine, step by step (benchmarks/physics_compare.py):\n")
    print("| shape | " + " | ".join(keys) + " |")
    print("|---" * (len(keys) + 1) + "|")
    for s in shapes:
        mm = check_problem(ROOT / "problems" / f"physics_{s}.yaml")
        cells = [f"{mm[k]:.3g}" if isinstance(mm[k], float) else str(mm[k]) for k in keys]
        print(f"| {s} | " + " | ".join(cells) + " |")


def rough_table(shapes: list[str]) -> None:
    """The rough logs' set-up and how quasi-static the engine was (their JSONs)."""
    print("\nRough logs (problems/physics_rough/<shape>.json; step figures with the engine's "
          "c):\n")
    print("| shape | rows | without contact | absent | speed mm/s | revolutions | c / uniform "
          "| omega_slope | dir_err_deg | net_rot_engine | net_rot_model |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for s in shapes:
        meta = json.loads((ROOT / "problems" / "physics_rough" / f"{s}.json").read_text())
        lg, q = meta["log"], meta["quasi_static"]
        print(f"| {s} | {lg['rows']} | {lg['rows_without_contact']} | {lg['absent_rows']} | "
              f"{meta['engine']['speed_mm_s']:g} | {meta['motion']['revolutions']:.2f} | "
              f"{meta['support']['c_scale']:.3f} | {q['omega_slope']:.3f} | "
              f"{q['dir_err_deg']:.2f} | {q['net_rot_engine']:.3f} | {q['net_rot_model']:.3f} |")


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("shapes", nargs="*", default=list(SHAPES))
    ap.add_argument("--out", type=Path, default=ROOT / "out" / "physics")
    ap.add_argument("--force", action="store_true")
    ap.add_argument("--steps", action="store_true", help="also the step-by-step table")
    a = ap.parse_args(argv)
    if a.steps:
        step_table(a.shapes)
    rough_table(a.shapes)
    print("\nNoiseless simulated solves (problems/<shape>.yaml, defaults), the time "
          "reference:\n")
    print("| shape | N | G mm | IPOPT it | time s |")
    print("|---|---:|---:|---:|---:|")
    sim = simulated_times(a.shapes, a.out, a.force)
    print("\nEstimates (tactile-nlp solve; aligned pose errors; c and time: all stages):\n")
    print("| shape | log | formulation | status | G mm | pos RMSE mm | rot RMSE deg "
          "| shape err mm | Hausdorff mm | c est / c engine mm | mu_c est | time s "
          "| x simulated |")
    print("|---|---|---|---|---:|---:|---:|---:|---:|---|---|---:|---:|")
    for s in a.shapes:
        for log, stem, names in (("clean", f"physics_{s}", FORMULATIONS),
                                 ("rough", f"physics_rough_{s}", ROUGH_FORMULATIONS)):
            path = ROOT / "problems" / f"{stem}.yaml"
            pb = load_problem(path)
            c_engine = pb.object.pressure_c_scale * float(limit_surface_c(pb.object.vertices()))
            for name in names:
                tag = name.replace(", ", "_").replace(" ", "_")
                r = solve(path, FORMULATIONS[name], a.out / f"{stem}_{tag}", a.force)
                print(row(s, log, name, r, c_engine, sim[s]), flush=True)


if __name__ == "__main__":
    main()
