"""``tactile-nlp explore``: active exploration of a simulated object by a policy."""

from __future__ import annotations

import argparse
import csv
import time
from pathlib import Path
from typing import Any

import numpy as np

from tactile_nlp.commands.common import (
    EXIT_BAD_INPUT,
    EXIT_NOT_CONVERGED,
    EXIT_OK,
    add_out_arg,
    add_problem_args,
    say_failure,
    say_outcome,
)
from tactile_nlp.commands.common import log as say
from tactile_nlp.output.report import EXPLORE_RESULT_FILES, RESULT_FILES

EXPLORE_FILES = ("contacts.csv", *EXPLORE_RESULT_FILES)  # besides the batch solve's
CSV_COLUMNS = ("decision", "travel_mm", "G_mm", "shape_std_mm", "action", "decide_ms",
               "estimate_s", "rows", "converged")


def write_exploration_csv(path: Path, decisions: list[Any]) -> None:
    """One row per decision (G_mm empty where no estimate was made yet)."""
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(CSV_COLUMNS)
        for d in decisions:
            w.writerow([d.decision, f"{d.travel_mm:.3f}",
                        "" if d.G_mm is None else f"{d.G_mm:.5f}", f"{d.shape_std_mm:.5f}",
                        d.action, f"{d.decide_ms:.3f}", f"{d.estimate_s:.3f}", d.rows,
                        int(d.converged)])


def explore_problem(args: argparse.Namespace) -> Any:
    """The problem with the explorer's settings first (the user's --set win): knots every
    ``knot_mm`` of contact, the first pose known (vision at the start)."""
    from tactile_nlp.config.problem import load_problem

    first = load_problem(args.problem, args.overrides)
    if first.data.simulate is None:
        raise ValueError(f"{args.problem}: data: explore needs data.simulate (the true world)")
    pose = list(first.data.simulate.initial_pose)
    mine = [f"estimation.subsample={max(1, round(args.knot_mm / args.step_mm))}",
            f"estimation.initial_guess.pose=[{pose[0]}, {pose[1]}, {pose[2]}]"]
    return load_problem(args.problem, mine + list(args.overrides))


def cmd_explore(args: argparse.Namespace) -> int:
    from tactile_nlp.base.fileio import check_output_dir, staged_outputs
    from tactile_nlp.data.contact_log import save_csv
    from tactile_nlp.estimate import loose_outline
    from tactile_nlp.estimate.outcome import Truth
    from tactile_nlp.estimate.pipeline import estimate, summary
    from tactile_nlp.explore.loop import run
    from tactile_nlp.explore.policies import make_policy
    from tactile_nlp.explore.state import Workspace
    from tactile_nlp.output.explore_figures import (
        exploration_animation,
        path_figure,
        progress_figure,
    )
    from tactile_nlp.output.report import write_estimate_files

    t0 = time.perf_counter()
    try:
        problem = explore_problem(args)
    except ValueError as e:
        say(f"error: {e}")
        return EXIT_BAD_INPUT
    check_output_dir(args.out)
    box = args.box
    ws = Workspace(lo=(box[0], box[1]), hi=(box[2], box[3]))
    senses = (1,) if args.ccw_only else (1, -1)
    policy = make_policy(args.policy, seed=args.seed, follow_mm=args.follow_mm, senses=senses)
    say(f"{problem.name}: exploring with policy {args.policy} in the {args.world} world, "
        f"budget {args.budget_mm} mm ...")

    def progress(d: Any) -> None:
        g = "-" if d.G_mm is None else f"{d.G_mm:.3f}"
        say(f"  {d.decision:3d} travel {d.travel_mm:7.1f} mm  G {g} mm  shape std "
            f"{d.shape_std_mm:.3f} mm  decide {d.decide_ms:.0f} ms  {d.action}")

    true_world = None
    if args.world == "engine":
        try:
            from tactile_nlp.bench.engine_world import engine_world

            true_world = engine_world(problem, args.step_mm)
        except ImportError as e:
            say(f"error: --world engine needs MuJoCo (pip install -e .[physics]): {e}")
            return EXIT_BAD_INPUT
    out = run(problem, policy, args.budget_mm, step_mm=args.step_mm, workspace=ws,
              knot_mm=args.knot_mm, progress=progress, true_world=true_world)
    log = out.sim.log()
    truth = Truth(out.sim.vertices, log.true_pose)
    say(f"{problem.name}: batch solve of the whole log ({len(log)} rows) ...")
    result = estimate(problem, log, truth)
    loose_outline.apply(result, problem.estimation.mode)  # as `solve` warns (stderr below)
    info = summary(problem, result, time.perf_counter() - t0)
    info["exploration"] = {"policy": args.policy, "world": args.world,
                           "budget_mm": args.budget_mm,
                           "travel_mm": out.sim.travel_mm, "decisions": len(out.decisions),
                           "warnings": out.warnings}
    with staged_outputs(args.out, ("contacts.csv", *RESULT_FILES), last="result.json") as stage:
        save_csv(log, stage / "contacts.csv")
        write_exploration_csv(stage / "exploration.csv", out.decisions)
        where = ", engine" if args.world == "engine" else ""
        title = f"{problem.name}: policy {args.policy}{where}"
        progress_figure(out.decisions, stage / "exploration.png", title)
        path_figure(log, out.sim.vertices, result.shape, result.poses[-1],
                    stage / "path.png", title)
        movie = None if args.no_animation else exploration_animation(
            log, out.sim.vertices, out.decisions, stage / "animation", title,
            final=(result.shape, result.poses[-1], info["G_mm"]))
        if movie is None and not args.no_animation:
            say("no animation: neither pillow nor ffmpeg is installed for matplotlib")
        write_estimate_files(stage, info, result, log, truth,
                             problem.estimator_probe_radius(), plots=False)
    ms = np.array([d.decide_ms for d in out.decisions])
    g = info["G_mm"]
    say(f"{problem.name}: {len(out.decisions)} decisions, travel {out.sim.travel_mm:.1f} mm, "
        f"decision p99 {np.percentile(ms, 99):.0f} ms; batch solve {result.solve.status}"
        + ("" if g is None else f", G = {g:.4f} mm"))
    say_outcome([], out.warnings)
    say_outcome(result.notes, result.warnings, "batch solve: ")  # after the decisions'

    for name in ("result.json", "poses.csv", *EXPLORE_FILES):
        if (args.out / name).exists():
            print(args.out / name)
    if not result.solve.success:
        say_failure(f"batch solve: {result.failure}")
        return EXIT_NOT_CONVERGED
    return EXIT_OK


