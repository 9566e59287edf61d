"""Tests of ``tactile-nlp sweep``: expansion, validation, running, resuming, failures, Dask."""

from __future__ import annotations

import csv
import json
import multiprocessing
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from tactile_nlp import sweep as sweep_mod
from tactile_nlp.cli import main
from tactile_nlp.problem import ProblemError
from tactile_nlp.sweep import load_sweep, run_sweep

SQUARE = Path(__file__).resolve().parent.parent / "problems" / "square.yaml"

# A tiny, fast problem: 600 steps, T = 60 knots, 6 control points, pose-only (converges in
# ~10 IPOPT iterations). Seeds matter because of the contact noise.
TINY = f"""
base: {SQUARE}
matrix:
  data.simulate.steps: [600]
  data.simulate.noise.contact_mm: [0.1]
  estimation.subsample: [10]
  estimation.control_points: [6]
  estimation.solver.max_iter: [50]
  estimation.motion: [hard, soft]
  data.simulate.seed: [0, 1]
"""


def write(tmp_path: Path, text: str, name: str = "sweep.yaml") -> Path:
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def tiny(tmp_path: Path, cases: str = "cases:\n  - {name: P, set: {estimation.mode: P}}\n") -> Path:
    return write(tmp_path, TINY + cases)


def mtimes(out: Path) -> dict[str, int]:
    return {p.parent.name: p.stat().st_mtime_ns for p in out.glob("cases/*/result.json")}


