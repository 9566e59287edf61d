"""The NLP built on first use (``LazyNLP``, the structured solver's): where each term's rows
sit, the residuals and the Jacobians from the item blocks, against the built NLP; and the
item functions compiled to C against CasADi's interpreter."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from tactile_nlp.base.compiler import has_compiler
from tactile_nlp.config.problem import load_problem
from tactile_nlp.estimate import pipeline
from tactile_nlp.estimate.pipeline import load_data
from tactile_nlp.nlp import compiled as compiled_mod
from tactile_nlp.nlp.formulation import LazyNLP, build
from tactile_nlp.nlp.item_blocks import ItemBlocks


def _prepared(square_yaml, overrides):
    problem = load_problem(square_yaml, overrides)
    log, truth, _ = load_data(problem)
    prep = pipeline._prepare(problem, log, truth, None)
    x0, lbx, ubx, p = pipeline._start(problem, prep, truth, None)
    # a point off the start, so that no residual is zero by construction
    x = x0 + 0.01 * np.random.default_rng(0).standard_normal(len(x0)) * (lbx < ubx)
    return prep, x, p


@pytest.mark.parametrize("extra", [["estimation.motion=hard"], ["estimation.motion=soft"],
                                   ["data.simulate.gaps=[[1000,1150]]"]])
def test_lazy_nlp_rows_and_jacobians_match_the_built_nlp(square_yaml, short_overrides, extra):
    prep, x, p = _prepared(square_yaml, short_overrides + extra)
    built = prep.nlp
    lazy = LazyNLP(built.structure, built.terms)
    assert lazy.residual_blocks == built.residual_blocks
    assert lazy.constraint_blocks == built.constraint_blocks
    assert len(lazy.lbg) == built.g.shape[0]
    r_built = built.residual_values(x, p)
    # one layout (term_blocks) places both: its blocks tile the built rows, registry order
    for blocks, n in ((lazy.residual_blocks, len(r_built)), (lazy.constraint_blocks,
                                                             built.g.shape[0])):
        order = [t.name for t in built.terms if t.name in blocks]
        assert list(blocks) == order
        assert [b.start for b in blocks.values()] == [0] + [b.stop for b in
                                                             blocks.values()][:-1]
        assert list(blocks.values())[-1].stop == n
    np.testing.assert_allclose(lazy.residual_values(x, p), r_built, rtol=1e-12, atol=1e-12)
    r, (shape_j, rj, cj, vj), (shape_a, ra, ca_, va) = lazy.linearization(x, p)
    np.testing.assert_allclose(r, r_built, rtol=1e-12, atol=1e-12)
    Jb = ca.Function("J", [built.x, built.p], [built.residual_jacobian])(x, p)
    Ab = built.jac_g(x, p)[1]
    for (shape, rows, cols, vals), M in (((shape_j, rj, cj, vj), Jb),
                                          ((shape_a, ra, ca_, va), Ab)):
        assert shape == M.shape
        dense = np.zeros(shape)
        np.add.at(dense, (rows, cols), vals)
        np.testing.assert_allclose(dense, np.asarray(ca.DM(M)), rtol=1e-10, atol=1e-12)
        # the same pattern as CasADi's (each item's structural nonzeros), no entry twice
        sp = M.sparsity()
        want = set(zip(np.asarray(sp.row()), np.repeat(np.arange(shape[1]),
                                                        np.diff(sp.colind()))))
        got = list(zip(rows, cols))
        assert len(set(got)) == len(got)
        assert set(got) == want
    assert not lazy.is_built


@pytest.mark.skipif(not has_compiler(), reason="no C compiler")
def test_compiled_item_functions_give_the_interpreters_numbers(square_yaml, short_overrides,
                                                               tmp_path, monkeypatch):
    monkeypatch.setenv(compiled_mod.CACHE_ENV, str(tmp_path))
    monkeypatch.setattr(compiled_mod, "_loaded", {})
    prep, x, p = _prepared(square_yaml, short_overrides)
    before = compiled_mod.compile_seconds[0]
    vm = ItemBlocks(prep.nlp.structure, prep.nlp.terms)
    cc = ItemBlocks(prep.nlp.structure, prep.nlp.terms, compile_c=True)
    assert compiled_mod.compile_seconds[0] > before  # compiled into the empty cache
    libs = sorted(tmp_path.glob("functions/*.so"))
    assert libs
    for jac in (True, False):
        for a, b in zip(vm.evaluate(x, p, jacobians=jac), cc.evaluate(x, p, jacobians=jac)):
            assert a.name == b.name
            np.testing.assert_allclose(b.rows, a.rows, rtol=1e-12, atol=1e-13)
            np.testing.assert_allclose(b.jac, a.jac, rtol=1e-12, atol=1e-13)
    # a later process finds the libraries: nothing is compiled again
    monkeypatch.setattr(compiled_mod, "_loaded", {})
    again = compiled_mod.compile_seconds[0]
    ItemBlocks(prep.nlp.structure, prep.nlp.terms, compile_c=True)
    assert compiled_mod.compile_seconds[0] == again
    assert sorted(tmp_path.glob("functions/*.so")) == libs


def test_without_a_compiler_the_interpreter_serves(square_yaml, short_overrides, monkeypatch):
    monkeypatch.setenv("CC", "/nonexistent/cc")
    monkeypatch.setattr(compiled_mod, "_loaded", {})
    prep, x, p = _prepared(square_yaml, short_overrides)
    ib = ItemBlocks(prep.nlp.structure, prep.nlp.terms, compile_c=True)
    ref = ItemBlocks(prep.nlp.structure, prep.nlp.terms)
    for a, b in zip(ref.evaluate(x, p), ib.evaluate(x, p)):
        np.testing.assert_array_equal(a.jac, b.jac)


def test_lazy_nlp_builds_on_first_symbolic_use(square_yaml, short_overrides):
    prep, x, p = _prepared(square_yaml, short_overrides)
    lazy = LazyNLP(prep.nlp.structure, prep.nlp.terms)
    assert not lazy.is_built
    f = lazy.f  # IPOPT's fallback asks for the cost expression
    assert lazy.is_built and f.shape == (1, 1)
    assert lazy.built().x is lazy.x  # the same symbols
    ref = build(prep.nlp.structure, prep.nlp.terms)
    np.testing.assert_allclose(lazy.residual_values(x, p), ref.residual_values(x, p),
                               rtol=1e-12)


def test_large_functions_stay_interpreted(monkeypatch):
    x = ca.SX.sym("x", 3)
    f = ca.Function("small", [x], [ca.sin(x) * ca.cos(x)])
    monkeypatch.setattr(compiled_mod, "MAX_INSTRUCTIONS", f.n_instructions() - 1)
    assert compiled_mod.compiled(f) is None  # too large to be worth its compile time


def test_the_build_refuses_a_term_block_of_another_height_than_its_place():
    from tactile_nlp.nlp.formulation import _stack

    blocks = {"a": slice(0, 2), "b": slice(2, 5)}
    assert _stack(blocks, {"a": ca.MX.sym("a", 2), "b": ca.MX.sym("b", 3)}).shape == (5, 1)
    with pytest.raises(AssertionError, match="term b: 2 rows, 3 placed"):
        _stack(blocks, {"a": ca.MX.sym("a", 2), "b": ca.MX.sym("b", 2)})


def test_item_functions_called_in_chunks_give_one_maps_numbers(square_yaml, short_overrides,
                                                               monkeypatch):
    """The item functions run over the items in fixed chunks (a map over every knot holds
    its patterns and buffer in proportion to T): chunks of 7 items, the last one padded,
    give what one call over all items gives."""
    from tactile_nlp.nlp import item_blocks

    prep, x, p = _prepared(square_yaml, short_overrides)
    whole = ItemBlocks(prep.nlp.structure, prep.nlp.terms).evaluate(x, p)
    assert max(len(b.rows) for b in whole) > 7 and len(whole[0].rows) % 7  # a short last
    monkeypatch.setattr(item_blocks, "CHUNK", 7)
    for jacobians in (True, False):
        parts = ItemBlocks(prep.nlp.structure, prep.nlp.terms).evaluate(x, p, jacobians)
        for a, b in zip(whole, parts):
            assert a.name == b.name
            assert np.array_equal(a.rows, b.rows)
            if jacobians:
                assert np.array_equal(a.jac, b.jac)
