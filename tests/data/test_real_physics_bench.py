"""The helpers of benchmarks/real_physics.py: the vectorised dead reckoning against a hand
value (a centred push sticks: the object moves with the probe) and against the package's
scalar ``initial_guess.dead_reckoning_poses`` on a real push; the train/test split."""

from __future__ import annotations

import numpy as np
import pytest
from mit_synthetic import PUSH, STEP_MM, shared_dir

from tactile_nlp.bench import real_physics
from tactile_nlp.data.mit_push import ImportOptions, import_push
from tactile_nlp.estimate.initial_guess import dead_reckoning_poses
from tactile_nlp.model.mechanics import limit_surface_c


def _physics(scale, mu, offset):
    return real_physics.Physics(np.array(scale, float), np.array(mu, float),
                                np.array(offset, float))


def test_centred_push_replays_exactly(push):
    imp = import_push(push.h5, options=ImportOptions(contacts="vicon"))
    phys = _physics([1.0, 0.6, 1.4], [0.25, 0.25, 0.5], [0.0, np.nan, 1.0])
    pred, meas = real_physics.replay(imp, phys)
    assert np.allclose(pred, meas[None, :], atol=1e-9)  # sticks: no error for any setting
    e = real_physics.push_errors(imp, phys)
    assert e.travel_mm == pytest.approx(STEP_MM * (PUSH - 1))
    assert np.allclose(e.trans_err_mm, 0.0, atol=1e-9) and np.allclose(e.rot_err_deg, 0.0)
    assert e.rot_one_step == pytest.approx(0.0, abs=1e-12)


def test_grid_has_the_nominal_settings():
    phys, combos = real_physics.grid()
    j = real_physics.nominal_index(combos, effective=True)
    assert phys.c_scale[j] == 1.0 and phys.mu_c[j] == 0.25 and np.isnan(phys.radius_offset[j])
    j = real_physics.nominal_index(combos, effective=False)
    assert phys.radius_offset[j] == 0.0


def test_split_alternates_within_each_shape():
    errs = [real_physics.PushErrors(f"{s}{i}", s, 0, np.zeros(1), np.zeros(1), np.zeros(1),
                                    0, 0, 0) for s, n in (("a", 3), ("b", 2)) for i in range(n)]
    train, test = real_physics.split(errs)
    assert [errs[i].name for i in train] == ["a0", "a2", "b0"]
    assert [errs[i].name for i in test] == ["a1", "b1"]


REAL_PUSH = (shared_dir() / "data" / "mit-push" / "h5"
             / "motion_surface=abs_shape=ellip3_a=0_v=75_i=0.000_s=0.775_t=-1.047.h5")


@pytest.mark.skipif(not REAL_PUSH.is_file(), reason=f"shared MIT data not found: {REAL_PUSH}")
def test_replay_matches_the_scalar_dead_reckoning_on_a_real_push():
    imp = import_push(REAL_PUSH, options=ImportOptions(contacts="vicon"))
    c = imp.detection.in_contact
    rows = np.flatnonzero(c)
    assert np.all(np.diff(rows) == 1)  # one contact segment: both replays see the same steps
    mu, scale = 0.3, 0.9
    pred, _ = real_physics.replay(imp, _physics([scale], [mu], [np.nan]))
    log = imp.contact_log().in_contact_rows()
    ref = dead_reckoning_poses(log.contact, log.normal, log.probe, log.true_pose[0],
                               scale * float(limit_surface_c(imp.vertices)), mu)
    # replay contacts: probe - r_eff n; logged contacts: the closest outline point (within
    # the band around r_eff), hence a small difference
    assert np.hypot(*(pred[0, :2] - ref[-1, :2])) < 0.05  # mm (0.002 measured)
    assert abs(pred[0, 2] - ref[-1, 2]) < np.radians(0.1)
    assert abs(ref[-1, 2] - ref[0, 2]) > np.radians(3.0)  # the push turns the object (4 deg)
