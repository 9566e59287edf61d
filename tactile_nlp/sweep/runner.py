"""Running a sweep's pending cases in parallel: the scheduler and its executors.

Tasks are of two kinds: simulate a log into the cache (``("sim", log key)``), then solve
each case that reads it (``("case", Case)``). The scheduler keeps at most a few tasks per
worker in flight, writes each case's result or failure as it comes back, and prints a
progress line. A worker process that dies (a segfault, an out-of-memory kill) breaks the
local pool: the pool is restarted and the tasks that were in flight are run again one at
a time, so that a second death is the task's own and fails only that case. A task stopped by
a signal to its worker (:class:`~tactile_nlp.sweep.worker.TaskInterrupted`) records nothing:
the case stays as it was (pending, or its earlier result) and runs again next time. When the
sweep itself is interrupted, its workers are stopped with it (SIGTERM, then SIGKILL after a
few seconds); if it is killed outright they notice and exit (``worker.init_worker``).
"""

from __future__ import annotations

import concurrent.futures as cf
import os
import sys
import time
from collections.abc import Callable
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from tactile_nlp.config.yaml_io import ProblemError
from tactile_nlp.estimate import loose_outline
from tactile_nlp.sweep import worker
from tactile_nlp.sweep.spec import Case, Sweep
from tactile_nlp.sweep.store import SweepStore, case_meta, log_key

Task = tuple[str, Any]  # ("sim", log key) | ("case", Case)
MAX_CRASHES = 2  # deaths of a worker while running a task before that task counts as failed


# --------------------------------------------------------------------------------------------
# Executors
# --------------------------------------------------------------------------------------------


class Executor:
    """Minimal interface over a process pool or a Dask client: submit and wait."""

    limit = 10**9  # tasks in flight at most

    def submit(self, fn: Callable[..., Any], *args: Any) -> Any:
        raise NotImplementedError

    def wait(self, futures: set[Any]) -> set[Any]:
        raise NotImplementedError

    def result(self, fut: Any) -> Any:
        return fut.result()

    def broken(self, exc: BaseException) -> bool:
        """Whether ``exc`` says the worker process died (rather than the task raising)."""
        return False

    def restart(self) -> None:
        raise NotImplementedError

    def close(self, cancel: bool = False) -> None:
        raise NotImplementedError


STOP_GRACE_S = 3.0  # an interrupted sweep's workers get this long to stop before SIGKILL


class PoolExecutor(Executor):
    """A local ``ProcessPoolExecutor`` of ``workers`` processes (signals and the watch on the
    parent set up by ``worker.init_worker``)."""

    def __init__(self, workers: int) -> None:
        self.workers = workers
        self.limit = 4 * workers
        self.pool = self._new_pool()

    def _new_pool(self) -> cf.ProcessPoolExecutor:
        return cf.ProcessPoolExecutor(max_workers=self.workers, initializer=worker.init_worker)

    def submit(self, fn: Callable[..., Any], *args: Any) -> Any:
        return self.pool.submit(fn, *args)

    def wait(self, futures: set[Any]) -> set[Any]:
        done, _ = cf.wait(futures, return_when=cf.FIRST_COMPLETED)
        return done

    def broken(self, exc: BaseException) -> bool:
        return isinstance(exc, BrokenProcessPool)

    def restart(self) -> None:
        self.pool.shutdown(wait=False, cancel_futures=True)
        self.pool = self._new_pool()

    def close(self, cancel: bool = False) -> None:
        """Shut the pool down; with ``cancel`` (an interrupt) its workers are stopped too:
        SIGTERM (a task stops, cleaning up), SIGKILL for any still alive after a grace."""
        procs = list((getattr(self.pool, "_processes", None) or {}).values())
        self.pool.shutdown(wait=not cancel, cancel_futures=cancel)
        if not cancel:
            return
        for proc in procs:
            if proc.exitcode is None:
                proc.terminate()
        deadline = time.monotonic() + STOP_GRACE_S
        for proc in procs:
            proc.join(max(0.0, deadline - time.monotonic()))
            if proc.exitcode is None:
                proc.kill()


class DaskExecutor(Executor):
    """An existing Dask cluster, reached through its scheduler's address."""

    def __init__(self, address: str, timeout_s: float = 10.0, source: str = "") -> None:
        try:
            from distributed import Client
        except ModuleNotFoundError as exc:  # an optional extra: say how to get it (exit 2)
            from tactile_nlp.estimate.outcome import PipelineError

            raise PipelineError(
                "--executor dask needs Dask's distributed package, an optional extra: "
                'pip install -e ".[dask]" in the repository '
                '(or pip install "dask[distributed]")') from exc
        try:
            self.client = Client(address, timeout=timeout_s)
        except (OSError, TimeoutError, ValueError) as exc:  # refused, unreachable, bad scheme
            why = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise ProblemError(
                source, "", f"--scheduler {address}: cannot reach the Dask scheduler within "
                f"{timeout_s:g} s ({why}); is it running there? (--scheduler-timeout)"
            ) from None

    def submit(self, fn: Callable[..., Any], *args: Any) -> Any:
        return self.client.submit(fn, *args, pure=False)

    def wait(self, futures: set[Any]) -> set[Any]:
        from distributed import wait

        done, _ = wait(list(futures), return_when="FIRST_COMPLETED")
        return set(done)

    def close(self, cancel: bool = False) -> None:
        self.client.close()


