"""Tests of the time-line classification (tactile_nlp.data.timeline)."""

from __future__ import annotations

import numpy as np
import pytest

from tactile_nlp.data.contact_log import ContactLog
from tactile_nlp.data.timeline import (
    IntervalKind,
    classify,
    count_periods,
    glitch_rows_text,
    nominal_period,
    normal_glitches,
    without_glitches,
)

K = IntervalKind
PERIOD = 0.01  # s, a 100 Hz rig
STEP = 0.1  # mm of probe travel per sample


def push_log(
    n: int = 200,
    absent: list[int] | tuple[int, ...] = (),
    off: list[int] | tuple[int, ...] = (),
    jitter: float = 0.0,
    seed: int = 0,
) -> ContactLog:
    """A straight push along x (probe 5 mm above the contact line y = 0, normal +y), one
    sample every PERIOD; samples ``absent`` are not logged, ``off`` are logged without
    contact; time stamps jittered uniformly by +- ``jitter`` periods."""
    rng = np.random.default_rng(seed)
    k = np.arange(n)
    x = STEP * k
    t = PERIOD * (k + rng.uniform(-jitter, jitter, n))
    on = np.ones(n, dtype=bool)
    on[list(off)] = False
    keep = np.ones(n, dtype=bool)
    keep[list(absent)] = False
    return ContactLog(
        t=t[keep],
        probe=np.column_stack([x, np.full(n, 5.0)])[keep],
        contact=np.column_stack([x, np.zeros(n)])[keep],
        normal=np.tile([0.0, 1.0], (n, 1))[keep],
        in_contact=on[keep],
    )


def kinds_of(tl) -> list[K]:
    return [s.kind for s in tl.spans]


def test_clean_log_is_all_contact() -> None:
    tl = classify(push_log())
    assert np.isclose(tl.period, PERIOD) and tl.counting == "spacing" and tl.jitter < 1e-9
    assert kinds_of(tl) == [K.CONTACT] and tl.bridged.all()
    c = tl.counts()
    assert c["contact_intervals"] == 199 and c["dropouts"] == c["losses"] == c["gaps"] == 0
    assert tl.spans[0].probe_travel_mm == pytest.approx(199 * STEP)


def test_absent_rows_dropouts_and_a_gap() -> None:
    # rows missing: 1 at 20, 5 at 50..54 (dropouts), 6 at 100..105 (a gap)
    log = push_log(absent=[20, *range(50, 55), *range(100, 106)])
    tl = classify(log)
    assert kinds_of(tl) == [K.CONTACT, K.DROPOUT, K.CONTACT, K.DROPOUT, K.CONTACT, K.GAP,
                            K.CONTACT]
    d1, d2, gap = tl.spans[1], tl.spans[3], tl.spans[5]
    assert (d1.first_row, d1.last_row, d1.periods, d1.absent_rows) == (19, 20, 2, 1)
    assert (d2.periods, d2.absent_rows, d2.rows_without_contact) == (6, 5, 0)
    assert gap.periods == 7 and gap.absent_rows == 6
    assert gap.probe_travel_mm == pytest.approx(7 * STEP)  # straight across the jump
    c = tl.counts()
    assert (c["dropouts"], c["dropout_samples"], c["gaps"], c["gap_periods"]) == (2, 6, 1, 7)
    assert c["absent_rows"] == 12 and c["rows"] == 188
    assert not tl.bridged[gap.first_row] and tl.bridged[d2.first_row]


def test_rows_without_contact_dropout_or_loss_by_length() -> None:
    log = push_log(off=[*range(30, 35), *range(80, 86)])  # 5 rows, then 6 rows
    tl = classify(log)
    assert kinds_of(tl) == [K.CONTACT, K.DROPOUT, K.CONTACT, K.LOSS, K.CONTACT]
    drop, loss = tl.spans[1], tl.spans[3]
    assert (drop.first_row, drop.last_row, drop.rows_without_contact) == (29, 35, 5)
    assert (loss.first_row, loss.last_row, loss.samples_without_contact) == (79, 86, 6)
    tl3 = classify(log, max_dropout_samples=6)
    assert kinds_of(tl3) == [K.CONTACT, K.DROPOUT, K.CONTACT, K.DROPOUT, K.CONTACT]
    tl0 = classify(push_log(absent=[40]), max_dropout_samples=0)
    assert kinds_of(tl0) == [K.CONTACT, K.GAP, K.CONTACT]


