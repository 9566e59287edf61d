"""Hostile inputs that once ended in a traceback, a hang, data loss or a silent wrong result:
an empty ``--out`` on every sub-command, ``--no-plots`` beside a user's figure, a YAML alias
bomb, endless streams as files, a full disk and a full stdout, CSV numbers in Python-only
syntax and coordinates beyond 10 m, mode P on a log without truth.

Each case asserts the exit code, that the message names the problem and that no traceback
escapes; all are fast (refused before any work, or tiny solves).
"""

from __future__ import annotations

import errno
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from tactile_nlp.cli import main
from tactile_nlp.data.contact_log import ContactLogError, load_csv, save_csv

ROOT = Path(__file__).resolve().parents[1]
SQUARE = ROOT / "problems" / "square.yaml"
TINY = ["data.simulate.steps=600", "estimation.subsample=10", "estimation.control_points=6",
        "estimation.solver.max_iter=40"]


def _sets(overrides: list[str]) -> list[str]:
    return [a for o in overrides for a in ("--set", o)]


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


# --------------------------------------------------------------------------------------------
# --out
# --------------------------------------------------------------------------------------------

SUBCOMMANDS = {
    "simulate": ["simulate", str(SQUARE)],
    "solve": ["solve", str(SQUARE)],
    "sweep": ["sweep", "sweep.yaml"],
    "export": ["export", str(SQUARE)],
    "bench": ["bench"],
    "import": ["import", "mit-push", "push.h5"],
    "track": ["track", str(SQUARE)],
    "export-tracker": ["export-tracker", str(SQUARE)],
}


