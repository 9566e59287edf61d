"""Running a sweep: the scheduler (on an in-process executor), and end to end in worker
processes: resume, force, plots, failing cases, dying workers, a killed sweep, Dask."""

from __future__ import annotations

import json
import multiprocessing
import os
import signal
import subprocess
import sys
import time
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path

import pytest
import yaml

from tactile_nlp.cli import main
from tactile_nlp.sweep import worker
from tactile_nlp.sweep.runner import Executor, Progress, Scheduler, run_sweep
from tactile_nlp.sweep.spec import load_sweep
from tactile_nlp.sweep.store import CASE_FIGURES, SweepStore
from tactile_nlp.sweep.tables import collect_rows

P_POSE = "estimation.initial_guess.pose: [0, 0, 0]"  # the first pose given: conftest.ONE_CASE
TWO_CASES = ("cases:\n  - {name: P, set: {estimation.mode: P, "
             "estimation.initial_guess.pose: [0, 0, 0]}}\n"
             "  - {name: crash, set: {estimation.mode: P, estimation.subsample: 12, "
             "estimation.initial_guess.pose: [0, 0, 0]}}\n")


class _Done:
    """A finished future: a value or an exception."""

    def __init__(self, value: object = None, exc: BaseException | None = None) -> None:
        self.value, self.exc = value, exc


class InlineExecutor(Executor):
    """Runs each task when it is submitted, in this process; a task of the experiment
    ``crash`` comes back as a dead worker (BrokenProcessPool), as from a real pool."""

    limit = 3

    def __init__(self) -> None:
        self.restarts = 0
        self.submitted: list[str] = []

    def submit(self, fn, *args):  # noqa: ANN001, ANN201
        name = args[1]["case_id"] if fn is worker.run_case else "sim"
        self.submitted.append(name)
        if fn is worker.run_case and args[1]["experiment"] == "crash":
            return _Done(exc=BrokenProcessPool("a child process terminated abruptly"))
        try:
            return _Done(fn(*args))
        except Exception as exc:  # noqa: BLE001 - handed back as the future's exception
            return _Done(exc=exc)

    def wait(self, futures):  # noqa: ANN001, ANN201
        return set(futures)

    def result(self, fut):  # noqa: ANN001, ANN201
        if fut.exc is not None:
            raise fut.exc
        return fut.value

    def broken(self, exc: BaseException) -> bool:
        return isinstance(exc, BrokenProcessPool)

    def restart(self) -> None:
        self.restarts += 1

    def close(self, cancel: bool = False) -> None:
        pass


def _fake_solve(problem, meta, log_path, plots_dir):  # noqa: ANN001, ANN202
    assert log_path is not None and Path(log_path).exists()  # simulated first
    return {"ok": True, "summary": {"success": True, "status": "Solve_Succeeded",
                                    "iterations": 3, "G_mm": 0.5, "sweep": meta,
                                    "settings": problem.to_dict()}}


def _fake_simulate(problem, path):  # noqa: ANN001, ANN202
    Path(path).write_bytes(b"npz")
    return 0.0


def test_scheduler_reruns_alone_what_was_in_flight_when_a_worker_died(
    tiny_sweep, tmp_path, monkeypatch
) -> None:
    monkeypatch.setattr(worker, "run_case", _fake_solve)
    monkeypatch.setattr(worker, "simulate_to_cache", _fake_simulate)
    sw = load_sweep(tiny_sweep(TWO_CASES))
    store = SweepStore(tmp_path / "out")
    store.prepare()
    ex, prog = InlineExecutor(), Progress(len(sw.cases))
    sched = Scheduler(store, ex, prog)
    sched.plan(sw.cases)
    assert [k for k, _ in sched.queue] == ["sim", "sim"]  # one log per seed, none cached
    sched.run()
    crash = [c for c in sw.cases if c.experiment == "crash"]
    ok = [c for c in sw.cases if c.experiment == "P"]
    assert (prog.done, prog.failed) == (len(ok), len(crash))
    assert all(store.is_done(c) for c in ok)
    for c in crash:  # died twice: the second time alone, so it is that task's own death
        assert ex.submitted.count(c.case_id) == 2
        assert "worker process died" in store.failure(c)["error"]
    assert ex.restarts >= 1


