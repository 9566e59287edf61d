"""Several partial pushes of one object, simulated, as the logs of one multi-log problem
(``data.logs``): each push starts at another corner and initial pose and ends before the
probe has gone once around, so no log alone sees the whole outline.

Used by the test of the shape from many pushes and by benchmarks/shape_from_pushes.py.
Units: mm and radians.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import yaml

from tactile_nlp.config.problem import problem_from_dict
from tactile_nlp.data.contact_log import save_csv
from tactile_nlp.data.simulator import SimulationInfo, revolutions

STARTS = ("lower-left", "upper-right", "lower-right", "upper-left")
POSES = ((0.0, 0.0, 0.0), (40.0, -25.0, 0.6), (-30.0, 20.0, -0.9), (15.0, 35.0, 2.0))
SHAPES: dict[str, dict[str, Any]] = {
    "square": {"polygon": [[-50, -50], [50, -50], [50, 50], [-50, 50]]},
    "hexagon": {"polygon": [[50.0 * np.cos(a), 50.0 * np.sin(a)]
                            for a in np.arange(6) * np.pi / 3]},
}


def simulate_pushes(folder: Path, shape: str = "square", n_logs: int = 3, steps: int = 1500,
                    noise: dict[str, float] | None = None, seed: int = 0,
                    estimation: dict[str, Any] | None = None,
                    first_poses: str = "recorded", starts: tuple[Any, ...] = STARTS
                    ) -> tuple[Path, list[float]]:
    """Write ``n_logs`` simulated pushes (CSV, with their true poses) and a problem file
    naming them in ``data.logs``; the problem file and each log's revolutions."""
    from tactile_nlp.estimate.pipeline import simulate_problem

    folder.mkdir(parents=True, exist_ok=True)
    obj = {k: [list(map(float, p)) for p in v] for k, v in SHAPES[shape].items()}
    names, revs = [], []
    for i in range(n_logs):
        sim = {"steps": steps, "start": starts[i % len(starts)],
               "initial_pose": list(POSES[i % len(POSES)]), "seed": seed + i,
               "noise": noise or {}}
        log, _info = simulate_problem(problem_from_dict(
            {"object": obj, "data": {"simulate": sim}}))
        name = f"push{i}.csv"
        save_csv(log, folder / name)
        names.append(name)
        revs.append(float(revolutions(log)))
    d = {"name": f"{shape}_pushes", "object": obj,
         "data": {"logs": names, "first_poses": first_poses},
         "estimation": {"mode": "PS", **(estimation or {})}}
    path = folder / "problem.yaml"
    path.write_text(yaml.safe_dump(d, sort_keys=False), encoding="utf-8")
    return path, revs


__all__ = ["SHAPES", "SimulationInfo", "simulate_pushes"]
