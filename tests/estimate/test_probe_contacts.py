"""Contacts from the probe (estimation.contacts: probe): the contact point and normal are
functions of the pose inside the NLP (tactile_nlp.nlp.functions, tactile_nlp.estimate.pipeline)."""

from __future__ import annotations

import logging
import math
from dataclasses import replace
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
from mit_synthetic import shared_dir

from tactile_nlp.config.problem import load_problem
from tactile_nlp.config.yaml_io import ProblemError
from tactile_nlp.estimate.pipeline import _prepare, _start, estimate, load_data
from tactile_nlp.model.geometry import softmin_probe_contact
from tactile_nlp.model.mechanics import push_twist, step_pose
from tactile_nlp.nlp.functions import (
    probe_motion_gap_function,
    probe_observation_function,
    probe_step_function,
)

SQUARE = np.array([[-50.0, -50.0], [50.0, -50.0], [50.0, 50.0], [-50.0, 50.0]])
OVERRIDES = ["data.simulate.steps=1000", "estimation.mode=P", "estimation.subsample=25",
             "estimation.motion=soft", "estimation.initial_guess.hold_pose=true",
             "estimation.initial_guess.pose=[0,0,0]", "estimation.uncertainty.enabled=false"]
# The tests below give the simulated log a force along its (turned) normals, not the contact
# force the simulated square moves along (on the cone's edge while it slides): the force
# check reads it as the contact's, which the truth itself moves 11-17 deg off (the test of
# the check below), so it is off there.
NO_FORCE_CHECK = ["estimation.force_check_deg=null"]


def _turn(v: np.ndarray, deg: float) -> np.ndarray:
    a = math.radians(deg)
    return np.column_stack([math.cos(a) * v[:, 0] - math.sin(a) * v[:, 1],
                            math.sin(a) * v[:, 0] + math.cos(a) * v[:, 1]])


def test_the_probe_contact_on_an_edge_and_at_a_corner_by_hand():
    """On an edge: the foot of the perpendicular, the edge's normal, the distance; off a
    corner the probe rolls around: the vertex, the direction from it to the probe centre."""
    d, qx, qy, nx, ny = softmin_probe_contact(np.array([60.0, 54.0]), np.array([10.0, 53.0]),
                                              SQUARE, 0.05)
    np.testing.assert_allclose([d[0], qx[0], qy[0], nx[0], ny[0]], [10, 50, 10, 1, 0],
                               atol=1e-9)
    np.testing.assert_allclose([d[1], qx[1], qy[1]], [5.0, 50.0, 50.0], atol=1e-9)
    np.testing.assert_allclose([nx[1], ny[1]], [0.8, 0.6], atol=1e-9)
    # the symbolic form gives the same numbers
    px, py = ca.SX.sym("px"), ca.SX.sym("py")
    f = ca.Function("f", [px, py], list(softmin_probe_contact(px, py, ca.DM(SQUARE), 0.05)))
    np.testing.assert_allclose([float(v) for v in f(54.0, 53.0)], [5, 50, 50, 0.8, 0.6],
                               atol=1e-6)


def test_the_probe_observation_rows_by_hand():
    """The square turned by 90 deg and moved to (10, -5); the probe centre 7 mm outside the
    face whose outward normal is now +y (world): D = 7 - (r + offset); a force 20 deg off
    that normal lies 20 - atan(0.25) deg outside the cone, one 10 deg off lies inside (0)."""
    f = probe_observation_function(4)
    q = [10.0, -5.0, math.pi / 2]
    probe = [10.0 + 12.0, -5.0 + 57.0]  # 7 mm beyond the face y = 45 + ... (+y side)
    for deg, cone in ((20.0, math.radians(20.0) - math.atan(0.25)), (-10.0, 0.0)):
        a = math.radians(deg)
        z = [*probe, -math.sin(a), math.cos(a)]  # +y turned by deg
        d, c = f(q, SQUARE, z, 0.05, 1.0, 0.5, 4.5, 0.25, 0.1)
        assert float(d) == pytest.approx(7.0 - 4.5 - 0.5, abs=1e-6)
        assert float(c) == pytest.approx(cone, abs=1e-9)
    # no force measured (a zero direction): no cone information
    assert float(f(q, SQUARE, [*probe, 0.0, 0.0], 0.05, 1.0, 0.0, 4.5, 0.25, 0.1)[1]) == 0.0


