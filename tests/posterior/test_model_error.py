"""A rig's model-error level: its fit recovers a known level, its inflation by hand, the
profile's field."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from tactile_nlp.config.physics_profile import (
    ModelErrorLevel,
    PhysicsProfile,
    ProfileError,
    load_profile,
    save_profile,
)
from tactile_nlp.posterior.model_error import fit_level, inflate_pose_cov, integrated_time


def _logs(k: np.ndarray, s: np.ndarray, n_logs: int = 12, T: int = 300, seed: int = 0,
          g: np.ndarray | None = None) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Logs whose errors are N(0, k^2 v + s^2 + g^2 f) with v growing along each log (a
    chain), f the knot's fraction of the log."""
    rng = np.random.default_rng(seed)
    g = np.zeros(3) if g is None else g
    errs, vars_ = [], []
    f = np.linspace(0.0, 1.0, T)[:, None]
    for i in range(n_logs):
        v = np.outer(np.linspace(0.0, 1.0, T) ** 2 * (0.5 + i / n_logs), [1.0, 2.0, 1e-4])
        sd = np.sqrt(k ** 2 * v + np.where(v > 0, s ** 2 + g ** 2 * f, 0.0))
        errs.append(rng.standard_normal((T, 3)) * sd)
        vars_.append(v)
    return errs, vars_


def test_the_fit_recovers_a_known_scale_floor_and_growth() -> None:
    k, s = np.array([3.0, 1.5, 6.0]), np.array([0.8, 0.0, 0.02])
    lev = fit_level(*_logs(k, s))
    assert lev.scale == pytest.approx(k, rel=0.1)
    assert lev.floor[0] == pytest.approx(0.8, rel=0.25)
    assert lev.floor[2] == pytest.approx(0.02, rel=0.25)
    assert lev.floor[1] < 0.3 and max(lev.growth) < 0.3  # none given: at most small ones
    assert lev.logs == 12 and all(t < 1.5 for t in lev.correlation_knots)  # white errors
    grow = fit_level(*_logs(np.ones(3), np.zeros(3), seed=4, g=np.array([2.0, 0.0, 0.05])))
    assert grow.growth[0] == pytest.approx(2.0, rel=0.2)
    assert grow.growth[2] == pytest.approx(0.05, rel=0.2)
    assert grow.scale[:2] == pytest.approx(np.ones(2), rel=0.1)  # theta's v is too small
    # beside g^2 f to tell k apart


def test_the_fit_of_right_bands_is_about_one_and_the_reference_is_taken_out() -> None:
    lev = fit_level(*_logs(np.ones(3), np.zeros(3), seed=1))
    assert lev.scale == pytest.approx(np.ones(3), rel=0.08)
    # a reference error of 0.3 mm in x: with it folded in, the band needs no floor for it
    errs, vars_ = _logs(np.ones(3), np.zeros(3), seed=2)
    errs = [e + np.r_[0.3, 0, 0] * np.random.default_rng(i).standard_normal((len(e), 1))
            for i, e in enumerate(errs)]
    with_ref = fit_level(errs, vars_, (0.3, 0.0, 0.0))
    without = fit_level(errs, vars_)
    assert without.floor[0] == pytest.approx(0.3, rel=0.25)
    assert with_ref.floor[0] < 0.1


def test_inflation_by_hand_keeps_a_held_pose_exact() -> None:
    cov = np.zeros((2, 3, 3))
    cov[1] = [[4.0, 1.0, 0.0], [1.0, 9.0, 0.0], [0.0, 0.0, 1e-4]]
    lev = ModelErrorLevel(scale=(2.0, 1.0, 3.0), floor=(1.0, 0.0, 0.01))
    out = inflate_pose_cov(cov, lev)
    assert np.all(out[0] == 0)  # the held first pose
    assert out[1] == pytest.approx(np.array([[17.0, 2.0, 0.0], [2.0, 9.0, 0.0],
                                             [0.0, 0.0, 9e-4 + 1e-4]]))


