"""The rig's probe shift: the probe frame's constant offset from the pose reference's frame.

A robot logs its probe from its kinematics, the object's first pose from vision (the MIT
pushes: a Vicon). If the two world frames differ by a constant translation ``s``, a probe
centre logged at ``p`` is really at ``p + s``, so its distance to the outline at the
reference pose reads ``d = r + o - s . n`` (``n`` the outline's unit normal at the contact,
world frame, ``o`` the probe offset). Pushes in different directions then see different
offsets: on the MIT pushes the rows' offset runs with the push direction, about 1 mm per
unit of the normal's x component, and a constant plus ``s . n`` takes the spread of the
pushes' median offsets from 0.75 to 0.33 mm (results/real_contact.md).

Within one push ``n`` barely turns, so the push's own poses absorb ``s``: it cannot be
sized from the probe and the force alone. It is an **extrinsic calibration**, as a
metrologist aligns two instruments: the calibration logs' own reference poses (their
``true_*`` columns) give it, by linear least squares of the rows' offsets at those poses on
``(1, n_x, n_y)``, each log weighted equally. A push solved later never uses its own
reference poses beyond the first: it takes ``s`` from the profile (``rig.probe_shift_mm``).

The standard deviation is the jackknife's over the logs; the leave-one-log-out
cross-validation fits without each log and predicts its median offset (with and without
the shift: the RMS of the misses over the logs says what the shift explains).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from tactile_nlp.estimate.probe_fit import probe_fit

SHIFT_BOUND_MM = 5.0  # |each component| of a fitted shift; beyond it the fit is refused
MIN_LOGS = 3
MIN_SPREAD = 0.02  # smallest eigenvalue of the logs' normal-direction covariance (unit^2)
SOURCE = ("extrinsic calibration: the calibration logs' reference poses (their true_* "
          "columns, the Vicon); a push solved with the profile uses only its first pose")


@dataclass(frozen=True)
class LogRows:
    """One calibration log's rows in contact at its reference poses."""

    name: str
    offset_mm: np.ndarray  # (m,) the probe's distance to the outline minus the radius
    normal: np.ndarray  # (m, 2) the outline's unit normal at the contact, world frame


def reference_rows(name: str, vertices: np.ndarray, true_pose: np.ndarray, probe: np.ndarray,
                   in_contact: np.ndarray, radius_mm: float, temperature_mm: float) -> LogRows:
    """The log's rows in contact at its reference poses (:func:`probe_fit`)."""
    m = np.asarray(in_contact, bool)
    fit = probe_fit(vertices, np.asarray(true_pose, float)[m], np.asarray(probe, float)[m],
                    np.full((int(m.sum()), 2), np.nan), radius_mm, 0.0, temperature_mm)
    return LogRows(name, fit.offset_mm, fit.normal)


def _fit(rows: list[LogRows]) -> tuple[float, np.ndarray, float]:
    """(offset at the reference, shift s, smallest eigenvalue of the normals' spread) by
    least squares with each log weighted equally: offset = o - s . n."""
    X, y, w = [], [], []
    for r in rows:
        k = len(r.offset_mm)
        if k == 0:
            continue
        X.append(np.column_stack([np.ones(k), r.normal]))
        y.append(r.offset_mm)
        w.append(np.full(k, 1.0 / math.sqrt(k)))
    A, b, wt = np.vstack(X), np.concatenate(y), np.concatenate(w)
    beta, *_ = np.linalg.lstsq(A * wt[:, None], b * wt, rcond=None)
    n = A[:, 1:]
    ww = wt ** 2 / np.sum(wt ** 2)
    mean = ww @ n
    cov = (n - mean).T @ ((n - mean) * ww[:, None])
    return float(beta[0]), -beta[1:], float(np.linalg.eigvalsh(cov)[0])


def _median_miss(r: LogRows, offset: float, shift: np.ndarray) -> float:
    """The log's median offset left after the model (what a held-out push would see)."""
    return float(np.median(r.offset_mm - (offset - r.normal @ shift)))


