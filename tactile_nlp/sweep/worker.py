"""The work a sweep does in its worker processes: simulate a log, solve a case.

Both run in another process (a local pool or a Dask worker), so they take and return plain
picklable values, and a case's exception comes back as a value: one bad case never stops
the sweep. Every case goes through the same code path as ``tactile-nlp solve``
(pipeline.load_data, estimate, summary).
"""

from __future__ import annotations

import os
import shutil
import tempfile
import time
import traceback
from pathlib import Path
from typing import Any

from tactile_nlp.fileio import atomic_path
from tactile_nlp.problem import Problem


def simulate_to_cache(problem: Problem, path: str) -> float:
    """Simulate the problem's log and save it atomically as NPZ; returns seconds taken."""
    from tactile_nlp.contact_log import save_npz
    from tactile_nlp.pipeline import simulate_problem

    t0 = time.perf_counter()
    log, _ = simulate_problem(problem)
    with atomic_path(path) as tmp:
        save_npz(log, tmp)
    return time.perf_counter() - t0


def run_case(
    problem: Problem, meta: dict[str, Any], log_path: str | None, plots_dir: str | None
) -> dict[str, Any]:
    """Solve one case; returns {"ok": True, "summary": ...} or {"ok": False, "error": ...}.

    Exceptions are caught and returned so that one bad case never stops the sweep. With
    ``plots_dir`` the figures (and poses.csv) are written there, via a temporary folder.
    """
    from tactile_nlp.contact_log import load_npz
    from tactile_nlp.pipeline import Truth, estimate, load_data, summary

    t0 = time.perf_counter()
    try:
        if log_path is not None:
            log = load_npz(log_path)
            truth = Truth(problem.object.vertices(), log.true_pose)
        else:
            log, truth, _ = load_data(problem)
        t_load = time.perf_counter() - t0
        result = estimate(problem, log, truth)
        info = summary(problem, result, time.perf_counter() - t0)
        info["time"]["load_s"] = t_load
        info["sweep"] = meta
        if plots_dir is not None:
            _write_plots(Path(plots_dir), info, result, log, truth, problem)
        return {"ok": True, "summary": info}
    except Exception as exc:  # noqa: BLE001 - recorded as a failed case, the sweep goes on
        tb = traceback.format_exc(limit=4)
        return {
            "ok": False,
            "error": f"{type(exc).__name__}: {exc}",
            "traceback": tb,
            "elapsed_s": time.perf_counter() - t0,
        }


def _write_plots(
    case_dir: Path, info: dict, result: Any, log: Any, truth: Any, problem: Problem
) -> None:
    from tactile_nlp.report import write_estimate

    case_dir.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=case_dir.parent, prefix=f".{case_dir.name}.plots."))
    try:
        files = write_estimate(
            tmp, info, result, log, truth, problem.estimator_probe_radius(), plots=True
        )
        case_dir.mkdir(parents=True, exist_ok=True)
        for f in files:
            if f.name != "result.json":  # the sweep writes result.json last, as the done mark
                os.replace(f, case_dir / f.name)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
