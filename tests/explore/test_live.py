"""The robot-facing API: the policy steered by a live Tracker, the commanded simulator
standing in for the robot (the example of docs/exploration.md, *On a robot*)."""

import numpy as np

from tactile_nlp.config.problem import load_problem
from tactile_nlp.data.commanded import Follow
from tactile_nlp.explore import loop
from tactile_nlp.explore.live import LiveExplorer
from tactile_nlp.explore.policies import make_policy
from tactile_nlp.online.tracker import Sample


def test_a_robot_loop_with_a_live_tracker(square_yaml):
    problem = load_problem(square_yaml, ["estimation.subsample=5",
                                         "estimation.initial_guess.pose=[0, 0, 0]"])
    robot = loop.world(problem, step_mm=1.0)  # the "robot": it executes actions, logs rows
    live = LiveExplorer(problem, make_policy("info", follow_mm=20.0), first_pose=robot.pose)
    sent = 0

    def stream() -> None:  # the robot's new samples into the tracker
        nonlocal sent
        log = robot.log()
        for i in range(sent, len(log)):
            live.feed(Sample(float(log.t[i]), log.probe[i], log.contact[i], log.normal[i],
                             bool(log.in_contact[i])))
        sent = len(log)

    stream()
    before = live.state(robot.probe, robot.touching()).shape_std_mm()
    actions = []
    for _ in range(3):
        action = live.next_action(robot.probe, robot.touching())
        robot.run(action)
        stream()
        actions.append(action)
    after = live.state(robot.probe, robot.touching())
    assert all(isinstance(a, Follow) for a in actions)  # in contact, following on is cheapest
    assert live.samples == len(robot.log()) and live.last is not None
    assert live.last.knot >= 8 and np.all(np.isfinite(live.last.pose))
    # the tracker's estimate is what the policy steered by, its covariance informed by the
    # contacts: the shape band shrank from the prior's 20 mm
    np.testing.assert_allclose(after.shape, live.last.shape)
    np.testing.assert_allclose(after.pose, live.last.pose)
    assert after.shape_std_mm() < before - 1.0
    # the three follows ran (20 mm each, the policy deciding again after each; round a corner
    # the probe's path is a little shorter than the commanded length: 59.95 mm measured)
    assert robot.travel_mm >= sum(a.length_mm for a in actions) - 1.0 >= 59.0
