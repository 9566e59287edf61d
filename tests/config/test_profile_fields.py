"""A physics profile's fields, each fuzzed: a bad value is a ProfileError naming the file
and the field (the CLI's exit 2), never a Python exception (exit 1)."""

from __future__ import annotations

import copy
import math
from pathlib import Path
from typing import Any

import pytest
import yaml

from tactile_nlp.config.physics_profile import (
    ModelErrorLevel,
    PhysicsProfile,
    ProfileError,
    load_profile,
)

BAD = {"string": "abc", "list": [1, 2], "null": None, "nan": math.nan, "inf": math.inf,
       "negative": -5.0}


def _good() -> dict[str, Any]:
    level = ModelErrorLevel(scale=(1.2, 1.1, 1.3), floor=(0.5, 0.4, 0.01),
                            growth=(0.1, 0.1, 0.002), correlation_knots=(3.0, 2.5, 4.0),
                            effective_errors=(40.0, 50.0, 30.0), level_sd_pct=(10.0, 12.0, 9.0),
                            logs=4)
    prof = PhysicsProfile(1.1, 0.3, 0.5, sd={"c_scale": 0.05, "mu_c": 0.02,
                                            "probe_offset_mm": 0.1},
                          logs=["a/problem.yaml", "b/problem.yaml"], model_error=level,
                          extra={"between_pushes": {"cone_scale_deg": 5.5,
                                                    "probe_offset_sd_mm": 0.4},
                                 "rig": {"probe_shift_mm": [0.5, -0.2]}})
    return prof.to_dict()


# each numeric field, and the bad kinds it accepts (with what they mean)
FIELDS: dict[str, set[str]] = {
    "c_scale": set(), "mu_c": set(), "probe_offset_mm": set(),
    "sd.c_scale": {"inf", "nan"}, "sd.mu_c": {"inf", "nan"}, "sd.probe_offset_mm": {"inf", "nan"},
    "model_error.scale.x": set(), "model_error.floor.y_mm": set(),
    "model_error.growth.theta_rad": set(), "model_error.correlation_knots.x": set(),
    "model_error.effective_errors.y": set(),
    "model_error.level_sd_pct.theta": {"null", "nan"},  # unknown: fewer than 3 logs
    "model_error.logs": {"null"},  # not recorded
    "rig.probe_shift_mm": {"null", "list"},  # no shift; [1, 2] a shift of (1, 2) mm
    "rig.probe_shift_mm.0": {"negative"},
    "between_pushes.cone_scale_deg": {"null"},  # not given: the import's default scale
    "between_pushes.probe_offset_sd_mm": {"null"},  # not given: the import's default prior
}


def _set(d: dict[str, Any], dotted: str, value: Any) -> None:
    *head, last = dotted.split(".")
    for k in head:
        d = d[int(k)] if isinstance(d, list) else d[k]
    d[int(last) if isinstance(d, list) else last] = value


def _write(tmp_path: Path, d: dict[str, Any]) -> Path:
    path = tmp_path / "prof.yaml"
    path.write_text(yaml.safe_dump(d, sort_keys=False), encoding="utf-8")
    return path


def test_the_fuzz_base_profile_loads(tmp_path: Path) -> None:
    prof = load_profile(_write(tmp_path, _good()))
    assert prof.mu_c == 0.3 and prof.sd["mu_c"] == 0.02 and prof.model_error is not None


@pytest.mark.parametrize("field", sorted(FIELDS))
@pytest.mark.parametrize("kind", sorted(BAD))
def test_each_numeric_field_fuzzed_is_an_error_naming_file_and_field(
        tmp_path: Path, field: str, kind: str) -> None:
    d = copy.deepcopy(_good())
    _set(d, field, BAD[kind])
    path = _write(tmp_path, d)
    if kind in FIELDS[field]:
        load_profile(path)  # a documented meaning: loads
        return
    with pytest.raises(ProfileError) as e:
        load_profile(path)
    msg = str(e.value)
    named = field.removesuffix(".0")  # an element: its list is named
    assert str(path) in msg and f"'{named}'" in msg, msg
    assert "expected" in msg or "is outside" in msg, msg


def test_sd_mu_c_abc_says_the_field_and_what_was_expected(tmp_path: Path) -> None:
    d = _good()
    d["sd"]["mu_c"] = "abc"
    with pytest.raises(ProfileError, match=r"'sd\.mu_c': expected a number >= 0.*got 'abc'"):
        load_profile(_write(tmp_path, d))


