"""``tactile-nlp simulate``, ``solve`` and ``keys``: the main job and its helpers."""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

from tactile_nlp.commands.common import (
    EXIT_BAD_INPUT,
    EXIT_CODES_HELP,
    EXIT_NOT_CONVERGED,
    EXIT_OK,
    add_out_arg,
    add_problem_args,
    say_failure,
    say_outcome,
)
from tactile_nlp.commands.common import log as say


def describe_input(problem: Any) -> str:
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
    from tactile_nlp.base.fileio import check_output_dir
    from tactile_nlp.config.problem import load_problem
    from tactile_nlp.estimate.pipeline import load_data
    from tactile_nlp.output.report import write_simulation

    problem = load_problem(args.problem, args.overrides)
    if problem.data.simulate is None:
        say(f"{args.problem}: data: this problem loads a log ({problem.data.log}); "
             "nothing to simulate")
        return EXIT_BAD_INPUT
    check_output_dir(args.out)
    t0 = time.perf_counter()
    say(f"simulating {problem.data.simulate.steps} steps of {problem.name} ...")
    log, truth, info = load_data(problem)
    t1 = time.perf_counter()
    files = write_simulation(args.out, log, truth)
    say(f"simulated in {t1 - t0:.3f} s (files written in {time.perf_counter() - t1:.1f} s): "
         f"c = {info.c:.3f} mm, "
         f"{info.revolutions:.2f} revolutions, sticking {100 * info.stick_fraction:.1f} % of "
         f"steps, object moved {info.translation_mm:.1f} mm (path {info.path_mm:.1f} mm) and "
         f"turned {info.rotation_rad * 57.29577951308232:.1f} deg")
    for f in files:
        print(f)
    return EXIT_OK


def cmd_solve(args: argparse.Namespace) -> int:
    from tactile_nlp.base.fileio import check_output_dir
    from tactile_nlp.config.problem import load_problem
    from tactile_nlp.estimate import loose_outline
    from tactile_nlp.estimate.data_checks import (
        DataError,
        check_simulated_knots,
        partial_knots_problem,
    )
    from tactile_nlp.estimate.diagnostics import knot_intervals_text
    from tactile_nlp.estimate.pipeline import estimate, load_data, no_truth_note, summary
    from tactile_nlp.output.report import write_estimate

    t0 = time.perf_counter()
    problem = load_problem(args.problem, args.overrides)
    if problem.data.logs is not None:
        return _solve_many(problem, args, t0)
    check_simulated_knots(problem)  # before the simulation
    if getattr(args, "calibration_check", False):  # refused before a solve, not after it
        from tactile_nlp.estimate.calibration_check import not_applicable

        why = not_applicable(problem)
        if why is not None:
            say(f"{problem.source}: --calibration-check: {why}")
            return EXIT_BAD_INPUT
    check_output_dir(args.out)
    factory = None
    if args.compiled is not None:  # a broken export is found before the data are read
        from tactile_nlp.export.codegen import compiled_solver_factory

        factory = compiled_solver_factory(args.compiled)
    say(f"{problem.name}: loading data ({describe_input(problem)}) ...")
    log, truth, _ = load_data(problem)
    short = partial_knots_problem(problem, log)  # refused before the solve, not after it
    if short is not None:
        raise DataError(f"{problem.source}: {short}")
    note = no_truth_note(problem, log, poses_evaluated=True)
    if note:
        say(note)
    est = problem.estimation
    say(f"{problem.name}: {len(log)} samples (loaded in {time.perf_counter() - t0:.1f} s); "
         f"solving mode {est.mode}, motion {est.motion}, prediction {est.prediction}, "
         f"subsample {est.subsample} ...")
    result = estimate(problem, log, truth, solver_factory=factory)
    loose_outline.apply(result, est.mode)  # a warning where the log leaves the outline loose
    library = None if factory is None else str(getattr(factory, "library", args.compiled))
    info = summary(problem, result, time.perf_counter() - t0, library)
    files = write_estimate(args.out, info, result, log, truth,
                           problem.estimator_probe_radius(), plots=not args.no_plots)
    say(f"{problem.name}: {knot_intervals_text(result)}")
    s = result.solve
    g = info["G_mm"]
    g0 = info["G_initial_mm"]
    metric = ("" if g is None else f", G = {g:.4f} mm (initial guess {g0:.2f} mm)") + (
        pose_errors_text(result.metrics))
    # IPOPT solves, not the stages above: a stage may take several (free c: two starts) or
    # none of its own; result.json's stages lists the earlier ones
    n = len(result.stages) + 1
    for st in result.stages:
        say(f"earlier solve ('{st.stage}'): {st.status} after {st.iterations} iterations"
            + ("" if st.cost is None else f", cost {st.cost:.6g}") + checks_text(st))
    if info.get("compiled") is not None:
        say(compiled_text(info["compiled"]))
    say(("" if n == 1 else "the result: ")
        + f"{s.status} after {s.iterations} iterations, cost {s.f:.6g}{metric}; "
        f"build {result.total_build_s:.2f} s, solve {result.total_solve_s:.2f} s"
        + (f" (summed over {n} IPOPT solves: the result and the {n - 1} earlier ones)"
           if n > 1 else ""))
    if log.force is not None:
        say(force_check_text(result.plausibility, est.force_check_deg))
    for f in files:
        print(f)
    say_outcome(result.notes, result.warnings)
    if getattr(args, "calibration_check", False):
        _calibration_check(problem, log, args.out)
    if not s.success:
        say_failure(result.failure)
        return EXIT_NOT_CONVERGED
    return EXIT_OK


