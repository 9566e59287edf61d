"""Shared fixtures: the test polygons, the repository's problem files, the overrides that
make the square's problem small, and tiny simulated logs of the square.

Units: mm and rad. The polygons and the simulated logs are made once per session and
shared; the polygons are read-only arrays (an in-place change raises).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]

# the paper's 100 mm square about its centroid, and an irregular convex pentagon off the
# origin (counter-clockwise both)
_SQUARE = ((-50.0, -50.0), (50.0, -50.0), (50.0, 50.0), (-50.0, 50.0))
_PENTAGON = ((3.0, -2.0), (71.0, 5.0), (88.0, 47.0), (40.0, 80.0), (-6.0, 31.0))

# problems/square.yaml made small with these overrides (key.path=value); TINY's 600 steps
# of 1 mm go about twice round (of 0.2 mm, under half a revolution, the batch solve was
# exit 3 after a 250-iteration second start; now it converges in 6 iterations, G 0.06 mm)
TINY = ["data.simulate.steps=600", "estimation.subsample=10", "estimation.control_points=6",
        "data.simulate.step_mm=1.0"]
# TINY's log in steps of 0.2 mm: under half a revolution, one face and a half (the tracker
# stays in its start-up; the peers' soft-cost tests and the bootstrap's fitted data were
# measured on it; the batch solve of it is no success)
HALF_TURN = [*TINY, "data.simulate.step_mm=0.2"]
SHORT = ["data.simulate.steps=2500", "data.simulate.step_mm=0.4", "estimation.subsample=10"]


@pytest.fixture(scope="session", autouse=True)
def _compiled_function_cache(tmp_path_factory: pytest.TempPathFactory):
    """The structured solver's compiled item functions go to a session folder, not the
    user's cache (~/.cache/tactile_nlp): a test run leaves nothing outside its temp files.
    Set before any test, so the CLI's subprocesses inherit it."""
    import os

    from tactile_nlp.nlp.compiled import CACHE_ENV

    old = os.environ.get(CACHE_ENV)
    os.environ[CACHE_ENV] = str(tmp_path_factory.mktemp("function_cache"))
    yield
    if old is None:
        os.environ.pop(CACHE_ENV, None)
    else:
        os.environ[CACHE_ENV] = old


@pytest.fixture(scope="session", autouse=True)
def _sigint_as_in_a_terminal():
    """SIGINT handled as in a terminal (Python's KeyboardInterrupt) during the tests, also
    where the suite was started in the background by a shell without job control, which
    starts it with SIGINT ignored: the interrupt tests signal the process itself. Restored
    after."""
    import signal

    old = signal.getsignal(signal.SIGINT)
    if old == signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    if old == signal.SIG_IGN:
        signal.signal(signal.SIGINT, old)


def _read_only(vertices: tuple) -> np.ndarray:
    a = np.array(vertices, dtype=float)
    a.setflags(write=False)
    return a


@pytest.fixture(scope="session")
def square() -> np.ndarray:
    """The paper's 100 mm square (4, 2), counter-clockwise about its centroid, mm."""
    return _read_only(_SQUARE)


@pytest.fixture(scope="session")
def pentagon() -> np.ndarray:
    """An irregular convex pentagon (5, 2), counter-clockwise, off the origin, mm."""
    return _read_only(_PENTAGON)


@pytest.fixture
def polygon(request: pytest.FixtureRequest) -> np.ndarray:
    """A polygon by name, for ``parametrize("polygon", [...], indirect=True)``: square,
    pentagon, ellipse (60 x 40 mm semi-axes, 64 vertices) or heptagon (regular, radius
    30 mm, turned by 0.3 rad, centred at (5, -9))."""
    from tactile_nlp.model.geometry import ellipse_polygon, regular_polygon

    name = request.param
    if name == "ellipse":
        return ellipse_polygon(60, 40, 64)
    if name == "heptagon":
        return regular_polygon(7, 30.0, 0.3) + np.array([5.0, -9.0])
    return _read_only({"square": _SQUARE, "pentagon": _PENTAGON}[name])


@pytest.fixture(scope="session")
def problems_dir() -> Path:
    """The repository's problems/ folder."""
    return ROOT / "problems"


@pytest.fixture(scope="session")
def square_yaml(problems_dir: Path) -> Path:
    """problems/square.yaml: the paper's set-up."""
    return problems_dir / "square.yaml"


@pytest.fixture(scope="session")
def tiny_overrides() -> list[str]:
    """The square made tiny: 600 steps of 1 mm (about two revolutions), T = 60 knots, 6
    control points (a solve in well under a second). Shared: add to it
    (``tiny_overrides + [...]``), do not change it."""
    return TINY


@pytest.fixture(scope="session")
def half_turn_overrides() -> list[str]:
    """The tiny square's 600 steps of 0.2 mm: under half a revolution, T = 60 knots, 6
    control points. Shared: add to it, do not change it."""
    return HALF_TURN


