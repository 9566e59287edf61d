"""The truth-free MIT import: contacts from the probe and the force, never from the Vicon."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from tactile_nlp.data.force_contacts import (
    ForceContactSettings,
    closest_outline,
    cone_normals,
    cone_outline_normals,
    rows_poses,
)
from tactile_nlp.data.mit_push import ImportOptions, MitPushError, import_push

h5py = pytest.importorskip("h5py", reason="the push files need h5py ([mit])")

MU = 0.3  # the simulated push's probe-object friction
R = 4.745  # nominal probe radius, mm
HALF = np.array([30.0, 40.0])  # rectangle half sizes, mm (centroid at the outline origin)
DT = 0.004
REAL = Path("/work/shared/data/mit-push/h5")


def rot(a: float) -> np.ndarray:
    return np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])


def simulated_push(folder: Path, name: str = "motion_surface=abs_shape=box_a=0_v=50.h5"):
    """A push with a known friction cone: the probe rests clear of the side (no force), then
    sticks (moves with the side along its normal, force along the normal), then slides along
    the side (force on the cone edge, turned by atan(MU) away from the slip). The object
    translates along the side's inward normal; it does not turn."""
    theta = 0.4
    n_w = rot(theta) @ np.array([-1.0, 0.0])  # outward normal of the side x = -30, world
    t_w = rot(theta) @ np.array([0.0, 1.0])  # along the side
    rest, stick, slide = 20, 60, 80
    k = rest + stick + slide
    push = np.r_[np.zeros(rest), 0.2 * np.arange(1, stick + slide + 1)]  # object travel, mm
    along = np.r_[np.zeros(rest + stick), 0.3 * np.arange(1, slide + 1)]  # probe slip, mm
    centre = np.array([300.0, 50.0])[None, :] - push[:, None] * n_w[None, :]
    side = centre + (rot(theta) @ np.array([-HALF[0], 0.0]))[None, :]
    gap = np.r_[np.full(rest, 2.0), np.zeros(stick + slide)]
    probe = side + (R + gap)[:, None] * n_w[None, :] + along[:, None] * t_w[None, :]
    f_dir = np.repeat(n_w[None, :], k, axis=0)
    f_dir[rest + stick:] = (n_w - MU * t_w) / math.hypot(1.0, MU)  # slip along +t_w
    mag = np.r_[0.02 + 0.01 * np.sin(np.arange(rest)), np.full(stick + slide, 4.0)]
    t = 1.46e9 + DT * np.arange(k)
    force = np.column_stack([t, mag[:, None] * f_dir, 1e-4 * np.cos(np.arange(k))])
    obj_t = np.r_[t[0] - DT, t, t[-1] + DT]
    xy = np.vstack([centre[:1], centre, centre[-1:]]) / 1000.0
    obj = np.column_stack([obj_t, xy, np.full(k + 2, theta - math.pi / 2)])
    tip = np.column_stack([t, probe / 1000.0, np.zeros(k)])
    (folder / "h5").mkdir(parents=True, exist_ok=True)
    (folder / "shapes").mkdir(parents=True, exist_ok=True)
    h5 = folder / "h5" / name
    with h5py.File(h5, "w") as f:
        for key, v in (("tip_pose", tip), ("object_pose", obj), ("ft_wrench", force)):
            f.create_dataset(key, data=v)
    sx, sy = HALF
    shape = folder / "shapes" / "box_ext.npy"
    np.save(shape, np.array([[-sx, -sy], [sx, -sy], [sx, sy], [-sx, sy]]) / 1000.0)
    phase = np.repeat([0, 1, 2], [rest, stick, slide])
    return h5, shape, probe, n_w, phase


