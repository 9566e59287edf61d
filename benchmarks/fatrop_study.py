"""Can fatrop (CasADi's stage-structured interior point) take the tactile NLP, and is it
faster per iteration than IPOPT/MUMPS? (results/fatrop.md)

fatrop needs the NLP stage-wise: variables z_0, z_1, ... with z_k+1 = F(z_k) and costs and
path constraints of one stage each. The shape is global, so it is carried as a constant
state: z_k = (pose_k, shape_k), F keeps the shape (s_k+1 = s_k) and moves the pose by the
motion model's prediction (c from s_k); the observation rows of knot k read (pose_k, s_k),
the spacing term and the centroid gauge read s_0 (the gauge is stage 0's path constraint,
after stage 0's gap-closing rows: the order CasADi's fatrop interface accepts). The
structure is given (``structure_detection: manual``): the automatic detection takes the
shape copies s_k+1 = s_k for one-state stages and fails. CasADi's fatrop plugin takes no
``hess_lag`` (no Gauss-Newton Hessian): it differentiates the Lagrangian twice. Compared
with the pipeline's own NLP solved by IPOPT/MUMPS from the same start (the default path):
solutions, iterations, CPU per iteration outside the function evaluations.

Only the default square structure (hard motion, terms D, G, K, L, S, centroid) is built.

Usage: ``python benchmarks/fatrop_study.py [--T 400 1000 2500] [--out results/fatrop.md]``
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path
from typing import Any

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import casadi as ca  # noqa: E402
import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
PROBLEM = ROOT / "problems" / "square.yaml"
EXPECTED = {"D", "G", "K", "L", "S", "centroid"}


def _field(est: Any, name: str, cols: int | None = None) -> np.ndarray:
    v = np.asarray(est.p)[est.nlp.layout.p_fields[name]]
    return v if cols is None else v.reshape(cols, -1, order="F")


def stagewise(est: Any) -> dict[str, Any]:
    """The stage-wise NLP of a built estimate's problem (numbers of its p as constants)."""
    from tactile_nlp.nlp.assembly import group_terms
    from tactile_nlp.nlp.functions import (
        centroid_function,
        observation_function,
        prediction_function,
        spacing_function,
    )
    from tactile_nlp.nlp.layout import limit_surface_function
    from tactile_nlp.nlp.terms import TERMS

    nlp, lay = est.nlp, est.nlp.layout
    st = nlp.structure
    names = {t.name for g in group_terms(st, TERMS) for t, _ in g.terms}
    if names != EXPECTED or st.motion != "hard" or st.limit_surface != "shape" or lay.globals:
        raise NotImplementedError(f"the study builds only {sorted(EXPECTED)}, hard, c of the "
                                  f"shape; this NLP has {sorted(names)}")
    N, T, k = lay.n_points, lay.n_knots, st.steps_per_interval
    nz = 3 + 2 * N
    Z = ca.MX.sym("z", nz, T)
    q, s = Z[:3, :], Z[3:, :]
    w = dict(zip(lay.weight_keys, _field(est, "weights")))
    obs = observation_function(N, st.softmin, st.robust).map(T)
    tau, rs = float(_field(est, "tau")[0]), float(_field(est, "robust_scale")[0])
    shape_cols = ca.reshape(s, N, 2 * T)  # N x 2 per stage, side by side
    D, G = obs(q, shape_cols, ca.DM(_field(est, "obs", 4)), tau, rs, 0.0)
    c_scale = float(_field(est, "c_scale")[0]) if "c_scale" in lay.p_fields else 1.0
    c_of = limit_surface_function(N).map(T - 1)
    c = c_scale * c_of(shape_cols[:, : 2 * (T - 1)])
    pred = prediction_function(k).map(T - 1)(q[:, :-1], c, float(_field(est, "mu")[0]), 0.0,
                                             ca.DM(_field(est, "steps", 6 * k)))
    F = ca.vertcat(pred, s[:, :-1])
    s0 = ca.reshape(s[:, 0], N, 2)
    r = ca.vertcat(np.sqrt(w["D"]) * ca.vec(D), np.sqrt(w["G"]) * ca.vec(G),
                   np.sqrt(w["S"]) * spacing_function(N)(s0))
    f = ca.sumsqr(r)
    gaps = Z[:, 1:] - F  # stage k: its gap-closing rows, then its path constraints
    g = ca.vertcat(gaps[:, 0], centroid_function(N)(s0), ca.vec(gaps[:, 1:]))
    # z in stage order from the pipeline's x: (pose_k, shape) per stage
    def to_z(x: np.ndarray) -> np.ndarray:
        xs = np.asarray(x)[lay.shape_slice]
        poses = np.asarray(x)[lay.pose_slice].reshape(T, 3)
        return np.hstack([poses, np.tile(xs, (T, 1))]).ravel()

    lbz, ubz = np.full(nz * T, -np.inf), np.full(nz * T, np.inf)
    lbz[2] = ubz[2] = est.x0[lay.pose_slice][2]  # the gauge: theta of the first knot
    x = ca.vec(Z)
    return {"x": x, "f": f, "g": g, "to_z": to_z, "lbz": lbz, "ubz": ubz, "nz": nz,
            "T": T}


