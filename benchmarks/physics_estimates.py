"""Estimates on the MuJoCo contact logs: the tables of results/physics.md.

Logs: the clean engine logs (problems/physics_<shape>.yaml: every row in contact, uniform
support, 2 mm/s) and the rough ones (problems/physics_rough_<shape>.yaml: 50 Hz with flicker
as absent rows and as rows without contact, jittered stamps, a rim-heavy support whose c is
12-17 % above uniform pressure's; see benchmarks/physics_rough.py). For every log and
formulation this runs ``tactile-nlp solve <yaml> --out DIR --no-plots [--set ...]`` one after
the other (one heavy process at a time), reads DIR/result.json and prints markdown tables:
status, exit code (0, or 3 when the solve is no success), G, pose errors (aligned), shape
error, Hausdorff distance, the estimated c beside the engine's (uniform pressure's c of the
true shape x the log's measured scale), the estimated mu_c (the engine's is 0.25) and the
time (build + guess + IPOPT, all stages) beside the same shape's noiseless simulated solve
(problems/<shape>.yaml, same control points), solved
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

Missing rows (``thinned_table``): the clean square and triangle logs with 3 and 157 single rows
taken out at random (seeded), solved with the old reading (every missing sample cuts the
motion chain, nothing ties the poses across: ``time_line.max_dropout_samples=0``,
``weights.gap=0``), with the time line (dropouts bridged), physics known, and with the
defaults.

A wrong belief about mu_c (``wrong_mu_table``): four logs believing mu_c = 0.15 or 0.35 (the
engine's is 0.25), c estimated, mu_c believed or estimated.

Probe-radius offset (``offset_table``): the clean square believing the probe radius 5.0
(right), 5.5 or 4.0 mm, with the offset known (0), estimated (``physics.probe_offset:
free``) or searched (``probe_radius_search``, golden section over +-1 mm).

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

from tactile_nlp.config.problem import load_problem
from tactile_nlp.model.mechanics import limit_surface_c

ROOT = Path(__file__).resolve().parents[1]

SHAPES = ("square", "triangle", "hexagon", "ellipse")
FORMULATIONS = {
    "defaults": [],
    "defaults, start near the truth": ["estimation.initial_guess.kind=truth+noise"],
    "physics known": ["estimation.physics.c=known", "estimation.physics.mu_c=known"],
    "staged c, mu_c known": ["estimation.physics.mu_c=known", "estimation.limit_surface=staged"],
    "staged c and mu_c": ["estimation.physics.c=staged", "estimation.physics.mu_c=staged"],
    "c estimated, mu_c known": ["estimation.physics.mu_c=known"],
}
# the stall stop of NLPs without mu_c or the offset estimated (solver.STALL_TERMINATION)
PLAIN_STALL = ("estimation.solver.ipopt={acceptable_obj_change_tol: 1e-3, "
               "acceptable_constr_viol_tol: 1e-6}")
CLEAN_FORMULATIONS = ("defaults", "defaults, start near the truth", "physics known",
                      "staged c, mu_c known", "staged c and mu_c")
ROUGH_FORMULATIONS = ("defaults", "defaults, start near the truth", "physics known",
                      "c estimated, mu_c known")
# one shape's extra rows: (name, overrides, control points of the simulated reference)
EXTRA = {
    "square": [("defaults, the stall rule of known physics", [PLAIN_STALL], None),
               ("staged c and mu_c, the stall rule of known physics",
                [PLAIN_STALL, "estimation.physics.c=staged", "estimation.physics.mu_c=staged"],
                None)],
    "hexagon": [("defaults, 12 control points", ["estimation.control_points=12"], 12)],
}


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


def simulated_times(shapes: list[str], out: Path, force: bool) -> dict[tuple[str, int], float]:
    """The noiseless simulated solve of each shape (problems/<shape>.yaml with the control
    points of its physics logs, and of its extra rows), s, by (shape, N)."""
    times = {}
    for s in shapes:
        ns = [load_problem(ROOT / "problems" / f"physics_{s}.yaml").estimation.control_points]
        ns += [n for *_, n in EXTRA.get(s, []) if n is not None]
        for n in ns:
            tag = "" if n == ns[0] else f"_N{n}"
            r = solve(ROOT / "problems" / f"{s}.yaml", [f"estimation.control_points={n}"],
                      out / f"sim_{s}{tag}", force)
            times[s, n] = time_s(r)
            print(f"| {s} | {n} | {r['G_mm']:.3g} | {r['iterations']} | {times[s, n]:.2f} |",
                  flush=True)
    return times


def simulated_physics(out: Path, force: bool) -> None:
    """What estimating c and mu_c costs where they are known: the simulated square."""
    print("\nThe simulated square with c and mu_c estimated (physics.c, mu_c: free) against "
          "known (the default for simulated data), three runs each, alternating:\n")
    print("| physics | G mm | IPOPT it | time s (3 runs) | c / c uniform | mu_c |")
    print("|---|---:|---:|---|---:|---:|")
    free = ["estimation.physics.c=free", "estimation.physics.mu_c=free"]
    runs: dict[str, list[dict]] = {"known": [], "estimated": []}
    for k in range(3):
        for name, ov in (("known", []), ("estimated", free)):
            runs[name].append(solve(ROOT / "problems" / "square.yaml", ov,
                                    out / f"sim_square_physics_{name}_{k}", force))
    for name, rs in runs.items():
        r, ph = rs[0], rs[0]["physics"]
        times = " / ".join(f"{time_s(x):.2f}" for x in rs)
        print(f"| {name} | {r['G_mm']:.3g} | {r['iterations']} | {times} | "
              f"{ph['c_mm'] / ph['c_uniform_mm']:.4f} | {ph['mu_c']:.4f} |", flush=True)


def exit_code(r: dict) -> int:
    """The solve's exit code: 0 on success, 3 when not (IPOPT's status may still read
    Solved: a check such as the spacing check can refuse the estimate)."""
    return 0 if r["success"] else 3


def row(shape: str, log: str, name: str, r: dict, c_engine: float, sim_s: float) -> str:
    m, ph = r["metrics"], r.get("physics") or {}
    flagged = "; flagged" if any(w.startswith("physics:") for w in r["warnings"]) else ""
    mu = f"{ph['mu_c']:.3f}" if ph.get("mu_c_estimated") else "0.25 (known)"
    return (f"| {shape} | {log} | {name} | {r['status']}{flagged} | {exit_code(r)} | "
            f"{r['G_mm']:.3g} | "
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


THINNED = {"square": 3, "triangle": 157}  # single rows taken out of the clean logs
THINNED_FORMULATIONS = {
    "old reading: every missing sample cuts, physics known": [
        "estimation.time_line.max_dropout_samples=0", "estimation.weights.gap=0",
        "estimation.physics.c=known", "estimation.physics.mu_c=known"],
    "time line, physics known": ["estimation.physics.c=known", "estimation.physics.mu_c=known"],
    "defaults": [],
}


def thinned_problem(shape: str, n: int, out: Path, seed: int = 0) -> Path:
    """The clean engine log of ``shape`` without ``n`` single rows (none adjacent, seeded),
    and a copy of its YAML reading it; returns the YAML."""
    import numpy as np

    from tactile_nlp.data.contact_log import load_csv, save_csv

    src = ROOT / "problems" / f"physics_{shape}.yaml"
    log = load_csv(load_problem(src).log_path())
    rng = np.random.default_rng(seed)
    rows: set[int] = set()
    while len(rows) < n:
        i = int(rng.integers(50, len(log) - 50))
        if not rows & {i - 1, i, i + 1}:
            rows.add(i)
    keep = np.setdiff1d(np.arange(len(log)), sorted(rows))
    out.mkdir(parents=True, exist_ok=True)
    save_csv(log._take(keep), out / f"{shape}_thinned.csv")
    text = src.read_text().replace(f"log: physics/{shape}.csv", f"log: {shape}_thinned.csv")
    (out / f"{shape}_thinned.yaml").write_text(text)
    return out / f"{shape}_thinned.yaml"


def thinned_table(shapes: list[str], out: Path, force: bool) -> None:
    """What one missing row did before the time line was read, and what it does now."""
    print("\nMissing rows: the clean logs with single rows taken out (thinned_problem):\n")
    print("| shape | rows out | formulation | status | exit | G mm | rot RMSE deg | intervals cut "
          "| bridged |")
    print("|---|---:|---|---|---:|---:|---:|---:|---:|")
    for s in shapes:
        if s not in THINNED:
            continue
        path = thinned_problem(s, THINNED[s], out / "thinned")
        for name, ov in THINNED_FORMULATIONS.items():
            tag = name.split(":")[0].replace(", ", "_").replace(" ", "_")
            r = solve(path, ov, out / f"thinned_{s}_{tag}", force)
            tl = r["time_line"]
            print(f"| {s} | {THINNED[s]} | {name} | {r['status']} | {exit_code(r)} | "
                  f"{r['G_mm']:.3g} | "
                  f"{r['metrics']['aligned_rotation_rmse_deg']:.3g} | {tl['intervals_cut']} | "
                  f"{tl['intervals_bridged']} |", flush=True)


WRONG_MU = ("physics_square", "physics_hexagon", "physics_rough_triangle",
            "physics_rough_hexagon")


def wrong_mu_table(out: Path, force: bool) -> None:
    """A believed mu_c 40 % off the engine's 0.25: c alone estimated, or c and mu_c."""
    print("\nA wrong belief about mu_c (the engine's is 0.25; c estimated in every row):\n")
    print("| log | believed mu_c | mu_c | G mm | c est / c uniform | mu_c est | flagged |")
    print("|---|---:|---|---:|---:|---:|---|")
    for stem in WRONG_MU:
        for mu in (0.15, 0.35):
            for how in ("known", "free"):
                ov = [f"estimation.friction_mu_c={mu}", f"estimation.physics.mu_c={how}"]
                r = solve(ROOT / "problems" / f"{stem}.yaml", ov,
                          out / f"wrong_mu_{stem}_{mu}_{how}", force)
                ph = r["physics"]
                flag = "yes" if any(w.startswith("physics:") for w in r["warnings"]) else ""
                what = "estimated" if how == "free" else "believed"
                print(f"| {stem.removeprefix('physics_')} | {mu} | {what} | {r['G_mm']:.3g} | "
                      f"{ph['c_mm'] / ph['c_uniform_mm']:.3f} | {ph['mu_c']:.3f} | {flag} |",
                      flush=True)


