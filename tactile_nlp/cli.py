"""Command line: ``tactile-nlp simulate | solve | keys | sweep | export | bench | import |
track | export-tracker``.

Exit codes: 0 done; 1 unexpected error; 2 bad input (the message names the file, key or
row; an ``--out`` that cannot be written is found before any work); 3 IPOPT did not converge
(all results are still written); 130 interrupted (SIGINT), 143 terminated (SIGTERM), at any
stage: a run's files are moved into ``--out`` together only when all are written, so an
interrupted run changes nothing there.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys
from collections.abc import Callable
from typing import Any

from tactile_nlp import __version__
from tactile_nlp.commands.common import (  # noqa: F401 (the exit codes, public here too)
    EXIT_BAD_INPUT,
    EXIT_ERROR,
    EXIT_INTERRUPTED,
    EXIT_NOT_CONVERGED,
    EXIT_OK,
)

# Modules that add sub-commands: each has ``register(subparsers)``; a module missing from
# this installation (an optional feature) is left out.
_PLUGINS = (
    "tactile_nlp.commands.solve", "tactile_nlp.commands.sweep", "tactile_nlp.commands.export",
    "tactile_nlp.commands.bench", "tactile_nlp.commands.import_data",
    "tactile_nlp.commands.track", "tactile_nlp.commands.export_tracker",
    "tactile_nlp.commands.explore",
)


def _log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


class _StderrHandler(logging.StreamHandler):
    """Writes to whatever ``sys.stderr`` is when a message comes (not the one it had when
    it was made: a program that runs ``main`` more than once may have replaced it)."""

    @property
    def stream(self) -> Any:  # type: ignore[override]
        return sys.stderr

    @stream.setter
    def stream(self, value: Any) -> None:
        pass


def _show_progress() -> None:
    """The package's progress messages (logging, level INFO: each solve stage as it starts)
    on stderr, once."""
    logger = logging.getLogger("tactile_nlp")
    if not any(isinstance(h, _StderrHandler) for h in logger.handlers):
        handler = _StderrHandler()
        handler.setFormatter(logging.Formatter("%(message)s"))
        logger.addHandler(handler)
    logger.setLevel(logging.INFO)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="tactile-nlp",
        description="Recover the shape and trajectory of a pushed planar object from contact "
        "points and normals (Yu et al., IROS 2015) as a CasADi NLP solved by IPOPT. "
        "Units: millimetres and radians.",
    )
    parser.add_argument("--version", action="version", version=f"tactile-nlp {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    for name in _PLUGINS:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name != name:
                raise
            continue
        module.register(sub)
    return parser


def _user_errors() -> tuple[type[BaseException], ...]:
    from tactile_nlp.base.fileio import OutputError
    from tactile_nlp.config.yaml_io import ProblemError
    from tactile_nlp.data.contact_log import ContactLogError
    from tactile_nlp.estimate.data_checks import DataError
    from tactile_nlp.estimate.outcome import PipelineError

    return ProblemError, ContactLogError, DataError, PipelineError, OutputError, FileNotFoundError


def main(argv: list[str] | None = None) -> int:
    """Run one sub-command; its exit code. SIGINT and SIGTERM are handled from the start
    (the imports of the sub-commands included): exit 128 + the signal number."""
    from tactile_nlp.base import interrupts

    interrupts.reset()
    try:
        with interrupts.handling(interrupts.CLI_SIGNALS):
            parser = build_parser()
            args = parser.parse_args(argv)
            func: Callable[[argparse.Namespace], int] = args.func
            _show_progress()
            return func(args)
    except SystemExit:
        raise
    except BaseException as exc:
        stop = interrupts.cause(exc)  # whatever a signal turned into on its way up
        if stop is not None or isinstance(exc, KeyboardInterrupt):
            _log(f"{stop or exc or 'interrupted'}")
            return stop.exit_code if stop is not None else EXIT_INTERRUPTED
        if isinstance(exc, _user_errors()):
            _log(f"error: {exc}")
            return EXIT_BAD_INPUT
        raise


if __name__ == "__main__":
    sys.exit(main())
