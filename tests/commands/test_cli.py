"""End-to-end tests of the command line on small problems."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from tactile_nlp.cli import main
from tactile_nlp.commands.common import EXIT_BAD_INPUT, EXIT_NOT_CONVERGED, EXIT_OK

# the outline a log of the simulated square is evaluated against (a problem file says it)
KNOWN_SQUARE = "object: {polygon: [[-50, -50], [50, -50], [50, 50], [-50, 50]]}\n"

# ~1 revolution, T = 150 knots: a full solve in about a second
SMALL = [
    "--set", "data.simulate.steps=1500",
    "--set", "data.simulate.step_mm=0.4",
    "--set", "estimation.subsample=10",
]


def test_help_lists_the_sub_commands(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--help"])
    assert e.value.code == 0
    out = capsys.readouterr().out
    for cmd in ("simulate", "solve", "keys"):
        assert cmd in out


def test_keys_lists_the_schema(capsys):
    from tactile_nlp.config.problem import Problem
    from tactile_nlp.config.schema import leaf_paths

    assert main(["keys"]) == EXIT_OK
    out = capsys.readouterr().out
    listed = [line.split(" = ")[0].split(":")[0] for line in out.splitlines()
              if not line.startswith(" ")]
    assert set(leaf_paths(Problem)) <= set(listed)
    assert ("data.simulate.step_mm = 0.2\n    probe travel per step  "
            "[a number > 0 and <= 10; in mm]" in out)
    assert main(["keys", "estimation.solver"]) == EXIT_OK
    out = capsys.readouterr().out
    assert out.startswith("estimation.solver: section") and "estimation.mode" not in out
    assert "estimation.solver.print_level = 0" in out and "[an integer >= 0 and <= 12]" in out
    assert main(["keys", "estimation.solvr"]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert "no problem-file key is 'estimation.solvr'" in err
    assert "did you mean 'estimation.solver'?" in err
    assert main(["keys", "zzzz"]) == EXIT_BAD_INPUT
    assert "did you mean" not in capsys.readouterr().err  # nothing near: no guess


def test_simulate_writes_contacts_and_figure(square_yaml, tmp_path, capsys):
    out = tmp_path / "sim"
    assert main(["simulate", str(square_yaml), "--out", str(out), *SMALL]) == EXIT_OK
    from tactile_nlp.data.contact_log import load_csv

    log = load_csv(out / "contacts.csv")
    assert len(log) == 1500 and log.true_pose is not None
    assert (out / "contacts.png").stat().st_size > 5000
    err = capsys.readouterr().err
    assert "revolutions" in err and "simulated in" in err


def test_solve_writes_results_and_improves_on_the_guess(square_yaml, tmp_path):
    out = tmp_path / "solve"
    assert main(["solve", str(square_yaml), "--out", str(out), *SMALL]) == EXIT_OK
    r = json.loads((out / "result.json").read_text())
    for key in ("problem", "mode", "motion", "success", "status", "iterations", "G_mm",
                "G_initial_mm", "cost", "n_timesteps", "n_control_points", "time", "shape",
                "poses"):
        assert key in r, key
    for key in ("build_s", "solve_s", "total_s"):
        assert r["time"][key] >= 0
    assert r["success"] and r["n_timesteps"] == 150 and r["n_control_points"] == 8
    assert r["G_mm"] < 1.0 < 10.0 < r["G_initial_mm"]
    assert np.array(r["shape"]).shape == (8, 2) and np.array(r["poses"]).shape == (150, 3)
    poses = np.loadtxt(out / "poses.csv", delimiter=",", skiprows=1)
    np.testing.assert_allclose(poses[:, 2:5], r["poses"])
    assert list(poses[:, 0]) == list(range(150))  # knot numbers; the log row is "sample"
    for png in ("initial_guess.png", "estimate.png", "instants.png"):
        assert (out / png).stat().st_size > 5000


def test_full_rate_solve_after_a_coarse_stage_draws_its_figures(square_yaml, tmp_path):
    """Every sample a knot (1500) with at most 150 knots in the coarse stage: the guess is
    the coarse stage's (150 knots), the figures show it at the final knots (issue 16)."""
    out = tmp_path / "full"
    args = ["solve", str(square_yaml), "--out", str(out), *SMALL,
            "--set", "estimation.subsample=1", "--set", "estimation.continuation.max_knots=150"]
    assert main(args) == EXIT_OK
    r = json.loads((out / "result.json").read_text())
    # the coarse stage, and the full solve before a restart from its outline spaced evenly
    # where its points bunched up (cost 3,351 to 19.8 there)
    restarts = [s for s in r["stages"] if s["stage"].startswith("before the restart")]
    assert r["n_timesteps"] == 1500 and len(r["stages"]) == 1 + len(restarts)
    assert r["stages"][0]["n_knots"] == 150 and r["guess"]["n_knots"] == 150
    assert r["G_mm"] < 0.2
    for png in ("initial_guess.png", "estimate.png", "instants.png"):
        assert (out / png).stat().st_size > 5000