def register(subparsers: Any) -> None:
    """Add ``explore``."""
    p = subparsers.add_parser(
        "explore", help="active exploration of a simulated object by a policy",
        description="Close the loop on the problem's simulated object: the policy chooses "
        "an action, the commanded simulator runs it, the batch estimator updates the "
        "estimate and its posterior, until the probe has travelled --budget-mm. Writes "
        "OUT/contacts.csv (usable by solve), OUT/result.json (a batch solve of the whole "
        "log), OUT/exploration.csv (one row per decision), OUT/exploration.png and "
        "OUT/path.png and OUT/animation.gif (.mp4 without pillow, with ffmpeg).")
    add_problem_args(p)
    p.add_argument("--policy", choices=("contour", "random", "info"), default="info",
                   help="contour: follow the contour; random: random approaches; info: the "
                   "largest expected information gain per mm (default info)")
    p.add_argument("--budget-mm", type=float, required=True, help="probe travel, mm")
    p.add_argument("--seed", type=int, default=0, help="seed of the random policy")
    p.add_argument("--world", choices=("own", "engine"), default="own",
                   help="own: the commanded simulator (the estimator's pushing model); "
                   "engine: the physics engine (MuJoCo) steps the commanded probe")
    p.add_argument("--ccw-only", action="store_true",
                   help="random and info follow counter-clockwise only (default: either "
                   "sense)")
    p.add_argument("--no-animation", action="store_true",
                   help="do not write OUT/animation.gif (or .mp4)")
    p.add_argument("--follow-mm", type=float, default=40.0,
                   help="contour following per planned action, mm (default 40)")
    p.add_argument("--step-mm", type=float, default=1.0, help="probe step, mm (default 1)")
    p.add_argument("--knot-mm", type=float, default=5.0,
                   help="contact travel between the estimator's knots, mm (default 5)")
    p.add_argument("--box", type=float, nargs=4, default=(-150.0, -150.0, 150.0, 150.0),
                   metavar=("X0", "Y0", "X1", "Y1"),
                   help="workspace box the object must stay in, mm (default +-150)")
    add_out_arg(p)
    p.set_defaults(func=cmd_explore)
