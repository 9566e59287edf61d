"""The commanded simulator: each action kind against the mechanics and the geometry."""

import numpy as np
import pytest

from tactile_nlp.data.commanded import Approach, CommandedSimulator, Follow, Push
from tactile_nlp.model.geometry import point_polygon_distance, to_object

SQUARE = np.array([[-50.0, -50.0], [50.0, -50.0], [50.0, 50.0], [-50.0, 50.0]])


def sim(probe=(10.0, -80.0), pose=(0.0, 0.0, 0.0)) -> CommandedSimulator:
    return CommandedSimulator(SQUARE, 5.0, 0.25, np.array(pose), np.array(probe), step_mm=1.0)


def test_approach_makes_first_contact_where_the_geometry_says():
    s = sim()
    s.run(Approach(target=(10.0, -50.0), direction=(0.0, 1.0), standoff_mm=20.0))
    log = s.log()
    assert log.in_contact[-1] and not log.in_contact[:-1].any()
    np.testing.assert_allclose(log.probe[-1], [10.0, -55.0], atol=1e-9)
    np.testing.assert_allclose(log.contact[-1], [10.0, -50.0], atol=1e-9)
    np.testing.assert_allclose(log.normal[-1], [0.0, -1.0], atol=1e-9)
    np.testing.assert_allclose(log.true_pose[-1], [0.0, 0.0, 0.0], atol=1e-9)  # no push


def test_approach_of_a_rotated_object_at_a_vertex():
    s = sim(probe=(0.0, -120.0), pose=(0.0, 0.0, np.pi / 4))
    s.run(Approach(target=(0.0, -60.0), direction=(0.0, 1.0), standoff_mm=20.0, reach_mm=40))
    np.testing.assert_allclose(s.log().probe[-1], [0.0, -50 * np.sqrt(2) - 5.0], atol=1e-9)


def test_approach_that_misses_logs_rows_without_contact():
    s = sim(probe=(80.0, -80.0))
    s.run(Approach(target=(80.0, -50.0), direction=(0.0, 1.0), standoff_mm=10.0))
    assert not s.log().in_contact.any()


def test_push_through_the_centroid_translates_without_rotation():
    s = sim()
    s.run(Approach(target=(0.0, -50.0), direction=(0.0, 1.0)))
    s.run(Push(direction=(0.0, 1.0), distance_mm=20.0))
    log = s.log()
    np.testing.assert_allclose(log.true_pose[-1], [0.0, 20.0, 0.0], atol=1e-9)
    assert log.in_contact[-20:].all()


def test_off_centre_push_turns_the_object_the_way_the_moment_says():
    s = sim(probe=(30.0, -80.0))
    s.run(Approach(target=(30.0, -50.0), direction=(0.0, 1.0)))
    s.run(Push(direction=(0.0, 1.0), distance_mm=10.0))
    pose = s.log().true_pose[-1]
    assert pose[1] > 0 and pose[2] > 0  # a push right of the centroid turns it counter-clockwise


def test_retreat_loses_contact_and_the_object_holds_still():
    s = sim()
    s.run(Approach(target=(0.0, -50.0), direction=(0.0, 1.0)))
    s.run(Push(direction=(0.0, -1.0), distance_mm=5.0))
    log = s.log()
    assert not log.in_contact[-5:].any()
    np.testing.assert_allclose(log.true_pose[-1], [0.0, 0.0, 0.0], atol=1e-9)


@pytest.mark.parametrize("sense", [1, -1])
def test_follow_stays_in_contact_and_goes_the_commanded_way(sense):
    s = sim()
    s.run(Approach(target=(0.0, -50.0), direction=(0.0, 1.0)))
    s.run(Follow(length_mm=30.0, sense=sense))
    log = s.log()
    local = np.array([to_object(p[None], q)[0] for p, q in zip(log.probe, log.true_pose)])
    dist = point_polygon_distance(local, SQUARE)
    np.testing.assert_allclose(dist[-30:], 5.0, atol=1e-6)
    assert np.sign(local[-1, 0]) == sense  # counter-clockwise along the lower edge: +x
    assert s.travel_mm > 30 + 25  # approach standoff + the follow


def test_follow_needs_a_contact():
    with pytest.raises(ValueError, match="not in contact"):
        sim().run(Follow(length_mm=5.0))


def test_a_short_follow_steps_as_the_chunked_simulator_does():
    a, b = sim(), sim()
    for s in (a, b):
        s.run(Approach(target=(0.0, -50.0), direction=(0.0, 1.0)))
    a.run(Follow(length_mm=60.0))  # 60 steps: one call each
    b.step_mm = 0.5
    b.run(Follow(length_mm=60.0))  # 120 steps: the chunked run
    b_log = b.log()
    la = a.log()
    # same mechanics at two step sizes: the probe ends on the same offset curve, in contact
    assert la.in_contact[-60:].all() and b_log.in_contact[-120:].all()
    np.testing.assert_allclose(la.probe[-1], b_log.probe[-1], atol=1.5)


def test_one_stepping_loop_serves_every_world_through_its_step_hook():
    """An approach and a push step through CommandedWorld's loop: straight steps of at
    most step_mm to the goal, one hook call (and row) each, an approach ending at the step
    that first touches; a world supplies only the hooks (the engine world is one)."""
    from tactile_nlp.data.commanded import CommandedWorld

    class Wall(CommandedWorld):  # a wall at y = 0: touching from y >= -1
        def __init__(self) -> None:
            self.probe, self.step_mm, self.rows, self.moves = np.array([0.0, -10.0]), 2.0, [], []

        def touching(self) -> bool:
            return self.probe[1] >= -1.0

        def _step(self, move, stop_at_contact=False):  # noqa: ANN001, ANN202
            self.moves.append(np.asarray(move).copy())
            self.probe = self.probe + move
            self.rows.append(self.probe.copy())
            return self.touching()

    w = Wall()
    assert w.run(Approach(target=(0.0, 0.0), direction=(0.0, 1.0), standoff_mm=5.0)) == 5
    np.testing.assert_allclose(w.probe, [0.0, -1.0])  # to the standoff 2 + 2 + 1, then 2 + 2
    assert max(np.hypot(*m) for m in w.moves) <= 2.0 + 1e-12
    assert w.run(Push(direction=(1.0, 0.0), distance_mm=3.0)) == 2  # 2 + 1 mm
    np.testing.assert_allclose(w.probe, [3.0, -1.0])
    assert issubclass(CommandedSimulator, CommandedWorld)
    assert "_move" not in vars(CommandedSimulator) and "run" not in vars(CommandedSimulator)
    import importlib.util

    if importlib.util.find_spec("mujoco") is not None:  # the engine world: the hooks only
        from tactile_nlp.bench.engine_world import EngineWorld

        assert issubclass(EngineWorld, CommandedWorld)
        assert not {"_move", "run", "_approach"} & set(vars(EngineWorld))
