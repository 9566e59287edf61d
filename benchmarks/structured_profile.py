"""Where an iteration of the structured solver goes, in CPU milliseconds (docs/speed.md).

On the square (N = 8, hard, T knots as in ``tactile-nlp bench``), at the fine stage's start
point: one Jacobian pass of the item blocks, one pass of their values, the KKT assembly
(into the arrays an iteration reuses), the band factorisation with its border, one solve;
each the best of ``--repeats``. Then one whole estimate (the covariance off) on the CPU
clock: its stages, iterations and build + solve seconds; ``--trace``: every structured
solve's iterations (the cost, the step length, the Gauss-Newton model's predicted decrease
-g'dx and the realised one, both relative to the cost), the coarse and fine stage's and
the spacing check's re-solve.

    python benchmarks/structured_profile.py --T 10000 [--set estimation.continuation.enabled=false]
    python benchmarks/structured_profile.py --T 10000 --trace
    python benchmarks/structured_profile.py --problem problems/ellipse.yaml --stall-by-model

``--problem``: that problem file as it is (its own log) instead of the bench's square;
``--stall-by-model``: the structured solver's stall count by the predicted decrease too
(``StructuredOptions.stall_by_model``, off by default).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")
os.environ["TACTILE_NLP_CLOCK"] = "cpu"

ROOT = Path(__file__).resolve().parents[1]


def _best(f, repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        t0 = time.process_time()
        f()
        best = min(best, time.process_time() - t0)
    return 1e3 * best


def main() -> int:
    from tactile_nlp.bench.runner import Config
    from tactile_nlp.estimate import pipeline
    from tactile_nlp.estimate import structured_solver as ss
    from tactile_nlp.nlp.formulation import LazyNLP

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--T", type=int, default=10000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--set", nargs="*", default=[], help="problem overrides")
    ap.add_argument("--trace", action="store_true", help="each structured solve's iterations")
    ap.add_argument("--problem", type=Path, help="a problem file as it is (not the square)")
    ap.add_argument("--stall-by-model", action="store_true",
                    help="the stall count by the predicted decrease too")
    a = ap.parse_args()
    over = ["estimation.solver.method=structured", "estimation.uncertainty.enabled=false",
            *a.set]
    if a.problem is not None:
        from tactile_nlp.config.problem import load_problem

        problem = load_problem(a.problem, over)
    else:
        problem = Config(a.T, 8, "hard").load(ROOT / "problems" / "square.yaml", over)
    log, truth, _ = pipeline.load_data(problem)
    prep = pipeline._prepare(problem, log, truth, None)
    x0, lbx, ubx, p = pipeline._start(problem, prep, truth, None)
    assert isinstance(prep.nlp, LazyNLP)
    ib = prep.nlp.item_blocks(True)
    blocks = ss._merged(ib.evaluate(x0, p))
    ix = ss._Indexing(ib, blocks, lbx == ubx)
    sysm, _ = ss._assemble(ix, blocks, 1e-6)
    state = {"sysm": sysm}

    def factor() -> None:
        ss._assemble(ix, blocks, 1e-6, state["sysm"])
        state["fac"] = ss._Factored(state["sysm"])

    rows = [
        ("Jacobian pass", _best(lambda: ib.evaluate(x0, p), a.repeats)),
        ("values pass", _best(lambda: ib.evaluate(x0, p, jacobians=False), a.repeats)),
        ("KKT assembly", _best(lambda: ss._assemble(ix, blocks, 1e-6, sysm), a.repeats)),
    ]
    rows.append(("band factorisation + border (incl. assembly)", _best(factor, a.repeats)))
    rows[-1] = ("band factorisation + border", rows[-1][1] - rows[-2][1])
    fac = state["fac"]
    rows.append(("one solve", _best(lambda: fac.solve(sysm.rc.copy(), sysm.rb.copy()),
                                    a.repeats)))
    print(f"T = {a.T:,}: chain unknowns {ix.n_chain:,}, half band {ix.half_band}, border "
          f"{ix.n_border}; CPU ms, best of {a.repeats}")
    for name, ms in rows:
        print(f"  {name:32s} {ms:8.1f}")
    traces: list[list[dict]] = []
    if a.trace or a.stall_by_model:
        options = ss.structured_options

        def traced(nlp, spec):  # noqa: ANN001, ANN202
            opt = options(nlp, spec)
            opt.stall_by_model = a.stall_by_model
            if a.trace:
                opt.trace = []
                traces.append(opt.trace)
            return opt

        ss.structured_options = traced
    est = pipeline.estimate(problem, log, truth)
    s = est.solve
    for k, tr in enumerate(traces):
        print(f"structured solve {k + 1}: iteration, cost F, step length, predicted "
              "decrease -g'dx / F, realised decrease / F")
        for r, nxt in zip(tr, tr[1:] + [None]):
            real = "-" if nxt is None else f"{(r['F'] - nxt['F']) / r['F']:.2e}"
            print(f"  {r['it']:3d} {r['F']:14.6f} {r['alpha']:7.3g} "
                  f"{-r['gd'] / max(r['F'], 1.0):10.2e} {real:>10s}")
    fell = s.stats.get("structured_status")
    print(f"estimate: build + solve {est.total_build_s + est.total_solve_s:.2f} CPU s "
          f"(build {est.total_build_s:.2f}), {est.total_iterations} iterations, cost "
          f"{s.f:.5f}, G {est.metrics['G_mm']:.4f} mm, {s.status}"
          + (f" (IPOPT after: {fell})" if fell else ""))
    for st in est.stages:
        print(f"  earlier stage: {st.n_knots} knots, {st.iterations} it, "
              f"{st.build_s + st.solve_s:.2f} s")
    print(f"  last stage: {s.iterations} it, solve {s.solve_s:.2f} s (evaluations "
          f"{s.stats.get('t_eval_s', 0):.2f} s, KKT {s.stats.get('t_kkt_s', 0):.2f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
