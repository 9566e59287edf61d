"""A malformed physics profile at the CLI: exit 2 naming the file and the field, at the
import (--physics) and at solve (estimation.physics.profile), never a traceback."""

from __future__ import annotations

from pathlib import Path

import yaml
from mit_synthetic import build_push

from tactile_nlp.cli import main
from tactile_nlp.commands.common import EXIT_BAD_INPUT
from tactile_nlp.config.physics_profile import PhysicsProfile

SQUARE = Path(__file__).resolve().parents[2] / "problems" / "square.yaml"


def _profile(tmp_path: Path, **change: object) -> Path:
    d = PhysicsProfile(1.1, 0.3, 0.5, sd={"c_scale": 0.05, "mu_c": 0.02}).to_dict()
    for dotted, v in change.items():
        *head, last = dotted.split("__")
        at = d
        for k in head:
            at = at[k]
        at[last] = v
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(d, sort_keys=False), encoding="utf-8")
    return path


def test_import_with_a_bad_profile_field_exits_2_naming_it(tmp_path: Path, capsys) -> None:
    push = build_push(tmp_path / "data")
    bad = _profile(tmp_path, sd__mu_c="abc")
    code = main(["import", "mit-push", str(push.h5), "--physics", str(bad),
                 "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == EXIT_BAD_INPUT, err
    assert "bad.yaml" in err and "'sd.mu_c'" in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()


def test_solve_with_a_bad_profile_field_exits_2_naming_it(tmp_path: Path, capsys) -> None:
    _profile(tmp_path, sd__mu_c="abc")
    problem = tmp_path / "p.yaml"
    problem.write_text(SQUARE.read_text(encoding="utf-8"), encoding="utf-8")
    code = main(["solve", str(problem), "--out", str(tmp_path / "out"),
                 "--set", "estimation.physics.profile=bad.yaml", "--set", "estimation.mode=P"])
    err = capsys.readouterr().err
    assert code == EXIT_BAD_INPUT, err
    assert "bad.yaml" in err and "'sd.mu_c'" in err and "expected a number" in err


def test_import_with_a_list_cone_scale_exits_2(tmp_path: Path, capsys) -> None:
    push = build_push(tmp_path / "data")
    bad = _profile(tmp_path, between_pushes={"cone_scale_deg": [1, 2]})
    code = main(["import", "mit-push", str(push.h5), "--physics", str(bad),
                 "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == EXIT_BAD_INPUT, err
    assert "'between_pushes.cone_scale_deg'" in err and "[1, 2]" in err


def test_import_with_an_offset_calibrate_cannot_fit_exits_2(tmp_path: Path, capsys) -> None:
    push = build_push(tmp_path / "data")
    bad = _profile(tmp_path, probe_offset_mm=50)
    code = main(["import", "mit-push", str(push.h5), "--physics", str(bad),
                 "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == EXIT_BAD_INPUT, err
    assert "'probe_offset_mm': 50 is outside [-3.0, 3.0]" in err
