"""Checks of a log against the model: contradictions are errors naming rows, doubts warnings."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from tactile_nlp.cli import main
from tactile_nlp.commands.common import EXIT_BAD_INPUT
from tactile_nlp.data.contact_log import ContactLog, save_csv
from tactile_nlp.estimate.data_checks import DataError, check_log, enforce

ROOT = Path(__file__).resolve().parents[2]


def _square_log(n: int = 200, radius: float = 5.0) -> ContactLog:
    """A probe sliding round a fixed 100 mm square's lower edge and pushing slightly in."""
    x = np.linspace(-40.0, 40.0, n)
    contact = np.column_stack([x, np.full(n, -50.0)])
    normal = np.tile([0.0, -1.0], (n, 1))
    probe = contact + radius * normal
    probe[:, 1] += np.linspace(0.0, 0.1, n)  # 0.1 mm into the object: it is pushed
    return ContactLog(t=np.arange(n, dtype=float), probe=probe, contact=contact, normal=normal)


def _levels(log: ContactLog, radius: float = 5.0) -> list[tuple[str, str]]:
    return [(f.level, f.message) for f in check_log(log, radius)]


def test_a_consistent_log_has_no_findings():
    assert _levels(_square_log()) == []


def test_flipped_normals_are_an_error_naming_rows():
    log = _square_log()
    found = _levels(replace(log, normal=-log.normal))
    assert found[0][0] == "error" and "rows 0, 1, 2, 3, 4 and 195 more" in found[0][1]
    with pytest.raises(DataError, match=r"src\.csv: the normals point from the probe"):
        enforce(check_log(replace(log, normal=-log.normal), 5.0), "src.csv")


def test_a_few_flipped_normals_are_a_warning():
    log = _square_log()
    normal = log.normal.copy()
    normal[[10, 20]] *= -1
    (level, msg), = _levels(replace(log, normal=normal))
    assert level == "warning" and "2 of 200 rows (rows 10, 20)" in msg


def test_contacts_far_from_the_probe_are_an_error():
    log = _square_log(radius=50.0)
    (level, msg), = _levels(log, radius=5.0)
    assert level == "error" and "49.9 mm from the probe centre" in msg and "radius is 5 mm" in msg


def test_a_log_in_metres_is_an_error_that_says_so():
    log = _square_log()
    wide = np.array([3.0, 1.0])  # 240 mm of lower edge: 0.24 "mm" in metres
    log = replace(log, contact=log.contact * wide, probe=log.probe + log.contact * (wide - 1))
    metres = replace(log, probe=log.probe / 1000.0, contact=log.contact / 1000.0)
    found = _levels(metres)
    assert found[0][0] == "error" and "in metres?" in found[0][1]
    assert "span 0.24 mm" in found[0][1] and "radius is 5 mm" in found[0][1]
    assert not any("in metres?" in m for _, m in _levels(log))  # the same log in mm: fine


def test_a_short_push_in_metres_that_does_not_vary_says_metres():
    """A push of under 100 mm logged in metres spans under 0.1 "mm": the contacts do not
    vary and the probe does not move, and both errors ask whether it is in metres."""
    log = _square_log()  # 80 mm of edge: 0.08 "mm" in metres
    metres = replace(log, probe=log.probe / 1000.0, contact=log.contact / 1000.0)
    found = _levels(metres)
    assert [lv for lv, _ in found[:2]] == ["error", "error"]
    assert "contacts do not vary" in found[0][1] and "probe does not move" in found[1][1]
    assert all("are the positions in metres?" in m for _, m in found[:2])
    assert "probe radius is 5 mm" in found[0][1]
    # rows truly identical (no motion at all): no metres hint
    same = replace(log, contact=np.tile(log.contact[0], (200, 1)),
                   probe=np.tile(log.probe[0], (200, 1)))
    assert not any("metres" in m for _, m in _levels(same))


def test_a_calibration_offset_is_a_warning_with_its_size():
    (level, msg), = _levels(_square_log(radius=6.6), radius=5.0)
    assert level == "warning" and "+1.55 mm" in msg  # 1.6 less half the push


