"""Fast checks of the benchmark helpers (no solves)."""

from __future__ import annotations

import numpy as np
import pytest

from tactile_nlp.bench.report import exponents, fit_exponent, table
from tactile_nlp.bench.runner import Config, default_configs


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
    from tactile_nlp.bench.report import profile_table

    rec = {"label": "ipopt hard T=400 N=8", "config": {"solver": "ipopt"}, "symbolic_s": 0.1,
           "nlpsol_s": 0.02, "last_stage_solve_s": 0.3,
           "timing": {"nlp_f": 0.01, "nlp_jac_g": 0.1, "nlp_grad_f": 0.05}}
    peer = {"label": "trf", "config": {"solver": "trf"}, "timing": {"njev": 3}}
    rows = profile_table([rec, peer]).splitlines()
    assert len(rows) == 5  # caption, blank, header, rule, one IPOPT row (the peer has none)
    cells = [c.strip() for c in rows[-1].strip("|").split("|")]
    assert cells[1] == "0.12" and cells[-3] == "0.140" and cells[-2] == "0.300"
    assert cells[-1] == "0.00"  # no earlier stage
    rec["build_solve_s"] = 0.12 + 0.3 + 0.25  # a coarse stage of 0.25 s before
    cells = [c.strip() for c in profile_table([rec]).splitlines()[-1].strip("|").split("|")]
    assert cells[-1] == "0.25"


def test_stiff_and_thread_variants_are_labelled_and_kept_out_of_the_exponents(square_yaml):
    from tactile_nlp.bench.runner import _peer_summary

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
    recs[3]["best_G"] = (1.5, 11.8)  # the paper-weight peer never reaches 0.05 mm
    recs[4]["time_to_G_s"] = 0.6  # the stiff one does, after 0.6 s of its 1.0 s
    recs[0]["time_to_G_s"] = 0.15  # IPOPT hard, after 0.15 s of its 0.2 s
    lines = _peer_summary(recs)
    # the paper-weight peer against IPOPT hard; the stiff peer against hard and the same cost
    assert len(lines) == 3
    assert "never G <= 0.05 mm (best 11.8000 mm at 1.50 s)" in lines[0]
    assert "IPOPT 10.0x faster (whole runs)" in lines[0]
    assert "G <= 0.05 mm after 0.60 s" in lines[1] and "4.0x faster (time to G)" in lines[1]
    assert "K,L x10000" in lines[2] and "2.0x faster (whole runs)" in lines[2]


def test_bad_list_arguments_are_usage_errors(capsys) -> None:
    import pytest

    from tactile_nlp.commands.bench import main

    for bad in (["--stiff", "abc"], ["--T", "400,x"], ["--N", "-3"], ["--threads", "0"],
                ["--peer", "trf,g2o"]):
        with pytest.raises(SystemExit) as exc:
            main(bad)
        assert exc.value.code == 2
        assert bad[0] in capsys.readouterr().err


def test_full_rate_logs_scale_the_push(square_yaml) -> None:
    from tactile_nlp.bench.runner import log_overrides
    from tactile_nlp.config.problem import load_problem

    assert log_overrides(square_yaml, 10000) == []
    over = log_overrides(square_yaml, 100000)
    sim = load_problem(square_yaml, over).data.simulate
    assert (sim.steps, sim.step_mm) == (100000, 0.02)  # the same path, 10 times the samples
    assert (sim.probe_pushes.every, sim.probe_pushes.steps) == (400, 40)
    big = Config(100000, 8, "hard")
    assert (big.rows, big.subsample) == (100000, 1)
    assert big.load(square_yaml).data.simulate.steps == 100000
    with pytest.raises(ValueError, match="multiple"):
        log_overrides(square_yaml, 15000)


def test_peer_configs() -> None:
    from tactile_nlp.bench.runner import peer_configs

    labels = [c.label for c in peer_configs(["trf", "ceres"], [400], 8, [1e5], 1)]
    assert labels == ["trf soft T=400 N=8", "trf soft T=400 N=8 K,L x100000",
                      "ceres soft T=400 N=8 K,L x100000", "ipopt soft T=400 N=8 K,L x100000"]
    # without stiff factors every peer runs the paper's weights
    assert [c.solver for c in peer_configs(["gtsam"], [400], 8, [], 1)] == ["gtsam"]


