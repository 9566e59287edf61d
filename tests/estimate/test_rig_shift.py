"""The rig's probe shift: sized from the calibration logs' rows at their reference poses."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tactile_nlp.data.contact_log import ContactLog
from tactile_nlp.estimate.rig_shift import (
    SHIFT_BOUND_MM,
    LogRows,
    calibrate_shift,
    reference_rows,
    shifted,
)

SHIFT = np.array([0.95, -0.15])  # the probe frame's offset, mm
OFFSET = 0.3  # the probe offset at the reference, mm


def logs(directions_deg: list[float], shift: np.ndarray = SHIFT, noise: float = 0.05,
         seed: int = 0) -> list[LogRows]:
    """Logs pushed along the given normal directions (each turning by +-10 deg): their rows'
    offsets read o - s . n plus noise."""
    rng = np.random.default_rng(seed)
    out = []
    for k, a in enumerate(directions_deg):
        ang = np.radians(a + rng.uniform(-10, 10, 80))
        n = np.column_stack([np.cos(ang), np.sin(ang)])
        out.append(LogRows(f"log{k}", OFFSET - n @ shift + noise * rng.standard_normal(80), n))
    return out


def test_the_shift_comes_back_with_its_sd_and_cross_validation() -> None:
    rig = calibrate_shift(logs([0, 50, 100, 170, 230, 300]))
    assert np.allclose(rig["probe_shift_mm"], SHIFT, atol=0.03)
    assert rig["offset_at_reference_mm"] == pytest.approx(OFFSET, abs=0.03)
    assert all(0 < s < 0.05 for s in rig["probe_shift_sd_mm"])
    cv = rig["cross_validation"]
    assert len(cv["folds"]) == 6
    # a held-out log's median offset is predicted far better with the shift than without
    assert cv["rms_miss_with_shift_mm"] < 0.05 < 0.5 < cv["rms_miss_without_shift_mm"]
    assert rig["pushes_median_offset_sd_mm"] < 0.05
    assert "extrinsic" in rig["source"] and "first pose" in rig["source"]


def test_no_shift_is_found_where_there_is_none() -> None:
    rig = calibrate_shift(logs([0, 90, 180, 270], shift=np.zeros(2)))
    assert np.allclose(rig["probe_shift_mm"], 0, atol=0.03)


def test_logs_that_cannot_size_it_say_why() -> None:
    assert "needs 3" in calibrate_shift(logs([0, 90]))["reason"]
    one_way = logs([40, 40, 40, 40])
    one_way = [LogRows(r.name, r.offset_mm, np.repeat(r.normal[:1], len(r.offset_mm), 0))
               for r in one_way]
    rig = calibrate_shift(one_way)
    assert "probe_shift_mm" not in rig and "one direction" in rig["reason"]
    far = calibrate_shift(logs([0, 90, 180, 270], shift=np.array([2 * SHIFT_BOUND_MM, 0.0])))
    assert "probe_shift_mm" not in far and "beyond" in far["reason"]


def test_reference_rows_and_the_shifted_log_by_hand() -> None:
    """A square of half size 10 at the origin turned 90 deg: a probe at (0, 16) world touches
    the side whose outward normal is +y; radius 5 gives an offset of 1."""
    square = np.array([[-10.0, -10.0], [10.0, -10.0], [10.0, 10.0], [-10.0, 10.0]])
    pose = np.array([[0.0, 0.0, math.pi / 2]] * 3)
    probe = np.array([[0.0, 16.0], [1.0, 16.0], [50.0, 50.0]])
    r = reference_rows("x", square, pose, probe, np.array([True, True, False]), 5.0, 0.01)
    assert np.allclose(r.offset_mm, 1.0, atol=1e-3)
    assert np.allclose(r.normal, [[0.0, 1.0]] * 2, atol=1e-6)
    log = ContactLog(t=np.arange(3.0), probe=probe, contact=probe - [0, 5], normal=np.zeros((3, 2))
                     + [0, 1], in_contact=np.array([True, True, False]))
    s = shifted(log, (0.5, -0.25))
    assert np.allclose(s.probe, probe + [0.5, -0.25])
    assert np.allclose(s.contact[:2], probe[:2] - [0, 5] + [0.5, -0.25])
    assert np.isnan(s.contact[2]).all() and shifted(log, (0.0, 0.0)) is log
