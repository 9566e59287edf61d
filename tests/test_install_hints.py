"""Every optional part says how to install it when it is missing: the MIT importer (h5py,
extra ``mit``), the peers (extra ``peers``), the engine logs (MuJoCo, extra ``physics``), a
sweep on dask (extra ``dask``), the exported C (a compiler). Each is made missing here, in
this process only, and the command's own message is read."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

from tactile_nlp.cli import main

sys.path.insert(0, str(Path(__file__).resolve().parent))
from mit_synthetic import build_push  # noqa: E402


def _hide(monkeypatch: pytest.MonkeyPatch, *names: str) -> None:
    """Make ``names`` un-importable and unfound by find_spec."""
    real = importlib.util.find_spec
    for n in names:
        monkeypatch.setitem(sys.modules, n, None)  # import n raises ImportError
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name.split(".")[0] in names else real(name, *a))


def test_the_mit_importer_without_h5py_names_the_extra(tmp_path, monkeypatch, capsys):
    push = build_push(tmp_path)  # written while h5py is still there
    _hide(monkeypatch, "h5py")
    code = main(["import", "mit-push", str(push.h5), "--shape-file", str(push.shape),
                 "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 2
    assert 'pip install -e ".[mit]" in the repository' in err and "Traceback" not in err


def test_a_missing_peer_library_names_the_extra(monkeypatch):
    from tactile_nlp.bench.peers.base import missing_library

    _hide(monkeypatch, "gtsam", "pyceres")
    assert 'pip install -e ".[peers]" in the repository' in missing_library("gtsam")
    assert 'pip install -e ".[peers]" in the repository' in missing_library("ceres")


@pytest.mark.parametrize("module", ["tactile_nlp.bench.engine_logs",
                                    "tactile_nlp.bench.rough_logs"])
def test_the_engine_log_scripts_without_mujoco_name_the_extra(module, monkeypatch):
    mod = importlib.import_module(module)
    _hide(monkeypatch, "mujoco")
    monkeypatch.setattr(sys, "argv", ["script", "square"])
    with pytest.raises(SystemExit) as exc:
        mod.main()
    assert 'pip install -e ".[physics]" in the repository' in str(exc.value.code)


def test_export_without_a_compiler_says_what_to_install(tmp_path, monkeypatch, capsys):
    import shutil

    monkeypatch.delenv("CC", raising=False)
    monkeypatch.setattr(shutil, "which", lambda name, *a, **k: None)
    root = Path(__file__).resolve().parents[1]
    code = main(["export", str(root / "problems" / "square.yaml"), "--out",
                 str(tmp_path / "c"), "--set", "data.simulate.steps=300",
                 "--set", "estimation.subsample=10"])
    err = capsys.readouterr().err
    assert code != 0 and "no C compiler found" in err and "apt-get install gcc" in err


def test_a_dask_sweep_without_distributed_names_the_extra(monkeypatch):
    from tactile_nlp.estimate.outcome import PipelineError
    from tactile_nlp.sweep.runner import make_executor

    _hide(monkeypatch, "distributed")
    with pytest.raises(PipelineError, match=r'pip install -e "\.\[dask\]" in the repository'):
        make_executor("dask", None, "tcp://127.0.0.1:1", "sweep.yaml")
