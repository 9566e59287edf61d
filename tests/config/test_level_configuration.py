"""The configuration a model-error level is valid for: recorded from the solves it was
sized on, compared with a later solve's."""

from __future__ import annotations

from pathlib import Path

from tactile_nlp.config.level_configuration import KEYS, common, configuration, mismatch
from tactile_nlp.config.problem import load_problem

SQUARE = Path(__file__).resolve().parents[2] / "problems" / "square.yaml"


def test_the_configuration_reads_the_problem_as_solved() -> None:
    base = configuration(load_problem(SQUARE))
    assert set(base) == set(KEYS)
    other = configuration(load_problem(SQUARE, ["estimation.motion=soft",
                                                "estimation.contacts=probe", "estimation.mode=P"]))
    assert {k for k in KEYS if base[k] != other[k]} == {"motion", "contacts", "mode"}
    assert other["contacts"] == "probe"


def test_a_solve_made_otherwise_is_named_key_by_key() -> None:
    fixed = load_problem(SQUARE, ["estimation.mode=P"])
    probe = load_problem(SQUARE, ["estimation.mode=P", "estimation.contacts=probe",
                                  "estimation.physics.probe_offset=free"])
    sized = common([configuration(fixed)])
    assert mismatch(sized, fixed) == []
    got = mismatch(sized, probe)
    assert len(got) == 2 and got[0].startswith("estimation.contacts: probe (the level: ")
    assert any(g.startswith("estimation.physics.probe_offset: free") for g in got)
    # a level pooled over both configurations holds for either; one recording nothing
    # (an older profile) is not compared
    both = common([configuration(fixed), configuration(probe)])
    assert isinstance(both["contacts"], list) and mismatch(both, probe) == []
    assert mismatch(None, probe) == [] and mismatch({}, probe) == []