@pytest.mark.parametrize("mode, limit", [("P", 1.0), ("S", 0.5)])
def test_modes_with_known_pose_or_shape(square_yaml, tmp_path, capsys, mode, limit):
    out = tmp_path / mode
    args = ["solve", str(square_yaml), "--out", str(out), *SMALL, "--no-plots",
            "--set", f"estimation.mode={mode}"]
    assert main(args) == EXIT_OK
    r = json.loads((out / "result.json").read_text())
    assert r["mode"] == mode and r["G_mm"] < limit
    if mode == "P":
        assert r["n_control_points"] == 4  # the true polygon itself
        # the result line gives the pose errors the real-push studies quote, not G alone
        m = r["metrics"]
        line = (f"pose RMSE {m['translation_rmse_mm']:.2f} mm / {m['rotation_rmse_deg']:.2f} "
                "deg against the log's true poses")
        assert line in capsys.readouterr().err


def test_soft_formulation_runs(square_yaml, tmp_path):
    out = tmp_path / "soft"
    # 60 iterations: the soft solve of this log stalls (exit 3 after 300 iterations either
    # way); the formulation runs end to end and lowers G long before
    code = main(["solve", str(square_yaml), "--out", str(out), *SMALL, "--no-plots",
                 "--set", "estimation.motion=soft", "--set", "estimation.solver.max_iter=60"])
    r = json.loads((out / "result.json").read_text())
    assert r["motion"] == "soft"
    assert code in (EXIT_OK, EXIT_NOT_CONVERGED) and (code == EXIT_OK) == r["success"]
    assert r["G_mm"] < r["G_initial_mm"]


def test_non_convergence_is_reported_and_results_kept(square_yaml, tmp_path, capsys):
    out = tmp_path / "nc"
    code = main(["solve", str(square_yaml), "--out", str(out), *SMALL, "--no-plots",
                 "--set", "estimation.solver.max_iter=1"])
    assert code == EXIT_NOT_CONVERGED
    r = json.loads((out / "result.json").read_text())
    assert not r["success"] and r["status"] == "Maximum_Iterations_Exceeded"
    err = capsys.readouterr().err
    assert r["warnings"] and "did not converge" in err
    # the reason is the last line on stderr and result.json's one failure field
    last = err.strip().splitlines()[-1]
    assert last.startswith("exit 3: ") and "did not converge" in last, last
    assert "did not converge" in r["failure"]


def test_a_success_has_no_failure_field(square_yaml, tmp_path, capsys):
    out = tmp_path / "ok"
    code = main(["solve", str(square_yaml), "--out", str(out), *SMALL, "--no-plots"])
    r = json.loads((out / "result.json").read_text())
    assert (code == EXIT_OK) == r["success"]
    assert ("failure" in r) == (not r["success"])
    err = capsys.readouterr().err
    assert ("exit 3:" in err) == (not r["success"])
    # one counter only (the progress lines' stages); the earlier IPOPT solves are named
    assert "solve 1 of" not in err
    assert err.count("earlier solve ('") == len(r["stages"])


