"""tactile_nlp.posterior.robust_covariance: the block sandwich against the plain covariance where
the
model is exact, and against the theory's widening where the errors are AR(1); the
calibration self-check on a deliberately wrong model."""

from __future__ import annotations

import numpy as np
import pytest

from tactile_nlp.posterior.chain_linalg import Sparse
from tactile_nlp.posterior.robust_covariance import (
    bartlett_factor,
    block_length,
    block_meat,
    knot_scores,
    row_knots,
)


def _sandwich(X: np.ndarray, y: np.ndarray, knot: np.ndarray, b: int | None = None):
    """(plain covariance, sandwich, block length) of least squares y ~ X, rows at knots."""
    beta = np.linalg.lstsq(X, y, rcond=None)[0]
    r = X @ beta - y
    K = np.linalg.inv(X.T @ X)
    s2 = float(r @ r) / (len(y) - X.shape[1])
    G = knot_scores(X, r, knot, int(knot.max()) + 1)
    b = block_length(G) if b is None else b
    return s2 * K, K @ block_meat(G, b) @ K, b


def test_row_knots_from_the_pose_columns():
    # columns: 0 shape, 1-3 pose of knot 0, 4-6 pose of knot 1
    J = np.zeros((3, 7))
    J[0, [0, 1]] = 1.0
    J[1, [2, 5]] = 1.0
    J[2, 0] = 1.0
    pose_knot = np.array([-1, 0, 0, 0, 1, 1, 1])
    got = row_knots(Sparse.from_dense(J), pose_knot, np.ones(7, dtype=bool))
    assert got.tolist() == [0, 1, -1]


def test_sandwich_equals_plain_on_a_linear_gaussian_toy():
    rng = np.random.default_rng(0)
    T, per = 3000, 2
    knot = np.repeat(np.arange(T), per)
    X = np.column_stack([np.ones(T * per), rng.standard_normal(T * per),
                         np.sin(np.linspace(0, 20, T * per))])
    y = X @ np.array([1.0, -2.0, 0.5]) + 0.7 * rng.standard_normal(T * per)
    plain, sand, b = _sandwich(X, y, knot)
    assert b <= 3  # white noise: (almost) no blocks
    ratio = np.sqrt(np.diag(sand) / np.diag(plain))
    assert np.all(np.abs(ratio - 1) < 0.1), ratio


def test_block_method_widens_an_ar1_error_by_the_theory_factor():
    # the mean of AR(1) errors: Var = s^2 / T (1 + phi) / (1 - phi) for large T
    rng = np.random.default_rng(1)
    T, phi, reps = 2000, 0.6, 40
    theory = np.sqrt((1 + phi) / (1 - phi))  # 2.0
    ratios, errs, sds = [], [], []
    for _ in range(reps):
        e = np.zeros(T)
        w = rng.standard_normal(T)
        for t in range(1, T):
            e[t] = phi * e[t - 1] + w[t]
        X = np.ones((T, 1))
        plain, sand, b = _sandwich(X, e, np.arange(T))
        ratios.append(np.sqrt(sand[0, 0] / plain[0, 0]))
        errs.append(e.mean())
        sds.append(np.sqrt(sand[0, 0]))
    assert abs(np.mean(ratios) / theory - 1) < 0.12, (np.mean(ratios), theory)
    # and the widened band holds the truth (0) about as often as it claims
    z = np.abs(np.array(errs)) / np.array(sds)
    assert np.mean(z < 2) >= 0.85
    assert bartlett_factor(np.ones(5), 1) == 1.0


def test_block_meat_of_one_knot_blocks_is_the_sum_of_outer_products():
    G = np.random.default_rng(2).standard_normal((50, 3))
    assert np.allclose(block_meat(G, 1), G.T @ G)


@pytest.mark.slow
def test_self_check_flags_a_deliberately_wrong_model():
    from tactile_nlp.config.problem import load_problem
    from tactile_nlp.estimate.calibration_check import calibration_check
    from tactile_nlp.estimate.pipeline import load_data

    def check(*overrides: str):
        pr = load_problem("problems/square.yaml", ["data.simulate.noise.contact_mm=1.0",
                                                   *overrides])
        return calibration_check(pr, load_data(pr)[0])

    right = check("estimation.uncertainty.method=plain")
    assert right.holds, right.k95
    # the estimator believes mu_c = 0.6 (the simulator pushes with 0.25): the plain bands
    # are several times too narrow, and the check says so
    wrong = check("estimation.friction_mu_c=0.6", "estimation.uncertainty.method=plain")
    assert not wrong.holds and wrong.k95 > 2, wrong.k95