def test_simulated_push_with_a_known_friction_cone(tmp_path: Path) -> None:
    h5, shape, probe, n_w, phase = simulated_push(tmp_path)
    opts = ImportOptions(force=ForceContactSettings(mu_c=MU))
    imp = import_push(h5, shape, opts)
    c = imp.detection.in_contact
    assert not c[phase == 0].any()  # at rest, clear of the side, no force
    assert c[phase > 0][1:].all()  # every pushing row (the first has no motion yet)
    # the normal is the side's normal, sticking and sliding alike, but for the rows whose
    # motion window (+-5 samples) straddles the change from sticking to sliding
    w = ForceContactSettings().window
    change = np.flatnonzero(np.diff(phase) != 0) + 1
    near = np.zeros(len(phase), bool)
    for i in change:
        near[i - w : i + w] = True
    pushing = c & (phase > 0) & ~near
    assert np.allclose(imp.normal[pushing], n_w[None, :], atol=1e-9)
    err = np.degrees(np.arccos(np.clip(imp.normal[c & near] @ n_w, -1, 1)))
    assert err.max() <= math.degrees(math.atan(MU)) + 1e-6  # at most the cone's half-angle
    assert np.allclose(imp.slip[(phase == 1) & ~near][w:], 0, atol=1e-9)  # sticking
    assert np.all(imp.slip[(phase == 2) & ~near] == 1)  # sliding on the +t side: cone edge
    # the contact point is probe - r n: on the side at the true pose
    assert np.allclose(imp.contact[pushing], probe[pushing] - R * n_w[None, :], atol=1e-9)
    # the force direction alone is atan(mu) off while sliding: the model matters
    f = imp.streams.force[phase == 2]
    f = f / np.hypot(f[:, 0], f[:, 1])[:, None]
    off = np.degrees(np.arccos(np.clip(f @ n_w, -1, 1)))
    assert np.allclose(off, math.degrees(math.atan(MU)))


def _with_torque(h5: Path, bias_nmm: float) -> np.ndarray:
    """Write the torque a round probe of radius R on the sensor's axis measures, tz = (c -
    p) x F with c = p - R n (n the side's outward normal at the Vicon pose, the force from
    the file, its magnitude rippled by 2 % as a live sensor's), plus a constant bias, into
    the file's ft_wrench (N m); the tz in N mm."""
    with h5py.File(h5, "r+") as f:
        w = f["ft_wrench"][()]
        w[:, 1:3] *= (1.0 + 0.02 * np.sin(np.arange(len(w))))[:, None]
        obj = f["object_pose"][()]
        n_w = rot(obj[1, 3] + math.pi / 2) @ np.array([-1.0, 0.0])
        tz = -R * (n_w[0] * w[:, 2] - n_w[1] * w[:, 1]) + bias_nmm
        w[:, 3] = tz / 1000.0
        del f["ft_wrench"]
        f.create_dataset("ft_wrench", data=w)
    return tz


def test_torque_normals_recover_the_side_sticking_and_sliding(tmp_path: Path) -> None:
    """With the torque a round probe measures (a bias of 0.4 N mm tared on the rows
    without force), --normals force_torque gives the side's normal on every pushing row but
    those whose +-5-row mean straddles a change of phase, with no slip side from the probe's
    motion; a cone narrower than the friction's clips the angle (the test can fail)."""
    h5, shape, probe, n_w, phase = simulated_push(tmp_path)
    _with_torque(h5, 0.4)
    opts = ImportOptions(force=ForceContactSettings(mu_c=MU), normals="force_torque")
    imp = import_push(h5, shape, opts)
    c = imp.detection.in_contact
    w = ForceContactSettings().torque_window
    near = np.zeros(len(phase), bool)
    for i in np.flatnonzero(np.diff(phase) != 0) + 1:
        near[i - w - 1 : i + w + 1] = True
    pushing = c & (phase > 0) & ~near
    assert pushing.sum() > 100
    assert np.allclose(imp.normal[pushing], n_w[None, :], atol=1e-9)
    assert np.allclose(imp.contact[pushing], probe[pushing] - R * n_w[None, :], atol=1e-8)
    assert np.allclose(imp.slip[pushing & (phase == 1)], 0, atol=1e-9)
    assert np.allclose(imp.slip[pushing & (phase == 2)], 1, atol=1e-9)  # on the cone's edge
    # no tare (a push without rows free of force): the bias turns the normal
    untared = import_push(h5, shape, ImportOptions(
        force=ForceContactSettings(mu_c=MU, torque_zero_rows=10_000), normals="force_torque"))
    off = np.degrees(np.arccos(np.clip(untared.normal[pushing] @ n_w, -1, 1)))
    assert np.all(off > 0.5)
    # a cone of mu 0.1: the sliding rows' normal is the force turned by atan(0.1) only
    narrow = import_push(h5, shape, ImportOptions(force=ForceContactSettings(mu_c=0.1),
                                                  normals="force_torque"))
    off = np.degrees(np.arccos(np.clip(narrow.normal[pushing & (phase == 2)] @ n_w, -1, 1)))
    assert np.allclose(off, math.degrees(math.atan(MU) - math.atan(0.1)), atol=1e-6)


