"""What a sweep keeps on disk: done and failed marks, settings matching, moved folders."""

from __future__ import annotations

import copy
import json

from tactile_nlp.cli import main
from tactile_nlp.sweep import CASE_FIGURES, SweepStore, load_sweep, settings_match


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
