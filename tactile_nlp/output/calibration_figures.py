"""The figure of a physics calibration (``tactile-nlp calibrate``: PROFILE.png beside the
profile), drawn from the profile alone. Top: each global (c scale, mu_c, probe offset) as
the joint solve put it, with its sd, and as each leave-one-out fold put it without one log:
a calibration the logs decide has folds that agree. Bottom: each held-out log solved with
the other logs' physics, its pose error against its reference poses (the leave-one-out
residuals): what a later push with the profile may expect."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

GLOBALS = (("c_scale", "c scale (c / c uniform)"), ("mu_c", "mu_c"),
           ("probe_offset_mm", "probe offset (mm)"))
LABEL_CHARS = 44  # a log's name on the axis, shortened in the middle beyond this


def _name(log: str) -> str:
    """A log's short name: its folder for an import's problem.yaml, else the file's stem."""
    p = Path(log)
    name = p.parent.name if p.stem == "problem" else p.stem
    if len(name) <= LABEL_CHARS:
        return name
    half = (LABEL_CHARS - 3) // 2
    return name[:half] + "..." + name[-half:]


def clipped_band(value: float, half: float, bounds: tuple[float, float] | None
                 ) -> tuple[float, float, list[float]]:
    """The band ``value`` +- ``half`` kept inside the global's ``bounds`` of the joint solve
    (a value outside them is no calibration result), and the bounds it reached, which the
    figure draws (a c scale on its bound 0.5 with a 2-sd band to 0.1 read as if 0.1 were
    possible)."""
    lo, hi = value - half, value + half
    if bounds is None:
        return lo, hi, []
    b_lo, b_hi = float(bounds[0]), float(bounds[1])
    reached = [b for b, out in ((b_lo, lo <= b_lo), (b_hi, hi >= b_hi)) if out]
    return max(lo, b_lo), min(hi, b_hi), reached


def plot_calibration(path: Path, profile: Any, title: str = "") -> Path:
    """Write the figure of a :class:`tactile_nlp.config.physics_profile.PhysicsProfile`
    with calibrated physics to ``path``."""
    from tactile_nlp.output.style import EST_COLOR, plt, save_figure, wrap_title

    cv = profile.extra.get("cross_validation") or {}
    folds = cv.get("folds") or []
    jack = cv.get("jackknife_sd") or {}
    fig = plt.figure(figsize=(10.0, 7.0))
    grid = fig.add_gridspec(2, 3, height_ratios=[1.0, 1.2], hspace=0.55, wspace=0.35)
    x = np.arange(len(folds))
    names = [_name(f["log"]) for f in folds]
    bounds = (profile.extra.get("solve") or {}).get("bounds") or {}
    for i, (key, label) in enumerate(GLOBALS):
        ax = fig.add_subplot(grid[0, i])
        v, sd = float(getattr(profile, key)), float(profile.sd.get(key, 0.0))
        ax.axhline(v, color=EST_COLOR, lw=1.5, label="the profile (all logs)")
        lo, hi, reached = clipped_band(v, 2 * sd, bounds.get(key))
        ax.axhspan(lo, hi, color=EST_COLOR, alpha=0.2,
                   label="±2 sd of the joint solve (inside the bounds)")
        if key in jack and np.isfinite(jack[key]):
            j = float(jack[key])
            for s in (-2, 2):
                ax.axhline(float(np.clip(v + s * j, *bounds[key])) if key in bounds
                           else v + s * j, color=EST_COLOR, ls=":", lw=1,
                           label="±2 jackknife sd" if s < 0 else None)
        for k, b in enumerate(reached):
            ax.axhline(b, color="red", ls="--", lw=1.2,
                       label="bound of the joint solve" if k == 0 else None)
            ax.annotate(f"bound {b:g}", (0.02, b), xycoords=("axes fraction", "data"),
                        fontsize=7, color="red", va="bottom")
        if folds:
            ok = np.array([bool(f.get("fold_success", True)) for f in folds])
            y = np.array([float(f[key]) for f in folds])
            ax.plot(x[ok], y[ok], "o", color="black", ms=4, label="without this log")
            if (~ok).any():
                ax.plot(x[~ok], y[~ok], "x", color="red", ms=6,
                        label="without this log (solve failed)")
            ax.set_xticks(x, [str(k + 1) for k in x], fontsize=7)
            ax.set_xlabel("held-out log", fontsize=8)
        else:
            ax.set_xticks([])
        ax.set_title(f"{label}: {v:.4g}", fontsize=9)
        ax.grid(alpha=0.3)
        if i == len(GLOBALS) - 1:  # every entry of the three panels, each once
            seen: dict[str, Any] = {}
            for a in fig.axes:
                for h, lab in zip(*a.get_legend_handles_labels()):
                    seen.setdefault(lab, h)
            fig.legend(list(seen.values()), list(seen), fontsize=7, loc="upper center",
                       ncol=6, bbox_to_anchor=(0.5, 0.955), frameon=False)
    ax = fig.add_subplot(grid[1, :])
    if folds:
        tr = np.array([float(f["translation_rmse_mm"]) for f in folds])
        rot = np.array([float(f["rotation_rmse_deg"]) for f in folds])
        w = 0.38
        ax.bar(x - w / 2, tr, w, color="tab:blue", label="translation RMSE (mm)")
        ax.bar(x + w / 2, rot, w, color="tab:orange", label="rotation RMSE (deg)")
        for q, vals in ((-1, tr), (1, rot)):
            for k in np.flatnonzero(~np.isfinite(vals)):
                ax.text(x[k] + q * w / 2, 0, "no\nresult", ha="center", va="bottom",
                        fontsize=6, color="red")
        ax.set_xticks(x, [f"{k + 1}: {n}" for k, n in zip(x, names)], rotation=30,
                      ha="right", fontsize=7)
        ax.set_title(
            "each log held out, solved with the other logs' physics, against its reference "
            f"poses (median {cv.get('median_translation_rmse_mm', np.nan):.2f} mm, "
            f"{cv.get('median_rotation_rmse_deg', np.nan):.2f} deg)", fontsize=9)
        ax.legend(fontsize=7, loc="best")
        ax.set_ylabel("held-out pose RMSE")
    else:
        ax.axis("off")
        ax.text(0.5, 0.5, "no leave-one-out: one log, or the cross-validation off (--cv runs "
                "it)\nthe band is the joint solve's sd, a lower bound under model error",
                ha="center", va="center", fontsize=9, transform=ax.transAxes)
    ax.grid(alpha=0.3, axis="y")
    logs = len(profile.logs)
    fig.suptitle(wrap_title(title or f"physics calibrated on {logs} logs", 110), fontsize=10,
                 y=1.0)
    return save_figure(fig, path)


__all__ = ["plot_calibration"]
