"""The symbolic NLP: each residual block on hand-built cases, and symbolic vs numeric models."""

from __future__ import annotations

import math
from dataclasses import replace

import casadi as ca
import numpy as np
import pytest

from tactile_nlp.data.contact_log import ContactLog
from tactile_nlp.data.simulator import contour_following
from tactile_nlp.estimate.initial_guess import dead_reckoning_poses, resample_polygon
from tactile_nlp.model.geometry import point_polygon_distance, regular_polygon
from tactile_nlp.model.mechanics import limit_surface_c
from tactile_nlp.nlp.formulation import build, parameter_values, prepare_data
from tactile_nlp.nlp.functions import observation_function, prediction_function, spacing_residuals
from tactile_nlp.nlp.layout import Structure
from tactile_nlp.nlp.terms import WEIGHT_KEYS
from tactile_nlp.nlp.terms import WEIGHTS as REGISTRY_WEIGHTS

WEIGHTS = {w.key: w.default for w in REGISTRY_WEIGHTS}  # the paper's D, G, K, L, S and more


@pytest.fixture(scope="module")
def short_log(square_log) -> tuple[ContactLog, float]:
    log, info = square_log(1200)
    return log, info.c


def _obs(shape, pose, contact, normal, tau=0.3, kind="weighted"):
    f = observation_function(len(shape), kind)
    d, g = f(pose, shape, np.r_[contact, normal], tau, 1.0, 0.0)
    return float(d), np.asarray(g).ravel()


def test_point_on_edge_has_zero_D_and_G(square):
    d, g = _obs(square, [0, 0, 0], [10.0, -50.0], [0.0, -1.0])
    assert abs(d) < 1e-9
    np.testing.assert_allclose(g, 0.0, atol=1e-9)


def test_D_is_the_distance_in_the_object_frame_of_the_pose(square):
    # the object is turned by 90 deg and shifted: the world point (x0 + 60, y0) is 10 mm
    # outside the edge that now faces +x
    pose = [7.0, -3.0, np.pi / 2]
    d, _ = _obs(square, pose, [7.0 + 60.0, -3.0], [1.0, 0.0])
    assert d == pytest.approx(10.0, abs=1e-6)
    # a point inside: signed distance is negative
    d_in, _ = _obs(square, pose, [7.0 + 45.0, -3.0], [1.0, 0.0])
    assert d_in == pytest.approx(-5.0, abs=1e-6)


def test_G_is_observed_minus_edge_normal(square):
    ang = np.deg2rad(20)
    n_obs = np.array([np.sin(ang), -np.cos(ang)])  # bottom edge normal turned by 20 deg
    _, g = _obs(square, [0, 0, 0], [0.0, -50.0], n_obs)
    np.testing.assert_allclose(g, n_obs - np.array([0.0, -1.0]), atol=1e-9)


@pytest.mark.parametrize("kind", ["weighted", "logsumexp"])
def test_softmin_tends_to_the_hard_distance(square, kind):
    rng = np.random.default_rng(3)
    pts = rng.uniform(-80, 80, size=(20, 2))
    pts = pts[np.max(np.abs(pts), axis=1) > 52]  # outside the square
    hard = point_polygon_distance(pts, square)
    for tau, tol in [(3.0, 2.5), (0.3, 0.25), (0.01, 0.01)]:
        soft = np.array([_obs(square, [0, 0, 0], p, [0, 1], tau=tau, kind=kind)[0] for p in pts])
        assert np.max(np.abs(soft - hard)) < tol, (kind, tau)


def test_spacing_prior_zero_for_a_rotated_regular_polygon_only(square):
    s = ca.SX.sym("s", 8, 2)
    f = ca.Function("S", [s], [spacing_residuals(s)])
    for phase in (0.0, 0.3, 1.1):
        np.testing.assert_allclose(np.asarray(f(regular_polygon(8, 40.0, phase))), 0, atol=1e-9)
    irregular = regular_polygon(8, 40.0)
    irregular[0] += [5.0, 0.0]
    assert np.max(np.abs(np.asarray(f(irregular)))) > 0.5
    # resampled square with corners and midpoints: all edges 50 mm -> zero too
    np.testing.assert_allclose(np.asarray(f(resample_polygon(square, 8))), 0, atol=1e-9)