def _solve_many(problem: Any, args: argparse.Namespace, t0: float) -> int:
    """``solve`` of a problem with ``data.logs``: one outline from several logs."""
    from tactile_nlp.base.fileio import check_output_dir
    from tactile_nlp.estimate.many_pushes import result_dict, solve_many
    from tactile_nlp.output.pushes_figures import write_many

    if args.compiled is not None:
        say(f"{problem.source}: --compiled: a problem with data.logs is solved as one joint "
            "NLP, which has no exported solver")
        return EXIT_BAD_INPUT
    if getattr(args, "calibration_check", False):
        say(f"{problem.source}: --calibration-check refits parts of one log; a problem with "
            "data.logs has several (solve each alone with data.log)")
        return EXIT_BAD_INPUT
    check_output_dir(args.out)
    result = solve_many(problem, say)
    info = result_dict(result, time.perf_counter() - t0)
    files = write_many(args.out, info, result, plots=not args.no_plots)
    o = result.outline
    outline = "" if o is None else (
        f"; the outline {o['touched_rms_mm']:.3f} mm RMS from the dataset's where contacts "
        f"touched it ({100 * o['touched_fraction']:.0f} % of it)")
    say(f"{problem.name}: {result.status} after {result.iterations} iterations, cost "
        f"{result.cost:.6g}; build {result.build_s:.2f} s, solve {result.solve_s:.2f} s"
        + outline)
    for f in files:
        print(f)
    say_outcome([], result.warnings)
    if not result.success:
        say_failure(info.get("failure"))
        return EXIT_NOT_CONVERGED
    return EXIT_OK


def _calibration_check(problem: Any, log: Any, out: Path) -> None:
    """``solve --calibration-check``: refit two overlapping parts of the log, compare their
    outlines in units of their bands, write OUT/calibration_check.json."""
    from tactile_nlp.base.fileio import write_json_atomic
    from tactile_nlp.estimate.calibration_check import calibration_check
    from tactile_nlp.output.report import CALIBRATION_CHECK

    say(f"{problem.name}: calibration check (two overlapping parts of the log) ...")
    try:
        c = calibration_check(problem, log)
    except ValueError as e:
        say(f"calibration check not done: {e}")
        return
    path = Path(out) / CALIBRATION_CHECK
    write_json_atomic(path, c.as_dict(), indent=2)
    for line in c.part_lines():
        say(f"calibration check: {line}")
    if c.parts_converged:
        say(f"calibration check ({c.method}): k95 = {c.k95:.2f} over {len(c.z)} points: "
            f"{c.verdict}")
    else:  # the verdict first, the number only as the record of what was compared
        say(f"calibration check ({c.method}): {c.verdict} (k95 = {c.k95:.2f} over "
            f"{len(c.z)} points)")
    print(path)


def cmd_keys(args: argparse.Namespace) -> int:
    from tactile_nlp.config.problem import render_keys

    try:
        text = render_keys(args.prefix)
    except KeyError as e:
        say(f"error: no problem-file key is {args.prefix!r} or below it; {e.args[0]}"
            "`tactile-nlp keys` lists them all")
        return EXIT_BAD_INPUT
    print(text)
    return EXIT_OK


