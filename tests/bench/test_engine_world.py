"""The commanded probe in the physics engine: each action kind against what the engine does,
and `explore --world engine` end to end on a short budget."""

from __future__ import annotations

import csv

import numpy as np
import pytest

pytest.importorskip("mujoco", reason="the physics extra (pip install -e \".[physics]\")")

from tactile_nlp.bench.engine_world import engine_world  # noqa: E402
from tactile_nlp.cli import main  # noqa: E402
from tactile_nlp.config.problem import load_problem  # noqa: E402
from tactile_nlp.data.commanded import Approach, Follow, Push  # noqa: E402


@pytest.fixture(scope="module")
def square_world(problems_dir):
    return load_problem(problems_dir / "square.yaml")


@pytest.mark.parametrize("sense", [1, -1])
def test_follow_in_the_engine_stays_in_contact_and_goes_the_commanded_way(square_world, sense):
    w = engine_world(square_world, 1.0)
    assert w.touching()  # the start: just outside the lower-left corner, sensed
    w.run(Follow(15.0, sense))
    log = w.log()
    assert log.in_contact.all() and len(log) == 16
    assert w.travel_mm == pytest.approx(15.0)
    d = log.probe[-1] - log.probe[0]  # counter-clockwise from the lower-left: along +x
    assert (d[0] > 8.0) if sense > 0 else (d[1] > 8.0)
    # the sensed contact is on the object's surface: the probe radius (plus the sensed gap,
    # under 1 mm) from the probe centre, along the normal
    gap = np.hypot(*(log.probe - log.contact).T) - square_world.probe.radius
    assert np.all((gap > -0.5) & (gap < 1.0))


def test_a_retreat_loses_contact_and_an_approach_finds_the_object_again(square_world):
    w = engine_world(square_world, 1.0)
    w.run(Follow(5.0, 1))
    w.run(Push((0.0, -1.0), 10.0))  # straight away from the bottom edge
    held = w.pose.copy()
    assert not w.touching() and not w.log().in_contact[-1]
    w.run(Approach(target=(0.0, -50.0), direction=(0.0, 1.0), standoff_mm=10.0, reach_mm=15.0,
                   via=((0.0, -70.0),)))
    assert w.touching()
    assert np.hypot(*(w.pose[:2] - held[:2])) < 0.5  # nothing moved it while it was away
    assert w.probe[1] == pytest.approx(-55.0 + w.pose[1], abs=1.5)  # stopped at the edge


def test_explore_in_the_engine_end_to_end(square_yaml, tmp_path):
    out = tmp_path / "engine"
    code = main(["explore", str(square_yaml), "--world", "engine", "--policy", "contour",
                 "--budget-mm", "25", "--follow-mm", "15", "--no-animation", "--out", str(out),
                 "--set", "estimation.solver.max_iter=30"])
    assert code in (0, 3)
    rows = list(csv.DictReader(open(out / "exploration.csv")))
    assert len(rows) == 2 and float(rows[-1]["travel_mm"]) >= 25
    assert (out / "contacts.csv").stat().st_size > 0
