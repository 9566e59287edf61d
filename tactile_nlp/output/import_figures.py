"""The figure of an imported push (``import.png``): what the import made of the recording,
to look at before solving it. Left: the probe's path, the contacts and their normals, and
the outline at the first recorded pose (the estimate's start); the outline at the last
recorded pose is drawn dotted as the truth it is, not an input. Right: the force's magnitude
over time, the rows the import took as in contact shaded."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from tactile_nlp.model.geometry import to_world

MAX_NORMALS = 30  # normals drawn (every k-th contact)
NORMAL_MM = 6.0  # drawn length of a normal


def _closed(v: np.ndarray) -> np.ndarray:
    return np.vstack([v, v[:1]])


def _spans(flag: np.ndarray) -> list[tuple[int, int]]:
    """The runs of True in ``flag`` as (first, last) row indices."""
    d = np.diff(np.r_[0, flag.astype(int), 0])
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1) - 1))


def plot_import(path: Path, imp: Any) -> Path:
    """Write the figure of an :class:`tactile_nlp.data.mit_push.ImportedPush` to ``path``."""
    from tactile_nlp.output.style import (
        CONTACT_COLOR,
        PROBE_COLOR,
        TRUE_COLOR,
        plt,
        save_figure,
        wrap_title,
    )

    inc = np.asarray(imp.detection.in_contact, bool)
    first = int(np.flatnonzero(inc)[0])
    probe = imp.streams.probe
    contact, normal = imp.contact[inc], imp.normal[inc]
    fig, (ax, af) = plt.subplots(1, 2, figsize=(11.0, 5.2),
                                 gridspec_kw={"width_ratios": [1.15, 1.0]})
    start = _closed(to_world(imp.vertices, imp.poses[first]))
    end = _closed(to_world(imp.vertices, imp.poses[-1]))
    ax.plot(end[:, 0], end[:, 1], ":", color="0.45", lw=1.2,
            label="outline at the last recorded pose (Vicon: truth, not an input)")
    ax.plot(start[:, 0], start[:, 1], "-", color=TRUE_COLOR, lw=1.8,
            label="outline at the first pose (the estimate's start)")
    ax.plot(probe[:, 0], probe[:, 1], "-", color=PROBE_COLOR, lw=0.9, label="probe centre")
    ax.plot(probe[first, 0], probe[first, 1], "o", color=PROBE_COLOR, ms=5,
            label="probe at the first contact")
    ax.plot(contact[:, 0], contact[:, 1], ".", color=CONTACT_COLOR, ms=3,
            label=f"contacts ({int(inc.sum())} rows)")
    k = max(1, len(contact) // MAX_NORMALS)
    c, n = contact[::k], normal[::k]
    ax.quiver(c[:, 0], c[:, 1], n[:, 0], n[:, 1], angles="xy", scale_units="xy",
              scale=1.0 / NORMAL_MM, width=0.002, color="tab:olive",
              label=f"normals ({len(c)} of {len(contact)}, drawn {NORMAL_MM:g} mm)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (mm, world)")
    ax.set_ylabel("y (mm)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=2)

    t = imp.streams.t_s
    f = np.hypot(imp.streams.force[:, 0], imp.streams.force[:, 1])
    for a, b in _spans(inc):
        af.axvspan(t[a], t[b], color=CONTACT_COLOR, alpha=0.15, lw=0)
    af.plot(t, f, "-", color="tab:purple", lw=1, label="|force| (N)")
    o = imp.options
    threshold = o.detection.force_threshold_n if o.force is None else o.force.force_threshold_n
    if o.contacts == "force":
        af.axhline(threshold, color="0.3", ls="--", lw=1,
                   label=f"contact threshold {threshold:g} N")
    af.plot([], [], "s", color=CONTACT_COLOR, alpha=0.3, label="rows taken as in contact")
    af.set_xlabel("t (s)")
    af.set_ylabel("|force| (N)")
    af.grid(alpha=0.3)
    af.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=2)
    s = imp.summary()
    how = ("contacts from the Vicon pose (a study setting that uses the truth)"
           if o.contacts == "vicon" else "contacts from the force and the probe (truth-free)")
    force = "frozen, not used" if s["force_frozen"] else "live"
    title = (f"{imp.source.name}: {s['in_contact']} of {s['rows']} rows in contact, "
             f"{how}; rotation {math.degrees(s['object_rotation_rad']):+.1f} deg, effective "
             f"probe radius {imp.effective_radius_mm:.3f} mm; force stream {force}")
    fig.suptitle(wrap_title(title, 110), fontsize=9)
    return save_figure(fig, path)


__all__ = ["plot_import"]
