"""The time-to-G split of a bench run's records (tactile_nlp/bench/race.py)."""

from __future__ import annotations

import pytest

from tactile_nlp.bench.race import leads, split, table


def _records() -> list[dict]:
    ipopt = {"config": {"T": 10000, "solver": "ipopt", "motion": "hard"},
             "label": "ipopt hard T=10000 N=8", "build_solve_s": 2.0, "symbolic_s": 0.4,
             "nlpsol_s": 0.1, "last_stage_solve_s": 0.9, "last_stage_iterations": 3,
             "time_to_G_s": 1.4, "G_mm": 0.04}
    peer = {"config": {"T": 10000, "solver": "ceres_c", "motion": "soft"},
            "label": "ceres_c soft T=10000 N=8 K,L x100000", "build_solve_s": 3.0,
            "time_to_G_s": 0.7, "G_mm": 0.06,
            "last_stage": {"build_s": 0.1, "solve_s": 2.5, "iterations": 50,
                           "trace": [(0.05, 0.2), (0.1, 0.08), (0.2, 0.04), (0.3, 0.03)]}}
    structured = {"config": {"T": 10000, "solver": "structured", "motion": "hard"},
                  "label": "structured hard T=10000 N=8", "build_solve_s": 1.0,
                  "symbolic_s": 0.1, "nlpsol_s": 0.0, "last_stage_solve_s": 0.5,
                  "last_stage_iterations": 5, "time_to_G_s": None, "G_mm": 0.04}
    return [ipopt, peer, structured, {"config": {"T": 400, "solver": "gtsam"},
                                      "label": "failed", "status": "timeout"}]


def test_split_and_leads() -> None:
    recs = _records()
    ip, pe, st = (split(r) for r in recs[:3])
    assert split(recs[3]) is None
    assert ip["earlier_s"] == pytest.approx(0.6) and ip["build_s"] == pytest.approx(0.5)
    assert ip["to_G_in_last_s"] == pytest.approx(0.3)
    assert pe["earlier_s"] == pytest.approx(0.4)
    assert pe["iterations_to_G"] == 3 and pe["to_G_in_last_s"] == pytest.approx(0.2)
    assert pe["s_per_iteration"] == pytest.approx(0.05)
    assert st["time_to_G_s"] is None
    lines = leads(recs)
    assert len(lines) == 2
    assert "ipopt hard" in lines[0] and "0.50x as fast" in lines[0]
    assert "whole run 1.00 s" in lines[1] and "0.70x as fast" in lines[1]
    text = table(recs)
    assert text.index("ceres_c") < text.index("structured") < text.index("ipopt hard")
