"""The touch-every-side bound: against a hand count, and its assumption on a simulated log."""

from __future__ import annotations

import math

import numpy as np

from tactile_nlp.bench.exploration_bound import log_geometry, touch_all_sides_bound
from tactile_nlp.data.commanded import CommandedSimulator, Follow
from tactile_nlp.model.mechanics import limit_surface_c

SQUARE = np.array([[-50.0, -50.0], [50.0, -50.0], [50.0, 50.0], [-50.0, 50.0]])


def test_bound_of_a_square_from_the_middle_of_a_side_is_the_hand_count() -> None:
    # from the middle of the bottom side (r = 5): the sides at either end are 50 mm away,
    # the top one 50 + a quarter arc + 100 either way; the best route goes to the top one way
    # (157.85 mm, touching the side beside it) and back 157.85 + 50 the other way
    quarter = 0.5 * math.pi * 5.0
    top = 50.0 + quarter + 100.0
    tol = 0.5  # a contact within 0.5 mm of a side touches it: the vertex's side 0.5 mm early
    hand = top - tol + 2 * (50.0 - tol)
    got = touch_all_sides_bound(SQUARE, 5.0, np.array([0.0, -55.0]))
    assert abs(got - hand) < 0.3, (got, hand)
    # and the bound is below the route that goes right round (could fail: a wrong arc sum)
    assert got < 50 + 3 * quarter + 300 - tol


def test_bound_is_zero_when_the_start_touches_every_side_and_grows_with_the_tolerance() -> None:
    tri = np.array([[0.0, 0.0], [1.0, 0.0], [0.5, 0.8]])
    assert touch_all_sides_bound(tri, 5.0, np.array([0.5, -5.0])) == 0.0
    loose = touch_all_sides_bound(SQUARE, 5.0, np.array([0.0, -55.0]), tol_mm=10.0)
    assert loose < touch_all_sides_bound(SQUARE, 5.0, np.array([0.0, -55.0]))


def test_a_pushed_square_touches_every_side_no_earlier_than_the_bound_less_the_lead() -> None:
    start = np.array([0.0, -55.0])
    sim = CommandedSimulator(SQUARE, 5.0, 0.25, np.zeros(3), start, step_mm=1.0,
                             c=float(limit_surface_c(SQUARE)))
    sim.run(Follow(400.0, 1))
    touched, ahead = log_geometry(sim.log(), SQUARE)
    bound = touch_all_sides_bound(SQUARE, 5.0, start)
    assert touched is not None and ahead >= 0.0
    assert touched >= bound - ahead - 1.0  # 1 mm: one probe step
    # following one way round is far from the bound's there-and-back route
    assert touched > bound + 40.0