@pytest.mark.parametrize("command", sorted(SUBCOMMANDS))
@pytest.mark.parametrize("out", ["", "  "])
def test_an_empty_out_is_refused_by_every_subcommand(command, out, tmp_path, monkeypatch,
                                                     capsys):
    """``--out ''`` was the current folder: simulate overwrote the user's contacts.csv there,
    solve --no-plots removed their figures."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "contacts.csv").write_text("the user's own log\n")
    before = _snapshot(tmp_path)
    with pytest.raises(SystemExit) as exc:
        main([*SUBCOMMANDS[command], "--out", out])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "argument --out: expected a folder" in err and "Traceback" not in err
    assert _snapshot(tmp_path) == before


@pytest.mark.parametrize("command", ["track", "export-tracker"])
def test_track_and_export_tracker_check_out_before_any_work(command, tmp_path, monkeypatch,
                                                             capsys):
    import tactile_nlp.estimate.pipeline as pipeline

    monkeypatch.setattr(pipeline, "load_data", lambda *a: pytest.fail("the run started"))
    taken = tmp_path / "taken"
    taken.write_text("a file")
    args = [command, str(SQUARE), "--out", str(taken / "sub"), *_sets(TINY)]
    if command == "export-tracker":
        args.append("--inputs-only")
    assert main(args) == 2
    err = capsys.readouterr().err
    assert f"--out {taken / 'sub'}: cannot create it" in err and "Traceback" not in err


def test_no_plots_never_removes_a_figure_the_tool_did_not_write(tmp_path, capsys):
    """A user's estimate.png in --out stays; the tool's own figures of an earlier run go."""
    out = tmp_path / "out"
    out.mkdir()
    mine = b"\x89PNG the user's own figure"
    (out / "estimate.png").write_bytes(mine)
    assert main(["solve", str(SQUARE), "--out", str(out), "--no-plots", *_sets(TINY)]) in (0, 3)
    assert (out / "estimate.png").read_bytes() == mine
    assert (out / "result.json").is_file()
    # the tool's figures of a run with plots go when the next run has none
    (out / "estimate.png").unlink()
    assert main(["solve", str(SQUARE), "--out", str(out), *_sets(TINY)]) in (0, 3)
    assert (out / "instants.png").is_file()
    assert main(["solve", str(SQUARE), "--out", str(out), "--no-plots", *_sets(TINY)]) in (0, 3)
    assert not (out / "instants.png").exists() and not (out / "estimate.png").exists()
    capsys.readouterr()


# --------------------------------------------------------------------------------------------
# YAML and streams
# --------------------------------------------------------------------------------------------

BOMB = "".join(f"{a}: &{a} [{', '.join([f'*{p}'] * 9 if p else ['lol'] * 9)}]\n"
               for p, a in zip(["", *"abcdefgh"], "abcdefghi"))


def test_a_yaml_alias_bomb_is_refused_at_once(tmp_path, capsys):
    """Nine lines that expand to 9**9 values: a MemoryError after 40 s once."""
    f = tmp_path / "bomb.yaml"
    f.write_text(BOMB)
    t0 = time.perf_counter()
    assert main(["solve", str(f), "--out", str(tmp_path / "out")]) == 2
    assert time.perf_counter() - t0 < 5.0
    err = capsys.readouterr().err
    assert f"{f}: line 1: invalid YAML: more than 1,000,000 values" in err
    assert main(["solve", str(SQUARE), "--out", str(tmp_path / "o"), "--set",
                 "name=" + BOMB.replace("\n", ", ").join("{}")]) == 2  # an override too
    assert "values with its aliases" in capsys.readouterr().err


def test_shared_anchors_of_a_normal_size_are_still_read(tmp_path):
    from tactile_nlp.config.yaml_io import yaml_load

    d = yaml_load("a: &p [1, 2]\nb: *p\nc: {x: *p}\n")
    assert d == {"a": [1, 2], "b": [1, 2], "c": {"x": [1, 2]}}


def test_a_yaml_nested_too_deeply_or_too_large_is_refused(tmp_path, capsys, monkeypatch):
    from tactile_nlp.config import yaml_io

    deep = tmp_path / "deep.yaml"
    deep.write_text("[" * 100_000 + "]" * 100_000)
    assert main(["solve", str(deep), "--out", str(tmp_path / "out")]) == 2
    assert "nested too deeply" in capsys.readouterr().err
    monkeypatch.setattr(yaml_io, "MAX_YAML_BYTES", 1000)
    big = tmp_path / "big.yaml"
    big.write_text("name: x\n" + "# comment\n" * 200)
    assert main(["solve", str(big), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert f"{big}: a YAML file larger than 0.001 MB" in err and "Traceback" not in err


@pytest.mark.skipif(not Path("/dev/zero").exists(), reason="needs /dev/zero")
def test_endless_streams_as_files_are_refused_without_reading_them_whole(tmp_path, capsys):
    """``data.log: /dev/zero`` was read whole before the NUL check (a MemoryError)."""
    problem = tmp_path / "p.yaml"
    problem.write_text("data: {log: /dev/zero}\nestimation: {subsample: 1}\n")
    t0 = time.perf_counter()
    assert main(["solve", str(problem), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "/dev/zero, line 1: not a CSV text file: NUL byte at offset 0" in err
    assert main(["solve", "/dev/zero", "--out", str(tmp_path / "out")]) == 2
    assert "/dev/zero: line 1: not a text file: NUL byte" in capsys.readouterr().err
    assert time.perf_counter() - t0 < 10.0


def test_an_endless_text_stream_is_cut_at_the_bound(tmp_path, monkeypatch):
    from tactile_nlp.base import fileio
    from tactile_nlp.data import contact_log

    monkeypatch.setattr(contact_log, "MAX_LOG_BYTES", 3 * fileio.CHUNK_BYTES)
    fifo = tmp_path / "log.fifo"
    os.mkfifo(fifo)
    writer = subprocess.Popen([sys.executable, "-c", f"""
import sys
f = open({str(fifo)!r}, "w")
try:
    while True:
        f.write("t,probe_x,probe_y,contact_x,contact_y,normal_x,normal_y\\n" * 1000)
except BrokenPipeError:
    pass
