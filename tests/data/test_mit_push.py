"""The MIT pushing-dataset importer on a synthetic push of known poses (see conftest.py), its
errors, the ``tactile-nlp import mit-push`` command, and one real push when the shared
folder is there."""

from __future__ import annotations

import math
import sys
from types import SimpleNamespace

import numpy as np
import pytest
import yaml
from mit_synthetic import (
    CENTROID_MM,
    FORCE_ANGLE_DEG,
    NOMINAL,
    OFFSET,
    R_EFF,
    THETA,
    VERTICES_MM,
    build_push,
    shared_dir,
)

from tactile_nlp.cli import main
from tactile_nlp.config.problem import load_problem
from tactile_nlp.data.contact_log import load_csv
from tactile_nlp.data.mit_push import (
    ContactDetection,
    ImportOptions,
    MissingExtraError,
    MitPushError,
    centroid_poses,
    default_shape_file,
    fill_holes,
    import_push,
    parse_file_name,
    read_push,
)
from tactile_nlp.model.geometry import (
    point_polygon_distance,
    polygon_area,
    polygon_centroid,
    to_object,
)
from tactile_nlp.output.import_files import default_subsample

VICON = ImportOptions(contacts="vicon")  # the study setting these tests check (uses the Vicon)
VICON_ARGS = ("--contacts", "vicon")


def test_units_and_centroid_frame(push):
    imp = import_push(push.h5, options=VICON)
    assert np.allclose(imp.streams.probe, push.probe, atol=1e-9)  # m -> mm
    assert np.allclose(imp.poses, push.poses, atol=1e-9)  # Vicon frame -> centroid frame
    assert np.allclose(imp.outline_centroid, CENTROID_MM, atol=1e-9)
    assert polygon_area(imp.vertices) > 0  # the clockwise file was turned counter-clockwise
    assert np.allclose(polygon_centroid(imp.vertices), 0.0, atol=1e-9)
    assert sorted(map(tuple, imp.vertices)) == sorted(map(tuple, VERTICES_MM))
    # the Vicon x, y is not the centroid's: they differ by R(theta) c
    vicon = imp.streams.vicon_pose
    assert np.hypot(*(vicon[0, :2] - imp.poses[0, :2])) == pytest.approx(np.hypot(*CENTROID_MM))
    assert vicon[0, 2] == pytest.approx(THETA - math.pi / 2)
    assert any("out of time order" in n for n in imp.notes)


def test_centroid_poses_by_hand():
    # Vicon frame at (10, 20), yaw 0, offset a quarter turn: theta = pi/2; c = (1, 0) -> (0, 1)
    q = centroid_poses(np.array([[10.0, 20.0, 0.0]]), np.array([1.0, 0.0]), math.pi / 2)
    assert np.allclose(q, [[10.0, 21.0, math.pi / 2]])


def test_contact_detection_live_force(push):
    imp = import_push(push.h5, options=VICON)
    c = imp.detection.in_contact
    assert imp.detection.force_live
    assert imp.detection.offset_estimated
    assert imp.detection.offset_mm == pytest.approx(OFFSET, abs=1e-9)
    assert imp.effective_radius_mm == pytest.approx(R_EFF)
    assert not c[push.phase == 0].any()  # 3 mm clear of the side
    assert not c[push.phase == 1].any()  # approaching without force
    assert c[push.phase == 2].all()  # pushing with 3 N
    assert not c[push.phase == 3].any()  # touching, no force
    s = imp.summary()
    assert s["in_contact"] == int((push.phase == 2).sum())
    assert s["object_travel_mm"] == pytest.approx(0.25 * 99)
    assert s["object_rotation_rad"] == pytest.approx(0.0, abs=1e-12)
    assert s["push_length_mm"] == pytest.approx(0.25 * 99)


