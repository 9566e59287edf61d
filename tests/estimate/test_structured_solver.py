"""The structured Gauss-Newton solver (``estimation.solver.method: structured``): its KKT
solve against a dense one, its solution against IPOPT/MUMPS's on the square and on a log
with a gap, and its fallback to IPOPT.

Both solvers stop by the same rule (the cost's relative change below 1e-3 for three
iterations with the constraints met: IPOPT's stall stop, config.ipopt). IPOPT stops there
0.2-1.4 % above the lowest cost either finds, and cannot be run tighter on these NLPs
(with 1e-5 instead of 1e-3 it ends at a higher cost after 62 and 424 iterations; with
1e-8 it cycles across the contact kinks to its iteration limit): its cost is not defined
to better than that. So "the same solution" is asserted as: the same poses and shape to
a small fraction of the estimate's error, a cost no higher than IPOPT's (to the rule's
1e-3), and IPOPT started from the structured solution finding nothing better than 1e-3.
"""

from __future__ import annotations

import numpy as np
import pytest

from tactile_nlp.config.problem import load_problem
from tactile_nlp.estimate import pipeline
from tactile_nlp.estimate import structured_solver as ss
from tactile_nlp.estimate.pipeline import estimate, load_data
from tactile_nlp.estimate.solver import SolveOutput, solve
from tactile_nlp.nlp.item_blocks import ItemBlocks

NO_COVARIANCE = ["estimation.uncertainty.enabled=false"]
GAP = ["data.simulate.gaps=[[1000,1150]]"]  # 150 steps (60 mm of probe travel) lost


def _both(square_yaml, overrides):
    problem = {m: load_problem(square_yaml, overrides + NO_COVARIANCE
                               + [f"estimation.solver.method={m}"])
               for m in ("ipopt", "structured")}
    log, truth, _ = load_data(problem["ipopt"])
    return {m: estimate(p, log, truth) for m, p in problem.items()}


def _dense_kkt(sysm: ss._System) -> tuple[np.ndarray, np.ndarray]:
    """The assembled system as one dense matrix and right-hand side."""
    ix = sysm.ix
    n, h = ix.n_chain, ix.half_band
    A = np.zeros((n, n))
    for d in range(-h, h + 1):  # band[h + i - j, j] = A[i, j]
        j = np.arange(max(0, -d), min(n, n - d))
        A[j + d, j] = sysm.band[h + d, j]
    K = np.block([[A, sysm.cb[:n]], [sysm.cb[:n].T, sysm.bb]])
    return K, np.concatenate([sysm.rc[:n], sysm.rb])


@pytest.mark.parametrize("motion", ["hard", "soft"])
def test_the_chain_and_border_factorisation_solves_the_kkt_system(square_yaml, short_overrides,
                                                                   motion, monkeypatch):
    """Against a dense solve of the whole KKT matrix: with the compiled kernel's border
    solve (all columns in one pass) and with LAPACK's per-column one (no compiler)."""
    est = estimate(load_problem(square_yaml, short_overrides + NO_COVARIANCE + [
        f"estimation.motion={motion}", "estimation.solver.max_iter=2"]), *load_data(
        load_problem(square_yaml, short_overrides))[:2])
    ib = ItemBlocks(est.nlp.structure, est.nlp.terms)
    blocks = ss._merged(ib.evaluate(est.x0, est.p))
    ix = ss._Indexing(ib, blocks, est.lbx == est.ubx)
    sysm, _ = ss._assemble(ix, blocks, 1e-6)
    K, rhs = _dense_kkt(sysm)
    assert np.allclose(K, K.T, rtol=0, atol=1e-9 * np.abs(K).max())  # assembled symmetric
    ref = np.linalg.solve(K, rhs)
    from functools import partial

    from tactile_nlp.estimate import band_solve
    solvers = {"kernel": band_solve.lu_solve_rows,
               "lapack": partial(band_solve.lu_solve_rows, use_kernel=False)}
    if band_solve.kernel() is None:
        solvers.pop("kernel")
    steps = {}
    for name, solver in solvers.items():
        monkeypatch.setattr(ss, "lu_solve_rows", solver)
        sysm, _ = ss._assemble(ix, blocks, 1e-6)  # a fresh band: the factor overwrites it
        fac = ss._Factored(sysm)
        y, z = fac.solve(sysm.rc, sysm.rb)
        assert np.abs(np.concatenate([y, z]) - ref).max() <= 1e-8 * max(1.0, np.abs(ref).max())
        # a second right-hand side (the second-order correction's) from the same factor
        rc2, rb2 = np.roll(sysm.rc, 7), -sysm.rb
        ref2 = np.linalg.solve(K, np.concatenate([rc2[:ix.n_chain], rb2]))
        y2, z2 = fac.solve(rc2, rb2)
        assert np.abs(np.concatenate([y2, z2]) - ref2).max() <= 1e-8 * max(
            1.0, np.abs(ref2).max())
        steps[name] = np.concatenate([y, z])
    if len(steps) == 2:
        assert np.abs(steps["kernel"] - steps["lapack"]).max() <= 1e-9 * np.abs(ref).max()


