"""The batched GTSAM peer (compiled residuals evaluated once per linearisation, GTSAM's
elimination) against the GTSAM peer with Python factors on the tiny square: the same LM
steps, so the same iterates and answer."""

from __future__ import annotations

import numpy as np
import pytest

from tactile_nlp.bench.peers.base import get_peer

pytest.importorskip("gtsam", reason="the GTSAM peers need gtsam (pip install "
                    "tactile_nlp[peers])")


@pytest.mark.slow  # two peer solves: about 4 CPU s
def test_batched_takes_the_python_peers_steps(soft_peer_problem) -> None:
    problem, log, truth = soft_peer_problem("estimation.mode=P")
    batched = get_peer("gtsam_c", max_iterations=8).solve(problem, log, truth).last
    python = get_peer("gtsam", max_iterations=8).solve(problem, log, truth).last
    assert batched.iterations == python.iterations == 8
    assert batched.cost == pytest.approx(python.cost, rel=1e-9)
    np.testing.assert_allclose(batched.poses, python.poses, atol=1e-7)
    np.testing.assert_allclose([g for _, g in batched.trace], [g for _, g in python.trace],
                               rtol=1e-7)
    assert batched.G_mm < 0.7 * batched.G_initial_mm
    assert 0.0 < batched.model_s < batched.callback_s <= batched.solve_s
    assert batched.status.startswith("gtsam-c ")
