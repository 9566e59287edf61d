"""Tests of the physics-check helpers in benchmarks/ (physics_logs, physics_compare).

The engine itself (mujoco) is not needed: the support layout is pure geometry, and the
model-vs-engine comparison must find no mismatch on a log of our own simulator.
"""

from __future__ import annotations

import numpy as np
import pytest

from tactile_nlp.bench import engine_logs as physics_logs
from tactile_nlp.model.geometry import polygon_centroid
from tactile_nlp.model.mechanics import limit_surface_c

physics_compare = pytest.importorskip("physics_compare")

TRIANGLE = np.array([[-60.0, -34.641016], [60.0, -34.641016], [0.0, 69.282032]])


@pytest.mark.parametrize("name", ["square", "triangle"])
def test_cell_feet_are_a_uniform_pressure(name, square):
    v = square if name == "square" else TRIANGLE
    feet, w = physics_logs.support_feet(v, 10.0, "cells")
    assert np.isclose(w.mean(), 1.0)
    cop = (w[:, None] * feet).sum(axis=0) / w.sum()
    assert np.hypot(*(cop - np.array(polygon_centroid(v)))) < 0.05  # mm
    c_feet = float((w * np.hypot(*(feet - cop).T)).sum() / w.sum())
    assert abs(c_feet / float(limit_surface_c(v)) - 1.0) < 0.01


def test_equal_grid_feet_of_a_triangle_are_off_centre():
    feet, _ = physics_logs.support_feet(TRIANGLE, 15.0, "grid")
    assert np.hypot(*feet.mean(axis=0)) > 3.0  # mm: why the grid was replaced


def test_step_mismatch_of_our_own_simulator_is_nil(square, square_log):
    c = float(limit_surface_c(square))
    log, info = square_log(600)
    out = physics_compare.step_mismatch(log, c, 0.25)
    assert out["pushing"] > 500
    assert abs(out["omega_ratio"] - 1.0) < 0.02
    assert out["dir_err_deg"] < 0.5
    assert out["omega_sign"] > 0.99
    assert out["stick_agree"] > 0.95
    assert 0.0 < out["stick_model"] < 0.5
    assert np.isclose(out["net_rot_engine"], out["net_rot_model"], rtol=0.02)
