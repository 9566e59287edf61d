"""What the pipeline says about an estimate beside the numbers: poses the data do not pin
down, estimated physics far from its prior (tactile_nlp.estimate.pipeline)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from tactile_nlp.config.problem import load_problem
from tactile_nlp.estimate.diagnostics import physics_record, physics_warnings, unpinned_knots
from tactile_nlp.estimate.pipeline import inert_setting_warnings
from tactile_nlp.model.mechanics import limit_surface_c
from tactile_nlp.nlp.formulation import TactileData, build
from tactile_nlp.nlp.layout import Structure


def _data(normals: np.ndarray, cut: tuple[int, ...] = ()) -> TactileData:
    t = len(normals)
    return TactileData(knots=np.arange(t), contact=np.zeros((t, 2)), normal=normals,
                       steps=np.zeros((t - 1, 1, 6)),
                       motion_intervals=tuple(i for i in range(t - 1) if i not in cut),
                       cut_intervals=cut)


def test_a_run_of_contacts_on_one_edge_is_not_pinned_down():
    bottom, right = np.tile([0.0, -1.0], (20, 1)), np.tile([1.0, 0.0], (20, 1))
    poses = np.zeros((40, 3))
    assert unpinned_knots(_data(np.vstack([bottom, right])), poses) == []
    # cut after knot 29: knots 30-39 see the right edge only: free to slide along y
    ((a, b, u),) = unpinned_knots(_data(np.vstack([bottom, right]), cut=(29,)), poses)
    assert (a, b) == (30, 39) and abs(u[1]) == 1.0
    # the object turned by 90 deg over the run: its object-frame normals span two edges
    turned = poses.copy()
    turned[30:35, 2] = np.pi / 2
    assert unpinned_knots(_data(np.vstack([bottom, right]), cut=(29,)), turned) == []
    # a single knot between two cuts: one normal cannot fix a pose (nor can knots 0-9)
    one = unpinned_knots(_data(np.vstack([bottom, right]), cut=(9, 10)), poses)
    assert [(a, b) for a, b, _ in one] == [(0, 9), (10, 10)]


def _result(square, c: float, mu: float, structure: Structure, offset: float = 0.0,
            free_space: bool = False):
    nlp = build(structure)
    lay = nlp.layout
    lbx, ubx = np.full(lay.n_x, -np.inf), np.full(lay.n_x, np.inf)
    box = {"c": (0.5 * 38.26, 2.0 * 38.26), "mu": (0.05, 1.0), "probe_offset": (-3.0, 3.0)}
    for name in lay.globals:
        lbx[lay.global_index(name)], ubx[lay.global_index(name)] = box[name]
    data = SimpleNamespace(free_space=np.zeros((3, 8)) if free_space else None)
    return SimpleNamespace(nlp=nlp, shape=square, lbx=lbx, ubx=ubx, data=data,
                           physics={"c": c, "mu": mu, "probe_offset": offset})


def test_estimated_physics_far_from_its_prior_or_on_a_bound_is_flagged(square, square_yaml):
    problem = load_problem(square_yaml)  # priors: sd 0.2 of c / c(shape), 0.1 of mu_c
    c0 = float(limit_surface_c(square))
    free = Structure(4, 3, 1, limit_surface="free", friction="free")
    assert physics_warnings(problem, _result(square, 1.3 * c0, 0.42, free)) == []
    far = physics_warnings(problem, _result(square, 1.6 * c0, 0.61, free))
    assert len(far) == 2 and "c = 61.22 mm is 3.0 prior sd off" in far[0]
    assert "mu_c = 0.61 is 3.6 prior sd off (belief: the believed mu_c, 0.25)" in far[1]
    rec = physics_record(_result(square, 1.2 * c0, 1.0, free), 0.5)
    assert rec.at_bound == ["mu_c"] and rec.c_estimated and rec.mu_c_estimated
    assert not rec.probe_offset_estimated and rec.c_uniform_mm == c0
    (bound,) = physics_warnings(problem, _result(square, 1.2 * c0, 1.0, free))
    assert "mu_c = 1 is on its bound" in bound
    known = Structure(4, 3, 1)  # nothing estimated: nothing to flag
    assert physics_warnings(problem, _result(square, 2.0 * c0, 0.9, known)) == []


def test_a_recorded_log_without_a_model_error_level_says_its_bands_are_too_narrow(tmp_path):
    """On real pushes the robust bands held 77-81 % of knots within 2 sd (a 5 mm exit-0
    push left them for half its length) with no word: a recorded log's solve says what its
    bands leave out unless a level widens them or is switched off; a simulated one does
    not (the model is the simulator's)."""
    from pathlib import Path

    from tactile_nlp.estimate.pipeline import narrow_bands_note

    square = Path(__file__).resolve().parents[2] / "problems" / "square.yaml"
    assert narrow_bands_note(load_problem(square), None) is None  # simulated
    (tmp_path / "log.csv").write_text("t\n")  # not read: the note reads the settings only
    logged = load_problem(square, [f"data.log={tmp_path / 'log.csv'}"])
    note = narrow_bands_note(logged, None)
    assert note is not None and "--model-error" in note and "77-81 %" in note
    assert "4 % in theta" in note  # one log can be far below the pooled figures
    assert narrow_bands_note(logged, object()) is None  # a level in use
    off = load_problem(square, [f"data.log={tmp_path / 'log.csv'}",
                                "estimation.uncertainty.model_error=none"])
    assert narrow_bands_note(off, None) is None


def test_a_probe_offset_stopped_at_the_free_space_margin_is_on_a_bound(square, square_yaml):
    """The free-space term keeps the probe centre the believed radius minus the margin (0.5 mm)
    from the outline, so a push's own offset that wants to go lower stops at about -0.5 mm
    (real pushes: -0.49 to -0.56 mm): the term, not the data, decided it; said as a bound."""
    problem = load_problem(square_yaml)
    assert problem.estimation.free_space_margin_mm == 0.5
    c0 = float(limit_surface_c(square))
    free = Structure(4, 3, 1, probe_offset="free")
    pinned = _result(square, c0, 0.25, free, offset=-0.52, free_space=True)
    assert physics_record(pinned, 0.5).at_bound == ["probe_offset"]
    (warning,) = physics_warnings(problem, pinned)
    assert "probe_offset = -0.52 mm is on its bound, the free-space margin (-0.5 mm" in warning
    assert "estimation.free_space_margin_mm" in warning
    # not pinned: away from the margin, without the free-space term, or the margin not given
    assert physics_warnings(problem, _result(square, c0, 0.25, free, -0.3, True)) == []
    assert physics_warnings(problem, _result(square, c0, 0.25, free, -0.52, False)) == []
    assert physics_record(pinned, None).at_bound == []
    # a wider margin moves the pin with it
    wide = load_problem(square_yaml, ["estimation.free_space_margin_mm=1.0"])
    assert physics_warnings(wide, pinned) == []
    (w,) = physics_warnings(wide, _result(square, c0, 0.25, free, -0.97, True))
    assert "free-space margin (-1 mm" in w
    # on the variable's own bound (-3 mm): the bound's message, not the margin's
    (box,) = physics_warnings(problem, _result(square, c0, 0.25, free, -3.0, True))
    assert "probe_offset = -3 mm is on its bound (belief" in box


def test_motion_interval_factors_set_where_they_change_nothing_are_warned(square_yaml):
    probe = ["estimation.mode=P", "estimation.contacts=probe"]
    scales = ["estimation.motion_still_scale=100", "estimation.motion_accel_scale=2"]
    soft = load_problem(square_yaml, probe + scales + ["estimation.motion=soft"])
    assert inert_setting_warnings(soft) == []  # used: soft rows of contacts from the probe
    hard = inert_setting_warnings(load_problem(square_yaml, probe + scales
                                               + ["estimation.motion=hard"]))
    assert len(hard) == 2 and all("ignored" in w and "hard" in w for w in hard)
    assert "motion_still_scale = 100" in hard[1]
    fixed = inert_setting_warnings(load_problem(
        square_yaml, ["estimation.motion=soft", "estimation.motion_still_scale=100"]))
    assert len(fixed) == 1 and "motion_still_scale" in fixed[0] and "fixed" in fixed[0]
    assert inert_setting_warnings(load_problem(square_yaml)) == []  # unset: nothing to say
