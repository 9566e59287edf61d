"""Solve every data set of the uncertainty studies once and keep each solve's signed pose
errors and robust pose variances (one pickle per solve, resumable): the input of
benchmarks/uncertainty_bias.py (where the simulator's theta misses) and
benchmarks/uncertainty_calibrated.py (a model-error level calibrated on logs with reference
poses, checked on held-out logs).

Data sets as in benchmarks/uncertainty_robust.py: ``simulated`` (problems/square.yaml,
contact noise 0.5, 1, 2 mm, --seeds seeds each), ``default job``, ``engine clean`` /
``engine rough`` (problems/physics*.yaml, and with --engine-dir DIR those in DIR),
``real pushes`` (the first --pushes pushes of each
shape of the shared MIT subset, imported truth-free as ``tactile-nlp import mit-push`` does).
Each solve with the defaults and ``estimation.uncertainty.enabled=false``; then the plain and
the robust (default) covariance of the same solution. The truth is read for evaluation only.

Usage: ``python benchmarks/uncertainty_collect.py [--seeds 10] [--pushes 100] [--jobs 2]
[--only SETS] [--engine-dir DIR] [--cache out/ucal]``.
"""

from __future__ import annotations

import argparse
import pickle
import sys
import time
import warnings
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from uncertainty_robust import import_pushes  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def jobs_of(a: argparse.Namespace) -> list[tuple[str, str, str, list[str]]]:
    """(data set, name, problem file, overrides) of every solve."""
    sq = str(ROOT / "problems" / "square.yaml")
    jobs = [("simulated", f"sim_{c}_{s}", sq, [f"data.simulate.noise.contact_mm={c}",
                                               f"data.simulate.seed={s}"])
            for s in range(a.seeds) for c in (0.5, 1.0, 2.0)]
    jobs.append(("default job", "default_job", sq, []))
    engine = sorted((ROOT / "problems").glob("physics_*.yaml"))
    if a.engine_dir:  # more engine logs (benchmarks/physics_logs.py --problems-dir DIR ...)
        engine += sorted(Path(a.engine_dir).glob("physics_*.yaml"))
    for p in engine:
        jobs.append(("engine rough" if "rough" in p.stem else "engine clean", p.stem, str(p),
                     []))
    if a.pushes:
        jobs += [("real pushes", p.parent.name, str(p), []) for p in import_pushes(a)]
    if a.only:
        jobs = [j for j in jobs if j[0] in a.only.split(",") or j[1] in a.only.split(",")]
    return jobs


def solve_case(job: tuple) -> dict:
    """One solve; per knot the signed pose error (truth in the estimate's gauge) and the
    plain and robust pose variances; per control point the signed normal offset, its plain
    and robust variance along the normal and whether it is a corner point."""
    from tactile_nlp.config.problem import load_problem
    from tactile_nlp.estimate.pipeline import estimate, load_data
    from tactile_nlp.posterior import uncertainty as U

    kind, name, path, overrides = job
    problem = load_problem(path, overrides + ["estimation.uncertainty.enabled=false"])
    log, truth, _ = load_data(problem)
    t0 = time.perf_counter()
    res = estimate(problem, log, truth)
    out = {"kind": kind, "name": name, "path": path, "overrides": overrides,
           "solve_s": time.perf_counter() - t0, "success": bool(res.solve.success),
           "knots": np.asarray(res.knots), "real": kind.startswith("real pushes")}
    tp = truth.poses[res.knots]
    if not out["real"]:  # a real push's first pose is held: no gauge
        tp = U.truth_in_gauge(tp, res.poses)
    out["err"] = res.poses - tp
    out["est_poses"], out["est_shape"] = np.array(res.poses), np.array(res.shape)
    for method in ("plain", "robust"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                post = U.posterior(res.nlp, res.solve.x, res.p, res.lbx, res.ubx, None,
                                   method)
            except ValueError as e:
                out[method] = {"error": str(e)}
                continue
        rec = {"var": np.diagonal(post.pose_cov(), axis1=1, axis2=2).copy(),
               "block": post.block_knots, "estimator": post.estimator,
               "drift": None if post.motion_drift is None else np.array(post.motion_drift),
               "motion_pct": 100 * post.noise.motion_frac,
               "residual_D_mm": (float(np.sqrt(post.components["D"] / post.weights["D"]))
                                 if post.weights.get("D", 0) > 0 else None)}
        if not out["real"] and truth.vertices is not None:
            outline = U.shape_in_gauge(truth.vertices, truth.poses[res.knots], res.poses)
            ne, nrm = U.normal_errors(res.shape, outline)
            rec["point_var"] = np.einsum("ni,nij,nj->n", nrm, post.shape_cov(), nrm)
            out["point_err"] = ne
            out["corner"] = np.min(np.linalg.norm(res.shape[:, None] - outline[None], axis=2),
                                   axis=1) < 3.0
        out[method] = rec
    return out


def run(job: tuple, cache: Path) -> str:
    f = cache / f"{job[1]}.pkl"
    if not f.exists():
        r = solve_case(job)
        tmp = f.with_suffix(".partial")
        tmp.write_bytes(pickle.dumps(r))
        tmp.replace(f)
    return job[1]


def map_jobs(fn: Callable[[Any], Any], jobs: list, workers: int = 1) -> list:
    """``fn`` of every job, in order: in a pool of ``workers`` processes (one job a task),
    or in this process where ``workers`` is 1 (a failing job's traceback is then its own)."""
    if workers > 1:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            return list(pool.map(fn, jobs, chunksize=1))
    return [fn(j) for j in jobs]


def load(cache: Path, kind: str | None = None) -> list[dict]:
    """The cached solves (of one data set)."""
    out = [pickle.loads(f.read_bytes()) for f in sorted(cache.glob("*.pkl"))]
    return [r for r in out if kind is None or r["kind"] == kind]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--pushes", type=int, default=100)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--only", default="")
    ap.add_argument("--engine-dir", default="",
                    help="also the engine logs physics_*.yaml in this folder (made by "
                    "benchmarks/physics_logs.py and physics_rough.py with --problems-dir)")
    ap.add_argument("--work", type=Path, default=ROOT / "out" / "uncertainty_robust")
    ap.add_argument("--cache", type=Path, default=ROOT / "out" / "ucal")
    a = ap.parse_args(argv)
    a.cache.mkdir(parents=True, exist_ok=True)
    jobs = jobs_of(a)
    with ProcessPoolExecutor(max_workers=a.jobs) as pool:
        for name in pool.map(run, jobs, [a.cache] * len(jobs), chunksize=1):
            print(name, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
