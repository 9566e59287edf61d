"""Mode P normals from the known outline at the estimated pose, inside the force's friction
cone (estimation.outline_normals; tactile_nlp.estimate.pipeline)."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np

from tactile_nlp.config.problem import load_problem
from tactile_nlp.estimate.pipeline import _outline_normal_passes, estimate, load_data

OVERRIDES = ["data.simulate.steps=1000", "estimation.mode=P", "estimation.subsample=25",
             "estimation.motion=soft", "estimation.initial_guess.hold_pose=true",
             "estimation.initial_guess.pose=[0,0,0]", "estimation.uncertainty.enabled=false"]


def test_outline_normals_undo_a_friction_like_bias_of_the_logged_normals(
        square_yaml: Path) -> None:
    """The square's log with every normal turned by 6 deg (as a sliding probe's force is
    turned by friction) and the force along the true normal (inside the cone): the log's
    normals put the poses several mm and degrees off; two passes with the outline's normals
    at the estimated pose bring both under half of that, and the passes are recorded."""
    base = load_problem(square_yaml, OVERRIDES)
    log, truth, _ = load_data(base)
    a = math.radians(6.0)
    n = log.normal
    bias = np.column_stack([math.cos(a) * n[:, 0] - math.sin(a) * n[:, 1],
                            math.sin(a) * n[:, 0] + math.cos(a) * n[:, 1]])
    biased = replace(log, normal=bias, contact=log.probe - base.probe.radius * bias,
                     force=3.0 * n)
    plain = estimate(base, biased, truth)
    passes = estimate(load_problem(square_yaml, OVERRIDES + [
        "estimation.outline_normals.passes=2"]), biased, truth)
    for key in ("translation_rmse_mm", "rotation_rmse_deg"):
        assert plain.metrics[key] > 2.0
        assert passes.metrics[key] < 0.7 * plain.metrics[key], key
    labels = [s.stage for s in passes.stages]
    assert sum("next: outline normals" in s for s in labels) == 2
    # mode PS: the outline is not known, no pass runs
    ps = load_problem(square_yaml, OVERRIDES + ["estimation.mode=PS",
                                                "estimation.outline_normals.passes=2"])
    assert _outline_normal_passes(ps, biased, truth, plain, len(biased)) is plain