def test_contact_detection_frozen_force_uses_distance_only(frozen_push):
    imp = import_push(frozen_push.h5, options=VICON)
    c = imp.detection.in_contact
    assert not imp.detection.force_live
    assert imp.force_frozen_fraction > 0.99
    assert imp.detection.offset_mm == pytest.approx(OFFSET, abs=1e-9)
    assert c[frozen_push.phase >= 2].all()  # push and hold: at the effective radius
    assert not c[frozen_push.phase == 0].any()
    gap = np.hypot(*(imp.streams.probe - imp.contact).T) - R_EFF
    assert np.array_equal(c[frozen_push.phase == 1], gap[frozen_push.phase == 1] <= 1.0)


def test_given_offset_and_tolerance(push):
    # an offset 2 mm off with a 0.5 mm band: the probe never sits there, nothing in contact
    det = ContactDetection(probe_offset_mm=OFFSET + 2.0, tolerance_mm=0.5)
    imp = import_push(push.h5, options=ImportOptions(contacts="vicon", detection=det))
    assert not imp.detection.offset_estimated
    assert not imp.detection.in_contact.any()


def test_fill_holes():
    flag = np.array([1, 0, 1, 0, 0, 0, 0, 1, 0, 1], dtype=bool)
    allowed = np.array([1, 1, 1, 1, 1, 1, 1, 1, 0, 1], dtype=bool)
    out = fill_holes(flag, allowed, 3)
    assert out.tolist() == [1, 1, 1, 0, 0, 0, 0, 1, 0, 1]  # 4-row hole kept, 'allowed' kept


def test_contacts_and_normals_from_the_outline(push):
    imp = import_push(push.h5, options=VICON)
    c = imp.detection.in_contact
    assert np.allclose(imp.normal[c], push.normal, atol=1e-12)  # object -> probe
    assert np.allclose(np.hypot(*(imp.streams.probe - imp.contact)[c].T), R_EFF)
    on_side = to_object(imp.contact[c][:1], imp.poses[c][0])
    assert np.allclose(on_side, [[-30.0, 0.0]], atol=1e-9)  # middle of the pushed side
    for k in np.flatnonzero(c)[::20]:
        p = to_object(imp.contact[k : k + 1], imp.poses[k])
        assert point_polygon_distance(p, imp.vertices)[0] < 1e-9


def test_force_normals(push):
    imp = import_push(push.h5, options=ImportOptions(contacts="vicon", normals="force"))
    c = imp.detection.in_contact
    n, g = imp.normal[c], push.normal
    turn = np.degrees(np.arctan2(g[0] * n[:, 1] - g[1] * n[:, 0], n @ g))
    assert np.allclose(turn, FORCE_ANGLE_DEG)
    assert np.allclose(np.hypot(*n.T), 1.0)


def test_force_normals_refused_on_a_frozen_stream(frozen_push):
    with pytest.raises(MitPushError, match="frozen.*cannot come from the force"):
        import_push(frozen_push.h5, options=ImportOptions(contacts="vicon", normals="force"))


def test_contact_log_has_every_row_and_the_truth(push):
    imp = import_push(push.h5, options=VICON)
    log = imp.contact_log()
    assert len(log) == len(push.probe)  # every probe sample, in contact or not
    assert np.array_equal(log.t, np.arange(len(log), dtype=float))  # sample index
    assert np.array_equal(log.in_contact, push.phase == 2)
    assert np.allclose(log.true_pose, push.poses)
    assert np.all(np.isnan(log.contact[~log.in_contact]))  # no contact where none was
    assert np.all(np.isfinite(log.contact[log.in_contact]))
    rows = np.flatnonzero(imp.detection.in_contact)
    contact = log.in_contact_rows()  # what the estimator reads today
    assert np.array_equal(contact.t, rows.astype(float))
    assert np.allclose(contact.true_pose, push.poses[rows])
    opts = ImportOptions(contacts="vicon", time_base="seconds")
    sec = import_push(push.h5, options=opts).contact_log()
    assert np.allclose(np.diff(sec.t), 0.004, rtol=0, atol=1e-6)  # Unix-time resolution


