"""``tactile-nlp sweep SWEEP --out OUT``: run a sweep file, then write its tables and figures.

Exit codes: 0 every case succeeded; 3 a case failed (raised, or IPOPT did not converge) or
is still pending (a case whose worker was interrupted stays pending); 2 a malformed sweep
file, a bad option, an ``--out`` that cannot be written or that another sweep is writing,
a Dask scheduler that does not answer within ``--scheduler-timeout`` (before anything
runs); 130 (SIGINT) or 143 (SIGTERM) interrupted, after writing the tables of what is
finished, with the workers stopped.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

from tactile_nlp.base.fileio import check_output_dir, exclusive_lock
from tactile_nlp.commands.common import EXIT_CODES_HELP, add_out_arg
from tactile_nlp.config.yaml_io import ProblemError
from tactile_nlp.sweep.figures import write_figures
from tactile_nlp.sweep.runner import make_executor, run_sweep
from tactile_nlp.sweep.spec import load_sweep
from tactile_nlp.sweep.tables import collect_rows, write_tables

EXIT_OK, EXIT_FAILED = 0, 3
MAX_WORKERS = 1024


def _workers(text: str) -> int:
    """argparse type of --workers: an integer from 1 to MAX_WORKERS."""
    try:
        n = int(text)
    except ValueError:
        n = 0
    if not 1 <= n <= MAX_WORKERS:
        raise argparse.ArgumentTypeError(
            f"expected an integer from 1 to {MAX_WORKERS}, got {text!r}")
    return n


# a sweep keeps each case as it ends (that is how a rerun resumes): its interrupt differs
SWEEP_EXIT_CODES_HELP = EXIT_CODES_HELP.replace(
    "  130  interrupted (SIGINT, Ctrl-C); nothing in --out is replaced\n"
    "  143  terminated (SIGTERM); nothing in --out is replaced",
    "  130  interrupted (SIGINT, Ctrl-C): the cases that ended are kept (a rerun resumes;\n"
    "       with --force they replace the earlier ones), a case in flight keeps its\n"
    "       earlier result, and the tables are written of what the folder then holds\n"
    "  143  terminated (SIGTERM): the same")


def register(subparsers: Any) -> None:
    """Add the ``sweep`` sub-command."""
    p = subparsers.add_parser(
        "sweep",
        help="run a sweep file's cases in parallel; write per-case results and tables",
        description="Expand a sweep file (base problem x matrix / cases), solve every case in "
        "parallel worker processes (or on a Dask cluster), write OUT/cases/<id>/result.json, "
        "OUT/table.csv, OUT/table.md, OUT/summary.md and figures. Resumable: finished cases "
        "with unchanged settings are skipped. Exit code 3 if any case failed.",
        epilog=SWEEP_EXIT_CODES_HELP,
    )
    p.add_argument("sweep", type=Path, help="sweep YAML file")
    add_out_arg(p)
    p.add_argument(
        "--workers", type=_workers, default=None,
        help="worker processes, 1 to 1024 (default: os.cpu_count())"
    )
    p.add_argument("--force", action="store_true", help="redo cases that are already done")
    p.add_argument(
        "--plots",
        action="store_true",
        help="also write each case's figures (re-solving finished cases that lack them)",
    )
    p.add_argument(
        "--executor",
        choices=("process", "dask"),
        default="process",
        help="local process pool (default) or an existing Dask cluster",
    )
    p.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="Dask scheduler address, e.g. tcp://127.0.0.1:8786",
    )
    p.add_argument(
        "--scheduler-timeout",
        type=float,
        default=10.0,
        metavar="S",
        help="seconds to wait for the Dask scheduler to answer (default 10)",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run the sweep, then write tables and figures; 0 if every case succeeded, else 3."""
    sweep = load_sweep(args.sweep)
    out: Path = check_output_dir(args.out)
    if args.executor == "dask":  # an unreachable scheduler: refused before out is touched
        if not math.isfinite(args.scheduler_timeout) or args.scheduler_timeout <= 0:
            raise ProblemError(sweep.source, "", "--scheduler-timeout: expected a positive "
                               f"number of seconds, got {args.scheduler_timeout!r}")
        args.executor = make_executor("dask", args.workers, args.scheduler, sweep.source,
                                      args.scheduler_timeout)
    with exclusive_lock(out / ".logs" / "sweep.lock", "a sweep", folder=out):
        return _run_locked(sweep, out, args)


def _run_locked(sweep: Any, out: Path, args: argparse.Namespace) -> int:
    rows: list[dict[str, Any]] = []
    stats: dict[str, Any] = {}
    try:
        stats = run_sweep(
            sweep,
            out,
            workers=args.workers,
            force=args.force,
            plots=args.plots,
            executor=args.executor,
            scheduler=args.scheduler,
        )
    finally:  # also after Ctrl-C: tables of what is finished
        if out.exists():
            rows = collect_rows(sweep, out)
            write_tables(sweep, out, rows)
    files = write_figures(sweep, out, rows)
    n_bad = sum(1 for r in rows if r["failed"])
    print(
        f"[sweep] finished in {stats['wall_s']:.1f} s: {stats['done']} solved, "
        f"{stats['failed']} failed, {stats.get('interrupted', 0)} interrupted, "
        f"{stats['skipped']} skipped; {n_bad} of {len(rows)} rows failed or pending",
        file=sys.stderr,
        flush=True,
    )
    for f in [out / "table.csv", out / "table.md", out / "summary.md", *files]:
        print(f)
    return EXIT_OK if n_bad == 0 else EXIT_FAILED
