"""Where an iteration of the structured solver goes, in CPU milliseconds (docs/speed.md).

On the square (N = 8, hard, T knots as in ``tactile-nlp bench``), at the fine stage's start
point: one Jacobian pass of the item blocks, one pass of their values, the KKT assembly
(into the arrays an iteration reuses), the band factorisation with its border, one solve;
each the best of ``--repeats``. Then one whole estimate (the covariance off) on the CPU
clock: its stages, iterations and build + solve seconds.

    python benchmarks/structured_profile.py --T 10000 [--set estimation.continuation.enabled=false]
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
    a = ap.parse_args()
    problem = Config(a.T, 8, "hard").load(ROOT / "problems" / "square.yaml", [
        "estimation.solver.method=structured", "estimation.uncertainty.enabled=false",
        *a.set])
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
    est = pipeline.estimate(problem, log, truth)
    s = est.solve
    print(f"estimate: build + solve {est.total_build_s + est.total_solve_s:.2f} CPU s "
          f"(build {est.total_build_s:.2f}), {est.total_iterations} iterations, G "
          f"{est.metrics['G_mm']:.4f} mm, {s.status}")
    for st in est.stages:
        print(f"  earlier stage: {st.n_knots} knots, {st.iterations} it, "
              f"{st.build_s + st.solve_s:.2f} s")
    print(f"  last stage: {s.iterations} it, solve {s.solve_s:.2f} s (evaluations "
          f"{s.stats.get('t_eval_s', 0):.2f} s, KKT {s.stats.get('t_kkt_s', 0):.2f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
