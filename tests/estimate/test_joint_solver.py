"""The joint solve's Levenberg-Marquardt damping: it moves the steps, not the optimum."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from tactile_nlp.estimate.joint_solver import joint_solver
from tactile_nlp.nlp.joint import JointNLP


def rosenbrock() -> JointNLP:
    """A least-squares problem (Rosenbrock's residuals) with one equality constraint that
    its optimum (1, 1, 1) satisfies; the third variable is seen by the constraint only, so
    its Gauss-Newton Hessian is singular there."""
    X = ca.MX.sym("X", 3)
    r = ca.vertcat(X[0] - 1, 10 * (X[1] - X[0] ** 2))
    g = X[2] - X[1]
    return JointNLP(X=X, P=ca.MX.sym("p", 0), r=r, J=ca.jacobian(r, X), g=g,
                    Jg=ca.jacobian(g, X), r_plain=r, residual_blocks=[slice(0, 2)],
                    constraint_blocks=[slice(0, 1)])


@pytest.mark.parametrize("damping", [0.0, 0.01, 0.1])
def test_damping_keeps_the_optimum(damping: float) -> None:
    """(A damping of 1 here, on a cost of 24 at the start, slows the steps along the
    valley until the stall stop ends the solve 0.04 from the optimum: the damping must be
    small against the cost's curvature, as 0.1 is against the real pushes' 1e3-1e4.)"""
    solver, keep = joint_solver(rosenbrock(), 200, damping=damping)
    out = solver(x0=[-1.2, 1.0, 0.0], lbg=0, ubg=0)
    del keep
    assert solver.stats()["return_status"] in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
    np.testing.assert_allclose(np.asarray(out["x"]).ravel(), [1.0, 1.0, 1.0], atol=1e-3)
