"""solver: IPOPT options and the stall termination, on a short simulated log."""

from __future__ import annotations

from tactile_nlp.config.problem import load_problem
from tactile_nlp.estimate.pipeline import estimate, load_data

HALF = ["data.simulate.steps=5000"]  # half the paper's push, T = 200 (the short logs of the
# other tests, 0.4 mm steps, do not show the stall: they converge either way)


def test_free_c_stops_at_the_stall_instead_of_max_iter(square_yaml):
    """A free c brings the only inequalities (its bounds); the barrier parameter stays at
    0.1 near the kinks, which used to block the stall stop until max_iter."""
    over = HALF + ["object.pressure_c_scale=1.15", "estimation.limit_surface=staged",
                    "estimation.solver.max_iter=60"]
    problem = load_problem(square_yaml, over)
    log, truth, _ = load_data(problem)
    r = estimate(problem, log, truth)
    assert r.solve.success, r.solve.status
    assert r.solve.iterations < 60
    c_true = 1.15 * r.metrics["c_true_uniform_mm"]
    assert abs(r.c / c_true - 1) < 0.01
    assert r.metrics["G_mm"] < 0.05
    # the same solve with IPOPT's default complementarity test runs to max_iter
    default_test = "estimation.solver.ipopt={acceptable_compl_inf_tol: 0.01}"
    blocked = load_problem(square_yaml, over + [default_test])
    assert estimate(blocked, log, truth).solve.status == "Maximum_Iterations_Exceeded"


def test_fixed_gauge_costs_one_gradient_an_iterate(square_yaml):
    """make_parameter_nodual: IPOPT's default treatment of the fixed gauge variable
    evaluated the objective gradient twice at every iterate (for that variable's bound
    multiplier); the same iterates come with half the calls."""
    over = HALF + ["estimation.solver.max_iter=8"]
    problem = load_problem(square_yaml, over)
    log, truth, _ = load_data(problem)
    r = estimate(problem, log, truth)
    default = load_problem(square_yaml, over + [
        "estimation.solver.ipopt={fixed_variable_treatment: make_parameter}"])
    r0 = estimate(default, log, truth)
    n, n0 = r.solve.stats["n_call_nlp_grad_f"], r0.solve.stats["n_call_nlp_grad_f"]
    assert n <= r.solve.iterations + 2
    assert n0 >= 2 * r0.solve.iterations
    assert r.solve.iterations == r0.solve.iterations
    assert abs(r.solve.f - r0.solve.f) <= 1e-9 * abs(r0.solve.f)


def test_iterate_cache_evaluates_each_iterate_once_and_changes_nothing(square_yaml):
    """The cached grad_f / jac_g / hess_lag (one evaluation per iterate) give IPOPT the same
    numbers as the three separate CasADi functions: the same iterates, bit for bit."""
    import numpy as np

    from tactile_nlp.estimate import solver as solver_mod

    problem = load_problem(square_yaml, HALF + ["estimation.solver.max_iter=6"])
    log, truth, _ = load_data(problem)
    made = []

    def factory(cached):
        def make(nlp, options):
            s = solver_mod.make_solver(nlp, options, cached=cached)
            made.append(s)
            return s
        return make

    plain = estimate(problem, log, truth, solver_factory=factory(False))
    fast = estimate(problem, log, truth, solver_factory=factory(True))
    np.testing.assert_array_equal(fast.solve.x, plain.solve.x)
    assert fast.solve.iterations == plain.solve.iterations
    assert made[0]._tactile_oracles is None
    cache = made[1]._tactile_oracles["cache"]
    n = fast.solve.iterations
    # IPOPT asks for grad_f, jac_g and hess_lag at every iterate: 3 requests, 1 evaluation
    assert cache.requests >= 3 * n
    assert n <= cache.evaluations <= n + 3
