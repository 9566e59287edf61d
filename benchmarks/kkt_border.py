"""The structured solver's KKT work per iteration, with its border solved three ways in one
run (CPU seconds, median over repeats taken in turn):

- ``before``: the code before the border solve was changed (LAPACK gbtrs on the border
  columns four at a time, the Schur product per chunk; each solve two band solves);
- ``lapack``: today's factor with LAPACK's gbtrs on all border columns together (what runs
  without a C compiler; one band solve per solve);
- ``kernel``: today's factor with the compiled kernel (tactile_nlp/estimate/band_solve.py),
  the assembly in NumPy;
- ``assembly``: the same with the assembly in the compiled kernels too
  (tactile_nlp/estimate/kkt_assembly.py; today's default).

One iteration's KKT work is what ``solve_structured`` does per iterate: the assembly, the
factorisation with the border, and two solves (the step and its second-order correction).
The system is the bench's (the square, hard motion, N = 8) at the start of its fine stage.

    python benchmarks/kkt_border.py --T 400,10000,100000 --repeats 7 --out results/kkt_border.md
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from functools import partial
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


class _Before:
    """The border solve as it was (copied from estimate/structured_solver.py before the
    change; numbers only, for this comparison)."""

    def __init__(self, sysm) -> None:  # noqa: ANN001
        from scipy.linalg import lu_factor
        from scipy.linalg.lapack import dgbtrf

        from tactile_nlp.estimate.structured_solver import _tdot

        h = self.h = sysm.ix.half_band
        self.n = sysm.ix.n_chain
        self.lu, self.piv, _ = dgbtrf(sysm.ab, h, h, overwrite_ab=1)
        self.cb = sysm.cb
        schur = sysm.bb.copy()
        for j in range(0, self.cb.shape[1], 4):
            cols = slice(j, j + 4)
            schur[:, cols] -= _tdot(self.cb, self._band_solve(self.cb[:, cols]))
        self.s_lu = lu_factor(schur, check_finite=False)

    def _band_solve(self, b: np.ndarray) -> np.ndarray:
        from scipy.linalg.lapack import dgbtrs

        return dgbtrs(self.lu, self.h, self.h, b, self.piv)[0]

    def solve(self, rc: np.ndarray, rb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        from scipy.linalg import lu_solve

        from tactile_nlp.estimate.structured_solver import _tdot

        r = np.zeros(self.cb.shape[0])
        r[:min(len(rc), self.n)] = rc[:self.n]
        z = lu_solve(self.s_lu, rb - _tdot(self.cb, self._band_solve(r)), check_finite=False)
        r -= self.cb @ z
        return self._band_solve(r)[:self.n], z


def system(T: int):  # noqa: ANN201
    """(indexing, item blocks) of the bench's problem at T knots, at its initial guess."""
    from tactile_nlp.bench.runner import Config
    from tactile_nlp.estimate import structured_solver as ss
    from tactile_nlp.estimate.pipeline import estimate, load_data
    from tactile_nlp.nlp.item_blocks import ItemBlocks

    problem = Config(T, 8, "hard", "structured").load(ROOT / "problems" / "square.yaml", [
        "estimation.solver.method=structured", "estimation.solver.max_iter=1",
        "estimation.uncertainty.enabled=false", "estimation.continuation.enabled=false"])
    log, truth, _ = load_data(problem)
    est = estimate(problem, log, truth)
    ib = ItemBlocks(est.nlp.structure, est.nlp.terms)
    blocks = ss._merged(ib.evaluate(est.x0, est.p))
    return ss._Indexing(ib, blocks, est.lbx == est.ubx), blocks


def one_iteration(ix, blocks, variant: str) -> dict[str, float]:  # noqa: ANN001
    """The KKT work of one iteration (s, CPU): assembly, factorisation, two solves."""
    from tactile_nlp.estimate import band_solve
    from tactile_nlp.estimate import structured_solver as ss

    clock = time.process_time
    ss.lu_solve_rows = (partial(band_solve.lu_solve_rows, use_kernel=False)
                        if variant == "lapack" else band_solve.lu_solve_rows)
    t0 = clock()
    sysm, _ = ss._assemble(ix, blocks, 1e-6, compiled=variant == "assembly")
    t1 = clock()
    fac = _Before(sysm) if variant == "before" else ss._Factored(sysm)
    t2 = clock()
    y, z = fac.solve(sysm.rc.copy(), sysm.rb.copy())
    fac.solve(np.roll(sysm.rc, 1), sysm.rb)  # the correction's solve (another side)
    t3 = clock()
    ss.lu_solve_rows = band_solve.lu_solve_rows
    return {"assemble": t1 - t0, "factor": t2 - t1, "solves": t3 - t2, "kkt": t3 - t0,
            "step": np.concatenate([y, z])}


def main() -> int:
    from tactile_nlp.base.fileio import write_text_atomic
    from tactile_nlp.estimate import band_solve

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--T", default="400,10000", help="knot counts, comma-separated")
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--out", type=Path)
    args = ap.parse_args()
    from tactile_nlp.estimate import kkt_assembly

    if band_solve.kernel() is None or kkt_assembly.kernels() is None:
        print("no C compiler: the kernels cannot be built", file=sys.stderr)
        return 3
    variants = ("before", "lapack", "kernel", "assembly")
    cmd = "python benchmarks/kkt_border.py " + " ".join(sys.argv[1:])
    lines = [f"Command: `{cmd}`", "",
             f"Machine: {platform.processor() or platform.machine()}, {os.cpu_count()} "
             f"cores; load average (1 min) {os.getloadavg()[0]:.2f} at the start.", "",
             "CPU ms per iteration's KKT work (median of the repeats; the variants taken in "
             "turn): assembly, factorisation with the border, two solves; and the largest "
             "difference of the step from `before`'s, relative to its largest entry.", "",
             "| T | chain rows | half band | border | variant | assemble ms | factor ms | "
             "solves ms | KKT ms | KKT / before | step difference |",
             "|---:|---:|---:|---:|---|---:|---:|---:|---:|---:|---:|"]
    for T in [int(t) for t in args.T.split(",")]:
        ix, blocks = system(T)
        runs: dict[str, list[dict]] = {v: [] for v in variants}
        for _ in range(args.repeats):
            for v in variants:
                runs[v].append(one_iteration(ix, blocks, v))
        med = {v: {k: float(np.median([r[k] for r in runs[v]]))
                   for k in ("assemble", "factor", "solves", "kkt")} for v in variants}
        ref = runs["before"][0]["step"]
        for v in variants:
            diff = np.abs(runs[v][0]["step"] - ref).max() / np.abs(ref).max()
            m = med[v]
            lines.append(
                f"| {T:,} | {ix.n_chain:,} | {ix.half_band} | {ix.n_border} | {v} | "
                f"{1e3 * m['assemble']:.1f} | {1e3 * m['factor']:.1f} | "
                f"{1e3 * m['solves']:.1f} | {1e3 * m['kkt']:.1f} | "
                f"{m['kkt'] / med['before']['kkt']:.2f} | {diff:.1e} |")
        del ix, blocks, runs
    lines += ["", f"Load average (1 min) {os.getloadavg()[0]:.2f} at the end.", ""]
    text = "\n".join(lines)
    if args.out:
        write_text_atomic(args.out, text)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