def test_the_integrated_time_of_an_ar1() -> None:
    rng = np.random.default_rng(3)
    phi, z = 0.8, np.zeros(20000)
    e = rng.standard_normal(len(z))
    for t in range(1, len(z)):
        z[t] = phi * z[t - 1] + e[t]
    assert integrated_time(z) == pytest.approx((1 + phi) / (1 - phi), rel=0.15)
    assert integrated_time(rng.standard_normal(5000)) == pytest.approx(1.0, abs=0.1)


def test_a_level_only_profile_round_trips_and_leaves_the_physics(tmp_path: Path) -> None:
    lev = ModelErrorLevel(scale=(2.0, 1.5, 3.0), floor=(0.1, 0.2, math.radians(0.3)), logs=4)
    save_profile(PhysicsProfile(physics=False, model_error=lev), tmp_path / "p.yaml")
    back = load_profile(tmp_path / "p.yaml")
    assert not back.physics and back.model_error is not None
    assert back.model_error.scale == pytest.approx(lev.scale)
    assert back.model_error.floor == pytest.approx(lev.floor)
    text = (tmp_path / "p.yaml").read_text()
    assert "c_scale" not in text
    (tmp_path / "bad.yaml").write_text(text.replace("theta: 3.0", "theta: -1"))
    with pytest.raises(ProfileError, match=r"bad.yaml: 'model_error.scale.theta'"):
        load_profile(tmp_path / "bad.yaml")
    (tmp_path / "empty.yaml").write_text(
        "profile: tactile-nlp physics profile\nversion: 1\nphysics: not calibrated\n")
    with pytest.raises(ProfileError, match="holds nothing"):
        load_profile(tmp_path / "empty.yaml")


def test_what_the_bands_do_not_cover_by_hand() -> None:
    """The corners' bias (0.2 x the contacts' noise std) and the rotation bias it carries
    through c: a 100 mm square, 1 mm noise, a turn of 2 rad."""
    from tactile_nlp.base.record import Uncertainty
    from tactile_nlp.posterior.uncertainty import not_covered

    sq = np.array([[-50.0, -50.0], [50.0, -50.0], [50.0, 50.0], [-50.0, 50.0]])
    rec = Uncertainty(method="nullspace", variance_factor=1.0, residual_std={"D": 1.0},
                      residual_std_source={}, propagated_noise={}, shape_cov=[],
                      shape_normal_std=[0.1] * 4, poses_std=[], globals_std={},
                      stationarity_sigma=None, time_s=0.0)
    poses = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 2.0]])
    text = not_covered(rec, sq, poses, rig_level=False)
    rel = 0.2 / np.sqrt(2) * 400 / (2 * 100 ** 2)  # sqrt(2) d / side, d = 0.2 mm
    assert len(text) == 2 and "0.2 mm outside" in text[0]
    assert f"{100 * rel:.2g} % smaller" in text[0]
    assert f"{np.rad2deg(rel * 2.0):.2g} deg" in text[0]
    assert not_covered(rec, sq, poses, rig_level=True) == []  # a rig's level carries both
    rec.shape_normal_std = [0.0] * 4  # a known outline (mode P): neither applies
    assert not_covered(rec, sq, poses, rig_level=False) == []


def test_the_corner_bias_needs_corners_and_is_material_only_beside_a_narrow_band() -> None:
    """No corner entry for a smooth outline (an ellipse's 16 control points turn by at most
    about 35 deg); on the square it is "not in the bands" at 2 or more of the corners'
    band sd, "small beside the bands" at a fifth of it (the noiseless main job's case)."""
    from tactile_nlp.base.record import Uncertainty
    from tactile_nlp.posterior.uncertainty import corner_turns, not_covered

    sq = np.array([[-50.0, -50.0], [50.0, -50.0], [50.0, 50.0], [-50.0, 50.0]])
    ang = np.linspace(0, 2 * np.pi, 16, endpoint=False)
    ell = np.column_stack([60 * np.cos(ang), 40 * np.sin(ang)])
    assert np.allclose(corner_turns(sq), 90.0) and corner_turns(ell).max() < 40.0

    def rec(sd: float, n: int) -> Uncertainty:
        return Uncertainty(method="nullspace", variance_factor=1.0, residual_std={"D": 1.0},
                           residual_std_source={}, propagated_noise={}, shape_cov=[],
                           shape_normal_std=[sd] * n, poses_std=[], globals_std={},
                           stationarity_sigma=None, time_s=0.0)

    poses = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 2.0]])
    ell_text = not_covered(rec(0.1, 16), ell, poses, rig_level=False)
    assert len(ell_text) == 1 and not any(t.startswith("a bias") for t in ell_text)
    assert not_covered(rec(0.1, 4), sq, poses, False)[0].startswith("a bias, not in the bands")
    small = not_covered(rec(1.0, 4), sq, poses, False)[0]  # bias 0.2 mm, band sd 1 mm
    assert small.startswith("a bias, small beside the bands") and "0.2 x the corners'" in small


