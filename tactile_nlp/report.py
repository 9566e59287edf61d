"""Writing results: result.json, poses CSV, figures, all or nothing.

A run's files are written into a staging folder inside the output folder and moved into
place together when all are written (:func:`tactile_nlp.fileio.staged_outputs`, result.json
last): an error or an interrupt while drawing the figures leaves the previous run's files as
they were, and a run that writes fewer files (``--no-plots``) removes the previous run's
figures instead of leaving them beside a result they do not show.

matplotlib is imported only where a figure is drawn (:mod:`tactile_nlp.plotting`, imported
inside the functions that plot): a solve without figures, a sweep worker or the bench does
not pay its import.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from tactile_nlp.contact_log import ContactLog, save_csv
from tactile_nlp.continuation import interpolate_poses
from tactile_nlp.fileio import staged_outputs, write_json_atomic
from tactile_nlp.pipeline import Estimate, Truth

SIMULATION_FILES = ("contacts.csv", "contacts.png")  # what `simulate` writes
FIGURES = ("initial_guess.png", "estimate.png", "instants.png")  # a solve's figures
POSE_BANDS = "poses.png"  # pose errors and 2-sigma bands (a result with its uncertainty)
ESTIMATE_FILES = ("result.json", "poses.csv", *FIGURES, POSE_BANDS)  # what `solve` writes


def write_poses_csv(path: Path, result: Estimate, log: ContactLog) -> None:
    """Estimated poses per knot: knot, t, x, y, theta (mm, rad)."""
    rows = np.column_stack([result.knots, log.t[result.knots], result.poses])
    header = "knot,t,x,y,theta"
    np.savetxt(path, rows, delimiter=",", header=header, comments="", fmt="%.17g")


def write_simulation(out: Path, log: ContactLog, truth: Truth | None) -> list[Path]:
    """contacts.csv and the Fig. 2b picture of a (simulated) log, moved into ``out``
    together."""
    from tactile_nlp import plotting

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
    with staged_outputs(out, ESTIMATE_FILES, last="result.json") as stage:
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
    bands, and poses.png (pose errors, 2-sigma bands) is drawn, where the result has its
    uncertainty."""
    written = ["poses.csv"]
    if with_result:
        write_json_atomic(folder / "result.json", summary)
        written.insert(0, "result.json")
    write_poses_csv(folder / "poses.csv", result, log)
    if not plots:
        return written
    from tactile_nlp import plotting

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
    plotting.plot_instant(
        folder / "initial_guess.png", t_mid, contact, probe, probe_radius,
        result.guess.shape, guess_poses, title=f"Initial guess, t = {t_mid}", **common,
    )
    plotting.plot_instant(
        folder / "estimate.png", t_mid, contact, probe, probe_radius, result.shape, result.poses,
        guess_shape=result.guess.shape, guess_poses=guess_poses,
        title=f"Estimate, t = {t_mid} (G = {_fmt(summary.get('G_mm'))} mm)", shape_cov=cov,
        **common,
    )
    plotting.plot_instants(
        folder / "instants.png", idx, contact, probe, probe_radius, result.shape, result.poses,
        title=f"{summary['problem']}: estimate (solid) vs truth (dashed)", shape_cov=cov,
        **common,
    )
    written += list(FIGURES)
    if unc is not None:
        from tactile_nlp.uncertainty import truth_in_gauge
        from tactile_nlp.uncertainty_plots import band_caption, plot_pose_bands

        err = None if tp is None else result.poses - truth_in_gauge(tp, result.poses)
        plot_pose_bands(folder / POSE_BANDS, log.t[k], np.asarray(unc.poses_std), err,
                        title=f"{summary['problem']}: pose errors and 2-sigma bands\n"
                        + band_caption(unc))
        written.append(POSE_BANDS)
    return written


def guess_poses_at_knots(result: Estimate) -> np.ndarray:
    """The initial guess's poses at the estimate's knots. A coarse stage's guess (the start
    of the whole chain of solves) was made on that stage's knots; it is interpolated onto
    the final ones (:func:`~tactile_nlp.continuation.interpolate_poses`)."""
    g = result.guess
    if g.knots is None or np.array_equal(g.knots, result.knots):
        return g.poses
    return interpolate_poses(g.knots, g.poses, result.knots)


def _fmt(v: float | None) -> str:
    return "n/a" if v is None else f"{v:.3f}"
