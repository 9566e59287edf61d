"""Command line: ``tactile-nlp simulate | solve | keys | sweep | export | bench | import |
track | export-tracker``.

Exit codes (:data:`EXIT_CODES_HELP`): 0 done; 1 unexpected or system error (a full disk or
stdout: one line on stderr); 2 bad input (the message names the file, key or row; an ``--out``
that cannot be written is found before any work); 3 IPOPT did not converge, or the estimate is
implausible or has no pose pinned down (all results are still written); 130 interrupted
(SIGINT), 143 terminated (SIGTERM), at any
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
    EXIT_CODES_HELP,
    EXIT_ERROR,
    EXIT_INTERRUPTED,
    EXIT_NOT_CONVERGED,
    EXIT_OK,
    HelpFormatter,
)
from tactile_nlp.commands.common import log as _log

# Modules that add sub-commands: each has ``register(subparsers)``; a module missing from
# this installation (an optional feature) is left out.
_PLUGINS = (
    "tactile_nlp.commands.solve", "tactile_nlp.commands.sweep", "tactile_nlp.commands.export",
    "tactile_nlp.commands.bench", "tactile_nlp.commands.import_data",
    "tactile_nlp.commands.track", "tactile_nlp.commands.export_tracker",
    "tactile_nlp.commands.calibrate",
    "tactile_nlp.commands.explore",
)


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
        epilog=EXIT_CODES_HELP, formatter_class=HelpFormatter, allow_abbrev=False,
    )
    parser.add_argument("--version", action="version", version=f"tactile-nlp {__version__}")
    parser.add_argument("--verbose", action="store_true",
                        help="also show the libraries' own messages (CasADi, IPOPT) on stderr")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    for name in _PLUGINS:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name != name:
                raise
            continue
        module.register(sub)
    _common_options(sub)
    return parser


def _common_options(sub: Any) -> None:
    """Every sub-command (the plugins' and nested ones too): defaults and exit codes in its
    help, ``--verbose``, and only whole option names."""
    for command in sub.choices.values():
        command.formatter_class = HelpFormatter
        # an option's prefix is no option (a mistyped `--no-plot` was taken as --no-plots)
        command.allow_abbrev = False
        if command.epilog is None:
            command.epilog = EXIT_CODES_HELP
        command.add_argument("--verbose", action="store_true", default=argparse.SUPPRESS,
                             help="also show the libraries' own messages (CasADi, IPOPT) on "
                             "stderr (default: hidden)")
        for action in command._actions:
            if isinstance(action, argparse._SubParsersAction):
                _common_options(action)


def _user_errors() -> tuple[type[BaseException], ...]:
    from tactile_nlp.base.fileio import OutputError
    from tactile_nlp.config.yaml_io import ProblemError
    from tactile_nlp.data.contact_log import ContactLogError
    from tactile_nlp.estimate.data_checks import DataError
    from tactile_nlp.estimate.outcome import PipelineError

    return ProblemError, ContactLogError, DataError, PipelineError, OutputError, FileNotFoundError


def main(argv: list[str] | None = None) -> int:
    """Run one sub-command; its exit code. SIGINT and SIGTERM are handled from the start
    (the imports of the sub-commands included): exit 128 + the signal number, where this is
    the process's command line (``argv`` None: ``tactile-nlp``, ``python -m tactile_nlp``).
    Called from a Python program with an ``argv`` list (a script, a test), an interrupt
    is said on stderr and then raised as :class:`tactile_nlp.base.interrupts.Interrupted`
    (a KeyboardInterrupt; ``exit_code`` 128 + the signal number), so that a Ctrl-C stops
    the program too, not only this command (the test suite went on after one)."""
    from tactile_nlp.base import interrupts
    from tactile_nlp.base.stderr_filter import library_lines_hidden

    interrupts.reset()
    _crash_messages()
    try:
        with interrupts.handling(interrupts.CLI_SIGNALS):
            parser = build_parser()
            args = parser.parse_args(argv)
            func: Callable[[argparse.Namespace], int] = args.func
            _show_progress()
            with library_lines_hidden(not getattr(args, "verbose", False)):
                code = func(args)
            try:  # a full or closed stdout is an error here, not at exit
                sys.stdout.flush()
            except OSError as exc:
                return _os_error(exc, stdout=True)
            return code
    except SystemExit:
        raise
    except BaseException as exc:
        stop = interrupts.cause(exc)  # whatever a signal turned into on its way up
        if stop is not None or isinstance(exc, KeyboardInterrupt):
            _log(f"{stop or exc or 'interrupted'}")
            if argv is not None:  # in-process: the caller is interrupted too
                raise (stop or exc) from None
            return stop.exit_code if stop is not None else EXIT_INTERRUPTED
        if isinstance(exc, _user_errors()):
            _log(f"error: {exc}")
            return EXIT_BAD_INPUT
        if isinstance(exc, OSError):
            return _os_error(exc)
        _log(f"error: an unexpected {type(exc).__name__} (a bug, exit 1): please report it "
             "with the command line and the traceback below")
        raise


def _os_error(exc: OSError, stdout: bool = False) -> int:
    """A system error (a full disk, a closed or full stdout, an unreadable device) as one
    line on stderr and exit 1, not a traceback; the run's staged files were not moved in."""
    import errno
    import os

    stdout_broken = stdout
    try:
        sys.stdout.flush()
    except OSError:
        stdout_broken = True
    if stdout_broken:  # nothing more to it: the exit-time flush must not fail again
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    if exc.errno == errno.EPIPE and exc.filename is None:  # `| head`: the reader had enough
        return EXIT_OK
    where = (f" {exc.filename}" if exc.filename else
             " to stdout" if stdout_broken else " (stdout or an output file)")
    why = {errno.ENOSPC: "no space left on the device", errno.EPIPE: "the reader has gone",
           errno.EDQUOT: "disk quota exceeded"}.get(exc.errno or 0, exc.strerror or str(exc))
    try:
        _log(f"error: cannot write{where}: {why}" if exc.errno in (errno.ENOSPC, errno.EPIPE,
             errno.EDQUOT) else f"error: {why}{where}")
    except OSError:
        pass
    return EXIT_ERROR


def _crash_messages() -> None:
    """A fatal signal in native code (a damaged library, a solver's crash) prints the
    Python stack on stderr instead of dying silently."""
    import faulthandler

    if not faulthandler.is_enabled():
        try:
            faulthandler.enable()
        except (OSError, RuntimeError, ValueError, AttributeError):  # no usable stderr
            pass


if __name__ == "__main__":
    sys.exit(main())