def _dense_reference(ix: ss._Indexing, blocks, mu: float) -> np.ndarray:
    """The damped KKT matrix written directly from the item blocks (dense J and A, J^T J,
    the chain-and-border order), without the band assembly's views and strides."""
    n_k = ix.n_chain + ix.n_border
    perm = np.where(ix.x_chain >= 0, ix.x_chain, ix.n_chain + ix.x_border)  # x -> unknown
    K = np.zeros((n_k, n_k))
    for i, b in enumerate(blocks):
        n, m, _ = b.jac.shape
        jac = np.where(ix.fixed[b.cols][:, None, :], 0.0, b.jac)
        D = np.zeros((n * m, ix.n_x))
        rows = np.repeat(np.arange(n * m), b.cols.shape[1])
        D[rows, np.repeat(b.cols, m, axis=0).ravel()] = jac.reshape(n * m, -1).ravel()
        if b.role == "cost":
            K[np.ix_(perm, perm)] += D.T @ D
        else:
            pos = (ix.chain_pos[i].ravel() if i in ix.chain_pos
                   else ix.n_chain + ix.n_border_x + ix.border_rows[i].ravel())
            K[np.ix_(pos, perm)] += D
            K[np.ix_(perm, pos)] += D.T
    d = np.diag(K)[perm].copy()
    free = ~ix.fixed
    scale = max(d[free].max(initial=0.0), 1.0)
    K[perm[free], perm[free]] += mu * np.maximum(d[free], 1e-8 * scale) + 1e-12 * scale
    K[perm[ix.fixed], perm[ix.fixed]] = 1.0
    return K


@pytest.mark.parametrize("extra", [["estimation.motion=hard"], ["estimation.motion=soft"],
                                   GAP], ids=["hard", "soft", "gap"])
def test_the_vectorised_assembly_gives_the_kkt_matrix_of_the_item_blocks(
        square_yaml, short_overrides, extra):
    problem = load_problem(square_yaml, short_overrides + NO_COVARIANCE + extra
                           + ["estimation.solver.max_iter=1"])
    est = estimate(problem, *load_data(problem)[:2])
    ib = ItemBlocks(est.nlp.structure, est.nlp.terms)
    x = est.x0 + 0.01 * np.random.default_rng(1).standard_normal(len(est.x0)) * (
        est.lbx < est.ubx)
    blocks = ss._merged(ib.evaluate(x, est.p))
    ix = ss._Indexing(ib, blocks, est.lbx == est.ubx)
    if "hard" in extra[0]:  # the strided paths are the ones taken on an even chain
        assert all(bm.rows_stride is not None for i, bm in enumerate(ix.maps)
                   if i in ix.chain_pos)
    sysm, _ = ss._assemble(ix, blocks, 1e-3)
    K, _ = _dense_kkt(sysm)
    ref = _dense_reference(ix, blocks, 1e-3)
    assert np.abs(K - ref).max() <= 1e-10 * np.abs(ref).max()


