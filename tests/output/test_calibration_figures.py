"""The calibration figure: drawn from a profile alone, a fold whose joint solve failed and a
held-out log with no result included (``calibrate`` writes it: tests/estimate/test_calibrate.py)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from tactile_nlp.config.physics_profile import PhysicsProfile
from tactile_nlp.output.calibration_figures import _name, clipped_band, plot_calibration


def test_a_profile_with_a_failed_fold_is_drawn(tmp_path: Path) -> None:
    folds = [{"log": f"/x/push_{k}/problem.yaml", "c_scale": 1.0 + 0.05 * k, "mu_c": 0.3,
              "probe_offset_mm": 0.1 * k, "translation_rmse_mm": 1.0 + k,
              "rotation_rmse_deg": math.nan if k == 2 else 2.0, "fold_success": k != 1}
             for k in range(3)]
    prof = PhysicsProfile(1.05, 0.3, 0.1, sd={"c_scale": 0.02, "mu_c": 0.01},
                          logs=["a", "b", "c"],
                          extra={"cross_validation": {"folds": folds, "jackknife_sd": {
                              "c_scale": 0.04, "mu_c": math.nan},
                              "median_translation_rmse_mm": 2.0,
                              "median_rotation_rmse_deg": 2.0}})
    png = plot_calibration(tmp_path / "p.png", prof)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000
    # a log is named by its import's folder; a long name keeps both ends
    assert _name("/x/push_1/problem.yaml") == "push_1" and _name("/x/a.yaml") == "a"
    long = "/x/hex_a=0_v=100_i=1.000_s=0.500_t=-1.396_and_something_more.yaml"
    assert len(_name(long)) <= 44 and _name(long).startswith("hex_a=0") \
        and _name(long).endswith("more")


def test_a_band_past_its_bound_is_clipped_and_the_bound_drawn(tmp_path: Path,
                                                               monkeypatch) -> None:
    """A c scale on its lower bound 0.5 with an sd of 0.2: its 2-sd band stops at 0.5 (a
    value below is no result of the solve) and the bound is drawn and named; a band inside
    the bounds is left as it is, no bound drawn."""
    assert clipped_band(0.5023, 0.4, (0.5, 2.0)) == (0.5, 0.9023, [0.5])
    assert clipped_band(1.0, 0.1, (0.5, 2.0)) == (0.9, 1.1, [])
    assert clipped_band(1.0, 0.1, None) == (0.9, 1.1, [])
    from tactile_nlp.output import style

    figs = []
    monkeypatch.setattr(style, "save_figure", lambda fig, path: figs.append(fig) or path)
    prof = PhysicsProfile(0.5023, 0.3, 0.1, sd={"c_scale": 0.2, "mu_c": 0.01},
                          logs=["a", "b"], extra={"solve": {"bounds": {"c_scale": [0.5, 2.0]}}})
    plot_calibration(tmp_path / "p.png", prof)
    c_ax, mu_ax = figs[0].axes[:2]
    band = [p for p in c_ax.patches if p.get_label().startswith("±2 sd")]
    assert len(band) == 1
    span = band[0]  # a Rectangle (matplotlib >= 3.9) or a Polygon, y in data units
    y0 = span.get_y() if hasattr(span, "get_y") else float(np.min(span.get_xy()[:, 1]))
    assert y0 == 0.5
    bound = [ln for ln in c_ax.lines if ln.get_label() == "bound of the joint solve"]
    assert len(bound) == 1 and list(bound[0].get_ydata()) == [0.5, 0.5]
    assert not [ln for ln in mu_ax.lines if ln.get_label() == "bound of the joint solve"]
    import matplotlib.pyplot as plt

    plt.close("all")
