"""``tactile-nlp track PROBLEM.yaml --out DIR [--realtime]``: the problem's log replayed as a
stream through the moving-horizon tracker (tactile_nlp.online.tracker).

Writes ``DIR/track.csv`` (one row per update: t, time_s, knot, phase, latency_ms,
delay_ms, iterations, status, the newest knot's pose x, y, theta, c, G_mm of the estimate
so far when the truth is known, the shape s0_x, s0_y, ..., and wall_s: the Unix time of the
publication when following a live source, 0 in a replay; then the posterior band:
band_knot, the knot it was computed at, x_sd, y_sd, theta_sd of the newest pose and
s0_sd, ... of each control point; knots_solved, how many knots the update solved: more
than one where the tracker fell behind and took the pending knots together),
``DIR/result.json`` (the
result record with its ``online`` figures; G uses each knot's pose as last estimated and
the final shape) and ``DIR/track.png`` (G and the outline over time, the delays). Exit
codes as ``solve``: 0 done, 2 bad input, 3 an update failed, the start-up never ended
(the estimates are provisional) or the track is implausible (the batch's blow-up checks on
the final estimate, tactile_nlp.online.track_check: its reason is the failure) or drifts
(its turn departs from the batch solve of the same log, a replay only), 130
interrupted (nothing is written). ``--follow`` (tactile_nlp.online.follow) reads the log as
it is written, or stdin, and ends at SIGINT / SIGTERM (the results are written: that is how
a live run ends), after ``--idle-s`` without a new row, or at the end of stdin.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from tactile_nlp.base.fileio import check_output_dir, write_text_atomic
from tactile_nlp.commands.common import (
    add_out_arg,
    add_problem_args,
    say_failure,
    say_outcome,
)
from tactile_nlp.commands.common import log as _log


def _target_text(p99_ms: float) -> str:
    """Said after the delays where their p99 misses the delay target (track.png draws it)."""
    from tactile_nlp.output.track_figures import TARGET_MS

    return f" (above the {TARGET_MS:g} ms target)" if p99_ms > TARGET_MS else ""


def cmd_track(args: argparse.Namespace) -> int:
    from tactile_nlp.config.problem import load_problem
    from tactile_nlp.estimate.pipeline import load_data
    from tactile_nlp.online.replay import replay
    from tactile_nlp.online.track_check import replay_preamble
    from tactile_nlp.online.tracker import Tracker, TrackerError

    t_start = time.perf_counter()
    if args.source is not None and not args.follow:
        raise TrackerError(f"--source {args.source}: --source names the log to follow: it "
                           "needs --follow (a replay reads data.log)")
    problem = load_problem(args.problem, args.overrides)
    check_output_dir(args.out)  # before the replay (an OutputError: exit 2)
    compiled = None
    if args.compiled is not None:
        from tactile_nlp.export.tracker import compiled_functions

        compiled = compiled_functions(args.compiled)
    if args.follow:
        return _follow(args, problem, Tracker(problem, compiled=compiled), t_start)
    log, truth, _ = load_data(problem)
    said = replay_preamble(problem, log)
    for n in said.notes:
        _log(f"note: {n}")
    n_knots = said.n_knots
    tracker = Tracker(problem, compiled=compiled)
    _log(f"{problem.name}: tracking {len(log)} samples ({n_knots} knots) with a window of "
         f"{tracker.W} knots, solver {tracker.solver_name} ({tracker.max_iter} iterations), "
         f"{'in real time' if args.realtime else 'as fast as possible'} ...")
    history: list[dict[str, Any]] = []
    rep = replay(tracker, log, realtime=args.realtime,
                 observe=_observer(tracker, truth, history, n_knots, len(log)))
    # the notes said above, kept in result.json's notes as well
    # its warnings said with the result's at the end, and kept in result.json
    return _finish(args, problem, tracker, rep, truth, history, t_start, "replay",
                   said.warnings, force=log.force, log=log, notes=said.notes)


def _observer(tracker: Any, truth: Any, history: list[dict[str, Any]], n_knots: int | None,
              n_rows: int | None) -> Any:
    """observe(rep, taken): G so far (with the truth) into ``history``, a progress line a
    second."""
    from tactile_nlp.estimate.metrics import G_metric

    last_line = [0.0]
    rows = tracker.knot_rows

    def observe(rep: Any, taken: int) -> None:
        u = rep.updates[-1]
        g = None
        k = u.state.knot + 1
        if truth is not None and rows()[k - 1] < len(truth.poses):
            g = G_metric(u.state.shape, tracker.knot_poses()[:k], truth.vertices,
                         truth.poses[rows()[:k]])
        history.append({"G_mm": g, "true_pose": None if truth is None or rows()[k - 1] >= len(
            truth.poses) else truth.poses[rows()[u.state.knot]]})
        now = time.perf_counter()
        if now - last_line[0] > 1.0 or taken == n_rows:
            last_line[0] = now
            delays = np.array([v.delay_ms for v in rep.updates])
            gtxt = "" if g is None else f", G so far {g:.4g} mm"
            of = "" if n_knots is None else f"/{n_knots}"
            _log(f"track: knot {k}{of}, t {u.t:g}, {u.state.phase}, "
                 f"delay p50 {np.median(delays):.1f} ms, p99 {np.percentile(delays, 99):.1f} "
                 f"ms{gtxt}")

    return observe


def _follow(args: argparse.Namespace, problem: Any, tracker: Any, t_start: float) -> int:
    """``--follow``: the source as it grows (tactile_nlp.online.follow); the truth from its true_*
    columns, where every row has them."""
    from tactile_nlp.estimate.outcome import Truth
    from tactile_nlp.online import track_check
    from tactile_nlp.online.follow import LineSource, follow
    from tactile_nlp.online.tracker import TrackerError

    src = args.source or problem.log_path()
    if src is None:
        raise TrackerError(f"{problem.source}: --follow needs a log to follow: data.log or "
                           "--source FILE (- for stdin)")
    path = None if str(src) == "-" else Path(src)
    if path is not None and not path.is_file():
        raise TrackerError(f"{path}: --follow: no such file")
    _log(f"{problem.name}: following {'stdin' if path is None else path} with a window of "
         f"{tracker.W} knots (ends at SIGINT / SIGTERM or after {args.idle_s:g} s without a "
         "new row) ...")
    history: list[dict[str, Any]] = []

    def printed(u: Any) -> None:  # the current estimate, one line an update
        s = u.state
        print(f"{s.knot},{u.t!r},{s.phase},{s.pose[0]:.4f},{s.pose[1]:.4f},{s.pose[2]:.6f},"
              f"{s.c:.4f}", flush=True)

    rep, parser, err = follow(tracker, LineSource(path), args.idle_s, args.stall_s,
                              _observer(tracker, None, history, None, None), printed)
    if err is not None:
        raise TrackerError(f"{'stdin' if path is None else path}: {err}")
    truth = None
    if (parser.true_poses and len(parser.true_poses) == tracker.stream.rows_given
            and problem.object_given):  # the default square is not the logged outline
        truth = Truth(problem.object.vertices(), np.array(parser.true_poses))
    n, unit = tracker.stream.rows_given, problem.online.time_unit_s
    if n > 1 and rep.duration_s > 0:  # the mean spacing of the rows taken
        warning = track_check.time_unit_warning(np.linspace(0.0, rep.duration_s / unit, n),
                                                unit)
        if warning:
            _log(f"WARNING: {warning}")
    source = f"follow {'stdin' if path is None else path}"
    return _finish(args, problem, tracker, rep, truth, history, t_start, source)


def _finish(args: argparse.Namespace, problem: Any, tracker: Any, rep: Any, truth: Any,
            history: list[dict[str, Any]], t_start: float, source: str,
            data_warnings: list[str] | None = None, force: Any = None,
            log: Any = None, notes: list[str] | None = None) -> int:
    """The record (:func:`tactile_nlp.online.track_check.track_result`: the checks, the
    warnings) and the files of a replay or a follow; the exit code.
    ``data_warnings``: what the data checks said of a replayed log (no failure);
    ``force``: the log's force stream, for the force check on the track; ``log``: the
    replayed log, for the drift check (the batch solve of it; None: not made); ``notes``:
    what was said on stderr as a note before the replay, kept in result.json's notes."""
    from tactile_nlp.commands.solve import pose_errors_text
    from tactile_nlp.estimate.metrics import G_metric
    from tactile_nlp.online.track_check import track_result

    if truth is not None and all(h["G_mm"] is None for h in history):  # followed: G after
        rows = tracker.knot_rows()
        for u, h in zip(rep.updates, history):
            k = u.state.knot + 1
            h["true_pose"] = truth.poses[rows[u.state.knot]]
            h["G_mm"] = G_metric(u.state.shape, tracker.knot_poses()[:k], truth.vertices,
                                 truth.poses[rows[:k]])
    result = track_result(problem, tracker, rep, truth, log, force, data_warnings, notes,
                          source, started=t_start, say=_log)
    if tracker.start_up_note:  # which start-up batch the tracking phase started from
        _log(f"note: {tracker.start_up_note}")
    files = write_outputs(args.out, rep, history, tracker, result, truth,
                          plots=not args.no_plots)
    o = result.online
    gtxt = "" if result.G_mm is None else f", G = {result.G_mm:.4f} mm"
    _log(f"{o.updates} updates in {o.compute_s:.2f} s for {o.duration_s:.1f} s of recording "
         f"({o.duration_s / max(o.compute_s, 1e-9):.1f}x real time), delay p50 "
         f"{o.latency_ms.p50:.1f} ms, p99 {o.latency_ms.p99:.1f} ms"
         f"{_target_text(o.latency_ms.p99)}, max {o.latency_ms.max:.0f} ms{gtxt}"
         f"{pose_errors_text(result.metrics)}")
    f = o.faults
    if f is not None and any(v for v in vars(f).values()):
        _log("stream: " + ", ".join(f"{k} {v:g}" for k, v in vars(f).items() if v))
    for p in files:
        print(p)
    # the settings a physics profile gave the problem (or that differ from its own)
    say_outcome(list(problem.profile_notes), result.warnings)
    if not result.success:
        say_failure(result.failure)
        return 3
    return 0


