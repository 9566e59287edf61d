"""What every sub-command shares: exit codes, the problem / ``--set`` / ``--out`` arguments,
progress on stderr. Declared once here; each ``commands`` module adds its parser with
``register(subparsers)``."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from tactile_nlp.base.fileio import output_path

EXIT_OK, EXIT_ERROR, EXIT_BAD_INPUT, EXIT_NOT_CONVERGED = 0, 1, 2, 3
EXIT_INTERRUPTED = 130  # 128 + SIGINT; SIGTERM gives 143

EXIT_CODES_HELP = """exit codes:
  0    done (a solve: converged, and the estimate is plausible)
  1    unexpected error (a bug: please report it with the command)
  2    bad input or command line: the message names the file, key or row
  3    no success, the reason on stderr's last line and in result.json's failure:
       the solver did not converge; its estimate is implausible; the log does not
       decide the outline (the spacing check) or the estimate (two starts disagree);
       no pose is pinned down; a tracker update failed or its start-up never ended
       (the results of its last iterate are still written, with a warning)
  130  interrupted (SIGINT, Ctrl-C); nothing in --out is replaced
  143  terminated (SIGTERM); nothing in --out is replaced"""


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Defaults shown; a text's lines that start with a space kept as they are (the exit
    code table), the others wrapped."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        """The help with '(default: X)' where X says something (not None, False, [] or a
        default the help already names)."""
        text = action.help or ""
        if action.default in (None, False, [], argparse.SUPPRESS) or "default" in text:
            return action.help
        return super()._get_help_string(action)

    def _fill_text(self, text: str, width: int, indent: str) -> str:
        out = []
        for line in text.splitlines():
            if line.startswith(" ") or not line:
                out.append(indent + line)
            else:
                out.append(super()._fill_text(line, width, indent))
        return "\n".join(out)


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
    p.add_argument("--out", type=output_path, required=required, default=default,
                   help="output folder (its files are replaced only when a run completes)"
                   + (f" (default {default})" if default else ""))


def say_outcome(notes: list[str], warnings: list[str], prefix: str = "") -> None:
    """A result's notes (``note:``, information only) then its warnings (``WARNING:``) on
    stderr, each line after ``prefix`` (what the result is of, e.g. "batch solve: "); every
    command that solves says them so."""
    for n in notes:
        log(f"note: {prefix}{n}")
    for w in warnings:
        log(f"WARNING: {prefix}{w}")


def say_failure(reason: str | None) -> None:
    """The last stderr line of an exit 3: why the job is no success (result.json's
    ``failure``)."""
    log(f"exit 3: {reason or 'no success'}")


def log(msg: str) -> None:
    """A progress or error line on stderr."""
    print(msg, file=sys.stderr, flush=True)
