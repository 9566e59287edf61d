"""Fixtures shared by the tests of the NLP (formulation, terms, layout)."""

from __future__ import annotations

from collections.abc import Callable

import casadi as ca
import numpy as np
import pytest

from tactile_nlp.contact_log import ContactLog
from tactile_nlp.exploration import contour_following

SQUARE = np.array([[-50.0, -50.0], [50.0, -50.0], [50.0, 50.0], [-50.0, 50.0]])


@pytest.fixture(scope="session")
def short_log() -> tuple[ContactLog, float]:
    """1,200 raw steps around the 100 mm square with four probe pushes, and its c (mm)."""
    log, info = contour_following(SQUARE, 5.0, 0.25, 1200, 0.2, 10.0, probe_pushes=(40, 4, 80.0))
    return log, info.c


def _assert_structured_derivatives_match_ad(nlp, x: np.ndarray, p: np.ndarray) -> None:
    """jac_g, grad_f and the residual Jacobian of the structured assembly (values taken
    from the same evaluation) against CasADi's own AD of the plain expressions."""
    ref = ca.Function("ref", [nlp.x, nlp.p], [
        nlp.g, ca.jacobian(nlp.g, nlp.x), nlp.f, ca.gradient(nlp.f, nlp.x),
        ca.jacobian(nlp.residuals, nlp.x)])
    g0, jg0, f0, gf0, jr0 = (np.asarray(v.full()) for v in ref(x, p))
    g1, jg1 = (np.asarray(v.full()) for v in nlp.jac_g(x, p))
    f1, gf1 = (np.asarray(v.full()) for v in nlp.grad_f(x, p))
    jr1 = np.asarray(ca.Function("J", [nlp.x, nlp.p], [nlp.residual_jacobian])(x, p).full())
    np.testing.assert_allclose(g1, g0, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(jg1, jg0, rtol=1e-9, atol=1e-9)
    assert f1.item() == pytest.approx(f0.item(), rel=1e-12, abs=1e-300)
    np.testing.assert_allclose(gf1, gf0, rtol=1e-8, atol=1e-8 * max(np.max(np.abs(gf0)), 1e-8))
    np.testing.assert_allclose(jr1, jr0, rtol=1e-9, atol=1e-9)
    if nlp.hess_lag is not None:  # Gauss-Newton: 2 J^T J of the same J
        lam_g = np.zeros(nlp.g.shape[0])
        h = np.asarray(nlp.hess_lag(x, p, 1.0, lam_g).full())
        np.testing.assert_allclose(h, np.triu(2 * jr0.T @ jr0), rtol=1e-9, atol=1e-9)


@pytest.fixture
def check_derivatives() -> Callable[..., None]:
    return _assert_structured_derivatives_match_ad