def test_scheduler_fails_the_cases_of_a_log_that_cannot_be_simulated(
    tiny_sweep, tmp_path, monkeypatch
) -> None:
    def broken_simulation(problem, path):  # noqa: ANN001, ANN202
        raise RuntimeError("no contact")

    monkeypatch.setattr(worker, "simulate_to_cache", broken_simulation)
    sw = load_sweep(tiny_sweep())
    store = SweepStore(tmp_path / "out")
    store.prepare()
    prog = Progress(len(sw.cases))
    sched = Scheduler(store, InlineExecutor(), prog)
    sched.plan(sw.cases)
    sched.run()
    assert prog.failed == len(sw.cases) and prog.done == 0
    assert all(store.failure(c)["error"] == "simulation failed: RuntimeError: no contact"
               for c in sw.cases)


def test_a_case_gets_the_loose_outline_warning_of_solve(square_yaml, tmp_path, write_file,
                                                        monkeypatch, capsys) -> None:
    """A case's solve goes through `solve`'s loose-outline check: with its limit at 0 every
    posterior sd is loose, so the warning is in the case's result.json (solve's key), on
    the progress line (stderr) and flagged in the tables. One tiny mode-PS case in this
    process (the limit patched here reaches it)."""
    from tactile_nlp.estimate import loose_outline
    from tactile_nlp.sweep.tables import write_tables

    monkeypatch.setattr(loose_outline, "OUTLINE_SD_LIMIT_MM", 0.0)
    p = write_file(f"base: {square_yaml}\nmatrix:\n  data.simulate.steps: [600]\n"
                   "  data.simulate.step_mm: [1.0]\n  estimation.subsample: [10]\n"
                   "  estimation.control_points: [6]\n"
                   "cases:\n  - {name: PS, set: {estimation.mode: PS}}\n", "sweep.yaml")
    sw = load_sweep(p)
    store = SweepStore(tmp_path / "out")
    store.prepare()
    sched = Scheduler(store, InlineExecutor(), Progress(len(sw.cases)))
    sched.plan(sw.cases)
    sched.run()
    res = store.result(sw.cases[0])
    assert res is not None and res["mode"] == "PS"
    said = [w for w in res["warnings"] if w.startswith(loose_outline.REASON_START)]
    assert len(said) == 1
    line = next(s for s in capsys.readouterr().err.splitlines() if sw.cases[0].case_id in s
                and "G = " in s)
    assert f"WARNING: {said[0]}" in line
    rows = collect_rows(sw, tmp_path / "out")
    assert [r["loose_outline"] for r in rows] == [True]
    write_tables(sw, tmp_path / "out", rows)
    summary = (tmp_path / "out" / "summary.md").read_text().splitlines()
    assert summary[4].endswith("| n loose outline |") and summary[6].endswith("| 1 |")


def test_sweep_runs_resumes_and_forces(tiny_sweep, tmp_path, capsys, mtimes, read_csv) -> None:
    p = tiny_sweep()
    out = tmp_path / "out"
    assert main(["sweep", str(p), "--out", str(out), "--workers", "2"]) == 0
    rows = read_csv(out / "table.csv")
    assert len(rows) == 4
    assert all(r["failed"] == "False" and float(r["G_mm"]) >= 0 for r in rows), rows
    assert all(float(r["G_mm"]) < 1.0 for r in rows if r["formulation"] == "hard"), rows
    assert {r["formulation"] for r in rows} == {"hard", "soft"}
    assert (out / "table.md").read_text().count("\n| P |") == 4
    summary = (out / "summary.md").read_text()
    assert summary.count("| 2 / 2 |") == 2  # two seeds aggregated per formulation
    assert (out / ".logs" / ".gitignore").read_text() == "*\n"
    assert len(list((out / ".logs").glob("*.npz"))) == 2  # one log per seed
    res = json.loads(next(out.glob("cases/*/result.json")).read_text())
    assert res["sweep"]["experiment"] == "P" and res["settings"]["estimation"]["mode"] == "P"
    before = mtimes(out)
    assert len(before) == 4
    capsys.readouterr()

    assert main(["sweep", str(p), "--out", str(out), "--workers", "2"]) == 0
    assert "4 already done, 0 to run" in capsys.readouterr().err
    assert mtimes(out) == before

    assert main(["sweep", str(p), "--out", str(out), "--workers", "2", "--force"]) == 0
    after = mtimes(out)
    assert after.keys() == before.keys() and all(after[k] > before[k] for k in before)