def test_the_probe_step_pushes_at_the_outline_point_along_its_normal():
    """One raw step: the push of the probe at the contact and normal computed by hand (the
    face x = 50 of the square at pose (3, 4, 0.1), the probe 5 mm out, 20 mm up the face)
    equals mechanics.push_twist there; a chain of two steps is the step applied twice."""
    q = np.array([3.0, 4.0, 0.1])
    c, s = math.cos(q[2]), math.sin(q[2])
    local = np.array([55.0, 20.0])
    probe = q[:2] + [c * local[0] - s * local[1], s * local[0] + c * local[1]]
    r = [c * 50.0 - s * 20.0, s * 50.0 + c * 20.0]  # contact minus the pose's origin
    n = [c, s]
    v = [-0.3 * c + 0.1 * s, -0.3 * s - 0.1 * c]  # into the face and a little along it
    tw = push_twist(r[0], r[1], n[0], n[1], v[0], v[1], 40.0, 0.25).twist
    expect = step_pose(q[0], q[1], q[2], tw)
    step = [probe[0], probe[1], 0.0, 0.0, v[0], v[1]]
    got = np.asarray(probe_step_function(4)(q, 40.0, 0.25, SQUARE, 0.05, step)).ravel()
    np.testing.assert_allclose(got, expect, atol=1e-7)
    second = np.asarray(probe_step_function(4)(got, 40.0, 0.25, SQUARE, 0.05, step)).ravel()
    k, lo = probe_motion_gap_function(4, 2)(q, second, 40.0, 0.25, SQUARE, 0.05, step + step)
    np.testing.assert_allclose(np.r_[np.asarray(k).ravel(), float(lo)], 0.0, atol=1e-9)


class _Said(logging.Handler):
    """The messages of one logger (on it directly: the CLI's set-up may stop propagation)."""

    def __init__(self) -> None:
        super().__init__(logging.INFO)
        self.said: list[str] = []

    def emit(self, record: logging.LogRecord) -> None:
        self.said.append(record.getMessage())


def test_probe_contacts_recover_the_pose_under_a_biased_force(square_yaml: Path) -> None:
    """The square's simulated log (mu_c 0.25: a cone of 14 deg) with the force and the
    logged normals turned by 6 deg (as friction turns a sliding probe's force): the log's
    normals put the poses several mm and degrees off; with the contacts from the probe the
    force only bounds the normal and the poses come back within a fifth of that."""
    base = load_problem(square_yaml, OVERRIDES)
    log, truth, _ = load_data(base)
    bias = _turn(log.normal, 6.0)
    biased = replace(log, normal=bias, contact=log.probe - base.probe.radius * bias,
                     force=3.0 * bias)
    plain = estimate(base, biased, truth)
    logger, handler = logging.getLogger("tactile_nlp.estimate.stages"), _Said()
    level = logger.level
    logger.addHandler(handler)
    logger.setLevel(logging.INFO)
    try:
        probe = estimate(load_problem(square_yaml, OVERRIDES + ["estimation.contacts=probe"]
                                      + NO_FORCE_CHECK), biased, truth)
    finally:
        logger.removeHandler(handler)
        logger.setLevel(level)
    assert probe.solve.success
    # the two runs of the stages say which is which (not "stage 1 of 1" twice)
    said = [m for m in handler.said if " knots, " in m]
    assert said[0].startswith("the start, contacts fixed: stage 1 of ")
    assert said[-1].startswith("contacts from the probe: stage ")
    assert set(probe.nlp.residual_blocks) >= {"D_probe", "K_probe", "L_probe", "cone"}
    assert not {"D", "G", "K", "L"} & set(probe.nlp.residual_blocks)
    for key in ("translation_rmse_mm", "rotation_rmse_deg"):
        assert plain.metrics[key] > 2.0, key
        assert probe.metrics[key] < 0.2 * plain.metrics[key], key
    assert probe.metrics["translation_rmse_mm"] < 0.5
    assert probe.metrics["rotation_rmse_deg"] < 0.5


def test_probe_contacts_need_mode_p_and_no_outline_normal_passes(square_yaml: Path) -> None:
    with pytest.raises(ProblemError, match="needs estimation.mode P"):
        load_problem(square_yaml, ["estimation.contacts=probe"])
    with pytest.raises(ProblemError, match="no fixed normals"):
        load_problem(square_yaml, OVERRIDES + ["estimation.contacts=probe",
                                               "estimation.outline_normals.passes=2"])


MIT = shared_dir() / "data" / "mit-push"


