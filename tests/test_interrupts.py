"""Interrupts: a signal inside IPOPT stops the job and is never reported as a result."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from tactile_nlp import interrupts
from tactile_nlp.solver import solve

ROOT = Path(__file__).resolve().parent.parent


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
