"""A rig calibration of the model error (tactile-nlp calibrate --model-error): the level is
sized against the calibration logs' reference poses; a held-out log solved with the profile
never reads its own truth."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import yaml

from tactile_nlp.config.physics_profile import ModelErrorLevel, PhysicsProfile, save_profile
from tactile_nlp.config.problem import load_problem
from tactile_nlp.data.contact_log import load_csv, save_csv
from tactile_nlp.estimate.pipeline import attach_uncertainty, estimate, load_data

SQUARE = [[-40, -40], [40, -40], [40, 40], [-40, 40]]


def _sim(folder: Path, name: str, angle: float, steps: int = 600) -> dict:
    return {
        "name": name, "object": {"polygon": SQUARE, "pressure_c_scale": 1.25},
        "probe": {"radius": 5.0}, "friction": {"mu_s": 0.25, "mu_c": 0.4},
        "data": {"simulate": {"steps": steps, "step_mm": 0.25, "push_angle_deg": angle}},
        "estimation": {"mode": "P", "motion": "soft", "subsample": 30,
                       "weights": {"G": 10.0, "L": 1000.0},
                       "initial_guess": {"pose": [0.0, 0.0, 0.0]}},
    }


def logged_problem(folder: Path, name: str, angle: float, profile: str | None = None
                   ) -> Path:
    """A simulated push written as a CSV log (with its true_* columns) and a problem that
    reads it (the outline given, so the log has a reference)."""
    d = _sim(folder, name, angle)
    sim = folder / f"{name}_sim.yaml"
    sim.write_text(yaml.safe_dump(d), encoding="utf-8")
    log, _, _ = load_data(load_problem(sim))
    save_csv(log, folder / f"{name}.csv")
    d["data"] = {"log": f"{name}.csv"}
    if profile:
        d["estimation"]["physics"] = {"profile": profile}
    path = folder / f"{name}.yaml"
    path.write_text(yaml.safe_dump(d), encoding="utf-8")
    return path


def _solve(path: Path):  # noqa: ANN202
    problem = load_problem(path)
    log, truth, _ = load_data(problem)
    res = estimate(problem, log, truth)
    attach_uncertainty(res, problem)
    return res


def test_a_held_out_log_never_reads_its_own_truth(tmp_path: Path) -> None:
    """Moving the held-out log's reference poses changes none of its inputs and none of its
    bands (only its evaluation); the level widens the bands as the profile says."""
    level = ModelErrorLevel(scale=(2.0, 3.0, 4.0), floor=(0.2, 0.1, math.radians(0.2)), logs=3)
    save_profile(PhysicsProfile(physics=False, model_error=level), tmp_path / "rig.yaml")
    path = logged_problem(tmp_path, "held", 20.0, profile="rig.yaml")
    a = _solve(path)
    csv = tmp_path / "held.csv"
    log = load_csv(csv)
    moved = log.true_pose + np.r_[7.0, -4.0, 0.3]
    save_csv(replace(log, true_pose=moved), csv)
    b = _solve(path)
    assert np.array_equal(a.p, b.p)  # the NLP's data: the same inputs
    assert np.array_equal(a.poses, b.poses) and np.array_equal(a.shape, b.shape)
    assert np.array_equal(np.asarray(a.uncertainty.poses_std), np.asarray(b.uncertainty.poses_std))
    assert a.metrics["translation_rmse_mm"] != b.metrics["translation_rmse_mm"]  # truth read
    assert a.uncertainty.estimator.endswith("+ rig model error")
    assert a.uncertainty.method.endswith("+ rig model error")
    assert a.uncertainty.model_error["scale"] == {"x": 2.0, "y": 3.0, "theta": 4.0}
    # the same log without the level: its own robust bands, narrower by the level's form
    own = load_problem(path, ["estimation.uncertainty.model_error=none"])
    lg, truth, _ = load_data(own)
    c = estimate(own, lg, truth)
    attach_uncertainty(c, own)
    sa, sc = np.asarray(a.uncertainty.poses_std), np.asarray(c.uncertainty.poses_std)
    keep = sc > 0
    want = np.sqrt((np.array(level.scale) * sc) ** 2 + np.array(level.floor) ** 2)
    assert sa[keep] == pytest.approx(want[keep], rel=1e-9)
    assert np.all(sa[~keep] == 0) and c.uncertainty.model_error is None


@pytest.mark.slow
def test_calibrate_model_error_only_writes_a_level_a_solve_uses(tmp_path: Path) -> None:
    """The command end to end on simulated logs: the level in the profile, the reference's
    use said in it, its calibration coverage near the bands' own on a correct model."""
    from tactile_nlp.cli import main
    from tactile_nlp.config.physics_profile import load_profile

    paths = [logged_problem(tmp_path, f"cal{i}", a) for i, a in enumerate((5.0, 15.0, 30.0))]
    out = tmp_path / "rig.yaml"
    assert main(["calibrate", *map(str, paths), "--model-error-only", "--out", str(out)]) == 0
    prof = load_profile(out)
    assert not prof.physics and prof.model_error is not None
    assert not (tmp_path / "rig.png").exists()  # no physics, no figure of it
    assert "true_*" in prof.model_error.extra["reference"]
    assert prof.model_error.logs == 3
    cov = prof.model_error.extra["calibration_coverage_2sd"]
    assert all(0.8 <= cov[q] <= 1.0 for q in ("x", "y", "theta"))
    # a log without a reference cannot calibrate
    nolog = tmp_path / "no_ref.yaml"
    d = yaml.safe_load(paths[0].read_text())
    del d["object"]
    nolog.write_text(yaml.safe_dump(d))
    assert main(["calibrate", str(nolog), "--model-error-only", "--out",
                 str(tmp_path / "x.yaml")]) == 2


