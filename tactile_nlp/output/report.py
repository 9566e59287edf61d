"""Writing results: result.json, poses CSV, figures, all or nothing.

A run's files are written into a staging folder inside the output folder and moved into
place together when all are written (:func:`tactile_nlp.base.fileio.staged_outputs`, result.json
last): an error or an interrupt while drawing the figures leaves the previous run's files as
they were, and a run that writes fewer files (``--no-plots``) removes the previous run's
figures instead of leaving them beside a result they do not show.

matplotlib is imported only where a figure is drawn (:mod:`tactile_nlp.output.figures`, imported
inside the functions that plot): a solve without figures, a sweep worker or the bench does
not pay its import.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from tactile_nlp.base.fileio import staged_outputs, write_json_atomic, write_text_atomic
from tactile_nlp.data.contact_log import ContactLog, save_csv
from tactile_nlp.estimate.continuation import interpolate_poses
from tactile_nlp.estimate.outcome import Estimate, Truth

SIMULATION_FILES = ("contacts.csv", "contacts.png")  # what `simulate` writes
FIGURES = ("initial_guess.png", "estimate.png", "instants.png")  # a solve's figures
POSE_BANDS = "poses.png"  # the poses with 2-sigma bands (and their errors, with a truth)
ESTIMATE_FILES = ("result.json", "poses.csv", *FIGURES, POSE_BANDS)  # what `solve` writes
# what `solve --calibration-check` adds, after the result (written apart, not recorded as
# the tool's: a later run leaves it)
CALIBRATION_CHECK = "calibration_check.json"
TRACK_FILES = ("track.csv", "track.png")  # what `track` writes beside result.json
PUSHES_FILES = ("shape.png", "poses")  # ... a solve of several logs (data.logs)
EXPLORE_RESULT_FILES = ("exploration.csv", "exploration.png", "path.png", "animation.gif",
                        "animation.mp4")  # ... `explore`, besides its log and the solve's
# every command's result files that are never a run's input: a run that writes a
# result.json removes those an earlier run of any of them left (the tool's own, unchanged
# since: staged_outputs), so a track into a solve's folder leaves no solve poses.csv beside
# its result.json. Not the logs (contacts.csv): a folder's log may be what the run reads
RESULT_FILES = (*ESTIMATE_FILES, *TRACK_FILES, *PUSHES_FILES, *EXPLORE_RESULT_FILES)


POSES_HEADER = "knot,t,x,y,theta,sample"  # units: see POSES_COLUMNS (docs/data.md)
POSES_COLUMNS = {
    "knot": "knot number, 0 .. K-1 (one row a knot)",
    "t": "the log's t column at the knot (s for a recorded log; the step for a simulated one)",
    "x": "pose x of the object frame (the estimated centroid) in the world, mm",
    "y": "pose y, mm",
    "theta": "pose angle, rad",
    "sample": "the log row (0-based) the knot sits on",
}


def write_poses_csv(path: Path, result: Estimate, log: ContactLog) -> None:
    """Estimated poses per knot: knot number, the log's t, x, y (mm), theta (rad) and the
    log row (``sample``), appended last so that scripts reading x, y, theta by position
    keep working."""
    knots = np.asarray(result.knots)
    t = np.asarray(log.t, dtype=float)[knots]
    lines = [POSES_HEADER] + [
        f"{k},{_shortest(t[k])},{','.join(_shortest(v) for v in result.poses[k])},"
        f"{int(knots[k])}" for k in range(len(knots))]
    write_text_atomic(path, "\n".join(lines) + "\n")


def _shortest(v: float) -> str:
    """The shortest text that reads back as ``v`` (0.04, not 0.040000000000000001; 3 for
    a whole number)."""
    s = repr(float(v))
    return s[:-2] if s.endswith(".0") else s


def write_simulation(out: Path, log: ContactLog, truth: Truth | None) -> list[Path]:
    """contacts.csv and the Fig. 2b picture of a (simulated) log, moved into ``out``
    together."""
    from tactile_nlp.output import figures as plotting

    with staged_outputs(out, SIMULATION_FILES) as stage:
        save_csv(log, stage / "contacts.csv")
        plotting.plot_contacts(
            stage / "contacts.png",
            log.contact,
            log.normal,
            probe=log.probe,
            true_vertices=None if truth is None else truth.vertices,
            true_poses=None if truth is None else truth.poses,
        )
    return [out / name for name in SIMULATION_FILES]


def write_estimate(
    out: Path,
    summary: dict[str, Any],
    result: Estimate,
    log: ContactLog,
    truth: Truth | None,
    probe_radius: float,
    plots: bool = True,
) -> list[Path]:
    """result.json, poses.csv and (optionally) the paper's Fig. 2c/2d and Fig. 7, moved into
    ``out`` together (result.json last); the previous run's figures go when ``plots`` is
    off."""
    with staged_outputs(out, RESULT_FILES, last="result.json") as stage:
        names = write_estimate_files(stage, summary, result, log, truth, probe_radius, plots)
    return [out / name for name in names]


def write_estimate_files(
    folder: Path,
    summary: dict[str, Any],
    result: Estimate,
    log: ContactLog,
    truth: Truth | None,
    probe_radius: float,
    plots: bool = True,
    with_result: bool = True,
) -> list[str]:
    """Write a solve's files into ``folder`` as they come (result.json too with
    ``with_result``); returns their names. The figures carry the 2-sigma ellipses and
    bands, and poses.png (the poses with their 2-sigma bands; with a truth, their errors
    too) is drawn, where the result has its uncertainty."""
    written = ["poses.csv"]
    if with_result:
        write_json_atomic(folder / "result.json", summary)
        written.insert(0, "result.json")
    write_poses_csv(folder / "poses.csv", result, log)
    if not plots:
        return written
    from tactile_nlp.output.style import failure_mark

    with failure_mark(summary.get("failure")):  # a failed solve's figures say so
        return written + _write_figures(folder, summary, result, log, truth, probe_radius)


def _write_figures(folder: Path, summary: dict[str, Any], result: Estimate, log: ContactLog,
                   truth: Truth | None, probe_radius: float) -> list[str]:
    """The solve's figures (see :func:`write_estimate_files`); returns their names."""
    from tactile_nlp.output import figures as plotting

    written: list[str] = []

    k = result.knots
    contact, probe = log.contact[k], log.probe[k]
    guess_poses = guess_poses_at_knots(result)
    tv = None if truth is None else truth.vertices
    tp = None if truth is None else truth.poses[k]
    t_mid = len(k) // 2
    common = dict(true_vertices=tv, true_poses=tp)
    unc = result.uncertainty
    idx = [int(i) for i in np.linspace(0, len(k) - 1, 8)]
    cov = None
    if result.posterior is not None:
        cov = {t: result.posterior.world_shape_cov(t, result.shape, result.poses[t])
               for t in {t_mid, *idx}}
    at = _knot_label(log, k, t_mid)
    band = "pose" if summary.get("mode") == "P" else "shape"  # mode P: the outline is known
    plotting.plot_instant(
        folder / "initial_guess.png", t_mid, contact, probe, probe_radius,
        result.guess.shape, guess_poses, title=f"Initial guess, {at}", subject="guess",
        **common,
    )
    plotting.plot_instant(
        folder / "estimate.png", t_mid, contact, probe, probe_radius, result.shape, result.poses,
        guess_shape=result.guess.shape, guess_poses=guess_poses,
        title=f"Estimate, {at}" + ("" if summary.get("G_mm") is None  # no truth, no G
                                    else f" (G = {_fmt(summary['G_mm'])} mm)"), shape_cov=cov,
        band=band, **common,
    )
    vs = "estimate (solid) vs truth (dashed)" if tv is not None else "estimate"
    plotting.plot_instants(
        folder / "instants.png", idx, contact, probe, probe_radius, result.shape, result.poses,
        title=f"{summary['problem']}: {vs}", shape_cov=cov,
        panel_titles=[_knot_label(log, k, i) for i in idx], band=band, **common,
    )
    written += list(FIGURES)
    if unc is not None:
        from tactile_nlp.output.uncertainty_figures import (
            band_caption,
            band_caveat,
            plot_pose_bands,
            time_axis_label,
        )
        from tactile_nlp.posterior.uncertainty import truth_in_gauge

        # the pose errors need the true poses only: a log's true_* columns serve without an
        # outline (no G then, but the errors against the bands are the figure's point)
        tq = tp if tp is not None or log.true_pose is None else np.asarray(log.true_pose)[k]
        true = None if tq is None else truth_in_gauge(tq, result.poses)
        err = None if true is None else result.poses - true
        what = "poses, their errors and" if err is not None else "estimated poses and their"
        m = summary.get("metrics") or {}
        rmse = ("" if err is None or m.get("translation_rmse_mm") is None
                or m.get("rotation_rmse_deg") is None else
                f" (pose RMSE {m['translation_rmse_mm']:.2f} mm / "
                f"{m['rotation_rmse_deg']:.2f} deg)")
        plot_pose_bands(folder / POSE_BANDS, log.t[k], result.poses, np.asarray(unc.poses_std),
                        err, true, title=f"{summary['problem']}: {what} 2-sigma bands{rmse}\n"
                        + band_caption(unc) + "\n" + band_caveat(unc, summary.get("settings")),
                        xlabel=time_axis_label(summary.get("settings")))
        written.append(POSE_BANDS)
    return written


def guess_poses_at_knots(result: Estimate) -> np.ndarray:
    """The initial guess's poses at the estimate's knots. A coarse stage's guess (the start
    of the whole chain of solves) was made on that stage's knots; it is interpolated onto
    the final ones (:func:`~tactile_nlp.estimate.continuation.interpolate_poses`)."""
    g = result.guess
    if g.knots is None or np.array_equal(g.knots, result.knots):
        return g.poses
    return interpolate_poses(g.knots, g.poses, result.knots)


def _knot_label(log: ContactLog, knots: np.ndarray, i: int) -> str:
    """'knot i of K (t = ...)': the knot number and the log's time at it."""
    return f"knot {i} of {len(knots)} (t = {float(log.t[knots[i]]):.6g})"


def _noise_words(unc: Any) -> str:
    """Where the band's noise levels came from, in a few words (the uncertainty record's
    residual_std_source: each group's residuals or the settings)."""
    sources = sorted(set(dict(getattr(unc, "residual_std_source", {}) or {}).values()))
    return "noise from " + " and ".join(sources) if sources else "noise as configured"


def _fmt(v: float | None) -> str:
    return "n/a" if v is None else f"{v:.3f}"
