"""Checks of a log against the model: contradictions are errors naming rows, doubts warnings."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from tactile_nlp.cli import EXIT_BAD_INPUT, main
from tactile_nlp.contact_log import ContactLog, save_csv
from tactile_nlp.data_checks import DataError, check_log, enforce

ROOT = Path(__file__).resolve().parent.parent


def _square_log(n: int = 200, radius: float = 5.0) -> ContactLog:
    """A probe sliding round a fixed 100 mm square's lower edge and pushing slightly in."""
    x = np.linspace(-40.0, 40.0, n)
    contact = np.column_stack([x, np.full(n, -50.0)])
    normal = np.tile([0.0, -1.0], (n, 1))
    probe = contact + radius * normal
    probe[:, 1] += np.linspace(0.0, 0.1, n)  # 0.1 mm into the object: it is pushed
    return ContactLog(t=np.arange(n, dtype=float), probe=probe, contact=contact, normal=normal)


def _levels(log: ContactLog, radius: float = 5.0) -> list[tuple[str, str]]:
    return [(f.level, f.message) for f in check_log(log, radius)]


def test_a_consistent_log_has_no_findings():
    assert _levels(_square_log()) == []


def test_flipped_normals_are_an_error_naming_rows():
    log = _square_log()
    found = _levels(replace(log, normal=-log.normal))
    assert found[0][0] == "error" and "rows 1, 2, 3, 4, 5 and 195 more" in found[0][1]
    with pytest.raises(DataError, match=r"src\.csv: the normals point from the probe"):
        enforce(check_log(replace(log, normal=-log.normal), 5.0), "src.csv")


def test_a_few_flipped_normals_are_a_warning():
    log = _square_log()
    normal = log.normal.copy()
    normal[[10, 20]] *= -1
    (level, msg), = _levels(replace(log, normal=normal))
    assert level == "warning" and "2 of 200 rows (rows 11, 21)" in msg


def test_contacts_far_from_the_probe_are_an_error():
    log = _square_log(radius=50.0)
    (level, msg), = _levels(log, radius=5.0)
    assert level == "error" and "49.9 mm from the probe centre" in msg and "radius is 5 mm" in msg


def test_a_calibration_offset_is_a_warning_with_its_size():
    (level, msg), = _levels(_square_log(radius=6.6), radius=5.0)
    assert level == "warning" and "+1.55 mm" in msg  # 1.6 less half the push


def test_identical_rows_and_a_still_probe_are_errors():
    log = _square_log()
    same = replace(log, contact=np.tile(log.contact[0], (200, 1)),
                   probe=np.tile(log.probe[0], (200, 1)))
    found = _levels(same)
    assert [lv for lv, _ in found] == ["error", "error"]
    assert "contacts do not vary" in found[0][1] and "probe does not move" in found[1][1]


def test_a_probe_that_never_pushes_is_a_warning():
    log = _square_log()
    probe = log.contact + 5.0 * log.normal  # slides along, never into the object
    (level, msg), = _levels(replace(log, probe=probe))
    assert level == "warning" and "never pushes" in msg


def test_an_object_that_never_moves_under_pushes_is_a_warning():
    log = replace(_square_log(), true_pose=np.zeros((200, 3)))
    (level, msg), = _levels(log)
    assert level == "warning" and "true pose never changes" in msg


def test_solve_refuses_flipped_normals_with_exit_2_and_writes_nothing(tmp_path, capsys):
    log = _square_log()
    save_csv(replace(log, normal=-log.normal), tmp_path / "flipped.csv")
    (tmp_path / "p.yaml").write_text("data: {log: flipped.csv}\nestimation: {subsample: 5}\n")
    out = tmp_path / "out"
    assert main(["solve", str(tmp_path / "p.yaml"), "--out", str(out)]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert "p.yaml: the normals point from the probe into the object" in err
    assert "Traceback" not in err and not (out / "result.json").exists()


def test_solve_keeps_a_warning_in_the_result(tmp_path):
    from tactile_nlp.pipeline import estimate, load_data
    from tactile_nlp.problem import load_problem

    problem = load_problem(ROOT / "problems" / "square.yaml", [
        "data.simulate.steps=1500", "data.simulate.step_mm=0.4", "estimation.subsample=10",
        "probe.radius=5.0", "estimation.probe_radius=6.6"])
    log, truth, _ = load_data(problem)
    result = estimate(problem, log, truth)
    assert any(w.startswith("data: the contacts sit -1.60 mm") for w in result.warnings)
    from tactile_nlp.pipeline import summary

    assert json.loads(json.dumps(summary(problem, result, 1.0)))["warnings"][0].startswith(
        "data: ")
