"""The tracker's side of the time line: log rows arriving one at a time become knots and
the raw steps between them, as the batch makes them (:mod:`tactile_nlp.data.timeline`,
:func:`tactile_nlp.nlp.formulation.prepare_data`).

:class:`KnotStream` takes every row (with or without contact), refuses what cannot be a
sample (counted in :class:`StreamFaults`: a time stamp equal to or before the last one, a
non-finite time or probe, a contact row with a non-finite contact or normal), and, once
``subsample`` more rows in contact have come, classifies the rows since the last knot with
the batch's own :func:`~tactile_nlp.data.timeline.classify` and prepares their raw steps with the
batch's :func:`~tactile_nlp.nlp.formulation.prepare_data`: dropouts bridged, losses held (no
steps: the object still), gaps cut, rows without contact kept as probe motion. A knot
interval therefore has as many raw steps as the samples it spans push, not ``subsample``.

Counting the samples between rows needs the sample period and, for jittered stamps, a
lattice; both are fitted online (:class:`StreamCounter`): the period is the batch's
:func:`~tactile_nlp.data.timeline.nominal_period` of the rows so far, frozen after
``PERIOD_ROWS`` rows; ``spacing`` counting rounds each spacing to whole periods (the
batch's when stamps jitter by less than 1/4 period: then both give the same knots and
steps); ``lattice`` fits t = t0 + k P on the rows so far (the batch's start search, searched again
at every knot of the first 300 rows: :class:`~tactile_nlp.data.timeline.LatticeSearch`,
whose counts grow by each knot's rows, the candidate periods centred on the mean spacing
where the search began until that moves by 0.5 %) and refits it on the last 2,000 rows
every 25 rows, each row taking the nearest free lattice
index; ``auto`` counts by spacing until a spacing is further than 0.45 period from a whole
number, then by the lattice fitted to the rows counted so far. Rows already counted are
never recounted, so on heavily jittered logs an online count can differ from the batch's
(which sees the whole log) by a sample here and there.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np

from tactile_nlp.data.contact_log import ContactLog
from tactile_nlp.data.timeline import LatticeSearch, classify, nominal_period
from tactile_nlp.nlp.formulation import prepare_data

PERIOD_ROWS = 1000  # rows after which the sample period is frozen
LATTICE_ROWS = 300  # rows the lattice search reads (the batch's); until then searched again
# auto: a spacing further than this (periods) from a whole number switches to the lattice
# (rounding is exact up to 0.5; the batch's auto looks at 0.25 over the whole log, and with
# stamps jittered by up to +-0.2 period it keeps spacing: so does this)
_CLEAR = 0.45
_REFIT_EVERY, _REFIT_ROWS = 25, 2000  # the lattice: refitted every 25 rows on the last 2,000
_MIN_FIT_ROWS = 100  # rows before the first refit
_MAX_DRIFT = 0.01  # before the lattice settles, a refit moving its period further is not used
_SEARCH_RANGE = 0.03  # the lattice search's range about the mean spacing (the batch's)
# the search's candidate periods stay centred where it began (its counts grow with the new
# rows) until the mean spacing has moved further than this from that centre
_REANCHOR = 0.005
NORMAL_TOL = 1e-3  # a contact row's |normal| must be within this of 1


@dataclass
class StreamFaults:
    """What the stream did wrong, as counted by the tracker (and the ``--follow`` reader)."""

    duplicates: int = 0  # rows with the time stamp of the last row taken (dropped)
    out_of_order: int = 0  # rows stamped before the last row taken (dropped)
    nan_rows: int = 0  # rows with a non-finite t or probe, or in contact with a non-finite or
    # non-unit contact / normal (dropped: read as absent samples)
    bad_lines: int = 0  # lines of a followed file that do not parse (dropped)
    truncated_lines: int = 0  # a last line without its end when the stream ended (dropped)
    stalls: int = 0  # followed source: waits for a new row longer than the stall time
    longest_stall_s: float = 0.0  # the longest such wait, s
    absent_samples: int = 0  # samples with no row at all (missing rows), by the time line
    missing_bursts: int = 0  # runs of consecutive missing samples (a single one counts)
    longest_burst: int = 0  # the longest such run, samples
    dropouts: int = 0  # bridged by the motion model
    losses: int = 0  # the object held still
    gaps: int = 0  # intervals cut (only the weak gap prior)
    rows_without_contact: int = 0  # rows taken without contact (after the first contact)


@dataclass
class KnotInterval:
    """A completed knot and the knot interval that ends at it."""

    row: int  # index of the knot's row among the rows given to the stream
    t: float
    contact: np.ndarray  # (2,)
    normal: np.ndarray  # (2,)
    steps: np.ndarray | None = None  # (m, 6) raw steps from the last knot (None: first knot)
    motion: bool = True  # the interval has a motion relation (False: a gap cuts it)
    travel: float = 0.0  # the probe's travel over the interval, mm (the gap prior's bound)


class StreamCounter:
    """Sample periods between consecutive rows, counted online (module docstring)."""

    def __init__(self, counting: str = "auto", period: float | None = None) -> None:
        self.counting = counting
        self.period = period
        self._frozen = period is not None
        self._first: list[float] = []  # the first rows' stamps (the period, the lattice start)
        self.mode = "lattice" if counting == "lattice" else "spacing"
        self._hist: deque[tuple[int, float]] = deque(maxlen=_REFIT_ROWS)
        self._lattice: tuple[float, float] | None = None  # (P, t0)
        self._settled = False  # the lattice was searched on LATTICE_ROWS rows
        self._search: LatticeSearch | None = None  # its counts so far (grown, not redone)
        self._since_fit = 0

    def observe(self, t: float) -> None:
        """A row was taken (its stamp feeds the period until it is frozen)."""
        if not self._frozen:
            self._first.append(t)
            if len(self._first) >= PERIOD_ROWS:
                self.period = nominal_period(np.array(self._first))
                self._frozen = True

    def counts(self, t: np.ndarray) -> np.ndarray:
        """Periods of the intervals between the rows ``t`` (t[0]: the last row counted, or
        the first row of the stream)."""
        if not self._frozen:
            self.period = nominal_period(np.array(self._first))
        if not self._hist:
            self._hist.append((0, float(t[0])))
        if self.mode == "lattice" and not self._settled:  # search again on more rows
            self._start_lattice()
        out = np.empty(len(t) - 1, dtype=np.int64)
        for i in range(1, len(t)):
            k_prev, t_prev = self._hist[-1]
            k = self._next(float(t[i]), k_prev, t_prev, movable=i >= 2)
            if self._hist[-2][0] != k_prev:  # the previous row moved down one (this piece's)
                out[i - 2] -= 1
                k_prev -= 1
            out[i - 1] = k - k_prev
        return out

    def _next(self, t: float, k_prev: int, t_prev: float, movable: bool) -> int:
        """The index of the row at ``t``; appends it to the history. A lattice collision
        is resolved as the batch does (the earlier row down one, if free and ``movable``)."""
        p = float(self.period)
        if self.mode == "spacing":
            r = (t - t_prev) / p
            c = max(1, int(np.rint(r)))
            if self.counting == "auto" and abs(r - c) > _CLEAR:
                self.mode = "lattice"
                self._start_lattice()
            else:
                self._hist.append((k_prev + c, t))
                return k_prev + c
        if self._lattice is None:
            self._start_lattice()
        pl, t0 = self._lattice
        u = (t - t0) / pl
        k = int(np.rint(u))
        if k <= k_prev:
            u_prev = (t_prev - t0) / pl
            free = movable and (len(self._hist) < 2 or k_prev - 1 > self._hist[-2][0])
            down = abs(u_prev - (k_prev - 1)) + abs(u - k_prev)
            if free and down < abs(u_prev - k_prev) + abs(u - (k_prev + 1)):
                self._hist[-1] = (k_prev - 1, t_prev)
                k = k_prev
            else:
                k = k_prev + 1
        self._hist.append((k, t))
        self._since_fit += 1
        if self._since_fit >= _REFIT_EVERY:
            self._fit()
        return k

    def _start_lattice(self) -> None:
        """The lattice on the first rows (k = 0 at the stream's first row): the batch's
        search (:class:`~tactile_nlp.data.timeline.LatticeSearch`, fed the rows since the
        last search) on the first LATTICE_ROWS rows; on fewer, where its refit leaves the
        search's range, the mean spacing at the phase with the fewest irregular intervals
        (few rows make the refit unstable)."""
        first = np.array(self._first[:LATTICE_ROWS])
        self._settled = len(first) >= LATTICE_ROWS
        if len(first) >= 20:
            # the mean spacing: jittered stamps bias the median, a few missing rows (< 3 %,
            # inside the search's range) bias this less
            p0 = float(first[-1] - first[0]) / (len(first) - 1)
            search = self._search
            if search is None or abs(p0 / search.period - 1.0) > _REANCHOR:
                search = self._search = LatticeSearch(float(first[0]), p0)
            search.add(first[search.rows:])  # the rows since the last search only
            p, t0 = search.result()
            if not self._settled and abs(p / p0 - 1.0) > _SEARCH_RANGE:
                tt = first - first[0]
                phases = np.arange(32) / 32.0 - 0.5
                bad = [np.sum(np.diff(np.rint(tt / p0 - ph)) != 1) for ph in phases]
                p, t0 = p0, float(first[0]) + p0 * float(phases[int(np.argmin(bad))])
        else:
            p, t0 = float(self.period), self._hist[0][1]
        self.period = p  # the lattice's period from now on (the drift guard's reference)
        self._frozen = self._frozen or self._settled
        # the last row counted keeps its index: the lattice moves by whole periods to it;
        # the rows counted so far, on it, are the refits' history (a long baseline)
        k_last, t_last = self._hist[-1]
        t0 += p * (int(np.rint((t_last - t0) / p)) - k_last)
        self._lattice = (p, t0)
        seen = np.array([v for v in self._first if v < t_last])
        k = np.rint((seen - t0) / p).astype(np.int64)
        k = np.minimum(k, k_last - len(k) + np.arange(len(k)))  # all before k_last
        self._hist = deque([*zip(k.tolist(), seen.tolist()), (k_last, t_last)],
                           maxlen=_REFIT_ROWS)
        self._since_fit = 0

    def _fit(self) -> None:
        """Refit (P, t0) by least squares on the last rows (a slowly drifting clock), kept
        only while P stays within ``_MAX_DRIFT`` of the nominal period."""
        if len(self._hist) >= _MIN_FIT_ROWS:
            k, t = (np.array(v, dtype=float) for v in zip(*self._hist))
            p, t0 = np.polyfit(k, t, 1)
            if self._settled or abs(p / float(self.period) - 1.0) <= _MAX_DRIFT:
                self._lattice = (float(p), float(t0))
        self._since_fit = 0


@dataclass
class _Row:
    t: float
    probe: np.ndarray
    contact: np.ndarray
    normal: np.ndarray
    on: bool


@dataclass
class KnotStream:
    """Rows in, knots and their intervals out (module docstring)."""

    subsample: int
    prediction: str = "integrated"
    max_dropout_samples: int = 5
    max_retreat_mm: float = 1.0
    counting: str = "auto"
    probe_radius: float | None = None  # contacts re-derived as probe - r n (the batch's too)
    period: float | None = None
    faults: StreamFaults = field(default_factory=StreamFaults)

    def __post_init__(self) -> None:
        self.counter = StreamCounter(self.counting, self.period)
        self.rows_given = 0  # every row offered (the row index of the next one)
        self._pending: list[_Row] = []  # rows since the last knot (the knot's row first)
        self._on_since_knot = 0
        self._last_t: float | None = None
        self.history: list[tuple[int, _Row]] = []  # rows since the start (start-up batch)
        self.keep_history = True
        self.n_knots = 0

    def pending_rows(self) -> list[_Row]:
        """The rows since the newest knot (its own row first)."""
        return list(self._pending)

    def push(self, t: float, probe: np.ndarray, contact: np.ndarray, normal: np.ndarray,
             on: bool = True) -> KnotInterval | None:
        """Take one row; the knot it completes, if any."""
        index = self.rows_given
        self.rows_given += 1
        row = self._checked(t, probe, contact, normal, bool(on))
        if row is None:
            return None
        if not self._pending and not row.on:
            return None  # before the first contact: nothing is known of the object
        self._last_t = row.t
        self.counter.observe(row.t)
        if self.keep_history:
            self.history.append((index, row))
        if not self._pending:
            self._pending = [row]
            self.n_knots = 1
            return KnotInterval(index, row.t, row.contact, row.normal)
        self._pending.append(row)
        if not row.on:
            self.faults.rows_without_contact += 1
            return None
        self._on_since_knot += 1
        if self._on_since_knot < self.subsample:
            return None
        out = self._interval(index)
        self._pending = [row]
        self._on_since_knot = 0
        self.n_knots += 1
        return out

    def _checked(self, t: float, probe: np.ndarray, contact: np.ndarray,
                 normal: np.ndarray, on: bool) -> _Row | None:
        """The row, or None when it cannot be a sample (counted)."""
        f = self.faults
        try:
            t = float(t)
            probe = np.asarray(probe, dtype=float).reshape(2)
            contact = np.asarray(contact, dtype=float).reshape(2)
            normal = np.asarray(normal, dtype=float).reshape(2)
        except (TypeError, ValueError):
            f.nan_rows += 1
            return None
        if not np.isfinite(t) or not np.isfinite(probe).all():
            f.nan_rows += 1
            return None
        if self._last_t is not None and t <= self._last_t:
            if t == self._last_t:
                f.duplicates += 1
            else:
                f.out_of_order += 1
            return None
        if on:
            if self.probe_radius is not None:
                contact = probe - self.probe_radius * normal
            if not (np.isfinite(contact).all() and np.isfinite(normal).all()
                    and abs(np.hypot(*normal) - 1.0) <= NORMAL_TOL):
                f.nan_rows += 1
                return None
        else:
            contact = normal = np.full(2, np.nan)
        return _Row(t, probe, contact, normal, on)

    def _interval(self, index: int) -> KnotInterval:
        rows = self._pending
        log = ContactLog(t=np.array([r.t for r in rows]), probe=np.array([r.probe for r in rows]),
                         contact=np.array([r.contact for r in rows]),
                         normal=np.array([r.normal for r in rows]),
                         in_contact=np.array([r.on for r in rows]))
        periods = self.counter.counts(log.t)
        tl = classify(log, max_dropout_samples=self.max_dropout_samples,
                      max_retreat_mm=self.max_retreat_mm, period=float(self.counter.period),
                      counting=self.counter.mode, periods=periods)
        data = prepare_data(log, self.subsample, self.prediction, tl)
        self._count(tl.counts(), periods)
        last = rows[-1]  # steps: every raw step that pushes (one padding row if none)
        return KnotInterval(index, last.t, last.contact, last.normal, data.steps[0].copy(),
                            0 in data.motion_intervals, float(data.travel[0]))

    def _count(self, c: dict[str, int], periods: np.ndarray) -> None:
        f = self.faults
        f.absent_samples += c["absent_rows"]
        f.dropouts += c["dropouts"]
        f.losses += c["losses"]
        f.gaps += c["gaps"]
        missing = periods[periods > 1] - 1
        f.missing_bursts += len(missing)
        if len(missing):
            f.longest_burst = max(f.longest_burst, int(missing.max()))

