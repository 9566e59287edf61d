"""The time line of a contact log: what happened between each pair of consecutive rows.

A real rig samples the probe at a fixed rate and reports a contact only when it detects one;
rows may also be missing altogether (a jump in ``t``). Each raw interval (row i -> row i+1)
gets one kind, from the number of nominal sample periods it spans and the contact flags:

- ``CONTACT``: both rows in contact, one period apart.
- ``DROPOUT``: inside a push, a few samples without contact, absent (a jump in t) or present
  with ``in_contact`` False, between two rows in contact: at most ``max_dropout_samples``
  samples in all, and no row of it has the probe more than ``max_retreat_mm`` away from the
  object along the last contact normal. Bridged with the motion model over the probe's
  displacement, as if the contact had been seen (``formulation.prepare_data``).
- ``LOSS``: the probe left and came back: rows without contact for longer than a dropout, or
  the probe moved away by more than ``max_retreat_mm``. Nothing pushes: the object holds
  still across it (quasi-static).
- ``GAP``: inside such a stretch, an interval with no rows at all and more than
  ``max_dropout_samples`` samples missing: the motion is unknown; a weak prior (the object
  moved no more than the probe travelled: the ``gap`` term) is all that is left.
- ``OUTSIDE``: before the first or after the last row in contact: nothing is known about the
  object there.

Counting periods: the nominal period is the median spacing, refined as the median of the
spacings within half a period of it (robust to missing rows and outliers; pass ``period`` for
a log with more missing rows than present ones). ``spacing`` counting rounds each spacing to
whole periods: exact while every spacing is within half a period of a whole number, e.g.
time-stamp jitter of up to +-1/4 period. Stamps jittered by up to +-1/2 period make spacings
of up to 2 periods with no sample missing, which rounding reads as a missing sample; the
``lattice`` counting fits a sample lattice t = t0 + k P (a coarse search on the first rows, then
a phase-locked pass refitting t0 and P on the last rows) and gives each row the nearest free
lattice index: exact for stamp jitter below about +-0.45 period; at +-0.5 some samples are
ambiguous in principle (two rows half a period early and late look like one missing sample).
``auto`` (default) counts by spacing when every spacing is within 1/4 period of a whole
number, else keeps whichever counting finds fewer irregular intervals (a clock whose rate
drifts faster than the lattice follows falls back to spacing). Neither can make jitter look
like a loss or a gap: at most one sample is miscounted.

Sensing glitches: :func:`normal_glitches` finds rows in contact whose normal turns by more
than ``max_jump_deg`` (default 45 deg) away from both neighbouring contacts and back, while the
neighbours agree: a flipped or spurious normal (the physics-engine logs have a few, their
contact placed up to 10 mm off the object), not a motion: a probe rolling around a vertex
turns the normal by a few degrees a sample. :func:`without_glitches` makes them rows without
contact, which the time line then bridges as dropouts.

Units: ``t`` in any unit (the period is in it too), positions in mm.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from enum import IntEnum

import numpy as np

from tactile_nlp.data.contact_log import ContactLog

DEFAULT_MAX_DROPOUT_SAMPLES = 5  # samples without contact a dropout may span
DEFAULT_MAX_RETREAT_MM = 1.0  # probe motion away from the object that makes a loss, mm
DEFAULT_MAX_NORMAL_JUMP_DEG = 45.0  # a normal that jumps further from both neighbours: glitch
COUNTINGS = ("auto", "spacing", "lattice")
_SPACING_CLEAR = 0.25  # auto: spacings this close (periods) to whole numbers are unambiguous
_LATTICE_MIN_ROWS = 20  # below this, counting is by spacing
_LATTICE_FIRST_ROWS = 300  # rows of the lattice search


class IntervalKind(IntEnum):
    """What happened between two consecutive rows (see the module docstring)."""

    CONTACT = 0
    DROPOUT = 1
    LOSS = 2
    GAP = 3
    OUTSIDE = 4


@dataclass(frozen=True)
class Span:
    """A run of raw intervals of one kind, rows ``first_row`` to ``last_row`` (a non-contact
    stretch between two contacts is one span, or, when a gap cuts it, several)."""

    kind: IntervalKind
    first_row: int
    last_row: int
    t_start: float
    t_end: float
    periods: int  # nominal sample periods from first_row to last_row
    rows_without_contact: int  # rows in (first_row, last_row] without contact (row 0 counts)
    absent_rows: int  # samples with no row at all
    probe_travel_mm: float  # probe path through the span's rows (straight across absent ones)
    probe_retreat_mm: float  # largest probe motion away from the object along the last
    # contact normal over the span's rows without contact (0: none, or no normal known)

    @property
    def samples_without_contact(self) -> int:
        """Samples of the span with no contact seen: absent rows plus rows without contact."""
        return self.absent_rows + self.rows_without_contact


@dataclass(frozen=True)
class Timeline:
    """Kinds of the raw intervals of a log and the spans they form."""

    kinds: np.ndarray  # (R-1,) IntervalKind values (int8), interval i = row i -> row i+1
    periods: np.ndarray  # (R-1,) nominal sample periods per interval (1: no sample missing)
    period: float  # nominal sample period (least squares over the counted samples), unit of t
    counting: str  # spacing | lattice: how the periods were counted
    jitter: float  # largest |spacing / period - periods| over the intervals, in periods
    spans: tuple[Span, ...]
    first_contact: int  # first row in contact
    last_contact: int  # last row in contact
    rows_in_contact: int
    max_dropout_samples: int
    max_retreat_mm: float

    @property
    def n_rows(self) -> int:
        return int(len(self.kinds) + 1)

    def mask(self, *kinds: IntervalKind) -> np.ndarray:
        """(R-1,) True for the intervals of any of ``kinds``."""
        return np.isin(self.kinds, [int(k) for k in kinds])

    @property
    def bridged(self) -> np.ndarray:
        """Intervals whose motion follows the probe's displacement (contact or dropout)."""
        return self.mask(IntervalKind.CONTACT, IntervalKind.DROPOUT)

    def counts(self) -> dict[str, int]:
        """Counts of rows, spans and samples per kind (JSON-friendly)."""

        def spans_of(kind: IntervalKind) -> list[Span]:
            return [s for s in self.spans if s.kind == kind]

        drop, loss, gap = (spans_of(k) for k in (IntervalKind.DROPOUT, IntervalKind.LOSS,
                                                 IntervalKind.GAP))
        absent = int(np.sum(self.periods - 1))
        return {
            "rows": self.n_rows,
            "rows_in_contact": self.rows_in_contact,
            "rows_without_contact": self.n_rows - self.rows_in_contact,
            "absent_rows": absent,
            "contact_intervals": int(np.sum(self.kinds == IntervalKind.CONTACT)),
            "dropouts": len(drop),
            "dropout_samples": sum(s.samples_without_contact for s in drop),
            "losses": len(loss),
            "loss_samples": sum(s.samples_without_contact for s in loss),
            "gaps": len(gap),
            "gap_periods": sum(s.periods for s in gap),
            "rows_before_first_contact": self.first_contact,
            "rows_after_last_contact": self.n_rows - 1 - self.last_contact,
        }

    def summary(self) -> str:
        """One human-readable line: rows, period, jitter and what was bridged, held or cut."""
        c = self.counts()
        drop = [s for s in self.spans if s.kind == IntervalKind.DROPOUT]
        d_abs = sum(s.absent_rows for s in drop)
        how = "a fitted sample lattice" if self.counting == "lattice" else "rounding spacings"
        return (
            f"time line: {c['rows']:,} rows ({c['rows_in_contact']:,} in contact), period "
            f"{self.period:.6g} (spacings within {self.jitter:.2f} periods of whole; counted "
            f"by {how}); {c['contact_intervals']:,} contact intervals; {c['dropouts']} "
            f"dropouts bridged ({c['dropout_samples']} samples: {d_abs} absent, "
            f"{c['dropout_samples'] - d_abs} rows without contact); {c['losses']} losses held "
            f"({c['loss_samples']} samples); {c['gaps']} gaps cut ({c['gap_periods']} periods); "
            f"{c['rows_before_first_contact']} rows before the first contact, "
            f"{c['rows_after_last_contact']} after the last"
        )


