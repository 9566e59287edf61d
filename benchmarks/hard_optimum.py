"""Why the hard formulation stops at G = 0.040 mm on the noise-free square, and what a stiff
penalty does instead (the equal-G race of issue 6; results/hard_optimum.md).

The trf peer with the motion weights K, L multiplied by 1e4 or more reaches a smaller G
than IPOPT with the motion model as hard constraints (results/benchmarks.md). This script
asks whether IPOPT stops early or whether the exactly constrained problem has its optimum
there. Each row is one ``estimate()`` of problems/square.yaml (T = 400, N = 8) and reports
G and, at the row's solution, the hard NLP's cost f (D + G + S terms) and max |g| (the
motion constraints, mm and rad):

- the hard default (the stall stop of ``solver.STALL_TERMINATION``);
- the hard NLP with the stall stop off (``acceptable_iter`` 1000, 150 iterations);
- the hard NLP with the constraints' curvature in the Hessian (Gauss-Newton for the cost
  plus CasADi's exact Hessian of lam_g' g);
- the soft cost with K, L x 1e4 and x 1e5 from the paper's guess, and the hard NLP started
  from the x 1e5 solution;
- the true poses and shape themselves (the model's mismatch: the discretised motion
  model does not reproduce the simulator exactly).

Usage: ``python benchmarks/hard_optimum.py [--out results/hard_optimum.md]``
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from tactile_nlp.config.problem import load_problem
from tactile_nlp.estimate import pipeline
from tactile_nlp.estimate.initial_guess import resample_polygon
from tactile_nlp.estimate.metrics import G_metric
from tactile_nlp.nlp.formulation import build, pack_parameters

ROOT = Path(__file__).resolve().parents[1]
PROBLEM = ROOT / "problems" / "square.yaml"


def hard_measures(problem: Any, est: Any, shape: np.ndarray, poses: np.ndarray) -> tuple:
    """(f, max |g| linear, max |g| angular) of the hard NLP at (shape, poses)."""
    hard = pipeline.with_estimation(problem, motion="hard")
    nlp = build(pipeline.structure_for(hard, len(shape), est.data))
    lay = nlp.layout
    p = pack_parameters(lay, est.data, hard.estimation, hard.estimator_mu_c())
    x = lay.pack_x(shape, poses)
    fg = ca.Function("fg", [nlp.x, nlp.p], [nlp.f, nlp.g])
    f, g = (np.asarray(v).ravel() for v in fg(x, p))
    lin, ang = g[nlp.constraint_blocks["K"]], g[nlp.constraint_blocks["L"]]
    return float(f[0]), float(np.max(np.abs(lin))), float(np.max(np.abs(ang)))


def with_constraint_curvature(structure: Any) -> Any:
    """The NLP with hess_lag = Gauss-Newton of the cost + the exact Hessian of lam_g' g."""
    nlp = build(structure)
    if nlp.hess_lag is None:
        return nlp
    lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", nlp.g.shape[0])
    J = nlp.residual_jacobian
    H = ca.triu(2 * lam_f * ca.mtimes(J.T, J) + ca.hessian(ca.dot(lam_g, nlp.g), nlp.x)[0])
    nlp.hess_lag = ca.Function("nlp_hess_l", [nlp.x, nlp.p, lam_f, lam_g], [H],
                               ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"])
    return nlp


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", type=Path, default=ROOT / "results" / "hard_optimum.md")
    args = ap.parse_args(argv)

    base = load_problem(PROBLEM)
    log, truth, _ = pipeline.load_data(base)
    w = base.estimation.weights

    def stiff(m: float) -> list[str]:
        return ["estimation.motion=soft", f"estimation.weights.K={w.K * m:g}",
                f"estimation.weights.L={w.L * m:g}"]

    rows: list[tuple[str, Any, float]] = []

    def run(label: str, over: list[str], warm: Any = None, builder: Any = None) -> Any:
        problem = load_problem(PROBLEM, over)
        saved = pipeline.build
        if builder is not None:
            pipeline.build = builder
        try:
            t0 = time.perf_counter()
            est = pipeline.estimate(problem, log, truth, warm=warm)
            seconds = time.perf_counter() - t0
        finally:
            pipeline.build = saved
        rows.append((label, est, seconds))
        print(f"{label}: G {est.metrics['G_mm']:.4f} mm, {est.total_iterations} it, "
              f"{seconds:.2f} s", flush=True)
        return est

    run("hard (default)", [])
    run("hard, stall stop off (150 iterations)",
        ["estimation.solver.ipopt={acceptable_iter: 1000}", "estimation.solver.max_iter=150"])
    run("hard, constraint curvature in the Hessian", [], builder=with_constraint_curvature)
    run("soft, K,L x 1e4", stiff(1e4))
    s5 = run("soft, K,L x 1e5", stiff(1e5))
    run("hard, started from the soft x 1e5 solution", [], warm=s5)

    lines = [
        "# The hard formulation's optimum and the stiff penalty (square, T = 400, N = 8)",
        "",
        "Command: `python benchmarks/hard_optimum.py` (module docstring: what each row is).",
        "f: the hard NLP's cost (D, G, S terms, paper weights) at the row's solution; "
        "max |g|: its motion constraints there (mm, rad). Seconds: build + solve in one "
        "process (the first row includes the log's loading of CasADi's plugins).",
        "",
        "| run | iterations | s | G mm | f | max lin gap mm | max ang gap rad | status |",
        "|---|---:|---:|---:|---:|---:|---:|---|",
    ]
    for label, est, seconds in rows:
        f, gl, ga = hard_measures(base, est, est.shape, est.poses)
        lines.append(f"| {label} | {est.total_iterations} | {seconds:.2f} | "
                     f"{est.metrics['G_mm']:.4f} | {f:.3f} | {gl:.1e} | {ga:.1e} | "
                     f"{est.solve.status} |")
    # the truth: the true poses at the knots, the true square resampled to N points
    est0 = rows[0][1]
    true_shape = resample_polygon(truth.vertices, len(est0.shape))
    true_poses = truth.poses[est0.knots]
    f, gl, ga = hard_measures(base, est0, true_shape, true_poses)
    g_truth = G_metric(true_shape, true_poses, truth.vertices, true_poses)
    lines.append(f"| the truth (true poses, true square at N = 8) | - | - | {g_truth:.4f} | "
                 f"{f:.3f} | {gl:.1e} | {ga:.1e} | - |")
    lines += [
        "",
        "Reading: see the notes in results/benchmarks.md (written from this table).",
    ]
    args.out.write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