OFFSET_METHODS = {
    "offset known (0)": [],
    "offset estimated (physics.probe_offset: free)": ["estimation.physics.probe_offset=free"],
    "radius searched (probe_radius_search)": ["estimation.probe_radius_search.enabled=true"],
}


def offset_table(out: Path, force: bool) -> None:
    """A wrong believed probe radius on the clean square: estimated offset or radius search."""
    print("\nProbe radius (the clean square, true radius 5 mm; defaults otherwise):\n")
    print("| believed radius mm | method | G mm | effective radius mm | c est mm | mu_c est "
          "| solves | time s |")
    print("|---:|---|---:|---:|---:|---:|---:|---:|")
    path = ROOT / "problems" / "physics_square.yaml"
    for radius in (5.0, 5.5, 4.0):
        for name, ov in OFFSET_METHODS.items():
            tag = name.split(" (")[0].replace(" ", "_")
            r = solve(path, [f"estimation.probe_radius={radius}", *ov],
                      out / f"radius_{radius}_{tag}", force)
            ph = r["physics"]
            used = r.get("probe_radius_mm") or radius
            print(f"| {radius} | {name} | {r['G_mm']:.3g} | {used + ph['probe_offset_mm']:.2f} "
                  f"| {ph['c_mm']:.1f} | {ph['mu_c']:.3f} | {len(r['stages']) + 1} | "
                  f"{time_s(r):.1f} |", flush=True)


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
    if "square" in a.shapes:
        simulated_physics(a.out, a.force)
    print("\nEstimates (tactile-nlp solve; aligned pose errors; c and time: all stages):\n")
    print("| shape | log | formulation | status | exit | G mm | pos RMSE mm | rot RMSE deg "
          "| shape err mm | Hausdorff mm | c est / c engine mm | mu_c est | time s "
          "| x simulated |")
    print("|---|---|---|---|---:|---:|---:|---:|---:|---:|---|---|---:|---:|")
    for s in a.shapes:
        for log, stem, names in (("clean", f"physics_{s}", CLEAN_FORMULATIONS),
                                 ("rough", f"physics_rough_{s}", ROUGH_FORMULATIONS)):
            path = ROOT / "problems" / f"{stem}.yaml"
            pb = load_problem(path)
            c_engine = pb.object.pressure_c_scale * float(limit_surface_c(pb.object.vertices()))
            n0 = pb.estimation.control_points
            cases = [(name, FORMULATIONS[name], n0) for name in names]
            cases += [(name, ov, n or n0) for name, ov, n in EXTRA.get(s, [])]
            for name, ov, n in cases:
                tag = name.replace(", ", "_").replace(" ", "_")
                r = solve(path, ov, a.out / f"{stem}_{tag}", a.force)
                print(row(s, log, name, r, c_engine, sim[s, n]), flush=True)
    thinned_table(a.shapes, a.out, a.force)
    if "square" in a.shapes:
        offset_table(a.out, a.force)
    if set(a.shapes) == set(SHAPES):
        wrong_mu_table(a.out, a.force)


if __name__ == "__main__":
    main()