"""], stderr=subprocess.DEVNULL)
    try:
        with pytest.raises(ContactLogError, match="a contact log larger than 3.14573 MB"):
            load_csv(fifo)
    finally:
        writer.kill()
        writer.wait()


# --------------------------------------------------------------------------------------------
# Full disks and stdout
# --------------------------------------------------------------------------------------------


def test_stdout_on_dev_full_is_one_line_and_exit_1(tmp_path):
    if not Path("/dev/full").exists():
        pytest.skip("needs /dev/full")
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    with open("/dev/full", "w") as full:
        proc = subprocess.run([sys.executable, "-m", "tactile_nlp.cli", "keys"], stdout=full,
                              stderr=subprocess.PIPE, text=True, env=env, timeout=120)
    assert proc.returncode == 1, proc.stderr
    assert "Traceback" not in proc.stderr and "Exception ignored" not in proc.stderr
    assert "error: cannot write" in proc.stderr and "no space left on the device" in proc.stderr


def test_a_full_disk_while_writing_is_one_line_exit_1_and_changes_nothing(
        tmp_path, monkeypatch, capsys):
    from tactile_nlp.output import report

    out = tmp_path / "out"
    out.mkdir()
    (out / "contacts.csv").write_text("an earlier simulation\n")
    before = _snapshot(out)

    def full(log, path, **kw):  # noqa: ANN001, ANN003, ANN202
        raise OSError(errno.ENOSPC, "No space left on device", str(path))

    monkeypatch.setattr(report, "save_csv", full)
    assert main(["simulate", str(SQUARE), "--out", str(out), *_sets(TINY)]) == 1
    err = capsys.readouterr().err
    assert "error: cannot write " in err and "contacts.csv: no space left on the device" in err
    assert "Traceback" not in err
    assert _snapshot(out) == before and not list(out.glob(".partial-*"))


# --------------------------------------------------------------------------------------------
# CSV logs
# --------------------------------------------------------------------------------------------

HEAD = "t,probe_x,probe_y,contact_x,contact_y,normal_x,normal_y\n"
ROW = "{t},{px},0,{cx},0,-1,0\n"


def _csv(tmp_path: Path, px: list[str], name: str = "log.csv") -> Path:
    f = tmp_path / name
    f.write_text(HEAD + "".join(ROW.format(t=i, px=p, cx=p) for i, p in enumerate(px)))
    return f


@pytest.mark.parametrize("cell", ["1_000", "0x10", "١٢", "1e5_0", "12.5.1", "--1", "1e"])
def test_csv_numbers_are_parsed_strictly(cell, tmp_path):
    f = _csv(tmp_path, ["1.0", cell, "3.0"])
    with pytest.raises(ContactLogError, match=rf"data row 1 \(line 3\), column probe_x: cannot "
                       rf"parse {cell!r} as a number"):
        load_csv(f)


@pytest.mark.parametrize("cell", ["-12.5", "+.5", "5.", "1e-3", "2E+2", " 7 "])
def test_ordinary_csv_numbers_are_read(cell, tmp_path):
    f = _csv(tmp_path, ["1.0", cell, "3.0"])
    assert load_csv(f).probe[1, 0] == float(cell)
    with_comment = tmp_path / "c.csv"  # the checking reader (a comment after data)
    with_comment.write_text(f.read_text().replace("3.0,0,-1,0\n", "3.0,0,-1,0 # end\n"))
    with pytest.raises(ContactLogError, match="cannot parse"):
        load_csv(with_comment)
    slow = tmp_path / "slow.csv"
    slow.write_text(HEAD.strip() + ",in_contact\n" + "".join(
        ROW.format(t=i, px=p, cx=p).strip() + ",1\n" for i, p in enumerate(["1", cell, "3"])))
    assert load_csv(slow).probe[1, 0] == float(cell)


@pytest.mark.parametrize("column", ["probe_x", "contact_x", "true_y"])
@pytest.mark.parametrize("reader", ["fast", "checking"])
def test_csv_coordinates_are_bounded_like_the_yaml(column, reader, tmp_path):
    from tactile_nlp.config.limits import MAX_COORD_MM as YAML_BOUND
    from tactile_nlp.data.contact_log import MAX_COORD_MM

    assert MAX_COORD_MM == YAML_BOUND == 1.0e4
    n = 4
    cols = {"t": np.arange(n, dtype=float), "probe_x": np.full(n, 5.0),
            "probe_y": np.zeros(n), "contact_x": np.zeros(n), "contact_y": np.zeros(n),
            "normal_x": np.ones(n), "normal_y": np.zeros(n), "true_x": np.zeros(n),
            "true_y": np.zeros(n), "true_theta": np.zeros(n)}
    cols[column][2] = 1e12 if column != "true_y" else -2e4
    names = list(cols)
    text = ",".join(names) + ("," + "in_contact" if reader == "checking" else "") + "\n"
    for i in range(n):
        text += ",".join(repr(float(cols[c][i])) for c in names)
        text += ",1\n" if reader == "checking" else "\n"
    f = tmp_path / "far.csv"
    f.write_text(text)
    with pytest.raises(ContactLogError, match=rf"data row 2 .*column {column}: .* mm is beyond "
                       r"the bound of a coordinate, \|x\|, \|y\| <= 10000 mm"):
        load_csv(f)
    cols[column][2] = 9999.0  # within the bound: read
    f.write_text(",".join(names) + "\n" + "".join(
        ",".join(repr(float(cols[c][i])) for c in names) + "\n" for i in range(n)))
    assert len(load_csv(f)) == n


# --------------------------------------------------------------------------------------------
# Mode P on a log without truth
# --------------------------------------------------------------------------------------------


def _log_without_truth(tmp_path: Path) -> tuple[Path, np.ndarray]:
    from tactile_nlp.config.problem import load_problem
    from tactile_nlp.estimate.pipeline import load_data

    sim = load_problem(SQUARE, ["data.simulate.steps=2500", "data.simulate.step_mm=0.4"])
    log, truth, _ = load_data(sim)
    assert truth is not None
    bare = type(log)(t=log.t, probe=log.probe, contact=log.contact, normal=log.normal)
    f = tmp_path / "contacts.csv"
    save_csv(bare, f)
    assert "true_x" not in f.read_text().splitlines()[0]
    return f, truth.poses


def test_mode_p_on_a_log_without_truth_takes_the_shape_from_object_polygon(tmp_path, capsys):
    """A real recording has no truth columns: mode P with object.polygon and the first pose
    (vision) solves; the truth is used here only to evaluate."""
    from tactile_nlp.config.problem import load_problem
    from tactile_nlp.estimate.metrics import G_metric
    from tactile_nlp.estimate.pipeline import estimate, load_data

    log_file, true_poses = _log_without_truth(tmp_path)
    square = [[-50, -50], [50, -50], [50, 50], [-50, 50]]
    first = [float(v) for v in true_poses[0]]
    d = {"name": "p_no_truth", "object": {"polygon": square}, "data": {"log": "contacts.csv"},
         "estimation": {"mode": "P", "subsample": 10, "initial_guess": {"pose": first},
                        "physics": {"c": "known", "mu_c": "known"}}}
    problem_file = tmp_path / "problem.yaml"
    problem_file.write_text(yaml.safe_dump(d))
    problem = load_problem(problem_file)
    log, truth, _ = load_data(problem)
    assert truth is None
    result = estimate(problem, log, None)
    assert result.solve.success
    assert np.allclose(result.shape, problem.object.vertices())  # held fixed
    g = G_metric(result.shape, result.poses, problem.object.vertices(), true_poses[result.knots])
    assert g < 0.5, g
    # the truth columns change nothing but the evaluation: the same log with them, the same
    # estimate
    with_truth = type(log)(t=log.t, probe=log.probe, contact=log.contact, normal=log.normal,
                           true_pose=true_poses)
    _, truth2, _ = load_data(load_problem(SQUARE, ["data.simulate.steps=2500",
                                                   "data.simulate.step_mm=0.4"]))
    again = estimate(problem, with_truth, truth2)
    np.testing.assert_array_equal(again.poses, result.poses)
    assert again.metrics["G_mm"] == pytest.approx(g, rel=1e-9)
    assert main(["solve", str(problem_file), "--out", str(tmp_path / "out")]) == 0
    assert "Traceback" not in capsys.readouterr().err


def test_mode_p_without_truth_needs_the_outline(tmp_path, capsys):
    log_file, _ = _log_without_truth(tmp_path)
    problem_file = tmp_path / "problem.yaml"
    problem_file.write_text("data: {log: contacts.csv}\nestimation: {mode: P, subsample: 10}\n")
    assert main(["solve", str(problem_file), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "estimation.mode: P holds the object's outline fixed: give it as object.polygon" in err
    problem_file.write_text("data: {log: contacts.csv}\nestimation: {mode: S, subsample: 10}\n")
    assert main(["solve", str(problem_file), "--out", str(tmp_path / "out")]) == 2
    assert "mode: S fixes the true poses and evaluates the outline against the true one" in (
        capsys.readouterr().err)


# --------------------------------------------------------------------------------------------
# Sizes: sweep matrices, control points
# --------------------------------------------------------------------------------------------


def test_a_sweep_matrix_beyond_the_bound_is_refused_before_expanding(tmp_path, capsys):
    """A 10**6-case matrix was expanded (and every case validated) with no bound."""
    from tactile_nlp.sweep.spec import MAX_CASES

    sweep = tmp_path / "sweep.yaml"
    sweep.write_text(f"base: {SQUARE}\nmatrix:\n  data.simulate.seed: '0..999'\n"
                     "  estimation.subsample: '1..1000'\n")
    t0 = time.perf_counter()
    assert main(["sweep", str(sweep), "--out", str(tmp_path / "out")]) == 2
    assert time.perf_counter() - t0 < 5
    err = capsys.readouterr().err
    assert f"matrix: 1000 x 1000 = 1,000,000 cases, more than a sweep's {MAX_CASES:,}" in err
    sweep.write_text(f"base: {SQUARE}\nmatrix:\n  data.simulate.seed: '0..99999999'\n")
    assert main(["sweep", str(sweep), "--out", str(tmp_path / "out")]) == 2
    assert "the range '0..99999999' has 100,000,000 values" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_control_points_are_bounded(tmp_path, capsys):
    from tactile_nlp.config.limits import MAX_CONTROL_POINTS

    assert MAX_CONTROL_POINTS == 128
    assert main(["solve", str(SQUARE), "--out", str(tmp_path / "out"), "--set",
                 "estimation.control_points=256"]) == 2
    assert "estimation.control_points: " in capsys.readouterr().err


def test_a_long_solve_reports_its_progress(monkeypatch, caplog):
    """256 control points ran for minutes without a word; a solve now logs its iterates."""
    import logging

    from tactile_nlp.config.problem import load_problem
    from tactile_nlp.estimate import iterate_cache
    from tactile_nlp.estimate.pipeline import estimate, load_data

    monkeypatch.setattr(iterate_cache, "PROGRESS_S", 0.0)
    problem = load_problem(SQUARE, [*TINY, "estimation.continuation.enabled=false"])
    log, truth, _ = load_data(problem)
    with caplog.at_level(logging.INFO, logger="tactile_nlp"):
        result = estimate(problem, log, truth)
    lines = [r.getMessage() for r in caplog.records if "IPOPT:" in r.getMessage()]
    assert len(lines) >= result.solve.iterations > 0
    assert re.match(r"  stage 1 of \d+ \(main\): IPOPT: 1 iterates in 0 s, cost ", lines[0])


def test_a_reader_that_has_had_enough_is_no_error():
    """``tactile-nlp keys | head -1``: the pipe closes early; no message, exit 0 (as any
    command-line tool behaves there)."""
    run = subprocess.run(f"{sys.executable} -m tactile_nlp keys | head -1; "
                         "exit ${PIPESTATUS[0]}", shell=True, executable="/bin/bash",
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 0 and run.stderr == "" and run.stdout.startswith("name")
