"""The calibration check's verdict on its z-scores: too narrow, right, or too wide
(conservative), the last from the check's own sampling spread; and where it applies."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from tactile_nlp.config.problem import load_problem
from tactile_nlp.estimate.calibration_check import (
    OVERLAP_SCALE,
    conservative_limit,
    not_applicable,
    of_scores,
)

ROOT = Path(__file__).resolve().parents[2]


def _scores(scale: float, n: int, seed: int) -> list[float]:
    """|z| of n points whose bands are ``scale`` times too narrow (1: right)."""
    z = np.abs(np.random.default_rng(seed).standard_normal(n)) * OVERLAP_SCALE * scale
    return z.tolist()


def test_bands_three_times_too_wide_read_as_conservative():
    flagged = [of_scores(_scores(1 / 3, 20, s)).conservative for s in range(50)]
    assert np.mean(flagged) > 0.5  # 20 points: the user's case (k95 0.33)
    c = of_scores(_scores(1 / 3, 40, 0))
    assert c.holds and c.conservative and "conservative" in c.verdict


def test_right_bands_are_rarely_called_conservative_or_narrow():
    checks = [of_scores(_scores(1.0, 20, s)) for s in range(200)]
    assert np.mean([c.conservative for c in checks]) < 0.05
    assert np.mean([not c.holds for c in checks]) < 0.05
    assert all(c.verdict == "the bands hold" for c in checks if c.holds and not c.conservative)


def test_narrow_bands_fail_the_check():
    c = of_scores(_scores(3.0, 40, 0))
    assert not c.holds and "too narrow" in c.verdict


def test_the_conservative_limit_rises_with_the_points():
    limits = [conservative_limit(n) for n in (10, 20, 40, 100)]
    assert limits == sorted(limits) and limits[-1] < 1.0
    assert conservative_limit(20) == conservative_limit(20)  # fixed seed


def test_the_check_applies_to_mode_ps_with_the_posterior_only():
    square = ROOT / "problems" / "square.yaml"
    assert not_applicable(load_problem(square)) is None
    why = not_applicable(load_problem(square, ["estimation.mode=P"]))
    assert "mode PS only" in why  # and what to do instead for the pose bands (every import)
    assert "--model-error --reference-std" in why and "estimation.physics.profile" in why
    assert "uncertainty" in not_applicable(
        load_problem(square, ["estimation.uncertainty.enabled=false"]))


def test_each_parts_solve_is_reported_and_an_unfinished_part_qualifies_the_verdict():
    """A user's second part ran ~490 of 500 IPOPT iterations and the check said "the bands
    hold" with no word of it: each part's solve is recorded (calibration_check.json) and
    said; a part that is no success qualifies the verdict."""
    from types import SimpleNamespace

    from tactile_nlp.estimate.calibration_check import part_solve

    def fake(success, status, stages, failure=None):  # noqa: ANN001, ANN202
        return SimpleNamespace(solve=SimpleNamespace(success=success, status=status),
                               total_iterations=sum(it for _, _, it in stages) + 5,
                               failure=failure,
                               stages=[SimpleNamespace(stage=n, status=st, iterations=it)
                                       for n, st, it in stages])

    ok = part_solve(fake(True, "Solve_Succeeded", [("main", "Solve_Succeeded", 20)]), 0, 600)
    capped = part_solve(fake(False, "Solve_Succeeded",
                             [("main", "Maximum_Iterations_Exceeded", 500)],
                             "IPOPT: Maximum_Iterations_Exceeded"), 400, 1000)
    assert ok == {"rows": [0, 600], "success": True, "status": "Solve_Succeeded",
                  "iterations": 25, "failure": None, "unconverged_stages": []}
    assert capped["unconverged_stages"] == ["main"] and capped["iterations"] == 505
    z = list(np.abs(np.random.default_rng(1).standard_normal(40)))
    both = of_scores(z, part_solves=[ok, ok])
    assert both.parts_converged and both.verdict in ("the bands hold",
                                                     "the bands are too narrow for this log")
    one = of_scores(z, part_solves=[ok, capped])
    d = one.as_dict()
    assert d["parts_converged"] is False and d["part_solves"][1]["unconverged_stages"] == ["main"]
    assert one.verdict.startswith("no verdict: part 2 (rows 400-1000) is no success")
    assert d["holds"] is None and d["conservative"] is None and d["verdict"] == one.verdict
    assert "the bands hold" not in one.verdict

    lines = one.part_lines()
    assert lines[0] == ("part 1 (rows 0-600): Solve_Succeeded, 25 IPOPT iterations over its "
                        "stages, success")
    assert "no success (IPOPT: Maximum_Iterations_Exceeded)" in lines[1]
    assert lines[1].endswith("stages not converged: main")


def test_both_parts_failed_gives_no_verdict_even_where_k95_would_pass():
    """A user's check said "k95 0.56: the bands hold" and only then that both parts were no
    success (the truth: 7-44 % inside 2 sd): with the parts failed there is no verdict, in
    the log line and in calibration_check.json."""
    bad = {"rows": [0, 2021], "success": False, "status": "Solved_To_Acceptable_Level",
           "iterations": 99, "failure": "the log does not decide the outline",
           "unconverged_stages": []}
    z = list(np.abs(np.random.default_rng(2).standard_normal(16)) * 0.3)  # k95 well < 1.5
    c = of_scores(z, part_solves=[bad, dict(bad, rows=[1350, 3365])])
    assert c.holds  # the number alone would pass ...
    assert c.verdict.startswith("no verdict: part 1 (rows 0-2021) and part 2 (rows "
                                "1350-3365) are no success")  # ... but it is not read
    assert "hold" not in c.verdict and "conservative" not in c.verdict
    d = c.as_dict()
    assert d["holds"] is None and d["conservative"] is None and d["k95"] == c.k95
    ok = dict(bad, success=True, failure=None)
    assert of_scores(z, part_solves=[ok, ok]).as_dict()["holds"] is True