@pytest.mark.skipif(not (MIT / "h5").is_dir(), reason=f"{MIT} (the shared MIT data) is absent")
@pytest.mark.parametrize("profile,torque", [(False, False), (True, False), (True, True)])
def test_moving_the_vicon_poses_after_the_first_sample_changes_no_input(tmp_path, profile,
                                                                        torque):
    """A real hex push imported truth-free and solved with contacts from the probe (set
    by hand; with a profile the import's default, with the push's own offset and the
    Cauchy cone; and with the normals from the sensor's torque, the cone term on them):
    the Vicon poses after the first sample moved by 1 mm and 1 deg change neither the
    NLP's parameters nor its start and bounds (the Vicon's first pose is the held start)."""
    from tactile_nlp.cli import main
    from tactile_nlp.config.physics_profile import PhysicsProfile, save_profile

    f = next(iter(sorted((MIT / "h5").glob("*shape=hex*.h5"))))
    extra: list[str] = []
    if profile:
        save_profile(PhysicsProfile(c_scale=1.05, mu_c=0.45, probe_offset_mm=0.8, extra={
            "between_pushes": {"probe_offset_sd_mm": 0.7, "cone_scale_deg": 2.8}}),
            tmp_path / "p.yaml")
        extra = ["--physics", str(tmp_path / "p.yaml")]
    over = [] if profile else ["estimation.contacts=probe"]
    if torque:
        extra += ["--normals", "force_torque"]
        over += ["estimation.cone_direction=normal", "estimation.cone_mu_c=0.07"]
    assert main(["import", "mit-push", str(f), "--out", str(tmp_path / "imp"), *extra]) == 0
    problem = load_problem(tmp_path / "imp" / "problem.yaml", over)
    assert problem.estimation.contacts == "probe"
    assert problem.estimation.cone_direction == ("normal" if torque else "force")
    if profile:
        assert problem.estimation.cone_robust == "cauchy"
        assert problem.estimation.physics.probe_offset == "free"
    log, truth, _ = load_data(problem)
    moved = truth.poses.copy()
    moved[1:] += [1.0, -1.0, math.radians(1.0)]
    inputs = []
    for poses in (truth.poses, moved):
        t = replace(truth, poses=poses)
        lg = replace(log, true_pose=poses)
        prep = _prepare(problem, lg, t, None)
        assert prep.nlp.structure.probe_contacts
        inputs.append(_start(problem, prep, t, None))
    for a, b in zip(*inputs):
        np.testing.assert_array_equal(a, b)


def test_the_cone_row_through_a_robust_loss_by_hand():
    """A force 30 deg off the normal (mu_c 0.25): the excess e = 30 deg - atan(0.25); Huber
    at scale s keeps e below s and gives s sqrt(2 e / s - 1) beyond; Cauchy s sqrt(log(1 +
    (e / s)^2)); a force inside the cone is 0 under every loss."""
    q = [10.0, -5.0, math.pi / 2]
    probe = [22.0, 52.0]
    s = math.radians(5.0)
    e = math.radians(30.0) - math.atan(0.25)
    for kind, want in (("none", e), ("huber", s * math.sqrt(2 * e / s - 1)),
                       ("cauchy", s * math.sqrt(math.log1p((e / s) ** 2)))):
        f = probe_observation_function(4, "none", kind)
        for deg, cone in ((30.0, want), (10.0, 0.0)):
            a = math.radians(deg)
            z = [*probe, -math.sin(a), math.cos(a)]
            assert float(f(q, SQUARE, z, 0.05, 1.0, 0.0, 4.5, 0.25, s)[1]) == pytest.approx(
                cone, abs=1e-9), (kind, deg)


def test_a_known_offset_and_forces_outside_the_cone_are_recovered(square_yaml: Path) -> None:
    """The square's simulated log with the probe centres 1.2 mm further out than the radius
    the estimator believes (a probe-radius offset) and the force at every tenth knot turned
    50 deg (far outside the 14 deg cone: a force that is not the contact's), solved with the
    real pushes' rotation weight (L 1000). Alone, the offset is recovered within 0.15 mm and
    the poses within 0.5 mm / 0.5 deg. With the outliers, the quadratic cone term and the
    offset known (0) are 9 mm off; each push's own offset (free, prior sd 1 mm) with the
    cone through a Cauchy loss recovers the offset within 0.15 mm and the poses within 1 mm
    / 1.5 deg, an eighth of that."""
    base = load_problem(square_yaml, OVERRIDES)
    log, truth, _ = load_data(base)
    on = log.in_contact.astype(bool)
    probe = log.probe.copy()
    probe[on] += 1.2 * log.normal[on]
    common = OVERRIDES + ["estimation.contacts=probe", "estimation.weights.L=1000",
                          *NO_FORCE_CHECK]
    free = ["estimation.physics.probe_offset=free", "estimation.weights.offset_prior=1"]
    offset_only = estimate(load_problem(square_yaml, common + free),
                           replace(log, probe=probe), truth)
    assert offset_only.physics["probe_offset"] == pytest.approx(1.2, abs=0.15)
    assert offset_only.metrics["translation_rmse_mm"] < 0.5
    assert offset_only.metrics["rotation_rmse_deg"] < 0.5
    force = 3.0 * np.nan_to_num(log.normal)
    rows = offset_only.knots[::10]
    force[rows] = 3.0 * _turn(log.normal[rows], 50.0)
    moved = replace(log, probe=probe, force=force)
    plain = estimate(load_problem(square_yaml, common), moved, truth)
    robust = estimate(load_problem(square_yaml, common + free + [
        "estimation.cone_robust=cauchy", "estimation.cone_scale_deg=3"]), moved, truth)
    assert robust.solve.success
    assert robust.physics["probe_offset"] == pytest.approx(1.2, abs=0.15)
    assert robust.metrics["translation_rmse_mm"] < 1.0
    assert robust.metrics["rotation_rmse_deg"] < 1.5
    for key in ("translation_rmse_mm", "rotation_rmse_deg"):
        assert plain.metrics[key] > 8 * robust.metrics[key], key


