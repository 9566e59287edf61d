"""Shared data of the tracker's tests."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

# a new user's log: a simulated ellipse pushed across its long side with a noisy probe (0.05
# mm on 0.18 mm steps) and a 40-row gap, saved as a log (physics auto: staged)
NOISY_ELLIPSE = {
    "name": "ellipse", "object": {"ellipse": {"a": 45.0, "b": 25.0, "n_vertices": 48}},
    "probe": {"radius": 5.0}, "friction": {"mu_s": 0.25, "mu_c": 0.25},
    "data": {"simulate": {"steps": 2600, "step_mm": 0.18, "seed": 3, "gaps": [[1400, 1440]],
                          "noise": {"contact_mm": 0.2, "normal_deg": 1.0, "probe_mm": 0.05}}},
    "estimation": {"subsample": 8, "control_points": 10}}


@pytest.fixture
def noisy_ellipse_log(tmp_path: Path) -> Path:
    """The new user's log (:data:`NOISY_ELLIPSE`), then 5 rows deleted (dropouts) and 8
    flagged out of contact (a loss); returns the problem file reading it."""
    import yaml

    from tactile_nlp.config.problem import load_problem
    from tactile_nlp.data.contact_log import save_csv
    from tactile_nlp.estimate.pipeline import load_data

    (tmp_path / "sim.yaml").write_text(yaml.safe_dump(NOISY_ELLIPSE))
    log, _, _ = load_data(load_problem(tmp_path / "sim.yaml"))
    flags = np.ones(len(log), bool)
    flags[597:605] = False  # the loss
    keep = np.setdiff1d(np.arange(len(log)), [300, 700, 701, 1100, 1900])  # the dropouts
    log = replace(log, in_contact=flags)._take(keep)
    save_csv(log, tmp_path / "log.csv")
    (tmp_path / "p.yaml").write_text(yaml.safe_dump({**NOISY_ELLIPSE,
                                                     "data": {"log": "log.csv"}}))
    return tmp_path / "p.yaml"
