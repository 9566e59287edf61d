"""Interrupts: a signal inside IPOPT stops the job and is never reported as a result."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from tactile_nlp.base import interrupts
from tactile_nlp.estimate.solver import solve

ROOT = Path(__file__).resolve().parents[2]


class _KillAt(ca.Callback):
    """IPOPT iteration callback that sends ``signum`` to this process at iteration ``at``."""

    def __init__(self, n_x: int, n_g: int, at: int, signum: int) -> None:
        ca.Callback.__init__(self)
        self.n_x, self.n_g, self.at, self.signum, self.calls = n_x, n_g, at, signum, 0
        self.construct("kill_at", {})

    def get_n_in(self) -> int:
        return ca.nlpsol_n_out()

    def get_n_out(self) -> int:
        return 1

    def get_name_in(self, i: int) -> str:
        return ca.nlpsol_out(i)

    def get_name_out(self, i: int) -> str:
        return "ret"

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        n = ca.nlpsol_out(i)
        if n in ("f",):
            return ca.Sparsity.scalar()
        if n in ("x", "lam_x"):
            return ca.Sparsity.dense(self.n_x)
        if n in ("g", "lam_g"):
            return ca.Sparsity.dense(self.n_g)
        return ca.Sparsity(0, 0)

    def eval(self, arg: list) -> list:
        self.calls += 1
        if self.calls == self.at:
            os.kill(os.getpid(), self.signum)
        return [0]


class _ToyNLP:
    """A stand-in with what :func:`solve` reads: a long, slow least-squares problem."""

    def __init__(self, n: int = 200) -> None:
        x = ca.MX.sym("x", n)
        self.x, self.p = x, ca.MX.sym("p", 0)
        self.f = ca.sumsqr(ca.sin(x) * x - 1) + ca.sumsqr(x[1:] - x[:-1])
        self.g = ca.MX(0, 1)
        self.lbg = self.ubg = np.zeros(0)
        self.hess_lag = None

    def nlp_dict(self) -> dict:
        return {"x": self.x, "p": self.p, "f": self.f, "g": self.g}


def test_sigint_inside_ipopt_raises_instead_of_returning_the_junk_iterate():
    nlp = _ToyNLP()
    cb = _KillAt(200, 0, at=3, signum=signal.SIGINT)
    opts = {"print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes",
            "ipopt.tol": 1e-30, "ipopt.acceptable_iter": 0, "ipopt.max_iter": 1000,
            "iteration_callback": cb}
    solver = ca.nlpsol("toy", "ipopt", nlp.nlp_dict(), opts)
    interrupts.reset()
    try:
        with pytest.raises(interrupts.Interrupted) as e:
            solve(nlp, np.full(200, 3.0), np.zeros(0), -np.inf * np.ones(200),
                  np.inf * np.ones(200), solver=solver)
    finally:
        interrupts.reset()
    assert e.value.exit_code == 130 and isinstance(e.value, KeyboardInterrupt)
    assert cb.calls == 3  # IPOPT stopped at the signal; it did not run to the end
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # restored


def test_a_solve_after_an_interrupted_one_runs():
    """The interrupt left the solve as its exception: the next block is a new job (after
    one Ctrl-C in a Python session, every later solve raised at once; in-process tests
    after an interrupted `main` too). A signal whose exception was swallowed on the way
    still stops the next block."""
    interrupts.reset()
    try:
        with pytest.raises(interrupts.Interrupted):
            with interrupts.handling():
                interrupts.raise_interrupt(signal.SIGINT)
        with interrupts.handling():
            try:
                interrupts.check()  # nothing pending
            except interrupts.Interrupted:  # (a KeyboardInterrupt would end the test run)
                pytest.fail("the interrupt that stopped the last job stopped a new one")
        assert interrupts.received() is None
        try:
            interrupts.raise_interrupt(signal.SIGTERM)
        except interrupts.Interrupted:
            pass  # swallowed (as a CasADi call can), outside any block
        with pytest.raises(interrupts.Interrupted, match="SIGTERM"):
            with interrupts.handling():
                interrupts.check()
        with pytest.raises(interrupts.Interrupted):  # an outer block's: not forgotten inside
            with interrupts.handling(interrupts.CLI_SIGNALS):
                with pytest.raises(interrupts.Interrupted):
                    with interrupts.handling():
                        interrupts.raise_interrupt(signal.SIGINT)
                with interrupts.handling():
                    interrupts.check()  # raises: the outer job's interrupt
    finally:
        interrupts.reset()


def test_check_is_silent_without_a_signal_and_handling_nests():
    interrupts.reset()
    interrupts.check()
    with interrupts.handling(interrupts.CLI_SIGNALS):
        inner = signal.getsignal(signal.SIGTERM)
        with interrupts.handling():
            assert signal.getsignal(signal.SIGINT) is inner
        assert signal.getsignal(signal.SIGINT) is inner  # the inner block did not undo it
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL


def _run_and_signal(args: list[str], signum: int, after: str, tmp: Path) -> tuple[int, str]:
    """Run the CLI in a subprocess, send ``signum`` once ``after`` shows on stderr."""
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    err_path = tmp / "stderr.txt"
    with open(err_path, "w") as err:
        proc = subprocess.Popen([sys.executable, "-m", "tactile_nlp.cli", *args],
                                stdout=subprocess.DEVNULL, stderr=err, env=env, cwd=ROOT)
        deadline = time.time() + 120
        while after not in err_path.read_text() and proc.poll() is None:
            assert time.time() < deadline, "the job never reached the point to interrupt"
            time.sleep(0.05)
        time.sleep(0.3)
        proc.send_signal(signum)
        code = proc.wait(timeout=120)
    return code, err_path.read_text()


@pytest.mark.parametrize("signum, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_interrupted_solve_exits_128_plus_signal_and_keeps_the_earlier_result(
        tmp_path, signum, code):
    out = tmp_path / "out"
    out.mkdir()
    earlier = {"status": "Solve_Succeeded", "G_mm": 0.04, "note": "a finished result"}
    (out / "result.json").write_text(json.dumps(earlier))
    # full rate on the physics-engine square log: about ten seconds of build and IPOPT
    args = ["solve", "problems/physics_square.yaml", "--out", str(out), "--no-plots",
            "--set", "estimation.subsample=1"]
    rc, err = _run_and_signal(args, signum, "solving mode", tmp_path)
    assert rc == code, err
    assert "Traceback" not in err and "interrupted by" in err
    assert json.loads((out / "result.json").read_text()) == earlier
    assert sorted(p.name for p in out.iterdir()) == ["result.json"]


# --------------------------------------------------------------------------------------------
# Every sub-command, signalled at a known point: exit 128 + signal, nothing earlier replaced
# --------------------------------------------------------------------------------------------


def _snapshot(folder: Path) -> dict[str, bytes]:
    """Every file below ``folder`` (relative path -> content), hidden ones included."""
    return {str(p.relative_to(folder)): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


def _earlier(folder: Path, *names: str) -> dict[str, bytes]:
    """A finished earlier run's files in ``folder``; returns the snapshot to compare with."""
    folder.mkdir(parents=True, exist_ok=True)
    for name in names:
        (folder / name).write_text(f"{name} of a finished earlier run\n")
    return _snapshot(folder)