def test_prepare_data_knots_and_gaps(short_log):
    log, _ = short_log
    data = prepare_data(log, 25)
    assert list(data.knots[:3]) == [0, 25, 50] and len(data.knots) == 1200 // 25
    assert data.steps.shape == (len(data.knots) - 1, 25, 6)
    assert data.motion_intervals == tuple(range(len(data.knots) - 1))
    single = prepare_data(log, 25, "single")
    assert single.steps.shape[1] == 1
    # a gap of 100 rows in the log: the interval across it has no motion term
    keep = np.ones(len(log), bool)
    keep[300:400] = False
    gapped = ContactLog(log.t[keep], log.probe[keep], log.contact[keep], log.normal[keep],
                        log.true_pose[keep])
    g = prepare_data(gapped, 25)
    missing = set(range(len(g.knots) - 1)) - set(g.motion_intervals)
    assert len(missing) == 1 and g.cut_intervals == tuple(missing)  # cut: the gap prior only
    j = missing.pop()
    assert g.knots[j] < 300 <= g.knots[j + 1]
    # its travel bound: the probe's path there, at least its median speed over the gap
    step = np.hypot(*np.diff(log.probe, axis=0).T)
    assert g.travel[j] >= 0.99 * np.median(step) * 125


def test_symbolic_prediction_equals_numeric_dead_reckoning(short_log):
    log, c = short_log
    data = prepare_data(log, 25)
    f = prediction_function(25)
    raw = dead_reckoning_poses(log.contact, log.normal, log.probe, log.true_pose[0], c, 0.25)
    q = log.true_pose[0]
    for j in range(len(data.knots) - 1):
        q = np.asarray(f(q, c, 0.25, 0.0, data.steps[j].ravel())).ravel()
        np.testing.assert_allclose(q, raw[data.knots[j + 1]], atol=1e-9)
    # and the model reproduces the simulator's truth closely (see exploration docstring)
    assert np.max(np.abs(raw[:, :2] - log.true_pose[:, :2])) < 0.05


def _nlp_at_truth(log, c, square, motion="hard", hessian="gauss-newton"):
    data = prepare_data(log, 25)
    nlp = build(Structure(8, data.n_knots, 25, motion=motion, hessian=hessian))
    lay = nlp.layout
    p = lay.pack_p(data, WEIGHTS, **parameter_values(0.3, 0.25))
    shape = resample_polygon(square, 8)
    x = lay.pack_x(shape, log.true_pose[data.knots], float(limit_surface_c(shape)))
    return nlp, x, p


def test_truth_nearly_satisfies_the_hard_motion_constraints(square, short_log):
    log, c = short_log
    nlp, x, p = _nlp_at_truth(log, c, square)
    g_fun = ca.Function("g", [nlp.x, nlp.p], [nlp.g])
    g = np.asarray(g_fun(x, p)).ravel()
    T = nlp.layout.n_knots
    assert g.shape == (3 * (T - 1) + 2,)  # motion, centroid
    assert np.max(np.abs(g)) < 5e-3  # mm / rad over 25 raw steps
    c_fun = ca.Function("c", [nlp.x, nlp.p], [nlp.c_expr])
    assert float(c_fun(x, p)) == pytest.approx(float(limit_surface_c(square)), rel=1e-9)


def test_a_lifted_c_is_a_variable_tied_to_the_shape_by_one_constraint(square, short_log):
    log, _ = short_log
    data = prepare_data(log, 25)
    nlp = build(Structure(8, data.n_knots, 25, lift_c=True))
    lay = nlp.layout
    p = lay.pack_p(data, WEIGHTS, **parameter_values(0.3, 0.25, c_scale=1.1))
    shape = resample_polygon(square, 8)
    c = 1.1 * float(limit_surface_c(shape))
    x = lay.pack_x(shape, log.true_pose[data.knots], c)
    g_fun = ca.Function("g", [nlp.x, nlp.p], [nlp.g])
    assert nlp.g.shape[0] == 3 * (data.n_knots - 1) + 2 + 1  # motion, centroid, c = c(shape)
    row = nlp.constraint_blocks["limit_surface"]
    assert np.asarray(g_fun(x, p)).ravel()[row] == pytest.approx([0.0], abs=1e-9)
    x[lay.global_index("c")] += 0.5
    assert np.asarray(g_fun(x, p)).ravel()[row] == pytest.approx([0.5], abs=1e-9)  # mm


