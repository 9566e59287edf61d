"""tactile_nlp.posterior.uncertainty: the posterior of real solves (null-space method against the
dense
reference, the gauge, the motion model's noise against independent derivations), the
record's shapes and units, settings, the pipeline and a partial log."""

from __future__ import annotations

import json

import casadi as ca
import numpy as np
import pytest

from tactile_nlp.base.record import Result
from tactile_nlp.config.estimation_settings import SensorNoiseSpec
from tactile_nlp.config.problem import load_problem
from tactile_nlp.estimate.pipeline import estimate, load_data, summary
from tactile_nlp.model.geometry import polygon_centroid, to_object
from tactile_nlp.posterior import uncertainty as U

NOISY = ["data.simulate.noise.contact_mm=0.5"]
# the square's log cut after 1,200 steps of 0.2 mm: the probe has gone along the bottom and
# the right side; the top is touched near its right end only, the left side never
PARTIAL = ["data.simulate.steps=1200", "estimation.subsample=10",
           "estimation.initial_guess.kind=truth+noise", "data.simulate.noise.contact_mm=0.5"]


def _solve(square_yaml, overrides):
    problem = load_problem(square_yaml, overrides)
    log, truth, _ = load_data(problem)
    return problem, log, truth, estimate(problem, log, truth)


@pytest.fixture(scope="module")
def short_noisy(square_yaml, short_overrides):
    """The square's short log (T = 250) with 0.5 mm contact noise, solved."""
    return _solve(square_yaml, short_overrides + NOISY)


def _dense(res, spec, monkeypatch):
    monkeypatch.setattr(U, "MAX_TANGENT_DIM", 0)  # forces the dense method
    try:
        return U.posterior(res.nlp, res.solve.x, res.p, res.lbx, res.ubx, spec)
    finally:
        monkeypatch.undo()


@pytest.mark.parametrize("spec", [SensorNoiseSpec(), SensorNoiseSpec(contact_mm=0.5,
                                                                     motion_pct=10.0)])
def test_nullspace_method_equals_the_dense_reference(short_noisy, spec, monkeypatch):
    res = short_noisy[3]
    post = U.posterior(res.nlp, res.solve.x, res.p, res.lbx, res.ubx, spec)
    ref = _dense(res, spec, monkeypatch)
    assert (post.method, ref.method) == ("nullspace", "dense")
    scale = np.max(np.abs(ref.pose_cov()))
    np.testing.assert_allclose(post.pose_cov(), ref.pose_cov(), atol=1e-9 * scale)
    np.testing.assert_allclose(post.shape_cov(), ref.shape_cov(),
                               atol=1e-9 * np.max(np.abs(ref.shape_cov())))
    idx = [3, 40, 41, 300, 700]
    np.testing.assert_allclose(post.covariance(idx), ref.covariance(idx),
                               atol=1e-9 * np.max(np.abs(ref.covariance(idx))))
    assert post.components == pytest.approx(ref.components)


def test_no_variance_along_the_gauge(short_noisy):
    """theta_0 is fixed, the centroid is constrained: neither varies."""
    res = short_noisy[3]
    post = res.posterior
    N = len(res.shape)
    C = post.covariance(np.arange(2 * N))
    f = ca.Function("c", [s := ca.SX.sym("s", N, 2)], [ca.jacobian(ca.vertcat(
        *polygon_centroid(s)), ca.vec(s))])
    G = np.asarray(f(res.shape).full())
    assert np.max(np.abs(G @ C @ G.T)) < 1e-10 * np.max(np.abs(C))
    assert np.all(post.pose_cov()[0, 2] == 0.0)
    assert np.all(post.pose_cov()[1:, 2, 2] > 0)


def test_record_shapes_units_and_json(short_noisy):
    problem, log, truth, res = short_noisy
    rec = json.loads(json.dumps(summary(problem, res, 1.0)))["uncertainty"]
    N, T = len(res.shape), len(res.knots)
    sc = np.array(rec["shape_cov"])
    assert sc.shape == (N, 2, 2)
    np.testing.assert_allclose(sc, np.swapaxes(sc, 1, 2))
    assert np.all(np.linalg.eigvalsh(sc) > 0)
    ps = np.array(rec["poses_std"])
    assert ps.shape == (T, 3) and ps[0, 2] == 0.0
    # units: mm for x, y (a fraction of a mm for 0.5 mm noise), rad for theta (degrees would
    # be 57 times larger)
    assert 0.005 < ps[:, :2].mean() < 0.5 and 1e-5 < ps[1:, 2].mean() < 0.01
    assert rec["residual_std"]["D"] == pytest.approx(0.5, rel=0.15)  # mm: the contact noise
    assert rec["residual_std_source"] == {"D": "data", "G": "data", "S": "data", "F": "prior"}
    assert rec["propagated_noise"]["contact_mm"] == pytest.approx(rec["residual_std"]["D"])
    assert len(rec["shape_normal_std"]) == N and rec["globals_std"] == {}
    assert rec["stationarity_sigma"] < U.STATIONARITY_WARN
    again = Result.from_dict(summary(problem, res, 1.0)).uncertainty
    assert again.poses_std == rec["poses_std"]