def test_ctrl_c_in_the_coarse_stage_stops_the_solve(cli_run, tmp_path):
    """The issue: Ctrl-C during a coarse stage was ignored (the junk iterate started the main
    stage). 40,000 steps at subsample 4, a 5,000-knot coarse stage of about 3 s."""
    out = tmp_path / "out"
    before = _earlier(out, "result.json", "poses.csv", "estimate.png")
    run = cli_run(["solve", "problems/square.yaml", "--out", out, "--no-plots",
                   "--set", "data.simulate.steps=40000", "--set", "estimation.subsample=4",
                   "--set", "estimation.continuation.max_knots=5000"])
    run.wait_for("stage 1 of 3 (coarse)")
    time.sleep(0.7)
    run.signal(signal.SIGINT)
    code, err = run.finish()
    assert code == 130, err
    assert "stage 2 of 2" not in err and "Traceback" not in err and "interrupted by SIGINT" in err
    assert "CasADi -" not in err  # the library's own KeyboardInterruptException line is hidden
    assert _snapshot(out) == before  # nothing replaced, no staging folder left


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_interrupted_simulation_keeps_the_earlier_log(cli_run, tmp_path, signum):
    out = tmp_path / "out"
    before = _earlier(out, "contacts.csv", "contacts.png")
    run = cli_run(["simulate", "problems/square.yaml", "--out", out,
                   "--set", "data.simulate.steps=1000000"])  # about 12 s of simulation
    run.wait_for("simulating 1000000 steps")
    time.sleep(0.3)
    run.signal(signum)
    code, err = run.finish()
    assert code == 128 + signum, err
    assert "Traceback" not in err
    assert _snapshot(out) == before


@pytest.mark.skipif(not any(shutil.which(c) for c in ("cc", "gcc", "clang")),
                    reason="no C compiler")