def make_executor(kind: str, workers: int | None, scheduler: str | None, source: str,
                  scheduler_timeout_s: float = 10.0) -> Executor:
    """``process`` (a local pool, default os.cpu_count() workers) or ``dask`` (a scheduler
    that does not answer within ``scheduler_timeout_s``: a ProblemError)."""
    if kind == "dask":
        if not scheduler:
            raise ProblemError(source, "", "--executor dask needs --scheduler ADDRESS")
        return DaskExecutor(scheduler, scheduler_timeout_s, source)
    return PoolExecutor(workers or os.cpu_count() or 1)


# --------------------------------------------------------------------------------------------
# Progress
# --------------------------------------------------------------------------------------------


@dataclass
class Progress:
    """Counts of the sweep's cases and the ``[sweep] ...`` progress line on stderr."""

    total: int
    skipped: int = 0
    done: int = 0
    failed: int = 0
    interrupted: int = 0  # stopped by a signal to their worker: nothing recorded
    t0: float = field(default_factory=time.perf_counter)

    def line(self, note: str = "") -> None:
        el = time.perf_counter() - self.t0
        finished = self.done + self.failed
        left = self.total - self.skipped - finished - self.interrupted
        eta = "?" if finished == 0 else f"{el / finished * left:.0f} s"
        stopped = f", {self.interrupted} interrupted" if self.interrupted else ""
        msg = (
            f"[sweep] {self.skipped + finished}/{self.total} ({self.done} done, "
            f"{self.failed} failed{stopped}, {self.skipped} skipped), elapsed {el:.0f} s, "
            f"ETA {eta}"
        )
        print(msg + (f"  {note}" if note else ""), file=sys.stderr, flush=True)

    def stats(self) -> dict[str, Any]:
        """What ``run_sweep`` returns."""
        return {
            "total": self.total,
            "skipped": self.skipped,
            "done": self.done,
            "failed": self.failed,
            "interrupted": self.interrupted,
            "wall_s": time.perf_counter() - self.t0,
        }


# --------------------------------------------------------------------------------------------
# Scheduler
# --------------------------------------------------------------------------------------------