def test_cli_writes_a_log_and_a_problem_that_load(push, tmp_path, capsys):
    out = tmp_path / "imported"
    # the shape file is found beside the push
    assert main(["import", "mit-push", str(push.h5), *VICON_ARGS, "--out", str(out)]) == 0
    captured = capsys.readouterr()
    assert "100 in contact" in captured.err and "probe offset +1.20 mm" in captured.err
    log = load_csv(out / "contacts.csv")
    assert len(log) == len(push.probe) and int(log.in_contact.sum()) == 100
    assert log.true_pose is not None
    header = (out / "contacts.csv").read_text().splitlines()[0]
    assert header.endswith(",in_contact")
    problem = load_problem(out / "problem.yaml")
    assert problem.estimation.mode == "P"
    assert problem.estimation.subsample == default_subsample(100) == 2  # of the contact rows
    assert problem.probe.radius == pytest.approx(R_EFF)
    assert problem.log_path() == out / "contacts.csv"
    assert np.allclose(problem.object.vertices(), problem.object.raw_vertices(), atol=1e-6)
    first = push.poses[push.phase == 2][0]  # the first recorded pose in contact, held
    assert np.allclose(problem.estimation.initial_guess.pose, first)
    assert problem.estimation.initial_guess.hold_pose
    # its figure (the probe path, contacts, the outline at the first pose; the force) is
    # written with the files and named on stdout
    png = out / "import.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000
    assert captured.out.split() == [str(out / n) for n in
                                    ("contacts.csv", "problem.yaml", "import.json", "import.png")]


def test_cli_no_initial_pose_leaves_the_pose_out(push, tmp_path):
    out = tmp_path / "imported"
    assert main(["import", "mit-push", str(push.h5), "--contacts", "vicon", "--out", str(out),
                 "--no-initial-pose"]) == 0
    est = yaml.safe_load((out / "problem.yaml").read_text())["estimation"]
    assert "initial_guess" not in est
    assert (out / "import.png").exists()
    # --no-plots: no figure, and a figure an earlier import wrote there goes with it
    assert main(["import", "mit-push", str(push.h5), "--contacts", "vicon", "--out", str(out),
                 "--no-plots"]) == 0
    assert not (out / "import.png").exists() and (out / "problem.yaml").exists()


def test_cli_solve_runs_on_the_import(push, tmp_path):
    out = tmp_path / "imported"
    assert main(["import", "mit-push", str(push.h5), "--contacts", "vicon", "--out", str(out)]) == 0
    code = main(["solve", str(out / "problem.yaml"), "--out", str(tmp_path / "solved"),
                 "--no-plots"])
    assert code == 0  # mode P from the held first pose: the synthetic push is a straight one
    result = yaml.safe_load((tmp_path / "solved" / "result.json").read_text())
    assert result["mode"] == "P" and result["guess"]["method"] == "pose + dead reckoning"
    assert result["metrics"]["translation_rmse_mm"] < 1.0


