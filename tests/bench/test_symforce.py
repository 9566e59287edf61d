"""The symforce peer on the tiny square: SymForce's optimizer lowers the cost and G as Ceres
does from the same start; the SX residuals replayed on SymForce symbols give the CasADi
residuals, and SymForce's generated linearization of a factor equals the CasADi one."""

from __future__ import annotations

import numpy as np
import pytest

from tactile_nlp.bench.peers.base import get_peer, missing_library, nlp_cost, stage_setup
from tactile_nlp.bench.peers.factors import FactorModel

pytest.importorskip("symforce", reason="the symforce peer needs symforce (pip install "
                    "tactile_nlp[peers])")


def test_poses_only_lowers_cost_and_G(soft_peer_problem) -> None:  # noqa: N802
    problem, log, truth = soft_peer_problem("estimation.mode=P")
    assert missing_library("symforce") is None
    st = get_peer("symforce", max_iterations=30).solve(problem, log, truth).last
    assert st.G_mm < 0.5 * st.G_initial_mm
    assert st.status.startswith("symforce ")
    assert 0 < len(st.trace) and st.trace[-1][1] == pytest.approx(st.G_mm, rel=1e-6)
    assert 0.0 < st.model_s < st.callback_s <= st.solve_s
    s = stage_setup(problem, log, truth, None)
    assert st.cost < 0.5 * nlp_cost(s.nlp, s.x0, s.p)


def test_shape_and_poses_keep_the_gauge(soft_peer_problem) -> None:
    problem, log, truth = soft_peer_problem("estimation.initial_guess.kind=truth+noise")
    st = get_peer("symforce", max_iterations=20).solve(problem, log, truth).last
    s = stage_setup(problem, log, truth, None)
    assert st.cost < 0.5 * nlp_cost(s.nlp, s.x0, s.p)
    gauge = s.nlp.layout.pose_slice.start + 2  # mode PS: theta of knot 0
    assert gauge not in s.free
    assert st.poses[0, 2] == s.x0[gauge]


@pytest.fixture(scope="module")
def model(soft_peer_problem) -> FactorModel:  # noqa: ANN001
    problem, log, truth = soft_peer_problem()
    s = stage_setup(problem, log, truth, None)
    return FactorModel(s.nlp, s.x0, s.p, s.free, centroid_weight=1e6)


def test_replayed_residuals_are_the_casadi_ones(model: FactorModel) -> None:
    import symforce.symbolic as sf

    from tactile_nlp.bench.peers.sx_symbolic import replay

    rng = np.random.default_rng(0)
    for kind, kd in model.kinds.items():
        fn = kd.function
        xs = [sf.Symbol(f"x{i}") for i in range(fn.nnz_in(0))]
        ps = [sf.Symbol(f"p{i}") for i in range(fn.nnz_in(1))]
        out = replay(fn, [xs, ps])[0]
        item = len(kd.params) // 2
        x = kd.x_template[item] + 0.01 * rng.standard_normal(len(xs))
        p = kd.params[item]
        sub = {**dict(zip(xs, map(float, x))), **dict(zip(ps, map(float, p)))}
        got = np.array([float(sf.S(o).subs(sub).evalf()) for o in out])
        ref = np.asarray(fn(x, p)).ravel()
        np.testing.assert_allclose(got, ref, rtol=1e-10, atol=1e-10 * max(1.0, np.abs(ref).max()),
                                   err_msg=kind)


def test_generated_linearization_is_the_casadi_one(model: FactorModel) -> None:
    from tactile_nlp.bench.peers.symforce_lm import _casadi_linearization, _generate

    f = next(f for f in model.factors if f.kind == "shape")  # the smallest kind to generate
    kd = model.kinds[f.kind]
    x = np.zeros(max(np.concatenate(model.variables)) + 1)
    for idx, pos in zip([model.variables[v] for v in f.variables], f.positions):
        x[idx] = kd.x_template[f.item][pos] + 0.05
    values = [x[model.variables[v]] for v in f.variables]
    generated = _generate(kd, f.positions, f.kind)
    c = np.concatenate([kd.x_template[f.item], kd.params[f.item]]).reshape(-1, 1)
    got = generated(*[v.reshape(-1, 1) for v in values], c)
    ref = _casadi_linearization(model, f)(*values)
    for k, (g, r) in enumerate(zip(got, ref)):  # residual, Jacobian, Hessian, gradient
        g = np.asarray(g, dtype=float).reshape(r.shape)
        if k == 2:  # SymForce fills the Hessian's lower triangle only
            g, r = np.tril(g), np.tril(r)
        np.testing.assert_allclose(g, r, rtol=1e-9, atol=1e-9 * max(1.0, np.abs(r).max()))


_TINY_OPTIMIZE = """
import numpy as np
from symforce.opt.numeric_factor import NumericFactor
from symforce.opt.optimizer import Optimizer
from symforce.values import Values
{silence}
def lin(x):
    r, J = np.array([x - 2.0]), np.array([[1.0]])
    return r, J, J.T @ J, J.T @ r
f = NumericFactor(keys=["x"], optimized_keys=["x"], linearization_function=lin)
print("x =", Optimizer(factors=[f], optimized_keys=["x"]).optimize(Values(x=0.0))
      .optimized_values["x"])
"""


@pytest.mark.parametrize("silenced", [False, True])
def test_symforces_timer_table_is_kept_off_stdout(silenced: bool) -> None:
    """SymForce prints its timer table when the process ends; the peer silences it (the
    unsilenced run shows that the table would be there)."""
    import subprocess
    import sys

    silence = ("from tactile_nlp.bench.peers.symforce_lm import _silence_timing_table_at_exit\n"
               "_silence_timing_table_at_exit()") if silenced else ""
    out = subprocess.run([sys.executable, "-c", _TINY_OPTIMIZE.format(silence=silence)],
                         capture_output=True, text=True, timeout=120, check=True).stdout
    assert "x = 2.0" in out
    assert ("TicToc" in out) is not silenced
