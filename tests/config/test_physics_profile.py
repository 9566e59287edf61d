"""A problem's physics profile that cannot be found: the error gives the path as resolved."""

from __future__ import annotations

from pathlib import Path

import pytest

from tactile_nlp.config.problem import ProblemError, load_problem

SQUARE = Path(__file__).resolve().parents[2] / "problems" / "square.yaml"


def test_a_missing_profile_names_the_path_it_looked_at(tmp_path: Path) -> None:
    problem = tmp_path / "p.yaml"
    problem.write_text(SQUARE.read_text(encoding="utf-8"), encoding="utf-8")
    with pytest.raises(ProblemError) as e:
        load_problem(problem, ["estimation.physics.profile=nothere.yaml"])
    msg = str(e.value)
    assert "estimation.physics.profile" in msg and "physics profile not found" in msg
    assert repr(str((tmp_path / "nothere.yaml").resolve())) in msg and "does not exist" in msg
