"""The sweep's tables from the case files, without solving: rows, table.csv, table.md,
summary.md, and the one list of column declarations they all read."""

from __future__ import annotations

import csv

import pytest

from tactile_nlp.base import record
from tactile_nlp.estimate import loose_outline
from tactile_nlp.sweep import tables
from tactile_nlp.sweep.spec import load_sweep
from tactile_nlp.sweep.store import SweepStore

PAPER = "paper:\n  P: {G_mm: 5.3, resnorm: 0.0, time_s: 2500}\n"


@pytest.fixture
def outcome(tiny_sweep, tmp_path, make_record):  # noqa: ANN001, ANN201
    """The tiny sweep (hard, soft x seeds 0, 1) with paper values: hard solved for both
    seeds, soft seed 0 not converged, soft seed 1 raised."""
    sw = load_sweep(tiny_sweep("cases:\n  - {name: P, set: {estimation.mode: P}}\n" + PAPER))
    by = {(c.problem.estimation.motion, c.problem.data.simulate.seed): c for c in sw.cases}
    def _result(case, G, success=True, status="Solve_Succeeded", warnings=()):  # noqa: ANN001, ANN202
        timing = record.Timing(0.5, 0.25, 0.25, 0.25, 1.25, 3.0, load_s=9.0)
        posterior = record.Uncertainty(  # what the loose-outline check reads
            method="nullspace", variance_factor=1.0, residual_std={"D": 1.0},
            residual_std_source={}, propagated_noise={}, shape_cov=[],
            shape_normal_std=[0.1, 0.2, 0.1], poses_std=[], globals_std={},
            stationarity_sigma=None, time_s=0.0)
        return make_record(settings=case.settings, G_mm=G, cost=2 * G, iterations=7,
                           status=status, success=success, warnings=list(warnings),
                           time=timing, uncertainty=posterior).to_dict()

    store = SweepStore(tmp_path / "out")
    store.prepare()
    store.write_result(by["hard", 0], _result(by["hard", 0], 1.0))
    store.write_result(by["hard", 1], _result(by["hard", 1], 3.0, warnings=[
        f"{loose_outline.REASON_START}: its control points have ..."]))
    store.write_result(by["soft", 0], _result(by["soft", 0], 50.0, False, "Maximum_Iterations",
                                              ["IPOPT did not converge"]))
    store.write_failure(by["soft", 1], "ValueError: boom")
    return sw, tmp_path / "out", by


def test_rows_from_results_failures_and_paper(outcome) -> None:
    sw, out, by = outcome
    rows = {r["case_id"]: r for r in tables.collect_rows(sw, out)}
    hard0 = rows[by["hard", 0].case_id]
    assert hard0["experiment"] == "P" and hard0["formulation"] == "hard"
    assert (hard0["G_mm"], hard0["resnorm"], hard0["time_s"]) == (1.0, 2.0, 2.0)
    assert hard0["seed"] == 0 and hard0["steps"] == 600  # matrix columns by their short name
    assert hard0["failed"] is False and hard0["error"] == "" and hard0["paper_G_mm"] == 5.3
    soft0 = rows[by["soft", 0].case_id]
    assert soft0["failed"] is True and soft0["error"] == "IPOPT did not converge"
    soft1 = rows[by["soft", 1].case_id]
    assert (soft1["status"], soft1["error"], soft1["failed"]) == ("error", "ValueError: boom",
                                                                 True)
    assert soft1["G_mm"] is None
    # solve's loose-outline warning, flagged per case (none without a result)
    assert [rows[by[k].case_id]["loose_outline"] for k in (("hard", 0), ("hard", 1),
            ("soft", 0), ("soft", 1))] == [False, True, False, None]


