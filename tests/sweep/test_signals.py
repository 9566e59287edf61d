"""Signals and a sweep: a signal to one worker records nothing for its case (the issue: the
junk iterate was stored as the case's result and a rerun counted it done); SIGTERM of the
sweep writes the tables and stops the workers; SIGKILL of the sweep leaves no worker behind;
a second sweep into the same folder is refused while the first runs."""

from __future__ import annotations

import os
import re
import signal
import time
from pathlib import Path

import pytest

from tactile_nlp.base.fileio import exclusive_lock
from tactile_nlp.cli import main

# "long": the square in mode PS at T = 3,000 to a tolerance IPOPT cannot reach: about 10 s,
# so a signal half a second after it starts lands inside the build or IPOPT.
SWEEP = """base: {base}
matrix:
  estimation.control_points: [6]
cases:
  - {{name: long, set: {{data.simulate.steps: 6000, estimation.subsample: 2,
                         estimation.solver.max_iter: 5000, estimation.solver.tol: 1.0e-20}}}}
  - {{name: short, set: {{data.simulate.steps: 600, estimation.subsample: 10,
                          estimation.mode: P, estimation.initial_guess.pose: [0, 0, 0]}}}}
"""


@pytest.fixture
def two_cases(square_yaml: Path, write_file) -> Path:
    return write_file(SWEEP.format(base=square_yaml), "sweep.yaml")


def _worker_of(run, case: str) -> int:
    """The pid of the worker that started ``case`` (from its "[sweep] ...: solving in
    worker process N" line)."""
    run.wait_until(lambda: re.search(rf"{case}\S*: solving in worker process \d+",
                                     run.stderr()), f"{case} started")
    return int(re.search(rf"{case}\S*: solving in worker process (\d+)", run.stderr())[1])


def _cases(out: Path) -> dict[str, list[str]]:
    """Case label -> the files in its folder."""
    return {d.name.split("_")[0]: sorted(p.name for p in d.iterdir())
            for d in (out / "cases").glob("*") if d.is_dir()}


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_to_one_worker_records_nothing_for_its_case(cli_run, two_cases, tmp_path,
                                                             read_csv, signum):
    out = tmp_path / "out"
    run = cli_run(["sweep", two_cases, "--out", out, "--workers", "1"])
    worker = _worker_of(run, "long")
    time.sleep(0.5)
    os.kill(worker, signum)
    code, err = run.finish()
    assert code == 3, err  # a case is pending
    assert "Traceback" not in err
    assert "INTERRUPTED long" in err and "nothing recorded" in err
    assert "long" not in _cases(out) or "result.json" not in _cases(out)["long"]
    assert "failed.json" not in sum(_cases(out).values(), [])
    rows = {r["experiment"]: r for r in read_csv(out / "table.csv")}
    assert rows["long"]["status"] == "pending" and rows["short"]["failed"] == "False"
    # the rerun does not count it done: it solves it (and only it)
    rerun = cli_run(["sweep", two_cases, "--out", out, "--workers", "1"])
    _worker_of(rerun, "long")
    assert "1 already done, 1 to run" in rerun.stderr()
    rerun.kill()


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_to_the_sweep_writes_the_tables_and_stops_its_workers(
        cli_run, two_cases, tmp_path, read_csv, process_alive, signum):
    out = tmp_path / "out"
    run = cli_run(["sweep", two_cases, "--out", out, "--workers", "1"])
    worker = _worker_of(run, "long")
    time.sleep(0.5)
    run.signal(signum)
    code, err = run.finish()
    assert code == 128 + signum, err
    assert "Traceback" not in err
    assert {r["status"] for r in read_csv(out / "table.csv")} == {"pending"}
    assert not list(out.glob("cases/*/result.json"))
    assert not process_alive(worker)


def test_sigkill_of_the_sweep_leaves_no_worker_behind(cli_run, two_cases, tmp_path,
                                                     process_alive):
    out = tmp_path / "out"
    run = cli_run(["sweep", two_cases, "--out", out, "--workers", "1"])
    worker = _worker_of(run, "long")
    time.sleep(0.3)
    os.kill(run.pid, signal.SIGKILL)  # the sweep alone, not its group
    run.proc.wait(timeout=30)
    deadline = time.time() + 10
    while process_alive(worker) and time.time() < deadline:
        time.sleep(0.1)
    assert not process_alive(worker)  # it noticed and stopped (within PARENT_POLL_S)
    assert not list(out.glob("cases/*/result.json"))
    run.kill()


def test_a_second_sweep_into_the_same_folder_is_refused(cli_run, two_cases, tmp_path, capsys):
    out = tmp_path / "out"
    run = cli_run(["sweep", two_cases, "--out", out, "--workers", "1"])
    _worker_of(run, "long")
    assert main(["sweep", str(two_cases), "--out", str(out), "--workers", "1"]) == 2
    err = capsys.readouterr().err
    assert f"{out}: another process (pid {run.pid}) is running a sweep" in err
    run.signal(signal.SIGINT)
    assert run.finish()[0] == 130
    with exclusive_lock(out / ".logs" / "sweep.lock"):  # it went with the process
        pass


def test_the_sweeps_help_says_what_an_interrupt_keeps(capsys):
    """The tables written and the finished cases kept on a signal (the test above) are
    what `sweep --help` says, not the other commands' 'nothing in --out is replaced'."""
    from tactile_nlp.cli import main

    with pytest.raises(SystemExit):
        main(["sweep", "--help"])
    text = capsys.readouterr().out
    assert "the cases that ended are kept" in text and "tables are written" in text
    assert "nothing in --out is replaced" not in text