def test_c_scale_multiplies_a_c_of_the_shape(square, short_log):
    log, _ = short_log
    data = prepare_data(log, 25)
    nlp = build(Structure(8, data.n_knots, 25))
    lay = nlp.layout
    shape = resample_polygon(square, 8)
    x = lay.pack_x(shape, log.true_pose[data.knots])
    c_fun = ca.Function("c", [nlp.x, nlp.p], [nlp.c_expr])
    for scale in (1.0, 1.15):
        p = lay.pack_p(data, WEIGHTS, **parameter_values(0.3, 0.25, c_scale=scale))
        assert float(c_fun(x, p)) == pytest.approx(scale * float(limit_surface_c(shape)),
                                                    rel=1e-12)


def test_soft_blocks_and_weights(square, short_log):
    log, c = short_log
    nlp, x, p = _nlp_at_truth(log, c, square, motion="soft")
    T = nlp.layout.n_knots
    sizes = {k: s.stop - s.start for k, s in nlp.residual_blocks.items()}
    assert sizes == {"D": T, "G": 2 * T, "K": 2 * (T - 1), "L": T - 1, "S": 8}
    assert nlp.g.shape[0] == 2  # only the centroid gauge
    r = np.asarray(nlp.residual_function()(x, p)).ravel()
    f = float(ca.Function("f", [nlp.x, nlp.p], [nlp.f])(x, p))
    assert f == pytest.approx(np.sum(r**2))
    # a zero weight removes a block's contribution; weights are parameters (no rebuild)
    lay = nlp.layout
    p0 = p.copy()
    p0[lay.p_fields["weights"]] = [{**WEIGHTS, "G": 0.0}[k] for k in WEIGHT_KEYS]
    r0 = np.asarray(nlp.residual_function()(x, p0)).ravel()
    np.testing.assert_allclose(r0[nlp.residual_blocks["G"]], 0.0)
    np.testing.assert_allclose(r0[nlp.residual_blocks["D"]], r[nlp.residual_blocks["D"]])


def test_gauss_newton_hessian_is_2JtJ(square, short_log):
    log, c = short_log
    nlp, x, p = _nlp_at_truth(log, c, square, motion="soft")
    x = x + np.random.default_rng(0).normal(0, 0.5, x.shape)
    J = ca.Function("J", [nlp.x, nlp.p], [ca.jacobian(nlp.residuals, nlp.x)])
    Jn = np.asarray(J(x, p).full())
    H = np.asarray(nlp.hess_lag(x, p, 0.7, np.zeros(nlp.g.shape[0])).full())
    np.testing.assert_allclose(H, np.triu(2 * 0.7 * Jn.T @ Jn), rtol=1e-9, atol=1e-9)


def test_hard_mode_drops_constraints_of_zero_weights(short_log):
    log, _ = short_log
    data = prepare_data(log, 25)
    T = data.n_knots
    only_angle = build(Structure(8, T, 25, motion="hard", hard_linear=False))
    assert only_angle.g.shape[0] == (T - 1) + 2
    none = build(Structure(8, T, 25, motion="hard", hard_linear=False, hard_angular=False))
    assert none.g.shape[0] == 2


@pytest.mark.parametrize("kind", ["huber", "soft_l1"])
def test_robust_residual_squares_to_the_loss_and_is_smooth_at_zero(kind):
    from tactile_nlp.nlp.functions import robust_residual

    r, s = ca.SX.sym("r"), ca.SX.sym("s")
    out = robust_residual(r, kind, s)
    f = ca.Function("f", [r, s], [out, ca.jacobian(out, r)])
    scale = 2.0
    for x in (-7.0, -1.5, -0.3, 0.4, 2.0, 5.0):
        a = abs(x) / scale
        rho = (0.5 * a * a if a <= 1 else a - 0.5) if kind == "huber" else np.sqrt(1 + a * a) - 1
        v, _ = f(x, scale)
        assert float(v) ** 2 == pytest.approx(2 * scale**2 * rho, rel=1e-12)
        assert np.sign(float(v)) == np.sign(x)
    for x in (1e-14, 1e-10, 1e-8, -1e-8):  # the slope near a perfect fit is 1, not huge
        _, d = f(x, scale)
        assert float(d) == pytest.approx(1.0, abs=1e-9)