def test_torque_normals_are_refused_with_the_vicon_contacts(tmp_path: Path) -> None:
    h5, shape, *_ = simulated_push(tmp_path)
    with pytest.raises(MitPushError, match="force_torque.*--contacts force"):
        import_push(h5, shape, ImportOptions(contacts="vicon", normals="force_torque"))


def test_cone_side_follows_the_probe_motion() -> None:
    n = np.array([[0.0, 1.0]])
    f = (n - MU * np.array([[1.0, 0.0]]))  # probe slides to +x
    probe = np.column_stack([np.linspace(0, 5, 11), np.linspace(0, -5, 11)])  # 45 deg off
    normal, slip = cone_normals(probe, np.repeat(f, 11, axis=0), ForceContactSettings(mu_c=MU))
    assert np.allclose(normal[3:8], n) and np.all(slip[3:8] == 1)
    mirrored, slip_m = cone_normals(probe * [-1, 1], np.repeat(f * [-1, 1], 11, axis=0),
                                    ForceContactSettings(mu_c=MU))
    assert np.allclose(mirrored[3:8], n) and np.all(slip_m[3:8] == -1)


def _shifted_copy(src: Path, dst: Path, dxy_mm: float, dyaw_deg: float) -> Path:
    """The push file with every Vicon pose after the first sample moved."""
    dst.parent.mkdir(parents=True, exist_ok=True)
    with h5py.File(src, "r") as a, h5py.File(dst, "w") as b:
        for key in a:
            v = a[key][()]
            if key == "object_pose":
                v = v.copy()
                v[1:, 1:3] += dxy_mm / 1000.0
                v[1:, 3] += math.radians(dyaw_deg)
            b.create_dataset(key, data=v)
    return dst


def _cells(imp) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    log = imp.contact_log()
    return np.nan_to_num(log.contact, nan=-1e9), np.nan_to_num(log.normal, nan=-1e9), \
        log.in_contact.copy()


def _assert_no_cell_moves(h5: Path, shape: Path, tmp_path: Path,
                          base: ImportOptions | None = None) -> None:
    base = base or ImportOptions()
    moved = _shifted_copy(h5, tmp_path / "moved" / "h5" / h5.name, 1.0, 1.0)
    a, b = import_push(h5, shape, base), import_push(moved, shape, base)
    for x, y in zip(_cells(a), _cells(b)):
        assert np.array_equal(x, y)
    assert not np.allclose(a.poses[1:], b.poses[1:])  # the truth columns did move
    # with a rig probe shift (a profile's): no cell moves either, and the probe column is
    # the logged one plus the shift
    rig = replace(base, probe_shift_mm=(0.9, -0.3))
    sa, sb = import_push(h5, shape, rig), import_push(moved, shape, rig)
    for x, y in zip(_cells(sa), _cells(sb)):
        assert np.array_equal(x, y)
    assert np.array_equal(sa.contact_log().probe, sb.contact_log().probe)
    assert np.allclose(sa.contact_log().probe, a.contact_log().probe + [0.9, -0.3])
    # the study setting that uses the truth does move (the test can fail)
    va = import_push(h5, shape, ImportOptions(contacts="vicon"))
    vb = import_push(moved, shape, ImportOptions(contacts="vicon"))
    assert not all(np.array_equal(x, y) for x, y in zip(_cells(va), _cells(vb)))


@pytest.mark.parametrize("normals", ["outline", "force_torque"])
def test_moving_the_vicon_moves_no_input_cell_simulated(tmp_path: Path, normals: str) -> None:
    h5, shape, *_ = simulated_push(tmp_path)
    if normals == "force_torque":
        _with_torque(h5, 0.4)
    _assert_no_cell_moves(h5, shape, tmp_path, ImportOptions(normals=normals))


