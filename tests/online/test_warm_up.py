"""The tracker builds and evaluates its functions before the first row (``Tracker.warm_up``)
so that no update pays a first call, and this changes no estimate; ``--follow`` freezes
the objects alive at its start out of the garbage collector's full collections."""

from __future__ import annotations

import gc

import numpy as np
import pytest

from tactile_nlp.config.problem import load_problem
from tactile_nlp.estimate.pipeline import load_data
from tactile_nlp.nlp.functions import prediction_function
from tactile_nlp.online.follow import LineSource, follow
from tactile_nlp.online.replay import replay
from tactile_nlp.online.tracker import Tracker
from tactile_nlp.online.window_solvers import Buffered


@pytest.fixture(scope="module")
def mode_p(square_yaml, tiny_overrides):
    """The tiny square in mode P from its true first pose, and its log."""
    log, truth, _ = load_data(load_problem(square_yaml, tiny_overrides))
    pose = [float(v) for v in truth.poses[0]]
    problem = load_problem(square_yaml, tiny_overrides + [
        "estimation.mode=P", f"estimation.initial_guess.pose={pose}"])
    return problem, log


def test_the_functions_are_built_before_the_first_row(mode_p):
    problem, log = mode_p
    prediction_function.cache_clear()
    tracker = Tracker(problem, window_knots=10)
    w = tracker._window(0)[0]
    assert isinstance(tracker._shift_functions[id(w)], Buffered)  # not at the first shift
    assert isinstance(tracker._band_functions[id(w)], Buffered)
    built, cached = tracker.build_s, prediction_function.cache_info().currsize
    rep = replay(tracker, log)
    # every knot past the window (shifts, the held pose leaving, bands): nothing built in
    # an update of this clean log
    assert len(rep.updates) > 2 * tracker.W
    assert tracker.build_s == built
    assert prediction_function.cache_info().currsize == cached
    assert len(tracker._windows) == 1


@pytest.mark.parametrize("mode", ["P", "PS"])
def test_warming_up_changes_no_estimate(mode_p, square_yaml, tiny_overrides, monkeypatch,
                                        mode):
    problem, log = mode_p
    if mode == "PS":
        problem = load_problem(square_yaml, tiny_overrides)
    warm = Tracker(problem, window_knots=10)
    a = replay(warm, log)
    monkeypatch.setattr(Tracker, "warm_up", lambda self: None)
    prediction_function.cache_clear()
    cold = Tracker(problem, window_knots=10)
    b = replay(cold, log)
    assert len(a.updates) == len(b.updates) > 20
    np.testing.assert_allclose(warm.knot_poses(), cold.knot_poses(), rtol=0, atol=1e-9)
    for u, v in zip(a.updates, b.updates):
        np.testing.assert_allclose(u.state.shape, v.state.shape, rtol=0, atol=1e-9)
        np.testing.assert_allclose(u.state.pose, v.state.pose, rtol=0, atol=1e-9)


def test_follow_freezes_the_collector_while_it_runs(mode_p, tmp_path):
    from tactile_nlp.data.contact_log import save_csv

    problem, log = mode_p
    src = tmp_path / "log.csv"
    save_csv(log, src)
    frozen: list[int] = []
    before = gc.get_freeze_count()
    rep, _, err = follow(Tracker(problem, window_knots=10), LineSource(src), idle_s=0.05,
                         stall_s=1.0, on_update=lambda u: frozen.append(gc.get_freeze_count()))
    assert err is None and rep.updates
    assert min(frozen) > before  # the objects alive at the start were frozen
    assert gc.get_freeze_count() == before  # and released at the end