def _spread_logs(sigmas: list[float], T: int = 200) -> tuple[list[np.ndarray],
                                                             list[np.ndarray]]:
    """Logs whose errors are +-sigma_i at every knot (alternating: no noise in their mean
    square, no correlation), with robust variances far below them: a level that is a floor
    only, s^2 = the mean over logs of sigma_i^2."""
    sign = np.where(np.arange(T) % 2 == 0, 1.0, -1.0)[:, None]
    errs = [sign * np.array([s, 2 * s, 0.01 * s]) for s in sigmas]
    return errs, [np.full((T, 3), 1e-12) for _ in sigmas]


def test_the_level_sd_is_the_leave_one_log_out_spread() -> None:
    """Logs of one rig that differ by more than noise: the level's sd is the jackknife of
    its band over the logs left out in turn (by hand: s_-i^2 = the mean of the others'
    sigma^2), not the first-order noise-only sd, which is a few % here whatever the spread."""
    from tactile_nlp.posterior.model_error import jackknife_sd

    sigmas = [0.2, 0.5, 1.0, 0.3, 2.0, 0.7]
    lev = fit_level(*_spread_logs(sigmas))
    s2 = np.array(sigmas) ** 2
    assert lev.floor[0] == pytest.approx(math.sqrt(s2.mean()), rel=1e-3)
    loo = [0.5 * math.log((s2.sum() - v) / (len(s2) - 1)) for v in s2]
    want = 100 * math.sqrt((len(loo) - 1) / len(loo) * np.sum((np.array(loo) - np.mean(loo)) ** 2))
    assert want > 15  # the toy's spread is large
    for q in range(3):  # y and theta: the same logs scaled, the same relative spread
        assert lev.level_sd_pct[q] == pytest.approx(want, rel=0.02)
        assert lev.extra["level_sd_noise_pct"][("x", "y", "theta")[q]] < want / 5
    assert jackknife_sd(loo) * 100 == pytest.approx(want)
    # each log held out: the widest log's errors are far outside the others' level
    held = lev.extra["held_out_coverage_2sd"]["x"]
    assert held["min"] == 0.0 and held["max"] == 1.0
    # logs alike: no spread between them
    same = fit_level(*_spread_logs([0.5] * 5))
    assert max(same.level_sd_pct) < 0.1
    # two logs: a spread of two refits is no spread
    assert all(math.isnan(v) for v in fit_level(*_spread_logs([0.5, 1.0])).level_sd_pct)


def test_an_unknown_level_sd_is_stored_as_null_and_read_back_unknown(tmp_path: Path) -> None:
    """Two logs give no spread between logs (NaN in memory): the profile stores null, not
    .nan, and reading it back gives the level's sd unknown again (calibrate prints n/a)."""
    lev = fit_level(*_spread_logs([0.5, 1.0]))
    save_profile(PhysicsProfile(physics=False, model_error=lev), tmp_path / "p.yaml")
    text = (tmp_path / "p.yaml").read_text()
    assert "nan" not in text.lower()
    assert "level_sd_pct:\n    x: null\n    y: null\n    theta: null" in text
    back = load_profile(tmp_path / "p.yaml").model_error
    assert back is not None and all(math.isnan(v) for v in back.level_sd_pct)
    assert back.floor == pytest.approx(lev.floor)