@pytest.mark.parametrize(
    "kw",
    [
        {"motion": "hard"},
        {"motion": "soft"},
        {"motion": "hard", "limit_surface": "free", "robust": "huber"},
        {"motion": "soft", "robust": "soft_l1", "threads": 2},
        {"motion": "hard", "hard_angular": False, "motion_intervals": (0, 1, 2, 4, 5, 7),
         "cut_intervals": (3, 6)},
        {"motion": "hard", "lift_c": True},
        {"motion": "soft", "lift_c": True, "robust": "huber"},
        {"motion": "hard", "limit_surface": "free", "friction": "free", "probe_offset": "free"},
        {"motion": "soft", "friction": "free", "probe_offset": "free", "cut_intervals": (3,),
         "motion_intervals": (0, 1, 2, 4, 5, 6, 7)},
    ],
)
def test_structured_derivatives_equal_casadi_ad(square, short_log, check_derivatives, kw):
    """The whole registry: jac_g, grad_f, the residual Jacobian and the Gauss-Newton Hessian
    (chained per-step Jacobians, values from the same evaluation) against CasADi's AD."""
    log, c = short_log
    data = prepare_data(log, 25)
    nlp = build(Structure(8, data.n_knots, 25, **kw))
    lay = nlp.layout
    p = lay.pack_p(data, WEIGHTS, **parameter_values(0.3, 0.25))
    rng = np.random.default_rng(1)
    glob = {"c": c, "mu": 0.3, "probe_offset": 0.4}
    x = lay.pack_x(resample_polygon(square, 8), log.true_pose[data.knots],
                   **{n: glob[n] for n in lay.globals})
    x = x + rng.normal(0, 0.3, x.shape)
    check_derivatives(nlp, x, p)


def test_thread_map_gives_the_same_numbers(square, short_log):
    log, c = short_log
    data = prepare_data(log, 25)
    p = None
    out = []
    for threads in (1, 2):
        nlp = build(Structure(8, data.n_knots, 25, motion="soft", threads=threads))
        lay = nlp.layout
        p = lay.pack_p(data, WEIGHTS, **parameter_values(0.3, 0.25))
        x = lay.pack_x(resample_polygon(square, 8), log.true_pose[data.knots], c)
        out.append([np.asarray(v.full()) for v in nlp.grad_f(x, p)])
    for a, b in zip(*out):
        np.testing.assert_array_equal(a, b)


def test_threads_make_a_thread_map_and_reach_the_structure(square, square_yaml):
    from tactile_nlp.config.problem import load_problem
    from tactile_nlp.estimate.pipeline import structure_for
    from tactile_nlp.nlp.assembly import map_items

    f = observation_function(8, "weighted")
    assert map_items(f, 48, 2).class_name() == "ThreadMap"
    assert map_items(f, 48, 1).class_name() == "Map"
    problem = load_problem(square_yaml, ["estimation.solver.threads=2"])
    data = prepare_data(contour_following(square, 5.0, 0.25, 200, 0.2, 10.0)[0], 25)
    assert structure_for(problem, 8, data).threads == 2


@pytest.mark.parametrize("limit_surface", ["shape", "free"])
@pytest.mark.parametrize("motion", ["hard", "soft"])
def test_ipopt_gets_dense_gradient_and_constraints(square, short_log, motion, limit_surface):
    """IPOPT writes grad_f and g into dense arrays: a sparse output would leave its
    structural zeros (c free with hard motion: f does not depend on c) as whatever memory
    held, which made free-c solves non-deterministic and now and then Invalid_Number."""
    log, c = short_log
    data = prepare_data(log, 25)
    nlp = build(Structure(8, data.n_knots, 25, motion=motion, limit_surface=limit_surface))
    assert nlp.grad_f.sparsity_out(1).is_dense()
    assert nlp.jac_g.sparsity_out(0).is_dense()
    for i in (1, 2):
        assert nlp.derivatives.sparsity_out(i).is_dense()
    if limit_surface == "free" and motion == "hard":
        x = nlp.layout.pack_x(resample_polygon(square, 8), log.true_pose[data.knots], c)
        no_prior = {**WEIGHTS, "c_prior": 0.0}
        p = nlp.layout.pack_p(data, no_prior, **parameter_values(0.3, 0.25))
        assert float(nlp.grad_f(x, p)[1][-1]) == 0.0  # f does not depend on c


