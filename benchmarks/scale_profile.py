"""Where the time and memory of a large solve go, and what shorter paths would gain
(results/scale_profile.md).

Part 1, the phases (each T in a fresh process, so that its memory is its own): the coarse
stage (build and solve, when the problem has one), the fine stage's data preparation,
symbolic build, nlpsol, and its IPOPT solve split into the derivative evaluations (one per
iterate: ``nlp_grad_f``), the cost and constraint evaluations, and IPOPT's own work (mostly
MUMPS); resident memory after each phase and the peak; the KKT matrix's nonzeros (the
constraint Jacobian and the Gauss-Newton Hessian), and how many of the Jacobian's are the
chain rule through c: the shape columns of the motion rows, which lifting c into one
variable with one constraint would replace by one column.

Part 2, at T = 10,000 (one process, variants interleaved, CPU and wall seconds of the whole
``estimate()``, and their ratio to the T = 400 solve measured alongside): the default; the
fine stage stopped after one stalled iteration instead of three (``acceptable_iter: 1`` in
that stage only); no coarse stage. These are measurements
of paths the pipeline does not take, to say what they would gain, not options it offers.

One BLAS/OpenMP thread (as ``tactile-nlp bench``'s workers).

Usage: ``python benchmarks/scale_profile.py [--T 400 10000 100000] [--repeats 3]
[--out results/scale_profile.md]``
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

# one BLAS/OpenMP thread, as tactile-nlp bench's workers (set before numpy loads OpenBLAS)
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
PROBLEM = ROOT / "problems" / "square.yaml"


def _rss_mb() -> float:
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith("VmRSS"):
                return int(line.split()[1]) / 1024.0
    return float("nan")


def _peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def kkt_counts(nlp: Any) -> dict[str, int]:
    """Nonzeros of jac_g and of the Gauss-Newton Hessian (upper triangle), and those of
    jac_g in the shape columns of the motion rows (the chain rule through c)."""
    jg = nlp.jac_g.sparsity_out(1)
    hess = nlp.hess_lag.sparsity_out(0) if nlp.hess_lag is not None else None
    rows = np.asarray(jg.row())
    cols = np.asarray(jg.get_col())
    motion = np.zeros(jg.size1(), dtype=bool)
    for name in ("K", "L"):
        sl = (nlp.constraint_blocks or {}).get(name)
        if sl is not None:
            motion[sl] = True
    in_shape = cols < nlp.layout.shape_slice.stop
    n_rows = int(motion.sum())
    return {"jac_g": int(jg.nnz()), "hess": int(hess.nnz()) if hess is not None else 0,
            "motion_shape": int(np.sum(motion[rows] & in_shape)),
            "motion_rows": n_rows}


def phases(T: int) -> dict[str, Any]:
    """One solve at T knots (N = 8, hard), phase by phase (runs in this process)."""
    from tactile_nlp.bench.runner import Config
    from tactile_nlp.estimate import pipeline
    from tactile_nlp.estimate.solver import make_solver
    from tactile_nlp.nlp.formulation import prepare_data

    cfg = Config(T, 8, "hard")
    problem = cfg.load(PROBLEM)
    log, truth, _ = pipeline.load_data(problem)
    out: dict[str, Any] = {"T": T, "rss_log_mb": _rss_mb()}
    t0 = time.perf_counter()
    data = prepare_data(log, problem.estimation.subsample, problem.estimation.prediction)
    out["prepare_s"] = time.perf_counter() - t0
    del data
    marks: dict[str, Any] = {}

    def factory(nlp: Any, options: Any) -> Any:
        marks["rss_built_mb"] = _rss_mb()
        marks["kkt"] = kkt_counts(nlp)
        t = time.perf_counter()
        s = make_solver(nlp, options)
        marks["nlpsol_s"] = time.perf_counter() - t
        marks["rss_nlpsol_mb"] = _rss_mb()
        return s

    t0 = time.perf_counter()
    est = pipeline.estimate(problem, log, truth, solver_factory=factory)
    out["estimate_s"] = time.perf_counter() - t0
    st = est.solve.stats
    out.update(marks)
    out.update({
        "coarse_s": sum(s.build_s + s.solve_s for s in est.stages),
        "coarse_iterations": sum(s.iterations for s in est.stages),
        "symbolic_s": est.build_s,
        "solve_s": est.solve.solve_s, "iterations": est.solve.iterations,
        "derivatives_s": st.get("t_wall_nlp_grad_f", 0.0),
        "f_g_s": st.get("t_wall_nlp_f", 0.0) + st.get("t_wall_nlp_g", 0.0),
        "cache_reads_s": st.get("t_wall_nlp_jac_g", 0.0) + st.get("t_wall_nlp_hess_l", 0.0),
        "derivative_calls": st.get("n_call_nlp_grad_f", 0),
        "G_mm": est.metrics["G_mm"], "peak_mb": _peak_mb(), "rss_end_mb": _rss_mb(),
    })
    return out


def what_if(repeats: int) -> list[dict[str, Any]]:
    """T = 10,000: the default, the fine stage with acceptable_iter 1, no coarse stage."""
    from tactile_nlp.bench.runner import Config
    from tactile_nlp.estimate import pipeline
    from tactile_nlp.estimate.stages import with_estimation

    problem = Config(10000, 8, "hard").load(PROBLEM)
    coarse = Config(400, 8, "hard").load(PROBLEM)
    log, truth, _ = pipeline.load_data(problem)
    e = problem.estimation

    def default() -> Any:
        return pipeline.estimate(problem, log, truth)

    def one_stalled() -> Any:  # the coarse stage as the pipeline runs it, then the fine one
        first = pipeline.estimate(coarse, log, truth)
        fine = with_estimation(problem, solver=replace(
            e.solver, ipopt={**e.solver.ipopt, "acceptable_iter": 1}))
        last = pipeline.estimate(fine, log, truth, warm=first)
        last.stages = [first.stage_record("coarse")]
        return last

    def no_coarse() -> Any:
        return pipeline.estimate(with_estimation(problem, continuation=replace(
            e.continuation, enabled=False)), log, truth)

    def reference() -> Any:
        return pipeline.estimate(coarse, log, truth)

    variants = [("T = 400, the reference of the ratios", reference),
                ("default (coarse stage, then the fine one; 3 stalled iterations to stop)",
                 default),
                ("fine stage stopped after 1 stalled iteration", one_stalled),
                ("no coarse stage (from the circle)", no_coarse)]
    rows: dict[str, list[dict[str, Any]]] = {name: [] for name, _ in variants}
    for _ in range(repeats):
        for name, fn in variants:
            c, t = time.process_time(), time.perf_counter()
            est = fn()
            rows[name].append({"wall_s": time.perf_counter() - t, "cpu_s": time.process_time() - c,
                               "iterations": est.total_iterations,
                               "fine_iterations": est.solve.iterations,
                               "G_mm": est.metrics["G_mm"]})
    out = []
    ref = float(np.median([r["wall_s"] for r in rows[variants[0][0]]]))
    ref_cpu = float(np.median([r["cpu_s"] for r in rows[variants[0][0]]]))
    for name, runs in rows.items():
        out.append({"variant": name, "wall_s": float(np.median([r["wall_s"] for r in runs])),
                    "cpu_s": float(np.median([r["cpu_s"] for r in runs])),
                    "iterations": runs[0]["iterations"],
                    "fine_iterations": runs[0]["fine_iterations"], "G_mm": runs[0]["G_mm"],
                    "ratio": float(np.median([r["wall_s"] for r in runs])) / ref,
                    "ratio_cpu": float(np.median([r["cpu_s"] for r in runs])) / ref_cpu})
    return out


def _in_subprocess(T: int) -> dict[str, Any]:
    cmd = [sys.executable, str(Path(__file__).resolve()), "--phases", str(T)]
    res = subprocess.run(cmd, capture_output=True, text=True, check=True)
    return json.loads(res.stdout.strip().splitlines()[-1])


def markdown(rows: list[dict[str, Any]], ifs: list[dict[str, Any]], cmd: str,
             load: tuple[float, float]) -> str:
    lines = ["# Where the time and memory of a large solve go", "",
             f"Command: `{cmd}`", "",
             f"Square, noiseless, N = 8, hard, mode PS; T = 100,000 is the same push sampled "
             f"ten times as often (as in `tactile-nlp bench`). Wall seconds; load average "
             f"{load[0]:.2f} at the start, {load[1]:.2f} at the end (2 cores, shared: "
             "compare within a column, not across runs).", "",
             "| T | coarse stage s (it) | prepare data s | symbolic build s | nlpsol s "
             "| derivatives s (calls) | f, g s | IPOPT + MUMPS s | solve s (it) | total s "
             "| G mm |",
             "|---:|---|---:|---:|---:|---|---:|---:|---|---:|---:|"]
    for r in rows:
        ipopt_own = r["solve_s"] - r["derivatives_s"] - r["f_g_s"] - r["cache_reads_s"]
        total = r["coarse_s"] + r["symbolic_s"] + r["nlpsol_s"] + r["solve_s"]
        lines.append(
            f"| {r['T']:,} | {r['coarse_s']:.2f} ({r['coarse_iterations']}) | "
            f"{r['prepare_s']:.2f} | {r['symbolic_s']:.2f} | {r['nlpsol_s']:.2f} | "
            f"{r['derivatives_s']:.2f} ({r['derivative_calls']}) | {r['f_g_s']:.2f} | "
            f"{ipopt_own:.2f} | {r['solve_s']:.2f} ({r['iterations']}) | {total:.2f} | "
            f"{r['G_mm']:.4f} |")
    lines += ["", "Memory (MB, resident) and the KKT matrix:", "",
              "| T | log loaded | NLP built | nlpsol made | after the solve | peak "
              "| jac_g nnz | Hessian nnz | jac_g nnz through c (motion rows x shape) "
              "| KKT nnz removed by lifting c |",
              "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        k = r["kkt"]
        removed = k["motion_shape"] - k["motion_rows"]  # one c column left per motion row
        lines.append(
            f"| {r['T']:,} | {r['rss_log_mb']:.0f} | {r['rss_built_mb']:.0f} | "
            f"{r['rss_nlpsol_mb']:.0f} | {r['rss_end_mb']:.0f} | {r['peak_mb']:.0f} | "
            f"{k['jac_g']:,} | {k['hess']:,} | {k['motion_shape']:,} | "
            f"{removed / (k['jac_g'] + k['hess']):.0%} |")
    lines += ["", "What shorter paths would gain at T = 10,000 (medians of the repeats, "
              "one process, interleaved):", "",
              "| variant | wall s | CPU s | / T = 400 (wall, CPU) | iterations (last stage) "
              "| G mm |",
              "|---|---:|---:|---|---|---:|"]
    for v in ifs:
        lines.append(f"| {v['variant']} | {v['wall_s']:.2f} | {v['cpu_s']:.2f} | "
                     f"{v['ratio']:.1f}x, {v['ratio_cpu']:.1f}x | "
                     f"{v['iterations']} ({v['fine_iterations']}) | {v['G_mm']:.4f} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--T", type=int, nargs="+", default=[400, 10000, 100000])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--out", type=Path, default=ROOT / "results" / "scale_profile.md")
    ap.add_argument("--phases", type=int, help=argparse.SUPPRESS)  # the worker
    args = ap.parse_args(argv)
    if args.phases:
        print(json.dumps(phases(args.phases)))
        return 0
    from tactile_nlp.base.fileio import write_text_atomic

    load0 = os.getloadavg()[0]
    rows = [_in_subprocess(t) for t in args.T]
    ifs = what_if(args.repeats) if args.repeats > 0 else []
    cmd = (f"python benchmarks/scale_profile.py --T {' '.join(map(str, args.T))} "
           f"--repeats {args.repeats}")
    text = markdown(rows, ifs, cmd, (load0, os.getloadavg()[0]))
    print(text)
    write_text_atomic(args.out, text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
