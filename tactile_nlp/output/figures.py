"""Figures in the style of the paper (Fig. 2, 7, 8) from plain numpy arrays.

Every function writes one PNG and returns its ``Path``. Units are mm and rad; a pose is
``[x, y, theta]`` with world = R(theta) p_obj + (x, y). Figures are always closed.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.patches import Circle

from tactile_nlp.model.geometry import polygon_area, polygon_centroid, to_object, to_world
from tactile_nlp.output.style import (
    ARROW_MM,
    CONTACT_COLOR,
    EST_COLOR,
    GUESS_COLOR,
    MAX_ARROWS,
    MAX_BAND_FRACTION,
    NEARBY_KNOTS,
    PROBE_COLOR,
    TRUE_COLOR,
    save_figure,
    wrap_title,
)


def _closed(points: np.ndarray) -> np.ndarray:
    """Append the first vertex so that a polygon is drawn closed."""
    pts = np.asarray(points, dtype=float)
    return np.vstack([pts, pts[:1]])


def _drawn_centroid(vertices: np.ndarray) -> np.ndarray:
    """Where to centre a drawn polygon (n, 2): its area centroid, or the vertex mean of a
    degenerate (zero-area) estimate, which has no centroid."""
    v = np.asarray(vertices, dtype=float)
    if abs(float(polygon_area(v))) < 1e-12:
        return v.mean(axis=0)
    return np.array(polygon_centroid(v))


def _world_polygon(vertices: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """Closed world-frame polygon of ``vertices`` at ``pose``."""
    return _closed(to_world(np.asarray(vertices, dtype=float), np.asarray(pose, dtype=float)))


def _centroid_path(vertices: np.ndarray, poses: np.ndarray) -> np.ndarray:
    """World centroid (R, 2) of the polygon along ``poses`` (R, 3)."""
    c = _drawn_centroid(vertices)[None, :]
    return np.vstack([to_world(c, p)[0] for p in np.asarray(poses, dtype=float)])


# the legend's name of what an instant figure draws as its subject (the same names in
# initial_guess.png, estimate.png and instants.png)
SUBJECT_LABELS = {"estimate": "estimate", "guess": "initial guess"}
# the legend of the 2-sigma band: an estimated outline's, or a known outline's (mode P: the
# band is the poses' uncertainty carried to the outline, not an uncertain shape)
BAND_LABELS = {"shape": "estimate ±2σ, identified directions",
               "pose": "outline ±2σ from the pose's uncertainty"}


def _draw_shape(
    ax: Axes,
    vertices: np.ndarray,
    pose: np.ndarray,
    style: str,
    label: str | None,
    knots: bool = False,
) -> None:
    """Draw one polygon at ``pose``: 'estimate' (solid), 'guess' (dotted), 'truth' (dashed);
    ``knots``: its control points as circles (estimate, guess)."""
    poly = _world_polygon(vertices, pose)
    if style in ("estimate", "guess"):
        colour = EST_COLOR if style == "estimate" else GUESS_COLOR
        line = "-" if style == "estimate" else ":"
        ax.plot(poly[:, 0], poly[:, 1], line, color=colour, lw=1.8 if style == "estimate"
                else 1.6, label=label, zorder=4 if style == "estimate" else 3)
        if knots:
            ax.plot(
                poly[:-1, 0], poly[:-1, 1], "o", ms=5, mfc="white", mec=colour, mew=1.2, zorder=5
            )
    else:
        ax.plot(poly[:, 0], poly[:, 1], "--", color=TRUE_COLOR, lw=1.3, label=label, zorder=3)


def _draw_probe(ax: Axes, centre: np.ndarray, radius: float, label: str | None) -> None:
    """The round probe as a circle (plus its centre)."""
    ax.add_patch(
        Circle(
            (float(centre[0]), float(centre[1])),
            radius,
            fill=False,
            ec=PROBE_COLOR,
            lw=1.5,
            label=label,
            zorder=6,
        )
    )
    ax.plot([centre[0]], [centre[1]], "+", color=PROBE_COLOR, ms=6, zorder=6)


def _mm_axes(ax: Axes) -> None:
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.grid(True, lw=0.4, alpha=0.4)


def _draw_true_motion(ax: Axes, true_vertices: np.ndarray, true_poses: np.ndarray,
                      n_outlines: int) -> None:
    """A few true outlines, fading in with time, and the true centroid path."""
    poses = np.asarray(true_poses, dtype=float)
    k = max(1, min(int(n_outlines), len(poses)))
    idx = np.unique(np.linspace(0, len(poses) - 1, k).round().astype(int))
    for j, i in enumerate(idx):
        poly = _world_polygon(true_vertices, poses[i])
        ax.plot(poly[:, 0], poly[:, 1], "-", color="0.45", lw=0.9,
                alpha=0.25 + 0.6 * (j + 1) / len(idx),
                label="true outline" if j == 0 else None, zorder=1)
    cpath = _centroid_path(true_vertices, poses)
    ax.plot(cpath[:, 0], cpath[:, 1], "--", color="0.2", lw=1.0, label="true centroid path",
            zorder=2)
    ax.plot(cpath[0, 0], cpath[0, 1], "s", color="0.2", ms=4, zorder=2)


def _draw_contacts(fig: plt.Figure, ax: Axes, contact: np.ndarray, normal: np.ndarray,
                   normal_every: int | None) -> None:
    """Contact points coloured by sample, with a thinned set of normal arrows."""
    r = len(contact)
    step = normal_every if normal_every else max(1, int(np.ceil(r / MAX_ARROWS)))
    sel = np.arange(0, r, step)
    n = normal[sel]
    norms = np.linalg.norm(n, axis=1, keepdims=True)
    n = ARROW_MM * n / np.where(norms > 0, norms, 1.0)
    ax.quiver(contact[sel, 0], contact[sel, 1], n[:, 0], n[:, 1], angles="xy",
              scale_units="xy", scale=1.0, width=0.0025, color="tab:purple", alpha=0.7,
              label="contact normal", zorder=3)
    sc = ax.scatter(contact[:, 0], contact[:, 1], c=np.arange(r), cmap="viridis", s=4, lw=0,
                    label="contact point", zorder=4)
    fig.colorbar(sc, ax=ax, shrink=0.85).set_label("sample")


def plot_contacts(
    path: str | Path,
    contact: np.ndarray,
    normal: np.ndarray,
    probe: np.ndarray | None = None,
    true_vertices: np.ndarray | None = None,
    true_poses: np.ndarray | None = None,
    n_outlines: int = 6,
    normal_every: int | None = None,
) -> Path:
    """Input data as in Fig. 2b: contacts coloured by time, normals, true outlines and path."""
    contact = np.asarray(contact, dtype=float)
    normal = np.asarray(normal, dtype=float)
    fig = plt.figure(figsize=(7.5, 6.5))
    ax = fig.add_subplot(1, 1, 1)
    if true_vertices is not None and true_poses is not None:
        _draw_true_motion(ax, true_vertices, true_poses, n_outlines)
    if probe is not None:
        pr = np.asarray(probe, dtype=float)
        ax.plot(pr[:, 0], pr[:, 1], "-", color=PROBE_COLOR, lw=0.5, alpha=0.5,
                label="probe centre", zorder=2)
    if len(contact) > 0:
        _draw_contacts(fig, ax, contact, normal, normal_every)
    _mm_axes(ax)
    ax.set_title(f"Contact data: {len(contact)} samples")
    ax.legend(loc="upper left", bbox_to_anchor=(0.0, -0.12), ncol=3, fontsize=8, frameon=False)
    return save_figure(fig, path)


@dataclass(frozen=True)
class _Scene:
    """What an instant figure draws: the data, the estimate and, when known, truth and guess."""

    contact: np.ndarray
    probe: np.ndarray | None
    probe_radius: float
    estimate_shape: np.ndarray
    estimate_poses: np.ndarray
    true_vertices: np.ndarray | None
    true_poses: np.ndarray | None
    guess_shape: np.ndarray | None
    guess_poses: np.ndarray | None
    # knot -> (N, 2, 2) covariance of the control points in the world at that knot: the
    # 2-sigma band and ellipses (tactile_nlp.output.uncertainty_figures)
    shape_cov: dict[int, np.ndarray] | None = None
    # what estimate_shape / estimate_poses are: "estimate", or "guess" (the initial guess
    # drawn alone, in the style and under the name it has in the estimate's figures)
    subject: str = "estimate"
    band: str = "shape"  # which of BAND_LABELS names the band
    drawn: tuple[int, ...] = ()  # the knots the figure draws (its legend's widest band)

    def __post_init__(self) -> None:
        """Every per-knot array must be on the same knots (one row a knot)."""
        n = len(self.contact)
        for name in ("probe", "estimate_poses", "true_poses", "guess_poses"):
            value = getattr(self, name)
            if value is not None and len(value) != n:
                raise ValueError(
                    f"instant figure: {name} has {len(value)} rows, the contacts {n}: "
                    "every per-knot array must be on the same knots"
                )

    def half_width(self) -> float:
        """Half-width of a view that holds every shape plus the probe."""
        return _half_width(
            [self.estimate_shape, self.true_vertices, self.guess_shape], self.probe_radius
        )


def _instant_panel(
    ax: Axes, t: int, sc: _Scene, half_width: float, labels: bool, nearby: bool
) -> None:
    """Draw estimate, guess, truth, probe and contacts at knot ``t`` on ``ax``, in a view of
    ``half_width`` centred on the (true) centroid."""

    def lab(s: str) -> str | None:
        return s if labels else None

    if sc.guess_shape is not None and sc.guess_poses is not None:
        _draw_shape(
            ax, sc.guess_shape, np.asarray(sc.guess_poses)[t], "guess", lab("initial guess")
        )
    if sc.true_vertices is not None and sc.true_poses is not None:
        _draw_shape(
            ax, sc.true_vertices, np.asarray(sc.true_poses)[t], "truth", lab("truth")
        )
    _draw_shape(
        ax,
        sc.estimate_shape,
        np.asarray(sc.estimate_poses)[t],
        sc.subject,
        lab(SUBJECT_LABELS[sc.subject]),
        knots=True,
    )
    if sc.shape_cov is not None and t in sc.shape_cov:
        from tactile_nlp.output.uncertainty_figures import (
            band_widest_mm,
            draw_shape_uncertainty,
        )

        cov = sc.shape_cov[t]
        pts = to_world(sc.estimate_shape, np.asarray(sc.estimate_poses)[t])
        widest = max((band_widest_mm(to_world(sc.estimate_shape,
                                              np.asarray(sc.estimate_poses)[k]),
                                     sc.shape_cov[k])
                      for k in sc.drawn if k in sc.shape_cov), default=None) if labels else None
        draw_shape_uncertainty(ax, pts, cov, lab(BAND_LABELS[sc.band]),
                               max_extent=MAX_BAND_FRACTION * half_width, widest_mm=widest)
    if sc.probe is not None:
        _draw_probe(ax, np.asarray(sc.probe, dtype=float)[t], sc.probe_radius, lab("probe"))
    contact = np.asarray(sc.contact, dtype=float)
    if nearby:
        lo, hi = max(0, t - NEARBY_KNOTS), min(len(contact), t + NEARBY_KNOTS + 1)
        near = _moved_to_knot(contact, np.asarray(sc.estimate_poses, dtype=float), lo, hi, t)
        ax.plot(
            near[:, 0],
            near[:, 1],
            ".",
            color="0.35",
            ms=3,
            zorder=6,
            label=lab(f"contacts of knots ±{NEARBY_KNOTS}, moved to this knot by the "
                      f"{SUBJECT_LABELS[sc.subject]}'s poses"),
        )
    ax.plot(
        [contact[t, 0]],
        [contact[t, 1]],
        "o",
        color=CONTACT_COLOR,
        ms=5,
        zorder=7,
        label=lab("contact"),
    )
    c = _centre(t, sc.estimate_shape, sc.estimate_poses, sc.true_vertices, sc.true_poses)
    ax.set_xlim(c[0] - half_width, c[0] + half_width)
    ax.set_ylim(c[1] - half_width, c[1] + half_width)


def _moved_to_knot(contact: np.ndarray, poses: np.ndarray, lo: int, hi: int,
                   t: int) -> np.ndarray:
    """The world contacts of knots lo..hi-1 where they would be at knot ``t``: each into the
    object frame by its own knot's pose, then out by knot t's (the object moves between
    knots, so the raw world points do not lie on the outline drawn at t even where the fit
    is exact; moved, they do where the poses and the outline fit them)."""
    out = np.empty((hi - lo, 2))
    for k, j in enumerate(range(lo, hi)):
        out[k] = to_world(to_object(contact[j : j + 1], poses[j]), poses[t])[0]
    return out


def _centre(
    t: int,
    shape: np.ndarray,
    poses: np.ndarray,
    true_vertices: np.ndarray | None,
    true_poses: np.ndarray | None,
) -> np.ndarray:
    """World centroid at ``t`` of the truth if known, else of the estimate."""
    if true_vertices is not None and true_poses is not None:
        return _centroid_path(true_vertices, np.asarray(true_poses)[t : t + 1])[0]
    return _centroid_path(shape, np.asarray(poses)[t : t + 1])[0]


def _half_width(
    shapes: Sequence[np.ndarray | None], probe_radius: float, margin: float = 1.25
) -> float:
    """Half-width of a view that holds each shape around its centroid plus the probe."""
    radius = 1.0
    for s in shapes:
        if s is not None:
            s = np.asarray(s, dtype=float)
            radius = max(radius, float(np.linalg.norm(s - _drawn_centroid(s), axis=1).max()))
    return margin * (radius + 2.0 * probe_radius)


def plot_instant(
    path: str | Path,
    t_index: int,
    contact: np.ndarray,
    probe: np.ndarray | None,
    probe_radius: float,
    estimate_shape: np.ndarray,
    estimate_poses: np.ndarray,
    true_vertices: np.ndarray | None,
    true_poses: np.ndarray | None,
    guess_shape: np.ndarray | None = None,
    guess_poses: np.ndarray | None = None,
    title: str = "",
    shape_cov: dict[int, np.ndarray] | None = None,
    subject: str = "estimate",
    band: str = "shape",
) -> Path:
    """One instant as in Fig. 2c/2d: estimate (solid, knots), guess (dotted), truth (dashed);
    with ``shape_cov`` (knot -> (N, 2, 2) world covariance of the control points) the
    estimate's 2-sigma band and ellipses (``band="pose"``: a known outline's, named as the
    poses' uncertainty carried to it). ``subject="guess"``: ``estimate_shape`` and
    ``estimate_poses`` are the initial guess, drawn and named as such (initial_guess.png)."""
    if subject not in SUBJECT_LABELS:
        raise ValueError(f"instant figure: subject must be one of {sorted(SUBJECT_LABELS)}, "
                         f"got {subject!r}")
    sc = _Scene(
        contact, probe, probe_radius, estimate_shape, estimate_poses,
        true_vertices, true_poses, guess_shape, guess_poses, shape_cov, subject, band,
        drawn=(int(t_index),),
    )  # fmt: skip
    t = int(t_index)
    fig = plt.figure(figsize=(6.5, 6.5))
    ax = fig.add_subplot(1, 1, 1)
    _instant_panel(ax, t, sc, sc.half_width(), labels=True, nearby=True)
    _mm_axes(ax)
    ax.set_aspect("equal", adjustable="box")
    ax.set_title(wrap_title(title or f"knot {t}"))
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8, borderaxespad=0.0)
    return save_figure(fig, path)


def plot_instants(
    path: str | Path,
    indices: list[int],
    contact: np.ndarray,
    probe: np.ndarray | None,
    probe_radius: float,
    estimate_shape: np.ndarray,
    estimate_poses: np.ndarray,
    true_vertices: np.ndarray | None,
    true_poses: np.ndarray | None,
    guess_shape: np.ndarray | None = None,
    guess_poses: np.ndarray | None = None,
    title: str = "",
    ncols: int = 4,
    shape_cov: dict[int, np.ndarray] | None = None,
    panel_titles: Sequence[str] | None = None,
    band: str = "shape",
) -> Path:
    """A grid of instants as in Fig. 7, each panel centred on the (true) centroid; panel
    ``k`` titled ``panel_titles[k]`` (default: its knot number)."""
    sc = _Scene(
        contact, probe, probe_radius, estimate_shape, estimate_poses,
        true_vertices, true_poses, guess_shape, guess_poses, shape_cov, band=band,
        drawn=tuple(int(i) for i in indices),
    )  # fmt: skip
    idx = [int(i) for i in indices]
    n = max(1, len(idx))
    ncols = max(1, min(ncols, n))
    nrows = int(np.ceil(n / ncols))
    fig = plt.figure(figsize=(3.2 * ncols, 3.3 * nrows + 0.8), layout="constrained")
    h = sc.half_width()
    axes: list[Axes] = []
    for k, t in enumerate(idx):
        ax = fig.add_subplot(nrows, ncols, k + 1)
        axes.append(ax)
        _instant_panel(ax, t, sc, h, labels=(k == 0), nearby=False)
        ax.set_aspect("equal", adjustable="box")
        name = panel_titles[k] if panel_titles is not None else f"knot {t}"
        ax.set_title(wrap_title(name, 32), fontsize=10)
        ax.tick_params(labelsize=7)
        ax.grid(True, lw=0.4, alpha=0.4)
        if k % ncols == 0:
            ax.set_ylabel("y (mm)")
        if k >= n - ncols:
            ax.set_xlabel("x (mm)")
    if title:
        fig.suptitle(wrap_title(title, 100))
    if axes:
        handles, labels = axes[0].get_legend_handles_labels()
        fig.legend(
            handles,
            labels,
            loc="outside lower center",
            ncol=max(1, len(labels)),
            fontsize=9,
            frameon=False,
        )
    return save_figure(fig, path)


def plot_convergence(path: str | Path, history: dict[str, list[float]]) -> Path:
    """Per-iteration curves (e.g. cost, infeasibility); log y axis when all values > 0."""
    fig = plt.figure(figsize=(7.0, 4.5))
    ax = fig.add_subplot(1, 1, 1)
    positive = True
    for name, values in history.items():
        v = np.asarray(values, dtype=float)
        if v.size == 0:
            continue
        positive &= bool(np.all(v[np.isfinite(v)] > 0))
        ax.plot(np.arange(v.size), v, "-", marker="." if v.size < 60 else None, label=name)
    if positive and history:
        ax.set_yscale("log")
    ax.set_xlabel("iteration")
    ax.set_ylabel("value")
    ax.set_title("Convergence")
    ax.grid(True, which="both", lw=0.4, alpha=0.4)
    if history:
        ax.legend(loc="best", fontsize=9)
    return save_figure(fig, path)


def plot_noise_sensitivity(path: str | Path, panels: list[dict]) -> Path:
    """Fig. 8: G (mean line with markers, mean ± std band) versus noise, one panel per dict."""
    n = max(1, len(panels))
    fig = plt.figure(figsize=(7.0, 3.6 * n), layout="constrained")
    for k, panel in enumerate(panels):
        ax = fig.add_subplot(n, 1, k + 1)
        for s in panel.get("series", []):
            x = np.asarray(s["x"], dtype=float)
            mean = np.asarray(s["mean"], dtype=float)
            std = np.asarray(s.get("std", np.zeros_like(mean)), dtype=float)
            (line,) = ax.plot(x, mean, "-o", ms=4, label=s.get("label"))
            ax.fill_between(x, mean - std, mean + std, color=line.get_color(), alpha=0.2, lw=0)
        ax.set_xlabel(panel.get("xlabel", "noise"))
        ax.set_ylabel("G (mm)")
        ax.set_title(panel.get("title", ""))
        ax.grid(True, lw=0.4, alpha=0.4)
        if panel.get("series"):
            ax.legend(loc="upper left", fontsize=8)
    return save_figure(fig, path)


def plot_bars(
    path: str | Path,
    rows: list[dict],
    value: str,
    label: str,
    group: str,
    ylabel: str | None = None,
) -> Path:
    """Grouped bars of ``value`` per ``label``, coloured by ``group``; 'paper_<value>' as ticks."""
    labels = list(dict.fromkeys(str(r[label]) for r in rows))
    groups = list(dict.fromkeys(str(r[group]) for r in rows))
    table: dict[tuple[str, str], float] = {}
    paper: dict[str, float] = {}
    for r in rows:
        key = (str(r[label]), str(r[group]))
        if r.get(value) is not None:
            table[key] = float(r[value])
        pv = r.get("paper_" + value)
        if pv is not None and np.isfinite(float(pv)):
            paper[str(r[label])] = float(pv)

    fig = plt.figure(figsize=(max(6.0, 1.1 * len(labels) * max(1, len(groups)) + 2.0), 4.8))
    ax = fig.add_subplot(1, 1, 1)
    x = np.arange(len(labels))
    width = 0.8 / max(1, len(groups))
    for g_i, g in enumerate(groups):
        heights = np.array([table.get((lab, g), np.nan) for lab in labels])
        ax.bar(x - 0.4 + width * (g_i + 0.5), heights, width * 0.92, label=f"{group} = {g}")
    if paper:
        px = [x[labels.index(lab)] for lab in paper]
        ax.plot(
            px,
            list(paper.values()),
            "_",
            color="black",
            ms=28,
            mew=2.5,
            ls="none",
            label="paper",
            zorder=5,
        )
    vals = np.array(
        [v for v in list(table.values()) + list(paper.values()) if np.isfinite(v) and v > 0]
    )
    if vals.size and vals.max() / vals.min() > 100.0:
        ax.set_yscale("log")
    ax.set_xticks(x)
    ax.set_xticklabels(
        labels, rotation=20 if len(labels) > 4 else 0, ha="right" if len(labels) > 4 else "center"
    )
    ax.set_xlabel(label)
    ax.set_ylabel(ylabel or value)
    ax.set_title(f"{value} by {label} and {group}")
    ax.grid(True, axis="y", which="both", lw=0.4, alpha=0.4)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=9, borderaxespad=0.0)
    return save_figure(fig, path)
