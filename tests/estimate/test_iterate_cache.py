"""iterate_cache: IPOPT's derivative callbacks served from one evaluation per iterate."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from tactile_nlp.config.estimation_settings import SolverSpec
from tactile_nlp.estimate.initial_guess import resample_polygon
from tactile_nlp.estimate.iterate_cache import cached_oracles, can_cache
from tactile_nlp.estimate.solver import make_solver
from tactile_nlp.nlp.formulation import build, parameter_values, prepare_data
from tactile_nlp.nlp.layout import Structure
from tactile_nlp.nlp.terms import WEIGHTS as REGISTRY_WEIGHTS

WEIGHTS = {w.key: w.default for w in REGISTRY_WEIGHTS}  # the paper's five, and the rest


@pytest.fixture(scope="module")
def small(square, square_log):
    log, info = square_log(600)
    data = prepare_data(log, 25)
    nlp = build(Structure(8, data.n_knots, 25))
    x = nlp.layout.pack_x(resample_polygon(square, 8), log.true_pose[data.knots], info.c)
    p = nlp.layout.pack_p(data, WEIGHTS, **parameter_values(0.3, 0.25))
    return nlp, x, p


def test_callbacks_equal_the_casadi_functions_and_follow_x_p_and_lam_f(small):
    nlp, x, p = small
    oracles = cached_oracles(nlp)
    cache = oracles["cache"]
    lam_g = np.zeros(nlp.g.shape[0])
    rng = np.random.default_rng(0)
    points = [(x, p), (x + rng.normal(0, 0.2, x.shape), p), (x, p * 1.01), (x, p)]
    for xi, pi in points:
        for name in ("grad_f", "jac_g"):
            ref = getattr(nlp, name)(xi, pi)
            got = oracles[name](xi, pi)
            for a, b in zip(got, ref):
                np.testing.assert_array_equal(np.asarray(a.full()), np.asarray(b.full()))
        for lam_f in (0.0, 2.0):
            got = oracles["hess_lag"](xi, pi, lam_f, lam_g)
            ref = nlp.hess_lag(xi, pi, lam_f, lam_g)
            assert got.sparsity() == ref.sparsity()
            np.testing.assert_array_equal(np.asarray(got.full()), np.asarray(ref.full()))
    # each new (x, p) evaluated once; the repeated calls at the same point were cache reads
    assert cache.evaluations == len(points)
    assert cache.requests == 4 * len(points)


def test_a_replaced_hessian_is_left_alone_and_replaced_derivatives_are_not_cached(small):
    nlp, x, p = small
    custom = build(nlp.structure)
    lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", custom.g.shape[0])
    custom.hess_lag = ca.Function("nlp_hess_l", [custom.x, custom.p, lam_f, lam_g],
                                  [ca.MX(ca.Sparsity.lower(custom.layout.n_x).T)],
                                  ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"])
    oracles = cached_oracles(custom)
    assert "hess_lag" not in oracles and "grad_f" in oracles
    custom.grad_f = ca.Function("g", [custom.x, custom.p], [custom.f, ca.gradient(custom.f,
                                                                                  custom.x)])
    assert not can_cache(custom)
    solver = make_solver(custom, SolverSpec(max_iter=1))
    assert solver._tactile_oracles is None  # falls back to the plain functions


def test_one_cached_solver_reused_with_other_data_gives_the_uncached_answers(small):
    nlp, x, p = small
    opts = SolverSpec(max_iter=4)
    fast, plain = make_solver(nlp, opts), make_solver(nlp, opts, cached=False)
    lbx, ubx = np.full(x.shape, -np.inf), np.full(x.shape, np.inf)
    i = nlp.layout.pose_slice.start + 2
    lbx[i] = ubx[i] = x[i]
    x0 = x + np.random.default_rng(1).normal(0, 0.3, x.shape)
    x0[i] = x[i]
    for pi in (p, p * 1.02, p):
        a = fast(x0=x0, p=pi, lbx=lbx, ubx=ubx, lbg=nlp.lbg, ubg=nlp.ubg)
        b = plain(x0=x0, p=pi, lbx=lbx, ubx=ubx, lbg=nlp.lbg, ubg=nlp.ubg)
        np.testing.assert_array_equal(np.asarray(a["x"]), np.asarray(b["x"]))
