"""The structured solver's KKT assembly in the compiled kernels against the NumPy one, on
the square (hard and soft motion) and on a log with a gap; without a C compiler the NumPy
assembly serves (as tests/nlp/test_lazy_nlp.py does for the item functions)."""

from __future__ import annotations

import numpy as np
import pytest

from tactile_nlp.base.compiler import compiler_path, has_compiler
from tactile_nlp.config.problem import load_problem
from tactile_nlp.estimate import kkt_assembly
from tactile_nlp.estimate import structured_solver as ss
from tactile_nlp.estimate.pipeline import estimate, load_data
from tactile_nlp.nlp import compiled as compiled_mod
from tactile_nlp.nlp.item_blocks import ItemBlocks

GAP = ["data.simulate.gaps=[[1000,1150]]"]  # 150 steps lost: the chain is cut


def _kernels() -> tuple[object, object]:
    """The compiled kernels, which a found compiler must build."""
    kern = kkt_assembly.kernels()
    assert kern is not None, f"{compiler_path()} did not build the KKT assembly kernels"
    return kern


def _system(square_yaml, overrides):
    problem = load_problem(square_yaml, overrides + ["estimation.uncertainty.enabled=false",
                                                     "estimation.solver.max_iter=1"])
    log, truth, _ = load_data(problem)
    est = estimate(problem, log, truth)
    ib = ItemBlocks(est.nlp.structure, est.nlp.terms)
    x = est.x0 + 0.01 * np.random.default_rng(2).standard_normal(len(est.x0)) * (
        est.lbx < est.ubx)
    blocks = ss._merged(ib.evaluate(x, est.p))
    return ss._Indexing(ib, blocks, est.lbx == est.ubx), blocks, est


@pytest.mark.skipif(not has_compiler(), reason="no C compiler")
@pytest.mark.parametrize("extra", [["estimation.motion=hard"], ["estimation.motion=soft"],
                                   GAP], ids=["hard", "soft", "gap"])
def test_the_compiled_assembly_agrees_with_numpys(square_yaml, short_overrides, extra):
    _kernels()
    ix, blocks, est = _system(square_yaml, short_overrides + extra)
    if extra == GAP:
        assert est.data.cut_intervals  # the gap cuts the chain
    assert ix.fixed.any()  # held variables are left out by both
    ref, g_ref = ss._assemble(ix, blocks, 1e-3, compiled=False)
    ref = [a.copy() for a in (ref.ab, ref.cb, ref.bb, ref.rc, ref.rb)] + [g_ref]
    got, g = ss._assemble(ix, blocks, 1e-3, compiled=True)
    assert ix.placement is not None  # the kernels ran
    for a, b in zip(ref, (got.ab, got.cb, got.bb, got.rc, got.rb, g)):
        assert a.shape == b.shape
        assert np.abs(a - b).max() <= 1e-12 * max(np.abs(a).max(), 1.0)
    assert np.abs(ref[0]).max() > 0 and np.abs(ref[1]).max() > 0  # something was placed


@pytest.mark.skipif(not has_compiler(), reason="no C compiler")
def test_an_entry_outside_the_band_is_refused(square_yaml, short_overrides):
    ix, blocks, _ = _system(square_yaml, short_overrides)
    sysm = ss._System(ix)
    cost = next(b for b in blocks if b.role == "cost" and b.jac.shape[0] > 1)
    fn = _kernels()[0]
    pl = kkt_assembly.Placement(ix.x_chain, ix.x_border, ix.fixed, ix.chain_pos)
    with pytest.raises(ValueError, match="outside the band"):  # a band of half-width 0
        kkt_assembly.add_cost(fn, pl, cost.jac, cost.rows, cost.cols, 0, sysm.ab,
                              sysm.cb, sysm.rc, sysm.rb)


def test_without_a_compiler_the_numpy_assembly_serves(square_yaml, short_overrides,
                                                      monkeypatch):
    monkeypatch.setenv("CC", "/nonexistent/cc")
    monkeypatch.setattr(compiled_mod, "_kernels", {})
    assert kkt_assembly.kernels() is None
    ix, blocks, _ = _system(square_yaml, short_overrides)
    ref, g_ref = ss._assemble(ix, blocks, 1e-3, compiled=False)
    ref = [a.copy() for a in (ref.ab, ref.cb, ref.bb, ref.rc, ref.rb)] + [g_ref]
    got, g = ss._assemble(ix, blocks, 1e-3, compiled=True)
    assert ix.placement is None  # no kernel ran
    for a, b in zip(ref, (got.ab, got.cb, got.bb, got.rc, got.rb, g)):
        np.testing.assert_array_equal(a, b)
