"""Shared data of the tracker's tests."""

from __future__ import annotations

import importlib.util
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]


def _track_bench():  # noqa: ANN202
    """benchmarks/track_check.py, which declares the new user's log (its ellipse, dropouts
    and loss): the tests make the same log."""
    spec = importlib.util.spec_from_file_location("track_check_bench",
                                                  ROOT / "benchmarks" / "track_check.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture
def noisy_ellipse_log(tmp_path: Path) -> Path:
    """The new user's log (benchmarks/track_check.py ``USER_ELLIPSE``: a simulated ellipse
    pushed with a noisy probe, a 40-row gap, physics auto: staged), then its rows
    ``USER_DROPPED`` deleted (dropouts) and ``USER_LOSS`` flagged out of contact (a loss);
    returns the problem file reading it."""
    import yaml

    from tactile_nlp.config.problem import load_problem
    from tactile_nlp.data.contact_log import save_csv
    from tactile_nlp.estimate.pipeline import load_data

    bench = _track_bench()
    (tmp_path / "sim.yaml").write_text(yaml.safe_dump(bench.USER_ELLIPSE))
    log, _, _ = load_data(load_problem(tmp_path / "sim.yaml"))
    flags = np.ones(len(log), bool)
    flags[list(bench.USER_LOSS)] = False
    keep = np.setdiff1d(np.arange(len(log)), bench.USER_DROPPED)
    log = replace(log, in_contact=flags)._take(keep)
    save_csv(log, tmp_path / "log.csv")
    (tmp_path / "p.yaml").write_text(yaml.safe_dump({**bench.USER_ELLIPSE,
                                                     "data": {"log": "log.csv"}}))
    return tmp_path / "p.yaml"
