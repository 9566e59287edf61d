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


def _profile(tmp_path: Path, calibrated_with: object) -> Path:
    from tactile_nlp.config.physics_profile import PhysicsProfile, save_profile

    path = tmp_path / "prof.yaml"
    save_profile(PhysicsProfile(0.8, 0.3, 0.5, extra={"calibrated_with": calibrated_with}),
                 path)
    return path


REAL = {"estimation.motion": "soft", "estimation.weights.G": 10.0,
        "estimation.weights.L": 1000.0}


def test_a_problem_gets_the_settings_its_profile_was_calibrated_with(tmp_path: Path) -> None:
    """A hand-written real-push problem at the schema's weights (G 0.5) with a profile fitted
    under the import's (G 10, L 1000) went 7.8 mm and 30 deg off: the profile's settings are
    the problem's unless it sets its own (a note says which it took; a key it sets and that
    differs is a warning naming both values); a --set counts as its own."""
    _profile(tmp_path, REAL)
    problem = tmp_path / "p.yaml"  # the minimal problem (problems/square.yaml sets every key)
    problem.write_text("object: {polygon: [[-50, -50], [50, -50], [50, 50], [-50, 50]]}\n"
                       "data: {simulate: {steps: 300}}\n", encoding="utf-8")
    use = ["estimation.physics.profile=prof.yaml", "estimation.mode=P"]
    p = load_problem(problem, use)
    est = p.estimation
    assert (est.motion, est.weights.G, est.weights.L) == ("soft", 10.0, 1000.0)
    assert est.physics.c_scale == 0.8 and est.physics.c == "known"
    (note,) = p.profile_notes
    assert "estimation.weights.G 10.0" in note and "estimation.weights.L 1000.0" in note
    assert p.profile_warnings == ()
    own = load_problem(problem, [*use, "estimation.weights.G=0.5"])
    assert (own.estimation.weights.G, own.estimation.weights.L) == (0.5, 1000.0)
    (warning,) = own.profile_warnings
    assert "calibrated with estimation.weights.G 10.0" in warning
    assert "this problem sets estimation.weights.G 0.5" in warning
    same = load_problem(problem, [*use, "estimation.weights.G=10"])
    assert same.profile_warnings == () and "weights.G" not in " ".join(same.profile_notes)
    every = load_problem(SQUARE, [f"estimation.physics.profile={tmp_path / 'prof.yaml'}",
                                  "estimation.mode=P"])  # every key given: its own, said
    assert every.estimation.weights.G == 0.5 and every.profile_notes == ()
    (said,) = every.profile_warnings
    assert "estimation.motion soft" in said and "motion hard" in said
    # an older profile (no calibrated_with) leaves the problem's settings as they were
    _profile(tmp_path, None)
    old = load_problem(problem, use)
    assert old.estimation.weights.G == 0.5
    assert old.profile_notes == () and old.profile_warnings == ()


@pytest.mark.parametrize(("bad", "fragment"), [
    ({"motion": "soft"}, "expected keys under 'estimation.'"),
    ({"estimation.weights.G": [1, 2]}, "'calibrated_with.estimation.weights.G': expected a "),
    ({"estimation.weights.Q": 1.0}, "calibrated_with"),
    ("soft", "expected a mapping"),
])
def test_a_bad_calibrated_with_is_a_problem_error_naming_the_profile(
        tmp_path: Path, bad: object, fragment: str) -> None:
    _profile(tmp_path, bad)
    problem = tmp_path / "p.yaml"
    problem.write_text(SQUARE.read_text(encoding="utf-8"), encoding="utf-8")
    with pytest.raises(ProblemError) as e:
        load_problem(problem, ["estimation.physics.profile=prof.yaml", "estimation.mode=P"])
    msg = str(e.value)
    assert "estimation.physics.profile" in msg and "prof.yaml" in msg and fragment in msg
