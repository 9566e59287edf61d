"""data.logs (several logs of one object): the rules of the schema and of the problem."""

from __future__ import annotations

from pathlib import Path

import pytest

from tactile_nlp.config.problem import ProblemError, problem_from_dict

BUTTERISH = [[-40, -30], [0, -20], [40, -30], [40, 30], [0, 20], [-40, 30]]  # not convex


def _error(d: dict) -> str:
    with pytest.raises(ProblemError) as e:
        problem_from_dict(d, "p.yaml")
    return str(e.value)


def test_logs_read_and_resolve_against_the_problem_file(tmp_path: Path) -> None:
    p = problem_from_dict({"data": {"logs": ["a.csv", "sub/b.csv"]}}, "p.yaml",
                          base_dir=tmp_path)
    assert p.data.simulate is None and p.data.log is None
    assert p.log_paths() == [tmp_path / "a.csv", tmp_path / "sub" / "b.csv"]
    assert p.data.first_poses == "recorded"


def test_log_and_logs_together_name_both_keys() -> None:
    msg = _error({"data": {"log": "a.csv", "logs": ["b.csv", "c.csv"]}})
    assert "p.yaml: data:" in msg and "'log'" in msg and "'logs'" in msg


def test_simulate_and_logs_together() -> None:
    msg = _error({"data": {"simulate": {"steps": 100}, "logs": ["b.csv", "c.csv"]}})
    assert "'simulate' / 'logs'" in msg


def test_one_log_is_not_several() -> None:
    assert "data.logs: expected a list of 2 to 1000 paths" in _error({"data": {"logs": ["a.csv"]}})


def test_too_many_logs_are_refused() -> None:
    msg = _error({"data": {"logs": [f"{i}.csv" for i in range(1001)]}})
    assert "data.logs" in msg and "1001 logs: at most 1000" in msg


def test_a_log_listed_twice_is_named() -> None:
    msg = _error({"data": {"logs": ["a.csv", "b.csv", "a.csv"]}})
    assert "data.logs[2]" in msg and "also as [0]" in msg


@pytest.mark.parametrize("mode", ["P", "S"])
def test_logs_need_mode_ps(mode: str) -> None:
    msg = _error({"data": {"logs": ["a.csv", "b.csv"]}, "estimation": {"mode": mode}})
    assert "estimation.mode" in msg and "PS" in msg


def test_first_poses_choices() -> None:
    msg = _error({"data": {"logs": ["a.csv", "b.csv"], "first_poses": "vicon"}})
    assert "data.first_poses" in msg and "recorded | unknown" in msg


def test_a_missing_log_is_named(tmp_path: Path) -> None:
    (tmp_path / "a.csv").write_text("x")
    p = problem_from_dict({"data": {"logs": ["a.csv", "gone.csv"]}}, "p.yaml",
                          base_dir=tmp_path)
    with pytest.raises(ProblemError) as e:
        p.checked_log_paths()
    assert "data.logs[1]" in str(e.value) and "gone.csv" in str(e.value)


def test_a_non_convex_outline_is_the_truth_of_several_logs() -> None:
    """Recorded logs are evaluated against the dataset's outline, convex or not; a simulation
    still needs a convex one."""
    p = problem_from_dict({"object": {"polygon": BUTTERISH},
                           "data": {"logs": ["a.csv", "b.csv"]}})
    assert p.data.logs == ("a.csv", "b.csv")
    assert "not convex" in _error({"object": {"polygon": BUTTERISH}})