def read_csv(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_expansion_ids_and_settings(tmp_path: Path) -> None:
    sw = load_sweep(tiny(tmp_path, "cases:\n  - {name: P, set: {estimation.mode: P}}\n"
                                   "  - {name: PS, set: {}}\n"))
    assert len(sw.cases) == 2 * 2 * 2  # cases x motion x seed
    ids = [c.case_id for c in sw.cases]
    assert len(set(ids)) == len(ids)
    c = sw.cases[0]
    assert c.case_id.startswith("P_steps=600") and c.case_id.endswith(c.settings_hash)
    assert c.problem.estimation.mode == "P" and c.problem.data.simulate.steps == 600
    assert {x.problem.estimation.motion for x in sw.cases} == {"hard", "soft"}
    # cases differing only in the estimator share a simulated log; seeds do not
    keys = {(x.problem.data.simulate.seed, sweep_mod.log_key(x.problem)) for x in sw.cases}
    assert len({k for _, k in keys}) == 2


def test_range_string(tmp_path: Path) -> None:
    p = write(tmp_path, f"base: {SQUARE}\nmatrix:\n  data.simulate.seed: '0..9'\n")
    assert [c.problem.data.simulate.seed for c in load_sweep(p).cases] == list(range(10))


@pytest.mark.parametrize(
    ("text", "key", "words"),
    [
        ("matrix:\n  estimation.motion: fast\n", "matrix.estimation.motion", "list"),
        ("matrix:\n  estimation.motoin: [hard]\n", "matrix.estimation.motoin", "motoin"),
        ("cases:\n  - {name: a, set: {estimation.weights.X: 1}}\n", "cases[0].set", "'X'"),
        ("cases:\n  - {name: a, set: {estimation.motion: fast}}\n", "cases[0]", "hard | soft"),
        ("cases:\n  - {name: a, sett: {}}\n", "cases[0].sett", "unknown key"),
        ("cases:\n  - {name: a}\n  - {name: a}\n", "cases[1].name", "duplicate"),
        ("paper:\n  P: {G: 1}\n", "paper.P.G", "unknown key"),
        ("bogus: 1\n", "bogus", "allowed keys"),
    ],
)
def test_malformed_sweep_names_file_and_key(
    tmp_path: Path, text: str, key: str, words: str
) -> None:
    p = write(tmp_path, f"base: {SQUARE}\n" + text)
    with pytest.raises(ProblemError) as e:
        load_sweep(p)
    assert e.value.source == str(p)
    assert key in e.value.key or key in str(e.value)
    assert words in str(e.value)


def test_bad_base_and_yaml(tmp_path: Path) -> None:
    p = write(tmp_path, "base: nowhere.yaml\n")
    with pytest.raises(ProblemError, match="base.*cannot read"):
        load_sweep(p)
    p = write(tmp_path, "base: [\n", "broken.yaml")
    with pytest.raises(ProblemError, match="broken.yaml: line"):
        load_sweep(p)


def test_cli_bad_sweep_exit_code(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    p = write(tmp_path, f"base: {SQUARE}\ncases:\n  - {{name: a, set: {{probe.radius: -1}}}}\n")
    assert main(["sweep", str(p), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert str(p) in err and "probe.radius" in err
    assert not (tmp_path / "o").exists()  # validated before anything ran


def test_sweep_runs_resumes_and_forces(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    p = tiny(tmp_path)
    out = tmp_path / "out"
    assert main(["sweep", str(p), "--out", str(out), "--workers", "2"]) == 0
    rows = read_csv(out / "table.csv")
    assert len(rows) == 4
    assert all(r["failed"] == "False" and float(r["G_mm"]) >= 0 for r in rows), rows
    assert all(float(r["G_mm"]) < 1.0 for r in rows if r["formulation"] == "hard"), rows
    assert {r["formulation"] for r in rows} == {"hard", "soft"}
    assert (out / "table.md").read_text().count("\n| P |") == 4
    summary = (out / "summary.md").read_text()
    assert summary.count("| 2 / 2 |") == 2  # two seeds aggregated per formulation
    assert (out / ".logs" / ".gitignore").read_text() == "*\n"
    assert len(list((out / ".logs").glob("*.npz"))) == 2  # one log per seed
    res = json.loads(next(out.glob("cases/*/result.json")).read_text())
    assert res["sweep"]["experiment"] == "P" and res["settings"]["estimation"]["mode"] == "P"
    before = mtimes(out)
    assert len(before) == 4
    capsys.readouterr()

    assert main(["sweep", str(p), "--out", str(out), "--workers", "2"]) == 0
    assert "4 already done, 0 to run" in capsys.readouterr().err
    assert mtimes(out) == before

    assert main(["sweep", str(p), "--out", str(out), "--workers", "2", "--force"]) == 0
    after = mtimes(out)
    assert after.keys() == before.keys() and all(after[k] > before[k] for k in before)


def test_results_of_an_older_version_are_kept(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A result written before an option existed (its key missing from the stored settings,
    so its folder hash differs) still counts as done, under the new folder name."""
    p = tiny(tmp_path)
    out = tmp_path / "out"
    assert main(["sweep", str(p), "--out", str(out), "--workers", "1"]) == 0
    for f in out.glob("cases/*/result.json"):  # as an older version wrote it
        res = json.loads(f.read_text())
        del res["settings"]["estimation"]["continuation"]
        f.write_text(json.dumps(res))
    before = mtimes(out)
    for i, f in enumerate(sorted(out.glob("cases/*/result.json"))):
        f.parent.rename(f.parent.with_name(f.parent.name.rsplit("-", 1)[0] + f"-0123abc{i}"))
    capsys.readouterr()
    assert main(["sweep", str(p), "--out", str(out), "--workers", "1"]) == 0
    err = capsys.readouterr().err
    assert "4 finished cases found under their previous folder names" in err
    assert "4 already done, 0 to run" in err
    assert mtimes(out) == before  # same folder names as before, nothing solved again
    assert len(read_csv(out / "table.csv")) == 4


def test_an_older_result_counts_only_where_the_new_default_changes_nothing(
    tmp_path: Path,
) -> None:
    """Without the continuation key a stored result matches a case that would get no coarse
    stage (the default then does what the old version did), not one that would."""
    import copy

    from tactile_nlp.sweep import _settings_match

    text = (f"base: {SQUARE}\nmatrix:\n  data.simulate.steps: [600]\n"
            "  estimation.subsample: [10]\ncases:\n"
            "  - {name: N6, set: {estimation.control_points: 6}}\n"
            "  - {name: N16, set: {estimation.control_points: 16}}\n")
    sw = load_sweep(write(tmp_path, text))
    assert [c.problem.estimation.control_points for c in sw.cases] == [6, 16]
    for case in sw.cases:
        old = copy.deepcopy(case.settings)
        del old["estimation"]["continuation"]
        expected = case.problem.estimation.control_points <= 8
        assert _settings_match(old, case) is expected, case.case_id


def test_an_older_result_matches_a_case_at_the_legacy_value(tmp_path: Path) -> None:
    """A case that turns the coarse stage off where it would run computes what a version
    without estimation.continuation did: that version's result counts as its own."""
    text = (f"base: {SQUARE}\nmatrix:\n  data.simulate.steps: [600]\n"
            "  estimation.subsample: [10]\ncases:\n  - {name: N16, set: "
            "{estimation.control_points: 16, estimation.continuation.enabled: false}}\n")
    (case,) = load_sweep(write(tmp_path, text)).cases
    old = json.loads(json.dumps(case.problem.to_dict()))
    del old["estimation"]["continuation"], old["estimation"]["initial_guess"]["pose"]
    assert sweep_mod._settings_match(old, case)
    old["estimation"]["control_points"] = 12
    assert not sweep_mod._settings_match(old, case)


def test_a_key_added_at_its_legacy_value_changes_no_case(tmp_path: Path) -> None:
    """estimation.initial_guess.pose (null: the guess as before) is left out of a case's id
    and settings; a result stored with it (null) or without it (older) matches."""
    sw = load_sweep(tiny(tmp_path))
    for case in sw.cases:
        assert "pose" not in case.settings["estimation"]["initial_guess"]
        stored = json.loads(json.dumps(case.problem.to_dict()))  # as result.json holds it
        assert stored["estimation"]["initial_guess"]["pose"] is None
        assert sweep_mod._settings_match(stored, case)
        del stored["estimation"]["initial_guess"]["pose"]
        assert sweep_mod._settings_match(stored, case)
    posed = load_sweep(write(tmp_path, TINY + "  estimation.initial_guess.pose: [[0, 0, 0]]\n"
                             "cases:\n  - {name: P, set: {estimation.mode: P}}\n", "posed.yaml"))
    assert {c.case_id for c in posed.cases}.isdisjoint(c.case_id for c in sw.cases)
    for case, plain_case in zip(posed.cases, sw.cases):
        assert not sweep_mod._settings_match(plain_case.problem.to_dict(), case)


@pytest.mark.parametrize(("name", "n_cases"), [("table1", 18), ("fig8", 90)])
def test_committed_sweep_results_are_found_done(name: str, n_cases: int) -> None:
    """Today's settings of every case of the committed sweeps match their stored results
    under the same folder names: a key or default change that would make `tactile-nlp
    sweep problems/<name>.yaml --out results/<name>` solve (or rename) anything fails here."""
    root = SQUARE.parent.parent
    out = root / "results" / name
    if not (out / "cases").is_dir():
        pytest.skip(f"{out} holds no case results")
    sw = load_sweep(root / "problems" / f"{name}.yaml")
    assert len(sw.cases) == n_cases
    missing = [c.case_id for c in sw.cases if not sweep_mod._is_done(out, c)]
    assert missing == []


def test_plots_writes_case_figures_and_fills_in_finished_cases(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """``--plots`` end to end: a one-case sweep (hard motion, one seed)."""
    p = write(tmp_path, TINY.replace("[hard, soft]", "[hard]").replace("[0, 1]", "[0]")
              + "cases:\n  - {name: P, set: {estimation.mode: P}}\n")
    out = tmp_path / "out"
    assert main(["sweep", str(p), "--out", str(out), "--workers", "1"]) == 0
    (case,) = out.glob("cases/*")
    assert not any((case / f).exists() for f in sweep_mod.CASE_FIGURES)
    capsys.readouterr()
    # a finished case without figures is solved again to draw them
    assert main(["sweep", str(p), "--out", str(out), "--workers", "1", "--plots"]) == 0
    assert "0 already done, 1 to run" in capsys.readouterr().err
    for f in (*sweep_mod.CASE_FIGURES, "poses.csv", "result.json"):
        assert (case / f).stat().st_size > 0, f
    assert (case / "instants.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list(out.glob("cases/.*"))  # no temporary plot folders left behind
    assert main(["sweep", str(p), "--out", str(out), "--workers", "1", "--plots"]) == 0
    assert "1 already done, 0 to run" in capsys.readouterr().err


def test_failing_case_is_recorded_and_others_finish(tmp_path: Path) -> None:
    base = yaml.safe_load(SQUARE.read_text())
    base["data"]["simulate"]["steps"] = 600
    base["estimation"].update(subsample=10, control_points=6, mode="P")
    (tmp_path / "tiny.yaml").write_text(yaml.safe_dump(base))
    p = write(tmp_path, "base: tiny.yaml\nmatrix:\n  estimation.motion: [hard, soft]\n"
                        "cases:\n  - {name: P, set: {}}\n"
                        "  - {name: nolog, set: {data.log: missing.csv}}\n")
    out = tmp_path / "out"
    assert main(["sweep", str(p), "--out", str(out), "--workers", "2"]) == 3
    rows = read_csv(out / "table.csv")
    bad = [r for r in rows if r["experiment"] == "nolog"]
    good = [r for r in rows if r["experiment"] == "P"]
    assert len(bad) == 2 and all(r["status"] == "error" and "missing.csv" in r["error"]
                                 for r in bad)
    assert len(good) == 2 and all(r["failed"] == "False" for r in good)
    assert len(list(out.glob("cases/nolog*/failed.json"))) == 2
    assert "missing.csv" in (out / "table.md").read_text()


def _crash_in_worker(problem, meta, log_path, plots_dir):  # noqa: ANN001, ANN202
    if meta["experiment"] == "crash":
        os._exit(1)  # the worker process dies, as on a segfault or an OOM kill
    return _ORIGINAL_RUN_CASE(problem, meta, log_path, plots_dir)


_ORIGINAL_RUN_CASE = sweep_mod.run_case


@pytest.mark.skipif(multiprocessing.get_start_method() != "fork",
                    reason="the patched worker function reaches workers only by fork")
def test_worker_crash_fails_only_that_case(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(sweep_mod, "run_case", _crash_in_worker)
    p = tiny(tmp_path, "cases:\n  - {name: P, set: {estimation.mode: P}}\n"
                       "  - {name: crash, set: {estimation.mode: P, estimation.subsample: 12}}\n")
    sw = load_sweep(p)
    stats = run_sweep(sw, tmp_path / "out", workers=2)
    assert stats["done"] == 4 and stats["failed"] == 4
    rows = sweep_mod.collect_rows(sw, tmp_path / "out")
    assert all(("died" in r["error"]) == (r["experiment"] == "crash") for r in rows)


def test_killed_sweep_resumes_without_redoing(tmp_path: Path) -> None:
    p = tiny(tmp_path)
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "tactile_nlp.cli", "sweep", str(p), "--out", str(out),
           "--workers", "1"]
    proc = subprocess.Popen(cmd, start_new_session=True, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    try:
        deadline = time.time() + 60
        while not mtimes(out) and time.time() < deadline and proc.poll() is None:
            time.sleep(0.05)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the sweep and its worker processes
        proc.wait()
    first = mtimes(out)
    assert 1 <= len(first) < 4
    for f in out.glob("cases/*/result.json"):
        json.loads(f.read_text())  # never half written
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert f"{len(first)} already done, {4 - len(first)} to run" in r.stderr
    final = mtimes(out)
    assert len(final) == 4 and all(final[k] == first[k] for k in first)


def test_dask_executor(tmp_path: Path) -> None:
    distributed = pytest.importorskip("distributed")
    p = tiny(tmp_path)
    out = tmp_path / "out"
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        addr = cluster.scheduler_address
        args = ["sweep", str(p), "--out", str(out), "--executor", "dask", "--scheduler", addr]
        assert main(args) == 0
        before = mtimes(out)
        assert len(before) == 4
        assert main(args) == 0  # resumable: nothing redone
        assert mtimes(out) == before
    rows = read_csv(out / "table.csv")
    assert all(r["failed"] == "False" for r in rows)


def test_threads_are_a_resource_not_part_of_a_case(tmp_path: Path) -> None:
    """More threads give the same numbers: the case ids and settings leave them out, so a
    rerun with a threaded base problem reuses the finished cases."""
    base = SQUARE.read_text().replace("    threads: 1 ", "    threads: 2 ")
    assert "threads: 2" in base
    threaded = write(tmp_path, base, "square_threads.yaml")
    one = load_sweep(tiny(tmp_path))
    two = load_sweep(write(tmp_path, tiny(tmp_path).read_text().replace(str(SQUARE),
                                                                        str(threaded)),
                           "threads.yaml"))
    assert all(c.problem.estimation.solver.threads == 2 for c in two.cases)
    assert [c.case_id for c in two.cases] == [c.case_id for c in one.cases]
    assert "threads" not in one.cases[0].settings["estimation"]["solver"]
