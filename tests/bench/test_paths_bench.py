"""benchmarks/paths.py's calibrate row: the cross-validation's figures read from the profile,
also where calibrate exits 3 (it writes the profile and its folds all the same)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[2]


def _bench():
    spec = importlib.util.spec_from_file_location("paths_bench", ROOT / "benchmarks" / "paths.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules["paths_bench"] = mod  # dataclasses look their module up
    spec.loader.exec_module(mod)
    return mod


def _profile(tmp_path: Path) -> Path:
    p = tmp_path / "profile.yaml"
    p.write_text(yaml.safe_dump({"mu_c": 0.357, "cross_validation": {"folds": [
        {"log": "a", "translation_rmse_mm": 4.68, "rotation_rmse_deg": 4.16},
        {"log": "b", "translation_rmse_mm": 3.89, "rotation_rmse_deg": 3.92},
        {"log": "c", "translation_rmse_mm": 1.96, "rotation_rmse_deg": 2.60}]}}))
    return p


def test_an_exit_3_calibrate_keeps_its_held_out_figures(tmp_path: Path) -> None:
    bench = _bench()
    r = bench.Run("real, 3 pushes", "calibrate", 3, note="the logs do not decide mu_c")
    bench.cross_validation(r, _profile(tmp_path))
    assert (r.trans_mm, r.rot_deg) == (3.89, 3.92)
    assert r.note.startswith("the logs do not decide mu_c; cross-validation")
    assert "4.68 mm / 4.16 deg" in r.note


def test_no_profile_no_figures(tmp_path: Path) -> None:
    bench = _bench()
    r = bench.Run("real, 3 pushes", "calibrate", 2, note="error: no such file")
    bench.cross_validation(r, tmp_path / "missing.yaml")
    assert r.trans_mm is None and r.note == "error: no such file"