@pytest.mark.parametrize("extra", [[], GAP], ids=["square", "gap"])
def test_structured_reaches_ipopts_solution(square_yaml, short_overrides, extra):
    runs = _both(square_yaml, short_overrides + extra)
    ip, st = runs["ipopt"], runs["structured"]
    assert st.solve.success and st.solve.stats.get("solver") == "structured"
    assert "structured_status" not in st.solve.stats  # no fallback to IPOPT
    if extra:
        assert st.data.cut_intervals  # the gap cuts the chain
    # the same point, to the stopping rule's tolerance (1e-3 relative in the cost)
    assert st.solve.f <= ip.solve.f * (1 + 1e-3)
    assert st.solve.constraint_violation <= 1e-6
    assert np.abs(st.poses[:, :2] - ip.poses[:, :2]).max() <= 0.05  # mm
    assert np.abs(st.poses[:, 2] - ip.poses[:, 2]).max() <= 1e-3  # rad
    assert np.abs(st.shape - ip.shape).max() <= 0.1  # mm
    assert abs(st.metrics["G_mm"] - ip.metrics["G_mm"]) <= 0.005
    # IPOPT from the structured solution finds no point better than the tolerance
    again = solve(st.nlp, st.solve.x, st.p, st.lbx, st.ubx)
    assert again.f >= st.solve.f * (1 - 1e-3)


def test_an_nlp_without_the_chain_structure_is_refused(square_yaml, short_overrides):
    est = estimate(load_problem(square_yaml, short_overrides + NO_COVARIANCE + [
        "estimation.solver.max_iter=1"]), *load_data(load_problem(square_yaml,
                                                                  short_overrides))[:2])
    ib = ItemBlocks(est.nlp.structure, est.nlp.terms)
    blocks = ib.evaluate(est.x0, est.p)
    b = blocks[0]  # D reads knot k: make one item read knot k + 2 as well
    b.cols = b.cols.copy()
    b.cols[1, -3:] = b.cols[3, -3:]
    with pytest.raises(ss.NotStructured):
        ss._Indexing(ib, [b] + blocks[1:], est.lbx == est.ubx)


def test_a_failed_structured_solve_falls_back_to_ipopt(square_yaml, short_overrides,
                                                       monkeypatch):
    problem = load_problem(square_yaml, short_overrides + NO_COVARIANCE
                           + ["estimation.solver.method=structured"])
    log, truth, _ = load_data(problem)

    def failing(nlp, x0, p, lbx, ubx, spec, on_iterate=None):
        return SolveOutput(np.asarray(x0), np.nan, "line search failed (test)", False, 7,
                           0.0, 0.5, np.nan, {"solver": "structured"})

    monkeypatch.setattr(pipeline, "structured_solve", failing)
    est = estimate(problem, log, truth)
    assert est.solve.success  # IPOPT's
    assert est.solve.stats["structured_status"] == "line search failed (test)"
    assert "solver" not in est.solve.stats  # IPOPT's own stats


def test_structured_and_ipopt_both_failing_is_no_success(square_yaml, short_overrides,
                                                        monkeypatch):
    """A solve neither can finish ends as IPOPT's failure (exit 3 on the command line)."""
    problem = load_problem(square_yaml, short_overrides + NO_COVARIANCE + [
        "estimation.solver.method=structured", "estimation.solver.max_iter=2"])
    log, truth, _ = load_data(problem)
    est = estimate(problem, log, truth)
    assert not est.solve.success
    assert est.solve.stats["structured_status"] == "Maximum_Iterations_Exceeded"


