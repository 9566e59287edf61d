"""The progress lines of a stage that runs more than one IPOPT solve: from its second solve
on, a line says a new solve begins and why, so the iteration numbers that start again at 0
do not read as going backwards."""

from __future__ import annotations

import logging
import re

from tactile_nlp.estimate import solve_progress


def test_a_stages_second_solve_is_said_with_why(caplog) -> None:
    caplog.set_level(logging.INFO, logger="tactile_nlp.estimate.solver")
    assert solve_progress.solve_begins(False) is None  # outside a stage: nothing
    with solve_progress.stage("stage 1 of 3 (main)"):
        assert solve_progress.solve_begins(False) is None  # the stage's first solve
        with solve_progress.attempt("a restart from the outline spaced evenly"):
            second = solve_progress.solve_begins(True)
        third = solve_progress.solve_begins(True)
        with solve_progress.stage("stage 1 of 3 (main), held physics"):
            assert solve_progress.solve_begins(False) is None  # its own count
        fourth = solve_progress.solve_begins(False)
    assert second == ("  stage 1 of 3 (main): IPOPT solve 2 of this stage begins (a restart "
                      "from the outline spaced evenly); its iterations count from 0 again")
    assert "solve 3 of this stage begins (from an earlier estimate)" in third
    assert "solve 4 of this stage begins (from the initial guess)" in fourth
    said = [r.getMessage() for r in caplog.records]
    assert said == [second, third, fourth]
    with solve_progress.stage("stage 2 of 3 (free c)"):  # a new stage counts from 1
        assert solve_progress.solve_begins(True) is None


def iterations_go_back_only_after_a_new_solve(err: str) -> bool:
    """Within each stage's progress lines, the IPOPT iteration falls only right after a
    line that says a new solve begins (a check on a whole run's stderr)."""
    last: dict[str, int] = {}
    for ln in err.splitlines():
        m = re.match(r"\s*(.+?): IPOPT solve \d+ of this stage begins", ln)
        if m:
            last.pop(m.group(1), None)
            continue
        m = re.match(r"\s*(.+?): IPOPT iteration (\d+):", ln)
        if m:
            if int(m.group(2)) < last.get(m.group(1), -1):
                return False
            last[m.group(1)] = int(m.group(2))
    return True


def test_the_run_check_reads_a_restart_without_its_line_as_going_back() -> None:
    bad = ("  stage 1 of 3 (main): IPOPT iteration 11: cost 5\n"
           "  stage 1 of 3 (main): IPOPT iteration 10: cost 5\n")
    assert not iterations_go_back_only_after_a_new_solve(bad)
    good = bad.replace("\n", "\n  stage 1 of 3 (main): IPOPT solve 2 of this stage begins "
                       "(x); its iterations count from 0 again\n", 1)
    assert iterations_go_back_only_after_a_new_solve(good)