def write_outputs(out: Path, rep: Any, history: list[dict[str, Any]], tracker: Any,
                  result: Any, truth: Any, plots: bool = True) -> list[Path]:
    """track.csv, result.json and (``plots``) track.png, moved into ``out`` together
    (result.json last; :func:`tactile_nlp.base.fileio.staged_outputs`): an interrupted run
    replaces nothing, and a run without plots removes the previous run's figure."""
    from tactile_nlp.base.fileio import staged_outputs
    from tactile_nlp.output.report import RESULT_FILES

    with staged_outputs(out, RESULT_FILES, last="result.json") as stage:
        names = _write_track_files(stage, rep, history, tracker, result, truth, plots)
    return [Path(out) / n for n in names]


def _write_track_files(out: Path, rep: Any, history: list[dict[str, Any]], tracker: Any,
                       result: Any, truth: Any, plots: bool) -> list[str]:
    """Write the track's files into ``out`` (a staging folder); returns their names."""
    unit = tracker.problem.online.time_unit_s
    t0 = rep.updates[0].t if rep.updates else 0.0
    n = len(rep.final.shape)
    head = ["t", "time_s", "knot", "phase", "latency_ms", "delay_ms", "iterations", "status",
            "x", "y", "theta", "c", "G_mm"] + [f"s{i}_{a}" for i in range(n) for a in "xy"] + [
            "wall_s", "band_knot", "x_sd", "y_sd", "theta_sd"] + [f"s{i}_sd" for i in range(n)] + [
            "knots_solved"]
    text = io.StringIO()
    w = csv.writer(text, lineterminator="\n")
    w.writerow(head)
    for u, h in zip(rep.updates, history):
        s = u.state
        g = "" if h["G_mm"] is None else repr(h["G_mm"])
        w.writerow([repr(u.t), repr((u.t - t0) * unit), s.knot, s.phase, f"{u.latency_ms:.4f}",
                    f"{u.delay_ms:.4f}", s.iterations, s.status, *map(repr, s.pose.tolist()),
                    repr(s.c), g, *map(repr, s.shape.ravel().tolist()), repr(u.wall_s),
                    s.band_knot, *_cells(s.pose_sd, 3), *_cells(s.shape_sd_mm, n),
                    u.knots_solved])
    files = [write_text_atomic(out / "track.csv", text.getvalue())]
    files.append(write_text_atomic(out / "result.json",
                                   json.dumps(result.to_dict(), indent=1) + "\n"))
    if plots:
        from tactile_nlp.output.style import failure_mark
        from tactile_nlp.output.track_figures import Instant, plot_track

        instants = [Instant((u.t - t0) * unit, u.delay_ms, u.state.phase, u.state.shape,
                            u.state.pose, h["G_mm"], h["true_pose"], u.state.shape_sd_mm,
                            u.state.pose_sd)
                    for u, h in zip(rep.updates, history)]
        # each knot's turn as last estimated (what the drift check compares), at the time
        # of the update that first published it
        when: dict[int, float] = {}
        for u in rep.updates:
            when.setdefault(int(u.state.knot), (u.t - t0) * unit)
        poses = np.asarray(tracker.knot_poses(), dtype=float)
        knots = sorted(k for k in when if 0 <= k < len(poses))
        turns = (np.array([when[k] for k in knots]), poses[knots, 2]) if knots else None
        online = getattr(result, "online", None)
        drift = getattr(online, "drift", None)
        with failure_mark(result.failure):  # a failed run's figure says so
            plot_track(out / "track.png", instants, None if truth is None else truth.vertices,
                       knot_turns=turns, drift=drift if isinstance(drift, dict) else None)
    return [Path(f).name for f in files] + (["track.png"] if plots else [])


