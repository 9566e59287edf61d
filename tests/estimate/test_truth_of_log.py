"""A log's ground truth is its true poses with the outline the problem file gives: without
an ``object`` the default square is not the logged object, so there is no evaluation (no G),
and a note says how to get one."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml

from tactile_nlp.cli import main
from tactile_nlp.config.problem import load_problem, problem_from_dict
from tactile_nlp.data.contact_log import save_csv
from tactile_nlp.estimate.pipeline import load_data, no_truth_note

PENTAGON = [[-45, -30], [40, -40], [55, 10], [5, 45], [-50, 20]]


def _pentagon_log(tmp_path: Path) -> Path:
    """A short simulated pentagon push saved with its true_* columns."""
    sim = problem_from_dict({"name": "pent", "object": {"polygon": PENTAGON},
                        "data": {"simulate": {"steps": 1500, "step_mm": 0.4}}})
    log, truth, _ = load_data(sim)
    assert truth is not None and log.true_pose is not None
    f = tmp_path / "pent.csv"
    save_csv(log, f)
    return f


def _problem(tmp_path: Path, with_object: bool) -> Path:
    d = {"name": "pent_log", "data": {"log": "pent.csv"},
         "estimation": {"mode": "P" if with_object else "PS", "subsample": 15,
                        "control_points": 10}}
    if with_object:
        d["object"] = {"polygon": PENTAGON}
    f = tmp_path / ("with.yaml" if with_object else "without.yaml")
    f.write_text(yaml.safe_dump(d))
    return f


def test_a_log_with_true_poses_and_no_object_has_no_truth(tmp_path):
    _pentagon_log(tmp_path)
    problem = load_problem(_problem(tmp_path, with_object=False))
    log, truth, _ = load_data(problem)
    assert log.true_pose is not None
    assert truth is None  # not the default 100 mm square
    assert "object.polygon" in no_truth_note(problem, log)
    given = load_problem(_problem(tmp_path, with_object=True))
    log, truth, _ = load_data(given)
    assert truth is not None
    np.testing.assert_allclose(truth.vertices, given.object.vertices())
    assert no_truth_note(given, log) is None


def test_solve_without_object_reports_no_G_and_says_how_to_get_it(tmp_path, capsys):
    _pentagon_log(tmp_path)
    out = tmp_path / "out"
    main(["solve", str(_problem(tmp_path, with_object=False)), "--out", str(out),
          "--no-plots", "--set", "estimation.solver.max_iter=30"])
    err = capsys.readouterr().err
    assert "G =" not in err
    assert "give the true outline as object.polygon" in err
    import json

    r = json.loads((out / "result.json").read_text())
    assert r["G_mm"] is None
    assert "c_true_uniform_mm" not in r["metrics"]
    # the pose errors need no outline: result.json has them, against the log's true poses
    m = r["metrics"]
    assert "G_mm" not in m and "shape_error_mm" not in m
    assert np.isfinite(m["translation_rmse_mm"]) and np.isfinite(m["rotation_rmse_deg"])
    assert "only its poses are evaluated" in err