def test_calibration_logs_in_mode_ps_get_the_loose_outline_warning_of_solve(
        tmp_path: Path, square_yaml: Path, monkeypatch, capsys) -> None:
    """--model-error-only on mode-PS logs: each log's solve estimates its outline and gets
    `solve`'s loose-outline check; with its limit at 0 every posterior sd is loose, so each
    log's warning is on stderr and in the level's warnings (solve's key). The tiny square
    (600 steps of 1 mm), written three times as a logged problem."""
    from tactile_nlp.bench.short_logs import write_log_problem
    from tactile_nlp.cli import main
    from tactile_nlp.config.physics_profile import load_profile
    from tactile_nlp.estimate import loose_outline

    monkeypatch.setattr(loose_outline, "OUTLINE_SD_LIMIT_MM", 0.0)
    tiny = ["estimation.subsample=10", "estimation.control_points=6", "data.simulate.step_mm=1.0"]
    paths = [write_log_problem(square_yaml, 600, tmp_path / f"log{i}",
                               [*tiny, f"data.simulate.seed={i}"])[0] for i in range(3)]
    out = tmp_path / "rig.yaml"
    main(["calibrate", *map(str, paths), "--model-error-only", "--out", str(out)])
    err = capsys.readouterr().err
    said = load_profile(out).model_error.extra["warnings"]
    assert len(said) == 3 and all(w.startswith(loose_outline.REASON_START) for w in said)
    assert all(f"log{i}/problem.yaml" in w for i, w in enumerate(said))
    assert all(f"WARNING: {w}" in err.splitlines() for w in said)


def test_a_level_path_without_a_level_is_a_problem_error(tmp_path: Path) -> None:
    from tactile_nlp.config.problem import ProblemError

    save_profile(PhysicsProfile(c_scale=1.1, mu_c=0.3), tmp_path / "phys.yaml")
    d = _sim(tmp_path, "x", 10.0)
    d["estimation"]["uncertainty"] = {"model_error": "phys.yaml"}
    (tmp_path / "x.yaml").write_text(yaml.safe_dump(d))
    with pytest.raises(ProblemError, match=r"estimation.uncertainty.model_error.*no model_error"):
        load_problem(tmp_path / "x.yaml")
    d["estimation"]["uncertainty"] = {"model_error": "missing.yaml"}
    (tmp_path / "x.yaml").write_text(yaml.safe_dump(d))
    with pytest.raises(ProblemError, match=r"estimation.uncertainty.model_error.*not found"):
        load_problem(tmp_path / "x.yaml")