def test_absent_and_present_samples_add_up_in_one_dropout() -> None:
    log = push_log(absent=[60, 61], off=[62, 63])  # 4 samples without contact
    tl = classify(log)
    assert kinds_of(tl) == [K.CONTACT, K.DROPOUT, K.CONTACT]
    d = tl.spans[1]
    assert (d.absent_rows, d.rows_without_contact, d.samples_without_contact) == (2, 2, 4)
    assert kinds_of(classify(log, max_dropout_samples=3)) == [K.CONTACT, K.LOSS, K.CONTACT]


@pytest.mark.parametrize(("lift_mm", "kind"), [(0.5, K.DROPOUT), (1.5, K.LOSS)])
def test_probe_moving_away_makes_a_short_stretch_a_loss(lift_mm: float, kind: K) -> None:
    log = push_log(off=[70, 71])
    log.probe[71, 1] += lift_mm  # along the normal (+y): away from the object
    tl = classify(log)
    assert kinds_of(tl) == [K.CONTACT, kind, K.CONTACT]
    assert tl.spans[1].probe_retreat_mm == pytest.approx(lift_mm)
    assert kinds_of(classify(log, max_retreat_mm=2.0))[1] == K.DROPOUT
    log.probe[71, 1] -= 2 * lift_mm  # towards the object: never a loss
    assert kinds_of(classify(log, max_retreat_mm=0.0))[1] == K.DROPOUT


def test_a_jump_inside_a_loss_is_a_gap() -> None:
    # rows 100..109 without contact, and 110..129 not logged at all, then rows 130..134 off
    log = push_log(off=[*range(100, 110), *range(130, 135)], absent=list(range(110, 130)))
    tl = classify(log)
    assert kinds_of(tl) == [K.CONTACT, K.LOSS, K.GAP, K.LOSS, K.CONTACT]
    loss1, gap, loss2 = tl.spans[1:4]
    assert loss1.first_row == 99 and loss1.last_row == gap.first_row == 109
    assert gap.periods == 21 and gap.absent_rows == 20
    # a row counts in the span of the interval before it: row 110 (sample 130) in the gap's
    assert gap.rows_without_contact == 1 and loss2.rows_without_contact == 4
    c = tl.counts()
    assert c["losses"] == 2 and c["loss_samples"] == 14 and c["gaps"] == 1
    held = tl.mask(K.LOSS)
    assert held.sum() == 10 + 5 and not tl.bridged[loss1.first_row : loss2.last_row].any()


def test_log_starting_and_ending_without_contact() -> None:
    log = push_log(off=[0, 1, 2, 197, 198, 199], absent=[1])
    tl = classify(log)
    assert kinds_of(tl) == [K.OUTSIDE, K.CONTACT, K.OUTSIDE]
    assert (tl.first_contact, tl.last_contact) == (2, 195)
    first = tl.spans[0]
    assert (first.rows_without_contact, first.absent_rows, first.periods) == (2, 1, 3)
    c = tl.counts()
    assert c["rows_before_first_contact"] == 2 and c["rows_after_last_contact"] == 3
    assert c["rows_without_contact"] == 5 and not tl.bridged[:2].any()


def test_fewer_than_two_rows_in_contact_is_a_clear_error() -> None:
    with pytest.raises(ValueError, match="need at least 2 rows in contact, got 0 of 50"):
        classify(push_log(n=50, off=list(range(50))))
    with pytest.raises(ValueError, match="got 1 of 50"):
        classify(push_log(n=50, off=list(range(1, 50))))


def test_settings_are_checked() -> None:
    log = push_log(n=30)
    for kw, name in [
        ({"max_dropout_samples": -1}, "max_dropout_samples"),
        ({"max_dropout_samples": 2.5}, "max_dropout_samples"),
        ({"max_retreat_mm": float("nan")}, "max_retreat_mm"),
        ({"period": 0.0}, "period"),
        ({"counting": "guess"}, "counting"),
    ]:
        with pytest.raises(ValueError, match=name):
            classify(log, **kw)


