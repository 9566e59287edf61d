"""What every sub-command shares: exit codes, the problem / ``--set`` / ``--out`` arguments,
progress on stderr. Declared once here; each ``commands`` module adds its parser with
``register(subparsers)``."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

EXIT_OK, EXIT_ERROR, EXIT_BAD_INPUT, EXIT_NOT_CONVERGED = 0, 1, 2, 3
EXIT_INTERRUPTED = 130  # 128 + SIGINT; SIGTERM gives 143

EXIT_CODES_HELP = (
    "exit codes: 0 done; 1 unexpected error; 2 bad input (the message names the file, key "
    "or row); 3 the solver did not converge or the estimate is implausible (results are "
    "still written); 130 interrupted (SIGINT), 143 terminated (SIGTERM): nothing in --out "
    "is replaced"
)


def add_problem_args(p: argparse.ArgumentParser) -> None:
    """The problem file and its ``--set`` overrides."""
    p.add_argument("problem", type=Path, help="problem YAML file (units: mm, rad)")
    p.add_argument(
        "--set", dest="overrides", action="append", default=[], metavar="KEY.PATH=VALUE",
        help="override a key of the YAML, e.g. --set estimation.motion=soft (repeatable)",
    )


def add_out_arg(p: argparse.ArgumentParser, required: bool = True,
                default: str | None = None) -> None:
    """``--out``: the folder the sub-command's files are moved into when all are written."""
    p.add_argument("--out", type=Path, required=required, default=default,
                   help="output folder (its files are replaced only when a run completes)"
                   + (f" (default {default})" if default else ""))


def log(msg: str) -> None:
    """A progress or error line on stderr."""
    print(msg, file=sys.stderr, flush=True)