def calibrate_shift(rows: list[LogRows]) -> dict[str, Any]:
    """The rig's probe shift from the calibration logs' rows at their reference poses: the
    profile's ``rig`` section, or one with ``probe_shift_mm`` absent and the ``reason``
    where the logs cannot size it (too few logs, all pushed along one direction, or a fit
    beyond +-SHIFT_BOUND_MM)."""
    used = sum(1 for r in rows if len(r.offset_mm))
    out: dict[str, Any] = {"source": SOURCE, "logs": used}
    if used < MIN_LOGS:
        out["reason"] = f"{used} logs with contact rows; the shift needs {MIN_LOGS}"
        return out
    offset, shift, spread = _fit(rows)
    if spread < MIN_SPREAD:
        out["reason"] = (f"the logs' contact normals point along one direction (spread "
                         f"{spread:.3g} < {MIN_SPREAD}): push in more directions")
        return out
    if np.any(np.abs(shift) > SHIFT_BOUND_MM):
        out["reason"] = (f"the fitted shift ({shift[0]:+.2f}, {shift[1]:+.2f}) mm lies beyond "
                         f"+-{SHIFT_BOUND_MM:g} mm: the logs do not fit a constant shift")
        return out
    folds, miss0, miss1 = [], [], []
    for k, r in enumerate(rows):  # one fold per log, in the logs' order
        o_k, s_k, _ = _fit(rows[:k] + rows[k + 1:])
        c_k = float(np.mean([np.median(q.offset_mm) for j, q in enumerate(rows)
                             if j != k and len(q.offset_mm)]))
        if len(r.offset_mm):
            miss0.append(float(np.median(r.offset_mm)) - c_k)
            miss1.append(_median_miss(r, o_k, s_k))
        folds.append({"log": r.name, "probe_shift_mm": [float(s_k[0]), float(s_k[1])],
                      "offset_at_reference_mm": o_k, "held_out_median_miss_mm":
                      _median_miss(r, o_k, s_k) if len(r.offset_mm) else None})
    n = len(rows)
    jack = np.array([f["probe_shift_mm"] for f in folds])
    jack_o = np.array([f["offset_at_reference_mm"] for f in folds])
    out.update({
        "probe_shift_mm": [float(shift[0]), float(shift[1])],
        "probe_shift_sd_mm": [float(v) for v in np.std(jack, axis=0) * math.sqrt(n - 1)],
        "offset_at_reference_mm": offset,
        "offset_at_reference_sd_mm": float(np.std(jack_o) * math.sqrt(n - 1)),
        "bounds_mm": [-SHIFT_BOUND_MM, SHIFT_BOUND_MM],
        "pushes_median_offset_sd_mm": float(np.std(
            [_median_miss(r, offset, shift) for r in rows if len(r.offset_mm)], ddof=1)),
        "cross_validation": {
            "kind": "leave one log out: the held-out log's median offset, predicted",
            "rms_miss_without_shift_mm": float(np.sqrt(np.mean(np.square(miss0)))),
            "rms_miss_with_shift_mm": float(np.sqrt(np.mean(np.square(miss1)))),
            "folds": folds},
    })
    return out


def reference_log(problem: Any, shift_mm: Any, purpose: str) -> tuple[Any, Any]:
    """A calibration log and its reference: the problem's log with the rig's probe shift
    ``shift_mm`` added (:func:`shifted`: as the import of a later push with the profile
    adds it), and its truth (outline and reference poses). Raises PipelineError naming the
    problem file where it has no reference; ``purpose`` says what needs one."""
    from tactile_nlp.estimate.outcome import PipelineError
    from tactile_nlp.estimate.pipeline import load_data

    log, truth, _ = load_data(problem)
    if truth is None:
        raise PipelineError(f"{problem.source}: {purpose} needs logs with a reference: the "
                            "object's outline (object.polygon or object.ellipse) and the "
                            "log's true poses (true_x, true_y, true_theta)")
    return shifted(log, shift_mm), truth


def shifted(log: Any, shift_mm: Any) -> Any:
    """A contact log with ``shift_mm`` added to its probe centres and contact points (the
    contacts were made as probe - r n, so they move with the probe); ``None``: no shift."""
    if shift_mm is None:
        return log
    s = np.asarray(shift_mm, dtype=float)
    if not np.any(s):
        return log
    return replace(log, probe=np.asarray(log.probe, float) + s,
                   contact=np.asarray(log.contact, float) + s)