def test_period_is_robust_to_missing_rows_and_can_be_given() -> None:
    rng = np.random.default_rng(3)
    miss = sorted(rng.choice(np.arange(1, 999), 150, replace=False).tolist())  # 15 % absent
    log = push_log(n=1000, absent=miss)
    assert nominal_period(log.t) == pytest.approx(PERIOD, rel=1e-9)
    assert classify(log).counts()["absent_rows"] == 150
    # every other sample missing: the median spacing is 2 periods unless told
    half = push_log(n=400, absent=list(range(1, 399, 2)))
    assert classify(half).counts()["absent_rows"] == 0
    tl = classify(half, period=PERIOD)
    assert tl.counts()["absent_rows"] == 199 and tl.counts()["dropouts"] == 199
    assert kinds_of(tl) == [K.DROPOUT] * 199 + [K.CONTACT]  # rows 398, 399 both logged


def test_spacing_jitter_within_a_quarter_period_is_counted_by_spacing() -> None:
    absent = [*range(300, 303), 700]
    tl = classify(push_log(n=1200, absent=absent, jitter=0.24, seed=1))
    assert tl.counting == "spacing" and 0.3 < tl.jitter <= 0.5
    assert tl.counts()["absent_rows"] == 4 and tl.counts()["dropouts"] == 2


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_stamp_jitter_of_045_period_is_counted_exactly_on_the_lattice(seed: int) -> None:
    rng = np.random.default_rng(10 + seed)
    places = np.r_[np.arange(10, 1480, 12), np.arange(1540, 2900, 12)]  # none next to the gap
    starts = rng.choice(places, 60, replace=False)
    absent = {int(s) + j for s in starts for j in range(int(rng.integers(1, 6)))}
    absent = sorted(absent | set(range(1500, 1530)))  # and a 30-sample gap
    log = push_log(n=3000, absent=absent, jitter=0.45, seed=seed)
    by_spacing, _ = count_periods(log.t, nominal_period(log.t), "spacing")
    tl = classify(log)
    assert tl.counting == "lattice" and tl.jitter > 0.5
    assert int(np.sum(tl.periods - 1)) == len(absent)
    k_true = np.setdiff1d(np.arange(3000), absent)
    np.testing.assert_array_equal(tl.periods, np.diff(k_true))
    assert np.sum(by_spacing != np.diff(k_true)) > 100  # what rounding spacings would misread
    c = tl.counts()
    assert c["gaps"] == 1 and c["gap_periods"] == 31 and c["losses"] == 0


@pytest.mark.parametrize("counting", ["auto", "spacing", "lattice"])
def test_half_period_stamp_jitter_never_makes_a_gap_or_loss(counting: str) -> None:
    log = push_log(n=3000, jitter=0.5, seed=4)  # nothing missing
    tl = classify(log, counting=counting)
    assert not tl.mask(K.GAP, K.LOSS).any() and tl.bridged.all()
    assert tl.periods.max() <= 2  # at most one sample miscounted
    if tl.counting == "lattice":  # the ambiguous stamps are few on the lattice
        assert np.sum(tl.periods != 1) < 0.06 * len(tl.periods)


def test_summary_line_names_the_counts() -> None:
    log = push_log(absent=[20, 21], off=[*range(80, 90)])
    line = classify(log).summary()
    assert line.startswith("time line: 198 rows (188 in contact), period 0.01")
    assert "1 dropouts bridged (2 samples: 2 absent, 0 rows without contact)" in line
    assert "1 losses held (10 samples)" in line and "0 gaps cut" in line