def test_csv_md_and_summary(outcome) -> None:
    sw, out, by = outcome
    tables.write_tables(sw, out, tables.collect_rows(sw, out))
    with open(out / "table.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0])[:3] == ["case_id", "experiment", "steps"]
    assert list(rows[0])[-4:] == ["paper_G_mm", "paper_resnorm", "paper_time_s", "error"]
    assert [r["failed"] for r in rows] == ["False", "False", "True", "True"]
    md = (out / "table.md").read_text()
    assert "| experiment | steps | contact_mm |" in md and "| G (mm) | Resnorm |" in md
    assert "case_id" not in md.splitlines()[4]  # ids and errors: not columns of table.md
    assert f"- {by['soft', 1].case_id}: ValueError: boom" in md
    summary = (out / "summary.md").read_text().splitlines()
    assert summary[0].endswith("aggregated over data.simulate.seed")
    head = summary[4]
    assert "| n ok / n | G (mm) mean ± std | Resnorm mean ± std | time (s) mean ± std |" in head
    assert head.endswith("| paper G (mm) | n loose outline |")
    hard = next(line for line in summary if "| hard |" in line)
    # G 1 and 3 mm: mean 2, sample std sqrt(2) = 1.41; cost 2 G; time 0.5 + 0.25 + 1.25 s;
    # one of the two with the loose-outline warning
    assert hard.endswith("| 2 / 2 | 2 ± 1.41 | 4 ± 2.83 | 2 ± 0 | 5.3 | 1 |")
    soft = next(line for line in summary if "| soft |" in line)
    assert soft.endswith("| 0 / 2 |  |  |  | 5.3 | 0 |")
    assert "| failed | loose outline |" in md
    assert [r["loose_outline"] for r in rows] == ["False", "True", "False", ""]


def test_a_case_without_a_posterior_was_not_checked_for_a_loose_outline(make_record) -> None:
    """No posterior (estimation.uncertainty off): the check was not made, so the column is
    empty, not "no"; the warning itself still counts."""
    plain = make_record()
    assert plain.uncertainty is None
    assert tables._loose_outline(tables.CaseOutcome(None, plain, None, {})) is None
    said = make_record(warnings=[f"{loose_outline.REASON_START}: ..."])
    assert tables._loose_outline(tables.CaseOutcome(None, said, None, {})) is True


def test_a_new_column_is_declared_once(outcome, monkeypatch) -> None:
    """One more entry in record.COLUMNS reaches the rows, table.csv, table.md and
    summary.md."""
    sw, out, _ = outcome
    load = record.Column("load_s", "load (s)", lambda r: r.time.load_s, summary="mean")
    monkeypatch.setattr(record, "COLUMNS", (*record.COLUMNS, load))
    rows = tables.collect_rows(sw, out)
    assert [r["load_s"] for r in rows] == [9.0, 9.0, 9.0, None]
    tables.write_tables(sw, out, rows)
    assert ",iterations,load_s,status," in (out / "table.csv").read_text().splitlines()[0]
    assert "| load (s) |" in (out / "table.md").read_text()
    assert "load (s) mean ± std" in (out / "summary.md").read_text()


def test_no_paper_no_paper_columns(tiny_sweep, tmp_path) -> None:
    sw = load_sweep(tiny_sweep())
    names = [c.name for c in tables.columns(sw)]
    assert not any(n.startswith("paper_") for n in names)
    assert names[:2] == ["case_id", "experiment"] and "formulation" in names
    rows = tables.collect_rows(sw, tmp_path / "nothing")
    assert all(r["status"] == "pending" and r["failed"] for r in rows)


@pytest.mark.parametrize(("v", "text"), [(None, ""), (True, "yes"), (0.0, "0"),
                                         (0.04, "0.04"), (12.4811, "12.5"),
                                         (2.5e7, "2.50e+07"), (4e-4, "4.00e-04"), (9, "9")])
def test_cell(v, text) -> None:
    assert tables.cell(v) == text


def test_a_sweep_without_a_seed_axis_says_so_and_the_iterations_are_labelled(
        outcome, monkeypatch) -> None:
    """summary.md's title read "aggregated over nothing" on a sweep with no seed axis; the
    table's IPOPT it (30 for a case whose solve said "after 5 iterations") is the sum over
    the case's stages, and the legend says so."""
    sw, out, _ = outcome
    monkeypatch.setattr(sw, "matrix_keys", [k for k in sw.matrix_keys if k not in
                                            tables.SEED_KEYS])
    tables.write_tables(sw, out, tables.collect_rows(sw, out))
    summary = (out / "summary.md").read_text().splitlines()
    assert "nothing" not in summary[0] and summary[0].endswith("one case a group (no seed axis)")
    assert summary[2].startswith("The matrix has no seed axis (data.simulate.seed)")
    md = (out / "table.md").read_text()
    assert "IPOPT it: iterations summed over the case's solves (every stage" in md
