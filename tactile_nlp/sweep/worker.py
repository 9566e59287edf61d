"""The work a sweep does in its worker processes: simulate a log, solve a case.

Both run in another process (a local pool or a Dask worker), so they take and return plain
picklable values, and a case's exception comes back as a value: one bad case never stops
the sweep. Every case goes through the same code path as ``tactile-nlp solve``
(pipeline.load_data, estimate, summary).

Signals, in a local pool's worker (:func:`init_worker`): SIGINT or SIGTERM while a task runs
stops it (inside IPOPT too) and raises :class:`TaskInterrupted`, so that the sweep records
nothing for it (never the junk iterate CasADi returns after a signal, which a rerun would
have counted as done); an idle worker ignores SIGINT (the sweep's main process decides) and
exits on SIGTERM (a busy one before its next task). A worker whose parent is gone (the
sweep killed, even by SIGKILL) stops its task and exits within a second.
"""

from __future__ import annotations

import _thread
import logging
import os
import signal
import sys
import threading
import time
import traceback
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from types import FrameType
from typing import Any

from tactile_nlp.base import interrupts
from tactile_nlp.base.fileio import atomic_path, staged_outputs
from tactile_nlp.config.problem import Problem

PARENT_POLL_S = 0.5  # how often a worker checks that the sweep's process is still there
_state = {"worker": False, "busy": False, "orphaned": False, "stopping": False}


class TaskInterrupted(Exception):  # noqa: N818 - names what happened, as Interrupted does
    """A task stopped by a signal to its worker process: nothing of it is to be recorded."""

    def __init__(self, signum: int, pid: int) -> None:
        super().__init__(signum, pid)
        self.signum, self.pid = signum, pid

    def __str__(self) -> str:
        return f"interrupted by {signal.Signals(self.signum).name} in worker process {self.pid}"


def init_worker() -> None:
    """Set up a pool's worker process: its signal handlers and the watch on its parent."""
    _state["worker"] = True
    logging.getLogger("tactile_nlp").setLevel(logging.WARNING)  # no stage lines from workers
    for s in interrupts.CLI_SIGNALS:
        signal.signal(s, _on_signal)
    threading.Thread(target=_watch_parent, args=(os.getppid(),), daemon=True).start()


def _on_signal(signum: int, frame: FrameType | None) -> None:
    if signum != signal.SIGINT:
        _state["stopping"] = True  # SIGTERM: after this task, no other
    if _state["busy"]:
        interrupts.raise_interrupt(signum)  # stops the task, inside IPOPT too
    if signum != signal.SIGINT:
        os._exit(128 + signum)  # an idle worker told to go


def _watch_parent(parent: int) -> None:
    """Exit when the parent process is gone (a task first unwinds, cleaning up)."""
    while os.getppid() == parent:
        time.sleep(PARENT_POLL_S)
    _state["orphaned"] = True
    if _state["busy"]:
        _thread.interrupt_main(signal.SIGTERM)
        time.sleep(5.0)
    os._exit(128 + signal.SIGTERM)


@contextmanager
def _task() -> Iterator[None]:
    """One task in a worker: an interrupt becomes :class:`TaskInterrupted` (outside a pool's
    worker, e.g. an in-process executor, it stays an interrupt)."""
    if _state["stopping"]:
        os._exit(128 + signal.SIGTERM)  # told to go while busy with the previous task
    interrupts.reset()  # an earlier task's interrupt is not this one's
    _state["busy"] = True
    try:
        yield
    except BaseException as exc:
        stop = interrupts.cause(exc)  # a signal, whatever it turned into (in a C call)
        if not _state["worker"] or (stop is None and not isinstance(exc, KeyboardInterrupt)):
            raise
        if _state["orphaned"]:
            os._exit(128 + signal.SIGTERM)
        signum = stop.signum if stop is not None else signal.SIGINT
        raise TaskInterrupted(signum, os.getpid()) from None
    finally:
        _state["busy"] = False


def simulate_to_cache(problem: Problem, path: str) -> float:
    """Simulate the problem's log and save it atomically as NPZ; returns seconds taken."""
    from tactile_nlp.data.contact_log import save_npz
    from tactile_nlp.estimate.pipeline import simulate_problem

    t0 = time.perf_counter()
    with _task():
        log, _ = simulate_problem(problem)
        with atomic_path(path) as tmp:
            save_npz(log, tmp)
    return time.perf_counter() - t0


def run_case(
    problem: Problem, meta: dict[str, Any], log_path: str | None, plots_dir: str | None
) -> dict[str, Any]:
    """Solve one case; returns {"ok": True, "summary": ...} or {"ok": False, "error": ...}.

    Exceptions are caught and returned so that one bad case never stops the sweep; a signal
    to the worker raises :class:`TaskInterrupted`. With ``plots_dir`` the figures (and
    poses.csv) are written there, via a temporary folder.
    """
    with _task():
        if _state["worker"]:
            print(f"[sweep] {meta.get('case_id')}: solving in worker process {os.getpid()}",
                  file=sys.stderr, flush=True)
        return _run_case(problem, meta, log_path, plots_dir)


def _run_case(
    problem: Problem, meta: dict[str, Any], log_path: str | None, plots_dir: str | None
) -> dict[str, Any]:
    from tactile_nlp.data.contact_log import load_npz
    from tactile_nlp.estimate import loose_outline
    from tactile_nlp.estimate.outcome import Truth
    from tactile_nlp.estimate.pipeline import estimate, load_data, summary

    t0 = time.perf_counter()
    try:
        if log_path is not None:
            log = load_npz(log_path)
            truth = Truth(problem.object.vertices(), log.true_pose)
        else:
            log, truth, _ = load_data(problem)
        t_load = time.perf_counter() - t0
        result = estimate(problem, log, truth)
        loose_outline.apply(result, problem.estimation.mode)  # as `tactile-nlp solve` warns
        info = summary(problem, result, time.perf_counter() - t0)
        info["time"]["load_s"] = t_load
        info["sweep"] = meta
        if plots_dir is not None:
            _write_plots(Path(plots_dir), info, result, log, truth, problem)
        return {"ok": True, "summary": info}
    except Exception as exc:  # noqa: BLE001 - recorded as a failed case, the sweep goes on
        if _state["worker"] and interrupts.cause(exc) is not None:
            raise  # a signal, not the case's failure: _task makes it TaskInterrupted
        tb = traceback.format_exc(limit=4)
        return {
            "ok": False,
            "error": f"{type(exc).__name__}: {exc}",
            "traceback": tb,
            "elapsed_s": time.perf_counter() - t0,
        }


def _write_plots(
    case_dir: Path, info: dict, result: Any, log: Any, truth: Any, problem: Problem
) -> None:
    """poses.csv and the figures, moved into the case folder together; result.json is not
    among them: the sweep writes it last, as the done mark."""
    from tactile_nlp.output.report import ESTIMATE_FILES, write_estimate_files

    managed = [f for f in ESTIMATE_FILES if f != "result.json"]
    with staged_outputs(case_dir, managed) as stage:
        write_estimate_files(stage, info, result, log, truth, problem.estimator_probe_radius(),
                             plots=True, with_result=False)
