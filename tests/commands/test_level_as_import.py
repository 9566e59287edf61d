"""``calibrate --model-error --level-as-import``: the calibration pushes imported again with
the profile through the importer's own code path (``import_data.reimport``), on the
synthetic push of tests/mit_synthetic.py (no solve: what is checked is that the problem the
level is sized on is the one ``import mit-push --physics`` writes for a later push)."""

from __future__ import annotations

import json

import pytest
from mit_synthetic import build_push

from tactile_nlp.cli import main
from tactile_nlp.commands.import_data import ReimportError, reimport
from tactile_nlp.config.physics_profile import PhysicsProfile, save_profile

OPTIONS = ["--subsample", "3", "--slide-angle-deg", "12", "--force-threshold", "0.5"]


def test_a_push_imported_again_with_the_profile_is_its_import_with_the_profile(tmp_path):
    push = build_push(tmp_path / "data")
    plain = tmp_path / "plain"
    assert main(["import", "mit-push", str(push.h5), *OPTIONS, "--out", str(plain)]) == 0
    rec = json.loads((plain / "import.json").read_text())["arguments"]
    assert rec["file"] == str(push.h5.resolve()) and rec["subsample"] == 3
    assert rec["slide_angle_deg"] == 12 and "physics" not in rec and "out" not in rec
    prof = tmp_path / "rig.yaml"
    save_profile(PhysicsProfile(c_scale=1.1, mu_c=0.3, probe_offset_mm=0.4,
                                extra={"rig": {"probe_shift_mm": [0.5, -0.3]}}), prof)
    direct = tmp_path / "direct"
    assert main(["import", "mit-push", str(push.h5), *OPTIONS, "--physics", str(prof),
                 "--out", str(direct)]) == 0
    again = reimport(plain / "problem.yaml", prof, tmp_path / "again")
    for name in ("problem.yaml", "contacts.csv", "import.json"):
        assert (again.parent / name).read_text() == (direct / name).read_text(), name
    # the profile did change the import (contacts from the probe, its offset, its shift)
    assert (again.parent / "problem.yaml").read_text() != (plain / "problem.yaml").read_text()
    assert (again.parent / "contacts.csv").read_text() != (plain / "contacts.csv").read_text()


def test_a_problem_without_an_import_record_is_refused_by_name(tmp_path):
    problem = tmp_path / "hand" / "problem.yaml"
    problem.parent.mkdir()
    problem.write_text("name: hand\n")
    with pytest.raises(ReimportError, match=r"hand/problem.yaml: no readable import.json"):
        reimport(problem, tmp_path / "rig.yaml", tmp_path / "out")


def test_level_as_import_needs_model_error(tmp_path, capsys):
    problem = tmp_path / "p.yaml"
    problem.write_text("name: p\n")
    code = main(["calibrate", str(problem), "--model-error-only", "--level-as-import",
                 "--out", str(tmp_path / "rig.yaml")])
    assert code == 2 and "--level-as-import" in capsys.readouterr().err
