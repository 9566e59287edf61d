"""Code generation benchmark: generated source size, compile time, compiled vs plain solve time.

    python benchmarks/codegen_bench.py [--problem problems/square.yaml] [--set k=v ...]
        [--repeats 3] [--out results/codegen.md]

Everything is measured in one run: export (generate + compile with -O1), then, alternating,
the plain Python solve (CasADi virtual machine) and the compiled one (same IPOPT, oracle
from libtactile_nlp.so), and the stand-alone C driver; medians over the repeats.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from tactile_nlp.config.problem import load_problem
from tactile_nlp.estimate.pipeline import estimate, load_data
from tactile_nlp.estimate.solver import make_solver
from tactile_nlp.export import codegen

SMALL = ["data.simulate.steps=600", "estimation.subsample=10", "estimation.control_points=6"]


def bench(problem_path: Path, overrides: list[str], repeats: int, opt: str) -> dict:
    """Measure one problem; returns the numbers of the report."""
    problem = load_problem(problem_path, overrides)
    log, truth, _ = load_data(problem)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp) / "export"
        m = codegen.export(problem, folder, opt)
        compiled = codegen.compiled_solver_factory(folder)
        rows: dict[str, list[float]] = {"plain": [], "compiled": [], "driver": []}
        build: dict[str, list[float]] = {"plain": [], "compiled": []}
        diff = 0.0
        iters = {}
        for _ in range(repeats):
            for name, factory in (("plain", make_solver), ("compiled", compiled)):
                t0 = time.perf_counter()
                est = estimate(problem, log, truth, solver_factory=factory)
                build[name].append(time.perf_counter() - t0 - est.solve.solve_s)
                rows[name].append(est.solve.solve_s)
                iters[name] = est.solve.iterations
                if name == "plain":
                    x_plain = est.solve.x
                else:
                    diff = max(diff, float(np.max(np.abs(est.solve.x - x_plain))))
            t0 = time.perf_counter()
            codegen.run_driver(folder, Path(tmp) / "c")
            rows["driver"].append(time.perf_counter() - t0)
        x_c = np.loadtxt(Path(tmp) / "c" / "x.txt")
        diff_c = float(np.max(np.abs(x_c - x_plain)))
    med = {k: statistics.median(v) for k, v in rows.items()}
    return {
        "overrides": overrides, "manifest": m, "median": med, "runs": rows,
        "build_median": {k: statistics.median(v) for k, v in build.items()},
        "iterations": iters, "max_abs_dx_compiled": diff, "max_abs_dx_driver": diff_c,
    }


def report(results: list[dict], repeats: int, opt: str) -> str:
    lines = [
        "# Code generation benchmark",
        "",
        f"`{' '.join(['python benchmarks/codegen_bench.py', *sys.argv[1:]])}` — "
        f"{platform.processor() or platform.machine()}, "
        f"Python {platform.python_version()}, {repeats} repeats (median), compile flags `{opt}`.",
        "Solve time is IPOPT wall time (`SolveOutput.solve_s`) of the same start, data and "
        "options; *plain* evaluates the MX graph in CasADi's virtual machine, *compiled* loads "
        "the oracle from `libtactile_nlp.so` (`tactile-nlp solve --compiled`), *C driver* is "
        "the whole `tactile_solve` process (reading inputs, IPOPT, writing CSV).",
        "",
        "| problem | n_x / n_g / n_p | source bytes | lines | generate s | compile s (lib + driver)"
        " | iterations | plain solve s | compiled solve s | ratio plain/compiled | C driver s |"
        " max abs dx compiled / driver |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in results:
        m, med = r["manifest"], r["median"]
        s, t = m["sizes"], m["time_s"]
        label = "square " + (" ".join(r["overrides"]) if r["overrides"] else "(default)")
        lines.append(
            f"| {label} | {s['n_x']} / {s['n_g']} / {s['n_p']} | {m['source']['bytes']} | "
            f"{m['source']['lines']} | {t['generate']:.2f} | {t['library_s']:.1f} + "
            f"{t['driver_s']:.1f} | {r['iterations']['plain']} | {med['plain']:.3f} | "
            f"{med['compiled']:.3f} | {med['plain'] / med['compiled']:.2f} | {med['driver']:.3f} | "
            f"{r['max_abs_dx_compiled']:.1e} / {r['max_abs_dx_driver']:.1e} |"
        )
    lines += ["", "Runs (s):", ""]
    for r in results:
        lines.append(f"- {' '.join(r['overrides']) or 'default'}: " + "; ".join(
            f"{k} {', '.join(f'{v:.3f}' for v in vals)}" for k, vals in r["runs"].items()))
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--problem", type=Path, default=Path("problems/square.yaml"))
    ap.add_argument("--set", dest="overrides", action="append", default=None,
                    help="overrides of one problem (default: the small test problem)")
    ap.add_argument("--full", action="store_true", help="also the default (large) problem")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--opt", default=codegen.DEFAULT_OPT)
    ap.add_argument("--out", type=Path, default=Path("results/codegen.md"))
    args = ap.parse_args()
    cases = [args.overrides if args.overrides is not None else SMALL]
    if args.full:
        cases.append([])
    results = [bench(args.problem, c, args.repeats, args.opt) for c in cases]
    text = report(results, args.repeats, args.opt)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text)
    print(text)


if __name__ == "__main__":
    main()
