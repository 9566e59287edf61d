"""The joint solve's Levenberg-Marquardt damping (fixed, or following the gain ratio): it
moves the steps, not the optimum."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from tactile_nlp.estimate.joint_solver import AdaptiveDamping, joint_solver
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


def scaled_rosenbrock(scale: float) -> JointNLP:
    """:func:`rosenbrock` with its residuals times ``scale`` (the cost times scale^2)."""
    base = rosenbrock()
    r = scale * base.r
    return JointNLP(X=base.X, P=base.P, r=r, J=ca.jacobian(r, base.X), g=base.g, Jg=base.Jg,
                    r_plain=r, residual_blocks=base.residual_blocks,
                    constraint_blocks=base.constraint_blocks)


def solved(nlp: JointNLP, damping) -> tuple[str, float, int, dict]:
    """(IPOPT's status, the largest distance from the optimum, iterations, what it kept)."""
    solver, keep = joint_solver(nlp, 200, damping=damping)
    out = solver(x0=[-1.2, 1.0, 0.0], lbg=0, ubg=0)
    stats = solver.stats()
    return (stats["return_status"], float(np.max(np.abs(np.asarray(out["x"]).ravel() - 1.0))),
            int(stats["iter_count"]), keep)


def test_adaptive_damping_follows_the_cost_scale() -> None:
    """A fixed damping of 10 suits a cost 1e4 times larger (the real pushes' scale: 5
    iterations to the optimum) but on the unit-scale problem it slows the steps along the
    valley until the stall stop ends the solve 0.04 from the optimum (129 iterations). The
    gain-ratio rule starts at the cost's own scale and reaches the optimum on both."""
    status, err, _, _ = solved(scaled_rosenbrock(100.0), 10.0)
    assert status in ("Solve_Succeeded", "Solved_To_Acceptable_Level") and err < 1e-6
    _, err, _, _ = solved(rosenbrock(), 10.0)
    assert err > 1e-2  # the fixed damping's failure on this scale
    for scale in (1.0, 100.0):
        status, err, iters, keep = solved(scaled_rosenbrock(scale), AdaptiveDamping())
        assert status in ("Solve_Succeeded", "Solved_To_Acceptable_Level"), scale
        assert err < 1e-6, scale
        assert iters < 40, scale
        state = keep["damping"]
        # it shrank where the model held: the last damping far below the first
        assert state.history[-1][1] < 1e-2 * state.history[0][1], scale
