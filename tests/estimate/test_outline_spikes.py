"""The plausibility check of an estimated outline (tactile_nlp.estimate.plausibility
.check_outline): hand-made polygons that cross themselves or have a needle are refused,
smooth, triangular and concave ones pass."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from tactile_nlp.estimate.initial_guess import circle_shape
from tactile_nlp.estimate.plausibility import (
    SPIKE_ANGLE_DEG,
    Plausibility,
    check,
    check_outline,
    outline_spikes,
)

# ten real hexagon pushes solved jointly at subsample 7 (mode PS, 16 control points): a
# needle at control point 5 (inner angle 20.6 deg), the untouched sides pulled inside
NEEDLE_HEX = np.array([
    [53.0, 3.5], [52.6, 29.4], [29.0, 20.1], [3.6, 21.9], [-5.7, 45.7], [-16.4, 22.4],
    [-14.6, 47.9], [-38.9, 40.7], [-46.5, 16.7], [-52.5, -8.0], [-53.6, -33.4],
    [-38.8, -12.5], [-16.6, -25.0], [8.5, -29.4], [30.3, -16.2], [54.8, -23.5]])


def _on_outline(vertices: np.ndarray, n: int, offset: float = 0.0) -> np.ndarray:
    """``n`` points evenly spaced by arc length along a closed polygon (control points as a
    solve might place them), the first ``offset`` of a spacing past vertex 0."""
    v = np.vstack([vertices, vertices[:1]])
    s = np.r_[0.0, np.cumsum(np.hypot(*np.diff(v, axis=0).T))]
    t = (np.arange(n) + offset) / n * s[-1]
    return np.column_stack([np.interp(t, s, v[:, 0]), np.interp(t, s, v[:, 1])])


def _problems(shape: np.ndarray) -> Plausibility:
    out = Plausibility()
    check_outline(out, shape)
    return out


def test_inner_angles_of_hand_polygons() -> None:
    assert outline_spikes(circle_shape(16, 50.0))[0] == pytest.approx(157.5)
    square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    angle, _, crossings = outline_spikes(square)
    assert angle == pytest.approx(90.0) and crossings == []
    # a reflex vertex is measured by the angle between its edges: 270 deg reads 90
    ell = np.array([[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2]], dtype=float)
    assert outline_spikes(ell)[0] == pytest.approx(90.0)
    angle, i, _ = outline_spikes(NEEDLE_HEX)
    assert i == 5 and angle == pytest.approx(20.6, abs=0.1)


@pytest.mark.parametrize("offset", [0.0, 0.25, 0.5])
@pytest.mark.parametrize("name, vertices", [
    ("equilateral", np.array([[0.0, 0.0], [120.0, 0.0], [60.0, 103.92]])),
    # the real-push dataset's sharpest triangle (legs 126 and 176 mm: a 35.5 deg corner)
    ("sharp triangle", np.array([[45.0, -131.0], [-81.0, 45.0], [45.0, 45.0]])),
    ("rectangle", np.array([[-45.0, -67.5], [45.0, -67.5], [45.0, 67.5], [-45.0, 67.5]])),
    # concave: a square with a notch 30 mm deep and 30 mm wide cut into one side
    ("notched", np.array([[-50.0, -50.0], [50.0, -50.0], [50.0, 50.0], [15.0, 50.0],
                          [15.0, 20.0], [-15.0, 20.0], [-15.0, 50.0], [-50.0, 50.0]])),
    # concave: a four-armed star, arms at 90 deg, inner vertices at 40 % of the radius
    ("star", np.array([[60 * np.cos(a) if k % 2 == 0 else 24 * np.cos(a),
                        60 * np.sin(a) if k % 2 == 0 else 24 * np.sin(a)]
                       for k, a in enumerate(np.arange(8) * np.pi / 4)])),
])
def test_smooth_triangular_and_concave_outlines_pass(name: str, vertices: np.ndarray,
                                                     offset: float) -> None:
    for n in (len(vertices), 16, 32):
        shape = vertices if n == len(vertices) else _on_outline(vertices, n, offset)
        out = _problems(shape)
        assert out.ok, (name, n, out.problems)
        assert out.outline_min_angle_deg >= SPIKE_ANGLE_DEG


def test_a_needle_is_refused() -> None:
    out = _problems(NEEDLE_HEX)
    assert out.codes == ["outline"]
    assert "needle at control point 5 (-16.4, 22.4) mm" in out.problems[0]
    assert "inner angle of 20.6 deg (limit 25 deg" in out.problems[0]
    # a circle with one control point pulled out into a spike
    spike = circle_shape(16, 50.0)
    spike[3] *= 3.0
    assert _problems(spike).codes == ["outline"]
    # a sharp, thin triangle (a 20 deg corner) is a needle too
    thin = np.array([[0.0, 0.0], [100.0, -17.6], [100.0, 17.6]])
    assert _problems(thin).codes == ["outline"]


def test_a_self_crossing_outline_is_refused() -> None:
    # a figure of eight: its corners are 45-90 deg wide, but two edges cross
    bowtie = np.array([[0.0, 0.0], [100.0, 100.0], [100.0, 0.0], [0.0, 100.0]])
    out = _problems(bowtie)
    assert out.codes == ["outline"]
    assert "the outline crosses itself (1 pair(s) of edges" in out.problems[0]
    # a circle traced with two neighbouring control points swapped
    twisted = circle_shape(16, 50.0)
    twisted[[4, 5]] = twisted[[5, 4]]
    assert "crosses itself" in _problems(twisted).problems[0]


def test_check_makes_the_outline_check_where_the_shape_is_estimated(square) -> None:
    n = 21
    x = np.linspace(-40.0, 40.0, n)
    contact = np.column_stack([x, np.full(n, -50.0)])
    data = SimpleNamespace(contact=contact, knots=np.arange(n), n_knots=n,
                           motion_intervals=tuple(range(n - 1)))
    probe, poses = contact + np.array([0.0, -5.0]), np.zeros((n, 3))
    needle = np.array([[-50.0, -50.0], [50.0, -50.0], [50.0, 50.0], [0.0, 50.0],
                       [-5.0, 0.0], [-10.0, 50.0], [-50.0, 50.0]])
    pl = check(needle, poses, 38.0, data, probe, 0.0, circle_shape(8, 30.0))
    assert pl.codes == ["outline"] and not pl.ok and not pl.blow_up
    assert pl.outline_min_angle_deg == pytest.approx(np.degrees(2 * np.arctan(5 / 50)))
    # a known shape (mode P) is not checked, nor where the caller checks it once itself
    assert check(needle, poses, 38.0, data, probe, 0.0, needle, shape_known=True).ok
    assert check(needle, poses, 38.0, data, probe, 0.0, circle_shape(8, 30.0),
                 outline=False).ok
    assert check(square, poses, 38.0, data, probe, 0.0, circle_shape(8, 30.0)).ok