def test_a_results_notes_are_said_as_notes_before_its_warnings(capsys):
    from tactile_nlp.commands.common import say_outcome

    say_outcome(["superseded stage 'physics known': implausible estimate (x)"],
                ["the result's"], "batch solve: ")
    err = capsys.readouterr().err.splitlines()
    assert err == ["note: batch solve: superseded stage 'physics known': implausible "
                   "estimate (x)", "WARNING: batch solve: the result's"]


def test_malformed_yaml_exits_with_file_and_key(square_yaml, tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text(square_yaml.read_text().replace("D: 10.0", "D: ten"))
    assert main(["solve", str(bad), "--out", str(tmp_path / "o")]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert "bad.yaml" in err and "estimation.weights.D" in err and "Traceback" not in err
    assert main(["solve", str(square_yaml), "--out", str(tmp_path / "o"),
                 "--set", "estimation.nope=1"]) == EXIT_BAD_INPUT
    assert "nope" in capsys.readouterr().err


def test_log_with_a_bad_row_exits_with_file_row_and_column(square_yaml, tmp_path, capsys):
    out = tmp_path / "sim"
    assert main(["simulate", str(square_yaml), "--out", str(out), *SMALL]) == EXIT_OK
    lines = (out / "contacts.csv").read_text().splitlines()
    header_at = next(i for i, line in enumerate(lines) if line.startswith("t,"))
    cols = lines[header_at].split(",")
    row = lines[header_at + 5].split(",")
    row[cols.index("normal_x")] = "nan"
    lines[header_at + 5] = ",".join(row)
    (tmp_path / "bad.csv").write_text("\n".join(lines) + "\n")
    problem = tmp_path / "p.yaml"
    text = square_yaml.read_text()
    start = text.index("data:")
    end = text.index("\n# The estimator")
    problem.write_text(text[:start] + "data:\n  log: bad.csv\n" + text[end:])
    assert main(["solve", str(problem), "--out", str(tmp_path / "o")]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    # the data row counted from 0 (the sample), the file's line from 1
    assert "bad.csv" in err and "normal_x" in err
    assert f"data row 4 (line {header_at + 6})" in err


def test_foreign_log_without_truth_omits_metrics(square_yaml, tmp_path):
    out = tmp_path / "sim"
    assert main(["simulate", str(square_yaml), "--out", str(out), *SMALL]) == EXIT_OK
    from tactile_nlp.data.contact_log import ContactLog, load_csv, save_csv

    log = load_csv(out / "contacts.csv")
    save_csv(ContactLog(log.t, log.probe, log.contact, log.normal), tmp_path / "robot.csv")
    problem = tmp_path / "robot.yaml"
    problem.write_text("name: robot\ndata:\n  log: robot.csv\nestimation:\n  subsample: 10\n")
    assert main(["solve", str(problem), "--out", str(tmp_path / "o"), "--no-plots"]) == EXIT_OK
    r = json.loads((tmp_path / "o" / "result.json").read_text())
    assert r["G_mm"] is None and r["metrics"] == {} and len(r["poses"]) == 150
    # modes that need the truth say so
    code = main(["solve", str(problem), "--out", str(tmp_path / "o2"),
                 "--set", "estimation.mode=S"])
    assert code == EXIT_BAD_INPUT


def test_console_script_is_installed():
    assert shutil.which("tactile-nlp") is not None


def test_log_with_rows_without_contact_solves_on_its_contact_rows(square_yaml, tmp_path):
    out = tmp_path / "sim"
    assert main(["simulate", str(square_yaml), "--out", str(out), *SMALL]) == EXIT_OK
    from tactile_nlp.data.contact_log import ContactLog, load_csv, save_csv

    log = load_csv(out / "contacts.csv")
    on = np.ones(len(log), dtype=bool)
    on[[100, 101, 102, 700]] = False  # a rig's flicker: rows kept, contact cells empty
    save_csv(ContactLog(log.t, log.probe, log.contact, log.normal, log.true_pose, on),
             tmp_path / "rig.csv")
    assert ",in_contact" in (tmp_path / "rig.csv").read_text().splitlines()[0]
    problem = tmp_path / "rig.yaml"
    problem.write_text("name: rig\n" + KNOWN_SQUARE
                       + "data:\n  log: rig.csv\nestimation:\n  subsample: 10\n")
    assert main(["solve", str(problem), "--out", str(tmp_path / "o"), "--no-plots"]) == EXIT_OK
    r = json.loads((tmp_path / "o" / "result.json").read_text())
    assert len(r["poses"]) == -(-(len(log) - 4) // 10)  # knots over the rows in contact
    assert r["G_mm"] is not None  # the true poses followed the rows kept


def test_a_rig_log_bridges_flicker_and_estimates_its_physics(square_yaml, tmp_path, capsys):
    """A recorded log (data.log) with flicker, two rows absent and one normal glitch: every
    knot interval keeps a motion relation, c and mu_c are estimated by default, and
    result.json and stderr say what the time line did and what was estimated. The start is
    the truth perturbed (2 mm, 2 deg): from the paper's guess this short log (1.1
    revolutions) ends in a local minimum with a misplaced control point, which free physics
    bends further (c 1.6 x, mu_c 0.6, G 4 mm: both flagged by a warning)."""
    out = tmp_path / "sim"
    assert main(["simulate", str(square_yaml), "--out", str(out), *SMALL]) == EXIT_OK
    from tactile_nlp.data.contact_log import ContactLog, load_csv, save_csv

    log = load_csv(out / "contacts.csv")
    keep = np.ones(len(log), dtype=bool)
    keep[[300, 301]] = False  # absent rows
    on = np.ones(len(log), dtype=bool)
    on[[100, 101, 102]] = False  # rows without contact
    normal = log.normal.copy()
    normal[400] = -normal[400]  # a glitch: the contact flipped to the probe's far side
    contact = log.contact.copy()
    contact[400] = log.probe[400] - 5.0 * normal[400]
    rig = ContactLog(log.t[keep], log.probe[keep], contact[keep], normal[keep],
                     log.true_pose[keep], on[keep])
    save_csv(rig, tmp_path / "rig.csv")
    problem = tmp_path / "rig.yaml"
    problem.write_text("name: rig\n" + KNOWN_SQUARE + "data:\n  log: rig.csv\n"
                       "estimation:\n  subsample: 10\n  initial_guess: {kind: truth+noise}\n")
    capsys.readouterr()
    code = main(["solve", str(problem), "--out", str(tmp_path / "o"), "--no-plots"])
    assert code == EXIT_OK
    assert "1 row with a glitching normal (sample 398, counted from 0" in capsys.readouterr().err
    r = json.loads((tmp_path / "o" / "result.json").read_text())
    tl = r["time_line"]
    assert tl["counts"]["dropouts"] == 3 and tl["glitch_rows"] == [398]  # 2 absent before
    assert tl["intervals_bridged"] == 3 and tl["intervals_cut"] == tl["intervals_held"] == 0
    ph = r["physics"]
    assert not ph["probe_offset_estimated"]
    assert abs(ph["mu_c"] - 0.25) < 0.02 and abs(ph["c_mm"] / ph["c_uniform_mm"] - 1) < 0.02
    # estimated; held at the belief only where the data do not tell them from it (1 sd)
    held = [q for q in ("c", "mu_c") if not ph[f"{q}_estimated"]]
    notes = [w for w in r["warnings"] + r["notes"] if w.startswith("physics:")]
    assert all(any(f"do not identify {q} (" in w or f"determine {q} (" in w
                   or f"pull {q} " in w for w in notes) for q in held)
    assert r["G_mm"] < 0.15 and all("(the belief) is used" in w for w in notes)
    assert any("physics known" in s["stage"] for s in r["stages"])  # the prior's solve first


def test_a_log_whose_tail_slides_along_one_edge_is_flagged(square_yaml, tmp_path, capsys):
    """Rows missing for longer than a dropout cut the log; the knots after the cut see one
    edge only: the warning names them (the data cannot pin their position along it)."""
    out = tmp_path / "sim"
    assert main(["simulate", str(square_yaml), "--out", str(out), *SMALL]) == EXIT_OK
    from tactile_nlp.data.contact_log import load_csv, save_csv

    log = load_csv(out / "contacts.csv")
    n = len(log)
    tail = log.slice(None, None)
    keep = np.ones(n, dtype=bool)
    keep[n - 60 : n - 25] = False  # 35 rows missing: a gap; 25 rows left after it
    save_csv(tail._take(np.flatnonzero(keep)), tmp_path / "cut.csv")
    problem = tmp_path / "cut.yaml"
    problem.write_text("name: cut\ndata:\n  log: cut.csv\nestimation:\n  subsample: 10\n"
                       "  physics: {c: known, mu_c: known}\n")
    main(["solve", str(problem), "--out", str(tmp_path / "o"), "--no-plots"])
    r = json.loads((tmp_path / "o" / "result.json").read_text())
    assert r["time_line"]["intervals_cut"] == 1
    (first, last), = r["time_line"]["unpinned_knots"]
    assert last == r["n_timesteps"] - 1 and first >= r["n_timesteps"] - 4
    assert any("do not pin down the pose of knots" in w for w in r["warnings"])
    assert "are cut by a gap" in capsys.readouterr().err


def test_calibration_check_in_mode_p_is_refused_before_the_solve(square_yaml, tmp_path, capsys):
    out = tmp_path / "cc"
    code = main(["solve", str(square_yaml), "--out", str(out), *SMALL, "--no-plots",
                 "--calibration-check", "--set", "estimation.mode=P"])
    err = capsys.readouterr().err
    assert code == EXIT_BAD_INPUT
    assert "--calibration-check" in err and "mode PS only" in err
    assert "solving mode" not in err and not (out / "result.json").exists()


def test_no_pose_pinned_leads_the_exit_3_line_before_ipopts_status(square_yaml, tmp_path,
                                                                    capsys):
    """600 steps push one face in mode P without the first pose: no pose is pinned down.
    With IPOPT stopped early too, the exit 3 line leads with the data's reason and what to
    do (IPOPT's status is its symptom), in result.json's failure as well."""
    out = tmp_path / "pin"
    code = main(["solve", str(square_yaml), "--out", str(out), "--no-plots",
                 "--set", "data.simulate.steps=600", "--set", "estimation.subsample=10",
                 "--set", "estimation.control_points=6", "--set", "estimation.mode=P",
                 "--set", "estimation.solver.max_iter=3"])
    assert code == EXIT_NOT_CONVERGED
    last = capsys.readouterr().err.strip().splitlines()[-1]
    assert last.startswith("exit 3: no pose is pinned down by the data"), last
    assert "give the first pose" in last and "IPOPT did not converge" in last
    r = json.loads((out / "result.json").read_text())
    assert r["failure"].startswith("no pose is pinned down")


def test_the_force_checks_verdict_is_one_line():
    """What the force check made of a log with a force stream, said on stderr (its figure
    was only in result.json)."""
    from types import SimpleNamespace

    from tactile_nlp.commands.solve import force_check_text

    passed = SimpleNamespace(force_motion_deg=1.304, force_intervals=24)
    assert force_check_text(passed, 15.0) == (
        "force check: passed, the estimated centroid moves 1.3 deg off the measured force "
        "(mean over 24 intervals; limit 15 deg)")
    failed = SimpleNamespace(force_motion_deg=37.8, force_intervals=30)
    assert force_check_text(failed, 15.0).startswith("force check: failed, ")
    few = SimpleNamespace(force_motion_deg=None, force_intervals=2)
    assert force_check_text(few, 15.0) == ("force check: not run: 2 intervals move the "
                                           "centroid enough, of the 5 it needs")
    assert force_check_text(passed, None).startswith("force check: off")


def test_an_unexpected_error_asks_for_a_report(monkeypatch, capsys):
    """A bug is not dressed as bad input: its traceback goes up (exit 1) after one line that
    says it is a bug and what to report."""
    import tactile_nlp.cli as cli

    def boom() -> None:
        raise RuntimeError("a bug")

    monkeypatch.setattr(cli, "_show_progress", boom)
    with pytest.raises(RuntimeError, match="a bug"):
        main(["keys"])
    err = capsys.readouterr().err
    assert "unexpected RuntimeError (a bug, exit 1): please report it" in err


def test_a_sigint_in_an_in_process_call_interrupts_the_caller(monkeypatch, capsys):
    """``main([...])`` from a Python program (the test suite: a Ctrl-C during a test that
    calls it was turned into exit 130 and the suite went on): a real SIGINT is said on
    stderr and raised as a KeyboardInterrupt, exit code 130 on it. From the command line
    (a process, ``argv`` None) it is exit 130: tests/base/test_interrupts.py."""
    import os
    import signal
    import time

    from tactile_nlp.base import interrupts
    from tactile_nlp.commands import solve

    def signalled(args):  # noqa: ANN001, ANN202
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(5)  # the handler raises before this ends
        return 0

    monkeypatch.setattr(solve, "cmd_keys", signalled)
    with pytest.raises(KeyboardInterrupt) as e:
        main(["keys"])
    assert isinstance(e.value, interrupts.Interrupted) and e.value.exit_code == 130
    assert "interrupted by SIGINT" in capsys.readouterr().err
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # pytest's again
    interrupts.reset()


def test_an_earlier_solves_line_says_whether_it_passed_the_checks():
    """A user could not see that an earlier solve had passed the checks where the result
    failed them (the lines gave IPOPT's status only)."""
    from tactile_nlp.base import record
    from tactile_nlp.commands.solve import checks_text

    st = record.Stage("physics free from the start", 124, 8, "free", "none",
                      "Solved_To_Acceptable_Level", True, 34, 0.1, 1.0, 1161.8, 1.42,
                      plausible=True)
    assert checks_text(st) == "; passed the checks against the data"
    st.plausible, st.check_failed = False, "the contacts sit 0.987 mm " + "x" * 300
    text = checks_text(st)
    assert text.startswith("; failed the checks against the data (the contacts sit 0.987 mm")
    assert text.endswith("...)") and len(text) < 200
    st.plausible = None
    assert checks_text(st) == ""


def test_the_compiled_line_says_the_results_solve_apart_from_the_earlier_ones():
    """A short engine log: '--compiled: ... solved the result's solve, 'physics free from
    the start'' read as the result being the solve so named, an earlier one."""
    from tactile_nlp.commands.solve import compiled_text

    c = {"library": "lib.so", "result": True, "stages": ["physics free from the start"],
         "not_used": ["physics known"]}
    text = compiled_text(c)
    assert ("lib.so solved the result's own solve and the earlier solve 'physics free "
            "from the start'; IPOPT built here solved 'physics known'") in text
    c["stages"] = []
    assert "solved the result's own solve;" in compiled_text(c)
    c.update(result=False, stages=["a", "b"])
    assert "solved 'a', 'b'" in compiled_text(c)
    assert compiled_text(c).endswith("the result's own solve did not use the library")


def test_an_option_is_taken_by_its_whole_name_only(capsys):
    """A mistyped ``--no-plot`` was taken as ``--no-plots`` (argparse's prefix matching):
    every sub-command refuses a prefix, as a bad argument (exit 2, the option named)."""
    import argparse

    from tactile_nlp.cli import build_parser

    with pytest.raises(SystemExit) as e:
        main(["solve", "problems/square.yaml", "--out", "x", "--no-plot"])
    assert e.value.code == 2 and "unrecognized arguments: --no-plot" in capsys.readouterr().err

    def parsers(p: argparse.ArgumentParser):  # noqa: ANN202
        yield p
        for a in p._actions:
            if isinstance(a, argparse._SubParsersAction):
                for c in a.choices.values():
                    yield from parsers(c)

    assert not [p.prog for p in parsers(build_parser()) if p.allow_abbrev]
