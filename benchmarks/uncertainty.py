"""Calibration of the posterior covariance (issue 15): do the 1- and 2-sigma intervals of
``tactile_nlp.posterior.uncertainty`` hold the truth as often as they claim?

Simulated: the square of problems/square.yaml (T = 400, N = 8, hard motion, the paper's
guess), over --seeds seeds per scenario: contact noise 0.5, 1 and 2 mm; motion noise 10 %
(alone and with 1 mm contact noise); and the contact-noise levels again with c free
(``limit_surface: staged``). Each solve gets two covariances: ``data`` (the default: every
noise level from the residuals; the motion model's process noise, which the residuals
cannot tell, none) and ``given`` (``estimation.uncertainty.noise`` set to the simulator's
contact_mm and motion_pct). Physics-engine logs: problems/physics_<shape>.yaml, each once,
with c from the shape and with c staged, ``data`` and with the model's mismatch taken as
process noise (``noise.motion_pct`` 1, 3, 10 %); the rough engine logs are left out (this
study was set up before the estimator read the time line; they no longer diverge, see
results/physics.md, but are not calibrated here).

Quantities, compared in the estimate's gauge (the truth's object frame turned by theta_0
true - theta_0 guessed, which uses no data: ``uncertainty.truth_in_gauge``): the pose x, y
(every knot) and theta (every knot but the first, which the gauge fixes); each control
point's offset from the true outline along the outline normal (``uncertainty.normal_errors``:
the tangential position of a point on a straight edge is not identified and not compared;
a point at a corner is compared with the true vertex), edge points and corner points apart;
c where it is free. Coverage = the fraction of |error| / std below 1 and 2, pooled over
knots (or points) and seeds; nominal 68.3 % and 95.4 %. ``k95``: the factor the standard
deviations would need for 95.4 % inside 2 sigma.

Usage: ``python benchmarks/uncertainty.py [--seeds 50] [--jobs 2] [--out
results/uncertainty.md] [--no-physics] [--scenarios NAME ...] [--cache FILE]``;
``--figures-only`` writes the README's figures (results/uncertainty_*.png) instead.
"""

from __future__ import annotations

import argparse
import os
import pickle
import platform
import subprocess
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SQUARE = ROOT / "problems" / "square.yaml"
# the clean engine logs; the rough ones (physics_rough_*.yaml) need the time line, which
# the estimator does not use yet: it diverges on them (README, Physics-engine check)
PHYSICS = sorted(p for p in (ROOT / "problems").glob("physics_*.yaml")
                 if not p.stem.startswith("physics_rough"))
PHYSICS_MOTION_PCT = (1.0, 3.0, 10.0)  # model mismatch taken as process noise

# name -> (overrides, the simulator's noise for the ``given`` covariance)
SCENARIOS: dict[str, tuple[list[str], dict[str, float]]] = {
    "contact 0.5 mm": (["data.simulate.noise.contact_mm=0.5"], {"contact_mm": 0.5}),
    "contact 1 mm": (["data.simulate.noise.contact_mm=1.0"], {"contact_mm": 1.0}),
    "contact 2 mm": (["data.simulate.noise.contact_mm=2.0"], {"contact_mm": 2.0}),
    "motion 10 %": (["data.simulate.noise.motion_pct=10"],
                    {"contact_mm": 0.0, "motion_pct": 10.0}),
    "contact 1 mm + motion 10 %": (
        ["data.simulate.noise.contact_mm=1.0", "data.simulate.noise.motion_pct=10"],
        {"contact_mm": 1.0, "motion_pct": 10.0}),
    "contact 0.5 mm, c free": (["data.simulate.noise.contact_mm=0.5",
                                "estimation.limit_surface=staged"], {"contact_mm": 0.5}),
    "contact 1 mm, c free": (["data.simulate.noise.contact_mm=1.0",
                              "estimation.limit_surface=staged"], {"contact_mm": 1.0}),
    "contact 2 mm, c free": (["data.simulate.noise.contact_mm=2.0",
                              "estimation.limit_surface=staged"], {"contact_mm": 2.0}),
}
QUANTITIES = ("x", "y", "theta", "edge point", "corner point", "c")
PLAIN_NOTE = ("These are the plain covariance's (``estimation.uncertainty.method: plain``, "
              "what ``uncertainty.posterior`` computes by default). The pipeline's default, "
              "the robust covariance, is measured against it on the simulator, the default "
              "job, the engine logs and the real pushes in results/uncertainty_robust.md "
              "(``python benchmarks/uncertainty_robust.py``).")