def test_a_one_row_normal_spike_is_a_glitch_and_a_gradual_turn_is_not() -> None:
    log = push_log()
    ang = np.deg2rad(np.clip(np.arange(200) - 100, 0, 90))  # rolling: 90 deg in 90 rows
    log.normal[:] = np.column_stack([-np.sin(ang), np.cos(ang)])
    assert normal_glitches(log).size == 0
    log.normal[40] = -log.normal[40]  # flipped, as the engine logs have a few
    a = np.deg2rad(60.0)  # row 150 turned 60 deg off its neighbours, which agree
    n = log.normal[150].copy()
    log.normal[150] = [np.cos(a) * n[0] - np.sin(a) * n[1], np.sin(a) * n[0] + np.cos(a) * n[1]]
    np.testing.assert_array_equal(normal_glitches(log), [40, 150])
    assert normal_glitches(log, 80.0).tolist() == [40]
    log.normal[41] = log.normal[40]  # two rows in a row: not a one-row spike
    assert normal_glitches(log).tolist() == [150]
    clean = without_glitches(log, np.array([150]))
    assert not clean.in_contact[150] and np.isnan(clean.contact[150]).all()
    assert log.in_contact[150]  # the caller's log is left alone
    assert without_glitches(log, np.array([], dtype=int)) is log
    with pytest.raises(ValueError, match="max_jump_deg"):
        normal_glitches(log, 0.0)


def test_a_glitch_read_as_without_contact_becomes_a_one_sample_dropout() -> None:
    log = push_log()
    log.normal[70] = -log.normal[70]
    tl = classify(without_glitches(log, normal_glitches(log)))
    drop = [s for s in tl.spans if s.kind == K.DROPOUT]
    assert len(drop) == 1 and (drop[0].first_row, drop[0].last_row) == (69, 71)


def test_a_glitch_row_keeps_the_logs_force_stream() -> None:
    """Reading a glitch as a row without contact dropped the force stream once: the cone
    term and the force check then saw no force on that log."""
    from dataclasses import replace

    log = push_log()
    force = -3.0 * np.nan_to_num(log.normal)
    log = replace(log, force=force)
    log.normal[70] = -log.normal[70]
    out = without_glitches(log, normal_glitches(log))
    assert out.in_contact is not None and not out.in_contact[70] and log.in_contact[70]
    assert out.force is not None and np.array_equal(out.force, force)
    assert np.array_equal(out.true_pose, log.true_pose) and np.array_equal(out.t, log.t)


def _lattice_search_per_phase(t: np.ndarray, period: float) -> tuple[float, float]:
    """The lattice search as first written (each phase divides again): the reference."""
    m = min(300, len(t))
    tt = t[:m] - t[0]
    cand = period * (1.0 + np.linspace(-0.03, 0.03, 601))
    best = (np.inf, period, 0.0)
    for phase in np.arange(32) / 32.0 - 0.5:
        k = np.rint(tt[None, :] / cand[:, None] - phase)
        bad = np.sum(np.diff(k, axis=1) != 1, axis=1)
        j = int(np.argmin(bad))
        if bad[j] < best[0]:
            best = (float(bad[j]), float(cand[j]), float(phase))
    p, t0 = best[1], float(t[0]) + best[1] * best[2]
    for _ in range(3):
        k0 = np.rint((t[:m] - t0) / p)
        p, t0 = (float(v) for v in np.polyfit(k0, t[:m], 1))
    return p, t0


@pytest.mark.parametrize("rows", [25, 120, 300, 700])
def test_the_lattice_search_is_the_per_phase_search(rows):
    # the divisions hoisted out of the phase loop: the same lattice, to the bit, on
    # jittered wall-clock stamps with missing rows
    from tactile_nlp.data.timeline import _lattice_start

    rng = np.random.default_rng(rows)
    t = 1.7665e9 + 0.004 * np.arange(rows) + rng.uniform(-0.0019, 0.0019, rows)
    t = np.delete(t, rng.choice(np.arange(1, rows), 3, replace=False))
    assert _lattice_start(t, 0.004) == _lattice_search_per_phase(t, 0.004)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_lattice_search_fed_in_pieces_is_the_one_shot_search(seed):
    # the online start feeds the search a knot's rows at a time: its counts grow with the
    # new rows only, and its result on the rows so far is the one-shot search's, to the bit
    from tactile_nlp.data.timeline import LatticeSearch, _lattice_start

    rng = np.random.default_rng(seed)
    t = 1.7665e9 + 0.004 * np.arange(330) + rng.uniform(-0.0019, 0.0019, 330)
    t = np.delete(t, rng.choice(np.arange(1, 330), 4, replace=False))
    search, done = LatticeSearch(float(t[0]), 0.004), 0
    for cut in [*np.sort(rng.choice(np.arange(20, 300), 8, replace=False)), 300]:
        search.add(t[done:cut])
        done = int(cut)
        one_shot = LatticeSearch(float(t[0]), 0.004)
        one_shot.add(t[:done])
        np.testing.assert_array_equal(search.bad, one_shot.bad)  # every candidate's count
        assert search.result() == _lattice_start(t[:done], 0.004)
    assert search.rows == 300