def test_free_c_gets_its_standard_deviation(square_yaml, short_overrides):
    problem, log, truth, res = _solve(
        square_yaml, short_overrides + NOISY + ["estimation.limit_surface=free",
                                                "estimation.initial_guess.kind=truth"])
    std = res.uncertainty.globals_std
    assert set(std) == {"c"}
    assert 0 < std["c"] < 0.05 * res.c  # mm, identified by the pushes


def test_noise_from_the_settings(short_noisy):
    res = short_noisy[3]
    spec = SensorNoiseSpec(contact_mm=0.8, normal_deg=2.0)
    post = U.posterior(res.nlp, res.solve.x, res.p, res.lbx, res.ubx, spec)
    rec = U.summary(post, res.shape, {})
    assert rec.residual_std["D"] == pytest.approx(0.8)
    assert rec.residual_std["G"] == pytest.approx(np.deg2rad(2.0))
    assert rec.residual_std_source == {"D": "settings", "G": "settings", "S": "data",
                                      "F": "prior"}
    assert rec.propagated_noise == pytest.approx({"contact_mm": 0.8, "normal_deg": 2.0,
                                                  "motion_pct": 0.0})
    # more noise assumed, more variance (the data's D component is about 0.5 mm)
    assert np.all(post.pose_cov()[1:, 0, 0] > res.posterior.pose_cov()[1:, 0, 0])


def test_marginal_information(short_noisy):
    post = short_noisy[3].posterior
    lay = short_noisy[3].nlp.layout
    q = lay.pose_slice.start + 3 * 10 + np.arange(3)
    info, null = post.marginal_information(q)
    np.testing.assert_allclose(info @ post.covariance(q), np.eye(3), atol=1e-8)
    assert null.shape == (3, 0)
    N = lay.n_points
    info, null = post.marginal_information(np.arange(2 * N))
    assert null.shape == (2 * N, 2)  # the centroid's two directions carry no variance
    C = post.covariance(np.arange(2 * N))
    np.testing.assert_allclose(info @ C @ info, info, atol=1e-8 * np.max(np.abs(info)))
    res = short_noisy[3]
    # the pipeline's posterior is the robust one (estimation.uncertainty.method's default)
    one_call = U.information(res.nlp, res.solve.x, res.p, res.lbx, res.ubx, q,
                             method="robust")
    np.testing.assert_allclose(one_call[0], post.marginal_information(q)[0], rtol=1e-10)
    w = post.row_weights()
    assert w.shape == post.linearization.r.shape and np.all(w > 0)


def test_soft_motion_banded_equals_dense(square_yaml, short_overrides):
    """Soft motion (no chain): ``banded`` is the posterior H^-1 of the variance-component
    weights, H = Z^T J^T diag(1 / s_g^2) J Z; against that inverse computed densely."""
    from tactile_nlp.posterior.covariance import dense_tangent

    # an iterate, not the minimum: the identity holds at any linearisation point (the solve
    # from the truth stalls near its minimum: 400 iterations for the last 0.5 % of the cost)
    res = _solve(square_yaml, short_overrides + NOISY + [
        "estimation.motion=soft", "estimation.initial_guess.kind=truth",
        "estimation.uncertainty.enabled=false", "estimation.solver.max_iter=50"])[3]
    post = U.posterior(res.nlp, res.solve.x, res.p, res.lbx, res.ubx)
    assert post.method == "banded"
    lin = U.linearize(res.nlp, res.solve.x, res.p, res.lbx, res.ubx)
    w = 1.0 / U._row_variances(lin, post.components)
    J, Z = lin.J.dense(), dense_tangent(lin)
    C = Z @ np.linalg.inv(Z.T @ (J.T * w) @ J @ Z) @ Z.T
    P = lin.poses
    tol = 1e-9 * np.max(np.abs(C))
    np.testing.assert_allclose(post.pose_cov(), C[P[:, :, None], P[:, None, :]], atol=tol)
    idx = np.r_[np.arange(2 * res.nlp.layout.n_points), P[7]]
    np.testing.assert_allclose(post.covariance(idx), C[np.ix_(idx, idx)], atol=tol)