def test_a_bounded_variable_at_its_bound_is_no_success(square_yaml, short_overrides):
    """An estimated c held at its bound by the step rule is reported, not trusted."""
    problem = load_problem(square_yaml, short_overrides + NO_COVARIANCE + [
        "estimation.limit_surface=free", "estimation.solver.max_iter=1"])
    log, truth, _ = load_data(problem)
    est = estimate(problem, log, truth)
    i = est.nlp.layout.global_index("c")
    lbx, ubx = est.lbx.copy(), est.ubx.copy()
    x0 = est.solve.x.copy()
    ubx[i] = lbx[i] + 1e-3 * (ubx[i] - lbx[i])  # a box the solution cannot be inside
    x0[i] = lbx[i]
    ib = ItemBlocks(est.nlp.structure, est.nlp.terms)
    out = ss.solve_structured(ib, x0, est.p, lbx, ubx, ss.StructuredOptions(max_iter=30))
    assert not out.success


@pytest.mark.parametrize("globalisation", ["filter", "merit"])
def test_a_line_search_that_takes_no_step_says_which_rule_refused(
        square_yaml, short_overrides, monkeypatch, globalisation):
    """Every trial point refused (the rule made to refuse): the status names the rule."""
    problem = load_problem(square_yaml, short_overrides + NO_COVARIANCE
                           + ["estimation.solver.max_iter=1"])
    est = estimate(problem, *load_data(problem)[:2])
    monkeypatch.setattr(ss._Filter, "accepts", lambda self, *a: False)
    monkeypatch.setattr(ss, "_merit", lambda *a: np.inf)
    ib = ItemBlocks(est.nlp.structure, est.nlp.terms)
    out = ss.solve_structured(ib, est.x0, est.p, est.lbx, est.ubx, ss.StructuredOptions(
        max_iter=20, globalisation=globalisation, mu0=1e8))  # at the largest damping
    assert not out.success
    word = "the filter accepted no step" if globalisation == "filter" else "the l1 merit"
    assert out.status.startswith("line search failed: ") and word in out.status


def test_a_start_on_a_bound_is_pinned_not_a_failed_line_search(square_yaml, short_overrides):
    """``bounds="active"``: c started exactly on its upper bound with the optimum beyond
    it. The step that pushes it out is not cut to alpha = 0 for every variable (the
    default rule: a failed line search at every damping); c is held on the bound and the
    rest moves to a feasible point with it there; the end on the bound is reported."""
    problem = load_problem(square_yaml, short_overrides + NO_COVARIANCE + [
        "estimation.limit_surface=free"])
    log, truth, _ = load_data(problem)
    est = estimate(problem, log, truth)
    i = est.nlp.layout.global_index("c")
    lbx, ubx = est.lbx.copy(), est.ubx.copy()
    x0 = est.solve.x.copy()
    x0[i] = ubx[i] = est.solve.x[i] * 0.97  # the bound below the optimum's c
    ib = ItemBlocks(est.nlp.structure, est.nlp.terms)
    out = ss.solve_structured(ib, x0, est.p, lbx, ubx,
                              ss.StructuredOptions(max_iter=30, bounds="active"))
    assert out.status == "a bounded variable ends at its bound", out.status
    cut = ss.solve_structured(ib, x0, est.p, lbx, ubx, ss.StructuredOptions(max_iter=30))
    assert cut.status.startswith("line search failed"), cut.status  # the default rule
    assert out.x[i] == ubx[i]
    assert np.isfinite(out.f) and out.constraint_violation <= 1e-6  # feasible again


def test_between_feasible_points_the_filter_judges_by_the_cost():
    """The state of a 450-iteration cycle on the engine ellipse: |c|_1 2.5e-12, a damped
    step (gd -2e-9) to |c|_1 4e-13 and a 3 % higher cost. The violation's fall is noise:
    refused once the constraints are met to their tolerance (accepted without it)."""
    old, new = ss._Filter(theta0=1.0), ss._Filter(theta0=1.0, theta_feasible=1e-8)
    for filt in (old, new):
        filt.at(13.68, 2.5e-12, -2e-9)
    assert old.accepts(14.16, 4e-13, 1.0)
    assert not new.accepts(14.16, 4e-13, 1.0)
    assert new.accepts(13.68 - 1e-6, 4e-13, 1.0)