def test_plots_writes_case_figures_and_fills_in_finished_cases(
    tiny_sweep_text, write_file, tmp_path, capsys
) -> None:
    """``--plots`` end to end: a one-case sweep (hard motion, one seed)."""
    text = tiny_sweep_text.replace("[hard, soft]", "[hard]").replace("[0, 1]", "[0]")
    case = "cases:\n  - {name: P, set: {estimation.mode: P, " + P_POSE + "}}\n"
    p = write_file(text + case, "sweep.yaml")
    out = tmp_path / "out"
    assert main(["sweep", str(p), "--out", str(out), "--workers", "1"]) == 0
    (case,) = out.glob("cases/*")
    assert not any((case / f).exists() for f in CASE_FIGURES)
    capsys.readouterr()
    # a finished case without figures is solved again to draw them
    assert main(["sweep", str(p), "--out", str(out), "--workers", "1", "--plots"]) == 0
    assert "0 already done, 1 to run" in capsys.readouterr().err
    for f in (*CASE_FIGURES, "poses.csv", "result.json"):
        assert (case / f).stat().st_size > 0, f
    assert (case / "instants.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list(out.glob("cases/.*"))  # no temporary plot folders left behind
    assert main(["sweep", str(p), "--out", str(out), "--workers", "1", "--plots"]) == 0
    assert "1 already done, 0 to run" in capsys.readouterr().err


def test_failing_case_is_recorded_and_others_finish(
    square_yaml, write_file, tmp_path, read_csv
) -> None:
    base = yaml.safe_load(square_yaml.read_text())
    base["data"]["simulate"]["steps"] = 600
    base["estimation"].update(subsample=10, control_points=6, mode="P")
    base["estimation"]["initial_guess"]["pose"] = [0.0, 0.0, 0.0]  # see conftest.ONE_CASE
    write_file(yaml.safe_dump(base), "tiny.yaml")
    p = write_file("base: tiny.yaml\nmatrix:\n  estimation.motion: [hard, soft]\n"
                   "cases:\n  - {name: P, set: {}}\n"
                   "  - {name: nolog, set: {data.log: missing.csv}}\n", "sweep.yaml")
    out = tmp_path / "out"
    assert main(["sweep", str(p), "--out", str(out), "--workers", "2"]) == 3
    rows = read_csv(out / "table.csv")
    bad = [r for r in rows if r["experiment"] == "nolog"]
    good = [r for r in rows if r["experiment"] == "P"]
    assert len(bad) == 2 and all(r["status"] == "error" and "missing.csv" in r["error"]
                                 for r in bad)
    assert len(good) == 2 and all(r["failed"] == "False" for r in good)
    assert len(list(out.glob("cases/nolog*/failed.json"))) == 2
    assert "missing.csv" in (out / "table.md").read_text()


def _crash_in_worker(problem, meta, log_path, plots_dir):  # noqa: ANN001, ANN202
    if meta["experiment"] == "crash":
        os._exit(1)  # the worker process dies, as on a segfault or an OOM kill
    return _ORIGINAL_RUN_CASE(problem, meta, log_path, plots_dir)


_ORIGINAL_RUN_CASE = worker.run_case


@pytest.mark.skipif(multiprocessing.get_start_method() != "fork",
                    reason="the patched worker function reaches workers only by fork")
def test_worker_crash_fails_only_that_case(tiny_sweep, tmp_path, monkeypatch) -> None:
    monkeypatch.setattr(worker, "run_case", _crash_in_worker)
    sw = load_sweep(tiny_sweep(TWO_CASES))
    stats = run_sweep(sw, tmp_path / "out", workers=2)
    assert stats["done"] == 4 and stats["failed"] == 4
    rows = collect_rows(sw, tmp_path / "out")
    assert all(("died" in r["error"]) == (r["experiment"] == "crash") for r in rows)


def test_killed_sweep_resumes_without_redoing(tiny_sweep, tmp_path, mtimes) -> None:
    p = tiny_sweep()
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "tactile_nlp.cli", "sweep", str(p), "--out", str(out),
           "--workers", "1"]
    proc = subprocess.Popen(cmd, start_new_session=True, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    try:
        deadline = time.time() + 60
        while not mtimes(out) and time.time() < deadline and proc.poll() is None:
            time.sleep(0.05)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the sweep and its worker processes
        proc.wait()
    first = mtimes(out)
    assert 1 <= len(first) < 4
    for f in out.glob("cases/*/result.json"):
        json.loads(f.read_text())  # never half written
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert f"{len(first)} already done, {4 - len(first)} to run" in r.stderr
    final = mtimes(out)
    assert len(final) == 4 and all(final[k] == first[k] for k in first)


def test_ctrl_c_exits_130_and_writes_the_tables_of_what_is_finished(
    tiny_sweep, tmp_path, mtimes, read_csv
) -> None:
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "tactile_nlp.cli", "sweep", str(tiny_sweep()), "--out",
           str(out), "--workers", "1"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 60
    while not mtimes(out) and time.time() < deadline and proc.poll() is None:
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "interrupted" in err
    done = mtimes(out)
    assert 1 <= len(done) < 4
    rows = read_csv(out / "table.csv")
    assert sum(r["status"] == "pending" for r in rows) == 4 - len(done)
    for f in out.glob("cases/*/result.json"):
        json.loads(f.read_text())  # finished results kept whole


def test_dask_executor(tiny_sweep, tmp_path, mtimes, read_csv) -> None:
    distributed = pytest.importorskip("distributed")
    p = tiny_sweep()
    out = tmp_path / "out"
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        addr = cluster.scheduler_address
        args = ["sweep", str(p), "--out", str(out), "--executor", "dask", "--scheduler", addr]
        assert main(args) == 0
        before = mtimes(out)
        assert len(before) == 4
        assert main(args) == 0  # resumable: nothing redone
        assert mtimes(out) == before
    rows = read_csv(out / "table.csv")
    assert all(r["failed"] == "False" for r in rows)


def test_a_case_that_is_no_success_says_why_on_its_progress_line(tiny_sweep, tmp_path,
                                                                  capsys) -> None:
    """A finished case whose solve is no success (solve's exit 3) has the failure's first
    line on its progress line, before its warnings; a success has none."""
    sw = load_sweep(tiny_sweep())
    store = SweepStore(tmp_path / "out")
    store.prepare()
    sched = Scheduler(store, InlineExecutor(), Progress(len(sw.cases)))
    base = {"status": "Solve_Succeeded", "iterations": 7, "G_mm": 0.736, "warnings": []}
    sched.record_result(sw.cases[0], {**base, "success": False,
                                      "failure": "implausible estimate: the outline crosses "
                                                 "itself\nsecond line"})
    sched.record_result(sw.cases[1 % len(sw.cases)], {**base, "success": True,
                                                      "failure": None})
    lines = [s for s in capsys.readouterr().err.splitlines() if "G = 0.736 mm" in s]
    assert lines[0].endswith("; NO SUCCESS: implausible estimate: the outline crosses itself")
    assert "NO SUCCESS" not in lines[-1] and len(lines) == 2