def test_partial_log_unseen_side_has_larger_normal_variance(square_yaml):
    problem, log, truth, res = _solve(square_yaml, PARTIAL)
    assert res.uncertainty is not None, res.warnings
    contacts = np.array([to_object(log.contact[k][None], q)[0]
                         for k, q in zip(res.knots, res.poses)])
    d = np.min(np.linalg.norm(res.shape[:, None, :] - contacts[None], axis=2), axis=1)
    seen, unseen = d < 2.0, d > 40.0
    assert seen.sum() >= 3 and unseen.sum() >= 2
    obj = np.array(res.uncertainty.shape_normal_std)
    assert obj[unseen].mean() > 2 * obj[seen].mean()
    t = len(res.knots) // 2
    W = res.posterior.world_shape_cov(t, res.shape, res.poses[t])
    c, s = np.cos(res.poses[t, 2]), np.sin(res.poses[t, 2])
    n = U.vertex_normals(res.shape) @ np.array([[c, -s], [s, c]]).T
    world = np.sqrt(np.einsum("ni,nij,nj->n", n, W, n))
    assert world[unseen].mean() > 10 * world[seen].mean()  # the frame's own doubt cancels


def test_pipeline_switch_and_unidentified_estimate(square_yaml, tiny_overrides):
    # without the motion model (soft, K = L = 0) a contact pins a pose only along its normal:
    # each pose may slide along its edge, so the estimate is not identified
    # (singular at every iterate: 20 iterations a solve, not the recovery's 6 x 500)
    no_motion = ["estimation.motion=soft", "estimation.weights.K=0", "estimation.weights.L=0",
                 "estimation.solver.max_iter=20"]
    problem, log, truth, res = _solve(square_yaml, tiny_overrides + NOISY + no_motion)
    assert res.uncertainty is None
    assert any(w.startswith("uncertainty not computed: the information is singular")
               for w in res.warnings)
    problem, log, truth, res = _solve(square_yaml, tiny_overrides + NOISY + [
        "estimation.uncertainty.enabled=false", "estimation.solver.max_iter=20"])
    assert res.uncertainty is None and "uncertainty" not in summary(problem, res, 1.0)
    assert not any("uncertainty" in w for w in res.warnings)


def test_truth_in_gauge_and_normal_errors(square):
    poses = np.array([[1.0, 2.0, 0.3], [2.0, 2.5, 0.4]])
    true = np.array([[1.0, 2.0, 0.1], [2.0, 2.5, 0.25]])
    g = U.truth_in_gauge(true, poses)
    np.testing.assert_allclose(g, [[1.0, 2.0, 0.3], [2.0, 2.5, 0.45]])
    outline = U.shape_in_gauge(square, true, poses)  # turned by 0.1 - 0.3
    np.testing.assert_allclose(outline, [[np.cos(-0.2) * x - np.sin(-0.2) * y,
                                          np.sin(-0.2) * x + np.cos(-0.2) * y]
                                         for x, y in square])
    shape = np.array([[-50.0, -50.0], [0.0, -51.0], [51.0, -50.0], [50.0, 0.0],
                      [50.0, 50.0], [0.0, 50.0], [-50.0, 50.0], [-49.0, 0.0]])
    err, nrm = U.normal_errors(shape, np.asarray(square))
    np.testing.assert_allclose(err[[1, 3, 5, 7]], [1.0, 0.0, 0.0, -1.0], atol=1e-12)
    np.testing.assert_allclose(nrm[1], [0.0, -1.0], atol=1e-12)
    # a corner: compared with the vertex along the estimated outline's normal there
    n = U.vertex_normals(shape)[2]
    np.testing.assert_allclose(nrm[2], n)
    assert err[2] == pytest.approx(np.dot([1.0, 0.0], n))


@pytest.mark.parametrize("mode", ["P", "S"])
def test_known_shape_or_poses_have_no_variance(square_yaml, short_overrides, mode):
    """Mode P fixes the shape (then theta_0 is free: the known outline fixes the frame),
    mode S the poses: what is known has no variance, the rest has."""
    res = _solve(square_yaml, short_overrides + NOISY + [f"estimation.mode={mode}"])[3]
    u = res.uncertainty
    assert u is not None and u.method == "nullspace", res.warnings
    poses_std, shape_std = np.array(u.poses_std), np.array(u.shape_normal_std)
    if mode == "P":
        assert np.all(shape_std == 0) and np.all(poses_std > 0)
    else:
        assert np.all(poses_std == 0) and np.all(shape_std > 0)


def test_a_step_under_one_standard_deviation_is_no_warning():
    """The default job leaves about 0.8 sd: information (result.json), not a warning."""
    assert U.stationarity_warning(0.78) is None
    assert U.stationarity_warning(float("nan")) is None
    assert "not stationary: a Gauss-Newton step of 2.2 standard" in U.stationarity_warning(2.2)
