"""What a sweep keeps on disk: done and failed marks, settings matching, moved folders."""

from __future__ import annotations

import copy
import json

import pytest

from tactile_nlp.cli import main
from tactile_nlp.sweep.spec import load_sweep
from tactile_nlp.sweep.store import CASE_FIGURES, SweepStore, settings_match


def test_result_and_failure_marks(tiny_sweep, tmp_path) -> None:
    """A result is done (and clears a failure); a failure is not done (and clears a result);
    a result of other settings is neither this case's result nor done."""
    sw = load_sweep(tiny_sweep())
    case, other = sw.cases[0], sw.cases[1]
    store = SweepStore(tmp_path / "out")
    store.prepare()
    assert (tmp_path / "out" / ".logs" / ".gitignore").read_text() == "*\n"
    assert not store.is_done(case) and store.result(case) is None
    store.write_failure(case, "ValueError: bad", "traceback text")
    assert store.failure(case)["error"] == "ValueError: bad"
    assert store.failure(case)["sweep"]["case_id"] == case.case_id
    assert not store.is_done(case) and store.result(case) is None
    store.write_result(case, {"settings": case.settings, "success": True})
    assert store.is_done(case) and store.result(case)["success"] is True
    assert store.failure(case) is None and not (store.case_dir(case) / "failed.json").exists()
    assert not store.is_done(case, plots=True)  # --plots: the case's figures are missing
    for f in CASE_FIGURES:
        (store.case_dir(case) / f).write_bytes(b"png")
    assert store.is_done(case, plots=True)
    # another case's settings in this case's folder: not this case's result
    store.write_result(case, {"settings": other.settings, "success": True})
    assert not store.is_done(case) and store.result(case) is None
    store.write_failure(case, "RuntimeError: again")
    assert not (store.case_dir(case) / "result.json").exists()


def test_logs_are_cached_per_simulation_settings(tiny_sweep, tmp_path) -> None:
    sw = load_sweep(tiny_sweep())
    store = SweepStore(tmp_path)
    paths = {store.log_path(c.problem) for c in sw.cases}
    assert len(paths) == 2  # hard and soft share the log of each seed
    assert all(p.parent == tmp_path / ".logs" and p.suffix == ".npz" for p in paths)


def test_an_older_result_counts_only_where_the_new_default_changes_nothing(
    square_yaml, write_file
) -> None:
    """Without the continuation key a stored result matches a case that would get no coarse
    stage (the default then does what the old version did), not one that would."""
    text = (f"base: {square_yaml}\nmatrix:\n  data.simulate.steps: [600]\n"
            "  estimation.subsample: [10]\ncases:\n"
            "  - {name: N6, set: {estimation.control_points: 6}}\n"
            "  - {name: N16, set: {estimation.control_points: 16}}\n")
    sw = load_sweep(write_file(text, "sweep.yaml"))
    assert [c.problem.estimation.control_points for c in sw.cases] == [6, 16]
    for case in sw.cases:
        assert settings_match(copy.deepcopy(case.settings), case)
        old = copy.deepcopy(case.settings)
        del old["estimation"]["continuation"]
        expected = case.problem.estimation.control_points <= 8
        assert settings_match(old, case) is expected, case.case_id


def test_results_of_an_older_version_are_kept(tiny_sweep, tmp_path, capsys, mtimes,
                                              read_csv) -> None:
    """A result written before an option existed (its key missing from the stored settings,
    so its folder hash differs) still counts as done, under the new folder name."""
    p = tiny_sweep()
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


def test_an_older_result_matches_a_case_at_the_legacy_value(square_yaml, write_file) -> None:
    """A case that turns the coarse stage off where it would run computes what a version
    without estimation.continuation did: that version's result counts as its own."""
    text = (f"base: {square_yaml}\nmatrix:\n  data.simulate.steps: [600]\n"
            "  estimation.subsample: [10]\ncases:\n  - {name: N16, set: "
            "{estimation.control_points: 16, estimation.continuation.enabled: false}}\n")
    (case,) = load_sweep(write_file(text, "sweep.yaml")).cases
    old = json.loads(json.dumps(case.problem.to_dict()))
    del old["estimation"]["continuation"], old["estimation"]["initial_guess"]["pose"]
    assert settings_match(old, case)
    old["estimation"]["control_points"] = 12
    assert not settings_match(old, case)


def test_a_key_added_at_its_legacy_value_changes_no_case(tiny_sweep_text, write_file) -> None:
    """estimation.initial_guess.pose (null: the guess as before) is left out of a case's id
    and settings; a result stored with it (null) or without it (older) matches."""
    plain = write_file(tiny_sweep_text + "cases:\n  - {name: P, set: {estimation.mode: P}}\n",
                       "plain.yaml")
    sw = load_sweep(plain)
    for case in sw.cases:
        assert "pose" not in case.settings["estimation"]["initial_guess"]
        stored = json.loads(json.dumps(case.problem.to_dict()))  # as result.json holds it
        assert stored["estimation"]["initial_guess"]["pose"] is None
        assert settings_match(stored, case)
        del stored["estimation"]["initial_guess"]["pose"]
        assert settings_match(stored, case)
    posed = load_sweep(write_file(
        tiny_sweep_text + "  estimation.initial_guess.pose: [[0, 0, 0]]\n"
        "cases:\n  - {name: P, set: {estimation.mode: P}}\n", "posed.yaml"))
    assert {c.case_id for c in posed.cases}.isdisjoint(c.case_id for c in sw.cases)
    for case, plain_case in zip(posed.cases, sw.cases):
        assert not settings_match(plain_case.problem.to_dict(), case)


@pytest.mark.parametrize(("name", "n_cases"), [("table1", 18), ("fig8", 90)])
def test_committed_sweep_results_are_found_done(problems_dir, name: str, n_cases: int) -> None:
    """Today's settings of every case of the committed sweeps match their stored results
    under the same folder names: a key or default change that would make `tactile-nlp
    sweep problems/<name>.yaml --out results/<name>` solve (or rename) anything fails here."""
    out = problems_dir.parent / "results" / name
    if not (out / "cases").is_dir():
        pytest.skip(f"{out} holds no case results")
    sw = load_sweep(problems_dir / f"{name}.yaml")
    assert len(sw.cases) == n_cases
    store = SweepStore(out)
    missing = [c.case_id for c in sw.cases if not store.is_done(c)]
    assert missing == []