def _cells(values: Any, n: int) -> list[str]:
    """n CSV cells of a band (empty: none computed, or a known outline)."""
    return [""] * n if values is None else [repr(float(v)) for v in values]


def register(subparsers: Any) -> None:
    """Add the ``track`` sub-command."""
    p = subparsers.add_parser(
        "track", help="replay the problem's log through the online tracker",
        description="Replay the problem's contact log (data.log, or data.simulate's) as a "
        "stream through the moving-horizon tracker (settings: the online section) and write "
        "OUT/track.csv (one row per update), OUT/result.json (with online: updates, rate, "
        "delays, window) and OUT/track.png. Exit code 3 if an update failed, the start-up "
        "never ended or the track is implausible (it blew up, outran the probe or turned "
        "across a gap further than the probe could turn it) or drifts (at the end of a "
        "replay the batch solves the same log: the track's turn departs from the batch's by "
        "more than online.drift_check_deg).")
    add_problem_args(p)
    add_out_arg(p)
    p.add_argument("--realtime", action="store_true",
                   help="deliver the samples at their recorded rate (online.time_unit_s "
                   "seconds per unit of t), not as fast as the tracker takes them")
    p.add_argument("--compiled", type=Path, default=None, metavar="DIR",
                   help="the window's functions from the library `tactile-nlp "
                   "export-tracker` compiled into DIR")
    p.add_argument("--no-plots", action="store_true", help="skip the figure")
    p.add_argument("--follow", action="store_true",
                   help="follow the log while it is written (tail semantics; one line an "
                   "update on stdout: knot,t,phase,x,y,theta,c); ends at SIGINT / SIGTERM "
                   "with the results written, or after --idle-s without a new row")
    p.add_argument("--source", default=None, metavar="FILE",
                   help="with --follow: the file to follow (default: data.log), - for stdin")
    p.add_argument("--idle-s", type=float, default=10.0, metavar="S",
                   help="with --follow: end after S seconds without a new row (default 10)")
    p.add_argument("--stall-s", type=float, default=0.5, metavar="S",
                   help="with --follow: a wait longer than S seconds for a new row is "
                   "counted as a stall (default 0.5)")
    p.set_defaults(func=cmd_track)