def test_the_pipeline_records_the_robust_covariance(square_yaml, short_overrides, tmp_path):
    """The default covariance is the block sandwich with the motion model's error from the
    residuals; result.json says so, per control point with the tangential identification."""
    import json

    from tactile_nlp.cli import main

    out = tmp_path / "run"
    assert main(["solve", str(square_yaml), "--out", str(out), "--no-plots",
                 *sum((["--set", o] for o in short_overrides), [])]) == 0
    u = json.loads((out / "result.json").read_text())["uncertainty"]
    assert (u["method"], u["estimator"], u["motion_pct_source"]) == (
        "nullspace", "sandwich", "data")
    assert u["block_knots"] >= 1 and len(u["motion_drift_pct"]) == 3
    N = len(u["shape_normal_std"])
    assert len(u["shape_tangent_std"]) == N == len(u["shape_tangent_identified"])
    # a point in the middle of a straight edge is held along it by the spacing prior only:
    # its tangential std is several times its normal one; at a corner both are alike
    shape = np.array(json.loads((out / "result.json").read_text())["shape"])
    mid = np.min(np.abs(shape), axis=1) < 20.0  # x or y about 0: mid-edge
    tn = np.array(u["shape_tangent_std"]) / np.array(u["shape_normal_std"])
    assert mid.any() and np.all(tn[mid] > 2.0) and np.median(tn[mid]) > np.median(tn[~mid])


def test_plain_keeps_the_white_noise_covariance(square_yaml, tiny_overrides):
    from tactile_nlp.config.problem import load_problem
    from tactile_nlp.estimate.pipeline import estimate, load_data
    from tactile_nlp.posterior import uncertainty as U

    pr = load_problem(square_yaml, tiny_overrides + ["estimation.uncertainty.method=plain"])
    res = estimate(pr, *load_data(pr)[:2])
    assert res.uncertainty.estimator == "plain" and res.uncertainty.block_knots == 1
    robust = U.posterior(res.nlp, res.solve.x, res.p, res.lbx, res.ubx, None, "robust")
    # on this noiseless log the model's error is all there is: the robust bands are wider
    assert np.median(robust.pose_cov()[1:, 2, 2] / res.posterior.pose_cov()[1:, 2, 2]) > 1


def test_the_mixture_of_noise_parts_equals_one_build(square_yaml, tiny_overrides):
    """The robust posterior adds the model error's chain noise to the contact noise's by
    linearity (one transposed chain solve for both): the same covariance as one build
    with the summed noise."""
    from tactile_nlp.config.problem import load_problem
    from tactile_nlp.estimate.pipeline import estimate, load_data
    from tactile_nlp.posterior import uncertainty as U
    from tactile_nlp.posterior.covariance import NullspaceCovariance

    # 30 %: the motion error the robust posterior finds in the residuals (7 %) is not zero
    # (of 10 % it finds none on this log), so the mixture has two parts
    pr = load_problem(square_yaml, tiny_overrides + ["data.simulate.noise.motion_pct=30",
                                                     "estimation.uncertainty.enabled=false"])
    res = estimate(pr, *load_data(pr)[:2])
    post = U.posterior(res.nlp, res.solve.x, res.p, res.lbx, res.ubx, None, "robust")
    cov = post.cov
    assert post.noise.motion_frac > 0 and cov.Y is not None and cov.SZ is None
    JZ = cov.lin.J.dot(cov.tangent.Z)
    Kinv = np.linalg.inv(cov.K)
    ref = NullspaceCovariance.build(cov.lin, cov.tangent, JZ, Kinv @ cov.W @ Kinv, cov.noise)
    ref.low_rank = cov.low_rank
    scale = np.max(np.abs(ref.pose_blocks()))
    np.testing.assert_allclose(cov.pose_blocks(), ref.pose_blocks(), atol=1e-9 * scale)
    np.testing.assert_allclose(cov.tangent_cov(), ref.tangent_cov(),
                               atol=1e-9 * np.max(np.abs(ref.tangent_cov())))
    idx = np.r_[0, 3, cov.lin.poses[5]]
    np.testing.assert_allclose(cov.block(idx), ref.block(idx),
                               atol=1e-9 * np.max(np.abs(ref.block(idx))))


