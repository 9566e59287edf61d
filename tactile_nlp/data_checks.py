"""Checks of a contact log against the model, before anything is solved.

The estimator assumes a round probe of the configured radius touching a rigid object that the
pushes move: the contact sits one probe radius from the probe centre, the normal points from
the object into the probe, the contacts vary, and the probe pushes into the object somewhere.
Data that contradict this used to be solved without a word (normals flipped: G 17 mm with
exit 0; contacts 50 mm from a 5 mm probe: G 34 mm; all rows identical: "G = 0.0, cost 0.0",
which looks perfect). Each rule here is either an error (the data cannot be what the file
says: exit 2 before the solve) or a warning kept with the result, and names the rows.

Rows are 1-based data rows, as :class:`~tactile_nlp.contact_log.ContactLogError` counts them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from tactile_nlp.contact_log import ContactLog

MAX_ROWS_SHOWN = 5  # rows named in a message
FLIPPED_FRACTION = 0.5  # normals facing away from the probe at more rows than this: an error
MIN_SPREAD_MM = 0.1  # contacts (or the probe) within this of each other everywhere: no data
MIN_PUSH_MM = 0.05  # total probe travel into the object below this: nothing is pushed


class DataError(ValueError):
    """The log contradicts the model so plainly that solving it would be meaningless."""


@dataclass(frozen=True)
class Finding:
    """One contradiction between the log and the model."""

    level: Literal["error", "warning"]
    message: str  # what is wrong, with numbers and the first rows


def _rows(idx: np.ndarray) -> str:
    shown = ", ".join(str(int(i) + 1) for i in idx[:MAX_ROWS_SHOWN])
    more = f" and {len(idx) - MAX_ROWS_SHOWN} more" if len(idx) > MAX_ROWS_SHOWN else ""
    return f"row{'s' if len(idx) > 1 else ''} {shown}{more}"


def _spread(points: np.ndarray) -> float:
    """Diagonal of the bounding box, mm."""
    return float(np.hypot(*(points.max(axis=0) - points.min(axis=0))))


def check_log(log: ContactLog, probe_radius: float) -> list[Finding]:
    """Every contradiction between ``log`` and the model of a probe of ``probe_radius`` mm."""
    found: list[Finding] = []
    n = len(log)
    rel = log.probe - log.contact  # contact -> probe centre

    if _spread(log.contact) < MIN_SPREAD_MM:
        found.append(Finding("error", f"the contacts do not vary: all {n} rows lie within "
                             f"{MIN_SPREAD_MM} mm of ({log.contact[0, 0]:.6g}, "
                             f"{log.contact[0, 1]:.6g}) mm, so they say nothing of a shape"))
    if _spread(log.probe) < MIN_SPREAD_MM:
        found.append(Finding("error", f"the probe does not move: all {n} rows lie within "
                             f"{MIN_SPREAD_MM} mm of ({log.probe[0, 0]:.6g}, "
                             f"{log.probe[0, 1]:.6g}) mm, so nothing is pushed"))

    facing = np.einsum("ij,ij->i", log.normal, rel)
    away = np.flatnonzero(facing < 0)
    if len(away) > FLIPPED_FRACTION * n:
        found.append(Finding("error", f"the normals point from the probe into the object at "
                             f"{len(away)} of {n} rows ({_rows(away)}); normal_x, normal_y "
                             "must point from the object into the probe (flip their sign?)"))
    elif len(away):
        found.append(Finding("warning", f"the normal points away from the probe at "
                             f"{len(away)} of {n} rows ({_rows(away)}): noisy contacts, or "
                             "normals of the wrong sign there"))

    # the probe centre's distance from the contact along the normal: one radius (contact
    # noise is symmetric along it, unlike the Euclidean distance, which noise biases up)
    dist = facing
    offset = float(np.median(dist) - probe_radius)
    far = max(2.0 * probe_radius, 10.0)  # beyond any calibration offset: another model
    if abs(offset) > far:
        found.append(Finding("error", f"the contacts sit {np.median(dist):.3g} mm from the "
                             f"probe centre along the normal (median over {n} rows), but the "
                             f"probe radius is "
                             f"{probe_radius:g} mm: check probe.radius and the contact "
                             "columns (contact_x, contact_y must be the contact point, "
                             "probe_x, probe_y the probe centre)"))
    else:
        if abs(offset) > max(0.5, 0.1 * probe_radius):
            found.append(Finding("warning", f"the contacts sit {offset:+.2f} mm (median) off "
                                 f"the probe radius {probe_radius:g} mm: a calibration offset "
                                 "or a wrong probe.radius (estimation.probe_radius_search "
                                 "can estimate it)"))
        stray = np.flatnonzero(np.abs(dist - probe_radius) > far)
        if len(stray):
            found.append(Finding("warning", f"{len(stray)} rows have a contact more than "
                                 f"{far:g} mm off the probe radius ({_rows(stray)}): "
                                 "outliers? (estimation.robust: huber)"))

    step = np.diff(log.probe, axis=0)
    push = np.maximum(0.0, -np.einsum("ij,ij->i", step, log.normal[:-1]))
    if n > 1 and push.sum() < MIN_PUSH_MM and _spread(log.probe) >= MIN_SPREAD_MM:
        found.append(Finding("warning", f"the probe never pushes into the object (it moves "
                             f"{float(push.sum()):.3g} mm along the inward normals in all): the "
                             "motion model predicts no motion, so only the contacts fix the "
                             "poses"))
    if log.true_pose is not None and n > 1 and push.sum() >= MIN_PUSH_MM:
        moved = np.abs(log.true_pose - log.true_pose[0]).max(axis=0)
        if moved[0] < 1e-9 and moved[1] < 1e-9 and moved[2] < 1e-12:
            found.append(Finding("warning", "the true pose never changes although the probe "
                                 f"pushes {float(push.sum()):.3g} mm into the object: the data "
                                 "contradict the motion model (a fixed object?)"))
    return found


def enforce(findings: list[Finding], source: str) -> list[str]:
    """Raise :class:`DataError` naming ``source`` if any finding is an error; else return the
    warnings' messages."""
    errors = [f.message for f in findings if f.level == "error"]
    if errors:
        raise DataError(f"{source}: " + "; ".join(errors))
    return [f.message for f in findings if f.level == "warning"]
