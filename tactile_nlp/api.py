"""The Python API: what a robot program or a notebook calls instead of the command line.

    import tactile_nlp as tn

    problem = tn.load_problem("problems/square.yaml", ["data.simulate.steps=4000"])
    log, truth = tn.simulate(problem)          # or: log = tn.load_log("contacts.csv")
    result = tn.solve(problem, log, truth)     # a tn.Result, as result.json holds it
    print(result.G_mm, result.shape)

    tracker = tn.Tracker(problem)              # online: one tn.Sample at a time
    state = tracker.update(tn.Sample(t, probe, contact, normal))

    record = tn.track(problem, log, truth)     # a replay, as `tactile-nlp track` (checks too)

CasADi's own warning lines (``CasADi - ... WARNING("LDL factorization has zeros in D")``,
harmless in a solve) are kept off ``sys.stderr`` during these calls, as the command line
keeps them off unless ``--verbose``; set ``tactile_nlp.api.LIBRARY_LINES_SHOWN = True`` to
see them.

Units: mm and radians. ``solve`` runs the same code path as ``tactile-nlp solve`` (stages,
checks, posterior); it raises :class:`PipelineError` (a subclass of ValueError) on a problem
that cannot run as configured, and returns a result whose ``success`` is False when the
solver did not converge.
"""

from __future__ import annotations

import functools
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

from tactile_nlp.base.record import Result
from tactile_nlp.base.stderr_filter import library_lines_hidden
from tactile_nlp.config.problem import Problem, load_problem
from tactile_nlp.data.contact_log import ContactLog, load_csv
from tactile_nlp.estimate import loose_outline
from tactile_nlp.estimate.outcome import Estimate, PipelineError, Truth
from tactile_nlp.estimate.pipeline import estimate, load_data, result_record, truth_of_log
from tactile_nlp.online.replay import samples_of
from tactile_nlp.online.tracker import Sample, TrackerError, TrackState
from tactile_nlp.online.tracker import Tracker as _Tracker

__all__ = [
    "ContactLog", "Estimate", "PipelineError", "Problem", "Result", "Sample", "Tracker",
    "TrackState", "TrackerError", "Truth", "load_log", "load_problem", "samples_of",
    "simulate", "solve", "solve_estimate", "track",
]

LIBRARY_LINES_SHOWN = False  # True: CasADi's own warning lines reach sys.stderr
F = TypeVar("F", bound=Callable[..., Any])


def _library_lines_hidden(func: F) -> F:
    """``func`` with CasADi's own lines kept off ``sys.stderr`` while it runs (unless
    :data:`LIBRARY_LINES_SHOWN`), as the command line does."""
    @functools.wraps(func)
    def wrapped(*args: Any, **kwargs: Any) -> Any:
        with library_lines_hidden(not LIBRARY_LINES_SHOWN):
            return func(*args, **kwargs)
    return wrapped  # type: ignore[return-value]


def _hidden_method(name: str) -> Callable[..., Any]:
    """The tracker's method ``name`` (looked up at each call) with CasADi's lines hidden."""
    @functools.wraps(getattr(_Tracker, name))
    def method(self: _Tracker, *args: Any, **kwargs: Any) -> Any:
        with library_lines_hidden(not LIBRARY_LINES_SHOWN):
            return getattr(_Tracker, name)(self, *args, **kwargs)
    return method


class Tracker(_Tracker):
    __doc__ = _Tracker.__doc__

    __init__ = _hidden_method("__init__")
    warm_up = _hidden_method("warm_up")
    update = _hidden_method("update")
    solve = _hidden_method("solve")
    refresh_band = _hidden_method("refresh_band")


def load_log(path: str | Path) -> ContactLog:
    """A contact log from a CSV file (columns and units: README's "Your own log")."""
    return load_csv(Path(path))


@_library_lines_hidden
def simulate(problem: Problem) -> tuple[ContactLog, Truth]:
    """The log of the problem's simulated push (``data.simulate``) and its ground truth."""
    if problem.data.simulate is None:
        raise PipelineError(f"{problem.source}: data: this problem loads a log; nothing to "
                            "simulate")
    log, truth, _ = load_data(problem)
    assert truth is not None
    return log, truth


def _data(problem: Problem, log: ContactLog | None, truth: Truth | None
          ) -> tuple[ContactLog, Truth | None]:
    """The log to solve and the truth for the metrics: the problem's own data where no log
    is given; a given log's own ``true_*`` columns where no truth is (as the command line
    reads them: the problem's outline with them, for the metrics only)."""
    if log is None:
        log, truth, _ = load_data(problem)
    elif truth is None:
        truth = truth_of_log(problem, log.true_pose)
    elif len(truth.poses) != len(log):  # its rows are the log's: another's would be read
        raise PipelineError(
            f"truth: {len(truth.poses)} poses for a log of {len(log)} rows: the truth must be "
            "the log's own (a pose per row, as tn.simulate returns them with their log)")
    return log, truth


@_library_lines_hidden
def solve_estimate(problem: Problem, log: ContactLog | None = None,
                   truth: Truth | None = None) -> Estimate:
    """The full in-memory estimate (NLP, iterate, posterior) of the problem on ``log``
    (default: the problem's own data, simulated or read). ``truth`` (default: the log's own
    ``true_*`` columns, where it has them) is used for the metrics only."""
    log, truth = _data(problem, log, truth)
    est = estimate(problem, log, truth)
    loose_outline.apply(est, problem.estimation.mode)  # as `tactile-nlp solve` does
    return est


@_library_lines_hidden
def solve(problem: Problem, log: ContactLog | None = None,
          truth: Truth | None = None) -> Result:
    """Estimate shape and poses; the result record (what ``result.json`` holds). ``truth``
    (default: the log's own ``true_*`` columns, where it has them) is used for the metrics
    only, never as an input."""
    t0 = time.perf_counter()
    est = solve_estimate(problem, log, truth)
    return result_record(problem, est, time.perf_counter() - t0)


@_library_lines_hidden
def track(problem: Problem, log: ContactLog | None = None,
          truth: Truth | None = None) -> Result:
    """Replay ``log`` (default: the problem's own data, simulated or read) through the
    tracker as ``tactile-nlp track`` does, writing no files; the result record (what its
    result.json holds), with every check it makes: ``online.drift`` (at the end the batch
    solves the same log; mode PS), ``plausibility``, the data checks' and the start-up
    batch's loose-outline warnings. ``success`` is False, with the ``failure``, where the
    track is implausible, drifts from the batch or never ended its start-up (where
    ``track`` exits 3); a window longer than the log is refused (:class:`TrackerError`, where
    ``track`` exits 2), and the notes and warnings ``track`` says before the replay are the
    record's. ``truth`` (default: the log's own ``true_*`` columns, where it has them) is
    used for the metrics only."""
    from tactile_nlp.online.replay import replay
    from tactile_nlp.online.track_check import replay_preamble, track_result

    t0 = time.perf_counter()
    log, truth = _data(problem, log, truth)
    said = replay_preamble(problem, log)  # as track: a window longer than the log refused
    tracker = _Tracker(problem)
    rep = replay(tracker, log)
    return track_result(problem, tracker, rep, truth, log, force=log.force,
                        data_warnings=said.warnings, notes=said.notes, started=t0)