def test_soft_motion_robust_is_the_long_run_variance_never_narrower(square_yaml,
                                                                     tiny_overrides):
    """With soft motion every pose is a coordinate of its own, whose score sums to zero over
    its two knots: a block sandwich would shrink with its blocks. The robust covariance is
    the plain one with each data group's variance times its residuals' long-run variance
    factor (``long_run_factors``), the same covariance as the plain one built with those
    components, and never narrower. At an iterate (20 IPOPT iterations; the identity holds at
    any): there the residuals are correlated (factors up to 3.6), so the plain covariance in
    the robust one's place, or factors left out, fail it (the earlier check, never narrower
    alone, passed with the plain covariance in its place)."""
    from tactile_nlp.config.problem import load_problem
    from tactile_nlp.estimate.pipeline import estimate, load_data
    from tactile_nlp.posterior import robust_posterior as RP
    from tactile_nlp.posterior import uncertainty as U
    from tactile_nlp.posterior.robust_covariance import long_run_factors

    pr = load_problem(square_yaml, tiny_overrides + ["estimation.motion=soft",
                                                     "data.simulate.noise.contact_mm=1.0",
                                                     "estimation.uncertainty.enabled=false",
                                                     "estimation.solver.max_iter=20"])
    res = estimate(pr, *load_data(pr)[:2])
    at = (res.nlp, res.solve.x, res.p, res.lbx, res.ubx)
    plain, robust = (U.posterior(*at, None, m) for m in ("plain", "robust"))
    lin = U.linearize(*at)
    factors, block = long_run_factors(lin.r, RP.knots_of_rows(lin), lin.groups)
    assert robust.estimator == "long-run" and robust.block_knots == block > 1
    assert max(factors.values()) > 2  # correlated residuals: a robust band is wider here
    scaled = {g: v * factors.get(g, 1.0) if plain.sources[g] == "data" else v
              for g, v in plain.components.items()}
    same = U.posterior(*at, None, "plain", components=scaled)
    for a, b in ((robust.pose_cov(), same.pose_cov()), (robust.shape_cov(), same.shape_cov())):
        np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-12 * np.max(np.abs(b)))
    vp, vr = (np.diagonal(p.pose_cov(), axis1=1, axis2=2) for p in (plain, robust))
    assert np.all(vr >= vp * (1 - 1e-9)), np.min(vr[vp > 0] / vp[vp > 0])
    sp, sr = (np.trace(p.shape_cov(), axis1=1, axis2=2) for p in (plain, robust))
    assert np.all(sr >= sp * (1 - 1e-9))


def test_a_systematic_error_just_under_the_test_is_said(square_yaml, tiny_overrides,
                                                        monkeypatch):
    """The systematic motion error enters the bands all or nothing (a chi-square test at
    99 %); one just under it leaves bands many times narrower than with it: said, with the
    bands it would give, not silently dropped."""
    from tactile_nlp.config.problem import load_problem
    from tactile_nlp.estimate.pipeline import estimate, load_data
    from tactile_nlp.posterior import robust_posterior as RP
    from tactile_nlp.posterior import uncertainty as U

    # the log pushed with mu_c 0.4, the estimator believing 0.25: a systematic twist error
    pr = load_problem(square_yaml, tiny_overrides + ["estimation.uncertainty.enabled=false",
                                                     "friction.mu_c=0.4"])
    res = estimate(pr, *load_data(pr)[:2])
    taken = U.posterior(res.nlp, res.solve.x, res.p, res.lbx, res.ubx, None, "robust")
    assert np.any(taken.motion_drift)  # this log's drift passes the test: in the bands
    assert not any("may be too narrow" in w for w in taken.warnings)
    seen = {}
    real = RP._systematic

    def spy(*a):
        out = real(*a)
        seen["t2"] = out[3]
        return out

    monkeypatch.setattr(RP, "_systematic", spy)
    U.posterior(res.nlp, res.solve.x, res.p, res.lbx, res.ubx, None, "robust")
    # the same drift, the test's level just above its chi-square: left out, and said
    monkeypatch.setattr(RP, "SYSTEMATIC_CHI2", 1.01 * seen["t2"])
    monkeypatch.setattr(RP, "SYSTEMATIC_HINT_CHI2", 0.5 * seen["t2"])
    missed = U.posterior(res.nlp, res.solve.x, res.p, res.lbx, res.ubx, None, "robust")
    assert not np.any(missed.motion_drift)
    said = [w for w in missed.warnings if "may be too narrow" in w]
    assert len(said) == 1 and "with it the median pose sd would be" in said[0], missed.warnings
    narrow = np.median(np.sqrt(missed.pose_cov()[1:, 2, 2]))
    wide = np.median(np.sqrt(taken.pose_cov()[1:, 2, 2]))
    assert wide > RP.MISSED_WIDER * narrow  # the bands it names are the ones it dropped
    # where the bands it would add are not MISSED_WIDER times the bands' own: not said
    monkeypatch.setattr(RP, "MISSED_WIDER", 1e6)
    quiet = U.posterior(res.nlp, res.solve.x, res.p, res.lbx, res.ubx, None, "robust")
    assert not any("may be too narrow" in w for w in quiet.warnings), quiet.warnings


def test_knot_scores_without_a_free_direction() -> None:
    knot = np.array([0, 0, 1, 2, -1])
    G = knot_scores(np.zeros((5, 0)), np.ones(5), knot, 3)
    assert G.shape == (3, 0)
