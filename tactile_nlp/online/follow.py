"""Follow a contact log while it is written (``tactile-nlp track PROBLEM --follow``): tail
semantics on a file (every line from the start, then each line as it is appended) or on
stdin, each complete line parsed as a row of the contact-log CSV (the header names the
columns, as :func:`tactile_nlp.data.contact_log.load_csv` reads them) and given to
:meth:`tactile_nlp.online.tracker.Tracker.add`, the knots it completes solved at once
(:meth:`~tactile_nlp.online.tracker.Tracker.solve`): the same path as ``Tracker.update``.

It ends at SIGINT or SIGTERM (the estimates so far are then written, exit 0), when the
source has given no new row for ``idle_s`` seconds, or at the end of stdin. Faults are
counted, never raised (:class:`tactile_nlp.online.stream.StreamFaults`): a line that does not parse,
a last line without its newline when the stream ends, a wait for a new row longer than
``stall_s`` (a stalled writer; the time the tracker itself was busy is not waiting); the
tracker counts the rest (stamps repeated or out of order, non-finite values, missing
samples).

A knot's delay is the wall time from reading the line that completed it to publishing its
estimate; the reader polls the source every ``poll_s`` (1 ms), which adds at most that.
Every line read is taken before a solve (a tracker that fell behind solves all pending
knots in one update, from the newest data), and the posterior band is computed after the
estimate is published, only when less than a knot's rows are waiting. The objects alive
when following starts (the imports, the tracker's functions, built and evaluated before the
first row: :meth:`~tactile_nlp.online.tracker.Tracker.warm_up`) are frozen out of the
garbage collector's full collections (``gc.freeze``) while following.
"""

from __future__ import annotations

import gc
import math
import os
import select
import signal
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

import numpy as np

from tactile_nlp.data.contact_log import (
    CONTACT_COLUMNS,
    IN_CONTACT_COLUMN,
    REQUIRED_COLUMNS,
    TRUTH_COLUMNS,
)
from tactile_nlp.online.replay import Replay, UpdateRow
from tactile_nlp.online.tracker import Sample, Tracker

POLL_S = 0.001
_FLAGS = {"1": True, "1.0": True, "true": True, "yes": True,
          "0": False, "0.0": False, "false": False, "no": False}


class LineSource:
    """Complete lines of a growing file or of stdin, without blocking."""

    def __init__(self, path: Path | None) -> None:
        self.path = path
        self._file: IO[bytes] | None = None if path is None else open(path, "rb")  # noqa: SIM115
        self._fd = sys.stdin.fileno() if path is None else None
        self._buf = b""
        self.closed = False  # stdin reached its end

    def lines(self) -> list[str]:
        """The complete lines that arrived since the last call."""
        if self._file is not None:
            chunk = self._file.read()
        elif not self.closed and select.select([self._fd], [], [], 0)[0]:
            chunk = os.read(self._fd, 1 << 16)
            self.closed = chunk == b""
        else:
            chunk = b""
        if not chunk:
            return []
        self._buf += chunk
        *done, self._buf = self._buf.split(b"\n")
        return [ln.decode("utf-8", "replace").rstrip("\r") for ln in done]

    def leftover(self) -> bool:
        """A partial last line is pending (a truncated line once the stream has ended)."""
        return bool(self._buf.strip())

    def close(self) -> None:
        if self._file is not None:
            self._file.close()


@dataclass
class RowParser:
    """Rows of the contact-log CSV from its lines (the first non-comment line: the header)."""

    columns: dict[str, int] = field(default_factory=dict)
    true_poses: list[np.ndarray] = field(default_factory=list)  # per row, where logged

    def header(self, line: str) -> str | None:
        """Read the header; an error message if a required column is missing."""
        names = [h.strip().lstrip("\ufeff") for h in line.split(",")]
        self.columns = {n: i for i, n in enumerate(names)}
        missing = [c for c in REQUIRED_COLUMNS if c not in self.columns]
        return f"header: missing columns {', '.join(missing)}" if missing else None

    def sample(self, line: str) -> Sample | None:
        """The line's sample; None if it does not parse (wrong count, a word for a number)."""
        cells = line.split(",")
        if len(cells) < len(self.columns):
            return None
        col = self.columns
        try:
            v = {c: _number(cells[col[c]]) for c in REQUIRED_COLUMNS}
            on = not any(math.isnan(v[c]) and cells[col[c]].strip().lower() in ("", "nan")
                         for c in CONTACT_COLUMNS)
            if IN_CONTACT_COLUMN in col:
                on = _FLAGS[cells[col[IN_CONTACT_COLUMN]].strip().lower()]
            if TRUTH_COLUMNS[0] in col:
                self.true_poses.append(np.array([_number(cells[col[c]]) for c in TRUTH_COLUMNS]))
        except (ValueError, KeyError):
            return None
        return Sample(v["t"], np.array([v["probe_x"], v["probe_y"]]),
                      np.array([v["contact_x"], v["contact_y"]]),
                      np.array([v["normal_x"], v["normal_y"]]), on)


