"""benchmarks/paths.py's calibrate rows: the cross-validation's figures read from the profile,
also where calibrate exits 3 (it writes the profile and its folds all the same); a profile of
the other pushes whose calibrate exits 3 is not used."""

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


def _fake_cli(code: int, calls: list[list[str]]):
    def cli(args: list[str], timeout: float = 0.0) -> tuple[int, float, float, str]:
        calls.append(args)
        if args[0] != "calibrate":  # the imports succeed
            return 0, 1.5, 1.0, ""
        err = "exit 3: the logs do not decide mu_c 0.31 (sd 0.52)\n" if code == 3 else ""
        return code, 1.5, 1.0, err
    return cli


def test_a_refused_profile_of_the_others_is_not_imported(tmp_path: Path, monkeypatch) -> None:
    bench = _bench()
    plain = [bench.Data(f"real {s}", "real", tmp_path / s / "problem.yaml")
             for s in ("hex", "butter", "ellip1")]
    calls: list[list[str]] = []
    monkeypatch.setattr(bench, "cli", _fake_cli(3, calls))
    prof, refused = bench.others_profile(plain[0], plain, tmp_path, "real hex + profile")
    assert calls[0][0] == "calibrate" and str(plain[0].problem) not in calls[0]
    assert refused is not None and refused.exit == 3 and refused.path == "calibrate"
    assert refused.data == "real hex + profile"
    assert "the logs do not decide mu_c 0.31" in refused.note
    assert "not imported with that profile" in refused.note
    # real_data records that run and imports no push with the refused profile
    monkeypatch.setattr(bench, "pick_pushes", lambda n: [tmp_path / f"shape={s}_i=0.h5"
                                                         for s in ("hex", "butter")])
    calls.clear()
    datas, runs = bench.real_data(2, tmp_path)
    assert not any("--physics" in c for c in calls)
    assert [d.kind for d in datas] == ["real", "real"]
    assert [(r.data, r.path, r.exit) for r in runs] == [
        ("real, 2 pushes", "calibrate", 3), ("real hex (0) + profile", "calibrate", 3),
        ("real butter (0) + profile", "calibrate", 3)]


def test_an_accepted_profile_of_the_others_is_imported(tmp_path: Path, monkeypatch) -> None:
    bench = _bench()
    calls: list[list[str]] = []
    monkeypatch.setattr(bench, "cli", _fake_cli(0, calls))
    monkeypatch.setattr(bench, "pick_pushes", lambda n: [tmp_path / f"shape={s}_i=0.h5"
                                                         for s in ("hex", "butter")])
    datas, runs = bench.real_data(2, tmp_path)
    assert sum("--physics" in c for c in calls) == 2
    assert [d.kind for d in datas] == ["real", "real", "real+profile", "real+profile"]
    assert [r.path for r in runs] == ["calibrate"]  # the one over all the pushes
