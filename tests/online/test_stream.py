"""The tracker's time line (tactile_nlp.online.stream) against the batch's: on a log with a dropout
(absent rows and rows without contact), a loss (the probe backs off), a gap and jittered
stamps, the stream makes the batch's knots, raw steps and cut intervals; faults in the
stream are dropped and counted, never raised."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from tactile_nlp.config.problem import load_problem
from tactile_nlp.data.contact_log import ContactLog
from tactile_nlp.estimate.pipeline import load_data, time_line_of
from tactile_nlp.nlp.formulation import prepare_data
from tactile_nlp.online.stream import KnotStream, StreamCounter
from tactile_nlp.online.tracker import Sample, Tracker

PAD = np.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0])  # a padding step (no probe displacement)


def doctored(log: ContactLog, jitter: float = 0.2, seed: int = 3) -> ContactLog:
    """The log with rows 30-32 absent (a dropout), rows 80-81 without contact (a dropout of
    present rows), rows 150-160 without contact and the probe 3 mm back (a loss), rows
    300-320 absent (a gap), rows 5 and 6 before any contact, and its stamps jittered by up
    to +-``jitter`` periods."""
    n = len(log)
    rng = np.random.default_rng(seed)
    t = log.t + rng.uniform(-jitter, jitter, n) * float(np.median(np.diff(log.t)))
    on = np.ones(n, dtype=bool)
    on[[0, 1, 80, 81]] = False
    on[150:161] = False
    probe = log.probe.copy()
    probe[150:161] += 3.0 * log.normal[149]
    contact, normal = log.contact.copy(), log.normal.copy()
    contact[~on] = normal[~on] = np.nan
    keep = np.ones(n, dtype=bool)
    keep[30:33] = keep[300:321] = False
    return ContactLog(t[keep], probe[keep], contact[keep], normal[keep],
                      None if log.true_pose is None else log.true_pose[keep], in_contact=on[keep])


@pytest.fixture(scope="module")
def square_log(square_yaml, tiny_overrides):
    problem = load_problem(square_yaml, tiny_overrides)
    log, _, _ = load_data(problem)
    return problem, doctored(log)


def trimmed(steps: np.ndarray) -> np.ndarray:
    """The steps without trailing padding rows."""
    n = len(steps)
    while n and np.array_equal(steps[n - 1], PAD):
        n -= 1
    return steps[:n]


def stream_knots(problem, log: ContactLog) -> tuple[list, KnotStream]:
    est = problem.estimation
    tl = est.time_line
    s = KnotStream(est.subsample, est.prediction, tl.max_dropout_samples, tl.max_retreat_mm,
                   tl.counting)
    out = []
    for i in range(len(log)):
        iv = s.push(log.t[i], log.probe[i], log.contact[i], log.normal[i],
                    bool(log.in_contact[i]))
        if iv is not None:
            out.append(iv)
    return out, s


def test_the_stream_makes_the_batch_knots_and_steps(square_log):
    problem, log = square_log
    tl = time_line_of(problem, log)
    c = tl.counts()
    assert tl.counting == "spacing"  # jitter of +-0.2 period: both count by spacing
    assert c["dropouts"] >= 2 and c["losses"] == 1 and c["gaps"] == 1
    est = problem.estimation
    data = prepare_data(log, est.subsample, est.prediction, tl)
    knots, stream = stream_knots(problem, log)
    assert [k.row for k in knots] == data.knots.tolist()
    assert len(data.cut_intervals) == 1
    for j, k in enumerate(knots[1:]):
        np.testing.assert_allclose(trimmed(k.steps), trimmed(data.steps[j]), atol=1e-12)
        assert k.motion == (j in data.motion_intervals)
    for j in data.cut_intervals:  # the gap prior's bound (probe travel) on the cut interval
        assert knots[j + 1].travel == pytest.approx(data.travel[j], rel=0.05)
    f = stream.faults
    assert (f.dropouts, f.losses, f.gaps) == (c["dropouts"], c["losses"], c["gaps"])
    assert f.absent_samples == c["absent_rows"] == 24
    assert f.missing_bursts == 2 and f.longest_burst == 21


def test_the_tracker_reads_the_log_as_the_batch(square_log):
    """Tracker.add (no solve) on the doctored log: the batch's knot rows and raw steps."""
    problem, log = square_log
    est = problem.estimation
    data = prepare_data(log, est.subsample, est.prediction, time_line_of(problem, log))
    tracker = Tracker(problem)
    for i in range(len(log)):
        tracker.add(Sample(log.t[i], log.probe[i], log.contact[i], log.normal[i],
                           bool(log.in_contact[i])))
    np.testing.assert_array_equal(tracker.knot_rows(), data.knots)
    for j, st in enumerate(tracker.knots.steps):
        np.testing.assert_allclose(trimmed(st), trimmed(data.steps[j]), atol=1e-12)
    assert [j for j, a in enumerate(tracker.knots.active) if not a] == list(data.cut_intervals)
    # the window's parameters carry every raw step of an interval (a dropout adds some)
    w = tracker._window(0)[0]
    assert w.structure.steps_per_interval >= max(len(trimmed(s)) for s in data.steps)