def test_start_point_fixes_what_the_mode_knows_and_the_gauge(square):
    from tactile_nlp.nlp.formulation import start_point

    nlp = build(Structure(4, 3, 1))
    lay = nlp.layout
    shape = resample_polygon(square, 4) * 0.9
    poses = np.array([[1.0, 2.0, 0.3], [2.0, 2.0, 0.4], [3.0, 2.0, 0.5]])
    x0, lb, ub = start_point(nlp, "PS", shape, poses)
    np.testing.assert_array_equal(x0, lay.pack_x(shape, poses))
    fixed = np.flatnonzero(lb == ub)
    assert list(fixed) == [lay.pose_slice.start + 2] and lb[fixed[0]] == 0.3  # theta_0
    assert np.all(np.isinf(np.delete(lb, fixed)))
    true_poses = poses + 1.0
    x0, lb, ub = start_point(nlp, "S", shape, poses, true_poses=true_poses)
    np.testing.assert_array_equal(lay.unpack_x(x0)[1], true_poses)
    assert np.all(lb[lay.pose_slice] == ub[lay.pose_slice])
    assert np.all(np.isinf(lb[lay.shape_slice]))
    x0, lb, ub = start_point(nlp, "P", shape, poses, true_shape=square)
    np.testing.assert_array_equal(lay.unpack_x(x0)[0], square)
    assert np.all(lb[lay.shape_slice] == x0[lay.shape_slice])
    assert np.all(np.isinf(lb[lay.pose_slice]))
    with pytest.raises(ValueError, match="mode P fixes the true shape"):
        start_point(nlp, "P", shape, poses)


def test_start_point_bounds_a_free_c_around_the_start_shape(square):
    from tactile_nlp.nlp.formulation import start_point

    nlp = build(Structure(4, 3, 1, limit_surface="free"))
    lay = nlp.layout
    poses = np.zeros((3, 3))
    c_sq = float(limit_surface_c(square))
    x0, lb, ub = start_point(nlp, "PS", square, poses, c_bounds_scale=(0.5, 2.0))
    i = lay.global_index("c")
    assert (lb[i], x0[i], ub[i]) == pytest.approx((0.5 * c_sq, c_sq, 2.0 * c_sq))
    x0, _, _ = start_point(nlp, "PS", square, poses, c_start=1e3, c_bounds_scale=(0.5, 2.0))
    assert x0[i] == pytest.approx(2.0 * c_sq)  # a carried-over c, clipped into the bounds
    x0, _, _ = start_point(nlp, "P", 0.5 * square, poses, true_shape=square, c_start=30.0)
    assert x0[i] == 30.0  # the bounds follow the shape that is fixed (the true one)
    tied = build(Structure(4, 3, 1, lift_c=True))  # c lifted but known: c(shape), no bounds
    x0, lb, ub = start_point(tied, "PS", square, poses, c_start=1e3)
    j = tied.layout.global_index("c")
    assert x0[j] == pytest.approx(c_sq) and np.isinf(lb[j]) and np.isinf(ub[j])


def test_start_point_bounds_an_estimated_mu_and_offset(square):
    from tactile_nlp.nlp.formulation import GlobalBounds, start_point

    nlp = build(Structure(4, 3, 1, friction="free", probe_offset="free"))
    lay = nlp.layout
    b = GlobalBounds(mu=0.3, mu_bounds=(0.1, 0.8), offset_bounds_mm=(-2.0, 1.0))
    x0, lb, ub = start_point(nlp, "PS", square, np.zeros((3, 3)), bounds=b)
    i, j = lay.global_index("mu"), lay.global_index("probe_offset")
    assert (lb[i], x0[i], ub[i]) == (0.1, 0.3, 0.8)  # starts at the believed mu_c
    assert (lb[j], x0[j], ub[j]) == (-2.0, 0.0, 1.0)
    x0, _, _ = start_point(nlp, "PS", square, np.zeros((3, 3)), bounds=b,
                           starts={"mu": 0.9, "probe_offset": -0.5})
    assert (x0[i], x0[j]) == (0.8, -0.5)  # carried over, clipped into the bounds