def test_interrupted_export_keeps_the_earlier_export_and_stops_the_compiler(
        cli_run, tmp_path, process_alive):
    out = tmp_path / "export"
    before = _earlier(out, "manifest.json", "libtactile_nlp.so", "tactile_solve", "README.md")
    # mode P from the given first pose: a one-second solve before the code is generated (the
    # 600 steps push one face: mode PS went through 500-iteration recovery solves first)
    temp = tmp_path / "temp"  # the compiler's temporary folder
    temp.mkdir()
    run = cli_run(["export", "problems/square.yaml", "--out", out,
                   "--set", "data.simulate.steps=600", "--set", "estimation.subsample=10",
                   "--set", "estimation.mode=P", "--set", "estimation.initial_guess.pose=[0,0,0]"],
                  env={"TMPDIR": str(temp)})
    run.wait_for("compiling libtactile_nlp.so")
    run.wait_until(lambda: bool(run.children()), "a compiler process")
    compilers = run.children()
    run.wait_until(lambda: bool(_children(compilers)), "the compiler's own process (cc1)")
    compilers += _children(compilers)
    run.signal(signal.SIGTERM)
    code, err = run.finish()
    assert code == 143, err
    assert "Traceback" not in err
    assert _snapshot(out) == before
    time.sleep(0.2)
    assert not any(process_alive(pid) for pid in compilers)
    assert not list(temp.iterdir())  # the compiler's temporary files removed


def _children(pids: list[int]) -> list[int]:
    """The child processes of ``pids`` (Linux /proc)."""
    kids: list[int] = []
    for pid in pids:
        for task in Path(f"/proc/{pid}/task").glob("*"):
            try:
                kids += [int(k) for k in (task / "children").read_text().split()]
            except OSError:
                pass
    return kids


def test_interrupted_bench_writes_nothing_and_stops_its_configuration(
        cli_run, tmp_path, process_alive):
    out = tmp_path / "results"
    run = cli_run(["bench", "--T", "10000", "--N", "8", "--motion", "hard", "--out", out])
    run.wait_for("log once in")
    run.wait_until(lambda: bool(run.children()), "a configuration's process")
    children = run.children()
    time.sleep(0.3)
    run.signal(signal.SIGTERM)
    code, err = run.finish()
    assert code == 143, err
    assert "Traceback" not in err
    assert not out.exists() or not any(out.iterdir())
    time.sleep(0.2)
    assert not any(process_alive(pid) for pid in children)


@pytest.mark.skipif(not Path("/proc/self/wchan").exists(), reason="needs Linux /proc")
def test_interrupted_keys_exits_130_without_a_traceback(cli_run, full_pipe):
    """`keys` is instant: SIGINT while it waits to write its listing (its stdout a full
    pipe: a known point inside the command)."""
    pipe = full_pipe()
    run = cli_run(["keys"], stdout=pipe.w)
    run.wait_until(lambda: "pipe_write" in run.wchan(), "blocked writing its listing")
    run.signal(signal.SIGINT)
    read = pipe.drain()
    code, err = run.finish()
    assert code == 130, err
    assert "Traceback" not in err and "interrupted by SIGINT" in err
    assert b"estimation.solver" not in read()  # stopped before the rest of the listing


def test_an_interrupt_that_surfaces_as_another_exception_still_exits_as_interrupted(
        monkeypatch, capsys):
    """A handler that raises inside a C extension (a CasADi call) can surface as a
    SystemError ("returned a result with an exception set"): once a signal has arrived,
    whatever follows is its consequence (found by the simulation's signal test, about one
    run in ten)."""
    from tactile_nlp import cli
    from tactile_nlp.commands import solve as solve_commands

    def keys(args):  # noqa: ANN001, ANN202
        try:
            interrupts.raise_interrupt(signal.SIGTERM)
        except KeyboardInterrupt:
            raise SystemError("<function DM.__array__> returned a result with an exception "
                              "set") from None

    monkeypatch.setattr(solve_commands, "cmd_keys", keys)
    monkeypatch.setattr(sys, "argv", ["tactile-nlp", "keys"])
    try:
        assert cli.main() == 143  # the process's command line: the exit code
    finally:
        interrupts.reset()
    err = capsys.readouterr().err
    assert "interrupted by SIGTERM" in err and "Traceback" not in err
    try:  # called with an argv from a program: the program is interrupted too
        with pytest.raises(interrupts.Interrupted) as e:
            cli.main(["keys"])
        assert e.value.exit_code == 143
    finally:
        interrupts.reset()
    assert "interrupted by SIGTERM" in capsys.readouterr().err
    monkeypatch.setattr(solve_commands, "cmd_keys", lambda args: 1 / 0)  # no signal: a plain error
    with pytest.raises(ZeroDivisionError):
        cli.main(["keys"])


def test_a_worker_task_interrupted_inside_a_c_call_is_task_interrupted(monkeypatch):
    from tactile_nlp.sweep import worker

    monkeypatch.setitem(worker._state, "worker", True)
    try:
        with pytest.raises(worker.TaskInterrupted, match="interrupted by SIGINT"):
            with worker._task():
                try:
                    interrupts.raise_interrupt(signal.SIGINT)
                except KeyboardInterrupt:
                    raise RuntimeError("KeyboardInterruptException") from None
        with pytest.raises(ValueError), worker._task():  # no signal: the task's own error
            raise ValueError("bad case")
    finally:
        interrupts.reset()
