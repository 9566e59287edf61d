"""The native Ceres peer (Ceres's C++ library on compiled residual blocks) against the Python
Ceres peer on the tiny square: the same factors and options, so the same iterates, the same
answer and the same G; and its flat factor tables against the factors one by one."""

from __future__ import annotations

import numpy as np
import pytest

from tactile_nlp.bench.peers.base import get_peer, missing_library


def _native_or_skip() -> None:
    why = missing_library("ceres_c")
    if why is not None:
        pytest.skip(why)


@pytest.mark.slow  # two peer solves: about 7 CPU s
def test_native_takes_the_python_peers_steps(soft_peer_problem) -> None:
    _native_or_skip()
    pytest.importorskip("pyceres")
    problem, log, truth = soft_peer_problem("estimation.initial_guess.kind=truth+noise")
    native = get_peer("ceres_c", max_iterations=30).solve(problem, log, truth).last
    python = get_peer("ceres", max_iterations=30).solve(problem, log, truth).last
    assert native.iterations == python.iterations
    assert native.evaluations == python.evaluations
    assert native.cost == pytest.approx(python.cost, rel=1e-9)
    np.testing.assert_allclose(native.poses, python.poses, atol=1e-7)
    assert native.G_mm == pytest.approx(python.G_mm, rel=1e-7)
    gauge = native.poses[0, 2]  # mode PS: theta of knot 0 stays at its start
    assert gauge == python.poses[0, 2]
    # the traces: the python peer records the start too (iteration 0)
    np.testing.assert_allclose([g for _, g in native.trace], [g for _, g in python.trace[1:]],
                               rtol=1e-7)
    assert 0.0 < native.callback_s <= native.solve_s
    assert native.status.startswith("ceres-c ")


def test_tables_are_the_factors(soft_peer_problem) -> None:
    """The flat tables the C++ driver reads list each factor's variables, entries and
    Jacobian columns as the factor objects do (a log with a gap: the gap prior's kind; mode P
    keeps the set-up cheap, mode PS with its gauge is the slow test's)."""
    from tactile_nlp.bench.peers.base import stage_setup
    from tactile_nlp.bench.peers.ceres_native import FactorTables
    from tactile_nlp.bench.peers.factors import FactorModel

    problem, log, truth = soft_peer_problem("data.simulate.gaps=[[200, 260]]", "estimation.mode=P")
    s = stage_setup(problem, log, truth, None, lazy=True)
    assert s.est.build_s < 0.5  # the lazy set-up: no symbolic graph in the build's time
    model = FactorModel(s.nlp, s.x0, s.p, s.free, 1e6)
    assert "cut" in model.kinds
    tab = FactorTables(model)
    assert tab.n_factors == len(model.factors)
    names = list(model.kinds)
    for i, f in enumerate(model.factors):
        assert names[tab.factor_kind[i]] == f.kind and tab.factor_item[i] == f.item
        pairs = range(tab.pair_start[i], tab.pair_start[i + 1])
        assert [int(tab.pair_var[j]) for j in pairs] == f.variables
        for j, pos, col in zip(pairs, f.positions, f.jacobian_columns):
            o, n = tab.pair_offset[j], tab.var_size[tab.pair_var[j]]
            np.testing.assert_array_equal(tab.entries_pos[o:o + n], pos)
            np.testing.assert_array_equal(tab.entries_col[o:o + n], col)
