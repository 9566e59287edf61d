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
