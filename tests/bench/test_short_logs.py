"""The short-log study's verdicts and reasons (tactile_nlp.bench.short_logs), without solving."""

from __future__ import annotations

from tactile_nlp.bench.short_logs import Case, markdown, reason


def _case(steps: int, revs: float, code: int, g: float | None) -> Case:
    return Case("square", steps, revs, "estimated", code, g, 1.0, "why" if code == 3 else "")


def test_the_targets_by_length():
    assert _case(2000, 0.75, 0, 0.4).verdict() == "met"  # under a revolution: 0.5 mm
    assert _case(2000, 0.75, 0, 0.6).verdict() == "MISSED"
    assert _case(4000, 1.5, 0, 0.2).verdict() == "met"  # 3,000-10,000 steps: 0.2 mm
    assert _case(4000, 1.5, 0, 0.21).verdict() == "MISSED"
    assert _case(4000, 1.5, 3, 9.0).verdict() == "exit 3"  # refused: allowed
    assert _case(1900, 0.72, 2, None).verdict() == "exit 2"  # refused before the solve
    assert _case(2600, 1.01, 0, 5.0).verdict() == "-"  # no target there
    text = markdown([_case(4000, 1.5, 0, 0.21), _case(4000, 1.5, 3, 2.0)], "cmd")
    assert "Command: `cmd`" in text and "Missed (exit 0 above the target): 1 of 2" in text


def test_the_reason_prefers_that_the_log_does_not_decide():
    r = {"warnings": ["stage 'main': implausible estimate (x)",
                      "the log does not decide the estimate: two starts ..."],
         "plausibility": {"problems": ["the contacts sit 1 mm (RMS) ..."]}}
    assert reason(r).startswith("the log does not decide")
    r["warnings"] = r["warnings"][:1]
    assert reason(r).startswith("the contacts sit 1 mm")
    assert reason({"warnings": ["IPOPT did not converge: ..."]}).startswith("IPOPT")
    r["failure"] = "no pose is pinned down by the data"  # the solve's own reason first
    assert reason(r) == r["failure"]


def test_a_held_out_case_changes_the_simulation(tmp_path):
    """``--set`` changes reach the simulated log (here its contact noise) and name the
    case's folder, so held-out cases do not overwrite the study's."""
    from pathlib import Path

    import numpy as np

    from tactile_nlp.bench.short_logs import write_log_problem
    from tactile_nlp.data.contact_log import load_csv

    square = Path(__file__).resolve().parents[2] / "problems" / "square.yaml"
    clean, _ = write_log_problem(square, 600, tmp_path / "clean")
    noisy, _ = write_log_problem(square, 600, tmp_path / "noisy",
                                 ["data.simulate.noise.contact_mm=0.5"])
    a, b = load_csv(clean.parent / "contacts.csv"), load_csv(noisy.parent / "contacts.csv")
    assert np.allclose(a.probe, b.probe)
    assert 0.2 < float(np.std(b.contact - a.contact)) < 1.0


def test_a_recorded_log_is_cut_with_its_comments_header_and_a_problem_reading_it(tmp_path):
    """cut_log_problem (benchmarks/short_gate.py and short_outline_check.py cut with it):
    the first rows or fraction of the data rows, the comment lines and the header kept, the
    edit applied to the rows kept, the problem renamed and reading the cut log."""
    import pytest
    import yaml

    from tactile_nlp.bench.short_logs import cut_log_problem

    rows = [f"{i},{i * 0.5}" for i in range(10)]
    (tmp_path / "log.csv").write_text("# a comment\nt,probe_x\n" + "\n".join(rows) + "\n")
    (tmp_path / "p.yaml").write_text(yaml.safe_dump({"name": "push",
                                                     "data": {"log": "log.csv"}}))
    p = cut_log_problem(tmp_path / "p.yaml", tmp_path / "first4", rows=4)
    assert (tmp_path / "first4" / "contacts.csv").read_text().splitlines() == [
        "# a comment", "t,probe_x", *rows[:4]]
    assert yaml.safe_load(p.read_text()) == {"name": "push_first4",
                                             "data": {"log": "contacts.csv"}}
    p = cut_log_problem(tmp_path / "p.yaml", tmp_path / "half", fraction=0.55, suffix="55",
                        edit=lambda header, data: [f"{r},{header}" for r in data])
    assert (tmp_path / "half" / "contacts.csv").read_text().splitlines()[2:] == [
        f"{r},t,probe_x" for r in rows[:5]]  # int(10 x 0.55) rows, then edited
    assert yaml.safe_load(p.read_text())["name"] == "push_55"
    with pytest.raises(ValueError, match="rows or fraction"):
        cut_log_problem(tmp_path / "p.yaml", tmp_path / "x", rows=2, fraction=0.5)