class Scheduler:
    """Runs the pending cases of one sweep on an executor, writing results to the store."""

    def __init__(
        self, store: SweepStore, executor: Executor, progress: Progress, plots: bool = False
    ) -> None:
        self.store = store
        self.ex = executor
        self.progress = progress
        self.plots = plots
        self.queue: list[Task] = []
        self.running: dict[Any, Task] = {}  # future -> task
        self.isolate: list[Task] = []  # tasks in flight when a worker died: rerun one by one
        self.crashes: dict[str, int] = {}  # task name -> worker deaths while running it
        self.by_log: dict[str, list[Case]] = {}  # log key -> the cases waiting for that log

    def plan(self, pending: list[Case]) -> None:
        """Queue the simulations of missing logs first, then the cases that can start now."""
        ready: list[Case] = []
        for c in pending:
            k = log_key(c.problem)
            if k is None or self.store.log_file(k).exists():
                ready.append(c)
            else:
                self.by_log.setdefault(k, []).append(c)
        self.queue = [("sim", k) for k in self.by_log] + [("case", c) for c in ready]

    def run(self) -> None:
        """Until every task is finished; Ctrl-C cancels what is queued and re-raises."""
        try:
            while self.queue or self.running or self.isolate:
                self._fill()
                self._collect(self.ex.wait(set(self.running)))
        except KeyboardInterrupt:
            self.ex.close(cancel=True)
            raise
        self.ex.close()

    def _fill(self) -> None:
        if self.isolate and not self.running:
            self.submit(self.isolate.pop(0))  # one at a time: a second death is this task's own
        elif not self.isolate:
            while self.queue and len(self.running) < self.ex.limit:
                self.submit(self.queue.pop(0))

    def submit(self, task: Task) -> None:
        kind, obj = task
        if kind == "sim":
            problem = self.by_log[obj][0].problem  # any of the cases that share the log
            fut = self.ex.submit(worker.simulate_to_cache, problem, str(self.store.log_file(obj)))
        else:
            lp = self.store.log_path(obj.problem)
            pdir = str(self.store.case_dir(obj)) if self.plots else None
            fut = self.ex.submit(
                worker.run_case, obj.problem, case_meta(obj), None if lp is None else str(lp), pdir
            )
        self.running[fut] = task

    def _collect(self, done: set[Any]) -> None:
        """Finish the tasks that came back; after a worker death, restart the pool."""
        broken = False
        for fut in done:
            task = self.running.pop(fut)
            try:
                res, exc = self.ex.result(fut), None
            except BaseException as e:  # noqa: BLE001 - worker crash or task error
                if isinstance(e, KeyboardInterrupt):
                    raise
                res, exc = None, e
            if exc is not None and self.ex.broken(exc):
                broken = True
                self._worker_died(task, f"worker process died while running this task ({exc})")
                continue
            self.finish(task, res, exc)
        if broken:
            for task in list(self.running.values()):  # siblings of the crash: rerun them
                self._worker_died(task, "worker process died while running this task")
            self.running.clear()
            self.progress.line("a worker process died; restarting the pool")
            self.ex.restart()

    def _worker_died(self, task: Task, message: str) -> None:
        """A task that was in flight when a worker died: rerun alone, or fail the second time."""
        name = task[1] if task[0] == "sim" else task[1].case_id
        self.crashes[name] = self.crashes.get(name, 0) + 1
        if self.crashes[name] >= MAX_CRASHES:
            self.finish(task, None, RuntimeError(message))
        else:
            self.isolate.append(task)

    def finish(self, task: Task, res: Any, exc: BaseException | None) -> None:
        """Record a task's outcome: queue a log's cases, or write a case's result (nothing
        for a task stopped by a signal to its worker)."""
        kind, obj = task
        if isinstance(exc, worker.TaskInterrupted):
            cases = self.by_log[obj] if kind == "sim" else [obj]
            self.progress.interrupted += len(cases)
            what = "the simulation of its log" if kind == "sim" else "its solve"
            for c in cases:
                self.progress.line(f"INTERRUPTED {c.case_id}: {what} was {exc}; nothing "
                                   "recorded (it runs again next time)")
            return
        if kind == "sim":
            for c in self.by_log[obj]:
                if exc is not None:
                    self.record_failure(c, f"simulation failed: {type(exc).__name__}: {exc}")
                else:
                    self.queue.append(("case", c))
            return
        if exc is not None:
            self.record_failure(obj, f"{type(exc).__name__}: {exc}")
        elif not res["ok"]:
            self.record_failure(obj, res["error"], res.get("traceback", ""))
        else:
            self.record_result(obj, res["summary"])

    def record_result(self, case: Case, summary: dict[str, Any]) -> None:
        self.store.write_result(case, summary)
        if summary["success"]:
            self.progress.done += 1
        else:
            self.progress.failed += 1
        g = summary.get("G_mm")
        loose = [w for w in summary.get("warnings") or () if loose_outline.warned([w])]
        # why the case is no success, as solve's exit 3 says it (its status where none)
        failure = (str(summary.get("failure") or "").strip().splitlines() or
                   [str(summary.get("status"))])[0]
        failure = failure if len(failure) <= 300 else failure[:299] + "…"
        self.progress.line(
            f"{case.case_id}: {summary['status']}, {summary['iterations']} it, "
            f"G = {'n/a' if g is None else f'{g:.3f}'} mm"
            + ("" if summary["success"] else f"; NO SUCCESS: {failure}")
            + "".join(f"; WARNING: {w}" for w in loose)
        )

    def record_failure(self, case: Case, error: str, tb: str = "") -> None:
        self.store.write_failure(case, error, tb)
        self.progress.failed += 1
        self.progress.line(f"FAILED {case.case_id}: {error.splitlines()[0][:200]}")


def run_sweep(
    sweep: Sweep,
    out: Path,
    *,
    workers: int | None = None,
    force: bool = False,
    plots: bool = False,
    executor: str | Executor = "process",
    scheduler: str | None = None,
) -> dict[str, Any]:
    """Run every pending case of ``sweep`` into ``out``; returns counts and wall time.
    ``executor``: ``process``, ``dask`` (with ``scheduler``) or an :class:`Executor` made
    already (the command line connects to a Dask scheduler before it touches ``out``)."""
    store = SweepStore(out)
    store.prepare()
    prog = Progress(len(sweep.cases))
    moved = store.adopt_moved_results(sweep.cases)
    if moved:
        print(f"[sweep] {moved} finished cases found under their previous folder names "
              "(renamed)", file=sys.stderr, flush=True)
    pending: list[Case] = []
    for c in sweep.cases:
        if not force and store.is_done(c, plots):
            prog.skipped += 1
        else:
            pending.append(c)
    print(
        f"[sweep] {sweep.source}: {len(sweep.cases)} cases, {prog.skipped} already done, "
        f"{len(pending)} to run -> {out}",
        file=sys.stderr,
        flush=True,
    )
    if not pending:
        if isinstance(executor, Executor):
            executor.close()
        return prog.stats()
    ex = (executor if isinstance(executor, Executor) else
          make_executor(executor, workers, scheduler, sweep.source))
    sched = Scheduler(store, ex, prog, plots)
    sched.plan(pending)
    sched.run()
    return prog.stats()