def test_pack_parameters_reads_the_estimation_settings(short_log):
    from tactile_nlp.config.estimation_settings import EstimationSpec, SoftminSpec, WeightsSpec
    from tactile_nlp.nlp.formulation import pack_parameters

    log, _ = short_log
    data = prepare_data(log, 25)
    nlp = build(Structure(8, data.n_knots, 25))
    est = EstimationSpec(weights=WeightsSpec(D=3.0, K=0.0), softmin=SoftminSpec(
        temperature_mm=0.7), robust_scale=2.5)
    p = pack_parameters(nlp.layout, data, est, mu_c=0.4)
    pf = nlp.layout.p_fields
    weights = {**WEIGHTS, "D": 3.0, "K": 0.0}
    np.testing.assert_array_equal(p[pf["weights"]], [weights[k] for k in WEIGHT_KEYS])
    assert (p[pf["tau"]][0], p[pf["mu"]][0], p[pf["robust_scale"]][0]) == (0.7, 0.4, 2.5)
    assert p[pf["c_scale"]][0] == 1.0
    # contacts from the probe: the cone's mu_c is the motion model's unless given, the
    # radius the one passed
    assert (p[pf["cone_mu"]][0], p[pf["probe_r"]][0]) == (0.4, 0.0)
    np.testing.assert_array_equal(p, nlp.layout.pack_p(data, weights, tau=0.7, mu=0.4,
                                                       robust_scale=2.5, c_scale=1.0,
                                                       cone_mu=0.4))
    q = pack_parameters(nlp.layout, data, replace(est, cone_mu_c=0.3), mu_c=0.4,
                        probe_radius=4.5)
    assert (q[pf["cone_mu"]][0], q[pf["probe_r"]][0]) == (0.3, 4.5)
    # the cone term's robust scale, in radians from cone_scale_deg
    assert p[pf["cone_scale"]][0] == pytest.approx(math.radians(5.0))
    r = pack_parameters(nlp.layout, data, replace(est, cone_scale_deg=2.0), mu_c=0.4)
    assert r[pf["cone_scale"]][0] == pytest.approx(math.radians(2.0))


# --- the time line in the data: dropouts bridged, losses held, gaps cut -----------------


def _with_rows(log: ContactLog, drop: list[int] = (), off: list[int] = ()) -> ContactLog:
    """The log without rows ``drop`` (a jump in t) and with rows ``off`` without contact."""
    keep = np.ones(len(log), dtype=bool)
    keep[list(drop)] = False
    on = np.ones(len(log), dtype=bool)
    on[list(off)] = False
    return ContactLog(log.t[keep], log.probe[keep], log.contact[keep], log.normal[keep],
                      log.true_pose[keep], in_contact=on[keep])


def _interval_errors(log: ContactLog, data, c: float) -> np.ndarray:
    """Per knot interval: |prediction from the true pose at its first knot - the true pose
    at its second| (mm, x and y), through the interval's raw steps."""
    f = prediction_function(data.steps.shape[1])
    out = []
    for j in range(data.n_knots - 1):
        a, b = data.knots[j], data.knots[j + 1]
        q = np.asarray(f(log.true_pose[a], c, 0.25, 0.0, data.steps[j].ravel())).ravel()
        out.append(np.hypot(*(q[:2] - log.true_pose[b, :2])))
    return np.array(out)


def test_a_dropout_is_bridged_by_the_motion_model(short_log):
    """Rows missing (2 absent) or logged without contact (3 rows) while the probe pushes:
    the interval's chain runs through every sample, the contact and normal interpolated:
    the prediction stays as close to the truth as across seen steps."""
    log, c = short_log
    rough = _with_rows(log, drop=[60, 61], off=[130, 131, 132])
    data = prepare_data(rough, 25)
    assert np.all(rough.in_contact[data.knots])  # knots are rows in contact
    assert data.bridged_intervals == (2, 5) and not data.cut_intervals
    assert data.motion_intervals == tuple(range(data.n_knots - 1))
    # interval 2 spans 25 rows with 2 samples absent: 27 steps; interval 5: 25 + 3 rows
    moving = np.any(data.steps[:, :, 4:] != 0, axis=2).sum(axis=1)
    assert moving[2] == 27 and moving[5] == 28 and moving[0] == 25
    err = _interval_errors(rough, data, c)
    plain = np.delete(err, [2, 5])
    assert err[2] < 3 * plain.max() + 1e-4 and err[5] < 3 * plain.max() + 1e-4
    # the absent samples' probe step is split evenly: their steps move half the jump each
    i = list(rough.t).index(62.0)  # the first row after the absent ones
    half = (rough.probe[i] - rough.probe[i - 1]) / 3  # three periods: 59.. -> 62
    row = data.steps[2]
    assert any(np.allclose(s[4:], half) for s in row)


