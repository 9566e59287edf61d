"""The bench's limit column: the floor's factorisation flops and the row it reports."""

import numpy as np

from tactile_nlp.bench.limit import dense_flop_rate, kkt_floor_flops, limit_row, limit_table


def test_floor_flops_grow_linearly_in_knots_and_quadratically_in_the_border():
    assert kkt_floor_flops(2000, 16) == 2 * kkt_floor_flops(1000, 16)
    # per knot: 6^3 + 2 * 36 * 16 + 6 * 256
    assert kkt_floor_flops(1, 16) == 216 + 1152 + 1536
    assert kkt_floor_flops(1, 32) - kkt_floor_flops(1, 16) > kkt_floor_flops(1, 16) - 216


def test_limit_row_is_the_last_stage_per_iteration_against_the_floor():
    rec = {"config": {"solver": "ipopt", "N": 8}, "label": "ipopt hard T=10 N=8", "knots": 10,
           "last_stage_iterations": 4, "last_stage_solve_s": 0.4, "derivative_calls": 5,
           "timing": {"nlp_grad_f": 0.05}, "flop_rate": 1e9}
    row = limit_row(rec)
    assert row["measured"] == 0.1
    assert np.isclose(row["floor"], 0.01 + kkt_floor_flops(10, 16) / 1e9)
    assert np.isclose(row["gap"], 0.1 / row["floor"])
    assert "ipopt hard T=10 N=8" in limit_table([rec])
    assert limit_row({**rec, "derivative_calls": 0}) is None  # nothing to divide by


def test_the_dense_rate_is_a_plausible_number():
    assert 1e7 < dense_flop_rate(batch=200, repeats=2) < 1e13