def _number(cell: str) -> float:
    s = cell.strip()
    return float("nan") if s == "" else float(s)


@dataclass
class Stop:
    """Set by SIGINT / SIGTERM while following."""

    signum: int | None = None


def follow(tracker: Tracker, source: LineSource, idle_s: float, stall_s: float,
           observe: Callable[[Replay, int], None] | None = None,
           on_update: Callable[[UpdateRow], None] | None = None,
           poll_s: float = POLL_S) -> tuple[Replay, RowParser, str | None]:
    """Follow ``source`` until a signal, ``idle_s`` without a new row, or the end of stdin
    (module docstring); returns the updates, the parser (its true poses) and a header error
    (None: fine)."""
    stop = Stop()
    old = {s: signal.signal(s, lambda n, f: setattr(stop, "signum", n))
           for s in (signal.SIGINT, signal.SIGTERM)}
    # the objects alive now (the imports, the tracker's functions) out of the collector's
    # reach: a full collection over them paused an update by 10-16 ms
    gc.collect()
    gc.freeze()
    try:
        return _loop(tracker, source, idle_s, stall_s, observe, on_update, poll_s, stop)
    finally:
        gc.unfreeze()
        for s, h in old.items():
            signal.signal(s, h)


def _loop(tracker: Tracker, source: LineSource, idle_s: float, stall_s: float,
          observe: Callable[[Replay, int], None] | None,
          on_update: Callable[[UpdateRow], None] | None, poll_s: float,
          stop: Stop) -> tuple[Replay, RowParser, str | None]:
    parser, faults = RowParser(), tracker.faults
    rep = Replay(realtime=True)
    start = last_row = time.perf_counter()
    taken, t_first, t_last = 0, None, None
    waiting: list[str] = []  # lines read ahead (while deciding on the band), read at ``since``
    since = 0.0
    busy_until = 0.0  # when the last solve (and band) ended
    while stop.signum is None:
        lines = waiting + source.lines()
        now = since if waiting else time.perf_counter()
        waiting = []
        if not lines:
            if now - last_row > idle_s or source.closed:
                break
            time.sleep(poll_s)
            continue
        # a stall: the source gave nothing for stall_s while the tracker waited for it (its
        # own busy time is none: rows written meanwhile are read as soon as it is free)
        waited = now - max(last_row, busy_until)
        if waited > stall_s and taken:
            faults.stalls += 1
            faults.longest_stall_s = max(faults.longest_stall_s, waited)
        last_row = now
        pending = 0
        for line in lines:
            if not line.strip() or line.lstrip().startswith("#"):
                continue
            if not parser.columns:
                err = parser.header(line)
                if err:
                    return rep, parser, err
                continue
            s = parser.sample(line)
            if s is None:
                faults.bad_lines += 1
                continue
            taken += 1
            if math.isfinite(s.t):
                t_first = s.t if t_first is None else t_first
                t_last = s.t
            pending += tracker.add(s)
        if pending:
            state = tracker.solve(now, t_last)
            done = time.perf_counter()
            rep.compute_s += done - now
            if state.solved:  # one row an update (the first knot has none)
                rep.updates.append(UpdateRow(
                    state.t, state.knot, state.latency_ms, 1e3 * (done - now), state,
                    time.time(), knots_solved=min(pending, len(tracker.knots) - 1)))
                if observe is not None:
                    observe(rep, taken)
                if on_update is not None:
                    on_update(rep.updates[-1])
            # the band of this estimate, unless the next knot's rows are already there: it
            # never keeps a knot waiting that could be solved
            since = time.perf_counter()
            waiting = source.lines()
            if len(waiting) < tracker.subsample:
                t_band = time.perf_counter()
                tracker.refresh_band()
                rep.compute_s += time.perf_counter() - t_band
            busy_until = time.perf_counter()
    if source.leftover():
        faults.truncated_lines += 1
    source.close()
    rep.wall_s = time.perf_counter() - start
    if t_first is not None:
        rep.duration_s = float(t_last - t_first) * tracker.problem.online.time_unit_s
    return rep, parser, None
