"""``tactile-nlp sweep`` on the command line: exit codes and messages of bad input."""

from __future__ import annotations

import pytest

from tactile_nlp.cli import main


def test_cli_bad_sweep_exit_code(square_yaml, write_file, tmp_path, capsys) -> None:
    p = write_file(f"base: {square_yaml}\ncases:\n  - {{name: a, set: {{probe.radius: -1}}}}\n",
                   "sweep.yaml")
    assert main(["sweep", str(p), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert str(p) in err and "probe.radius" in err
    assert not (tmp_path / "o").exists()  # validated before anything ran


def test_dask_needs_a_scheduler_address(tiny_sweep, tmp_path, capsys) -> None:
    p = tiny_sweep()
    assert main(["sweep", str(p), "--out", str(tmp_path / "o"), "--executor", "dask"]) == 2
    assert "--executor dask needs --scheduler ADDRESS" in capsys.readouterr().err


def test_sweep_is_a_sub_command(capsys) -> None:
    with pytest.raises(SystemExit) as e:
        main(["sweep", "--help"])
    assert e.value.code == 0
    out = capsys.readouterr().out
    for flag in ("--out", "--workers", "--force", "--plots", "--executor", "--scheduler"):
        assert flag in out