def z_scores(res, truth, post) -> dict[str, np.ndarray]:
    """|error| / std of each quantity of one solve."""
    from tactile_nlp.posterior import uncertainty as U

    tp = U.truth_in_gauge(truth.poses[res.knots], res.poses)
    err = res.poses - tp
    std = np.sqrt(np.diagonal(post.pose_cov(), axis1=1, axis2=2))
    out = {"x": err[:, 0] / std[:, 0], "y": err[:, 1] / std[:, 1],
           "theta": err[1:, 2] / std[1:, 2]}
    outline = U.shape_in_gauge(truth.vertices, truth.poses[res.knots], res.poses)
    ne, nrm = U.normal_errors(res.shape, outline)
    sd = np.sqrt(np.einsum("ni,nij,nj->n", nrm, post.shape_cov(), nrm))
    corner = np.min(np.linalg.norm(res.shape[:, None] - outline[None], axis=2), axis=1) < 3.0
    out["edge point"], out["corner point"] = (ne / sd)[~corner], (ne / sd)[corner]
    signed = {"corner offset": (ne[corner], sd[corner]),
              "last theta": (err[-1:, 2], std[-1:, 2])}
    lay = res.nlp.layout
    if lay.free_c:
        c_true = res.metrics.get("c_true_mm")
        if c_true is not None:
            sc = np.sqrt(post.covariance([lay.global_index("c")])[0, 0])
            out["c"] = np.array([(res.c - c_true) / sc])
    return {k: np.abs(v) for k, v in out.items()}, signed


def solve_case(args: tuple[str, list[str], dict[str, dict[str, float]]]) -> dict:
    """One solve and its covariances (name -> ``estimation.uncertainty.noise`` keys; the
    first is ``data``): z-scores by variant and quantity, timings."""
    import warnings

    from tactile_nlp.config.estimation_settings import SensorNoiseSpec
    from tactile_nlp.config.problem import load_problem
    from tactile_nlp.estimate.pipeline import estimate, load_data
    from tactile_nlp.posterior import uncertainty as U

    path, overrides, variants = args
    problem = load_problem(path, overrides + ["estimation.uncertainty.enabled=false"])
    log, truth, _ = load_data(problem)
    res = estimate(problem, log, truth)
    # the true c: the simulator's (or, for an engine log, its measured) pressure scale
    res.metrics["c_true_mm"] = (problem.object.pressure_c_scale
                                * res.metrics["c_true_uniform_mm"])
    specs = {name: SensorNoiseSpec(**keys) for name, keys in variants.items()}
    out = {"status": res.solve.status, "success": res.solve.success, "G": res.metrics["G_mm"],
           "solve_s": res.total_solve_s}
    for name, spec in specs.items():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                post = U.posterior(res.nlp, res.solve.x, res.p, res.lbx, res.ubx, spec)
            except ValueError as e:
                out[name] = {"error": str(e)}
                continue
        z, signed = z_scores(res, truth, post)
        out[name] = {"z": z, "signed": signed, "time_s": post.time_s,
                     "stationarity": post.stationarity_sigma,
                     "residual_std": {g: float(np.sqrt(v / post.weights[g]))
                                      for g, v in post.components.items()}}
    return out


def coverage(runs: list[dict], variant: str) -> dict[str, tuple[float, float, float, int]]:
    """Per quantity: (fraction within 1 sigma, within 2 sigma, k95, number of values)."""
    out = {}
    for q in QUANTITIES:
        z = [r[variant]["z"][q] for r in runs if variant in r and "z" in r[variant]
             and q in r[variant]["z"]]
        z = np.concatenate(z) if z else np.zeros(0)
        if len(z) == 0:
            continue
        out[q] = (float(np.mean(z < 1)), float(np.mean(z < 2)),
                  float(np.quantile(z, 0.9545) / 2), len(z))
    return out


def _pct(v: float) -> str:
    return f"{100 * v:.1f}"


