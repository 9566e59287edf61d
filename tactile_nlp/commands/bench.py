"""``tactile-nlp bench``: the scaling benchmark and the peers (tactile_nlp.bench.runner)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from tactile_nlp.bench.report import PEER_SOLVERS
from tactile_nlp.bench.runner import DEFAULT_PROBLEM, run, worker
from tactile_nlp.commands.common import add_out_arg


def _solver_list(text: str) -> str:
    names = [v for v in text.split(",") if v]
    bad = [v for v in names if v not in ("ipopt", "structured")]
    if bad or not names:
        raise argparse.ArgumentTypeError(
            f"--solver: {', '.join(bad) or 'none given'}: choose from ipopt, structured")
    return ",".join(names)


def register(subparsers: Any) -> None:
    """Add ``bench`` to the CLI."""
    p = subparsers.add_parser(
        "bench", help="scaling benchmark (time, iterations, memory, G) and the peers",
        description="Time build and solve for T knots x N control points x motion model, "
        "each in a fresh subprocess (peak memory: VmHWM), the simulator, and the "
        "peers (scipy least_squares trf, GTSAM and Ceres Levenberg-Marquardt) on the soft "
        "cost. Writes OUT/benchmarks.json (and OUT/benchmarks.md with --markdown).")
    add_arguments(p)
    p.set_defaults(func=run)


def _number_list(kind: type, what: str) -> Any:
    """argparse type: a comma-separated list of positive numbers, kept as the text (the
    command line is echoed into results/benchmarks.md)."""

    def check(text: str) -> str:
        try:
            values = [kind(v) for v in text.split(",")]
        except ValueError:
            values = []
        if not values or any(v <= 0 for v in values):
            raise argparse.ArgumentTypeError(
                f"expected comma-separated positive {what}, e.g. "
                f"{'400,1000' if kind is int else '1e4,1e5'}; got {text!r}")
        return text

    return check


def _peer_list(text: str) -> str:
    """argparse type: comma-separated peer names."""
    names = text.split(",")
    bad = [n for n in names if n not in PEER_SOLVERS]
    if bad or not names:
        raise argparse.ArgumentTypeError(
            f"expected peers from {', '.join(PEER_SOLVERS)} (comma-separated), got {text!r}")
    return text


def _positive_int(text: str) -> int:
    """argparse type: an integer >= 1."""
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {text!r}")
    return value


def add_arguments(p: argparse.ArgumentParser) -> None:
    ints, floats = _number_list(int, "integers"), _number_list(float, "numbers")
    p.add_argument("--problem", type=Path, default=DEFAULT_PROBLEM, help="problem YAML")
    p.add_argument("--T", type=ints, default="400,1000,2500,10000",
                   help="knot counts (comma-separated)")
    p.add_argument("--N", type=ints, default="8,16,32",
                   help="control points (first: the T sweep's)")
    p.add_argument("--motion", default="hard,soft", help="motion models")
    p.add_argument("--soft-max-T", type=int, default=10000, help="largest T for soft")
    p.add_argument("--solver", default="ipopt", type=_solver_list,
                   help="our solvers of the T and N sweeps (comma-separated, of ipopt, "
                   "structured: estimation.solver.method), alternating at each T")
    p.add_argument("--peer", nargs="?", const=",".join(PEER_SOLVERS), default=None,
                   type=_peer_list,
                   help="also run these peers (comma-separated, of trf, gtsam, ceres, "
                   "symforce, ceres_c (Ceres's C++ library on compiled residuals: needs "
                   "Ceres's headers, e.g. libceres-dev), gtsam_c (GTSAM on batched compiled "
                   "residuals); alone: all); one whose library is not installed is reported "
                   "and left out")
    p.add_argument("--simulate", action="store_true",
                   help="also time the simulation of the problem's log in a fresh process")
    p.add_argument("--peer-T", type=ints, default=None,
                   help="knot counts of the peer runs (comma-separated; default: the first T)")
    p.add_argument("--stiff", type=floats, default=None,
                   help="with --peer: the peers and IPOPT soft with the motion weights K, L "
                   "multiplied by these factors (comma-separated), a penalty approximation "
                   "of the hard constraints (trf also runs the paper's weights)")
    p.add_argument("--threads", type=_positive_int, default=1,
                   help="with --peer: also IPOPT hard and the peer with this many threads "
                   "(estimation.solver.threads) at the peer's T")
    p.add_argument("--max-wall", type=float, default=300.0, help="IPOPT max_wall_time, s")
    p.add_argument("--blas-threads", type=_positive_int, default=1,
                   help="BLAS and OpenMP threads of each worker (OPENBLAS_NUM_THREADS, "
                   "OMP_NUM_THREADS, MKL_NUM_THREADS), the same for every solver")
    p.add_argument("--timeout", type=float, default=900.0, help="per-configuration limit, s")
    p.add_argument("--clock", choices=("wall", "cpu"), default="wall",
                   help="the workers' build and solve times (the peers' too): wall seconds, "
                   "or each worker's CPU seconds (less distorted by other work on a shared "
                   "machine)")
    add_out_arg(p, required=False, default="results")
    p.add_argument("--markdown", action="store_true", help="also write OUT/benchmarks.md")


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv and argv[0] == "--worker":
        p = argparse.ArgumentParser(allow_abbrev=False)
        p.add_argument("--worker")
        p.add_argument("--log", type=Path)
        p.add_argument("--problem", type=Path)
        a = p.parse_args(argv)
        print(json.dumps(worker(a.worker, a.log, a.problem), default=str))
        return 0
    p = argparse.ArgumentParser(prog="python -m tactile_nlp.commands.bench", allow_abbrev=False)
    add_arguments(p)
    args = p.parse_args(argv)
    args.argv_echo = argv
    return run(args)


if __name__ == "__main__":
    sys.exit(main())