def test_identical_rows_and_a_still_probe_are_errors():
    log = _square_log()
    same = replace(log, contact=np.tile(log.contact[0], (200, 1)),
                   probe=np.tile(log.probe[0], (200, 1)))
    found = _levels(same)
    assert [lv for lv, _ in found] == ["error", "error"]
    assert "contacts do not vary" in found[0][1] and "probe does not move" in found[1][1]


def test_a_probe_that_never_pushes_is_a_warning():
    log = _square_log()
    probe = log.contact + 5.0 * log.normal  # slides along, never into the object
    (level, msg), = _levels(replace(log, probe=probe))
    assert level == "warning" and "never pushes" in msg


def test_an_object_that_never_moves_under_pushes_is_a_warning():
    log = replace(_square_log(), true_pose=np.zeros((200, 3)))
    (level, msg), = _levels(log)
    assert level == "warning" and "true pose never changes" in msg


def test_solve_refuses_flipped_normals_with_exit_2_and_writes_nothing(tmp_path, capsys):
    log = _square_log()
    save_csv(replace(log, normal=-log.normal), tmp_path / "flipped.csv")
    (tmp_path / "p.yaml").write_text("data: {log: flipped.csv}\nestimation: {subsample: 5}\n")
    out = tmp_path / "out"
    assert main(["solve", str(tmp_path / "p.yaml"), "--out", str(out)]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    # the log is what is wrong: named, as its problem's data.log
    assert f"{tmp_path / 'flipped.csv'} (data.log of {tmp_path / 'p.yaml'}): the normals point " \
        "from the probe into the object" in err
    assert "Traceback" not in err and not (out / "result.json").exists()


def test_solve_keeps_a_warning_in_the_result(tmp_path):
    from tactile_nlp.config.problem import load_problem
    from tactile_nlp.estimate.pipeline import estimate, load_data

    problem = load_problem(ROOT / "problems" / "square.yaml", [
        "data.simulate.steps=1500", "data.simulate.step_mm=0.4", "estimation.subsample=10",
        "probe.radius=5.0", "estimation.probe_radius=6.6"])
    log, truth, _ = load_data(problem)
    result = estimate(problem, log, truth)
    assert any(w.startswith("data: the contacts sit -1.60 mm") for w in result.warnings)
    from tactile_nlp.estimate.pipeline import summary

    assert json.loads(json.dumps(summary(problem, result, 1.0)))["warnings"][0].startswith(
        "data: ")


# --------------------------------------------------------------------------------------------
# The cases through the command line: exit 2 before the solve, nothing replaced
# --------------------------------------------------------------------------------------------


def _earlier_result(out: Path) -> bytes:
    out.mkdir(parents=True, exist_ok=True)
    (out / "result.json").write_text('{"status": "Solve_Succeeded", "G_mm": 0.04}')
    return (out / "result.json").read_bytes()


def _solve_log(tmp_path: Path, log: ContactLog, mode: str = "PS", subsample: int = 5,
               radius: float = 5.0, guess: str = "") -> tuple[int, str, Path]:
    import contextlib
    import io

    save_csv(log, tmp_path / "log.csv")
    # mode P holds the outline the file gives (the 100 mm square the logs here touch)
    known = "object: {polygon: [[-50, -50], [50, -50], [50, 50], [-50, 50]]}\n"
    (tmp_path / "p.yaml").write_text((known if mode == "P" else "")
                                     + f"probe: {{radius: {radius}}}\ndata: {{log: log.csv}}\n"
                                     f"estimation: {{mode: {mode}, subsample: {subsample}, "
                                     f"solver: {{max_iter: 40}}{guess}}}\n")
    out = tmp_path / "out"
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        code = main(["solve", str(tmp_path / "p.yaml"), "--out", str(out), "--no-plots"])
    return code, err.getvalue(), out


@pytest.mark.parametrize("case", ["flipped normals", "contacts 50 mm from a 5 mm probe",
                                  "one face of an object that never moves",
                                  "all rows identical", "a believed radius 100 times too big"])
def test_data_that_contradict_the_model_exit_2_and_replace_nothing(case, tmp_path):
    log = _square_log()  # a probe sliding along one face of a fixed square
    if case == "flipped normals":
        log, why = replace(log, normal=-log.normal), "normals point from the probe into"
    elif case == "contacts 50 mm from a 5 mm probe":
        log, why = _square_log(radius=50.0), "49.9 mm from the probe centre"
    elif case == "one face of an object that never moves":
        log = replace(log, true_pose=np.zeros((len(log), 3)))
        why = "the normals cover only 0.0 deg of directions"
    elif case == "all rows identical":
        log = replace(log, contact=np.tile(log.contact[0], (200, 1)),
                      probe=np.tile(log.probe[0], (200, 1)))
        why = "contacts do not vary"
    else:
        why = "but the probe radius is 500 mm"
    before = _earlier_result(tmp_path / "out")
    code, err, out = _solve_log(tmp_path, log, radius=500.0 if "believed" in case else 5.0)
    assert code == EXIT_BAD_INPUT, err
    assert why in err and "Traceback" not in err
    assert (out / "result.json").read_bytes() == before and sorted(out.iterdir()) == [
        out / "result.json"]


def test_one_face_is_fine_where_the_shape_is_known(tmp_path, square):
    """The same one-face log in mode P (the square known): solved, the poses estimated."""
    log = replace(_square_log(), true_pose=np.zeros((200, 3)))
    code, err, out = _solve_log(tmp_path, log, mode="P")
    assert code in (0, 3), err
    assert json.loads((out / "result.json").read_text())["G_mm"] is not None


def test_logs_too_short_for_the_estimator_exit_2(tmp_path):
    """The issue: 2 or 3 rows gave a ValueError traceback. (The paper's guess, which finds
    the period and needs 20 knots: a partial log in mode PS would get the circle guess,
    which needs 2, and then fail the one-face check.)"""
    paper = ", initial_guess: {partial_logs: false}"
    for n in (2, 3, 19):
        code, err, _ = _solve_log(tmp_path, _square_log(n), subsample=1, guess=paper)
        assert code == EXIT_BAD_INPUT and "Traceback" not in err, err
        assert f"{n} rows in contact give {n} knots" in err and "needs at least 20" in err
    code, err, _ = _solve_log(tmp_path, _square_log(200), subsample=50, guess=paper)
    assert code == EXIT_BAD_INPUT and "use estimation.subsample <= 10" in err, err


def _partial_square(rows: int) -> ContactLog:
    """The simulated square's first ``rows`` rows (0.75 revolutions at 2,000), no truth."""
    from tactile_nlp.config.problem import load_problem
    from tactile_nlp.estimate.pipeline import simulate_problem

    problem = load_problem(ROOT / "problems" / "square.yaml", ["data.simulate.steps=2000"])
    log, _ = simulate_problem(problem)
    return replace(log.slice(0, rows), true_pose=None)


def test_a_partial_log_needs_20_knots_for_its_second_start():
    """The smallest partial log the estimator can judge: 20 knots (the paper's guess, the
    second start, needs them; from one start the estimate is no success). 19 knots are
    refused, 20 are not; mode P and another guess kind are not asked for them."""
    from tactile_nlp.config.problem import load_problem
    from tactile_nlp.estimate.data_checks import partial_knots_problem

    def why(rows: int, *sets: str) -> str | None:
        problem = load_problem(ROOT / "problems" / "square.yaml",
                               ["estimation.subsample=100", *sets])
        return partial_knots_problem(problem, _partial_square(rows))

    short = why(1900)  # rows 0, 100, ..., 1800: 19 knots, 0.7 revolutions
    assert short is not None and "1900 rows at estimation.subsample = 100 give 19 knots" in short
    assert "needs at least 20" in short and "use estimation.subsample <= 99" in short
    assert why(1901) is None  # 20 knots
    assert why(1900, "estimation.initial_guess.kind=truth") is None
    assert why(1900, "estimation.initial_guess.partial_logs=false") is None  # the period rule


def test_a_log_of_2_knots_is_refused_before_any_solve(tmp_path, monkeypatch):
    """The issue: a 30-row log at subsample 15 (2 knots) was solved three times (about 15 s)
    before its exit 3."""
    from tactile_nlp.estimate import pipeline

    monkeypatch.setattr(pipeline, "estimate", lambda *a, **k: pytest.fail("solved"))
    code, err, out = _solve_log(tmp_path, _partial_square(30), subsample=15)
    assert code == EXIT_BAD_INPUT and not out.exists(), err
    assert "30 rows at estimation.subsample = 15 give 2 knots, but the estimator needs at " \
           "least 20 (a log that turns less than a revolution is solved from two starts" in err


def test_a_guess_without_the_period_needs_two_knots_only(tmp_path, square):
    """Mode P with a first pose dead-reckons the known outline: no period to find, so a
    10-row push (an MIT push had 10 rows in contact) is solved, not refused for 20 knots."""
    log = replace(_square_log(10), true_pose=np.zeros((10, 3)))
    code, err, _ = _solve_log(tmp_path, log, mode="P", subsample=1,
                              guess=", initial_guess: {pose: [0.0, 0.0, 0.0]}")
    assert code in (0, 3) and "needs at least" not in err, err
    code, err, _ = _solve_log(tmp_path, log, mode="P", subsample=1,
                              guess=", initial_guess: {partial_logs: false}")
    assert code == EXIT_BAD_INPUT and "needs at least 20 knots" in err, err


@pytest.mark.parametrize(("overrides", "key", "why"), [
    (["data.simulate.steps=2"], "data.simulate.steps", "2 rows in contact give 1 knot"),
    (["estimation.subsample=5000"], "estimation.subsample", "use estimation.subsample <= 526"),
    (["data.simulate.gaps=[[0, 10000]]"], "data.simulate.steps", "1 row in contact"),
    (["data.simulate.steps=1000000", "estimation.subsample=5"], "estimation.subsample",
     "give 200000 knots; at most 100000"),
    (["data.simulate.steps=1000000", "estimation.subsample=1"], "estimation.subsample",
     "use estimation.subsample >= 10"),
])
def test_a_simulated_log_with_too_few_or_too_many_knots_is_refused_before_simulating(
        overrides, key, why, tmp_path, capsys, monkeypatch):
    """The issue: steps: 2 and subsample: 5000 gave tracebacks after the simulation; a probe
    that never touches (a gap over every step) exit 3 with G = 0.0; 1,000,000 steps at
    subsample 10 (100,000 knots) sat in the coarse stage for minutes."""
    from tactile_nlp.estimate import pipeline

    monkeypatch.setattr(pipeline, "load_data", lambda *a: pytest.fail("simulated first"))
    argv = ["solve", str(ROOT / "problems" / "square.yaml"), "--out", str(tmp_path / "o")]
    for o in overrides:
        argv += ["--set", o]
    assert main(argv) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert f"square.yaml: {key}: the simulated log: " in err and why in err, err


def test_a_log_too_short_to_solve_is_fine_to_simulate(tmp_path):
    from tactile_nlp.data.contact_log import load_csv

    argv = ["simulate", str(ROOT / "problems" / "square.yaml"), "--out", str(tmp_path),
            "--set", "data.simulate.steps=2"]
    assert main(argv) == 0
    assert len(load_csv(tmp_path / "contacts.csv")) == 2


def test_normal_coverage_and_knot_counts_by_hand():
    from tactile_nlp.estimate.data_checks import knot_count_problem, normal_coverage_deg

    ang = np.radians([0.0, 90.0, 180.0])
    assert normal_coverage_deg(np.column_stack([np.cos(ang), np.sin(ang)])) == pytest.approx(180)
    ang = np.radians([350.0, 10.0])  # across the +-180 cut: 20 degrees
    assert normal_coverage_deg(np.column_stack([np.cos(ang), np.sin(ang)])) == pytest.approx(20)
    assert normal_coverage_deg(np.tile([0.0, -1.0], (5, 1))) == 0.0
    assert knot_count_problem(10_000, 25, True) is None  # 400 knots
    assert "use estimation.subsample <= 526" in knot_count_problem(10_000, 5000, True)
    assert len(range(0, 10_000, 526)) == 20 and len(range(0, 10_000, 527)) == 19
    assert knot_count_problem(3, 1, False) is None  # 3 knots: enough without the paper guess
    assert "at least 2" in knot_count_problem(1, 1, False)
    assert "at most 100000" in knot_count_problem(2_000_001, 20, True)
    assert knot_count_problem(2_000_000, 20, True) is None


def test_a_few_directions_are_a_warning_a_full_turn_nothing(square_log):
    from tactile_nlp.config.problem import load_problem
    from tactile_nlp.estimate.data_checks import check_problem_log

    problem = load_problem(ROOT / "problems" / "square.yaml")
    log, _ = square_log(600)  # about 51 degrees of the outline
    found = [f for f in check_problem_log(problem, log) if "directions" in f.message]
    assert [f.level for f in found] == ["warning"] and "51 deg" in found[0].message
    log, _ = square_log(10000)  # four revolutions
    assert not [f for f in check_problem_log(problem, log) if "directions" in f.message]


def test_contacts_sideways_of_the_probe_are_an_error_or_a_warning():
    """The along-normal test cannot see a contact moved across the normal: the contact ->
    probe vector's sideways part is checked too (the whole log: error; a few rows:
    warning)."""
    log = _square_log()
    moved = replace(log, contact=log.contact + np.array([50.0, 0.0]))  # along the edge
    (level, msg), = _levels(moved)
    assert level == "error" and "50 mm sideways of the probe centre" in msg
    few = log.contact.copy()
    few[[7, 9]] += np.array([30.0, 0.0])
    (level, msg), = _levels(replace(log, contact=few))
    assert level == "warning" and "2 rows have a contact more than 10 mm sideways" in msg
    assert "rows 7, 9" in msg


def test_solve_refuses_contacts_sideways_of_the_probe_with_exit_2(tmp_path):
    log = _square_log()
    code, err, _ = _solve_log(tmp_path, replace(log, contact=log.contact + [50.0, 0.0]))
    assert code == EXIT_BAD_INPUT and "sideways of the probe centre" in err


def test_the_radius_offset_is_the_median_distance_along_the_normal_minus_the_radius():
    from tactile_nlp.estimate.data_checks import radius_doubt_mm, radius_offset_mm

    log = _square_log(radius=5.0)  # 5 mm from the probe centre, less 0-0.1 mm of push
    assert radius_offset_mm(log, 5.0) == pytest.approx(-0.05)  # the median push: 0.05 mm
    assert radius_offset_mm(log, 10.0) == pytest.approx(-5.05)  # a diameter given as radius
    assert radius_offset_mm(log, 0.0) == pytest.approx(4.95)
    assert radius_doubt_mm(10.0) == 1.0 and radius_doubt_mm(2.0) == 0.5
    lost = replace(log, in_contact=np.zeros(len(log), dtype=bool))
    assert radius_offset_mm(lost, 5.0) is None


def test_a_probe_radius_in_metres_gets_a_hint():
    """probe.radius 0.005 (metres) for a 5 mm probe: the contacts sit about 1000 radii out."""
    found = _levels(_square_log(), radius=0.005)
    # an error (exit 2): the solve would run on a radius 1000 times too small
    assert any(lv == "error" and "is probe.radius in metres?" in m and "probe.radius: 5" in m
               for lv, m in found)
    big = _levels(_square_log(radius=20.0), radius=0.02)  # 20 mm probe: an error, with the hint
    assert any(lv == "error" and "is probe.radius in metres?" in m for lv, m in big)
    plain = _levels(_square_log(), radius=4.0)  # a calibration offset: no such hint
    assert plain and not any("metres" in m for _, m in plain)


def test_a_first_pose_angle_in_degrees_gets_a_hint():
    from tactile_nlp.config.problem import load_problem
    from tactile_nlp.estimate.data_checks import check_problem_log

    square = ROOT / "problems" / "square.yaml"
    problem = load_problem(square, ["estimation.initial_guess.pose=[379.85,-24.44,160.34]"])
    found = check_problem_log(problem, _square_log())
    hint = [f for f in found if "initial_guess.pose" in f.message]
    assert hint and "is it in degrees?" in hint[0].message and "2.798 rad" in hint[0].message
    assert hint[0].level == "error"  # exit 2: a solve from 160 rad would run to exit 3
    # between one and two turns (an imported Vicon yaw plus its frame's offset can be): said
    turn = load_problem(square, ["estimation.initial_guess.pose=[379.85,-24.44,7.0]"])
    said = [f for f in check_problem_log(turn, _square_log()) if "initial_guess" in f.message]
    assert said and said[0].level == "warning" and "is it in degrees?" in said[0].message
    ok = load_problem(square, ["estimation.initial_guess.pose=[379.85,-24.44,2.8]"])
    assert not any("degrees" in f.message for f in check_problem_log(ok, _square_log()))


def test_mode_p_without_an_outline_is_refused_before_any_solve(tmp_path, capsys):
    """A log in mode P without object.polygon is refused by the data checks (exit 2), before
    the first stage starts (it had been refused only when the first solve was built)."""
    from tactile_nlp.cli import main
    from tactile_nlp.config.problem import load_problem
    from tactile_nlp.data.contact_log import save_csv
    from tactile_nlp.estimate.pipeline import load_data
    from tests.conftest import ROOT, TINY

    log, _, _ = load_data(load_problem(ROOT / "problems" / "square.yaml", TINY))
    save_csv(log, tmp_path / "c.csv")
    (tmp_path / "p.yaml").write_text("data: {log: c.csv}\nestimation: {mode: P}\n")
    assert main(["solve", str(tmp_path / "p.yaml"), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "P holds the object's outline fixed" in err and "stage 1" not in err


def test_noisy_probe_positions_are_said():
    """Probe noise a sizeable fraction of a step drives the motion model (it takes the
    displacement as exact): said with the noise and the step; a smooth probe not."""
    from tactile_nlp.estimate.data_checks import probe_jitter

    log = _square_log(400)  # 0.2 mm steps
    rng = np.random.default_rng(3)
    noisy = replace(log, probe=log.probe + rng.normal(0.0, 0.05, log.probe.shape))
    noise, step = probe_jitter(noisy.probe)
    assert noise == pytest.approx(0.05, rel=0.2) and step > 0.1
    said = [m for lv, m in _levels(noisy) if "probe positions are noisy" in m]
    assert len(said) == 1 and "about 0.05" in said[0] and "from sample to sample" in said[0]
    assert probe_jitter(log.probe)[0] < 1e-6
    assert not any("noisy" in m for _, m in _levels(log))
    quiet = replace(log, probe=log.probe + rng.normal(0.0, 0.005, log.probe.shape))
    assert not any("noisy" in m for _, m in _levels(quiet))  # 0.03 of a step


def test_a_force_logged_with_the_other_sign_is_an_error():
    """force_x, force_y are the object's force on the probe (from the object into the
    probe); one logged as the force on the object is refused before the solve, naming the
    columns (the force check would refuse every estimate of it, a right one too, at about
    170 deg, without naming the sign). Noise on a force near zero is not."""
    log = _square_log()
    push = 2.0 * log.normal  # the object pushes back on the probe, along its normal
    assert _levels(replace(log, force=push)) == []
    found = [m for lv, m in _levels(replace(log, force=-push)) if lv == "error"]
    assert len(found) == 1 and "force_x, force_y" in found[0] and "flip its sign" in found[0]
    with pytest.raises(DataError, match="points into the object"):
        enforce(check_log(replace(log, force=-push), 5.0), "src.csv")
    noise = np.random.default_rng(1).normal(0.0, 0.01, push.shape)  # no push: either way
    assert not any("force" in m for _, m in _levels(replace(log, force=noise)))
    few = np.full_like(push, np.nan)
    few[:5] = -push[:5]  # too few rows with a force to say
    assert not any("force" in m for _, m in _levels(replace(log, force=few)))


def test_a_flickering_contact_is_no_probe_noise(square_yaml):
    """The probe noise check reads consecutive rows only: a contact flag that drops half
    the rows at random leaves rows in contact whose steps are one, two or more samples
    long, which are no noise (an exact probe was said to be 0.16 mm noisy); noise on
    the probe is still said through the flicker."""
    from tactile_nlp.config.problem import load_problem
    from tactile_nlp.estimate.data_checks import check_problem_log, probe_jitter
    from tactile_nlp.estimate.pipeline import load_data

    problem = load_problem(square_yaml, ["data.simulate.steps=2500",
                                         "data.simulate.step_mm=0.4"])
    log, _, _ = load_data(problem)
    on = log.in_contact.copy()
    on[np.random.default_rng(0).random(len(on)) < 0.5] = False
    flicker = replace(log, in_contact=on)
    assert not any("noisy" in f.message for f in check_problem_log(problem, flicker))
    noisy = replace(flicker, probe=flicker.probe + np.random.default_rng(1).normal(
        0.0, 0.1, flicker.probe.shape))
    said = [f.message for f in check_problem_log(problem, noisy) if "noisy" in f.message]
    assert len(said) == 1 and "noisy: about 0.1" in said[0]
    assert probe_jitter(log.probe[[0, 2, 4, 6]], log.t[[0, 2, 4, 6]], 1.0) is None


def test_warnings_name_the_logs_rows_counted_from_0_past_rows_without_contact(tmp_path):
    """A warning names the log's data row (the sample, 0-based: the index result.json's
    time_line and docs/data.md use), not its index among the rows in contact, nor a count
    from 1. A log with rows 3-5 without contact and a flipped normal at data row 20 says
    "row 20" (it said "row 18": its index among the rows in contact, counted from 1)."""
    from tactile_nlp.config.problem import load_problem
    from tactile_nlp.data.contact_log import load_csv
    from tactile_nlp.estimate.data_checks import check_problem_log

    log = _square_log()
    normal = log.normal.copy()
    normal[20] *= -1
    on = np.ones(len(log), dtype=bool)
    on[3:6] = False
    save_csv(replace(log, normal=normal, in_contact=on), tmp_path / "log.csv")
    (tmp_path / "p.yaml").write_text(
        "object: {polygon: [[-50, -50], [50, -50], [50, 50], [-50, 50]]}\n"
        "probe: {radius: 5.0}\ndata: {log: log.csv}\nestimation: {mode: P}\n")
    read = load_csv(tmp_path / "log.csv")
    msgs = [f.message for f in check_problem_log(load_problem(tmp_path / "p.yaml"), read)]
    flipped = [m for m in msgs if "normal points away" in m]
    assert len(flipped) == 1 and "(row 20)" in flipped[0], msgs


def test_a_settings_error_names_the_problem_file_and_a_log_error_the_log():
    """A log in metres was named by its problem file ("metres.yaml: the contacts span
    0.175 mm ..."), not by the log that is wrong; a settings error stays the problem's."""
    from tactile_nlp.estimate.data_checks import DataError, Finding, enforce

    found = [Finding("error", "the contacts span 0.175 mm", of_log=True),
             Finding("error", "estimation.mode: P holds the object's outline fixed"),
             Finding("warning", "a warning", of_log=True)]
    with pytest.raises(DataError) as e:
        enforce(found, "metres.yaml", "bad/metres.csv")
    assert str(e.value) == ("bad/metres.csv (data.log of metres.yaml): the contacts span "
                            "0.175 mm; metres.yaml: estimation.mode: P holds the object's "
                            "outline fixed")
    with pytest.raises(DataError, match="^metres.yaml: the contacts span"):  # no log file
        enforce(found[:1], "metres.yaml")
    assert enforce(found[2:], "metres.yaml", "bad/metres.csv") == ["a warning"]
