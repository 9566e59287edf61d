"""The exploration animation ends on the batch estimate of the whole log when given it."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from tactile_nlp.output.explore_figures import animation_writer, exploration_animation

SQUARE = np.array([[-50.0, -50.0], [50.0, -50.0], [50.0, 50.0], [-50.0, 50.0]])


def _run() -> tuple[SimpleNamespace, list[SimpleNamespace]]:
    n = 30
    x = np.linspace(-40.0, 40.0, n)
    probe = np.column_stack([x, np.full(n, -55.0)])
    log = SimpleNamespace(probe=probe, contact=probe + [0.0, 5.0],
                          true_pose=np.zeros((n, 3)), in_contact=np.ones(n, dtype=bool))
    octagon = 60.0 * np.column_stack([np.cos(np.arange(8) * np.pi / 4),
                                      np.sin(np.arange(8) * np.pi / 4)])
    decisions = [SimpleNamespace(rows=n - 1, shape=octagon, pose=np.zeros(3), G_mm=None)]
    return log, decisions


def test_the_last_frame_is_the_batch_estimate(tmp_path):
    found = animation_writer()
    if found is None or found[1] != ".gif":
        pytest.skip("needs pillow to count the GIF's frames")
    from PIL import Image

    log, decisions = _run()
    plain = exploration_animation(log, SQUARE, decisions, tmp_path / "plain", "t")
    final = exploration_animation(log, SQUARE, decisions, tmp_path / "final", "t",
                                  final=(SQUARE * 0.98, np.zeros(3), 0.42))
    with Image.open(plain) as a, Image.open(final) as b:
        assert b.n_frames == a.n_frames + 1
        a.seek(a.n_frames - 1)
        b.seek(b.n_frames - 1)
        # the last frames differ: the batch estimate, not the steering octagon
        assert np.any(np.asarray(a.convert("RGB")) != np.asarray(b.convert("RGB")))