@pytest.fixture(scope="session")
def short_overrides() -> list[str]:
    """The square's short log: 2500 steps of 0.4 mm (about 2 revolutions), T = 250.
    Shared: add to it, do not change it."""
    return SHORT


@pytest.fixture(scope="session")
def square_log(square: np.ndarray) -> Callable[[int], tuple]:
    """``square_log(steps)``: the square pushed ``steps`` steps of 0.2 mm by the 5 mm probe
    (mu 0.25, pushes at 10 deg, the paper's probe pushes), as (ContactLog, info); each log is
    simulated once per session."""
    from tactile_nlp.data.simulator import contour_following

    made: dict[int, tuple] = {}

    def make(steps: int) -> tuple:
        if steps not in made:
            made[steps] = contour_following(square, 5.0, 0.25, steps, 0.2, 10.0,
                                            probe_pushes=(40, 4, 80.0))
        return made[steps]

    return make


@pytest.fixture
def write_file(tmp_path: Path) -> Callable[..., Path]:
    """``write_file(text, name)``: write UTF-8 text to ``tmp_path / name``; returns the path."""

    def write(text: str, name: str = "file.yaml") -> Path:
        path = tmp_path / name
        path.write_text(text, encoding="utf-8")
        return path

    return write


@pytest.fixture(scope="session")
def make_record() -> Callable[..., object]:
    """``make_record(**changes)``: a complete :class:`tactile_nlp.base.record.Result` of a small
    solve, with fields replaced by ``changes`` (a test's result.json without solving)."""
    import dataclasses

    from tactile_nlp.base import record

    def _make(**changes: object) -> record.Result:
        base = record.Result(
            problem="square", source="problems/square.yaml", mode="PS", motion="hard",
            motion_requested="hard", prediction="integrated", hessian="gauss-newton",
            success=True, status="Solve_Succeeded", iterations=12, iterations_last_stage=9,
            G_mm=0.04, G_initial_mm=11.6, metrics={"G_mm": 0.04}, cost=4.5,
            constraint_violation=1e-9, n_timesteps=2, n_control_points=3, c_mm=38.26,
            probe_radius_mm=None,
            guess=record.Guess("corners", 4, 106.3, 0.6),
            time=record.Timing(0.1, 0.05, 0.05, 0.01, 0.2, 0.4),
            stages=[record.Stage("coarse: 400 knots, 8 control points", 400, 8, "shape", "none",
                                 "Maximum_Iterations_Exceeded", False, 3, 0.1, 0.2, 5.0, None)],
            shape=[[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]], poses=[[0, 0, 0], [1, 0, 0.1]],
            knots=[0, 25], warnings=[], settings={"name": "square"},
        )
        return dataclasses.replace(base, **changes)

    return _make