@pytest.mark.skipif(not REAL.is_dir(), reason="the shared MIT pushes are not here")
@pytest.mark.parametrize("normals", ["outline", "force_torque"])
def test_moving_the_vicon_moves_no_input_cell_real_hex(tmp_path: Path, normals: str) -> None:
    h5 = sorted(REAL.glob("*shape=hex_*.h5"))[0]
    _assert_no_cell_moves(h5, REAL.parent / "shapes" / "hex_ext.npy", tmp_path,
                          ImportOptions(normals=normals))


def test_frozen_force_is_refused_with_the_reason(tmp_path: Path) -> None:
    h5, shape, *_ = simulated_push(tmp_path)
    with h5py.File(h5, "r+") as f:
        w = f["ft_wrench"][()]
        w[:, 1:] = w[0, 1:]
        del f["ft_wrench"]
        f.create_dataset("ft_wrench", data=w)
    with pytest.raises(MitPushError, match="frozen.*truth-free.*--contacts vicon"):
        import_push(h5, shape)
    assert import_push(h5, shape, ImportOptions(contacts="vicon")).options.contacts == "vicon"


def test_import_with_a_physics_profile(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    import yaml

    from tactile_nlp.cli import main
    from tactile_nlp.config.physics_profile import PhysicsProfile, save_profile
    from tactile_nlp.config.problem import load_problem
    from tactile_nlp.data.contact_log import load_csv

    h5, shape, probe, n_w, phase = simulated_push(tmp_path)
    save_profile(PhysicsProfile(c_scale=1.2, mu_c=MU, probe_offset_mm=0.9), tmp_path / "p.yaml")
    out = tmp_path / "imp"
    assert main(["import", "mit-push", str(h5), "--shape-file", str(shape), "--physics",
                 str(tmp_path / "p.yaml"), "--mu-c", str(MU), "--out", str(out)]) == 0
    d = yaml.safe_load((out / "problem.yaml").read_text())
    assert d["probe"]["radius"] == pytest.approx(R + 0.9)
    assert d["estimation"]["friction_mu_c"] == MU
    assert d["estimation"]["physics"]["c_scale"] == 1.2
    prob = load_problem(out / "problem.yaml")
    ph = prob.estimation.physics
    assert (ph.c, ph.mu_c, ph.probe_offset, prob.estimation.limit_surface) == (
        "known", "known", "free", "shape")
    # contacts from the probe, the push's own offset about the profile's (in the radius):
    # a profile without a spread between pushes gives the 1 mm prior, the 5 deg cone scale
    est = prob.estimation
    assert (est.contacts, est.cone_robust, est.cone_scale_deg) == ("probe", "cauchy", 5.0)
    assert (ph.probe_offset_mm, ph.probe_offset_bounds_mm) == (0.0, (-3.0, 3.0))
    assert est.weights.offset_prior == 1.0
    log = load_csv(out / "contacts.csv")
    rows = np.flatnonzero(log.in_contact & (phase == 2))[8:-8]  # sliding, the cone of --mu-c
    assert np.allclose(log.normal[rows], n_w[None, :], atol=1e-6)
    assert np.allclose(log.contact[rows], probe[rows] - (R + 0.9) * n_w[None, :], atol=1e-5)
    text = (out / "problem.yaml").read_text()
    assert "physics: the profile" in text and "truth-free" in text
    assert "estimation.contacts: probe" in text
    # a profile with calibrate's spread between pushes and cone scale: they set the prior
    save_profile(PhysicsProfile(c_scale=1.2, mu_c=MU, probe_offset_mm=0.9, extra={
        "between_pushes": {"probe_offset_sd_mm": 0.5, "cone_scale_deg": 2.5}}),
        tmp_path / "p2.yaml")
    assert main(["import", "mit-push", str(h5), "--shape-file", str(shape), "--physics",
                 str(tmp_path / "p2.yaml"), "--mu-c", str(MU), "--out", str(tmp_path / "i2")]) == 0
    est = load_problem(tmp_path / "i2" / "problem.yaml").estimation
    assert est.cone_scale_deg == 2.5 and est.weights.offset_prior == pytest.approx(4.0)
    assert est.physics.probe_offset_bounds_mm == (-1.5, 1.5)
    # a profile whose folds scattered (offset sd 6.44 mm, cone scale 29.8 deg, as seven real
    # pushes gave): the bounds are clipped to +-3 mm, not +-19 mm, and both are said
    save_profile(PhysicsProfile(c_scale=1.0, mu_c=MU, probe_offset_mm=-0.28, extra={
        "between_pushes": {"probe_offset_sd_mm": 6.44, "cone_scale_deg": 29.8}}),
        tmp_path / "p4.yaml")
    capsys.readouterr()
    assert main(["import", "mit-push", str(h5), "--shape-file", str(shape), "--physics",
                 str(tmp_path / "p4.yaml"), "--mu-c", str(MU), "--out", str(tmp_path / "i4")]) == 0
    est = load_problem(tmp_path / "i4" / "problem.yaml").estimation
    assert est.physics.probe_offset_bounds_mm == (-3.0, 3.0)
    assert est.weights.offset_prior == pytest.approx(1 / 9, abs=1e-4)
    err = capsys.readouterr().err
    assert "6.44 mm, would bound this push's offset at +-19.3 mm" in err
    assert "clipped to +-3 mm" in err and "cone scale 29.8 deg" in err
    assert "clipped to +-3 mm" in (tmp_path / "i4" / "problem.yaml").read_text()
    # a profile with the rig's probe shift: the log's probe centres and contacts move by it
    save_profile(PhysicsProfile(c_scale=1.2, mu_c=MU, probe_offset_mm=0.9, extra={
        "rig": {"probe_shift_mm": [0.7, -0.4]}}), tmp_path / "p5.yaml")
    assert main(["import", "mit-push", str(h5), "--shape-file", str(shape), "--physics",
                 str(tmp_path / "p5.yaml"), "--mu-c", str(MU), "--out", str(tmp_path / "i5")]) == 0
    shifted = load_csv(tmp_path / "i5" / "contacts.csv")
    assert np.allclose(shifted.probe, log.probe + [0.7, -0.4], atol=1e-6)
    assert np.allclose(shifted.contact[rows], log.contact[rows] + [0.7, -0.4], atol=1e-5)
    assert "rig's probe shift" in (tmp_path / "i5" / "problem.yaml").read_text()
    # the Vicon contacts (a study setting) keep the fixed contacts
    assert main(["import", "mit-push", str(h5), "--shape-file", str(shape), "--physics",
                 str(tmp_path / "p2.yaml"), "--contacts", "vicon", "--out",
                 str(tmp_path / "i3")]) == 0
    assert load_problem(tmp_path / "i3" / "problem.yaml").estimation.contacts == "fixed"


def test_vicon_contacts_are_labelled_as_using_the_truth(tmp_path: Path) -> None:
    from tactile_nlp.cli import main

    h5, shape, *_ = simulated_push(tmp_path)
    out = tmp_path / "v"
    assert main(["import", "mit-push", str(h5), "--shape-file", str(shape), "--contacts",
                 "vicon", "--probe-offset", "0", "--out", str(out)]) == 0
    assert "STUDY SETTING THAT USES THE TRUTH" in (out / "problem.yaml").read_text()


def test_closest_outline_against_a_hand_computed_distance() -> None:
    square = np.array([[-30.0, -40.0], [30.0, -40.0], [30.0, 40.0], [-30.0, 40.0]])
    # pose: centre (100, 50), turned 90 deg: the side x = 30 faces +y in the world
    pose = np.array([[100.0, 50.0, math.pi / 2]])
    probe = np.array([[95.0, 50.0 + 30.0 + 7.0]])  # 7 mm beyond that side, 5 mm along it
    point, normal, dist = closest_outline(probe, square, pose)
    assert dist[0] == pytest.approx(7.0)
    assert np.allclose(normal[0], [0.0, 1.0])
    assert np.allclose(point[0], [95.0, 80.0])
    corner = np.array([[100.0 - 40.0 - 3.0, 50.0 + 30.0 + 4.0]])  # 3-4-5 off a corner
    _, n_c, d_c = closest_outline(corner, square, pose)
    assert d_c[0] == pytest.approx(5.0) and np.allclose(n_c[0], [-0.6, 0.8])


def test_rows_poses_interpolates_between_knots_and_holds_outside() -> None:
    poses = np.array([[0.0, 0.0, 0.0], [10.0, 20.0, 1.0]])
    out = rows_poses(np.array([0.0, 2.0, 3.0, 6.0, 9.0]), np.array([2.0, 6.0]), poses)
    assert np.allclose(out[:, 0], [0, 0, 2.5, 10, 10]) and np.allclose(out[:, 2], [0, 0, .25, 1, 1])


def test_cone_outline_normals_on_a_push_with_a_known_friction_cone(tmp_path: Path) -> None:
    """At the true poses the force through the cone gives the side's normal, sticking
    and sliding; with the poses turned by 3 deg the sliding normals still come from the
    force (within the cone's model, the pose's error does not enter), the sticking ones
    are the (turned) outline normal, inside the cone."""
    h5, shape, probe, n_w, phase = simulated_push(tmp_path)
    imp = import_push(h5, shape, ImportOptions(force=ForceContactSettings(mu_c=MU)))
    s = ForceContactSettings(mu_c=MU)
    w = s.window
    keep = np.ones(len(phase), bool)
    for i in np.flatnonzero(np.diff(phase) != 0) + 1:
        keep[i - w : i + w] = False
    keep[-w:] = False
    stick, slide = keep & (phase == 1), keep & (phase == 2)
    normal, slip = cone_outline_normals(imp.streams.probe, imp.streams.force, imp.vertices,
                                        imp.poses, MU, s)
    assert np.allclose(normal[stick | slide], n_w[None, :], atol=1e-9)
    assert np.allclose(slip[stick], 0, atol=1e-9) and np.all(slip[slide] == 1)
    turned = imp.poses.copy()
    turned[:, 2] += math.radians(3.0)
    normal_t, slip_t = cone_outline_normals(imp.streams.probe, imp.streams.force, imp.vertices,
                                            turned, MU, s)
    assert np.allclose(normal_t[slide], n_w[None, :], atol=1e-9) and np.all(slip_t[slide] == 1)
    ang = np.degrees(np.arctan2(n_w[0] * normal_t[stick, 1] - n_w[1] * normal_t[stick, 0],
                                normal_t[stick] @ n_w))
    assert np.allclose(ang, 3.0, atol=1e-6)  # inside the cone: the pose's normal
    # without a force the normal is the pose's alone
    bare, _ = cone_outline_normals(imp.streams.probe, None, imp.vertices, turned, MU, s)
    ang_b = np.degrees(np.arctan2(n_w[0] * bare[slide, 1] - n_w[1] * bare[slide, 0],
                                  bare[slide] @ n_w))
    assert np.allclose(ang_b, 3.0, atol=1e-6)


def test_import_with_a_profile_that_carries_a_model_error_level(tmp_path: Path) -> None:
    """The import's problem names the profile's level (its pose bands widened by it); a
    level-only profile leaves the physics as an import without a profile has it."""
    import yaml

    from tactile_nlp.cli import main
    from tactile_nlp.config.physics_profile import ModelErrorLevel, PhysicsProfile, save_profile
    from tactile_nlp.config.problem import load_problem
    from tactile_nlp.estimate.pipeline import rig_model_error

    h5, shape, *_ = simulated_push(tmp_path)
    level = ModelErrorLevel(scale=(1.5, 2.0, 2.5), floor=(0.3, 0.3, 0.01), logs=5)
    save_profile(PhysicsProfile(physics=False, model_error=level), tmp_path / "lvl.yaml")
    plain, lvl = tmp_path / "plain", tmp_path / "lvl"
    assert main(["import", "mit-push", str(h5), "--shape-file", str(shape), "--out",
                 str(plain)]) == 0
    assert main(["import", "mit-push", str(h5), "--shape-file", str(shape), "--physics",
                 str(tmp_path / "lvl.yaml"), "--out", str(lvl)]) == 0
    a = yaml.safe_load((plain / "problem.yaml").read_text())
    b = yaml.safe_load((lvl / "problem.yaml").read_text())
    assert b["estimation"].pop("uncertainty") == {"model_error": str(tmp_path / "lvl.yaml")}
    assert b["estimation"] == a["estimation"] and b["probe"] == a["probe"]
    got, src = rig_model_error(load_problem(lvl / "problem.yaml"))
    assert got.scale == level.scale and src == str(tmp_path / "lvl.yaml")
    assert rig_model_error(load_problem(plain / "problem.yaml")) == (None, "")
    # with the physics too: both, the physics as before
    save_profile(PhysicsProfile(c_scale=1.2, mu_c=MU, probe_offset_mm=0.9, model_error=level),
                 tmp_path / "both.yaml")
    assert main(["import", "mit-push", str(h5), "--shape-file", str(shape), "--physics",
                 str(tmp_path / "both.yaml"), "--mu-c", str(MU), "--out",
                 str(tmp_path / "both")]) == 0
    prob = load_problem(tmp_path / "both" / "problem.yaml")
    assert prob.estimation.physics.c == "known" and prob.estimation.physics.c_scale == 1.2
    assert rig_model_error(prob)[0].floor == level.floor


def test_import_says_where_the_profiles_level_was_sized_otherwise(
        tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    """A profile whose model-error level was sized on solves with fixed contacts and the
    offset known (as calibrate --model-error solves a plain import): the import with it,
    whose push is solved with contacts from the probe and its own offset, says so; a level
    sized on solves made as the import makes them, or recording nothing, says nothing."""
    from tactile_nlp.cli import main
    from tactile_nlp.config.physics_profile import ModelErrorLevel, PhysicsProfile, save_profile
    from tactile_nlp.config.problem import load_problem
    from tactile_nlp.config.solve_settings import LEVEL_KEYS, SolveSettings

    h5, shape, *_ = simulated_push(tmp_path)
    base = dict(c_scale=1.2, mu_c=MU, probe_offset_mm=0.9)
    save_profile(PhysicsProfile(**base), tmp_path / "plain.yaml")
    imp = tmp_path / "imp"
    assert main(["import", "mit-push", str(h5), "--shape-file", str(shape), "--physics",
                 str(tmp_path / "plain.yaml"), "--mu-c", str(MU), "--out", str(imp)]) == 0
    as_imported = SolveSettings.of(load_problem(imp / "problem.yaml"), LEVEL_KEYS)
    as_calibrate = SolveSettings({**as_imported, "estimation.contacts": "fixed",
                                  "estimation.cone_robust": "none",
                                  "estimation.physics.probe_offset": "known"})
    said = []
    for name, sized in (("calib", as_calibrate), ("same", as_imported), ("old", None)):
        lev = ModelErrorLevel(scale=(1.5, 1.5, 1.5), logs=3,
                              sized_with=SolveSettings() if sized is None else sized)
        save_profile(PhysicsProfile(**base, model_error=lev), tmp_path / f"{name}.yaml")
        capsys.readouterr()
        assert main(["import", "mit-push", str(h5), "--shape-file", str(shape), "--physics",
                     str(tmp_path / f"{name}.yaml"), "--mu-c", str(MU), "--out",
                     str(tmp_path / name)]) == 0
        said.append([w for w in capsys.readouterr().err.splitlines()
                     if "sized on solves made otherwise" in w])
    assert len(said[0]) == 1 and said[1] == [] and said[2] == []
    assert "estimation.contacts: probe (the level: fixed)" in said[0][0]
    assert "estimation.physics.probe_offset: free (the level: known)" in said[0][0]


def test_the_cli_imports_torque_normals_and_says_so(tmp_path: Path) -> None:
    from tactile_nlp.cli import main
    from tactile_nlp.data.contact_log import load_csv

    h5, shape, probe, n_w, phase = simulated_push(tmp_path)
    _with_torque(h5, 0.0)
    out = tmp_path / "imp"
    assert main(["import", "mit-push", str(h5), "--shape-file", str(shape), "--mu-c", str(MU),
                 "--normals", "force_torque", "--out", str(out)]) == 0
    assert "normals from the sensor's torque" in (out / "problem.yaml").read_text()
    log = load_csv(out / "contacts.csv")
    rows = np.flatnonzero(log.in_contact & (phase == 2))[8:-8]
    assert np.allclose(log.normal[rows], n_w[None, :], atol=1e-6)
    assert main(["import", "mit-push", str(h5), "--shape-file", str(shape), "--contacts",
                 "vicon", "--normals", "force_torque", "--out", str(tmp_path / "v")]) == 2


def test_the_torque_tare_and_its_fallback_are_said(tmp_path: Path,
                                                   capsys: pytest.CaptureFixture) -> None:
    """The torque's zero tared from the 20 rows without force: the problem file says at what
    and from how many rows; a push whose every row carries force (a preload) has nothing to
    tare on: the zero is 0, which the import warns of and the problem file says."""
    from tactile_nlp.cli import main

    h5, shape, *_ = simulated_push(tmp_path)
    _with_torque(h5, 0.4)
    out = tmp_path / "tared"
    assert main(["import", "mit-push", str(h5), "--shape-file", str(shape), "--mu-c", str(MU),
                 "--normals", "force_torque", "--no-plots", "--out", str(out)]) == 0
    assert "not tared" not in capsys.readouterr().err
    text = (out / "problem.yaml").read_text()
    assert "from 20 rows without force" in text and "tared at +0.4" in text
    with h5py.File(h5, "r+") as f:  # a preload: 0.5 N on the resting rows too
        w = f["ft_wrench"][()]
        w[:20, 1:3] *= 0.5 / np.hypot(w[:20, 1], w[:20, 2])[:, None]
        del f["ft_wrench"]
        f.create_dataset("ft_wrench", data=w)
    out = tmp_path / "preload"
    assert main(["import", "mit-push", str(h5), "--shape-file", str(shape), "--mu-c", str(MU),
                 "--normals", "force_torque", "--no-plots", "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert "WARNING: the torque's zero is not tared: 0 rows have |F| below 0.2 N" in err
    assert "not tared: 0 rows without force, the zero taken as 0" in (
        out / "problem.yaml").read_text()


def test_options_that_mean_nothing_for_the_contacts_are_refused(
        tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    """With the truth-free contacts, --normals outline (the Vicon's outline normal) and
    --tolerance (the Vicon contact band) are refused with exit 2 and what to give instead;
    --normals force is the cone model, the default; with --contacts vicon both are taken."""
    from tactile_nlp.cli import main

    h5, shape, *_ = simulated_push(tmp_path)
    base = ["import", "mit-push", str(h5), "--shape-file", str(shape), "--mu-c", str(MU),
            "--no-plots"]
    assert main([*base, "--normals", "outline", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "--normals outline is the study setting's (--contacts vicon" in err
    assert "--normals force (the friction-cone model, the default)" in err
    assert main([*base, "--tolerance", "2", "--out", str(tmp_path / "t")]) == 2
    assert "--tolerance is the contact band of --contacts vicon" in capsys.readouterr().err
    assert not (tmp_path / "o").exists() and not (tmp_path / "t").exists()
    assert main([*base, "--normals", "force", "--out", str(tmp_path / "f")]) == 0
    assert main([*base, "--out", str(tmp_path / "d")]) == 0
    assert ((tmp_path / "f" / "contacts.csv").read_text()
            == (tmp_path / "d" / "contacts.csv").read_text())
    assert main([*base, "--contacts", "vicon", "--normals", "outline", "--tolerance", "2",
                 "--out", str(tmp_path / "v")]) == 0


def test_the_probe_offset_is_labelled_by_its_source(tmp_path: Path,
                                                    capsys: pytest.CaptureFixture) -> None:
    """--probe-offset with a profile: the files say the offset was given, not the
    profile's; the profile's own, from the profile; none at all, the default 0."""
    from tactile_nlp.cli import main
    from tactile_nlp.config.physics_profile import PhysicsProfile, save_profile

    h5, shape, *_ = simulated_push(tmp_path)
    save_profile(PhysicsProfile(c_scale=1.2, mu_c=MU, probe_offset_mm=0.9), tmp_path / "p.yaml")
    base = ["import", "mit-push", str(h5), "--shape-file", str(shape), "--no-plots"]
    prof = ["--physics", str(tmp_path / "p.yaml")]
    cases = [([*prof, "--probe-offset", "2.0"], "+2.000 mm (given, --probe-offset)"),
             (prof, "+0.900 mm (from the profile)"),
             ([], "+0.000 mm (none given: 0)"),
             ([*prof, "--contacts", "vicon"],
              "(estimated from the Vicon; the profile's +0.900 mm is not used")]
    for k, (extra, words) in enumerate(cases):
        out = tmp_path / f"o{k}"
        assert main([*base, *extra, "--out", str(out)]) == 0
        assert words in (out / "problem.yaml").read_text()
        err = capsys.readouterr().err
        assert (words.split(" mm")[0][:5] in err if words[0] == "+" else words[1:] in err)
