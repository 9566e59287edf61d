"""The public Python API (tactile_nlp.api, re-exported by tactile_nlp) and the README's
example of it, run as a user would."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import tactile_nlp as tn

ROOT = Path(__file__).resolve().parents[1]


def test_the_api_names_are_exported_and_typed() -> None:
    for name in tn.__all__:
        assert getattr(tn, name) is not None
    with pytest.raises(AttributeError):
        tn.no_such_name  # noqa: B018
    assert tn.solve.__annotations__["return"] in ("Result", tn.Result)


def test_load_simulate_solve_on_a_short_push() -> None:
    # 1500 steps of 0.4 mm: 1.4 revolutions, a converging solve (of 0.2 mm, under a
    # revolution: two starts and exit 3, four times the time)
    problem = tn.load_problem(ROOT / "problems" / "square.yaml",
                              ["data.simulate.steps=1500", "data.simulate.step_mm=0.4",
                               "estimation.uncertainty.enabled=false"])
    log, truth = tn.simulate(problem)
    assert len(log) == 1500 and truth.poses.shape == (1500, 3)
    result = tn.solve(problem, log, truth)
    assert isinstance(result, tn.Result)
    assert len(result.shape) == problem.estimation.control_points
    assert len(result.poses) == len(result.knots)
    assert result.to_dict()["problem"] == problem.name


def test_a_given_log_brings_its_own_truth_columns_for_the_metrics(tmp_path: Path,
                                                                 tiny_overrides) -> None:
    """tn.solve / tn.track of a log read with tn.load_log and no truth: the log's own true_*
    columns give the metrics, as the command line reads them (they were dropped)."""
    from tactile_nlp.data.contact_log import save_csv

    problem = tn.load_problem(ROOT / "problems" / "square.yaml", tiny_overrides)
    log, truth = tn.simulate(problem)
    save_csv(log, tmp_path / "c.csv")
    read = tn.load_log(tmp_path / "c.csv")
    assert read.true_pose is not None
    given = tn.solve(problem, log, truth)
    own = tn.solve(problem, read)
    assert own.G_mm is not None and own.metrics
    assert own.G_mm == pytest.approx(given.G_mm, rel=1e-6, abs=1e-9)
    # another log's truth (other rows) is refused, not read as this log's
    other = tn.simulate(tn.load_problem(ROOT / "problems" / "square.yaml",
                                        tiny_overrides + ["data.simulate.steps=500"]))[1]
    for call in (tn.solve, tn.track):
        with pytest.raises(tn.PipelineError, match="500 poses for a log of 600 rows"):
            call(problem, read, other)
    read.true_pose = None  # no truth columns: no metrics, and the same estimate
    bare = tn.solve(problem, read)
    assert bare.G_mm is None
    np.testing.assert_allclose(bare.shape, own.shape, rtol=0, atol=1e-9)


def test_track_refuses_a_window_longer_than_the_log_as_the_command_does(tiny_overrides
                                                                          ) -> None:
    """tn.track makes track's checks before the replay: a window longer than the log is
    the batch solve, refused (the command's exit 2) before any update."""
    problem = tn.load_problem(ROOT / "problems" / "square.yaml",
                              tiny_overrides + ["online.window_knots=500"])
    with pytest.raises(tn.TrackerError, match="window of 500 knots is longer than the log"):
        tn.track(problem)


def test_simulate_refuses_a_problem_that_reads_a_log(tmp_path: Path) -> None:
    yaml = tmp_path / "p.yaml"
    (tmp_path / "c.csv").write_text("t,probe_x,probe_y,contact_x,contact_y,normal_x,normal_y\n")
    yaml.write_text("data: {log: c.csv}\n")
    problem = tn.load_problem(yaml)
    with pytest.raises(tn.PipelineError, match="nothing to simulate"):
        tn.simulate(problem)


def test_the_tracker_takes_samples_one_at_a_time() -> None:
    problem = tn.load_problem(ROOT / "problems" / "square.yaml", ["data.simulate.steps=300"])
    log, _ = tn.simulate(problem)
    tracker = tn.Tracker(problem)
    states = [tracker.update(tn.Sample(float(log.t[i]), log.probe[i], log.contact[i],
                                       log.normal[i])) for i in range(len(log))]
    assert isinstance(states[-1], tn.TrackState)
    assert np.all(np.isfinite(states[-1].shape))


def test_track_returns_the_record_of_track_with_its_drift_check(tmp_path: Path) -> None:
    """tn.track: the replay and the checks of `tactile-nlp track`, as a record: the tiny
    square with the start-up ended at one revolution drifts from the batch (by 16 deg, limit
    5), and the record says so as the command's result.json does."""
    from tactile_nlp.cli import main

    sets = ["data.simulate.steps=600", "estimation.subsample=10", "estimation.control_points=6",
            "data.simulate.step_mm=1.0", "online.window_knots=10", "online.start_revolutions=1",
            "estimation.weights.F=0"]
    problem = tn.load_problem(ROOT / "problems" / "square.yaml", sets)
    res = tn.track(problem)
    assert isinstance(res, tn.Result) and res.online is not None
    d = res.online.drift
    assert d["checked"] and not d["ok"] and d["theta_max_deg"] > d["limit_deg"] == 5.0
    assert not res.success and res.failure.startswith("drifting track")
    assert res.stages[0].stage.startswith("start-up batch")
    # the command on the same problem: the same checks, the same verdict
    out = tmp_path / "out"
    assert main(["track", str(ROOT / "problems" / "square.yaml"), "--out", str(out),
                 "--no-plots", *[a for s in sets for a in ("--set", s)]]) == 3
    cli = tn.Result.from_dict(__import__("json").loads((out / "result.json").read_text()))
    assert cli.failure == res.failure and cli.warnings == res.warnings
    timed = ("batch_cpu_s",)  # the batch's CPU time: the one figure that differs
    assert {k: v for k, v in cli.online.drift.items() if k not in timed} == {
        k: v for k, v in d.items() if k not in timed}
    assert cli.poses == res.poses and cli.shape == res.shape


def _readme_api_example() -> str | None:
    text = (ROOT / "README.md").read_text()
    m = re.search(r"<!-- api-example -->\s*```python\n(.*?)```", text, re.S)
    return m.group(1) if m else None


def test_the_readme_api_example_runs(tmp_path: Path) -> None:
    code = _readme_api_example()
    assert code is not None, "README.md: the Python API example (after <!-- api-example -->)"
    # and says where the tracker's start-up ended: the example prints no provisional pose
    code += "\nprint('start-up batch knots', len(tracker.reinit.knots))\n"
    run = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                         text=True, timeout=600)
    assert run.returncode == 0, run.stderr[-2000:]
    lines = run.stdout.splitlines()
    n_start = int(lines[-1].split()[-1])
    knots = [int(ln.split()[0]) for ln in lines[:-1] if re.match(r"\d+ \[", ln)]
    assert knots, run.stdout
    assert min(knots) >= n_start - 1, (n_start, knots)  # the batch's last knot and on


