"""The tracker's figure: the shape estimate converging over time (G and the published
band, and the estimated outline with its band at a few instants against the truth) and
the delay of every update against the delay target.

One PNG a call, returned as a ``Path``; mm, rad and seconds. Imported only when figures
are asked for (matplotlib is not loaded by a run without them).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from tactile_nlp.model.geometry import to_world  # noqa: E402

DPI = 120
TARGET_MS = 20.0  # the delay target: a knot's estimate within 20 ms of its last sample (p99)


@dataclass
class Instant:
    """One published update as the figure draws it."""

    time_s: float  # since the first sample
    delay_ms: float
    phase: str
    shape: np.ndarray  # (N, 2) object frame
    pose: np.ndarray  # (3,) of the newest knot
    G_mm: float | None = None  # of the estimate so far (None: no truth)
    true_pose: np.ndarray | None = None  # (3,) of the newest knot
    band_mm: np.ndarray | None = None  # (N,) published sd of each control point (None: none)
    # (3,) published sd of the newest pose: x, y mm, theta rad (None: none; mode P publishes
    # only this band)
    pose_sd: np.ndarray | None = None


def _closed(p: np.ndarray) -> np.ndarray:
    return np.vstack([p, p[:1]])


def plot_track(path: str | Path, instants: Sequence[Instant],
               true_vertices: np.ndarray | None = None, n_shapes: int = 4,
               batch_G_mm: float | None = None,
               knot_turns: tuple[np.ndarray, np.ndarray] | None = None,
               drift: dict[str, Any] | None = None) -> Path:
    """G over time, the turn (theta) over time, the delay over time and the outline at
    ``n_shapes`` instants (the end of the start-up, then evenly to the last update), in the
    world at the newest knot; the published bands: the shape's (the control points' sd) and
    the newest pose's (its position sd and turn sd over time, and an ellipse of its position
    about the centroid with the outline turned by its turn sd in the outline panels).
    ``knot_turns``: (time s, theta rad) of each knot as last estimated (what the drift
    check compares with the batch); ``drift``: result.json's ``online.drift`` (the check's
    finding, said in the turn panel's title)."""
    t = np.array([i.time_s for i in instants])
    delay = np.array([i.delay_ms for i in instants])
    tracking = np.array([i.phase == "tracking" for i in instants])
    fig = plt.figure(figsize=(14, 7.6))
    grid = fig.add_gridspec(2, n_shapes, hspace=0.35, wspace=0.3)
    # the top panels with room between them for the y-labels and the log ticks (on the
    # outline panels' spacing the delay panel's label was drawn inside the G panel)
    top = grid[0, :].subgridspec(1, 3, wspace=0.3)
    ax_g = fig.add_subplot(top[0, 0])
    ax_l = fig.add_subplot(top[0, 2])
    ax_th = fig.add_subplot(top[0, 1])  # created third: fig.axes[2], the outlines from [3]
    g = np.array([np.nan if i.G_mm is None else i.G_mm for i in instants])
    band = np.array([np.nan if i.band_mm is None or not len(i.band_mm) else
                     float(np.median(i.band_mm)) for i in instants])
    if np.isfinite(g).any():
        if (~tracking).any():  # mode P has no start-up
            ax_g.semilogy(t[~tracking], g[~tracking], ".", ms=3, color="tab:orange",
                          label="G, start-up (growing window)")
        ax_g.semilogy(t[tracking], g[tracking], "-", color="tab:blue", label="G, tracking")
        if batch_G_mm is not None:
            ax_g.axhline(batch_G_mm, color="black", ls="--", lw=1, label="batch, whole log")
    if np.isfinite(band).any():
        ax_g.semilogy(t, band, "-", lw=1, color="tab:green",
                      label="published band (median sd)")
    pose_sd = np.array([np.full(3, np.nan) if i.pose_sd is None else
                        np.asarray(i.pose_sd, dtype=float) for i in instants]).reshape(-1, 3)
    position_sd = np.max(pose_sd[:, :2], axis=1) if len(pose_sd) else pose_sd[:, 0]
    # the pose band where no shape band is published (mode P: the outline is known)
    pose_band = not np.isfinite(band).any() and bool(np.isfinite(position_sd).any())
    if pose_band:
        ax_g.semilogy(t, position_sd, "-", lw=1, color="tab:green",
                      label="pose band: position sd (mm, the larger of x, y)")
        ax_g.semilogy(t, np.degrees(pose_sd[:, 2]), ":", lw=1.2, color="tab:green",
                      label="pose band: turn sd (deg)")
    if np.isfinite(g).any() or np.isfinite(band).any() or pose_band:
        # headroom above the curves for the legend: drawn over them, it hid the first
        # published values (the pose band starts high and falls)
        lo, hi = ax_g.get_ylim()
        ax_g.set_ylim(lo, hi * (hi / lo) ** 0.7)
        ax_g.legend(fontsize=8, loc="upper right", framealpha=0.9)
    clock = "time (s, the replay's clock:\nonline.time_unit_s per unit of t)"
    banded = " and the band" if np.isfinite(band).any() else (
        " and the pose band" if pose_band else "")
    ax_g.set(xlabel=clock, ylabel="mm, deg" if pose_band else "mm",
             title="G (the shape now, each knot's pose as last\nestimated)" + banded
             if np.isfinite(g).any() else (
                 "the published pose band (the newest pose's sd;\nno G: no true poses)"
                 if pose_band else "the published band (median sd of the control\n"
                 "points; no G: the problem gives no true outline)"))
    ax_l.plot(t, delay, ".", ms=3, color="tab:blue")
    if len(delay):
        ax_l.axhline(np.percentile(delay, 99), color="tab:red", lw=1,
                     label=f"p99 {np.percentile(delay, 99):.1f} ms")
    missed = len(delay) and np.percentile(delay, 99) > TARGET_MS
    ax_l.axhline(TARGET_MS, color="black", ls="--", lw=1,
                 label=f"target: p99 at most {TARGET_MS:g} ms" + (" (missed)" if missed else ""))
    ax_l.set_yscale("log")
    ax_l.set(xlabel=clock, ylabel="delay (ms)",
             title="last sample of a knot -> its estimate")
    # beside the panel, not over it: the largest delays (the start-up batch) sit in a corner
    ax_l.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    _turn_panel(ax_th, instants, t, tracking, knot_turns, drift, clock)
    for ax in (ax_g, ax_l, ax_th):
        ax.grid(True, lw=0.4, alpha=0.4)
    legend: dict[str, Any] = {}
    for k, idx in enumerate(_instants(tracking, n_shapes)):
        ax = fig.add_subplot(grid[1, k])
        it = instants[idx]
        world = to_world(it.shape, it.pose)
        est = _closed(world)
        ax.plot(est[:, 0], est[:, 1], "-o", ms=3, color="tab:blue", label="estimate")
        shown = [world]
        if true_vertices is not None and it.true_pose is not None:
            tru = _closed(to_world(np.asarray(true_vertices, float), it.true_pose))
            ax.plot(tru[:, 0], tru[:, 1], "--", color="black", lw=1.2, label="truth")
            shown.append(tru)
        half = _view(ax, np.vstack(shown))
        if it.band_mm is not None:  # BAND_SIGMAS sd about each control point
            from tactile_nlp.output.style import BAND_SCALE, BAND_SIGMAS, band_note

            sds = np.asarray(it.band_mm, dtype=float)
            ok = np.isfinite(sds)
            note = band_note(BAND_SIGMAS * float(np.max(sds[ok])) if ok.any() else None)
            for (x, y), sd in zip(world, it.band_mm):
                # a circle wider than the view would paint the panel over: the title says it
                if np.isfinite(sd) and BAND_SIGMAS * BAND_SCALE * sd <= half:
                    ax.add_patch(plt.Circle(
                        (x, y), BAND_SIGMAS * BAND_SCALE * sd, color="tab:green", alpha=0.18,
                        lw=0, label=f"±{BAND_SIGMAS:g}σ ({note})" if x == world[0, 0] else None))
        label = "" if it.G_mm is None else f", G {it.G_mm:.3g} mm"
        if it.band_mm is None and it.pose_sd is not None:
            label += _pose_band(ax, it, half)
        sd = np.asarray(it.band_mm if it.band_mm is not None else [], dtype=float)
        sd = sd[np.isfinite(sd)]
        if len(sd) and 2 * sd.max() > half:  # a band wider than the view: said, not drawn
            label += f", 2 sd up to {2 * sd.max():.3g} mm"
        from tactile_nlp.output.style import wrap_title

        ax.set_title(wrap_title(f"{it.time_s:.1f} s, {it.phase}{label}", 30), fontsize=8)
        ax.set_xlabel("x (mm)")
        ax.grid(True, lw=0.4, alpha=0.4)
        if k == 0:
            ax.set_ylabel("y (mm)")
        for h, lab in zip(*ax.get_legend_handles_labels()):  # each kind once, any panel's
            legend.setdefault(lab.split(" (")[0], []).append((lab, h))
    if legend:  # one legend for the instants, below them (not over an outline)
        from tactile_nlp.output.style import band_note

        # a band's label names its panel's widest band: where the panels differ, the kind
        labels = [e[0][0] if len({lab for lab, _ in e}) == 1 else f"{k} ({band_note()})"
                  for k, e in legend.items()]
        fig.legend([e[0][1] for e in legend.values()], labels, fontsize=8,
                   loc="upper center", bbox_to_anchor=(0.5, 0.07), ncol=3, frameon=False)
    from tactile_nlp.output.style import save_figure

    return save_figure(fig, path)