def test_ratio_lines_and_peer_table() -> None:
    from tactile_nlp.bench.report import peer_table, ratio_lines

    def hard(t, s, mb):
        return {"config": Config(t, 8, "hard").__dict__, "label": f"ipopt hard T={t} N=8",
                "knots": t, "build_solve_s": s, "maxrss_mb": mb, "G_mm": 0.04}

    sim = {"config": Config(10000, 0, "-", "simulate").__dict__, "label": "simulate",
           "simulate_s": 0.1, "rows": 10000}
    lines = ratio_lines([sim, hard(400, 0.5, 80), hard(10000, 1.0, 300),
                         hard(100000, 20.0, 3500)])
    assert "**2.0x** (target <= 2x: met)" in lines[0]
    assert "**20.0x** (target <= 12x: not met)" in lines[1]
    assert "3,500 MB** (target < 1,024 MB: not met)" in lines[2]
    assert "**0.20x** the T=400 build+solve (target <= 2x: met)" in lines[3]
    peer = {"config": Config(400, 8, "soft", "gtsam", stiff=1e5).__dict__, "label": "gtsam",
            "knots": 400, "build_solve_s": 3.0, "solve_s": 2.5, "callbacks_s": 1.5,
            "model_s": 0.5, "time_to_G_s": 0.8, "best_G": (2.0, 0.007), "G_mm": 0.0071,
            "peer_iterations": 30, "evaluations": 40, "status": "converged"}
    missing = {"config": Config(400, 8, "soft", "ceres").__dict__, "label": "ceres",
               "status": "worker failed"}
    rows = peer_table([hard(400, 0.25, 80), peer, missing]).splitlines()
    assert len(rows) == 4  # header, rule, the two peers (IPOPT rows are not peers)
    cells = [c.strip() for c in rows[2].strip("|").split("|")]
    assert cells[3:5] == ["0.80", "0.0070 (2.00)"] and cells[-2] == "1.00"  # own: 2.5 - 1.5
    assert "worker failed" in rows[3]


def test_bench_end_to_end(tmp_path, square_yaml, monkeypatch) -> None:
    """A small bench run: the simulator, a subsampled and a full-rate row (twice the file's
    rows: a second log, and a coarse stage first), trf, and a peer reported missing."""
    import json

    from tactile_nlp.bench import runner as bench
    from tactile_nlp.bench.peers import base as peers

    problem = tmp_path / "small.yaml"
    text = square_yaml.read_text().replace("steps: 10000 ", "steps: 600 ")
    text = text.replace("max_knots: 400", "max_knots: 60").replace("max_iter: 50}", "max_iter: 3}")
    problem.write_text(text.replace("max_iter: 500 ", "max_iter: 4 "))  # the rows, not their G
    real = peers.missing_library
    monkeypatch.setattr(peers, "missing_library",
                        lambda n: "gtsam is not here" if n == "gtsam" else real(n))
    out = tmp_path / "out"
    argv = ["--problem", str(problem), "--T", "60,1200", "--N", "6", "--motion", "hard",
            "--peer", "trf,gtsam", "--peer-T", "60", "--simulate", "--out", str(out),
            "--markdown"]
    from tactile_nlp.commands.bench import main as bench_main

    assert bench_main(argv) == 0
    payload = json.loads((out / "benchmarks.json").read_text())
    recs = {r["label"]: r for r in payload["records"]}
    assert set(recs) == {"simulate 600 steps", "ipopt hard T=60 N=6", "ipopt hard T=1200 N=6",
                         "trf soft T=60 N=6"}
    assert recs["simulate 600 steps"]["rows"] == 600
    full = recs["ipopt hard T=1200 N=6"]
    assert full["knots"] == 1200 and full["stages"]  # every sample of the 1,200-row log
    assert full["G_trace_s"] > 0.0  # IPOPT's G trace ran, its time left out of the solve
    assert full["time_to_G_s"] is None or full["time_to_G_s"] <= full["build_solve_s"]
    assert recs["ipopt hard T=60 N=6"]["knots"] == 60
    trf = recs["trf soft T=60 N=6"]
    assert trf["callbacks_s"] > trf["model_s"] > 0 and trf["best_G"] is not None
    assert set(payload["simulate_s"]) == {"600", "1200"}
    assert payload["machine"]["blas_threads"] == 1
    assert bench.blas_env(1) == {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1",
                                 "MKL_NUM_THREADS": "1"}
    assert payload["skipped"] == ["gtsam is not here: its rows are left out"]
    md = (out / "benchmarks.md").read_text()
    assert "| trf soft T=60 N=6 |" in md and "time to G <= 0.05 mm" in md
    assert "- gtsam is not here: its rows are left out" in md


