"""The tracker on a rough engine log (missing rows, rows without contact, stamps jittered by
up to +-0.45 period): `track` exits 0, its G within 1.5x the batch's, its knots every
subsample-th row in contact,
and its online sample count within a few intervals of the batch's. Slow (a minute or two):
``pytest -m slow tests/test_online_rough.py``."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tactile_nlp.cli import main
from tactile_nlp.config.problem import load_problem
from tactile_nlp.estimate.pipeline import estimate, load_data, time_line_of


@pytest.mark.slow
def test_track_on_the_rough_square(problems_dir, tmp_path):
    path = problems_dir / "physics_rough_square.yaml"
    assert main(["track", str(path), "--out", str(tmp_path), "--no-plots",
                 "--set", "online.time_unit_s=1.0"]) == 0
    r = json.loads((tmp_path / "result.json").read_text())
    problem = load_problem(path)
    log, truth, _ = load_data(problem)
    batch = estimate(problem, log, truth)
    assert r["G_mm"] <= 1.5 * batch.metrics["G_mm"]  # measured 0.73 against 0.54 mm
    # every subsample-th row in contact (the batch's knots but for the rows its normal-glitch
    # test reads as without contact, which the tracker does not run)
    on = np.flatnonzero(log.in_contact)
    np.testing.assert_array_equal(r["knots"], on[:: problem.estimation.subsample])
    f, c = r["online"]["faults"], time_line_of(problem, log).counts()
    assert abs(f["absent_samples"] - c["absent_rows"]) <= 3
    assert f["gaps"] == c["gaps"] == 0 and f["rows_without_contact"] == 296
