"""The figures of an exploration: G and the posterior shape band against probe travel,
the probe's path with the true and the estimated outline, and an animation of the probe,
the object and the estimate."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from tactile_nlp.output.style import EST_COLOR, PROBE_COLOR, TRUE_COLOR, plt, save_figure


def progress_figure(decisions: list[Any], path: Path, title: str) -> Path:
    """G (when the truth is known) and shape_std_mm against travel, log scale, mm."""
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    travel = np.array([d.travel_mm for d in decisions])
    g = np.array([np.nan if d.G_mm is None else d.G_mm for d in decisions])
    std = np.array([d.shape_std_mm for d in decisions])
    if np.isfinite(g).any():
        ax.semilogy(travel, g, "o-", color=TRUE_COLOR, label="G (vs truth), mm")
    ax.semilogy(travel, std, "s--", color=EST_COLOR, label="posterior shape std, mm")
    ax.axhline(0.5, color="grey", lw=0.8, ls=":", label="0.5 mm")
    ax.set_xlabel("probe travel, mm")
    ax.set_ylabel("mm")
    ax.set_title(title)
    ax.legend(fontsize=8)
    ax.grid(True, which="both", alpha=0.3)
    return save_figure(fig, path)


def path_figure(log: Any, true_vertices: np.ndarray, shape: np.ndarray | None,
                pose: np.ndarray | None, path: Path, title: str) -> Path:
    """The probe's path (in contact: solid dots), the object at its last true pose, and
    the last estimate at its last pose."""
    from tactile_nlp.model.geometry import to_world

    fig, ax = plt.subplots(figsize=(5.5, 5.5))
    p = log.probe
    ax.plot(p[:, 0], p[:, 1], "-", color=PROBE_COLOR, lw=0.6, alpha=0.6, label="probe path")
    ax.plot(p[log.in_contact, 0], p[log.in_contact, 1], ".", ms=1.5, color=PROBE_COLOR)
    tv = to_world(np.asarray(true_vertices, dtype=float), log.true_pose[-1])
    ax.fill(tv[:, 0], tv[:, 1], fill=False, color=TRUE_COLOR, label="true object (last)")
    if shape is not None and pose is not None:
        ev = to_world(np.asarray(shape, dtype=float), np.asarray(pose, dtype=float))
        ax.fill(ev[:, 0], ev[:, 1], fill=False, color=EST_COLOR, ls="--", label="estimate")
    ax.set_aspect("equal")
    ax.set_title(title)
    ax.legend(fontsize=8, loc="upper right")
    return save_figure(fig, path)


def animation_writer() -> tuple[Any, str] | None:
    """The writer an animation can use: (PillowWriter, ".gif") when pillow is installed,
    else (FFMpegWriter, ".mp4") when ffmpeg is; None when neither is."""
    from matplotlib import animation

    try:
        import PIL  # noqa: F401
        return animation.PillowWriter(fps=10), ".gif"
    except ImportError:
        pass
    if animation.writers.is_available("ffmpeg"):
        return animation.FFMpegWriter(fps=10), ".mp4"
    return None


def exploration_animation(log: Any, true_vertices: np.ndarray, decisions: list[Any],
                          stem: Path, title: str, max_frames: int = 120,
                          final: tuple[np.ndarray, np.ndarray, float | None] | None = None
                          ) -> Path | None:
    """An animation of the probe (its disc and its path so far), the true object at its
    true pose and the estimate the policy steered by at that moment (at its pose), written
    as ``stem`` + .gif (pillow) or .mp4 (ffmpeg); None when neither writer is installed.
    ``final`` (shape, pose, G or None): a last frame with the batch estimate of the whole
    log (what result.json holds), which the steering one before it may not be."""
    from matplotlib import animation

    from tactile_nlp.model.geometry import to_world

    found = animation_writer()
    if found is None:
        return None
    writer, suffix = found
    p, poses = log.probe, log.true_pose
    ends = np.cumsum([d.rows for d in decisions])  # the row each decision's action ended on
    frames = np.unique(np.linspace(0, len(p) - 1, min(max_frames, len(p))).astype(int))
    frames = [int(i) for i in frames] + ([-1] if final is not None else [])  # -1: the batch
    tv = np.asarray(true_vertices, dtype=float)
    pad = 20.0
    allv = np.vstack([to_world(tv, q) for q in poses[:: max(1, len(poses) // 50)]] + [p])
    lo, hi = allv.min(axis=0) - pad, allv.max(axis=0) + pad
    fig, ax = plt.subplots(figsize=(5.5, 5.5))
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.set_xlabel("x, mm")
    ax.set_ylabel("y, mm")
    (true_line,) = ax.plot([], [], "-", color=TRUE_COLOR, label="true object")
    (est_line,) = ax.plot([], [], "--", color=EST_COLOR, label="estimate")
    (trail,) = ax.plot([], [], "-", color=PROBE_COLOR, lw=0.6, alpha=0.6, label="probe path")
    disc = plt.Circle((p[0, 0], p[0, 1]), _probe_radius(log), color=PROBE_COLOR, alpha=0.5)
    ax.add_patch(disc)
    text = ax.set_title(title)
    ax.legend(fontsize=8, loc="upper right")

    def draw(i: int) -> tuple:
        batch = i < 0
        i = len(p) - 1 if batch else i
        v = to_world(tv, poses[i])
        true_line.set_data(*np.vstack([v, v[:1]]).T)
        k = int(np.searchsorted(ends, i, side="right")) - 1  # the last decision done by row i
        d = decisions[k] if k >= 0 else None
        if batch and final is not None:
            e = to_world(np.asarray(final[0], dtype=float), np.asarray(final[1], dtype=float))
            est_line.set_data(*np.vstack([e, e[:1]]).T)
            trail.set_data(p[:, 0], p[:, 1])
            disc.center = (p[i, 0], p[i, 1])
            g = "" if final[2] is None else f", G {final[2]:.2f} mm"
            text.set_text(f"{title}: batch estimate{g}")
            return true_line, est_line, trail, disc, text
        if d is not None and d.shape is not None:
            e = to_world(np.asarray(d.shape, dtype=float), np.asarray(d.pose, dtype=float))
            est_line.set_data(*np.vstack([e, e[:1]]).T)
        else:
            est_line.set_data([], [])
        trail.set_data(p[: i + 1, 0], p[: i + 1, 1])
        disc.center = (p[i, 0], p[i, 1])
        g = "" if d is None or d.G_mm is None else f", G {d.G_mm:.2f} mm"
        text.set_text(f"{title}: travel {_travel(p, i):.0f} mm{g}")
        return true_line, est_line, trail, disc, text

    anim = animation.FuncAnimation(fig, draw, frames=frames, blit=False)
    out = Path(str(stem) + suffix)
    anim.save(out, writer=writer)
    plt.close(fig)
    return out


def _travel(probe: np.ndarray, i: int) -> float:
    """Probe travel (mm) to row i."""
    return float(np.sum(np.hypot(*np.diff(probe[: i + 1], axis=0).T))) if i else 0.0


def _probe_radius(log: Any) -> float:
    """The probe radius seen in the log: the median probe-contact distance (mm)."""
    d = np.hypot(*(log.probe - log.contact)[log.in_contact].T)
    return float(np.median(d)) if len(d) else 5.0
