"""The probe's path as free space: the estimate with and without the free-space term F.

For each problem below, the same solve (``tactile_nlp.estimate.pipeline.estimate``, mode PS) with
``estimation.weights.F`` 0 (the term off) and 10 (the default), and, on the physics-engine
logs, with the convexity term V 10 instead: G, shape error, Hausdorff distance, pose RMSE,
c, the deepest probe sample inside the probe radius of the estimated outline (at the pose
interpolated as the term does, no margin), iterations, build + solve time. Pose errors
after the best constant frame offset (the gauge of mode PS is the estimated shape's).

- problems/physics_<shape>.yaml (MuJoCo logs, results/physics.md), c estimated
  (``limit_surface: staged``): the triangle's control point past a sharp corner (G 9.6 mm
  without F); the ellipse also at N = 16 (its problem file has N = 32);
- problems/<shape>.yaml (our simulator, noise-free): what the term costs where it has
  nothing to fix.

Writes ``--out`` (default results/free_space.md). Usage: ``python benchmarks/free_space.py
[--out FILE] [--quick]`` (``--quick``: no N = 16 ellipse). Units: mm, rad (tables: degrees
where named).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from tactile_nlp.config.problem import load_problem
from tactile_nlp.estimate import pipeline
from tactile_nlp.nlp.free_space import probe_samples
from tactile_nlp.nlp.functions import free_space_function

ROOT = Path(__file__).resolve().parents[1]
VARIANTS = (("F 0 (off)", ["estimation.weights.F=0"]), ("F 10 (default)", []),
            ("F 0, V 10", ["estimation.weights.F=0", "estimation.weights.V=10"]))
CASES = (
    ("physics_square", ["estimation.limit_surface=staged"], 3),
    ("physics_triangle", ["estimation.limit_surface=staged"], 3),
    ("physics_hexagon", ["estimation.limit_surface=staged"], 3),
    ("physics_ellipse", ["estimation.limit_surface=staged"], 3),
    ("physics_ellipse", ["estimation.limit_surface=staged", "estimation.control_points=16"], 2),
    ("square", [], 2),
    ("triangle", [], 2),
    ("hexagon", [], 2),
    ("ellipse", [], 2),
)


def deepest(est: pipeline.Estimate, log: object, radius: float) -> float:
    """mm: the largest (radius - distance) over the probe samples, 0 if none is inside."""
    d = est.data
    s = probe_samples(log.probe, log.normal, d.knots, d.steps.shape[1], d.motion_intervals,
                      radius)
    f = free_space_function(len(est.shape), s.shape[1], "weighted")
    rows = [np.asarray(f(est.poses[j], est.poses[j + 1], est.shape, s[j].ravel(), 0.3))
            for j in range(len(s))]
    return float(np.max(rows)) if rows else 0.0


def run(name: str, overrides: list[str]) -> dict:
    problem = load_problem(ROOT / "problems" / f"{name}.yaml", overrides)
    log, truth, _ = pipeline.load_data(problem)
    t0 = time.perf_counter()
    est = pipeline.estimate(problem, log, truth)
    wall = time.perf_counter() - t0
    m = est.metrics
    return {"status": est.solve.status, "success": est.solve.success, "G": m["G_mm"],
            "shape": m["shape_error_mm"], "hausdorff": m["hausdorff_mm"],
            "tr": m["aligned_translation_rmse_mm"], "rot": m["aligned_rotation_rmse_deg"],
            "c": est.c,
            "c_true": m["c_true_uniform_mm"] * problem.object.pressure_c_scale,
            "inside": deepest(est, log, problem.estimator_probe_radius()),
            "it": est.total_iterations, "s": est.total_build_s + est.total_solve_s,
            "wall": wall, "N": len(est.shape)}


def table(rows: list[tuple[str, str, dict]]) -> list[str]:
    out = ["| log | N | variant | status | G (mm) | shape error (mm) | Hausdorff (mm) "
           "| pos RMSE, aligned (mm) | rot RMSE, aligned (deg) | c est / c true (mm) "
           "| deepest probe sample "
           "inside the radius (mm) | iterations | build + solve (s) |",
           "|---|---:|---|---|---:|---:|---:|---:|---:|---|---:|---:|---:|"]
    for name, label, r in rows:
        out.append(f"| {name} | {r['N']} | {label} | {r['status']} | {r['G']:.3g} "
                   f"| {r['shape']:.3g} | {r['hausdorff']:.3g} | {r['tr']:.3g} | {r['rot']:.3g} "
                   f"| {r['c']:.1f} / {r['c_true']:.1f} | {r['inside']:.2f} | {r['it']} "
                   f"| {r['s']:.2f} |")
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=ROOT / "results" / "free_space.md")
    parser.add_argument("--quick", action="store_true", help="no N = 16 ellipse")
    args = parser.parse_args(argv)
    t0 = time.perf_counter()
    rows = []
    for name, overrides, n_variants in CASES:
        if args.quick and "estimation.control_points=16" in overrides:
            continue
        for label, extra in VARIANTS[:n_variants]:
            r = run(name, [*overrides, *extra])
            rows.append((name, label, r))
            print(f"{name} {label}: G {r['G']:.3g} mm, {r['s']:.1f} s", file=sys.stderr,
                  flush=True)
    command = "python benchmarks/free_space.py" + "".join(f" {a}" for a in (argv or []))
    text = "\n".join([
        "# The probe's path as free space (the term F)",
        "",
        f"Command: `{command}` ({(time.perf_counter() - t0) / 60:.0f} min, one process, a "
        "loaded 2-core machine: compare times within a row pair). Method: the docstring of "
        "benchmarks/free_space.py. Physics-engine logs with c estimated (`limit_surface: "
        "staged`); our simulator's logs with the defaults.",
        "",
        *table(rows),
        "",
    ])
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text, encoding="utf-8")
    print(args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