def register(subparsers: Any) -> None:
    """Add ``simulate``, ``solve`` and ``keys``."""
    p = subparsers.add_parser(
        "simulate", help="simulate contour following; write contacts.csv + PNG",
        description="Simulate the problem's push (data.simulate) and write "
        "OUT/contacts.csv and OUT/contacts.png (like the paper's Fig. 2b).")
    add_problem_args(p)
    add_out_arg(p)
    p.set_defaults(func=cmd_simulate)

    p = subparsers.add_parser(
        "solve", help="estimate shape and poses; write result.json, CSV, PNGs",
        description="Simulate or load the contact log, build the NLP, make the "
        "initial guess, solve with IPOPT, evaluate against the truth when known, "
        "and write OUT/result.json, OUT/poses.csv and figures.",
        epilog=EXIT_CODES_HELP)
    add_problem_args(p)
    add_out_arg(p)
    p.add_argument("--compiled", type=Path, default=None, metavar="DIR",
                   help="solve with the compiled library exported to DIR by `tactile-nlp export`")
    p.add_argument("--no-plots", action="store_true", help="skip the figures")
    p.add_argument("--calibration-check", action="store_true",
                   help="also refit two overlapping parts of the log and report whether the "
                   "bands hold for it (k95; OUT/calibration_check.json; mode PS)")
    p.set_defaults(func=cmd_solve)

    p = subparsers.add_parser("keys", help="list the problem-file keys: default, unit, range, doc",
                       description="Print every key of a problem file (or those under PREFIX) "
                       "with its default, unit, what a value must be, and what it does; all "
                       "derived from tactile_nlp/config/estimation_settings.py, the schema.")
    p.add_argument("prefix", nargs="?", default="", metavar="PREFIX",
                   help="a key path, e.g. estimation.solver (default: all keys)")
    p.set_defaults(func=cmd_keys)


def pose_errors_text(metrics: dict | None) -> str:
    """The result line's pose errors against the log's true poses, where it has them (the
    figures real-push studies quote; G alone says nothing of the poses in mode P): empty
    without them."""
    m = metrics or {}
    t, r = m.get("translation_rmse_mm"), m.get("rotation_rmse_deg")
    if t is None or r is None:
        return ""
    return (f", pose RMSE {t:.2f} mm / {r:.2f} deg against the log's true poses "
            "(result.json: metrics)")


def force_check_text(plausibility: Any, limit_deg: float | None) -> str:
    """One line on what the force check made of a log with a force stream (its figure is
    otherwise only in result.json: plausibility.force_motion_deg)."""
    from tactile_nlp.estimate.plausibility import FORCE_INTERVALS

    if limit_deg is None:
        return "force check: off (estimation.force_check_deg: null)"
    if plausibility is None:
        return "force check: not run (the estimate was not checked)"
    deg, n = plausibility.force_motion_deg, plausibility.force_intervals
    if deg is None:
        return (f"force check: not run: {n or 0} intervals move the centroid enough, of the "
                f"{FORCE_INTERVALS} it needs")
    verdict = "passed" if deg <= limit_deg else "failed"
    return (f"force check: {verdict}, the estimated centroid moves {deg:.3g} deg off the "
            f"measured force (mean over {n} intervals; limit {limit_deg:g} deg)")


CHECK_CHARS = 140  # an earlier solve's failed check, clipped to this many characters


def checks_text(stage: Any) -> str:
    """What the checks against the data said of an earlier solve (``record.Stage``), for its
    stderr line: which solves passed them, and the first check a failed one failed."""
    if stage.plausible is None:
        return ""
    if stage.plausible:
        return "; passed the checks against the data"
    why = stage.check_failed or ""
    if len(why) > CHECK_CHARS:
        why = why[:CHECK_CHARS].rstrip() + " ..."
    return f"; failed the checks against the data ({why})"


def compiled_text(c: dict[str, Any]) -> str:
    """Which solves used the library of ``solve --compiled`` (result.json's ``compiled``)."""
    earlier = ", ".join(f"'{x}'" for x in c["stages"])
    if c["result"]:  # said apart: a list read as the result's solve and its name
        n = len(c["stages"])
        used = "the result's own solve" + (
            f" and the earlier solve{'' if n == 1 else 's'} {earlier}" if n else "")
    else:
        used = earlier
    text = f"--compiled: {c['library']} " + (
        f"solved {used}" if used else "solved none of this job's solves")
    if c["not_used"]:
        text += (f"; IPOPT built here solved {', '.join(repr(x) for x in c['not_used'])} "
                 "(the library serves the exported NLP's structure only)")
    if not c["result"]:
        text += "; the result's own solve did not use the library"
    return text
