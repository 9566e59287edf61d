"""The sweep's figures from table rows: bar charts and Fig. 8 noise panels."""

from __future__ import annotations

import pytest

from tactile_nlp.output import figures as plotting
from tactile_nlp.sweep.figures import write_figures
from tactile_nlp.sweep.spec import load_sweep

FIGURES = """figures:
  - {type: bars, file: bars.png, value: G_mm, ylabel: "G (mm)"}
  - type: noise
    file: noise.png
    panels:
      - {title: contact noise, x: data.simulate.noise.contact_mm, xlabel: mm,
         experiments: [P]}
"""


def _rows():  # noqa: ANN202
    rows = []
    for form, seed, G, failed in (("hard", 0, 1.0, False), ("hard", 1, 3.0, False),
                                  ("soft", 0, 10.0, False), ("soft", 1, None, True)):
        rows.append({"experiment": "P", "formulation": form, "steps": 600, "contact_mm": 0.1,
                     "subsample": 10, "control_points": 6, "max_iter": 50, "seed": seed,
                     "G_mm": G, "failed": failed,
                     "x_values": {"data.simulate.noise.contact_mm": 0.1}})
    return rows


def test_noise_panel_means_over_seeds_of_the_cases_that_did_not_fail(
    tiny_sweep, tmp_path, monkeypatch
) -> None:
    drawn = []
    monkeypatch.setattr(plotting, "plot_noise_sensitivity",
                        lambda path, panels: drawn.append(panels) or path)
    sw = load_sweep(tiny_sweep("cases:\n  - {name: P, set: {estimation.mode: P}}\n" + FIGURES))
    sw.figures = [f for f in sw.figures if f["type"] == "noise"]
    assert write_figures(sw, tmp_path, _rows()) == [tmp_path / "noise.png"]
    (panel,) = drawn[0]
    hard, soft = panel["series"]
    assert hard["x"] == [0.1] and hard["mean"] == [2.0]
    assert hard["std"] == [pytest.approx(2**0.5)]
    assert soft["mean"] == [10.0] and soft["std"] == [0.0] and soft["label"] == "motion soft"
    assert (panel["title"], panel["xlabel"]) == ("contact noise", "mm")


def test_figures_are_written(tiny_sweep, tmp_path) -> None:
    sw = load_sweep(tiny_sweep("cases:\n  - {name: P, set: {estimation.mode: P}}\n" + FIGURES))
    rows = _rows()
    files = write_figures(sw, tmp_path, rows)
    assert files == [tmp_path / "bars.png", tmp_path / "noise.png"]
    for f in files:
        assert f.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # one bar per experiment and matrix values; the formulation groups the bars
    assert {r["bar_label"] for r in rows if not r["failed"]} == {
        "P steps=600 contact_mm=0.1 subsample=10 control_points=6 max_iter=50 seed=0",
        "P steps=600 contact_mm=0.1 subsample=10 control_points=6 max_iter=50 seed=1"}
