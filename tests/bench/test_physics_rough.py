"""Tests of the rough physics-engine logs (benchmarks/physics_rough.py, problems/physics_rough/).

The roughening and the rim-heavy support are checked without the engine; the committed logs
are checked against the flicker events recorded beside them, through the time line.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from tactile_nlp.bench import engine_logs as physics_logs
from tactile_nlp.bench import rough_logs as physics_rough
from tactile_nlp.config.problem import load_problem
from tactile_nlp.data.contact_log import ContactLog, load_csv
from tactile_nlp.data.timeline import IntervalKind, classify
from tactile_nlp.model.mechanics import limit_surface_c

ROOT = Path(__file__).resolve().parents[2]

SHAPES = ("square", "triangle", "hexagon", "ellipse")


@pytest.mark.parametrize("shape", SHAPES)
def test_rim_feet_raise_c_and_keep_the_centre_of_pressure(shape: str) -> None:
    v = load_problem(ROOT / "problems" / f"{shape}.yaml").object.vertices()
    feet, w = physics_logs.support_feet(v, 10.0, "cells", rim_power=1.0)
    assert np.isclose(w.mean(), 1.0) and w.min() > 0
    cop = w @ feet / w.sum()
    assert np.hypot(*cop) < 0.05  # mm from the area centroid (the object frame's origin)
    c = float(w @ np.hypot(*(feet - cop).T) / w.sum())
    assert 1.10 < c / float(limit_surface_c(v)) < 1.20


def engine_like_log(n: int = 3000) -> ContactLog:
    """A probe circling a 40 mm disc at 0.06 mm a sample, t = sample index, with two
    stretches without contact (as physics_logs.simulate(all_rows=True) gives)."""
    ang = 0.06 * np.arange(n) / 45.0
    normal = np.column_stack([np.cos(ang), np.sin(ang)])
    on = np.ones(n, dtype=bool)
    on[[700, 701, 1800]] = False
    return ContactLog(np.arange(n, dtype=float), 45.0 * normal, 40.0 * normal, normal,
                      np.zeros((n, 3)), in_contact=on)


def test_flicker_events_sit_inside_contact_and_cover_the_fraction() -> None:
    log = engine_like_log()
    events = physics_rough.flicker_events(log.in_contact, np.random.default_rng(1), 3.0)
    covered = sum(length for _, length, _ in events)
    assert 88 <= covered <= 94  # 3 % of 3,000, the last event may overshoot by up to 4
    assert {how for *_, how in events} == {"absent", "no_contact"}
    assert {length for _, length, _ in events} <= {1, 2, 3, 4, 5}
    hit = np.zeros(len(log), dtype=int)
    for s, length, _ in events:
        assert log.in_contact[s - 2 : s + length + 2].all()
        hit[s - 1 : s + length + 1] += 1
    assert hit.max() == 1  # no two events touch: each has a contact sample on either side


def test_roughen_is_read_back_by_the_time_line() -> None:
    log = engine_like_log()
    rough, stats = physics_rough.roughen(log, np.random.default_rng(2), period=0.01,
                                         flicker_pct=3.0, jitter=0.45)
    assert stats["rows"] == len(rough) == len(log) - stats["absent_rows"]
    assert stats["rows_without_contact"] == stats["flicker_rows_without_contact"] + 3
    assert np.all(np.diff(rough.t) > 0) and stats["jitter_max_periods"] <= 0.45
    tl = classify(rough)
    c = tl.counts()
    assert tl.counting == "lattice" and c["absent_rows"] == stats["absent_rows"]
    assert c["dropouts"] == stats["flicker_events"] + 2  # and the two engine stretches
    assert c["dropout_samples"] == stats["flicker_samples"] + 3
    assert c["losses"] == c["gaps"] == 0


@pytest.mark.parametrize("shape", SHAPES)
def test_committed_rough_log_matches_its_record(shape: str) -> None:
    meta = json.loads((ROOT / "problems" / "physics_rough" / f"{shape}.json").read_text())
    pb = load_problem(ROOT / "problems" / f"physics_rough_{shape}.yaml")
    log = load_csv(pb.log_path())
    rec = meta["log"]
    assert len(log) == rec["rows"] and rec["samples"] == physics_rough.SAMPLES
    assert meta["engine"]["speed_mm_s"] == physics_rough.SPEED_MM_S
    assert int(np.sum(~log.in_contact)) == rec["rows_without_contact"]
    assert 0.02 <= rec["flicker_samples"] / rec["samples"] <= 0.04
    assert pb.object.pressure_c_scale == pytest.approx(meta["support"]["c_scale"], abs=1e-4)
    assert 1.10 < meta["support"]["c_scale"] < 1.20
    assert pb.estimation.subsample == round(rec["rows"] / 400)
    tl = classify(log)
    c = tl.counts()
    assert c["absent_rows"] == rec["absent_rows"] and c["gaps"] == c["losses"] == 0
    # the engine lost contact only during the approach, before the first contact
    assert c["rows_before_first_contact"] == rec["engine_samples_without_contact"]
    # every flicker event, absent rows or rows without contact, is one dropout, found exactly
    sample = np.rint(log.t / rec["period_s"]).astype(int)  # stamps jittered by < 0.5 period
    drops = {(int(sample[s.first_row]) + 1, s.samples_without_contact)
             for s in tl.spans if s.kind == IntervalKind.DROPOUT}
    assert drops == {(s, length) for s, length, _ in meta["flicker_events"]}
    assert np.isclose(log.t[-1] - log.t[0], rec["period_s"] * (rec["samples"] - 1),
                      atol=rec["period_s"])


@pytest.mark.slow
def test_engine_logs_every_sample_with_rim_feet() -> None:
    pytest.importorskip("mujoco")
    from dataclasses import replace

    eng = replace(physics_logs.Engine(), speed_mm_s=6.0, rim_power=1.0)
    log, info = physics_logs.simulate(ROOT / "problems" / "square.yaml", 30, eng,
                                      step_mm=0.12, all_rows=True, samples_per_step=2)
    np.testing.assert_array_equal(log.t, np.arange(60))
    assert len(info["probe_force"]) == len(info["gap_mm"]) == 60
    assert 1.10 < info["c_support_mm"] / info["c_uniform_mm"] < 1.20
    assert np.all(np.isfinite(log.probe)) and log.true_pose is not None


def test_a_variant_source_changes_only_the_start_and_the_push_angle(tmp_path: Path) -> None:
    """More engine logs of one object (--start, --push-angle): the variant's source YAML
    differs from the shape's in those two keys only, and is named after them."""
    name, src = physics_logs.variant_source("hexagon", "upper-right", 15.0, tmp_path)
    assert name == "hexagon_ur15" and src == tmp_path / "sources" / "hexagon_ur15.yaml"
    base = load_problem(ROOT / "problems" / "hexagon.yaml")
    var = load_problem(src)
    assert var.data.simulate.start == "upper-right" and var.data.simulate.push_angle_deg == 15
    assert np.allclose(var.object.vertices(), base.object.vertices())
    assert var.data.simulate.steps == base.data.simulate.steps
    assert physics_logs.variant_source("square", None, 12.5, tmp_path)[0] == "square_12.5"
