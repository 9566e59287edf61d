"""A --shape-file that is not the push's outline, at the CLI: exit 2 saying what is wrong."""

from __future__ import annotations

from pathlib import Path

from mit_synthetic import build_push

from tactile_nlp.cli import main
from tactile_nlp.commands.common import EXIT_BAD_INPUT


def test_a_text_file_as_the_outline_exits_2_not_a_npy_file(tmp_path: Path, capsys) -> None:
    push = build_push(tmp_path / "data")
    text = tmp_path / "sq_ext.npy"
    text.write_text("0.0 0.0\n0.05 0.0\n0.0 0.05\n", encoding="utf-8")
    code = main(["import", "mit-push", str(push.h5), "--shape-file", str(text),
                 "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == EXIT_BAD_INPUT, err
    assert "not a .npy array file" in err and "allow_pickle" not in err


def test_another_objects_outline_under_the_right_name_exits_2(tmp_path: Path, capsys) -> None:
    """An outline of the right file name but another object (here the square 1.5 times as
    large): at the first pose in contact the probe is far from it."""
    import numpy as np

    push = build_push(tmp_path / "data")
    big = tmp_path / "other" / "sq_ext.npy"
    big.parent.mkdir()
    np.save(big, np.load(push.shape) * 1.5)
    code = main(["import", "mit-push", str(push.h5), "--shape-file", str(big),
                 "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == EXIT_BAD_INPUT, err
    assert "at the first pose in contact" in err and "not the pushed object's" in err
    assert main(["import", "mit-push", str(push.h5), "--shape-file", str(push.shape),
                 "--out", str(tmp_path / "own")]) == 0