def test_cli_errors_exit_2(tmp_path, capsys):
    folder = tmp_path / "data"
    bad = build_push(folder, datasets={"ft_wrench": None})
    assert main(["import", "mit-push", str(bad.h5), *VICON_ARGS, "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert str(bad.h5) in err and "'ft_wrench' missing" in err


def test_missing_dataset_names_file_and_dataset(tmp_path):
    p = build_push(tmp_path, datasets={"object_pose": None})
    with pytest.raises(MitPushError, match=r"dataset 'object_pose' missing.*ft_wrench, tip_pose"):
        read_push(p.h5)


def test_wrong_shape_names_file_dataset_and_expectation(tmp_path):
    p = build_push(tmp_path, datasets={"tip_pose": np.zeros((10, 3))})
    with pytest.raises(MitPushError, match=r"tip_pose'.*expected shape \(n, 4\).*got \(10, 3\)"):
        read_push(p.h5)


def test_non_finite_value_names_row_and_column(tmp_path):
    p = build_push(tmp_path)
    import h5py

    with h5py.File(p.h5, "r+") as f:
        f["ft_wrench"][7, 2] = np.nan
    with pytest.raises(MitPushError,
                       match=r"ft_wrench'.*row 7 of \d+ \(from 0\), column 2 \(fy N\)"):
        read_push(p.h5)


def test_not_an_h5_file(tmp_path):
    p = tmp_path / "x.h5"
    p.write_text("not hdf5")
    with pytest.raises(MitPushError, match="cannot open as an HDF5 file"):
        read_push(p)


def test_missing_h5py_names_the_extra(push, monkeypatch):
    monkeypatch.setitem(sys.modules, "h5py", None)  # `import h5py` now raises ImportError
    with pytest.raises(MissingExtraError, match=r"pip install -e \"\.\[mit\]\""):
        read_push(push.h5)


def test_wrong_outline_is_detected(push, tmp_path):
    # a quarter turn off: the probe is nowhere near the outline while the object moves
    opts = ImportOptions(contacts="vicon", outline_yaw_offset=0.0)
    with pytest.raises(MitPushError, match="outline does not fit the Vicon pose"):
        import_push(push.h5, options=opts)


def test_file_name_fields_and_default_shape_file(push, tmp_path):
    f = parse_file_name("motion_surface=abs_shape=butter_a=0_v=100_i=0.000_s=0.525_t=-0.349.h5")
    assert f == {"motion_surface": "abs", "shape": "butter", "a": "0", "v": "100",
                 "i": "0.000", "s": "0.525", "t": "-0.349"}
    assert default_shape_file(push.h5) == push.shape.resolve()
    with pytest.raises(MitPushError, match="no 'shape=<name>' field"):
        default_shape_file(tmp_path / "push.h5")
    log = tmp_path / "my_log.csv"  # a contact log, not a push: said so, not asked for a shape
    log.write_text("t,probe_x,probe_y\n0,0,0\n", encoding="utf-8")
    with pytest.raises(MitPushError, match="my_log.csv: not an MIT push file"):
        default_shape_file(log)
    push.shape.unlink()
    with pytest.raises(MitPushError, match="sq_ext.npy: outline file not found"):
        import_push(push.h5, options=VICON)


REAL = shared_dir() / "data" / "mit-push" / "h5"
REAL_PUSH = REAL / "motion_surface=abs_shape=hex_a=0_v=100_i=1.000_s=0.600_t=0.000.h5"


@pytest.mark.skipif(not REAL_PUSH.is_file(), reason=f"shared MIT data not found: {REAL_PUSH}")
def test_one_real_push(tmp_path):
    imp = import_push(REAL_PUSH, options=VICON)
    s = imp.summary()
    assert abs(s["probe_offset_mm"]) < 2.0  # the outline fits the Vicon pose
    assert s["in_contact"] > 100 and s["object_travel_mm"] > 40.0
    assert NOMINAL + s["probe_offset_mm"] == pytest.approx(imp.effective_radius_mm)
    c = imp.detection.in_contact
    gap = imp.detection.gap_mm[c] - imp.detection.offset_mm
    assert np.all(np.abs(gap) <= 1.0)
    f = imp.streams.force[c]
    cos = np.sum(f * imp.normal[c], axis=1) / np.hypot(*f.T)
    assert np.median(np.degrees(np.arccos(np.clip(cos, -1, 1)))) < 20.0  # force ~ normal
    out = tmp_path / "real"
    assert main(["import", "mit-push", str(REAL_PUSH), *VICON_ARGS, "--out", str(out)]) == 0
    assert load_problem(out / "problem.yaml").estimation.mode == "P"


@pytest.mark.skipif(not REAL_PUSH.is_file(), reason=f"shared MIT data not found: {REAL_PUSH}")
def test_the_real_hexagon_push_names_what_its_truth_free_estimate_gets_wrong(tmp_path):
    """docs/data.md's example push. With contacts from the probe and its force sensor (the
    import's default) the soft estimate turns about 4 x what the pushing model gives its own
    poses (G 7.2 mm against the Vicon from a 1.7 mm start): exit 3, with that reason. With
    the Vicon's contacts (the study setting that uses the truth) estimate and model agree:
    exit 0."""
    import json

    from tactile_nlp.estimate.plausibility import MOTION_SLACK_RAD

    results = {}
    for name, extra in (("force", ()), ("vicon", VICON_ARGS)):
        out = tmp_path / name
        assert main(["import", "mit-push", str(REAL_PUSH), *extra, "--out", str(out)]) == 0
        code = main(["solve", str(out / "problem.yaml"), "--out", str(out / "s"), "--no-plots"])
        results[name] = code, json.loads((out / "s" / "result.json").read_text())
    code, r = results["force"]
    pl = r["plausibility"]
    assert code == 3 and not r["success"] and "motion" in pl["codes"]
    assert pl["motion_excess_rad"] > MOTION_SLACK_RAD
    assert any("the pushing model, from the same poses and the logged contacts" in w
               for w in r["warnings"])
    assert r["G_mm"] > 5.0  # evaluation only: the Vicon says it is wrong
    if r["status"] == "Solved_To_Acceptable_Level":  # converged, but failed a check
        assert "uncertainty: evaluated at an estimate that failed the plausibility checks " \
               "(IPOPT: Solved_To_Acceptable_Level)" in r["warnings"]
    code, r = results["vicon"]
    assert code == 0 and r["plausibility"]["motion_excess_rad"] < MOTION_SLACK_RAD
    assert r["G_mm"] < 2.0


def test_the_first_pose_gap_refuses_another_outline_and_keeps_its_own(tmp_path):
    """first_pose_gap_mm: the probe centre's distance to the outline minus the radius at the
    first row in contact (negative inside); check_first_pose_gap refuses past the limit."""
    from tactile_nlp.data.mit_push import (
        FIRST_POSE_GAP_LIMIT_MM,
        MitPushError,
        check_first_pose_gap,
        first_pose_gap_mm,
    )

    square = np.array([[-30.0, -30.0], [30.0, -30.0], [30.0, 30.0], [-30.0, 30.0]])
    poses = np.array([[90.0, 50.0, 0.0], [100.0, 50.0, 0.0]])
    probe = np.array([[0.0, 0.0], [100.0 - 30.0 - 5.0 - 1.0, 50.0]])  # row 1: 1 mm off
    contact = np.array([False, True])
    assert first_pose_gap_mm(probe, square, poses, contact, 5.0) == pytest.approx(1.0)
    assert first_pose_gap_mm(probe, square, poses, np.zeros(2, bool), 5.0) is None
    inside = np.array([[0.0, 0.0], [90.0, 50.0]])  # 20 mm inside the square's side
    assert first_pose_gap_mm(inside, square, poses, contact, 5.0) == pytest.approx(-25.0)
    det = SimpleNamespace(in_contact=contact, offset_mm=0.0)
    check_first_pose_gap(probe, square, poses, det, 5.0, tmp_path / "sq_ext.npy")
    far = probe + [[0.0, 0.0], [-(FIRST_POSE_GAP_LIMIT_MM + 0.5), 0.0]]
    with pytest.raises(MitPushError, match=r"sq_ext.npy: at the first pose in contact the "
                                           r"probe \(radius 5.000 mm\) is \+6.5 mm"):
        check_first_pose_gap(far, square, poses, det, 5.0, tmp_path / "sq_ext.npy")
    with pytest.raises(MitPushError, match=r"is -25.0 mm from this outline"):
        check_first_pose_gap(inside, square, poses, det, 5.0, tmp_path / "sq_ext.npy")