def test_the_force_check_refuses_a_force_the_object_does_not_move_along(square_yaml):
    """The simulated square slides on its probe (mu_c 0.25): its centroid moves along the
    contact force, on the cone's edge, 11 deg (displacement-weighted mean) off the normal.
    A force logged along the normal turned 6 deg further is 16.5 deg off the true motion,
    past the check's limit: the check reads the force as the contact's, as a force
    sensor gives it (the tests above turn it off for that reason)."""
    from tactile_nlp.estimate.plausibility import (
        FORCE_ANGLE_DEG,
        FORCE_STEP_MM,
        force_motion_angles,
    )

    base = load_problem(square_yaml, OVERRIDES)
    log, truth, _ = load_data(base)
    k = np.arange(0, len(log.probe), 25)

    def mean_deg(force: np.ndarray) -> float:
        ang, step = force_motion_angles(truth.poses[k], range(len(k) - 1), force[k])
        keep = step >= FORCE_STEP_MM
        return float(np.degrees(np.sum(ang[keep] * step[keep]) / np.sum(step[keep])))

    assert mean_deg(3.0 * log.normal) == pytest.approx(11.1, abs=0.5)
    assert mean_deg(3.0 * _turn(log.normal, 6.0)) > FORCE_ANGLE_DEG


def test_the_solve_runs_the_force_check_on_a_logs_force_stream(square_yaml):
    """The pipeline hands the log's force stream and estimation.force_check_deg to the
    check: a force along the normals (11 deg off the square's motion) passes, one turned
    40 deg refuses the estimate (code "force", no success), and null turns the check off."""
    base = load_problem(square_yaml, OVERRIDES)
    log, truth, _ = load_data(base)
    along = estimate(base, replace(log, force=3.0 * log.normal), truth)
    assert along.plausibility.force_motion_deg == pytest.approx(11.1, abs=3.0)
    assert "force" not in along.plausibility.codes
    turned = replace(log, force=3.0 * _turn(log.normal, 40.0))
    refused = estimate(base, turned, truth)
    assert "force" in refused.plausibility.codes and not refused.solve.success
    off = estimate(load_problem(square_yaml, OVERRIDES + NO_FORCE_CHECK), turned, truth)
    assert off.plausibility.force_motion_deg is None and "force" not in off.plausibility.codes


def test_the_cone_term_measures_the_logs_normals_with_cone_direction_normal(square_yaml):
    """estimation.cone_direction: the probe NLP's measured direction at the knots is the
    force's (force, the default) or the log's normal (normal: e.g. an import's normals from
    the sensor's torque); the contact point never comes from the log."""
    from tactile_nlp.nlp.formulation import probe_data

    base = load_problem(square_yaml, OVERRIDES)
    log, _, _ = load_data(base)
    turned = replace(log, force=3.0 * _turn(log.normal, 20.0))
    by_force = probe_data(turned, 25)
    by_normal = probe_data(turned, 25, direction="normal")
    np.testing.assert_allclose(by_force.normal, _turn(by_normal.normal, 20.0), atol=1e-9)
    np.testing.assert_allclose(by_normal.normal, log.normal[by_normal.knots], atol=1e-12)
    np.testing.assert_array_equal(by_normal.contact, log.probe[by_normal.knots])
    with pytest.raises(ValueError, match="force or normal"):
        probe_data(turned, 25, direction="torque")
    problem = load_problem(square_yaml, OVERRIDES + ["estimation.contacts=probe",
                                                     "estimation.cone_direction=normal"])
    assert problem.estimation.cone_direction == "normal"
