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
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

EXIT_OK, EXIT_ERROR, EXIT_BAD_INPUT, EXIT_NOT_CONVERGED = 0, 1, 2, 3
EXIT_INTERRUPTED = 130  # 128 + SIGINT; SIGTERM gives 143

# Modules that add sub-commands: each has ``register(subparsers)``; a module missing from
# this installation (an optional feature) is left out.
_PLUGINS = (
    "tactile_nlp.sweep", "tactile_nlp.codegen", "tactile_nlp.bench",
    "tactile_nlp.importers.command", "tactile_nlp.track", "tactile_nlp.track_export",
    "tactile_nlp.calibrate",
)


def _add_problem_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("problem", type=Path, help="problem YAML file (units: mm, rad)")
    p.add_argument(
        "--set", dest="overrides", action="append", default=[], metavar="KEY.PATH=VALUE",
        help="override a key of the YAML, e.g. --set estimation.motion=soft (repeatable)",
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


def _describe_input(problem: Any) -> str:
    """What ``load_data`` will read: the log's path and size, or the simulation."""
    path = problem.log_path()
    if path is None:
        return f"simulating {problem.data.simulate.steps} steps"
    try:
        size = f" ({path.stat().st_size / 1e6:.1f} MB)"
    except OSError:
        size = ""
    return f"reading {path}{size}"


def cmd_simulate(args: argparse.Namespace) -> int:
    from tactile_nlp.fileio import check_output_dir
    from tactile_nlp.pipeline import load_data
    from tactile_nlp.problem import load_problem
    from tactile_nlp.report import write_simulation

    problem = load_problem(args.problem, args.overrides)
    if problem.data.simulate is None:
        _log(f"{args.problem}: data: this problem loads a log ({problem.data.log}); "
             "nothing to simulate")
        return EXIT_BAD_INPUT
    check_output_dir(args.out)
    t0 = time.perf_counter()
    _log(f"simulating {problem.data.simulate.steps} steps of {problem.name} ...")
    log, truth, info = load_data(problem)
    t1 = time.perf_counter()
    files = write_simulation(args.out, log, truth)
    _log(f"simulated in {t1 - t0:.3f} s (files written in {time.perf_counter() - t1:.1f} s): "
         f"c = {info.c:.3f} mm, "
         f"{info.revolutions:.2f} revolutions, sticking {100 * info.stick_fraction:.1f} % of "
         f"steps, object moved {info.translation_mm:.1f} mm (path {info.path_mm:.1f} mm) and "
         f"turned {info.rotation_rad * 57.29577951308232:.1f} deg")
    for f in files:
        print(f)
    return EXIT_OK


def cmd_solve(args: argparse.Namespace) -> int:
    from tactile_nlp.data_checks import check_simulated_knots
    from tactile_nlp.fileio import check_output_dir
    from tactile_nlp.pipeline import estimate, load_data, summary, time_line_text
    from tactile_nlp.problem import load_problem
    from tactile_nlp.report import write_estimate

    t0 = time.perf_counter()
    problem = load_problem(args.problem, args.overrides)
    check_simulated_knots(problem)  # before the simulation
    check_output_dir(args.out)
    factory = None
    if args.compiled is not None:  # a broken export is found before the data are read
        from tactile_nlp.codegen import compiled_solver_factory

        factory = compiled_solver_factory(args.compiled)
    _log(f"{problem.name}: loading data ({_describe_input(problem)}) ...")
    log, truth, _ = load_data(problem)
    est = problem.estimation
    _log(f"{problem.name}: {len(log)} samples (loaded in {time.perf_counter() - t0:.1f} s); "
         f"solving mode {est.mode}, motion {est.motion}, prediction {est.prediction}, "
         f"subsample {est.subsample} ...")
    result = estimate(problem, log, truth, solver_factory=factory)
    info = summary(problem, result, time.perf_counter() - t0)
    files = write_estimate(args.out, info, result, log, truth,
                           problem.estimator_probe_radius(), plots=not args.no_plots)
    _log(f"{problem.name}: {time_line_text(result)}")
    s = result.solve
    g = info["G_mm"]
    g0 = info["G_initial_mm"]
    metric = "" if g is None else f", G = {g:.4f} mm (initial guess {g0:.2f} mm)"
    for st in result.stages:
        _log(f"stage '{st.stage}': {st.status} after {st.iterations} iterations")
    _log(f"{s.status} after {s.iterations} iterations, cost {s.f:.6g}{metric}; "
         f"build {result.total_build_s:.2f} s, solve {result.total_solve_s:.2f} s"
         + (f" (all {len(result.stages) + 1} stages)" if result.stages else ""))
    for f in files:
        print(f)
    for w in result.warnings:
        _log(f"WARNING: {w}")
    return EXIT_OK if s.success else EXIT_NOT_CONVERGED


def cmd_keys(args: argparse.Namespace) -> int:
    from tactile_nlp.problem import render_keys

    try:
        text = render_keys(args.prefix)
    except KeyError:
        _log(f"error: no problem-file key is {args.prefix!r} or below it "
             "(`tactile-nlp keys` lists them all)")
        return EXIT_BAD_INPUT
    print(text)
    return EXIT_OK


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="tactile-nlp",
        description="Recover the shape and trajectory of a pushed planar object from contact "
        "points and normals (Yu et al., IROS 2015) as a CasADi NLP solved by IPOPT. "
        "Units: millimetres and radians.",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("simulate", help="simulate contour following; write contacts.csv + PNG",
                       description="Simulate the problem's push (data.simulate) and write "
                       "OUT/contacts.csv and OUT/contacts.png (like the paper's Fig. 2b).")
    _add_problem_args(p)
    p.add_argument("--out", type=Path, required=True, help="output folder")
    p.set_defaults(func=cmd_simulate)

    p = sub.add_parser("solve", help="estimate shape and poses; write result.json, CSV, PNGs",
                       description="Simulate or load the contact log, build the NLP, make the "
                       "initial guess, solve with IPOPT, evaluate against the truth when known, "
                       "and write OUT/result.json, OUT/poses.csv and figures. Exit code 3 if "
                       "IPOPT did not converge (results are still written).")
    _add_problem_args(p)
    p.add_argument("--out", type=Path, required=True, help="output folder")
    p.add_argument("--compiled", type=Path, default=None, metavar="DIR",
                   help="solve with the compiled library exported to DIR by `tactile-nlp export`")
    p.add_argument("--no-plots", action="store_true", help="skip the figures")
    p.set_defaults(func=cmd_solve)

    p = sub.add_parser("keys", help="list the problem-file keys: default, unit, range, doc",
                       description="Print every key of a problem file (or those under PREFIX) "
                       "with its default, unit, what a value must be, and what it does; all "
                       "derived from tactile_nlp/settings.py, the schema.")
    p.add_argument("prefix", nargs="?", default="", metavar="PREFIX",
                   help="a key path, e.g. estimation.solver (default: all keys)")
    p.set_defaults(func=cmd_keys)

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
    from tactile_nlp.contact_log import ContactLogError
    from tactile_nlp.data_checks import DataError
    from tactile_nlp.fileio import OutputError
    from tactile_nlp.pipeline import PipelineError
    from tactile_nlp.problem import ProblemError

    return ProblemError, ContactLogError, DataError, PipelineError, OutputError, FileNotFoundError


def main(argv: list[str] | None = None) -> int:
    """Run one sub-command; its exit code. SIGINT and SIGTERM are handled from the start
    (the imports of the sub-commands included): exit 128 + the signal number."""
    from tactile_nlp import interrupts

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
