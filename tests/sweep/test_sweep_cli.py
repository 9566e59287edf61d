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


def test_a_case_with_too_few_knots_is_refused_before_anything_runs(square_yaml, write_file,
                                                                  tmp_path, capsys) -> None:
    p = write_file(f"base: {square_yaml}\ncases:\n  - {{name: ok, set: {{}}}}\n"
                   "  - {name: sparse, set: {estimation.subsample: 5000}}\n", "sweep.yaml")
    assert main(["sweep", str(p), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "cases[1] (sparse): " in err and "estimation.subsample" in err and "<= 526" in err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("address", ["tcp://127.0.0.1:1", "nosuch://x"])
def test_an_unreachable_dask_scheduler_is_a_clear_error_before_out_is_touched(
        tiny_sweep, tmp_path, capsys, address) -> None:
    """It was an OSError traceback after 30 s."""
    import time

    pytest.importorskip("distributed")
    p = tiny_sweep()
    out = tmp_path / "o"
    t0 = time.perf_counter()
    assert main(["sweep", str(p), "--out", str(out), "--executor", "dask", "--scheduler",
                 address, "--scheduler-timeout", "1"]) == 2
    assert time.perf_counter() - t0 < 20
    err = capsys.readouterr().err
    assert f"--scheduler {address}: cannot reach the Dask scheduler within 1 s" in err
    assert "Traceback" not in err and not out.exists()
    assert main(["sweep", str(p), "--out", str(out), "--executor", "dask", "--scheduler",
                 address, "--scheduler-timeout", "nan"]) == 2
    assert "--scheduler-timeout: expected a positive number" in capsys.readouterr().err