def test_a_logs_entry_that_is_not_a_list_is_an_error(tmp_path: Path) -> None:
    d = _good()
    d["logs"] = 5
    with pytest.raises(ProfileError, match="'logs': expected a list"):
        load_profile(_write(tmp_path, d))


def test_a_list_cone_scale_is_refused_not_replaced(tmp_path: Path) -> None:
    """cone_scale_deg: [1, 2] was silently read as absent (the import then wrote 5 deg)."""
    d = _good()
    d["between_pushes"]["cone_scale_deg"] = [1, 2]
    with pytest.raises(ProfileError, match=r"'between_pushes\.cone_scale_deg': expected a "
                                           r"number in \(0, 90\].*got \[1, 2\]"):
        load_profile(_write(tmp_path, d))
    d["between_pushes"] = [5.0]
    with pytest.raises(ProfileError, match="'between_pushes': expected a mapping"):
        load_profile(_write(tmp_path, d))


def test_a_misspelt_key_is_named_with_the_missing_one(tmp_path: Path) -> None:
    """mu_cc for mu_c said only "'mu_c': ... got None"."""
    d = _good()
    d["mu_cc"] = d.pop("mu_c")
    with pytest.raises(ProfileError) as e:
        load_profile(_write(tmp_path, d))
    msg = str(e.value)
    assert "missing key 'mu_c'" in msg and "'mu_cc' is not a known key" in msg, msg
    assert "did you mean 'mu_c'?" in msg
    d = _good()
    d["between_push"] = d.pop("between_pushes")  # a misspelt section is refused too
    with pytest.raises(ProfileError, match="'between_push' is not a known key: did you mean "
                                           "'between_pushes'"):
        load_profile(_write(tmp_path, d))
    d = _good()
    d["sd"]["mu_cc"] = d["sd"].pop("mu_c")
    with pytest.raises(ProfileError, match=r"'sd\.mu_cc': unknown key; did you mean 'mu_c'"):
        load_profile(_write(tmp_path, d))
    d = _good()
    d["notes"] = "rig B, new probe"  # a key near none is kept
    assert load_profile(_write(tmp_path, d)).extra["notes"] == "rig B, new probe"


@pytest.mark.parametrize(("key", "value", "bounds"), [
    ("probe_offset_mm", 50, "[-3.0, 3.0]"), ("probe_offset_mm", -3.5, "[-3.0, 3.0]"),
    ("c_scale", 2.5, "[0.5, 2.0]"), ("c_scale", 0.1, "[0.5, 2.0]"),
    ("mu_c", 0.02, "[0.05, 1.0]"), ("mu_c", 1.5, "[0.05, 1.0]"),
])
def test_a_value_calibrate_cannot_fit_is_refused_with_its_bounds(
        tmp_path: Path, key: str, value: float, bounds: str) -> None:
    """probe_offset_mm: 50 was read as an effective radius of 54.7 mm for a 4.7 mm probe,
    though calibrate fits the offset within +-3 mm."""
    d = _good()
    d[key] = value
    with pytest.raises(ProfileError) as e:
        load_profile(_write(tmp_path, d))
    msg = str(e.value)
    assert f"'{key}': {value!r} is outside {bounds}" in msg and "calibrate" in msg, msg


def test_the_bounds_are_calibrates_own(tmp_path: Path) -> None:
    """One declaration: calibrate's c_scale bounds and the estimator's default mu_c and
    offset bounds are the profile's."""
    from tactile_nlp.config.estimation_settings import PhysicsSpec
    from tactile_nlp.config.physics_profile import fit_bounds
    from tactile_nlp.estimate import calibrate

    b = fit_bounds({})
    assert b["c_scale"] == calibrate.C_SCALE_BOUNDS
    assert b["mu_c"] == PhysicsSpec().mu_c_bounds
    assert b["probe_offset_mm"] == PhysicsSpec().probe_offset_bounds_mm


def test_a_profile_calibrated_within_wider_bounds_records_and_uses_them(tmp_path: Path) -> None:
    d = _good()
    d["probe_offset_mm"] = 5.0
    d["solve"] = {"bounds": {"c_scale": [0.5, 2.0], "mu_c": [0.05, 1.0],
                             "probe_offset_mm": [-8.0, 8.0]}}
    assert load_profile(_write(tmp_path, d)).probe_offset_mm == 5.0
    d["solve"]["bounds"]["probe_offset_mm"] = [-200.0, 200.0]  # past LIMITS: the default
    with pytest.raises(ProfileError, match=r"5\.0 is outside \[-3\.0, 3\.0\]"):
        load_profile(_write(tmp_path, d))
