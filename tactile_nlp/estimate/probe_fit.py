"""How well the probe-contact model holds at given poses: the probe's distance off its radius
and the force's angle outside the friction cone, row by row.

Contacts from the probe (``estimation.contacts: probe``) measure two things a row: the probe
centre sits at the probe radius (plus an offset) from the outline, and the force lies inside
the friction cone around the outline's normal at the contact. At a solve's poses these give
what a profile needs beyond its mean offset (:mod:`tactile_nlp.estimate.calibrate`: the
offset's spread between pushes, the scale of the cone term's robust loss); at the Vicon poses
(a study only) what the data allow.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tactile_nlp.model.geometry import rotate, softmin_probe_contact, to_object_xy


@dataclass(frozen=True)
class ProbeFit:
    """Per row: the probe's distance from the outline minus the radius (mm) and the force
    direction's angle outside the cone (rad, 0 inside; NaN where no force was measured)."""

    offset_mm: np.ndarray
    cone_excess_rad: np.ndarray
    normal: np.ndarray | None = None  # (m, 2) the outline's unit normal at the contact, world

    def median_offset_mm(self) -> float:
        """The push's offset: the median of the rows' (robust to a few off rows)."""
        return float(np.median(self.offset_mm)) if len(self.offset_mm) else math.nan


def probe_fit(shape: np.ndarray, poses: np.ndarray, probe: np.ndarray, force: np.ndarray,
              radius_mm: float, mu_c: float, temperature_mm: float) -> ProbeFit:
    """The fit of rows with probe centres ``probe`` (m, 2, world, mm) and forces ``force``
    (m, 2, world; only the direction counts) at ``poses`` (m, 3) of the outline ``shape``
    (object frame): the NLP's softmin contact (:func:`softmin_probe_contact`)."""
    poses = np.asarray(poses, dtype=float)
    probe = np.asarray(probe, dtype=float)
    ox, oy = to_object_xy(probe[:, 0], probe[:, 1], (poses[:, 0], poses[:, 1], poses[:, 2]))
    d, _, _, nx, ny = softmin_probe_contact(ox, oy, np.asarray(shape, float), temperature_mm)
    wx, wy = rotate(np.asarray(nx), np.asarray(ny), poses[:, 2])
    f = np.asarray(force, dtype=float)
    ang = np.abs(np.arctan2(wx * f[:, 1] - wy * f[:, 0], wx * f[:, 0] + wy * f[:, 1]))
    excess = np.maximum(0.0, ang - math.atan(mu_c))
    excess[~(np.hypot(f[:, 0], f[:, 1]) > 0)] = np.nan
    return ProbeFit(np.asarray(d, dtype=float) - radius_mm, excess,
                    np.column_stack([np.asarray(wx, float), np.asarray(wy, float)]))


def cone_scale_rad(excess: np.ndarray, floor_deg: float = 1.0) -> float:
    """The scale of the cone term's robust loss from rows' excess angles: the median excess
    of the rows outside the cone (what a typical row off the model's cone does), at least
    ``floor_deg``. A row a few scales out then weighs about the logarithm of its excess."""
    e = np.asarray(excess, dtype=float)
    out = e[np.isfinite(e) & (e > 0)]
    med = float(np.median(out)) if len(out) else 0.0
    return max(med, math.radians(floor_deg))