def normal_glitches(log: ContactLog, max_jump_deg: float = DEFAULT_MAX_NORMAL_JUMP_DEG
                    ) -> np.ndarray:
    """Rows in contact whose normal is more than ``max_jump_deg`` from the normals of both
    neighbouring rows in contact, which agree with each other within it (a one-row spike)."""
    if not 0 < max_jump_deg <= 180:
        raise ValueError(f"max_jump_deg: expected a number in (0, 180], got {max_jump_deg!r}")
    assert log.in_contact is not None
    rows = np.flatnonzero(log.in_contact)
    if len(rows) < 3 or max_jump_deg >= 180:
        return np.zeros(0, dtype=int)
    n = log.normal[rows]
    cos_max = np.cos(np.deg2rad(max_jump_deg))

    def cos(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return np.einsum("ij,ij->i", a, b)

    spike = ((cos(n[1:-1], n[:-2]) < cos_max) & (cos(n[1:-1], n[2:]) < cos_max)
             & (cos(n[:-2], n[2:]) >= cos_max))
    return rows[1:-1][spike]


GLITCH_ROWS_SHOWN = 5  # a line names this many glitching rows, then "and K more"


def glitch_rows_text(rows: np.ndarray | list[int]) -> str:
    """"1 row with a glitching normal (sample 31, counted from 0 as poses.csv's sample)":
    the rows :func:`normal_glitches` found, the first few named."""
    rows = [int(r) for r in rows]
    shown = ", ".join(str(r) for r in rows[:GLITCH_ROWS_SHOWN]) + (
        f" and {len(rows) - GLITCH_ROWS_SHOWN} more" if len(rows) > GLITCH_ROWS_SHOWN else "")
    one = len(rows) == 1
    return (f"{len(rows)} row{'' if one else 's'} with a glitching normal (sample"
            f"{'' if one else 's'} {shown}, counted from 0 as poses.csv's sample)")


def without_glitches(log: ContactLog, rows: np.ndarray) -> ContactLog:
    """The log with ``rows`` made rows without contact (a copy; the log itself if none), its
    other columns kept (the force stream too: the cone term and the force check read it)."""
    if len(rows) == 0:
        return log
    assert log.in_contact is not None
    on = log.in_contact.copy()
    on[rows] = False
    return replace(log, in_contact=on)


def nominal_period(t: np.ndarray) -> float:
    """The sample period: the median spacing, refined as the median of the spacings within
    half a period of it (missing rows and outliers do not pull it)."""
    dt = np.diff(np.asarray(t, dtype=float))
    if dt.size == 0:
        raise ValueError("nominal_period: need at least 2 time stamps")
    if not np.isfinite(dt).all():
        p = float(np.median(dt))
        for _ in range(3):
            band = dt[(dt > 0.5 * p) & (dt < 1.5 * p)]
            if band.size == 0:
                break
            p = float(np.median(band))
        return p
    # sorted once: each band is a slice and its median the middle (the stream computes
    # this at every knot of its first 1,000 rows; the same value as np.median, to the bit)
    s = np.sort(dt)
    p = _sorted_median(s)
    for _ in range(3):
        lo, hi = np.searchsorted(s, 0.5 * p, "right"), np.searchsorted(s, 1.5 * p, "left")
        if hi <= lo:
            break
        p = _sorted_median(s[lo:hi])
    return p


def _sorted_median(s: np.ndarray) -> float:
    """np.median of a sorted, non-empty array."""
    m = len(s) // 2
    return float(s[m]) if len(s) % 2 else float((s[m - 1] + s[m]) / 2.0)


_PHASES = np.arange(32) / 32.0 - 0.5  # the lattice search's phases (periods)
_PERIOD_STEPS = np.linspace(-0.03, 0.03, 601)  # and its periods, relative to the nominal


class LatticeSearch:
    """The lattice search of :func:`_lattice_start`, fed the rows in order: the irregular
    intervals of every candidate (period, phase) are counted on the new rows only and added
    to the counts so far (each interval adds 0 or 1), so :meth:`result` on the first m rows
    is the one-shot search's on them, to the bit, and a stream that searches again at every
    knot of its first rows (:mod:`tactile_nlp.online.stream`) pays for each row once.

    ``t0``: the first row's stamp (k = 0 there); ``period``: the centre of the candidate
    periods (+-3 %, steps of 1e-4)."""

    def __init__(self, t0: float, period: float) -> None:
        self.t0, self.period = float(t0), float(period)
        self.cand = self.period * (1.0 + _PERIOD_STEPS)
        self.bad = np.zeros((len(_PHASES), len(self.cand)), dtype=np.int64)
        self._k_last: np.ndarray | None = None  # (phases, candidates): the last row's k
        self._t: list[np.ndarray] = []
        self.rows = 0

    def add(self, t: np.ndarray) -> None:
        """Take the next rows' stamps (after those taken so far)."""
        t = np.asarray(t, dtype=float)
        if t.size == 0:
            return
        q = (t - self.t0)[None, :] / self.cand[:, None]  # once, not per phase
        k = np.empty((len(self.cand), t.size + 1))
        first = self._k_last is None  # no earlier row: the first interval is inside t
        if first:
            self._k_last = np.empty((len(_PHASES), len(self.cand)))
        for i, phase in enumerate(_PHASES):
            np.rint(np.subtract(q, phase, out=k[:, 1:]), out=k[:, 1:])
            if first:
                seg = k[:, 1:]
            else:
                k[:, 0] = self._k_last[i]
                seg = k
            self.bad[i] += np.count_nonzero(seg[:, 1:] - seg[:, :-1] != 1, axis=1)
            self._k_last[i] = k[:, -1]
        self._t.append(t)
        self.rows += t.size

    def result(self) -> tuple[float, float]:
        """(P, t0) of the lattice with the fewest irregular intervals on the rows so far
        (the first phase, then the first period, among equals), refined by least squares."""
        best = (np.inf, self.period, 0.0)
        for i, phase in enumerate(_PHASES):
            j = int(np.argmin(self.bad[i]))
            if self.bad[i, j] < best[0]:
                best = (float(self.bad[i, j]), float(self.cand[j]), float(phase))
        t = np.concatenate(self._t) if len(self._t) > 1 else self._t[0]
        self._t = [t]
        p, t0 = best[1], self.t0 + best[1] * best[2]
        for _ in range(3):
            k0 = np.rint((t - t0) / p)
            p, t0 = (float(v) for v in np.polyfit(k0, t, 1))
        return p, t0


def _lattice_start(t: np.ndarray, period: float) -> tuple[float, float]:
    """(P, t0) of the sample lattice t = t0 + k P on the first rows: a coarse search over P
    (+-3 %, steps of 1e-4) and the phase (1/32 period) keeps the lattice with the fewest
    irregular intervals, refined by least squares (:class:`LatticeSearch` in one go)."""
    search = LatticeSearch(float(t[0]), period)
    search.add(t[:min(_LATTICE_FIRST_ROWS, len(t))])
    return search.result()


def _lattice_indices(t: np.ndarray, period: float) -> np.ndarray:
    """Lattice index k of every row (t ~ t0 + k P, k strictly increasing).

    After :func:`_lattice_start`, each row takes the nearest lattice index after its
    predecessor's; where two rows want the same index, the pair with the smaller summed
    distance to the lattice moves (the earlier row down one, if free, or the later one up).
    t0 and P are refitted by least squares on the last 2,000 rows every 25 rows (a slowly
    drifting clock)."""
    n, m = len(t), min(_LATTICE_FIRST_ROWS, len(t))
    p, t0 = _lattice_start(t, period)
    k = np.empty(n, dtype=np.int64)
    for i in range(n):
        if i >= m and i % 25 == 0:
            lo = max(0, i - 2000)
            p, t0 = (float(v) for v in np.polyfit(k[lo:i], t[lo:i], 1))
        u = (t[i] - t0) / p
        ki = int(np.rint(u))
        if i and ki <= k[i - 1]:
            prev = int(k[i - 1])
            u_prev = (t[i - 1] - t0) / p
            free = i == 1 or prev - 1 > k[i - 2]
            down = abs(u_prev - (prev - 1)) + abs(u - prev)
            if free and down < abs(u_prev - prev) + abs(u - (prev + 1)):
                k[i - 1], ki = prev - 1, prev
            else:
                ki = prev + 1
        k[i] = ki
    return k


def count_periods(t: np.ndarray, period: float, counting: str = "auto") -> tuple[np.ndarray, str]:
    """(nominal periods of each interval, >= 1; the counting used: spacing | lattice)."""
    if counting not in COUNTINGS:
        raise ValueError(f"counting: expected one of {', '.join(COUNTINGS)}, got {counting!r}")
    ratio = np.diff(t) / period
    by_spacing = np.maximum(1, np.rint(ratio)).astype(np.int64)
    clear = bool(np.all(np.abs(ratio - by_spacing) <= _SPACING_CLEAR))
    if counting == "spacing" or len(t) < _LATTICE_MIN_ROWS or (counting == "auto" and clear):
        return by_spacing, "spacing"
    by_lattice = np.diff(_lattice_indices(t, period))
    if counting == "lattice" or np.sum(by_lattice != 1) < np.sum(by_spacing != 1):
        return by_lattice, "lattice"
    return by_spacing, "spacing"


def _check_settings(max_dropout_samples: int, max_retreat_mm: float,
                    period: float | None) -> None:
    if isinstance(max_dropout_samples, bool) or not isinstance(
        max_dropout_samples, (int, np.integer)
    ) or max_dropout_samples < 0:
        raise ValueError(
            f"max_dropout_samples: expected an integer >= 0, got {max_dropout_samples!r}"
        )
    if not max_retreat_mm >= 0:  # also refuses NaN
        raise ValueError(f"max_retreat_mm: expected a number >= 0, got {max_retreat_mm!r}")
    if period is not None and not (np.isfinite(period) and period > 0):
        raise ValueError(f"period: expected a finite number > 0, got {period!r}")


def _retreat(log: ContactLog, ref: int, rows: np.ndarray) -> float:
    """Largest motion of the probe away from the object over ``rows``, along the normal of
    the contact row ``ref``, from the probe there, mm (0 for no rows or motion towards it)."""
    if ref < 0 or rows.size == 0:
        return 0.0
    d = (log.probe[rows] - log.probe[ref]) @ log.normal[ref]
    return max(0.0, float(np.max(d)))


PUSHED_LOSS_MM = 0.5  # probe motion into a held object that is said, mm


def pushed_losses(log: ContactLog, timeline: Timeline) -> list[str]:
    """Warnings for the losses (held: the object still) over which the probe moved into the
    object, along the last contact's normal, by more than PUSHED_LOSS_MM: a sensor that
    dropped samples while the probe kept pushing, which the hold models as no push (a
    still object cannot let the probe that far in)."""
    on = log.in_contact
    if on is None:
        return []
    contact_rows = np.flatnonzero(on)
    out = []
    for sp in timeline.spans:
        if sp.kind != IntervalKind.LOSS:
            continue
        j = int(np.searchsorted(contact_rows, sp.first_row, side="right")) - 1
        rows = np.arange(sp.first_row + 1, sp.last_row + 1)
        if j < 0 or rows.size == 0:
            continue
        ref = int(contact_rows[j])
        into = -float(np.min((log.probe[rows] - log.probe[ref]) @ log.normal[ref]))
        if into > PUSHED_LOSS_MM:
            out.append(f"a contact loss at rows {sp.first_row}-{sp.last_row} (t {sp.t_start:g} "
                       f"to {sp.t_end:g}, {sp.rows_without_contact} rows without contact) is "
                       f"held (the object still) while the probe moves {into:.3g} mm into the "
                       "object along the last contact's normal: a sensor that dropped samples "
                       "while the probe kept pushing? The hold models no push there "
                       "(estimation.time_line.max_dropout_samples bridges a longer dropout)")
    return out


def _classify_intervals(
    log: ContactLog, periods: np.ndarray, max_dropout: int, max_retreat: float
) -> np.ndarray:
    """(R-1,) kinds, by the rules of the module docstring."""
    on = log.in_contact
    assert on is not None
    rows = np.flatnonzero(on)
    kinds = np.full(len(log) - 1, IntervalKind.OUTSIDE, dtype=np.int8)
    kinds[rows[0] : rows[-1]] = IntervalKind.CONTACT
    k = np.concatenate([[0], np.cumsum(periods)])
    a_all, b_all = rows[:-1], rows[1:]
    odd = (b_all - a_all > 1) | (periods[a_all] > 1)  # stretches that are not plain contact
    for a, b in zip(a_all[odd].tolist(), b_all[odd].tolist()):
        missing = int(k[b] - k[a]) - 1
        if missing <= max_dropout and _retreat(log, a, np.arange(a + 1, b)) <= max_retreat:
            kinds[a:b] = IntervalKind.DROPOUT
        else:
            long_jump = periods[a:b] - 1 > max_dropout
            kinds[a:b] = np.where(long_jump, IntervalKind.GAP, IntervalKind.LOSS)
    return kinds


def _spans(log: ContactLog, kinds: np.ndarray, periods: np.ndarray) -> tuple[Span, ...]:
    """Runs of equal kind; a non-contact stretch ends at every row in contact."""
    on = log.in_contact
    assert on is not None
    step = np.hypot(*np.diff(log.probe, axis=0).T)
    # a run breaks where the kind changes or, between non-contact intervals, at a contact row
    brk = (kinds[1:] != kinds[:-1]) | ((kinds[1:] != IntervalKind.CONTACT) & on[1:-1])
    starts = np.concatenate([[0], np.flatnonzero(brk) + 1])
    ends = np.concatenate([starts[1:], [len(kinds)]])  # interval ranges [start, end)
    contact_rows = np.flatnonzero(on)
    spans = []
    for s, e in zip(starts.tolist(), ends.tolist()):
        kind = IntervalKind(int(kinds[s]))
        off_rows = int(np.sum(~on[s + 1 : e + 1])) + (int(not on[0]) if s == 0 else 0)
        j = int(np.searchsorted(contact_rows, s, side="right")) - 1  # last contact <= s
        ref = int(contact_rows[j]) if j >= 0 else -1
        retreat = _retreat(log, ref, np.flatnonzero(~on[s : e + 1]) + s)
        spans.append(Span(
            kind=kind, first_row=s, last_row=e, t_start=float(log.t[s]), t_end=float(log.t[e]),
            periods=int(periods[s:e].sum()), rows_without_contact=off_rows,
            absent_rows=int(np.sum(periods[s:e] - 1)),
            probe_travel_mm=float(step[s:e].sum()), probe_retreat_mm=retreat,
        ))
    return tuple(spans)


def classify(
    log: ContactLog,
    *,
    max_dropout_samples: int = DEFAULT_MAX_DROPOUT_SAMPLES,
    max_retreat_mm: float = DEFAULT_MAX_RETREAT_MM,
    period: float | None = None,
    counting: str = "auto",
    periods: np.ndarray | None = None,
) -> Timeline:
    """The time line of ``log``: the kind of each raw interval and the spans they form.

    ``max_dropout_samples`` (default 5): samples without contact (absent or present) that a
    dropout may span; ``max_retreat_mm`` (default 1.0 mm): probe motion away from the object
    during rows without contact that makes a stretch a loss however short; ``period``: the
    nominal sample period (default: from the time stamps, :func:`nominal_period`);
    ``counting``: auto | spacing | lattice (module docstring); ``periods``: the sample
    periods of each interval counted elsewhere (the tracker's stream counting,
    :mod:`tactile_nlp.online.stream`), used as given with ``period``. Raises ValueError for a log
    with fewer than 2 rows in contact or bad settings.
    """
    _check_settings(max_dropout_samples, max_retreat_mm, period)
    on = log.in_contact
    assert on is not None
    n_on = int(on.sum())
    if len(log) < 2 or n_on < 2:
        raise ValueError(
            f"time line: need at least 2 rows in contact, got {n_on} of {len(log)} rows"
        )
    p = nominal_period(log.t) if period is None else float(period)
    if periods is None:
        periods, used = count_periods(log.t, p, counting)
        k = np.concatenate([[0], np.cumsum(periods)])
        p = float(np.polyfit(k, log.t, 1)[0])  # the mean period of the counted samples
    else:
        periods, used = np.asarray(periods, dtype=np.int64), counting
        if periods.shape != (len(log) - 1,) or np.any(periods < 1):
            raise ValueError(f"periods: expected {len(log) - 1} counts >= 1")
    kinds = _classify_intervals(log, periods, int(max_dropout_samples), float(max_retreat_mm))
    rows = np.flatnonzero(on)
    return Timeline(
        kinds=kinds,
        periods=periods,
        period=p,
        counting=used,
        jitter=float(np.max(np.abs(np.diff(log.t) / p - periods))),
        spans=_spans(log, kinds, periods),
        first_contact=int(rows[0]),
        last_contact=int(rows[-1]),
        rows_in_contact=n_on,
        max_dropout_samples=int(max_dropout_samples),
        max_retreat_mm=float(max_retreat_mm),
    )
