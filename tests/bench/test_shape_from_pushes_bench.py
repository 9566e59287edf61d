"""benchmarks/shape_from_pushes.py's exit-3 column: the checks counted per log, and for the
fit check by how much the worst flagged log is over its limit, read from the message the
plausibility check itself writes (so a changed message fails here, not silently there)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from tactile_nlp.estimate.plausibility import (
    RESIDUAL_FACTOR,
    RESIDUAL_FLOOR_MM,
    Plausibility,
    _check_data_fit,
)

ROOT = Path(__file__).resolve().parents[2]


def _bench():
    spec = importlib.util.spec_from_file_location("shape_bench",
                                                  ROOT / "benchmarks" / "shape_from_pushes.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules["shape_bench"] = mod
    spec.loader.exec_module(mod)
    return mod


def _fit_message(off_mm: float) -> tuple[str, float]:
    """The plausibility fit check's message for a still 20 mm square whose contacts sit
    ``off_mm`` outside its right edge, and how far that is over the limit."""
    square = np.array([[-10.0, -10.0], [10.0, -10.0], [10.0, 10.0], [-10.0, 10.0]])
    n = 40
    contact = np.column_stack([np.full(n, 10.0 + off_mm), np.linspace(-8.0, 8.0, n)])
    normal = np.tile([-1.0, 0.0], (n, 1))
    probe = contact - 5.0 * normal
    data = SimpleNamespace(knots=np.arange(n), contact=contact, normal=normal)
    out = Plausibility()
    _check_data_fit(out, square, np.zeros((n, 3)), data, (probe, contact, normal,
                                                          np.ones(n, bool)))
    assert out.codes[-1] == "residual"
    assert out.residual_mm == pytest.approx(off_mm)
    limit = RESIDUAL_FACTOR * out.contact_noise_mm + RESIDUAL_FLOOR_MM
    return out.problems[-1], out.residual_mm - limit


def test_the_fit_check_counts_and_its_worst_excess():
    bench = _bench()
    (m1, over1), (m2, over2) = _fit_message(0.9), _fit_message(1.7)
    assert over2 > over1 > 0
    r = SimpleNamespace(success=False, status="Solve_Succeeded", failures=[
        f"data.logs[0] (a.csv): implausible estimate: {m1}",
        f"data.logs[1] (b.csv): implausible estimate: {m2}; the object's centroid travels "
        "90 mm while the probe pushes 10 mm into it (limit 30 mm: 2 x the push + 10 mm)"])
    text = bench.exit3_checks(r)
    assert text.startswith(f"fit 2 (up to {over2:.2f} mm over)")
    assert "centroid travels 2" not in text and text.count(",") == 1
    assert bench.exit3_checks(SimpleNamespace(success=True)) == "-"


def test_an_unknown_contacts_kind_is_refused(monkeypatch):
    bench = _bench()
    monkeypatch.setattr(sys, "argv", ["shape_from_pushes.py", "--contacts", "force,truth"])
    with pytest.raises(SystemExit, match="unknown truth"):
        bench.main()


def test_the_oracle_radii_are_each_logs_true_gap_and_only_while_solving(tmp_path):
    """--offsets truth: each log's believed radius is the nominal plus its probe's mean gap
    at the truth, and only inside the context (the next row's logs are the plain ones)."""
    from tactile_nlp.bench.partial_pushes import simulate_pushes
    from tactile_nlp.config.problem import load_problem
    from tactile_nlp.data.contact_log import load_csv, save_csv
    from tactile_nlp.estimate import many_pushes

    bench = _bench()
    path, _ = simulate_pushes(tmp_path, "square", 2, 300)
    # the second log's probe 0.7 mm further out along its normals: its gap +0.7 mm
    log = load_csv(tmp_path / "push1.csv")
    log.probe = log.probe + 0.7 * log.normal
    save_csv(log, tmp_path / "push1.csv")
    problem = load_problem(path)
    gaps = bench.true_gaps(problem)
    assert gaps[0] == pytest.approx(0.0, abs=0.02)
    assert gaps[1] == pytest.approx(0.7, abs=0.02)
    radius = problem.estimator_probe_radius()
    paths = problem.checked_log_paths()
    with bench.radii_at_truth(problem):
        inside = [many_pushes.log_problem(problem, i, p).estimator_probe_radius()
                  for i, p in enumerate(paths)]
    assert inside == pytest.approx([radius + g for g in gaps])
    assert many_pushes.log_problem(problem, 1, paths[1]).estimator_probe_radius() == radius
