"""Where the resident memory of one solve goes, phase by phase (results/memory.md).

One ``estimate()`` of the square (N = 8, hard) at T knots in this process; each phase of
the pipeline (data, symbolic build, nlpsol, IPOPT solve, plausibility checks, posterior
covariance) is wrapped: resident memory (VmRSS) before and after it, and the peak inside it
(VmHWM, reset before the phase through /proc/self/clear_refs). Then, in a fresh process,
the symbolic build step by step (the terms' values and placed Jacobians, J^T, its transpose, J^T J),
resident memory after each step.

Usage: ``python benchmarks/memory_phases.py [--T 20000] [--out results/memory.md]``
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

ROOT = Path(__file__).resolve().parents[1]
PROBLEM = ROOT / "problems" / "square.yaml"


def _status(key: str) -> float:
    from tactile_nlp.bench.runner import process_memory_mb

    return process_memory_mb(key)


def _reset_peak() -> None:
    with open("/proc/self/clear_refs", "w") as fh:
        fh.write("5")


def phases(T: int, solver: str = "ipopt") -> list[dict[str, Any]]:
    """Each wrapped phase of one estimate: (name, rss before, rss after, peak, seconds)."""
    import tactile_nlp.estimate.pipeline as P
    import tactile_nlp.estimate.solver as S
    from tactile_nlp.bench.runner import Config

    rows: list[dict[str, Any]] = []

    def wrap(name: str, module: Any = P) -> None:
        f = getattr(module, name)

        def g(*a: Any, **k: Any) -> Any:
            _reset_peak()
            r0, t0 = _status("VmRSS"), time.perf_counter()
            out = f(*a, **k)
            rows.append({"phase": name, "before": r0, "after": _status("VmRSS"),
                         "peak": _status("VmHWM"), "s": time.perf_counter() - t0})
            return out
        setattr(module, name, g)

    for name in ("prepare_data", "build", "solve", "structured_solve",
                 "_check_plausibility", "attach_uncertainty"):
        wrap(name)
    wrap("make_solver", S)  # nlpsol's set-up, inside IPOPT's ``solve`` (its row comes first)
    problem = Config(T, 8, "hard").load(PROBLEM, [f"estimation.solver.method={solver}"])
    log, truth, _ = P.load_data(problem)
    P.estimate(problem, log, truth)
    return rows


def build_steps(T: int) -> list[tuple[str, float, int]]:
    """The symbolic build step by step: (step, resident MB above the start, nonzeros)."""
    import casadi as ca

    from tactile_nlp.bench.runner import Config
    from tactile_nlp.estimate import pipeline
    from tactile_nlp.nlp.assembly import Symbols, evaluate, group_terms, jacobian_blocks
    from tactile_nlp.nlp.formulation import _hstack, prepare_data
    from tactile_nlp.nlp.layout import Layout
    from tactile_nlp.nlp.terms import TERMS, parameter_fields, weight_keys

    problem = Config(T, 8, "hard").load(PROBLEM, ["estimation.continuation.enabled=false"])
    log, _, _ = pipeline.load_data(problem)
    data = prepare_data(log, problem.estimation.subsample, problem.estimation.prediction)
    st = pipeline.structure_for(problem, 8, data)
    r0 = _status("VmRSS")
    lay = Layout.for_structure(st, parameter_fields(TERMS), weight_keys(TERMS))
    sym = Symbols(st, lay, ca.MX.sym("x", lay.n_x), ca.MX.sym("p", lay.n_p))
    out, placed, roles = [], {}, {}
    for g in group_terms(st, TERMS):
        names = "+".join(t.name for t, _ in g.terms)
        evaluate(sym, g)
        out.append((f"values of {names}", _status("VmRSS") - r0, 0))
        blocks = jacobian_blocks(sym, g)
        placed.update(blocks)
        roles.update({t.name: r for t, r in g.terms})
        out.append((f"placed Jacobian of {names}", _status("VmRSS") - r0,
                    sum(b[1].nnz() for b in blocks.values())))
    JT = _hstack(lay.n_x, [placed[n][1] for n in placed if roles[n] == "cost"])
    out.append(("J^T (cost rows)", _status("VmRSS") - r0, JT.nnz()))
    JgT = _hstack(lay.n_x, [placed[n][1] for n in placed if roles[n] == "constraint"])
    out.append(("jac_g^T", _status("VmRSS") - r0, JgT.nnz()))
    J = JT.T
    out.append(("J, jac_g (transposes)", _status("VmRSS") - r0, J.nnz() + JgT.nnz()))
    prod = ca.mtimes(JT, J)
    out.append(("J^T J", _status("VmRSS") - r0, prod.nnz()))
    gn = ca.triu(2 * prod)
    out.append(("triu(2 J^T J)", _status("VmRSS") - r0, gn.nnz()))
    return out


def markdown(T: int, rows: list[dict[str, Any]], steps: list[tuple[str, float, int]],
             cmd: str) -> str:
    lines = ["# Where the memory of a solve goes", "", f"Command: `{cmd}`", "",
             f"Square, N = 8, hard, T = {T:,} knots (the push sampled as in `tactile-nlp "
             "bench`), one process. Resident MB (VmRSS) before and after each phase of "
             "`estimate()` and the peak inside it (VmHWM reset before the phase); the coarse "
             "stage's phases come first. `make_solver` (nlpsol's set-up) runs inside IPOPT's "
             "`solve`: its row comes before that solve's, whose numbers include it.", "",
             "| phase | before MB | after MB | peak inside MB | s |", "|---|---:|---:|---:|---:|"]
    for r in rows:
        lines.append(f"| {r['phase']} | {r['before']:.0f} | {r['after']:.0f} | "
                     f"{r['peak']:.0f} | {r['s']:.2f} |")
    if not steps:
        return "\n".join(lines) + "\n"
    lines += ["", "The symbolic build step by step (resident MB above the start; nonzeros of "
              "the step's sparse matrix):", "", "| step | MB | nonzeros |", "|---|---:|---:|"]
    for name, mb, nnz in steps:
        lines.append(f"| {name} | {mb:.0f} | {nnz:,} |")
    return "\n".join(lines) + "\n"


def _fresh(T: int, part: str, solver: str = "ipopt") -> Any:
    """One part in a fresh process (so that its memory is not what the other freed)."""
    cmd = [sys.executable, str(Path(__file__).resolve()), "--T", str(T), "--part", part,
           "--solver", solver]
    res = subprocess.run(cmd, capture_output=True, text=True, check=True)
    return json.loads(res.stdout.strip().splitlines()[-1])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--T", type=int, default=20000)
    ap.add_argument("--out", type=Path, default=ROOT / "results" / "memory.md")
    ap.add_argument("--solver", choices=("ipopt", "structured"), default="ipopt",
                    help="estimation.solver.method (structured: no symbolic build, so no "
                    "build steps either)")
    ap.add_argument("--part", choices=("phases", "steps"), help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.part:  # one part in this (fresh) process, as JSON on the last line
        print(json.dumps(phases(a.T, a.solver) if a.part == "phases" else build_steps(a.T)))
        return 0
    rows = _fresh(a.T, "phases", a.solver)
    steps = _fresh(a.T, "steps") if a.solver == "ipopt" else []
    extra = f" --solver {a.solver}" if a.solver != "ipopt" else ""
    text = markdown(a.T, rows, steps,
                    f"python benchmarks/memory_phases.py --T {a.T}{extra}")
    print(text)
    a.out.write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