def test_iteration_trace_time_to_G() -> None:  # noqa: N802
    from tactile_nlp.bench.trace import IterationTrace

    trace = IterationTrace(truth=None, knots=np.arange(3))
    trace.points = [(0.1, 3.0), (0.2, 0.06), (0.3, 0.049), (0.4, 0.03)]
    assert trace.time_to_G(1.5, 0.05) == pytest.approx(1.8)
    assert trace.time_to_G(1.5, 0.01) is None


def test_the_structured_solvers_g_trace_follows_its_iterates(square_yaml, short_overrides):
    """The G trace on the structured solver's iterates: from the start point's G to the
    result's, in the solver's own time, the G evaluations' time kept apart."""
    from tactile_nlp.bench.trace import IterationTrace
    from tactile_nlp.config.problem import load_problem
    from tactile_nlp.estimate.pipeline import estimate, load_data

    problem = load_problem(square_yaml, short_overrides + [
        "estimation.uncertainty.enabled=false", "estimation.solver.method=structured"])
    log, truth, _ = load_data(problem)
    trace = IterationTrace(truth, np.arange(0, len(log.probe), 10))  # subsample 10
    est = estimate(problem, log, truth, on_iterate=trace.structured)
    s = est.solve
    assert s.stats.get("solver") == "structured" and "structured_status" not in s.stats
    assert np.array_equal(est.knots, trace.knots)  # the trace's truth rows are the knots
    assert len(trace.points) == s.iterations + 1  # the start, then every accepted step
    ts, gs = np.array(trace.points).T
    assert gs[0] == pytest.approx(est.metrics_initial["G_mm"], rel=1e-9)
    assert gs[-1] == pytest.approx(est.metrics["G_mm"], rel=1e-9)
    assert gs[-1] < 0.5 * gs[0]  # the solve moved G
    assert np.all(np.diff(ts) > 0) and ts[-1] <= s.solve_s - trace.paused_s
    assert trace.paused_s > 0


def test_race_lines_name_the_fastest_peer() -> None:
    from tactile_nlp.bench.report import race_lines

    def rec(t, solver, reach, motion="soft", stiff=1e5):
        return {"config": Config(t, 8, motion, solver, stiff=stiff).__dict__,
                "label": f"{solver} T={t}", "time_to_G_s": reach, "build_solve_s": 1.0}

    recs = [rec(400, "ipopt", 0.2, "hard", 1.0), rec(400, "ceres", 0.3),
            rec(400, "symforce", None), rec(10000, "ipopt", 2.0, "hard", 1.0),
            rec(10000, "ceres", 5.0), rec(10000, "gtsam", 4.0),
            rec(10000, "structured", 1.0, "hard", 1.0)]
    lines = race_lines(recs)
    assert "fastest peer (ceres T=400) after 0.30 s: IPOPT **1.50x** faster (target ahead: met)" \
        in lines[0]
    assert "(gtsam T=10000) after 4.00 s: IPOPT **2.00x** faster (target >= 3x: not met)" \
        in lines[1]
    assert lines[2].startswith("T=10,000: the structured solver reaches G <= 0.05 mm after "
                               "1.00 s") and "structured **4.00x** faster (target >= 3x: met)" \
        in lines[2]
    assert len(lines) == 3  # no structured row at T = 400: no line


def test_structured_rows_alternate_with_ipopts_and_are_compared() -> None:
    from tactile_nlp.bench.report import ratio_lines
    from tactile_nlp.commands.bench import _solver_list

    cfgs = default_configs([400, 10000], [8], ["hard"], 400, ("ipopt", "structured"))
    assert [c.label for c in cfgs] == ["ipopt hard T=400 N=8", "structured hard T=400 N=8",
                                       "ipopt hard T=10000 N=8",
                                       "structured hard T=10000 N=8"]

    def row(solver, t, s):
        return {"config": Config(t, 8, "hard", solver).__dict__, "label": solver,
                "knots": t, "build_solve_s": s, "G_mm": 0.04, "cost": 7.5}

    lines = ratio_lines([row("ipopt", 400, 1.0), row("ipopt", 10000, 6.0),
                         row("structured", 400, 2.0), row("structured", 10000, 4.0)])
    assert any("(structured hard, N = 8): 4.00 / 2.00 s = **2.0x** (target <= 2x: met)" in x
               for x in lines)
    assert any("T=10,000 structured against IPOPT" in x and "**0.67x**" in x for x in lines)
    import argparse

    assert _solver_list("ipopt,structured") == "ipopt,structured"
    with pytest.raises(argparse.ArgumentTypeError):
        _solver_list("mumps")