def _turn_panel(ax: Any, instants: Sequence[Instant], t: np.ndarray, tracking: np.ndarray,
                knot_turns: tuple[np.ndarray, np.ndarray] | None,
                drift: dict[str, Any] | None, clock: str) -> None:
    """The newest knot's turn as published at each update (the start-up's dots, then the
    tracking's line), each knot's as last estimated, the truth's; the drift check's
    finding in the title (red where it flagged the track)."""
    if not len(instants):
        return
    theta = np.degrees(np.unwrap([float(i.pose[2]) for i in instants]))
    if (~tracking).any():
        ax.plot(t[~tracking], theta[~tracking], ".", ms=3, color="tab:orange",
                label="start-up (newest knot)")
    if tracking.any():
        ax.plot(t[tracking], theta[tracking], "-", lw=2.4, alpha=0.5, color="tab:blue",
                label="tracking (newest knot, as published)")
    if knot_turns is not None and len(knot_turns[0]):
        ax.plot(knot_turns[0], np.degrees(np.unwrap(knot_turns[1])), "-", lw=0.8,
                color="tab:purple", label="each knot as last estimated")
    true = [(ti, float(i.true_pose[2])) for ti, i in zip(t, instants) if i.true_pose is not None]
    if true:
        tt, th = np.array(true).T
        ax.plot(tt, np.degrees(np.unwrap(th)), "--", lw=1.0, color="black", label="truth")
    title, color = "the turn (theta)", "black"
    if drift and drift.get("checked"):
        ok = bool(drift.get("ok"))
        title += (f"; drift check: up to {drift['theta_max_deg']:.2f} deg from the batch "
                  f"(limit {drift['limit_deg']:g} deg){'' if ok else ': drifting'}")
        color = "black" if ok else "tab:red"
    elif drift:
        title += "; drift not checked (the batch solve is no success)"
    from tactile_nlp.output.style import wrap_title

    ax.set_title(wrap_title(title, 42), color=color)
    ax.set(xlabel=clock, ylabel="theta (deg)")
    ax.legend(fontsize=8, loc="best", framealpha=0.9)