def _table(rows: list[tuple[str, str, dict]]) -> list[str]:
    head = "| case | covariance | " + " | ".join(f"{q} 1σ / 2σ (k95)" for q in QUANTITIES) + " |"
    lines = [head, "|---|---|" + "---:|" * len(QUANTITIES)]
    for case, variant, cov in rows:
        cells = []
        for q in QUANTITIES:
            if q in cov:
                a, b, k, _ = cov[q]
                cells.append(f"{_pct(a)} / **{_pct(b)}** ({k:.2f})")
            else:
                cells.append("-")
        lines.append(f"| {case} | {variant} | " + " | ".join(cells) + " |")
    return lines


# the square's log cut after 1,200 steps: bottom and right side seen, the left never
PARTIAL = ["data.simulate.steps=1200", "estimation.subsample=10",
           "estimation.initial_guess.kind=truth+noise", "data.simulate.noise.contact_mm=0.5"]


def figures(out_dir: Path) -> list[Path]:
    """The README's figures: the partial log's estimate with its 2-sigma band (seen sides
    thin, unseen wide) and the full log's pose errors with their bands (contact 1 mm)."""
    import shutil
    import tempfile

    from tactile_nlp.cli import main as cli

    written = []
    with tempfile.TemporaryDirectory() as tmp:
        for name, overrides, files in (
                ("partial", PARTIAL, {"estimate.png": "uncertainty_partial.png"}),
                ("full", ["data.simulate.noise.contact_mm=1.0"],
                 {"poses.png": "uncertainty_poses.png",
                  "estimate.png": "uncertainty_estimate.png"})):
            args = ["solve", str(SQUARE), "--out", f"{tmp}/{name}"]
            for o in overrides:
                args += ["--set", o]
            if cli(args) != 0:
                raise RuntimeError(f"the {name} solve failed")
            for src, dst in files.items():
                out_dir.mkdir(parents=True, exist_ok=True)
                shutil.copyfile(f"{tmp}/{name}/{src}", out_dir / dst)
                written.append(out_dir / dst)
    return written


def _git() -> str:
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, text=True,
                              capture_output=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=50)
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--out", type=Path, default=ROOT / "results" / "uncertainty.md")
    ap.add_argument("--scenarios", nargs="*", default=list(SCENARIOS))
    ap.add_argument("--no-physics", action="store_true")
    ap.add_argument("--figures-only", action="store_true",
                    help="only the README's figures (results/uncertainty_*.png)")
    ap.add_argument("--cache", type=Path, default=None,
                    help="pickle of the solves: written after solving, read instead of "
                    "solving if it exists (to redo the tables)")
    a = ap.parse_args(argv)
    if a.figures_only:
        for f in figures(a.out.parent):
            print(f)
        return 0
    t0 = time.perf_counter()
    jobs = [(name, (str(SQUARE), SCENARIOS[name][0] + [f"data.simulate.seed={s}"],
                    {"data": {}, "given": SCENARIOS[name][1]}))
            for name in a.scenarios for s in range(a.seeds)]
    if not a.no_physics:
        variants = {"data": {}, **{f"motion {m:g} %": {"motion_pct": m}
                                   for m in PHYSICS_MOTION_PCT}}
        for path in PHYSICS:
            for c in ("shape", "staged"):
                jobs.append((f"{path.stem}, c {c}",
                             (str(path), [f"estimation.limit_surface={c}"], variants)))
    a.code = _git()  # the code the solves ran (read before them)
    if a.cache is not None and a.cache.exists():
        jobs, results, wall, *code = pickle.loads(a.cache.read_bytes())
        a.code = code[0] if code else "unknown"
    else:
        with ProcessPoolExecutor(max_workers=a.jobs) as pool:
            results = list(pool.map(solve_case, [j for _, j in jobs], chunksize=1))
        wall = time.perf_counter() - t0
        if a.cache is not None:
            a.cache.write_bytes(pickle.dumps((jobs, results, wall, a.code)))
    by_case: dict[str, list[dict]] = {}
    for (name, _), r in zip(jobs, results):
        by_case.setdefault(name, []).append(r)
        print(f"{name}: {r['status']} G = {r['G']:.3f} mm", file=sys.stderr)
    write_report(a, by_case, wall)
    print(a.out)
    return 0


