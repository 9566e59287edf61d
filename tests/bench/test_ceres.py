"""The Ceres peer on the tiny square: it lowers the cost and G, keeps the gauge fixed, and
reports its record and trace."""

from __future__ import annotations

import pytest

from tactile_nlp.bench.peers.base import get_peer, missing_library, nlp_cost, stage_setup

pytest.importorskip("pyceres", reason="the Ceres peer needs pyceres (pip install "
                    "tactile_nlp[peers])")


def test_poses_only_lowers_cost_and_G(soft_peer_problem) -> None:  # noqa: N802
    problem, log, truth = soft_peer_problem("estimation.mode=P")
    assert missing_library("ceres") is None
    run = get_peer("ceres", max_iterations=60).solve(problem, log, truth)
    st = run.last
    assert st.G_mm < 0.5 * st.G_initial_mm
    assert st.status.startswith("ceres ")
    assert 0 < len(st.trace) and st.trace[-1][1] == pytest.approx(st.G_mm, rel=1e-9)
    assert 0.0 < st.model_s < st.callback_s <= st.solve_s
    assert st.evaluations >= st.jacobian_evaluations > 0
    s = stage_setup(problem, log, truth, None)
    assert st.cost < 0.5 * nlp_cost(s.nlp, s.x0, s.p)


def test_shape_and_poses_keep_the_gauge(soft_peer_problem) -> None:
    # the tiny log (600 steps) is less than a revolution, so G is not the test here (from
    # any start, every peer's G grows while the cost falls): the cost and the gauge are
    problem, log, truth = soft_peer_problem("estimation.initial_guess.kind=truth+noise")
    run = get_peer("ceres", max_iterations=40).solve(problem, log, truth)
    st = run.last
    s = stage_setup(problem, log, truth, None)
    assert st.cost < 0.5 * nlp_cost(s.nlp, s.x0, s.p)
    gauge = s.nlp.layout.pose_slice.start + 2  # mode PS: theta of knot 0
    assert gauge not in s.free
    assert st.poses[0, 2] == s.x0[gauge]
