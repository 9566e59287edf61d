"""radius_search: the golden-section search, and the probe-radius option end to end."""

from __future__ import annotations

import pytest

from tactile_nlp.config.problem import load_problem
from tactile_nlp.estimate.pipeline import estimate, load_data
from tactile_nlp.estimate.radius_search import golden_section


def test_golden_section_finds_a_parabola_minimum():
    x, tried = golden_section(lambda r: (r - 4.83) ** 2 + 1.0, 4.0, 6.0, 0.01)
    assert x == pytest.approx(4.83, abs=0.01)
    # two inner points, then the bracket shrinks by 0.618 per evaluation until it is below
    # tol: 2 + ceil(log(0.01 / 2) / log(0.618)) = 2 + 12 = 14
    assert len(tried) == 14


def test_golden_section_rejects_a_bad_bracket():
    with pytest.raises(ValueError, match="lo < hi"):
        golden_section(abs, 1.0, 1.0, 0.1)


def test_radius_search_helps_with_a_wrong_radius(square_yaml, short_overrides):
    """Believing 5.5 mm for a 5 mm probe: the search moves the radius toward the truth and
    G drops well below the wrong-radius solve's."""
    wrong = ["estimation.probe_radius=5.5"]
    problem = load_problem(square_yaml, short_overrides + wrong)
    log, truth, _ = load_data(problem)
    plain = estimate(problem, log, truth)
    searched = load_problem(
        square_yaml, short_overrides + wrong + ["estimation.probe_radius_search.enabled=true"]
    )
    result = estimate(searched, log, truth)
    assert result.solve.success
    assert abs(result.probe_radius - 5.0) < 0.3
    assert result.metrics["G_mm"] < 0.7 * plain.metrics["G_mm"]
    assert any(s.stage.startswith("radius") for s in result.stages)