def test_the_lattice_search_counts_every_phase_from_its_first_row():
    # each (phase, period) count is the number of irregular intervals among the rows given,
    # computed here directly; the first batch of rows has no earlier row to join (an
    # uninitialised "previous row" once added a spurious interval to every phase but the first)
    from tactile_nlp.data.timeline import _PHASES, LatticeSearch

    rng = np.random.default_rng(5)
    t = 1.7665e9 + 0.004 * np.arange(200) + rng.uniform(-0.0019, 0.0019, 200)
    search = LatticeSearch(float(t[0]), 0.004)
    search.add(t)
    for i, phase in enumerate(_PHASES):
        k = np.rint((t - t[0])[None, :] / search.cand[:, None] - phase)
        np.testing.assert_array_equal(search.bad[i], np.count_nonzero(np.diff(k, axis=1) != 1,
                                                                      axis=1))


def _nominal_period_by_masks(t: np.ndarray) -> float:
    """nominal_period as first written (a mask and np.median each pass): the reference."""
    dt = np.diff(t)
    p = float(np.median(dt))
    for _ in range(3):
        band = dt[(dt > 0.5 * p) & (dt < 1.5 * p)]
        if band.size == 0:
            break
        p = float(np.median(band))
    return p


@pytest.mark.parametrize("seed", range(6))
def test_the_nominal_period_is_the_masked_medians(seed):
    # sorted once, each band a slice: the same period, to the bit, odd and even counts,
    # missing rows, outliers, jitter, a repeated spacing
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 400))
    t = np.cumsum(rng.choice([0.004, 0.008, 0.0041, 0.05], n, p=[0.85, 0.08, 0.05, 0.02])
                  + rng.uniform(-0.0018, 0.0018, n) * (seed % 2))
    assert nominal_period(t) == _nominal_period_by_masks(t)
    assert nominal_period(t[:2]) == _nominal_period_by_masks(t[:2])
    assert nominal_period(np.array([0.0, 1.0, 1.5, 4.0])) == _nominal_period_by_masks(
        np.array([0.0, 1.0, 1.5, 4.0]))


def test_a_loss_while_the_probe_pushes_into_the_object_is_said() -> None:
    """A loss holds the object still; where the probe moves into the object over it (a
    sensor that dropped samples while pushing) that is said; a loss where it lifts off not."""
    from tactile_nlp.data.timeline import pushed_losses

    log = push_log(off=list(range(80, 88)))  # 8 rows: a loss
    log.probe[80:88, 1] -= np.linspace(0.2, 1.6, 8)  # 1.6 mm into the object (normal +y)
    tl = classify(log)
    assert kinds_of(tl) == [K.CONTACT, K.LOSS, K.CONTACT]
    said = pushed_losses(log, tl)
    assert len(said) == 1 and "rows 79-88" in said[0] and "moves 1.6 mm into the object" in said[0]
    lifted = push_log(off=list(range(80, 88)))
    lifted.probe[80:88, 1] += 3.0  # away: an ordinary loss
    assert pushed_losses(lifted, classify(lifted)) == []
    assert pushed_losses(push_log(), classify(push_log())) == []


def test_the_glitch_line_names_its_rows_a_few_at_most() -> None:
    """The time line said "1 rows with a glitching normal" and not which row (the tracker's
    warning named it): both name the samples, the first five, then how many more."""
    assert glitch_rows_text([31]) == ("1 row with a glitching normal (sample 31, counted "
                                      "from 0 as poses.csv's sample)")
    many = glitch_rows_text(np.arange(10, 80, 10))
    assert many.startswith("7 rows with a glitching normal (samples 10, 20, 30, 40, 50 and 2 "
                           "more, counted from 0")