def test_heavier_jitter_is_counted_on_a_lattice():
    """Stamps jittered by +-0.45 period: the online lattice counts no missing sample where
    none is missing (rounding spacings would find many; on the rough engine logs the online
    count differs from the batch's in 0-3 of 17,000 intervals, all in the first 300)."""
    rng = np.random.default_rng(0)
    k = np.arange(3000)
    t = 0.02 * (k + rng.uniform(-0.45, 0.45, len(k)))
    c = StreamCounter("auto")
    counts = []
    for i in range(0, 2955, 44):  # knot pieces of 44 intervals, as the tracker counts them
        for v in t[i + (i > 0) : i + 45]:
            c.observe(v)
        counts.append(c.counts(t[i : i + 45]))
    counts = np.concatenate(counts)
    assert c.mode == "lattice"
    assert np.sum(counts[300:] != 1) == 0  # once the lattice is searched on 300 rows
    assert np.sum(counts != 1) <= 3  # before, a few samples may be miscounted


@pytest.mark.parametrize("fault", ["duplicate", "out_of_order", "nan", "bad_normal"])
def test_stream_faults_are_dropped_and_counted(square_log, fault):
    problem, log = square_log
    est = problem.estimation
    rows = [(log.t[i], log.probe[i], log.contact[i], log.normal[i], bool(log.in_contact[i]))
            for i in range(len(log))]
    clean, _ = stream_knots(problem, log)
    bad = list(rows)
    i = 40
    t, p, c, n, on = rows[i]
    extra = {"duplicate": (t, p, c, n, on), "out_of_order": (t - 5.0, p, c, n, on),
             "nan": (t + 1e-3, p, np.array([np.nan, 1.0]), n, True),
             "bad_normal": (t + 1e-3, p, c, 2 * n, True)}[fault]
    bad.insert(i + 1, extra)
    tl = est.time_line
    s = KnotStream(est.subsample, est.prediction, tl.max_dropout_samples, tl.max_retreat_mm,
                   tl.counting)
    got = [iv for r in bad if (iv := s.push(*r)) is not None]
    assert len(got) == len(clean)
    assert [g.row for g in got] == [k.row + (k.row > i) for k in clean]  # one row more
    for a, b in zip(got[1:], clean[1:]):
        np.testing.assert_allclose(a.steps, b.steps, atol=1e-12)
    f = s.faults
    field = {"duplicate": "duplicates", "out_of_order": "out_of_order", "nan": "nan_rows",
             "bad_normal": "nan_rows"}[fault]
    assert getattr(f, field) == 1
    assert f.duplicates + f.out_of_order + f.nan_rows == 1
    assert replace(f, **{field: 0}).absent_samples == f.absent_samples


def test_with_heavier_jitter_the_stream_makes_the_batch_knots(square_yaml, tiny_overrides):
    """Stamps jittered by up to +-0.45 period (both count on a lattice): the batch's knot
    rows; the raw steps of a few intervals may differ by a sample (the online count cannot
    see the rows after it, the batch's lattice is fitted on the whole log)."""
    problem = load_problem(square_yaml, tiny_overrides)
    log, _, _ = load_data(problem)
    log = doctored(log, jitter=0.45, seed=1)
    tl = time_line_of(problem, log)
    assert tl.counting == "lattice"
    est = problem.estimation
    data = prepare_data(log, est.subsample, est.prediction, tl)
    knots, stream = stream_knots(problem, log)
    assert stream.counter.mode == "lattice"
    assert [k.row for k in knots] == data.knots.tolist()
    differ = [j for j in range(len(knots) - 1)
              if trimmed(knots[j + 1].steps).shape != trimmed(data.steps[j]).shape
              or not np.allclose(trimmed(knots[j + 1].steps), trimmed(data.steps[j]),
                                 atol=1e-12)]
    assert len(differ) <= 0.1 * (len(knots) - 1), differ