def test_a_loss_holds_the_object_still(short_log):
    """The probe retreats 3 mm off the object for 30 rows without contact: nothing is
    pushed there, so those rows add no steps (the pose carries over unchanged)."""
    log, _ = short_log
    moved = ContactLog(log.t, log.probe.copy(), log.contact, log.normal, log.true_pose)
    rows = np.arange(300, 330)
    moved.probe[rows] += 3.0 * log.normal[rows]
    rough = _with_rows(moved, off=list(rows))
    data = prepare_data(rough, 25)
    j = int(np.searchsorted(data.knots, 299, side="right") - 1)
    assert data.held_intervals == (j,) and j in data.motion_intervals
    moving = np.any(data.steps[:, :, 4:] != 0, axis=2).sum(axis=1)
    # the 25 rows in contact of interval j contribute their steps but the last, which ends
    # in the loss: 24 steps; the loss's 31 raw intervals none
    assert moving[j] == 24
    assert data.travel[j] > 30 * 0.2  # the probe's path there, retreat included


def test_knots_skip_rows_without_contact_and_the_time_line_is_kept(short_log):
    log, _ = short_log
    rough = _with_rows(log, off=[25, 26])
    data = prepare_data(rough, 25)
    assert list(data.knots[:3]) == [0, 27, 52]  # every 25th row in contact
    assert data.timeline is not None and data.timeline.counts()["dropouts"] == 1
    assert data.segments() == [(0, data.n_knots - 1)]


def test_a_gap_cuts_its_interval_into_segments(short_log):
    log, _ = short_log
    rough = _with_rows(log, drop=list(range(500, 560)))
    data = prepare_data(rough, 25)
    (j,) = data.cut_intervals
    assert data.segments() == [(0, j), (j + 1, data.n_knots - 1)]
    assert np.all(data.steps[j, :, 4:] == 0)  # no motion term there: no steps either


def test_merged_substeps_keep_the_displacement_and_the_motion(short_log):
    """Runs of raw steps merged into sub-steps: each interval's probe displacement is kept,
    each sub-step sits at its run's middle raw step, and the integrated motion over an
    interval stays near the raw steps' (much nearer than the one-step prediction's)."""
    from tactile_nlp.nlp.formulation import merge_substeps

    log, c = short_log
    data = prepare_data(log, 100)  # 100 raw steps an interval
    assert merge_substeps(data, 51) is data and merge_substeps(data, None) is data
    assert merge_substeps(data, 50).steps.shape[1] == 50  # runs of 2
    merged = merge_substeps(data, 10)
    assert merged.steps.shape == (data.steps.shape[0], 10, 6)
    np.testing.assert_allclose(merged.steps[:, :, 4:].sum(axis=1),
                               data.steps[:, :, 4:].sum(axis=1), atol=1e-12)
    runs = data.steps.reshape(data.steps.shape[0], 10, 10, 6)
    np.testing.assert_array_equal(merged.steps[:, :, :4], runs[:, :, 4, :4])  # middle of 10
    raw, sub, one = prediction_function(100), prediction_function(10), prediction_function(1)
    single = prepare_data(log, 100, "single")
    err_sub, err_one = [], []
    for j in range(len(data.knots) - 1):
        q = log.true_pose[data.knots[j]]
        ref = np.asarray(raw(q, c, 0.25, 0.0, data.steps[j].ravel())).ravel()
        qs = np.asarray(sub(q, c, 0.25, 0.0, merged.steps[j].ravel())).ravel()
        q1 = np.asarray(one(q, c, 0.25, 0.0, single.steps[j].ravel())).ravel()
        err_sub.append(np.hypot(*(qs - ref)[:2]))
        err_one.append(np.hypot(*(q1 - ref)[:2]))
    assert max(err_sub) < 0.2 * max(err_one), (max(err_sub), max(err_one))