def _ldl_warning() -> None:
    """CasADi's own warning line on sys.stderr, as a tracker's window solve gives it: an
    LDL factorisation of a singular matrix."""
    import casadi as ca

    a = ca.DM([[1.0, 0.0], [0.0, 0.0]])
    solver = ca.Linsol("ldl_zeros", "ldl", a.sparsity())
    solver.sfact(a)
    solver.nfact(a)


def test_the_api_keeps_casadis_lines_off_stderr_as_the_cli_does(capsys, monkeypatch) -> None:
    """A user's Tracker loop printed 116 lines of CasADi's "LDL factorization has zeros in
    D" that the command line hides: the API's calls hide them too (unless asked)."""
    from tactile_nlp import api
    from tactile_nlp.online.tracker import Tracker as Inner

    _ldl_warning()
    assert "LDL factorization has zeros in D" in capsys.readouterr().err  # the real line
    problem = tn.load_problem(ROOT / "problems" / "square.yaml", ["data.simulate.steps=300"])
    log, _ = tn.simulate(problem)
    inner = Inner.update

    def noisy_update(self, sample):  # noqa: ANN001, ANN202
        _ldl_warning()
        print("a line of the user's own", file=sys.stderr)
        return inner(self, sample)

    monkeypatch.setattr(Inner, "update", noisy_update)
    tracker = tn.Tracker(problem)
    assert isinstance(tracker, Inner)
    samples = list(tn.samples_of(log))[:20]
    for s in samples:
        tracker.update(s)
    err = capsys.readouterr().err
    assert "CasADi -" not in err and err.count("a line of the user's own") == len(samples)
    monkeypatch.setattr(api, "LIBRARY_LINES_SHOWN", True)
    tracker.update(samples[-1])
    assert "LDL factorization has zeros in D" in capsys.readouterr().err  # asked for: shown


def test_dir_of_the_package_lists_the_api() -> None:
    names = dir(tn)
    assert {"solve", "Tracker", "load_problem", "Sample", "samples_of"} <= set(names)
