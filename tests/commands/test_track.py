"""``tactile-nlp track`` end to end: files, record, figures, real-time replay, bad input and
interrupts."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import jsonschema
import numpy as np
import pytest

from tactile_nlp.base.record import SCHEMA_PATH, Result
from tactile_nlp.cli import main
from tactile_nlp.commands.common import EXIT_BAD_INPUT, EXIT_NOT_CONVERGED, EXIT_OK
from tactile_nlp.config.problem import load_problem
from tactile_nlp.estimate.metrics import G_metric
from tactile_nlp.estimate.pipeline import load_data

ROOT = Path(__file__).resolve().parents[2]


def _sets(overrides: list[str]) -> list[str]:
    return [a for o in overrides for a in ("--set", o)]


@pytest.fixture(scope="module")
def tracked(square_yaml, short_overrides, tmp_path_factory):
    out = tmp_path_factory.mktemp("track")
    overrides = short_overrides + ["online.window_knots=10", "estimation.weights.F=0"]  # see
    # tests/test_online.py: F on the start-up batch
    code = main(["track", str(square_yaml), "--out", str(out), *_sets(overrides)])
    return code, out, overrides


def test_track_writes_csv_record_and_figure(tracked, square_yaml, capsys):
    code, out, overrides = tracked
    assert code == EXIT_OK
    from tactile_nlp.base.fileio import WRITTEN

    assert sorted(p.name for p in out.iterdir()) == sorted(
        [WRITTEN, "result.json", "track.csv", "track.png"])  # WRITTEN: what the run wrote
    data = json.loads((out / "result.json").read_text())
    jsonschema.validate(data, json.loads(SCHEMA_PATH.read_text()))
    res = Result.from_dict(data)
    o = res.online
    assert o.updates == 249 and o.window_knots == 10 and o.solver == "gn" and not o.realtime
    assert o.latency_ms.p50 <= o.latency_ms.p99 <= o.latency_ms.max
    assert o.duration_s == pytest.approx(2499 * 0.004)
    assert res.success and res.n_timesteps == 250 and len(res.poses) == 250
    assert res.stages and res.stages[0].stage.startswith("start-up batch")
    # G is the final shape with each knot's pose as last estimated: recompute it
    problem = load_problem(square_yaml, overrides)
    _, truth, _ = load_data(problem)
    g = G_metric(np.array(res.shape), np.array(res.poses), truth.vertices,
                 truth.poses[np.array(res.knots)])
    assert res.G_mm == pytest.approx(g, rel=1e-12) and g < 0.06
    with open(out / "track.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 249
    assert {"t", "latency_ms", "iterations", "status", "x", "y", "theta", "c", "s0_x",
            "s7_y"} <= set(rows[0])
    assert [r["phase"] for r in rows].count("tracking") == 249 - o.start_up_knots + 2
    last = rows[-1]
    np.testing.assert_allclose([float(last[f"s{i}_{a}"]) for i in range(8) for a in "xy"],
                               np.ravel(res.shape), rtol=0, atol=0)
    assert float(last["G_mm"]) == pytest.approx(res.G_mm, rel=1e-12)
    # the drift check: the batch of the same log, and a track that follows it
    d = o.drift
    assert d["checked"] and d["ok"] and d["knots"] == 250 and d["theta_max_deg"] < 0.5
    assert d["batch_failure"] is None and abs(d["batch_c_mm"] - d["track_c_mm"]) < 0.5


def test_a_log_shorter_than_the_start_up_is_provisional(square_yaml, half_turn_overrides,
                                                        tmp_path, capsys):
    """600 steps of 0.2 mm: no revolution. Replayed in real time (1 ms a sample): the
    samples come at their recorded rate, the estimates stay provisional, exit 3 with a
    warning."""
    out = tmp_path / "out"
    overrides = half_turn_overrides + ["online.window_knots=10", "online.time_unit_s=0.001"]
    t0 = time.perf_counter()
    code = main(["track", str(square_yaml), "--out", str(out), "--realtime", "--no-plots",
                 *_sets(overrides)])
    wall = time.perf_counter() - t0
    err = capsys.readouterr().err
    assert code == EXIT_NOT_CONVERGED
    assert "start-up never ended" in err and "provisional" in err
    res = Result.from_dict(json.loads((out / "result.json").read_text()))
    assert not res.success and res.online.realtime and res.online.start_up_knots == 60
    assert "start-up never ended" in res.warnings[0]
    assert wall >= res.online.duration_s == pytest.approx(0.599)
    with open(out / "track.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert {r["phase"] for r in rows} == {"start-up"}
    assert all(float(r["delay_ms"]) >= float(r["latency_ms"]) for r in rows)
    assert not (out / "track.png").exists()


def test_the_start_up_batch_gets_the_loose_outline_warning_of_solve(
        square_yaml, tiny_overrides, tmp_path, capsys, monkeypatch, tracked):
    """The loose-outline check of `solve` on the start-up batch: with its limit at 0 every
    posterior sd is loose, and the warning reaches result.json's warnings (solve's key) and
    stderr, naming the start-up batch; a track is not refused on it. The tiny square (about
    one revolution, the start-up ended at 1 revolution; no drift check: time)."""
    from tactile_nlp.estimate import loose_outline

    # at the check's own limit the two-revolution square (the module's track) is not loose
    assert not loose_outline.warned(json.loads((tracked[1] / "result.json").read_text())[
        "warnings"])
    monkeypatch.setattr(loose_outline, "OUTLINE_SD_LIMIT_MM", 0.0)
    out = tmp_path / "out"
    overrides = tiny_overrides + ["online.window_knots=10", "online.start_revolutions=1",
                                  "online.drift_check_deg=null", "estimation.weights.F=0"]
    main(["track", str(square_yaml), "--out", str(out), "--no-plots", *_sets(overrides)])
    err = capsys.readouterr().err
    res = json.loads((out / "result.json").read_text())
    said = [w for w in res["warnings"] if w.startswith(loose_outline.REASON_START)]
    assert len(said) == 1 and "start-up batch" in said[0]
    assert f"WARNING: {said[0]}" in err.splitlines()
    assert said[0] not in (res.get("failure") or "")  # a warning, not a reason to refuse


def test_a_window_longer_than_the_log_is_refused(square_yaml, tiny_overrides, tmp_path,
                                                 capsys):
    code = main(["track", str(square_yaml), "--out", str(tmp_path / "o"),
                 *_sets(tiny_overrides + ["online.window_knots=100"])])
    assert code == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert "online.window_knots" in err and "60 knots" in err and "tactile-nlp solve" in err
    assert not (tmp_path / "o").exists()


def test_a_problem_whose_log_is_missing_is_refused(tmp_path, capsys, write_file):
    problem = write_file("data:\n  log: nowhere.csv\n", "p.yaml")
    code = main(["track", str(problem), "--out", str(tmp_path / "o")])
    assert code == EXIT_BAD_INPUT
    assert "nowhere.csv" in capsys.readouterr().err


def test_a_problem_with_a_bad_online_key_is_refused(square_yaml, tmp_path, capsys):
    code = main(["track", str(square_yaml), "--out", str(tmp_path / "o"),
                 "--set", "online.solver=fatrop"])
    assert code == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert "online.solver" in err and "gn" in err


def test_an_interrupted_track_exits_130_and_keeps_the_earlier_result(tmp_path, tracked):
    out = tmp_path / "out"
    out.mkdir()
    earlier = {"note": "a finished result"}
    (out / "result.json").write_text(json.dumps(earlier))
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    err_path = tmp_path / "stderr.txt"
    with open(err_path, "w") as err:
        proc = subprocess.Popen(
            [sys.executable, "-m", "tactile_nlp.cli", "track", "problems/square.yaml",
             "--out", str(out), "--realtime"], stdout=subprocess.DEVNULL, stderr=err, env=env,
            cwd=ROOT)
        deadline = time.time() + 120
        while "track: knot" not in err_path.read_text() and proc.poll() is None:
            assert time.time() < deadline, "the replay never started"
            time.sleep(0.05)
        proc.send_signal(signal.SIGINT)
        code = proc.wait(timeout=60)
    text = err_path.read_text()
    assert code == 130, text
    assert "Traceback" not in text
    assert json.loads((out / "result.json").read_text()) == earlier
    assert sorted(p.name for p in out.iterdir()) == ["result.json"]


def test_a_time_unit_that_makes_an_absurd_sample_rate_is_warned():
    """A log stamped in seconds (0.004 s a sample) read with time_unit_s 0.004: 16 us a
    sample; the same log with 1, or sample numbers with 0.004, are fine."""
    import numpy as np

    from tactile_nlp.online.track_check import time_unit_warning

    seconds = 0.004 * np.arange(100)
    text = time_unit_warning(seconds, 0.004)
    assert "0.004 a sample, times time_unit_s 0.004 s = 1.6e-05 s a sample" in text
    assert "6.25e+04 Hz" in text
    assert time_unit_warning(seconds, 1.0) is None
    assert time_unit_warning(np.arange(100.0), 0.004) is None
    assert "3.6e+03 s a sample" in time_unit_warning(np.arange(100.0), 3600.0)


def test_source_without_follow_is_an_error(square_yaml: Path, tmp_path: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    """--source names the log to follow: without --follow it would be ignored (a replay of
    data.log, exit 0), so it is refused before anything runs."""
    out = tmp_path / "o"
    code = main(["track", str(square_yaml), "--out", str(out), "--source", "nope.csv"])
    assert code == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert "--source nope.csv" in err and "needs --follow" in err
    assert not out.exists()


# the tiny square (TINY's steps of 1 mm, 6 control points) longer, with a 20-row gap after
# the start-up: the start-up ends at knot 68, the gap cuts interval 69 (rows 690-700)
GAP_LOG = ["data.simulate.steps=900", "estimation.subsample=10",
           "estimation.control_points=6", "data.simulate.step_mm=1.0",
           "data.simulate.gaps=[[700,720]]", "online.window_knots=10"]


def test_a_track_that_turns_across_a_gap_exits_3_with_the_reason(square_yaml, tmp_path,
                                                                   monkeypatch, capsys):
    """The batch's gap check on the track: the log's own track is plausible (exit 0, no
    false alarm); the same track with its poses after the gap turned a quarter turn (c
    |dtheta| about 60 mm where the probe travels 30 mm across the gap) exits 3 naming the
    gap's rows, the failure in result.json, no success. Before, the track said nothing
    (exit 0)."""
    from tactile_nlp.online.tracker import Tracker

    out = tmp_path / "good"
    assert main(["track", str(square_yaml), "--out", str(out), "--no-plots",
                 *_sets(GAP_LOG)]) == EXIT_OK
    good = json.loads((out / "result.json").read_text())
    assert good["success"] and good["plausibility"]["problems"] == []
    assert good["plausibility"]["gap_worst"]["rows"] == [690, 700]
    assert good["online"]["drift"]["ok"] and good["online"]["drift"]["checked"]
    capsys.readouterr()
    real = Tracker.knot_poses

    def turned(self):  # the poses after the gap turned by a quarter turn
        q = real(self)
        q[70:, 2] += np.pi / 2
        return q

    monkeypatch.setattr(Tracker, "knot_poses", turned)
    out = tmp_path / "turned"
    code = main(["track", str(square_yaml), "--out", str(out), "--no-plots", *_sets(GAP_LOG)])
    err = capsys.readouterr().err
    assert code == EXIT_NOT_CONVERGED
    last = err.strip().splitlines()[-1]
    assert last.startswith("exit 3: implausible track: across the gap between log rows 690 "
                           "and 700 (knots 69 and 70")
    res = json.loads((out / "result.json").read_text())
    assert not res["success"] and res["failure"].startswith("implausible track: across the gap")
    assert res["plausibility"]["codes"] == ["gap"]
    # a quarter turn away from the batch of the same log: the drift check says so too
    d = res["online"]["drift"]
    assert "; drifting track: its turn departs from the batch solve of the same log" in \
        res["failure"] and not d["ok"] and 85.0 < d["theta_max_deg"] < 95.0
    assert d["worst_knot"] >= 70


def test_a_mode_p_track_with_soft_motion_gets_the_soft_motion_check(
        square_yaml, tiny_overrides, tmp_path, monkeypatch, capsys):
    """A real hexagon push in mode P: `solve` exits 3 on the soft-motion check, `track`
    exited 0 at 14.7 deg RMS against the Vicon without a word: the tracker did not make the
    check. The tiny square's own track passes it; the same track held at its first turn
    (the object never turns where the pushing model turns it about two revolutions) fails it
    and says so as a warning, on stderr and in result.json, without refusing the track (on
    real pushes it also flags a track 1.3 mm / 1.3 deg off the Vicon)."""
    from tactile_nlp.online.tracker import Tracker

    log, truth, _ = load_data(load_problem(square_yaml, tiny_overrides))
    sets = _sets(tiny_overrides + ["estimation.mode=P", "estimation.motion=soft",
                                   "estimation.initial_guess.pose="
                                   f"{[float(v) for v in truth.poses[0]]}"])
    out = tmp_path / "p"
    assert main(["track", str(square_yaml), "--out", str(out), "--no-plots", *sets]) == EXIT_OK
    res = json.loads((out / "result.json").read_text())
    assert res["success"] and res["plausibility"]["motion_excess_rad"] < 0.1
    assert "soft-motion" not in capsys.readouterr().err
    real = Tracker.knot_poses

    def unturned(self):  # the poses without their turn
        q = real(self)
        q[:, 2] = q[0, 2]
        return q

    monkeypatch.setattr(Tracker, "knot_poses", unturned)
    out = tmp_path / "t"
    assert main(["track", str(square_yaml), "--out", str(out), "--no-plots", *sets]) == EXIT_OK
    err = capsys.readouterr().err
    assert "WARNING: the track fails the soft-motion check `solve` refuses an estimate on: " \
        "by knot " in err
    res = json.loads((out / "result.json").read_text())
    assert res["success"] and res["plausibility"]["motion_excess_rad"] > 0.1
    assert "motion" not in res["plausibility"]["codes"]
    assert any(w.startswith("the track fails the soft-motion check") for w in res["warnings"])


def test_track_says_the_settings_a_physics_profile_gave_or_that_differ(
        square_yaml, tiny_overrides, tmp_path, capsys):
    """The tracker reads the problem as solve does: a profile's calibrated_with that the
    problem file overrides (problems/square.yaml gives every key) is said, as solve says it."""
    from tactile_nlp.config.physics_profile import PhysicsProfile, save_profile

    prof = tmp_path / "prof.yaml"
    save_profile(PhysicsProfile(1.0, 0.25, 0.0, extra={"calibrated_with": {
        "estimation.weights.G": 10.0}}), prof)
    main(["track", str(square_yaml), "--out", str(tmp_path / "t"), "--no-plots",
          *_sets(tiny_overrides + ["online.window_knots=10",
                                   f"estimation.physics.profile={prof}"])])
    err = capsys.readouterr().err
    said = ("the physics profile was calibrated with estimation.weights.G 10.0; this problem "
            "sets estimation.weights.G 0.5")
    assert f"WARNING: {said}" in err
    # and kept in result.json, as solve keeps it
    warnings = json.loads((tmp_path / "t" / "result.json").read_text())["warnings"]
    assert warnings[0].startswith(said)


def test_a_replay_says_the_data_checks_warnings_and_the_glitch_rows_it_keeps(
        square_yaml, tiny_overrides) -> None:
    """The batch's data warnings on the replayed log, and the glitching rows the batch reads
    as without contact but the tracker keeps (a user sees what the tracker was fed)."""
    from dataclasses import replace

    from tactile_nlp.online.track_check import replay_data_warnings

    problem = load_problem(square_yaml, tiny_overrides)
    log, _, _ = load_data(problem)
    assert replay_data_warnings(problem, log) == []  # the simulated log: nothing to say
    normal = log.normal.copy()
    normal[146] *= -1  # one row's normal flipped: a one-row spike
    said = replay_data_warnings(problem, replace(log, normal=normal))
    assert any(w.startswith("data: the normal points away from the probe") for w in said), said
    (glitch,) = [w for w in said if "glitching normal" in w]
    assert "1 row with" in glitch and "(sample 146, counted from 0" in glitch
    assert "the tracker keeps them" in glitch


def test_a_missed_delay_target_is_said() -> None:
    from tactile_nlp.commands.track import _target_text

    assert _target_text(29.7) == " (above the 20 ms target)"
    assert _target_text(8.1) == ""


def test_contacts_from_the_probe_are_said_to_be_read_as_logged(square_yaml) -> None:
    from tactile_nlp.online.track_check import contacts_note

    assert contacts_note(load_problem(square_yaml)) is None
    probe = load_problem(square_yaml, ["estimation.mode=P", "estimation.contacts=probe"])
    assert "the tracker reads the log's contacts" in contacts_note(probe)


def test_a_mode_p_import_is_tracked_with_its_pose_errors_band_and_notes(tmp_path, capsys,
                                                                       monkeypatch):
    """`track` on an import (mode P, the outline known): the result line gives the pose
    RMSE against the log's true poses (G alone says nothing of the poses there), the figure
    is given the pose band track.csv has, and what the run said as a note on stderr (here:
    contacts from the probe read as logged) is in result.json's notes too."""
    from mit_synthetic import build_push

    from tactile_nlp.output import track_figures

    push = build_push(tmp_path)
    assert main(["import", "mit-push", str(push.h5), "--out", str(tmp_path / "i")]) == 0
    capsys.readouterr()
    drawn: list = []  # what the figure is given (tests/output draws it)
    monkeypatch.setattr(track_figures, "plot_track",
                        lambda path, instants, *a, **k: drawn.append(instants) or path)
    code = main(["track", str(tmp_path / "i" / "problem.yaml"), "--out", str(tmp_path / "t"),
                 "--set", "estimation.contacts=probe"])
    err = capsys.readouterr().err
    assert code == EXIT_OK, err
    res = json.loads((tmp_path / "t" / "result.json").read_text())
    m = res["metrics"]
    said = (f"pose RMSE {m['translation_rmse_mm']:.2f} mm / {m['rotation_rmse_deg']:.2f} deg "
            "against the log's true poses")
    assert said in err
    (note,) = [n for n in res["notes"] if "the tracker reads the log's contacts" in n]
    assert f"note: {note}" in err
    with open(tmp_path / "t" / "track.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    banded = [r for r in rows if r["x_sd"]]
    assert banded and not any(r["s0_sd"] for r in rows)  # mode P: the pose band only
    (instants,) = drawn
    with_band = [i for i in instants if i.pose_sd is not None]
    assert len(with_band) == len(banded)
    np.testing.assert_allclose(with_band[-1].pose_sd,
                               [float(banded[-1][k]) for k in ("x_sd", "y_sd", "theta_sd")])


def test_a_track_into_a_solves_folder_leaves_none_of_the_solves_files(square_yaml,
                                                                       tiny_overrides,
                                                                       tmp_path):
    """One result in a folder: a track into a folder that holds a solve's result removes
    the solve's poses.csv and figures (the tool's own, unchanged), and a solve after it
    the track's files; the user's own file and the log stay."""
    out = tmp_path / "out"
    sets = [a for s in tiny_overrides for a in ("--set", s)]
    assert main(["solve", str(square_yaml), "--out", str(out), *sets]) == EXIT_OK
    assert (out / "poses.csv").is_file() and (out / "estimate.png").is_file()
    (out / "my_notes.txt").write_text("mine")
    code = main(["track", str(square_yaml), "--out", str(out), *sets,
                 "--set", "online.window_knots=10"])
    assert code in (EXIT_OK, EXIT_NOT_CONVERGED)
    names = {p.name for p in out.iterdir() if not p.name.startswith(".")}
    assert {"track.csv", "result.json", "my_notes.txt"} <= names
    assert not names & {"poses.csv", "estimate.png", "instants.png", "poses.png",
                        "initial_guess.png"}
    assert main(["solve", str(square_yaml), "--out", str(out), "--no-plots", *sets]) == EXIT_OK
    names = {p.name for p in out.iterdir() if not p.name.startswith(".")}
    assert "poses.csv" in names and "my_notes.txt" in names
    assert not names & {"track.csv", "track.png"}