@pytest.mark.slow
def test_calibrate_with_the_physics_and_the_level(tmp_path: Path) -> None:
    """--model-error beside the physics: the logs solved with the physics just calibrated,
    both in the profile; a problem with the profile gets the physics and the level."""
    from tactile_nlp.cli import main
    from tactile_nlp.config.physics_profile import load_profile

    paths = []
    for i, a in enumerate((10.0, 25.0, 40.0)):
        d = _sim(tmp_path, f"p{i}", a, steps=900)
        d["estimation"]["probe_radius"] = 4.2
        d["estimation"]["friction_mu_c"] = 0.25
        (tmp_path / f"p{i}.yaml").write_text(yaml.safe_dump(d))
        paths.append(tmp_path / f"p{i}.yaml")
    out = tmp_path / "rig.yaml"
    assert main(["calibrate", *map(str, paths), "--model-error", "--no-cv",
                 "--reference-std", "0.1,0.1", "--out", str(out)]) == 0
    prof = load_profile(out)
    assert prof.physics and prof.model_error is not None
    assert prof.c_scale == pytest.approx(1.25, rel=0.05)
    assert prof.model_error.extra["reference_sd"]["x_mm"] == 0.1
    d = _sim(tmp_path, "held", 30.0)
    d["estimation"]["physics"] = {"profile": "rig.yaml"}
    (tmp_path / "held.yaml").write_text(yaml.safe_dump(d))
    from tactile_nlp.estimate.pipeline import rig_model_error

    prob = load_problem(tmp_path / "held.yaml")
    assert prob.estimation.physics.c == "known" and rig_model_error(prob)[0] is not None
    # the level records the solves it was sized on: the physics known, as a later solve
    # with the profile makes it, so that solve is not told it differs
    sized = prof.model_error.sized_with
    assert sized["estimation.physics.c"] == "known"
    assert sized["estimation.physics.probe_offset"] == "known"
    assert sized.differences(prob) == []


