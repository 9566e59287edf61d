"""The figures of an exploration: G and the posterior shape band against probe travel,
and the probe's path with the true and the estimated outline."""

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
