"""The loose-outline warning (tactile_nlp.estimate.loose_outline): hand values, and a slow
end-to-end solve of the engine hexagon cut to 2,000 rows (0.82 revolutions): it warns."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import pytest

from tactile_nlp.estimate import loose_outline as oc

ROOT = Path(__file__).resolve().parents[2]


def test_signal_is_the_median_control_point_sd() -> None:
    assert oc.outline_sd_mm([1.0, 5.0, 2.0, 0.5, 9.0]) == pytest.approx(2.0)
    assert oc.outline_sd_mm([0.4, 0.6]) == pytest.approx(0.5)
    assert oc.outline_sd_mm(None) is None
    assert oc.outline_sd_mm([]) is None
    assert oc.outline_sd_mm([0.0, 0.0]) is None  # shape held: no outline sd
    assert oc.outline_sd_mm([1.0, float("nan")]) is None


def test_rule_against_the_limit() -> None:
    lim = oc.OUTLINE_SD_LIMIT_MM
    # one loose control point (an unvisited stretch) does not decide: the median does
    assert oc.loose_outline_reason([0.4, 0.5, 0.6, 0.5, 0.4, 0.5, 0.6, 30.0]) is None
    assert oc.loose_outline_reason([lim] * 8) is None  # at the limit: kept
    why = oc.loose_outline_reason([lim * 1.01] * 7 + [11.0], [-27.4, 43.5, 22.6])
    assert why is not None and why.startswith(oc.REASON_START)
    assert "up to 11 mm" in why and "-27/+44/+23 %" in why
    assert oc.loose_outline_reason([4.0] * 8, limit_mm=5.0) is None
    # the 1-revolution engine hexagon's sd (result.json, subsample 10): 4.2 mm median
    hexagon = [3.9, 2.6, 4.4, 1.8, 4.4, 10.3, 4.2, 2.3]
    assert oc.loose_outline_reason(hexagon) is not None
    # an exit-0 case that is right: the engine triangle's first 25 % of rows (2.6 mm)
    triangle = [0.5, 1.8, 2.1, 2.6, 2.7, 3.0, 4.5, 7.8]
    assert oc.loose_outline_reason(triangle) is None


def test_apply_warns_in_mode_ps_only() -> None:
    unc = SimpleNamespace(shape_normal_std=[6.0] * 8, motion_drift_pct=None)
    est = SimpleNamespace(uncertainty=unc, warnings=[])
    assert oc.apply(est, "P") is None and not est.warnings
    why = oc.apply(est, "PS")
    assert why is not None and est.warnings == [why]
    assert oc.apply(est, "PS") == why and est.warnings == [why]  # again: said once
    est = SimpleNamespace(uncertainty=None, warnings=[])
    assert oc.apply(est, "PS") is None and not est.warnings


@pytest.mark.slow
def test_one_revolution_engine_hexagon_warns(tmp_path: Path) -> None:
    lines = (ROOT / "problems" / "physics" / "hexagon.csv").read_text().splitlines()
    (tmp_path / "hex2000.csv").write_text("\n".join(lines[:2002]) + "\n")
    out = tmp_path / "out"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.run(
        [sys.executable, "-P", "-m", "tactile_nlp", "solve",
         str(ROOT / "problems" / "physics_hexagon.yaml"), "--set",
         f"data.log={tmp_path / 'hex2000.csv'}", "--out", str(out), "--no-plots"],
        env=env, capture_output=True, text=True, timeout=1800)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "WARNING: " + oc.REASON_START in proc.stderr
    r = json.loads((out / "result.json").read_text())
    assert any(w.startswith(oc.REASON_START) for w in r["warnings"])
    assert r["metrics"]["G_mm"] > 2.0  # evaluation only: the estimate is indeed loose
