"""``calibrate --model-error --level-as-import``: the calibration pushes imported again with
the profile through the importer's own code path (``import_data.reimport``), on the
synthetic push of tests/mit_synthetic.py: the problem the level is sized on is the one
``import mit-push --physics`` writes for a later push, and ``calibrate`` sizes the level on
those re-imports."""

from __future__ import annotations

import json
from types import SimpleNamespace

import pytest
from mit_synthetic import build_push

from tactile_nlp.cli import main
from tactile_nlp.commands.import_data import ReimportError, reimport
from tactile_nlp.config.physics_profile import PhysicsProfile, load_profile, save_profile
from tactile_nlp.config.problem import load_problem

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
    assert again == tmp_path / "again" / "problem.yaml"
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


@pytest.mark.parametrize("record", ["without no_plots", "no_plots false"])
def test_a_reimport_draws_no_figure_whatever_the_record_says(tmp_path, record):
    """The first import drew import.png; its re-import draws none, from a record without
    ``no_plots`` (as this version writes it, and as versions from before the option wrote
    it) and from one that says ``no_plots: false`` (as the version in between wrote it)."""
    push = build_push(tmp_path / "data")
    first = tmp_path / "first"
    assert main(["import", "mit-push", str(push.h5), *OPTIONS, "--out", str(first)]) == 0
    assert (first / "import.png").is_file()
    rec_path = first / "import.json"
    rec = json.loads(rec_path.read_text())
    assert "no_plots" not in rec["arguments"]  # a figure or none is no option of the import
    if record == "no_plots false":
        rec["arguments"]["no_plots"] = False
    rec_path.write_text(json.dumps(rec))
    prof = tmp_path / "rig.yaml"
    save_profile(PhysicsProfile(c_scale=1.1, mu_c=0.3, probe_offset_mm=0.4), prof)
    again = reimport(first / "problem.yaml", prof, tmp_path / "again")
    assert again.is_file()
    assert not (again.parent / "import.png").exists()
    assert all((again.parent / n).is_file() for n in ("contacts.csv", "import.json"))


def test_calibrate_sizes_the_level_on_the_pushes_imported_again(tmp_path, monkeypatch,
                                                                capsys):
    """``calibrate --model-error --level-as-import`` on three imported synthetic pushes (a
    level needs three solves that pass their checks): each
    is imported again with the profile (contacts from the probe, as a later push's import
    with --physics makes them), and the level is sized on those solves, so its
    ``sized_with`` is the re-import's, not the first import's (contacts from the force).

    The joint physics solve is stood in by a fixed profile: the synthetic push is a pure
    translation, from which c and mu_c cannot be identified; what is under test is the
    level's path after it (the temporary profile, the re-imports, their solves)."""
    import tactile_nlp.estimate.calibrate as cal

    problems = []
    for i in range(3):
        push = build_push(tmp_path / f"data{i}")
        out = tmp_path / f"push{i}"
        assert main(["import", "mit-push", str(push.h5), *OPTIONS, "--no-plots",
                     "--out", str(out)]) == 0
        # the first import (no profile) solves with the contacts as detected
        assert load_problem(out / "problem.yaml").estimation.contacts != "probe"
        problems.append(out / "problem.yaml")
    fixed = PhysicsProfile(c_scale=1.0, mu_c=0.25, probe_offset_mm=1.2)
    monkeypatch.setattr(cal, "calibrate", lambda *a, **k: (
        fixed, SimpleNamespace(success=True, status="Solve_Succeeded"), []))
    rig = tmp_path / "rig.yaml"
    assert main(["calibrate", *map(str, problems), "--model-error", "--level-as-import",
                 "--no-cv", "--no-plots", "--out", str(rig)]) == 0
    err = capsys.readouterr().err
    assert err.count("imported again with the profile") == 3
    level = load_profile(rig).model_error
    assert level is not None
    assert level.sized_with["estimation.contacts"] == "probe"
    assert "imported again with this profile" in level.extra["solved_as"]
    assert level.extra["calibration_logs"] == [str(p) for p in problems]
