"""The settings of the solves a calibration was made under: recorded from the solves (a
model-error level's and the physics'), compared with a later solve's, read from a profile in
today's spelling and in the one older profiles wrote."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from tactile_nlp.config.physics_profile import (
    ModelErrorLevel,
    PhysicsProfile,
    ProfileError,
    load_profile,
    save_profile,
)
from tactile_nlp.config.problem import ProblemError, load_problem
from tactile_nlp.config.solve_settings import LEVEL_KEYS, SolveSettings

SQUARE = Path(__file__).resolve().parents[2] / "problems" / "square.yaml"


def test_the_configuration_reads_the_problem_as_solved() -> None:
    base = SolveSettings.of(load_problem(SQUARE), LEVEL_KEYS)
    assert set(base) == set(LEVEL_KEYS)
    other = SolveSettings.of(load_problem(SQUARE, [
        "estimation.motion=soft", "estimation.contacts=probe", "estimation.mode=P"]),
        LEVEL_KEYS)
    assert {k for k in LEVEL_KEYS if base[k] != other[k]} == {
        "estimation.motion", "estimation.contacts", "estimation.mode"}
    assert other["estimation.contacts"] == "probe"
    weights = SolveSettings.of(load_problem(SQUARE), ["estimation.weights.G",
                                                     "estimation.motion", "estimation.nokey"])
    assert weights == {"estimation.weights.G": 0.5, "estimation.motion": "hard"}


def test_a_solve_made_otherwise_is_named_key_by_key() -> None:
    fixed = load_problem(SQUARE, ["estimation.mode=P"])
    probe = load_problem(SQUARE, ["estimation.mode=P", "estimation.contacts=probe",
                                  "estimation.physics.probe_offset=free"])
    sized, _ = SolveSettings.shared([SolveSettings.of(fixed, LEVEL_KEYS)], pool=True)
    assert sized.differences(fixed) == []
    got = sized.differences(probe)
    assert len(got) == 2 and got[0].startswith("estimation.contacts: probe (the level: ")
    assert any(g.startswith("estimation.physics.probe_offset: free") for g in got)
    # a level pooled over both configurations holds for either; one recording nothing
    # (an older profile) is not compared
    both, apart = SolveSettings.shared([SolveSettings.of(fixed, LEVEL_KEYS),
                                        SolveSettings.of(probe, LEVEL_KEYS)], pool=True)
    assert isinstance(both["estimation.contacts"], list) and both.differences(probe) == []
    assert apart == [] and SolveSettings().differences(probe) == []
    # not pooled (the physics' record): the keys they differ in are left out and named
    agreed, apart = SolveSettings.shared([SolveSettings.of(fixed, LEVEL_KEYS),
                                          SolveSettings.of(probe, LEVEL_KEYS)], pool=False)
    assert apart == ["estimation.contacts", "estimation.physics.probe_offset"]
    assert "estimation.contacts" not in agreed and agreed["estimation.mode"] == "P"


def test_both_records_round_trip_through_a_profile(tmp_path: Path) -> None:
    physics = SolveSettings({"estimation.motion": "soft", "estimation.weights.G": 10.0})
    sized = SolveSettings({"estimation.contacts": ["fixed", "probe"],
                           "estimation.motion": "soft"})
    save_profile(PhysicsProfile(1.1, 0.3, 0.2, calibrated_with=physics,
                                model_error=ModelErrorLevel(logs=2, sized_with=sized)),
                 tmp_path / "p.yaml")
    d = yaml.safe_load((tmp_path / "p.yaml").read_text(encoding="utf-8"))
    assert d["calibrated_with"] == dict(physics)  # one spelling: problem-file keys
    assert d["model_error"]["sized_with"] == dict(sized)
    back = load_profile(tmp_path / "p.yaml")
    assert back.calibrated_with == physics and back.model_error.sized_with == sized
    assert "calibrated_with" not in back.extra and "sized_with" not in back.model_error.extra


def test_an_older_profile_still_loads(tmp_path: Path) -> None:
    """A profile written before the one record: its level's keys without 'estimation.' (as
    calibrate --model-error wrote them), no calibrated_with; it loads, its level compares as
    it did, and a problem using it keeps its own settings."""
    old = {"profile": "tactile-nlp physics profile", "version": 1, "c_scale": 1.05,
           "mu_c": 0.4, "probe_offset_mm": 0.3, "sd": {}, "logs": [],
           "model_error": {"scale": {"x": 1.5, "y": 1.5, "theta": 1.5},
                           "floor": {"x_mm": 0.1, "y_mm": 0.1, "theta_rad": 0.001},
                           "growth": {"x_mm": 0.0, "y_mm": 0.0, "theta_rad": 0.0},
                           "logs": 3,
                           "sized_with": {"mode": "P", "motion": "hard",
                                          "contacts": ["fixed", "probe"],
                                          "physics.probe_offset": "known"}}}
    path = tmp_path / "old.yaml"
    path.write_text(yaml.safe_dump(old), encoding="utf-8")
    prof = load_profile(path)
    assert prof.calibrated_with == {} and prof.c_scale == 1.05
    assert prof.model_error.sized_with == {
        "estimation.mode": "P", "estimation.motion": "hard",
        "estimation.contacts": ["fixed", "probe"], "estimation.physics.probe_offset": "known"}
    p = load_problem(SQUARE, [f"estimation.physics.profile={path}", "estimation.mode=P"])
    assert p.profile_notes == () and p.profile_warnings == ()
    assert p.estimation.weights.G == 0.5 and p.estimation.physics.c_scale == 1.05
    assert prof.model_error.sized_with.differences(p) == []
    soft = load_problem(SQUARE, [f"estimation.physics.profile={path}", "estimation.mode=P",
                                 "estimation.motion=soft"])
    assert prof.model_error.sized_with.differences(soft) == [
        "estimation.motion: soft (the level: hard)"]


@pytest.mark.parametrize(("bad", "fragment"), [
    ("probe", "'model_error.sized_with': expected a mapping"),
    ({"contacts": {"a": 1}}, "'model_error.sized_with.estimation.contacts': expected a "),
    ({"contacts": []}, "'model_error.sized_with.estimation.contacts': expected a "),
])
def test_a_bad_level_record_names_the_file_and_the_field(
        tmp_path: Path, bad: object, fragment: str) -> None:
    lev = ModelErrorLevel(logs=2, extra={"sized_with": bad})
    save_profile(PhysicsProfile(physics=False, model_error=lev), tmp_path / "bad.yaml")
    with pytest.raises(ProfileError) as e:
        load_profile(tmp_path / "bad.yaml")
    assert "bad.yaml" in str(e.value) and fragment in str(e.value)


def test_a_problem_reads_its_profile_once_and_a_bad_one_names_file_and_field(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Loading a problem reads its physics profile once (its calibrated_with, then its
    physics); a malformed profile is a problem-file error that names the key, the profile
    file and the profile's field, whichever part of it is malformed."""
    import tactile_nlp.config.physics_profile as PP

    save_profile(PhysicsProfile(0.9, 0.3, 0.1, calibrated_with=SolveSettings(
        {"estimation.motion": "soft", "estimation.weights.G": 10.0})), tmp_path / "ok.yaml")
    reads = []
    real = PP.load_profile
    monkeypatch.setattr(PP, "load_profile", lambda path: reads.append(path) or real(path))
    p = load_problem(SQUARE, [f"estimation.physics.profile={tmp_path / 'ok.yaml'}",
                              "estimation.mode=P"])
    assert len(reads) == 1 and p.estimation.physics.c_scale == 0.9
    assert p.estimation.physics.c == "known" and p.profile_warnings  # square sets motion
    good = yaml.safe_load((tmp_path / "ok.yaml").read_text(encoding="utf-8"))
    for field, value, fragment in (
            ("c_scale", "big", "'c_scale': expected a number"),
            ("calibrated_with", {"estimation.weights.G": None},
             "'calibrated_with.estimation.weights.G'"),
            ("model_error", {"scale": 1}, "'model_error.scale'"),
            ("rig", {"probe_shift_mm": [1]}, "'rig.probe_shift_mm'")):
        bad = tmp_path / f"bad_{field}.yaml"
        bad.write_text(yaml.safe_dump({**good, field: value}), encoding="utf-8")
        with pytest.raises(ProblemError) as e:
            load_problem(SQUARE, [f"estimation.physics.profile={bad}", "estimation.mode=P"])
        msg = str(e.value)
        assert "estimation.physics.profile" in msg and bad.name in msg and fragment in msg, msg
