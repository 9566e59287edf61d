"""tactile_nlp.sweep.case_identity: a case's folder name and settings hash, against values
worked out by hand (hashlib on the sorted-key JSON) and the problem's own settings."""

from __future__ import annotations

import hashlib

from tactile_nlp.config.problem import load_problem
from tactile_nlp.sweep.case_identity import case_id_for, case_settings, settings_hash


def test_the_hash_is_the_sha1_of_the_sorted_key_json():
    want = hashlib.sha1(b'{"a": 1, "b": [2, 3]}').hexdigest()
    assert settings_hash({"b": [2, 3], "a": 1}) == want[:8]
    assert settings_hash({"a": 1, "b": [2, 3]}, 16) == want[:16]


def test_the_folder_name_is_the_label_made_safe_then_the_hash():
    assert case_id_for("P steps=600 / noise 0.5", "abcd1234") == "P_steps=600_noise_0.5-abcd1234"
    assert case_id_for("///", "00ff") == "case-00ff"
    assert len(case_id_for("x" * 200, "h").split("-")[0]) == 60


def test_machine_resources_stay_out_of_the_settings(square_yaml):
    base = load_problem(square_yaml)
    more = load_problem(square_yaml,
                        ["estimation.solver.threads=2"])
    assert case_settings(base) == case_settings(more)
    other = load_problem(square_yaml, ["data.simulate.seed=7"])
    assert case_settings(base) != case_settings(other)
