"""Figures of the posterior covariance (:mod:`tactile_nlp.posterior.uncertainty`): 2-sigma ellipses
at
the control points with a 2-sigma band along the outline, drawn into the instant figures of
:mod:`tactile_nlp.output.figures`, and the pose errors with their 2-sigma bands over time.

The band's half-width along an edge is twice the standard deviation of the edge's normal
offset, interpolated linearly between its two control points (each point's 2 x 2 covariance
projected on the edge normal): where the probe never touched the outline the band is wide.
The instants draw the control points' covariance in the world at that knot (shape and pose
together: the object frame's own uncertainty, its centroid, cancels for what was seen).
Every figure draws its bands at one factor, :data:`tactile_nlp.output.style.BAND_SCALE`
(true size), and the legend says it with the widest half-width: a band thinner than a line
is that thin. poses.png draws the estimated trajectory (x, y, theta against t) with its
band and, where the truth is known, the truth beside it and the estimate's error with the
band about zero. Units: mm and rad.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.axes import Axes  # noqa: E402
from matplotlib.patches import Ellipse, Polygon  # noqa: E402

from tactile_nlp.output.style import (  # noqa: E402
    BAND_SCALE,
    BAND_SIGMAS,
    EST_COLOR,
    TRUE_COLOR,
    band_note,
)

BAND_ALPHA = 0.25
SIGMAS = BAND_SIGMAS
SAMPLES_PER_EDGE = 12
CORNER_RAD = np.radians(20.0)  # a smaller turn: a point on a straight edge


def outline_band(points: np.ndarray, cov: np.ndarray, sigmas: float = SIGMAS,
                 max_half: float = np.inf) -> tuple[np.ndarray, np.ndarray]:
    """(outer, inner) offset outlines (M, 2) of a counter-clockwise outline ``points`` (N, 2)
    with covariances ``cov`` (N, 2, 2) in the same frame: each edge sampled and moved along
    its outward normal by +- ``sigmas`` times its interpolated normal standard deviation,
    at most ``max_half``."""
    points = np.asarray(points, dtype=float)
    e = np.roll(points, -1, axis=0) - points
    n = np.column_stack([e[:, 1], -e[:, 0]]) / np.linalg.norm(e, axis=1, keepdims=True)
    s0 = np.sqrt(np.maximum(np.einsum("ni,nij,nj->n", n, cov, n), 0.0))
    s1 = np.sqrt(np.maximum(np.einsum("ni,nij,nj->n", n, np.roll(cov, -1, 0), n), 0.0))
    u = np.linspace(0.0, 1.0, SAMPLES_PER_EDGE, endpoint=False)[None, :, None]
    pts = points[:, None, :] + u * e[:, None, :]
    half = np.minimum(sigmas * ((1 - u) * s0[:, None, None] + u * s1[:, None, None]), max_half)
    return (pts + half * n[:, None, :]).reshape(-1, 2), (pts - half * n[:, None, :]).reshape(-1, 2)


def band_widest_mm(points: np.ndarray, cov: np.ndarray) -> float:
    """The widest half-width (mm) of the 2-sigma band along an outline, at true size."""
    outer, inner = outline_band(np.asarray(points, dtype=float), np.asarray(cov, dtype=float))
    return 0.5 * float(np.max(np.linalg.norm(outer - inner, axis=1), initial=0.0))


def corner_turns(points: np.ndarray) -> np.ndarray:
    """(N,) turning angle (rad, absolute) of a closed outline at each point: about 0 for a
    point on a straight edge, whose position along the edge the data cannot identify."""
    p = np.asarray(points, dtype=float)
    a = p - np.roll(p, 1, axis=0)
    b = np.roll(p, -1, axis=0) - p
    cross = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return np.abs(np.arctan2(cross, np.einsum("ij,ij->i", a, b)))


def point_normals(points: np.ndarray) -> np.ndarray:
    """(N, 2) outward unit normal at each point of a counter-clockwise outline: the normal
    of the chord between its two neighbours (the edge normal on a straight edge)."""
    p = np.asarray(points, dtype=float)
    chord = np.roll(p, -1, axis=0) - np.roll(p, 1, axis=0)
    n = np.column_stack([chord[:, 1], -chord[:, 0]])
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)


def _draw_marks(ax: Axes, points: np.ndarray, cov: np.ndarray, max_extent: float) -> None:
    """Each point's identified uncertainty: a 2-sigma ellipse at a corner whose ellipse fits
    in ``max_extent``, else a 2-sigma bar along the point's normal (the along-edge position
    of a point on a straight edge is not identified, and is not drawn)."""
    turns = corner_turns(points)
    normals = point_normals(points)
    for p, C, turn, n in zip(points, cov, turns, normals):
        lam, U = np.linalg.eigh(C)
        lam = np.maximum(lam, 0.0)
        if turn >= CORNER_RAD and SIGMAS * np.sqrt(lam[1]) <= max_extent:
            angle = float(np.degrees(np.arctan2(U[1, 1], U[0, 1])))
            ax.add_patch(Ellipse((float(p[0]), float(p[1])), 2 * SIGMAS * np.sqrt(lam[1]),
                                 2 * SIGMAS * np.sqrt(lam[0]), angle=angle, fill=False,
                                 ec=EST_COLOR, lw=0.9, zorder=5))
            continue
        half = min(SIGMAS * float(np.sqrt(max(n @ C @ n, 0.0))), max_extent)
        seg = np.array([p - half * n, p + half * n])
        ax.plot(seg[:, 0], seg[:, 1], "-", color=EST_COLOR, lw=1.4, zorder=5,
                solid_capstyle="butt")


def draw_shape_uncertainty(ax: Axes, points: np.ndarray, cov: np.ndarray,
                           label: str | None = None, scale: float = BAND_SCALE,
                           max_extent: float | None = None,
                           widest_mm: float | None = None) -> None:
    """The 2-sigma band along the outline and, at each control point, what the data
    identify: a 2-sigma ellipse at a corner, a 2-sigma bar along the normal on a straight
    edge. ``points`` (N, 2) and ``cov`` (N, 2, 2) in the axes' frame (the world at one
    knot), standard deviations drawn ``scale`` times (the figures' one
    :data:`~tactile_nlp.output.style.BAND_SCALE`; the label says it with the widest
    half-width, mm, at true size: this band's, or ``widest_mm``, a figure's over all its
    panels, which share one legend); no half-width
    drawn exceeds ``max_extent`` (mm; default: the outline's size), so an unidentified
    direction never draws across the view."""
    points = np.asarray(points, dtype=float)
    widest = band_widest_mm(points, cov) if widest_mm is None else widest_mm
    cov = np.asarray(cov, dtype=float) * scale**2
    if max_extent is None:
        max_extent = 0.5 * float(np.ptp(points, axis=0).max(initial=0.0)) or 1.0
    outer, inner = outline_band(points, cov, max_half=max_extent)
    ring = np.vstack([outer, outer[:1], inner[:1], inner[::-1]])
    if label is not None:
        size = "true size" if scale == 1.0 else f"drawn x{scale:g}"
        label = f"{label} ({size}, widest ±{widest:.2g} mm)"
    ax.add_patch(Polygon(ring, closed=True, fc=EST_COLOR, ec="none", alpha=BAND_ALPHA,
                         zorder=2, label=label))
    _draw_marks(ax, points, cov, max_extent)


def band_caption(unc: Any) -> str:
    """What the bands of a result's ``uncertainty`` record hold, in words a reader can follow
    without the docs: 2 standard deviations of the posterior, how errors are counted (as
    persisting over blocks of knots, or white), and which motion-model error the data
    showed and the bands include, a rig's calibrated model-error level, and a bias they do
    not hold (docs/uncertainty.md)."""
    est = getattr(unc, "estimator", "plain").split(" + ")[0]
    base = ("band: 2 standard deviations, counting errors that persist over "
            f"{unc.block_knots} knots" if est == "sandwich"
            else "band: 2 standard deviations, counting errors that persist over "
            f"{unc.block_knots} knots (the residuals' long-run variance)" if est == "long-run"
            else "band: 2 standard deviations for white sensor noise" if est == "plain"
            else f"band: 2 standard deviations ({est} covariance)")
    extra = []
    drift = getattr(unc, "motion_drift_pct", None)
    if drift is not None and any(drift):
        extra.append("a motion-model bias fitted to the data (x/y/theta steps off by "
                     + "/".join(f"{d:+.1f}" for d in drift) + " %)")
    pct = unc.propagated_noise.get("motion_pct", 0.0)
    if pct:
        where = ("estimated from the residuals" if unc.motion_pct_source == "data"
                 else "from the settings")
        extra.append(f"a random motion error of {pct:.1f} % a step ({where})")
    if getattr(unc, "model_error", None):
        extra.append("a model-error level calibrated against reference poses of other logs "
                     "of the rig")
    text = (base + "; it includes " + " and ".join(extra) if extra
            else base + ("; the motion model taken as exact" if est == "plain" else ""))
    if any(n.startswith("a bias, not in the bands")
           for n in getattr(unc, "not_covered", None) or []):
        text += ("\nnot in the band: the corners' bias under contact noise and the rotation "
                 "bias it carries (result.json: uncertainty.not_covered)")
    return text


def band_caveat(unc: Any, settings: dict[str, Any] | None) -> str:
    """The main caveat of a result's bands in one line: they count the data's noise, and
    the model's error only where a rig's model-error level widened them (which applied:
    a level, a simulated log, the level switched off, or none on a recorded log).
    ``settings``: result.json's ``settings`` (None: not known)."""
    if getattr(unc, "model_error", None):
        return ("the band counts the data's noise and a rig's model-error level (calibrated "
                "on other logs of the rig), which widened it for the model's error")
    s = settings or {}
    base = "caveat: the band counts the data's noise, not the model's error"
    if (s.get("data") or {}).get("simulate") is not None:
        return base + " (a simulated log: its push follows the model itself)"
    if ((s.get("estimation") or {}).get("uncertainty") or {}).get("model_error") == "none":
        return base + " (estimation.uncertainty.model_error: none)"
    return (base + ": no model-error level widened it, and on recorded logs such bands are "
            "often too narrow (docs/uncertainty.md)")


def time_axis_label(settings: dict[str, Any] | None) -> str:
    """The time axis's label: t in seconds or milliseconds where the problem names the log's
    time unit (``online.time_unit_s`` other than its default), the simulator's samples on a
    simulated log, else the log's own t with no unit. ``settings``: result.json's."""
    from tactile_nlp.config.online_settings import OnlineSpec

    s = settings or {}
    if (s.get("data") or {}).get("simulate") is not None:
        return "t (samples of the simulated push)"
    unit = (s.get("online") or {}).get("time_unit_s")
    if unit is None or unit == OnlineSpec().time_unit_s:
        return "t (the log's t, its unit not given: online.time_unit_s names it)"
    if unit == 1:
        return "t (s)"
    if unit == 0.001:
        return "t (ms)"
    return f"t (the log's t, {unit:g} s each: online.time_unit_s)"


POSE_NAMES = ("x (mm)", "y (mm)", "theta (deg)")


def plot_pose_bands(path: str | Path, t: np.ndarray, poses: np.ndarray,
                    poses_std: np.ndarray, errors: np.ndarray | None = None,
                    true_poses: np.ndarray | None = None, title: str = "",
                    xlabel: str = "t (the log's time column)",
                    band_label: str = "±2σ posterior") -> Path:
    """x, y (mm) and theta (deg) against ``t``: the estimated trajectory ``poses`` with its
    2-sigma band (:data:`~tactile_nlp.output.style.BAND_SCALE` times, as every figure's)
    and, where the truth is known, the truth (``true_poses``, in the estimate's gauge)
    beside it and a second column: the estimate's error (``errors``, estimate minus truth)
    against the band about zero, which a trajectory's scale would hide. ``band_label`` says
    which covariance the band is."""
    t = np.asarray(t, dtype=float)
    q = np.asarray(poses, dtype=float)
    std = np.asarray(poses_std, dtype=float)
    ncol = 1 if errors is None else 2
    fig, axes = plt.subplots(3, ncol, figsize=(7.5 if ncol == 1 else 12.0, 6.5),
                             sharex=True, layout="constrained", squeeze=False)
    unit = (1.0, 1.0, 180.0 / np.pi)
    label = f"{band_label} ({band_note()})"
    for k in range(3):
        ax = axes[k, 0]
        mid = q[:, k] * unit[k]
        band = SIGMAS * BAND_SCALE * std[:, k] * unit[k]
        ax.fill_between(t, mid - band, mid + band, color=EST_COLOR, alpha=BAND_ALPHA, lw=0,
                        label=f"estimate {label}")
        ax.plot(t, mid, "-", color=EST_COLOR, lw=1.0, label="estimate")
        if true_poses is not None:
            ax.plot(t, np.asarray(true_poses)[:, k] * unit[k], "--", color=TRUE_COLOR,
                    lw=0.9, label="truth")
        ax.set_ylabel(f"estimated {POSE_NAMES[k]}" if true_poses is None else POSE_NAMES[k])
        ax.grid(True, lw=0.4, alpha=0.4)
        if errors is not None:
            ax = axes[k, 1]
            ax.fill_between(t, -band, band, color=EST_COLOR, alpha=BAND_ALPHA, lw=0,
                            label=label)
            ax.plot(t, np.asarray(errors)[:, k] * unit[k], "-", color="black", lw=0.9,
                    label="estimate - truth")
            ax.axhline(0.0, color="0.5", lw=0.6)
            ax.set_ylabel(POSE_NAMES[k].replace(" (", " error ("))
            ax.grid(True, lw=0.4, alpha=0.4)
    for col in range(ncol):
        axes[0, col].legend(loc="upper left", fontsize=8)
        axes[-1, col].set_xlabel(xlabel)
    if ncol == 2:
        axes[0, 0].set_title("trajectory", fontsize=10)
        axes[0, 1].set_title("error, against the band about zero", fontsize=10)
    from tactile_nlp.output.style import save_figure, wrap_title

    if title:
        fig.suptitle(wrap_title(title, 90 if ncol == 1 else 140))
    return save_figure(fig, path)  # (a failed solve's mark on top)