class CliRun:
    """``python -m tactile_nlp.cli ARGS`` in a subprocess of its own session, its stderr
    captured to a file: wait for a line, send a signal at that known point, collect the exit
    code. ``stdout``/``stderr``: a file descriptor to use instead (e.g. a full pipe)."""

    def __init__(self, args: list[str], tmp: Path, stdout: int | None = None,
                 stderr: int | None = None, env: dict[str, str] | None = None) -> None:
        import os
        import subprocess
        import sys

        self.err_path = tmp / f"stderr-{len(list(tmp.glob('stderr-*')))}.txt"
        self._err = open(self.err_path, "w")  # noqa: SIM115 - closed in finish()
        env = {**os.environ, "PYTHONUNBUFFERED": "1", **(env or {})}
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "tactile_nlp.cli", *args], cwd=ROOT, env=env,
            stdout=subprocess.DEVNULL if stdout is None else stdout,
            stderr=self._err if stderr is None else stderr, start_new_session=True)
        self.pid = self.proc.pid

    def stderr(self) -> str:
        return self.err_path.read_text()

    def wait_for(self, text: str, timeout: float = 120.0) -> None:
        """Until ``text`` shows on stderr (fails if the process ends first)."""
        import time

        deadline = time.time() + timeout
        while text not in self.stderr():
            assert self.proc.poll() is None, f"ended before {text!r}:\n{self.stderr()}"
            assert time.time() < deadline, f"no {text!r} in {timeout} s:\n{self.stderr()}"
            time.sleep(0.02)

    def wait_until(self, condition: Callable[[], bool], what: str, timeout: float = 60.0) -> None:
        import time

        deadline = time.time() + timeout
        while not condition():
            assert self.proc.poll() is None, f"ended before {what}:\n{self.stderr()}"
            assert time.time() < deadline, f"never {what}:\n{self.stderr()}"
            time.sleep(0.02)

    def wchan(self) -> str:
        """Where in the kernel the process waits (Linux), e.g. ``anon_pipe_write``."""
        try:
            return Path(f"/proc/{self.pid}/wchan").read_text()
        except OSError:
            return ""

    def children(self) -> list[int]:
        """Process ids of its child processes (Linux /proc)."""
        kids: list[int] = []
        for task in Path(f"/proc/{self.pid}/task").glob("*"):
            try:
                kids += [int(k) for k in (task / "children").read_text().split()]
            except OSError:
                pass
        return kids

    def signal(self, signum: int) -> None:
        self.proc.send_signal(signum)

    def finish(self, timeout: float = 120.0) -> tuple[int, str]:
        """Exit code and stderr."""
        try:
            code = self.proc.wait(timeout=timeout)
        finally:
            self.kill()
        return code, self.stderr()

    def kill(self) -> None:
        """End what is left of the run's session (its process group), if anything."""
        import os
        import signal

        try:
            os.killpg(self.pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass
        self.proc.wait()
        self._err.close()


def _process_alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return False
    return state != "Z"


@pytest.fixture(scope="session")
def process_alive() -> Callable[[int], bool]:
    """``process_alive(pid)``: whether the process exists and is not a zombie (Linux
    /proc)."""
    return _process_alive


@pytest.fixture
def cli_run(tmp_path: Path) -> Callable[..., CliRun]:
    """``cli_run(args, stdout=None, stderr=None, env=None)``: start a :class:`CliRun` (``env``:
    variables added to this process's); whatever is left of it is killed at the end of the
    test."""
    runs: list[CliRun] = []

    def start(args: list[str], **kw: object) -> CliRun:
        run = CliRun([str(a) for a in args], tmp_path, **kw)
        runs.append(run)
        return run

    yield start
    for run in runs:
        if run.proc.returncode is None or not run._err.closed:
            run.kill()


class FullPipe:
    """A pipe of 4096 bytes, already full, so that a process's first write to it blocks at
    a known point; :meth:`drain` then reads what the process writes until it closes it."""

    def __init__(self) -> None:
        import fcntl
        import os

        self.r, self.w = os.pipe()
        fcntl.fcntl(self.w, fcntl.F_SETPIPE_SZ, 4096)
        os.write(self.w, b"\0" * 4096)

    def close_write(self) -> None:
        """Close this process's write end (after the child has it)."""
        import os

        if self.w >= 0:
            os.close(self.w)
            self.w = -1

    def drain(self) -> Callable[[], bytes]:
        """Start reading the pipe in a thread until every writer has closed it; returns a
        function that waits for the end and gives what was read (the prefill stripped)."""
        import os
        import threading

        self.close_write()
        chunks: list[bytes] = []

        def read() -> None:
            while chunk := os.read(self.r, 65536):
                chunks.append(chunk)

        reader = threading.Thread(target=read, daemon=True)
        reader.start()

        def result() -> bytes:
            reader.join(timeout=60)
            return b"".join(chunks).lstrip(b"\0")

        return result

    def close(self) -> None:
        import os

        self.close_write()
        if self.r >= 0:
            os.close(self.r)
            self.r = -1


@pytest.fixture
def full_pipe() -> Callable[[], FullPipe]:
    """``full_pipe()``: a new :class:`FullPipe`, closed at the end of the test."""
    pipes: list[FullPipe] = []

    def make() -> FullPipe:
        pipes.append(FullPipe())
        return pipes[-1]

    yield make
    for pipe in pipes:
        pipe.close()


def _assert_structured_derivatives_match_ad(nlp, x: np.ndarray, p: np.ndarray) -> None:
    """jac_g, grad_f, the residual Jacobian and the Gauss-Newton Hessian of the structured
    assembly (values from the same evaluation) against CasADi's own AD of the plain
    expressions."""
    import casadi as ca

    ref = ca.Function("ref", [nlp.x, nlp.p], [
        nlp.g, ca.jacobian(nlp.g, nlp.x), nlp.f, ca.gradient(nlp.f, nlp.x),
        ca.jacobian(nlp.residuals, nlp.x)])
    g0, jg0, f0, gf0, jr0 = (np.asarray(v.full()) for v in ref(x, p))
    g1, jg1 = (np.asarray(v.full()) for v in nlp.jac_g(x, p))
    f1, gf1 = (np.asarray(v.full()) for v in nlp.grad_f(x, p))
    jr1 = np.asarray(ca.Function("J", [nlp.x, nlp.p], [nlp.residual_jacobian])(x, p).full())
    np.testing.assert_allclose(g1, g0, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(jg1, jg0, rtol=1e-9, atol=1e-9)
    assert f1.item() == pytest.approx(f0.item(), rel=1e-12, abs=1e-300)
    np.testing.assert_allclose(gf1, gf0, rtol=1e-8, atol=1e-8 * max(np.max(np.abs(gf0)), 1e-8))
    np.testing.assert_allclose(jr1, jr0, rtol=1e-9, atol=1e-9)
    if nlp.hess_lag is not None:  # Gauss-Newton: 2 J^T J of the same J
        h = np.asarray(nlp.hess_lag(x, p, 1.0, np.zeros(nlp.g.shape[0])).full())
        np.testing.assert_allclose(h, np.triu(2 * jr0.T @ jr0), rtol=1e-9, atol=1e-9)


@pytest.fixture
def check_derivatives() -> Callable[..., None]:
    """``check_derivatives(nlp, x, p)``: the NLP's structured derivatives equal CasADi AD."""
    return _assert_structured_derivatives_match_ad