def test_the_filter_takes_a_cost_descent_the_l1_merit_refuses():
    """The state where the l1 merit stopped on the engine square (F 30.96, |c|_1 1.3e-4,
    gd -0.1, rho 3.7e3): the full step lowers the cost to 30.88 at |c|_1 3e-4. The merit
    rises (0.08 of cost for 0.6 of rho |c|_1); the filter takes it (the violation is below
    theta_min: judged by the cost), and refuses what an earlier point dominates."""
    F, theta, gd, rho = 30.96, 1.3e-4, -0.1, 3.7e3
    assert ss._merit(30.88, np.array([3e-4]), rho) > F + rho * theta  # refused before
    filt = ss._Filter(theta0=250.0)
    filt.at(F, theta, gd)
    assert filt.f_type(1.0) and filt.accepts(30.88, 3e-4, 1.0)
    assert not filt.accepts(30.97, 3e-4, 1.0)  # no Armijo decrease of the cost
    filt.entries.append((2e-4, 30.90))
    assert not filt.accepts(30.95, 3e-4, 1.0)  # dominated by the entry
    assert filt.accepts(30.88, 3e-4, 1.0)  # lower cost than the entry's
    far = ss._Filter(theta0=1.0)  # violation above theta_min: h-type, either measure
    far.at(F, 1.0, gd)
    assert not far.f_type(1.0)
    assert far.accepts(31.5, 0.5, 1.0) and not far.accepts(31.5, 1.0, 1.0)


@pytest.mark.slow
def test_structured_reaches_ipopts_optimum_on_the_engine_square(problems_dir):
    """The clean engine square at 2,000 knots, physics estimated (c, mu_c free in the last
    stage): with the l1 merit the structured solver stopped 0.3 % above IPOPT's cost (61.94
    against 61.73, G 0.3886 against 0.3799 mm). About 30 CPU s."""
    problem = {m: load_problem(problems_dir / "physics_square.yaml", NO_COVARIANCE + [
        "estimation.subsample=5", f"estimation.solver.method={m}"])
        for m in ("ipopt", "structured")}
    log, truth, _ = load_data(problem["ipopt"])
    ip, st = (estimate(problem[m], log, truth) for m in ("ipopt", "structured"))
    assert len(st.knots) == 2000 and st.solve.success
    assert "structured_status" not in st.solve.stats  # its own solve, no fallback
    assert st.solve.f <= ip.solve.f * (1 + 1e-4)
    assert st.solve.constraint_violation <= 1e-4  # the free-physics stall rule's
    assert abs(st.metrics["G_mm"] - ip.metrics["G_mm"]) <= 0.005
    assert np.abs(st.poses[:, :2] - ip.poses[:, :2]).max() <= 0.05
    assert np.abs(st.shape - ip.shape).max() <= 0.2


def test_the_stall_count_by_the_model_never_stops_before_the_default(square_yaml,
                                                                      short_overrides):
    """``stall_by_model``: a step counts as stalled only where its predicted decrease is
    small too, so the solve stops no earlier than by the default count, at a point whose
    predicted decrease is within the rule's tolerance."""
    problem = load_problem(square_yaml, short_overrides + NO_COVARIANCE
                           + ["estimation.solver.max_iter=1"])
    est = estimate(problem, *load_data(problem)[:2])
    ib = ItemBlocks(est.nlp.structure, est.nlp.terms)
    runs = {}
    for by_model in (False, True):
        trace: list = []
        opt = ss.StructuredOptions(max_iter=80, stall_by_model=by_model, trace=trace)
        runs[by_model] = (ss.solve_structured(ib, est.x0, est.p, est.lbx, est.ubx, opt), trace)
    (plain, _), (model, trace) = runs[False], runs[True]
    assert plain.success and model.success
    assert model.iterations >= plain.iterations
    last = trace[-opt.acceptable_iter:]  # the stalled steps that stopped it
    assert all(-r["gd"] / max(1.0, r["F"]) <= opt.acceptable_obj_change_tol for r in last)
