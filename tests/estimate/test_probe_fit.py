"""The probe-contact model at given poses (tactile_nlp.estimate.probe_fit), by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tactile_nlp.estimate.probe_fit import cone_scale_rad, probe_fit

SQUARE = np.array([[-50.0, -50.0], [50.0, -50.0], [50.0, 50.0], [-50.0, 50.0]])


def test_offset_and_cone_excess_by_hand() -> None:
    """The square at (10, 0, 90 deg): its face y = 50 of the object is the world face x =
    -40 (outward -x). Probe centres 6 mm out of it (radius 5: offset +1 mm) and 4.5 mm out
    (-0.5 mm); forces along the normal (inside the cone), 30 deg off (30 - atan(0.25)
    outside it) and none (no cone information)."""
    poses = np.tile([10.0, 0.0, math.pi / 2], (3, 1))
    probe = np.array([[-46.0, 0.0], [-44.5, 5.0], [-46.0, -5.0]])
    a = math.radians(30.0)
    force = np.array([[-2.0, 0.0], [-math.cos(a), math.sin(a)], [0.0, 0.0]])
    fit = probe_fit(SQUARE, poses, probe, force, 5.0, 0.25, 0.05)
    np.testing.assert_allclose(fit.offset_mm, [1.0, -0.5, 1.0], atol=1e-9)
    assert fit.cone_excess_rad[0] == 0.0
    assert fit.cone_excess_rad[1] == pytest.approx(a - math.atan(0.25), abs=1e-9)
    assert math.isnan(fit.cone_excess_rad[2])
    assert fit.median_offset_mm() == pytest.approx(1.0)


def test_cone_scale_is_the_median_excess_outside_the_cone_with_a_floor() -> None:
    e = np.radians([0.0, 0.0, 2.0, 4.0, 9.0, np.nan])
    assert cone_scale_rad(e) == pytest.approx(math.radians(4.0))
    assert cone_scale_rad(np.radians([0.0, 0.5])) == pytest.approx(math.radians(1.0))
    assert cone_scale_rad(np.zeros(3)) == pytest.approx(math.radians(1.0))