def _pose_band(ax: Any, it: Instant, half: float) -> str:
    """The newest pose's band in an outline panel: the ellipse of +-BAND_SIGMAS sd of its
    position about the centroid and the outline turned by +-BAND_SIGMAS sd of its turn
    (about the centroid), each where it fits the view; returns the title's words."""
    from matplotlib.patches import Ellipse

    from tactile_nlp.output.style import BAND_SCALE, BAND_SIGMAS, band_note

    sd = np.asarray(it.pose_sd, dtype=float)
    if not np.isfinite(sd).all():
        return ""
    k = BAND_SIGMAS * BAND_SCALE
    w, h = 2 * k * sd[0], 2 * k * sd[1]
    text = f", pose ±{BAND_SIGMAS:g}σ {BAND_SIGMAS * max(sd[:2]):.2g} mm / " \
           f"{np.degrees(BAND_SIGMAS * sd[2]):.2g} deg"
    if max(w, h) <= 2 * half:  # an ellipse wider than the view: said, not drawn
        ax.add_patch(Ellipse((it.pose[0], it.pose[1]), w, h, color="tab:green", alpha=0.3,
                             lw=0, label=f"pose ±{BAND_SIGMAS:g}σ: position ({band_note()})"))
    if k * sd[2] < np.pi / 2:
        for sign in (-1.0, 1.0):
            turned = _closed(to_world(it.shape, it.pose + np.array([0.0, 0.0,
                                                                    sign * k * sd[2]])))
            ax.plot(turned[:, 0], turned[:, 1], "-", lw=0.8, color="tab:green", alpha=0.7,
                    label=f"pose ±{BAND_SIGMAS:g}σ: turn" if sign > 0 else None)
    return text


def _view(ax: Any, points: np.ndarray) -> float:
    """A square view of the outlines ``points`` (estimate and truth, not the bands: a
    start-up band can be hundreds of mm wide) with a margin; returns its half width (mm)."""
    lo, hi = points.min(axis=0), points.max(axis=0)
    half = 0.5 * float(np.max(hi - lo)) + max(10.0, 0.15 * float(np.max(hi - lo)))
    mid = 0.5 * (lo + hi)
    ax.set_xlim(mid[0] - half, mid[0] + half)
    ax.set_ylim(mid[1] - half, mid[1] + half)
    ax.set_aspect("equal", adjustable="box")
    return half


def _instants(tracking: np.ndarray, n: int) -> list[int]:
    """n update indices: two in the start-up (a third and two thirds into it), the first of
    the tracking phase, then evenly spaced to the last."""
    if not len(tracking):
        return []
    first = int(np.argmax(tracking)) if tracking.any() else len(tracking) - 1
    early = [int(first / 3), int(2 * first / 3)] if first >= 3 else []
    late = np.linspace(first, len(tracking) - 1, max(n - len(early), 1))
    return sorted({*early, *(int(round(v)) for v in late)})[:n]
