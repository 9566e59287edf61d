"""The GTSAM peer on the tiny square: it lowers the cost and G, its record and trace, and its
Python LM loop takes the same steps as GTSAM's LevenbergMarquardtOptimizer."""

from __future__ import annotations

import numpy as np
import pytest

from tactile_nlp.bench.peers.base import PeerResult, get_peer, missing_library

pytest.importorskip("gtsam", reason="the GTSAM peer needs gtsam (pip install tactile_nlp[peers])")


@pytest.fixture(scope="module")
def tiny(soft_peer_problem):  # noqa: ANN001, ANN201
    return soft_peer_problem("estimation.mode=P")


def test_solve_lowers_cost_and_G_and_traces_G(tiny) -> None:  # noqa: N802
    problem, log, truth = tiny
    assert missing_library("gtsam") is None
    run = get_peer("gtsam", max_iterations=30).solve(problem, log, truth)
    assert isinstance(run, PeerResult) and len(run.stages) == 1
    st = run.last
    assert st.G_mm < 0.5 * st.G_initial_mm
    assert 0 < st.iterations == len(st.trace) <= 30
    times = [t for t, _ in st.trace]
    assert times == sorted(times) and times[-1] <= st.solve_s + 1e-9
    assert st.trace[-1][1] == pytest.approx(st.G_mm, rel=1e-9)
    assert 0.0 < st.model_s < st.callback_s <= st.solve_s
    assert st.constraint_violation < 1e-3
    assert run.time_to_G(st.G_mm * 1.0001) is not None
    assert run.time_to_G(0.0) is None


def test_python_loop_takes_gtsams_steps(tiny) -> None:
    """Plain damping (lambda I): the same iterates as GTSAM's optimiser; diagonal damping
    (CeresDefaults): the same first iterates, then GTSAM 4.3's optimiser damps a little
    differently (see the module docstring), to the same cost within 0.3 %."""
    problem, log, truth = tiny

    def run(driver: str, ceres_defaults: bool):  # noqa: ANN202
        peer = get_peer("gtsam", max_iterations=12, driver=driver,
                        ceres_defaults=ceres_defaults)
        return peer.solve(problem, log, truth).last

    ours, theirs = run("python", False), run("gtsam", False)
    assert ours.iterations == theirs.iterations
    np.testing.assert_allclose([g for _, g in ours.trace], [g for _, g in theirs.trace],
                               rtol=1e-7)
    np.testing.assert_allclose(ours.poses, theirs.poses, rtol=0, atol=1e-6)
    ours, theirs = run("python", True), run("gtsam", True)
    np.testing.assert_allclose([g for _, g in ours.trace[:4]], [g for _, g in theirs.trace[:4]],
                               rtol=1e-7)
    assert ours.cost == pytest.approx(theirs.cost, rel=3e-3)


def test_bad_driver() -> None:
    with pytest.raises(ValueError, match="driver"):
        get_peer("gtsam", driver="isam2")