def test_the_model_error_is_sized_on_logs_shifted_as_the_profile_says(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """calibrate --model-error --probe-shift: the offset written is sized for shifted logs,
    so the level's solves shift each log as a later push's import does (not the raw log)."""
    from types import SimpleNamespace

    import tactile_nlp.estimate.calibrate as cal
    import tactile_nlp.estimate.rig_calibration as rc
    from tactile_nlp.cli import main
    from tactile_nlp.estimate.outcome import PipelineError

    path = logged_problem(tmp_path, "ref", 20.0)
    raw = load_data(load_problem(path))[0]
    seen = []

    def stop(problem, log, truth):  # noqa: ANN001, ANN202
        seen.append((log, problem.estimation.physics.probe_offset_mm))
        raise PipelineError("stop here")

    monkeypatch.setattr(rc, "estimate", stop)
    with pytest.raises(PipelineError):
        rc.reference_errors(load_problem(path), (0.9, -0.2))
    assert np.allclose(seen[-1][0].probe - raw.probe, [0.9, -0.2])
    assert np.allclose(seen[-1][0].contact - raw.contact, [0.9, -0.2])
    # through the CLI: the profile's shift reaches the level's solves, with its offset
    prof = PhysicsProfile(1.1, 0.3, 0.7, extra={"rig": {"probe_shift_mm": [0.9, -0.2]}})
    monkeypatch.setattr(cal, "calibrate", lambda *a, **k: (
        prof, SimpleNamespace(success=True, status="Solve_Succeeded"), []))
    out = tmp_path / "p.yaml"
    assert main(["calibrate", str(path), "--out", str(out), "--no-cv", "--probe-shift",
                 "--model-error"]) == 2  # the stand-in solve's error
    log, offset = seen[-1]
    assert np.allclose(log.probe - raw.probe, [0.9, -0.2]) and offset == 0.7
    # --model-error-only: no physics, no shift (the logs as they are)
    assert main(["calibrate", str(path), "--out", str(out), "--model-error-only"]) == 2
    assert np.array_equal(seen[-1][0].probe, raw.probe)


def test_both_calibrations_refuse_a_log_without_a_reference_alike(tmp_path: Path) -> None:
    """calibrate and calibrate --model-error load their logs with one loader: a log without
    true_* columns is refused by both with the same sentence, naming the problem file."""
    from dataclasses import replace as dc_replace

    from tactile_nlp.estimate.calibrate import log_nlp
    from tactile_nlp.estimate.outcome import PipelineError
    from tactile_nlp.estimate.rig_calibration import reference_errors

    d = _sim(tmp_path, "bare", 0.0, steps=60)
    sim = tmp_path / "bare_sim.yaml"
    sim.write_text(yaml.safe_dump(d), encoding="utf-8")
    log, _, _ = load_data(load_problem(sim))
    save_csv(dc_replace(log, true_pose=None), tmp_path / "bare.csv")
    d["data"] = {"log": "bare.csv"}
    path = tmp_path / "bare.yaml"
    path.write_text(yaml.safe_dump(d), encoding="utf-8")
    problem = load_problem(path)
    said = []
    for call, what in ((log_nlp, "calibrate (mode P)"),
                       (reference_errors, "a model-error calibration")):
        with pytest.raises(PipelineError) as e:
            call(problem)
        text = str(e.value)
        assert text.startswith(f"{path}: {what}")
        said.append(text.split(" needs ")[1])
    assert said[0] == said[1] and "true_x, true_y, true_theta" in said[0]


def test_a_level_applied_to_a_solve_made_otherwise_is_said(tmp_path: Path) -> None:
    """A level records the settings of the solves it was sized on; a solve made otherwise
    (here hard motion for a level sized on soft) gets a warning naming the setting and the
    record in result.json; the same level on a solve made alike says nothing."""
    from tactile_nlp.config.solve_settings import LEVEL_KEYS, SolveSettings
    from tactile_nlp.estimate.rig_calibration import ReferenceErrors, size_model_error

    path = logged_problem(tmp_path, "held", 20.0)
    problem = load_problem(path)
    rng = np.random.default_rng(0)
    items = [ReferenceErrors(f"log{i}", rng.normal(0, 0.3, (40, 3)), np.full((40, 3), 0.01),
                             True, SolveSettings.of(problem, LEVEL_KEYS)) for i in range(3)]
    level = size_model_error(items)
    assert level.sized_with == SolveSettings.of(problem, LEVEL_KEYS)
    assert level.sized_with["estimation.motion"] == "soft"
    hard = SolveSettings({**level.sized_with, "estimation.motion": "hard"})
    save_profile(PhysicsProfile(physics=False, model_error=level), tmp_path / "same.yaml")
    save_profile(PhysicsProfile(physics=False, model_error=replace(level, sized_with=hard)),
                 tmp_path / "other.yaml")
    log, truth, _ = load_data(problem)
    res = estimate(problem, log, truth)
    warned = []
    for name in ("same", "other"):
        p = load_problem(path, [f"estimation.uncertainty.model_error={name}.yaml"])
        r = replace(res, warnings=list(res.warnings))
        attach_uncertainty(r, p)
        warned.append([w for w in r.warnings if "sized on solves made otherwise" in w])
        assert r.uncertainty.model_error is not None
    assert warned[0] == [] and len(warned[1]) == 1
    assert "estimation.motion: soft (the level: hard)" in warned[1][0]
    assert r.uncertainty.model_error["configuration_differs"] == [
        "estimation.motion: soft (the level: hard)"]


def test_a_log_whose_poses_the_motion_fixes_is_sized(tmp_path: Path) -> None:
    """Mode P with hard motion from a known first pose leaves no free direction: the
    covariance is the propagated motion noise alone (it crashed on an empty score matrix)."""
    from tactile_nlp.estimate.rig_calibration import reference_errors

    path = logged_problem(tmp_path, "fixed", 10.0)
    problem = load_problem(path, ["estimation.motion=hard", "estimation.physics.c=known",
                                   "estimation.physics.mu_c=known"])
    item = reference_errors(problem)
    assert item.errors.shape == item.variances.shape and len(item.errors) > 5
    assert np.all(np.isfinite(item.variances)) and np.all(item.variances >= 0.0)


def test_calibrate_refuses_a_log_solved_with_a_profile(tmp_path: Path) -> None:
    """A log whose problem already applies a profile carries its offset and shift:
    calibrating the physics on it would count them twice (exit 2, naming the file)."""
    from tactile_nlp.estimate.calibrate import calibrate
    from tactile_nlp.estimate.outcome import PipelineError

    rig = tmp_path / "rig.yaml"
    save_profile(PhysicsProfile(c_scale=1.0, mu_c=0.3, probe_offset_mm=0.5), rig)
    plain = logged_problem(tmp_path, "plain", 5.0)
    used = logged_problem(tmp_path, "used", 15.0, profile=str(rig))
    with pytest.raises(PipelineError, match=r"used.yaml: estimation.physics.profile"):
        calibrate([plain, used], cv=False)


def _items(n_ok: int, n_failed: int, seed: int = 0) -> list:
    """Calibration solves: ``n_ok`` that passed their checks (errors 0.3 mm / 0.3 mm / 0.3
    deg-ish about bands of 0.1), ``n_failed`` that did not, 20 times further off."""
    from tactile_nlp.estimate.rig_calibration import ReferenceErrors

    rng = np.random.default_rng(seed)
    ok = [ReferenceErrors(f"ok{i}.yaml", rng.normal(0, [0.3, 0.3, 0.005], (60, 3)),
                          np.full((60, 3), 0.01), True) for i in range(n_ok)]
    bad = [ReferenceErrors(f"bad{i}.yaml", rng.normal(0, [6.0, 6.0, 0.1], (60, 3)),
                           np.full((60, 3), 0.01), False,
                           failure="IPOPT: Maximum_Iterations_Exceeded") for i in range(n_failed)]
    return ok + bad


def test_a_level_is_sized_with_its_failed_solves_left_out() -> None:
    """A failed solve (exit 3) is left out of the level and named with its reason: the
    level equals the one of the solves that passed alone, and is far narrower than the one
    that counts the failed solve; fewer than three solves left: no level (TooFewSolves)."""
    from tactile_nlp.estimate.rig_calibration import TooFewSolves, size_model_error

    items = _items(4, 1)
    level = size_model_error(items)
    alone = size_model_error(items[:4])
    assert level.logs == 4 and level.floor == alone.floor and level.scale == alone.scale
    assert level.extra["left_out"] == [{"log": "bad0.yaml",
                                        "why": "IPOPT: Maximum_Iterations_Exceeded"}]
    assert level.extra["calibration_logs"] == [f"ok{i}.yaml" for i in range(4)]
    counted = size_model_error(items, include_failed=True)
    assert counted.logs == 5 and counted.floor[0] > 3 * level.floor[0]
    assert counted.extra["includes_failed_solves"] == 1
    with pytest.raises(TooFewSolves, match=r"2 of 4 calibration solves passed.*bad0.yaml: "
                       r"IPOPT: Maximum_Iterations_Exceeded"):
        size_model_error(_items(2, 2))


def test_calibrate_exits_3_where_too_few_solves_pass(tmp_path: Path,
                                                     monkeypatch: pytest.MonkeyPatch,
                                                     capsys: pytest.CaptureFixture) -> None:
    """calibrate --model-error-only: each failed solve said as left out with its reason;
    where fewer than three pass, exit 3 and no profile (it would hold nothing); where
    enough pass, exit 0 with the level of those only."""
    import tactile_nlp.estimate.rig_calibration as rc
    from tactile_nlp.cli import main
    from tactile_nlp.config.physics_profile import load_profile

    paths = []
    for i in range(5):
        paths.append(tmp_path / f"log{i}.yaml")
        paths[-1].write_text("x")
    for n_ok, code in ((2, 3), (4, 0)):
        items = iter(_items(n_ok, 5 - n_ok, seed=n_ok))
        monkeypatch.setattr(rc, "load_problem", lambda p, o: p)
        monkeypatch.setattr(rc, "reference_errors", lambda p, s, it=items: next(it))
        out = tmp_path / f"rig{n_ok}.yaml"
        assert main(["calibrate", *map(str, paths), "--model-error-only", "--out",
                     str(out)]) == code
        err = capsys.readouterr().err
        assert err.count("left out, its solve failed its checks: IPOPT: Maximum_") == 5 - n_ok
        if code == 3:
            assert not out.exists() and "fewer than 3: no level sized" in err
        else:
            level = load_profile(out).model_error
            assert level.logs == 4 and len(level.extra["left_out"]) == 1
            assert "the level's sd from the spread between logs" in err
