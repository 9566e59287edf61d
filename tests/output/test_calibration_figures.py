"""The calibration figure: drawn from a profile alone, a fold whose joint solve failed and a
held-out log with no result included (``calibrate`` writes it: tests/estimate/test_calibrate.py)."""

from __future__ import annotations

import math
from pathlib import Path

from tactile_nlp.config.physics_profile import PhysicsProfile
from tactile_nlp.output.calibration_figures import _name, plot_calibration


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