def write_report(a: argparse.Namespace, by_case: dict[str, list[dict]], wall: float) -> None:
    sim = [(c, v, coverage(by_case[c], v)) for c in a.scenarios if c in by_case
           for v in ("data", "given")]
    phys = [(c, v, coverage(runs, v)) for c, runs in by_case.items() if c not in SCENARIOS
            for v in runs[0] if isinstance(runs[0][v], dict) and "z" in runs[0][v]]
    stat = {kind: [r[v]["stationarity"] for c, runs in by_case.items()
                   if (c in SCENARIOS) == (kind == "simulated") for r in runs
                   for v in r if isinstance(r[v], dict) and "z" in r[v]]
            for kind in ("simulated", "engine")}
    times = [(r["data"]["time_s"], r["solve_s"]) for c in a.scenarios
             for r in by_case.get(c, []) if "z" in r.get("data", {})]
    failed = {c: sum(not r["success"] for r in runs) for c, runs in by_case.items()}
    errors = {c: sum("error" in r.get("data", {}) for r in runs) for c, runs in by_case.items()}
    lines = [
        "# Calibration of the posterior covariance",
        "",
        f"Command: `python benchmarks/uncertainty.py --seeds {a.seeds} --jobs {a.jobs}` "
        f"({wall / 60:.0f} min on a shared {os.cpu_count()}-core machine, Python "
        f"{platform.python_version()}, code at {a.code}). Every number below comes from it.",
        "",
        PLAIN_NOTE,
        "",
        __doc__.split("\n\n", 1)[1].split("Usage:")[0].strip(),
        "",
        "## Simulated square",
        "",
        f"{a.seeds} seeds a case; cells: % within 1 sigma / **% within 2 sigma** (k95).",
        "",
        *_table(sim),
        "",
        "Solves that did not converge (their last iterate is kept): "
        + ", ".join(f"{c}: {n}" for c, n in failed.items() if n) if any(failed.values())
        else "Every solve converged.",
        "",
    ]
    if any(errors.values()):
        lines += ["Covariance not computed (singular information): "
                  + ", ".join(f"{c}: {n}" for c, n in errors.items() if n), ""]
    lines += ["Bias or spread? Mean signed error and its spread over the seeds against the "
              "mean predicted std (``data``): corner points' offset along the outline normal "
              "(mm, positive outside), theta at the last knot (rad).", "",
              "| case | corner offset mean | spread | predicted std | last theta mean | spread "
              "| predicted std |", "|---|---:|---:|---:|---:|---:|---:|"]
    for c in a.scenarios:
        runs = [r["data"]["signed"] for r in by_case.get(c, []) if "z" in r.get("data", {})]
        if not runs:
            continue
        cells = []
        for key in ("corner offset", "last theta"):
            e = np.concatenate([r[key][0] for r in runs])
            sd = np.concatenate([r[key][1] for r in runs])
            cells += [f"{e.mean():+.4f}", f"{e.std():.4f}", f"{sd.mean():.4f}"]
        lines.append(f"| {c} | " + " | ".join(cells) + " |")
    lines.append("")
    if phys:
        lines += ["## Physics-engine logs (MuJoCo, where the model is wrong)", "",
                  "One log each (the clean ones, problems/physics_<shape>.yaml); ``data``: "
                  "the default covariance; ``motion P %``: ``noise.motion_pct: P``, the "
                  "model's mismatch with the engine taken as process noise. G in mm.", "",
                  *_table([(f"{c} (G {by_case[c][0]['G']:.2f})", v, cov)
                           for c, v, cov in phys]), ""]
    if any(stat.values()):
        lines += ["## At the optimum?", "",
                  "The stall termination (solver.STALL_TERMINATION) stops near the optimum; "
                  "the Gauss-Newton step left there, in posterior standard deviations "
                  "(stationarity_sigma):", ""]
        lines += [f"- {kind} logs: median {np.median(v):.3f}, 95th percentile "
                  f"{np.quantile(v, 0.95):.3f}, max {np.max(v):.3f} ({len(v)} covariances)"
                  for kind, v in stat.items() if v]
        lines.append("")
    if times:
        t = np.array(times)
        med = np.median(t, axis=0)
        lines += [f"Covariance time (``data``, first call in a worker included): median "
                  f"{med[0]:.3f} s against a median IPOPT time of {med[1]:.3f} s (ratio "
                  f"{med[0] / med[1]:.2f}); results/uncertainty_cost.md measures the cost.", ""]
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    sys.exit(main())