def _fatrop(prob: dict[str, Any], z0: np.ndarray, max_iter: int) -> dict[str, Any]:
    """fatrop on the stage-wise NLP, structure given (auto detection reads the shape copies
    as 1-state stages); CPU seconds split into its evaluations and its own work."""
    T, nz, ng = prob["T"], prob["nz"], prob["g"].shape[0]
    opts = {"print_time": False, "structure_detection": "manual", "N": T - 1,
            "nx": [nz] * T, "nu": [0] * T, "ng": [2] + [0] * (T - 1),
            "equality": [True] * ng, "fatrop.print_level": 0, "fatrop.max_iter": max_iter}
    t0 = time.perf_counter()
    solver = ca.nlpsol("stage_fatrop", "fatrop", {"x": prob["x"], "f": prob["f"],
                                                  "g": prob["g"]}, opts)
    t1, c1 = time.perf_counter(), time.process_time()
    res = solver(x0=z0, lbx=prob["lbz"], ubx=prob["ubz"], lbg=np.zeros(ng), ubg=np.zeros(ng))
    t2 = time.perf_counter()
    st = solver.stats()
    cpu = {k[7:]: v for k, v in st.items() if k.startswith("t_proc_")}
    cpu["total"] = time.process_time() - c1
    evals = sum(v for k, v in cpu.items() if k.startswith("nlp_"))
    it = int(st.get("iter_count", -1))
    return {"z": np.asarray(res["x"]).ravel(), "f": float(res["f"]), "build_s": t1 - t0,
            "solve_s": t2 - t1, "iterations": it, "status": str(st.get("return_status")),
            "cpu_s": cpu.get("total", float("nan")), "hess_cpu_s": cpu.get("nlp_hess_l", 0.0),
            "own_cpu_per_iter": (cpu.get("total", float("nan")) - evals) / max(it, 1)}


def run(T: int, max_iter: int) -> list[dict[str, Any]]:
    from tactile_nlp.bench.runner import Config
    from tactile_nlp.estimate import pipeline
    from tactile_nlp.estimate.solver import solve

    problem = Config(T, 8, "hard").load(PROBLEM, ["estimation.continuation.enabled=false",
                                                  "estimation.weights.F=0"])
    log, truth, _ = pipeline.load_data(problem)
    est = pipeline.estimate(problem, log, truth)  # the default path (IPOPT/MUMPS)
    c0 = time.process_time()  # the same solve again, timed in CPU seconds
    s = solve(est.nlp, est.x0, est.p, est.lbx, est.ubx, problem.estimation.solver)
    cpu = {k[7:]: v for k, v in s.stats.items() if k.startswith("t_proc_")}
    cpu["total"] = time.process_time() - c0
    evals = sum(v for k, v in cpu.items() if k.startswith("nlp_"))
    prob = stagewise(est)
    rows = [{"solver": "the pipeline's NLP, IPOPT/MUMPS, Gauss-Newton (default)", "T": T,
             "iterations": s.iterations, "solve_s": s.solve_s,
             "build_s": est.build_s + s.solver_build_s, "status": s.status, "f": s.f,
             "dz": 0.0, "cpu_s": cpu.get("total", float("nan")), "hess_cpu_s": 0.0,
             "own_cpu_per_iter": (cpu.get("total", float("nan")) - evals) / max(s.iterations, 1)}]
    fa = _fatrop(prob, prob["to_z"](est.x0), max_iter)
    fa["solver"] = "stage-wise NLP, fatrop, exact Hessian (its only choice)"
    fa["T"] = T
    fa["dz"] = float(np.max(np.abs(fa.pop("z") - prob["to_z"](s.x))))
    rows.append(fa)
    return rows


def markdown(rows: list[dict[str, Any]], cmd: str) -> str:
    out = ["# fatrop on the tactile NLP, stage-wise", "", f"Command: `{cmd}`", "",
           "Square, noiseless, N = 8, hard, no coarse stage, no free-space term (it couples "
           "two knots in the cost, which a stage cost cannot), both from the pipeline's "
           "start. Stage state: pose (3) + shape (16) = 19, no controls, the centroid gauge "
           "a path constraint of stage 0. max dz: max |z - z*| against the default path's "
           "solution (mm, rad). CPU seconds from the solvers' own accounting (the machine is "
           "shared: wall times are several times the CPU times); own/iter: CPU per iteration "
           "outside the function evaluations (the solver's linear algebra).", "",
           "| T | solver | iterations | CPU s | of which Hessian s | own CPU ms/iter | cost "
           "| max dz | status |",
           "|---:|---|---:|---:|---:|---:|---:|---:|---|"]
    for r in rows:
        out.append(f"| {r['T']} | {r['solver']} | {r['iterations']} | {r['cpu_s']:.2f} | "
                   f"{r['hess_cpu_s']:.2f} | {1e3 * r['own_cpu_per_iter']:.1f} | "
                   f"{r['f']:.6g} | {r['dz']:.1e} | {r['status']} |")
    return "\n".join(out) + "\n"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--T", type=int, nargs="+", default=[400])
    ap.add_argument("--max-iter", type=int, default=40)
    ap.add_argument("--out", type=Path, default=ROOT / "results" / "fatrop.md")
    a = ap.parse_args()
    rows = [r for T in a.T for r in run(T, a.max_iter)]
    text = markdown(rows, "python benchmarks/fatrop_study.py --T " + " ".join(map(str, a.T))
                    + f" --max-iter {a.max_iter}")
    print(text)
    a.out.write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
