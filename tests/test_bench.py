"""Fast checks of the benchmark helpers (no solves)."""

from __future__ import annotations

import numpy as np

from tactile_nlp.bench import Config, default_configs, exponents, fit_exponent, table


def test_fit_exponent_recovers_a_power_law() -> None:
    ts = [400.0, 1000.0, 2500.0, 10000.0]
    assert abs(fit_exponent(ts, [2e-3 * t**1.1 for t in ts]) - 1.1) < 1e-9
    assert np.isnan(fit_exponent([400.0], [1.0]))


def test_configs_subsample_and_sweeps() -> None:
    assert [Config(t, 8, "hard").subsample for t in (400, 1000, 2500, 10000)] == [25, 10, 4, 1]
    cfgs = default_configs([400, 1000], [8, 16], ["hard", "soft"], soft_max_t=400)
    labels = [c.label for c in cfgs]
    assert labels == ["ipopt hard T=400 N=8", "ipopt hard T=1000 N=8", "ipopt hard T=400 N=16",
                      "ipopt soft T=400 N=8", "ipopt soft T=400 N=16"]
    assert "estimation.subsample=10" in cfgs[1].problem_overrides()


def test_table_and_exponents_from_records() -> None:
    recs = [{"config": {"T": t, "N": 8, "motion": "hard", "solver": "ipopt", "overrides": []},
             "label": f"ipopt hard T={t} N=8", "knots": t, "build_solve_s": 1e-3 * t,
             "iterations": 9, "G_mm": 0.04, "status": "ok"} for t in (400, 10000)]
    recs.append({"config": {"T": 400, "N": 8, "motion": "soft", "solver": "trf",
                            "overrides": []}, "label": "trf soft", "status": "timeout"})
    assert abs(exponents(recs)["ipopt hard"] - 1.0) < 1e-9
    text = table(recs)
    assert text.count("\n") == 4 and "timeout" in text


def test_profile_table_splits_the_solve():
    from tactile_nlp.bench import profile_table

    rec = {"label": "ipopt hard T=400 N=8", "config": {"solver": "ipopt"}, "symbolic_s": 0.1,
           "nlpsol_s": 0.02, "last_stage_solve_s": 0.3,
           "timing": {"nlp_f": 0.01, "nlp_jac_g": 0.1, "nlp_grad_f": 0.05}}
    peer = {"label": "trf", "config": {"solver": "trf"}, "timing": {"njev": 3}}
    rows = profile_table([rec, peer]).splitlines()
    assert len(rows) == 5  # caption, blank, header, rule, one IPOPT row (the peer has none)
    cells = [c.strip() for c in rows[-1].strip("|").split("|")]
    assert cells[1] == "0.12" and cells[-2] == "0.140" and cells[-1] == "0.300"


def test_stiff_and_thread_variants_are_labelled_and_kept_out_of_the_exponents(square_yaml):
    from tactile_nlp.bench import _peer_summary

    stiff = Config(400, 8, "soft", "trf", stiff=1e4)
    assert stiff.label == "trf soft T=400 N=8 K,L x10000"
    problem = stiff.load(square_yaml)
    assert (problem.estimation.weights.K, problem.estimation.weights.L) == (1e4, 1e5)
    threaded = Config(400, 8, "hard", threads=2)
    assert threaded.load(square_yaml).estimation.solver.threads == 2

    def rec(cfg, seconds, g):
        return {"config": {**cfg.__dict__}, "label": cfg.label, "knots": cfg.T,
                "build_solve_s": seconds, "G_mm": g, "status": "ok"}

    recs = [rec(Config(400, 8, "hard"), 0.2, 0.04), rec(Config(10000, 8, "hard"), 2.0, 0.039),
            rec(Config(10000, 8, "hard", threads=2), 0.2, 0.039),
            rec(Config(400, 8, "soft", "trf"), 2.0, 11.8), rec(stiff, 1.0, 0.009),
            rec(Config(400, 8, "soft", stiff=1e4), 0.5, 0.013)]
    assert abs(exponents(recs)["ipopt hard"] - np.log(10) / np.log(25)) < 1e-9
    lines = _peer_summary(recs)
    # the paper-weight peer against IPOPT hard; the stiff peer against hard and the same cost
    assert len(lines) == 3
    assert "IPOPT 10.0x faster" in lines[0]
    assert any("K,L x10000: 1.00 s" in ln and "2.0x faster" in ln for ln in lines)


def test_bad_list_arguments_are_usage_errors(capsys) -> None:
    import pytest

    from tactile_nlp.bench import main

    for bad in (["--stiff", "abc"], ["--T", "400,x"], ["--N", "-3"], ["--threads", "0"]):
        with pytest.raises(SystemExit) as exc:
            main(bad)
        assert exc.value.code == 2
        assert bad[0] in capsys.readouterr().err
