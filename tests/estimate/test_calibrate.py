"""tactile-nlp calibrate: one joint NLP over several logs sharing c_scale, mu_c, the offset."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from tactile_nlp.cli import main
from tactile_nlp.config.physics_profile import (
    PhysicsProfile,
    ProfileError,
    load_profile,
    save_profile,
)
from tactile_nlp.config.problem import load_problem, problem_from_dict
from tactile_nlp.estimate.calibrate import calibrate, log_nlp

C_SCALE, MU, OFFSET = 1.25, 0.4, 0.8  # the simulated physics; the estimator believes 1, 0.25, 0
SHAPES = {
    "square": [[-40, -40], [40, -40], [40, 40], [-40, 40]],
    "wide": [[-55, -30], [55, -30], [55, 30], [-55, 30]],
    "pentagon": [[0, -45], [45, -12], [28, 40], [-28, 40], [-45, -12]],
}


def simulated_problem(folder: Path, name: str, polygon: list, angle: float) -> Path:
    d = {
        "name": name,
        "object": {"polygon": polygon, "pressure_c_scale": C_SCALE},
        "probe": {"radius": 5.0},
        "friction": {"mu_s": 0.25, "mu_c": MU},
        "data": {"simulate": {"steps": 900, "step_mm": 0.25, "push_angle_deg": angle}},
        "estimation": {
            "mode": "P", "motion": "soft", "subsample": 30,
            "weights": {"G": 10.0, "L": 1000.0},
            "probe_radius": 5.0 - OFFSET, "friction_mu_c": 0.25,
            "initial_guess": {"pose": [0.0, 0.0, 0.0]},
        },
    }
    path = folder / f"{name}.yaml"
    path.write_text(yaml.safe_dump(d), encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def problems(tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    folder = tmp_path_factory.mktemp("cal")
    return [simulated_problem(folder, n, v, a)
            for (n, v), a in zip(SHAPES.items(), (10.0, 25.0, 40.0))]


def test_calibrate_recovers_known_physics(problems: list[Path]) -> None:
    prof, full, folds = calibrate(problems, cv=False, probe_shift=True)
    assert full.success, full.status
    assert prof.c_scale == pytest.approx(C_SCALE, rel=0.05)
    assert prof.mu_c == pytest.approx(MU, abs=0.04)
    assert prof.probe_offset_mm == pytest.approx(OFFSET, abs=0.1)
    assert all(prof.sd[k] > 0 for k in ("c_scale", "mu_c", "probe_offset_mm"))
    # one log alone: each its own start; the joint NLP has all their poses
    n = sum(log_nlp(load_problem(p)).nlp.layout.n_x - 3 for p in problems) + 3
    assert len(full.x) == n
    assert full.at_bound == [] and prof.extra["solve"]["at_bound"] == []
    # the cone scale for contacts from the probe (no force logged here: the 1 deg floor);
    # no spread between pushes without the cross-validation
    assert prof.cone_scale_deg() == pytest.approx(1.0)
    assert prof.offset_spread_mm() is None
    # the rig's probe shift, sized at the logs' reference poses: none was simulated (three
    # logs, three push directions: just enough to size it)
    rig = prof.extra["rig"]
    assert "extrinsic" in rig["source"]
    assert np.allclose(rig.get("probe_shift_mm", [np.nan] * 2), 0.0, atol=0.1), rig
    # the offset is the one sized with the shift at the reference poses
    assert prof.probe_offset_mm == rig["offset_at_reference_mm"]
    assert math.isfinite(prof.extra["solve"]["probe_offset_nlp_mm"])


def test_the_offset_spread_between_pushes_from_the_folds() -> None:
    """For a shared offset that is the mean of the pushes' own, the leave-one-out folds'
    jackknife sd times sqrt(n) is the pushes' sample sd."""
    from tactile_nlp.estimate.calibrate import offset_spread

    own = np.array([0.1, 1.6, -0.4, 0.9, 0.3])
    folds = [{"probe_offset_mm": float(np.delete(own, k).mean())} for k in range(len(own))]
    assert offset_spread(folds) == pytest.approx(float(np.std(own, ddof=1)), rel=1e-12)
    assert math.isnan(offset_spread(folds[:2]))


def test_a_global_on_its_bound_is_named() -> None:
    """Within 1 % of the bounds' width from a bound counts as on it; an open side never."""
    from tactile_nlp.estimate.calibrate import GLOBALS, globals_at_bound

    assert GLOBALS == ("c_scale", "mu_c", "probe_offset_mm")
    lb, ub = np.array([0.5, 0.05, -3.0, -np.inf]), np.array([2.0, 1.0, 3.0, np.inf])
    assert globals_at_bound(np.array([1.2, 0.5, 0.0, 7.0]), lb, ub) == []
    assert globals_at_bound(np.array([0.51, 0.5, 0.0, 7.0]), lb, ub) == ["c_scale"]
    assert globals_at_bound(np.array([0.52, 0.995, 2.95, 7.0]), lb, ub) == [
        "mu_c", "probe_offset_mm"]


def test_profile_round_trips(tmp_path: Path) -> None:
    prof = PhysicsProfile(1.1, 0.3, 1.4, sd={"c_scale": 0.01}, logs=["a.yaml"],
                          extra={"cross_validation": {"kind": "leave one log out"}})
    save_profile(prof, tmp_path / "p.yaml", "a header")
    back = load_profile(tmp_path / "p.yaml")
    assert back == prof
    (tmp_path / "bad.yaml").write_text("profile: tactile-nlp physics profile\nversion: 1\n"
                                       "c_scale: -1\nmu_c: 0.2\nprobe_offset_mm: 0\n")
    with pytest.raises(ProfileError, match="c_scale"):
        load_profile(tmp_path / "bad.yaml")
    # the rig's probe shift round-trips; a malformed one is refused naming the field
    rig = PhysicsProfile(1.1, 0.3, 1.4, extra={"rig": {"probe_shift_mm": [0.9, -0.1]}})
    save_profile(rig, tmp_path / "r.yaml")
    assert load_profile(tmp_path / "r.yaml").probe_shift_mm() == (0.9, -0.1)
    assert back.probe_shift_mm() == (0.0, 0.0)
    for bad in ("[1.0]", "[1.0, .nan]", "[1.0, 99.0]", "[true, 0.0]"):
        (tmp_path / "b2.yaml").write_text("profile: tactile-nlp physics profile\nversion: 1\n"
                                          "c_scale: 1\nmu_c: 0.2\nprobe_offset_mm: 0\n"
                                          f"rig: {{probe_shift_mm: {bad}}}\n")
        with pytest.raises(ProfileError, match="rig.probe_shift_mm"):
            load_profile(tmp_path / "b2.yaml")


def test_a_problem_reads_the_profile(tmp_path: Path, problems: list[Path]) -> None:
    save_profile(PhysicsProfile(1.3, 0.35, 0.7), tmp_path / "prof.yaml")
    d = yaml.safe_load(problems[0].read_text())
    d["estimation"]["physics"] = {"profile": str(tmp_path / "prof.yaml")}
    p = problem_from_dict(d, "x.yaml", base_dir=tmp_path)
    ph = p.estimation.physics
    assert (ph.c, ph.mu_c, ph.probe_offset) == ("known", "known", "known")
    assert (ph.c_scale, ph.probe_offset_mm, p.estimation.friction_mu_c) == (1.3, 0.7, 0.35)
    d["estimation"]["physics"] = {"profile": "missing.yaml"}
    with pytest.raises(ValueError, match="estimation.physics.profile.*not found"):
        problem_from_dict(d, "x.yaml", base_dir=tmp_path)


def test_cli_calibrate_writes_a_profile(tmp_path: Path, problems: list[Path],
                                       capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "profile.yaml"
    assert main(["calibrate", *map(str, problems[:2]), "--out", str(out), "--probe-shift"]) == 0
    said = capsys.readouterr()
    err = said.err
    # its figure beside it (the globals by fold, the held-out errors), named on stdout
    png = out.with_suffix(".png")
    assert said.out.split() == [str(out), str(png)]
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000
    # each leave-one-out run says which it is (its solves print their own stage lines)
    for k, p in enumerate(problems[:2]):
        assert f"leave-one-out {k + 1} of 2: the joint solve without {p.stem}," in err
    assert "leave-one-out over 2 logs: median held-out error" in err
    prof = load_profile(out)
    # the settings the physics was fitted under: a problem using the profile gets them
    assert prof.calibrated_with == {"estimation.motion": "soft", "estimation.weights.G": 10.0,
                                      "estimation.weights.L": 1000.0}
    # two logs cannot size the rig's probe shift: the profile says why and carries none
    assert "needs 3" in prof.extra["rig"]["reason"] and prof.probe_shift_mm() == (0.0, 0.0)
    cv = prof.extra["cross_validation"]
    assert len(cv["folds"]) == 2 and cv["kind"] == "leave one log out"
    assert math.isfinite(cv["median_translation_rmse_mm"])
    # each fold solves its own globals (a warm start must not leave them at the full ones)
    assert all(abs(f["probe_offset_mm"] - prof.probe_offset_mm) > 1e-6 for f in cv["folds"])
    # two folds cannot test the start: said, not a failure
    assert prof.extra["checks"]["undecided"] == []
    assert "no cross-check of the start: 2" in prof.extra["checks"]["warnings"][0]


def test_cli_skips_the_cross_validation_of_many_logs_unless_asked(
        tmp_path: Path, problems: list[Path], capsys: pytest.CaptureFixture[str]) -> None:
    from tactile_nlp.commands import calibrate as cmd

    many = problems * 5  # 15 logs: above the limit
    assert len(many) > cmd.CV_MAX_LOGS
    out = tmp_path / "p.yaml"
    assert main(["calibrate", *map(str, many), "--out", str(out), "--no-plots"]) == 0
    assert "cross-validation skipped: 15 logs" in capsys.readouterr().err
    assert "cross_validation" not in load_profile(out).extra
    assert not out.with_suffix(".png").exists()  # --no-plots


def test_the_globals_sd_with_equality_constraints_by_hand() -> None:
    """With the motion hard, c and mu_c enter only the constraints: J^T J alone is singular
    in them (calibrate raised numpy's LinAlgError, exit 1, on the engine's logs). The sd is
    the constrained least squares' covariance, s^2 Z (Z^T J^T J Z)^-1 Z^T with Z a basis of
    the constraints' null space, computed here independently."""
    import scipy.linalg
    import scipy.sparse as sp

    from tactile_nlp.estimate.calibrate import _global_sd

    rng = np.random.default_rng(3)
    n = 7  # 3 globals (c_scale, mu_c, offset) and 4 locals
    J = rng.normal(size=(20, n))
    J[:, :2] = 0.0  # c_scale and mu_c: in no residual
    A = np.zeros((2, n))
    A[0, [0, 3]] = [1.0, -1.0]  # local 3 follows c_scale
    A[1, [1, 4, 5]] = [2.0, -1.0, 0.5]  # locals 4, 5 follow mu_c
    r = rng.normal(size=20)
    lb, ub = np.full(n, -np.inf), np.full(n, np.inf)
    sd = _global_sd(r, sp.csr_matrix(J), lb, ub, np.zeros(n), sp.csr_matrix(A))
    Z = scipy.linalg.null_space(A)
    s2 = float(r @ r) / (20 - n + 2)
    cov = s2 * Z @ np.linalg.inv(Z.T @ J.T @ J @ Z) @ Z.T
    for k, name in enumerate(("c_scale", "mu_c", "probe_offset_mm")):
        assert sd[name] == pytest.approx(math.sqrt(cov[k, k]), rel=1e-6), name


# seven real pushes (3 hex, 2 ellip3, 2 butter) calibrated truth-free: the default start, its
# leave-one-out folds, and --warm (which ended at the believed start after 5 iterations)
REAL_FULL = {"c_scale": 1.015, "mu_c": 0.4818, "probe_offset_mm": -0.2794}
REAL_FOLDS = [{"c_scale": c, "mu_c": m, "probe_offset_mm": o} for c, m, o in (
    (0.727, 0.280, 0.002), (0.756, 0.340, 1.044), (0.653, 0.323, 0.065), (0.672, 0.310, 0.022),
    (0.533, 0.343, 2.703), (0.534, 0.292, 1.723), (0.661, 0.332, 0.029))]
BELIEF = {"c_scale": 1.0, "mu_c": 0.25, "probe_offset_mm": 0.0}
SD = {"c_scale": 0.39, "mu_c": 0.26, "probe_offset_mm": 0.075}


def test_folds_that_all_disagree_with_the_joint_solution_make_it_undecided() -> None:
    from tactile_nlp.estimate.calibrate_checks import checks

    found = checks(REAL_FULL, BELIEF, SD, 21, REAL_FOLDS,
                   {"cone_scale_deg": 29.8, "probe_offset_sd_mm": 6.44}, (-3.0, 3.0), True)
    assert len(found["undecided"]) == 1
    text = found["undecided"][0]
    assert "c_scale 1.015 lies outside all 7 folds' 0.533 .. 0.756" in text
    assert "mu_c 0.4818 lies outside all 7 folds' 0.28 .. 0.343" in text
    assert "probe_offset" not in text.split(" (dropping")[0]  # -0.28 vs 0 .. 2.7: a spread
    warnings = " ".join(found["warnings"])
    assert "spread between pushes, 6.44 mm" in warnings and "[-3, 3] mm" in warnings
    assert "cone scale 29.8 deg" in warnings
    # folds about the full solution (a mean of the logs' own values) support it
    own = np.array([0.9, 1.1, 1.0, 1.2, 0.8, 1.05, 0.95])
    folds = [{"c_scale": float(np.delete(own, k).mean()), "mu_c": 0.3,
              "probe_offset_mm": 0.0} for k in range(7)]
    full = {"c_scale": float(own.mean()), "mu_c": 0.3, "probe_offset_mm": 0.0}
    ok = checks(full, BELIEF, SD, 21, folds, {"cone_scale_deg": 5.0}, (-3.0, 3.0), True)
    assert ok == {"undecided": [], "warnings": []}


def test_a_joint_solve_that_ends_at_its_start_is_undecided() -> None:
    from tactile_nlp.estimate.calibrate_checks import checks

    warm = {"c_scale": 0.9999999969, "mu_c": 0.2500000018, "probe_offset_mm": 1.095e-08}
    found = checks(warm, BELIEF, {"c_scale": 0.4, "mu_c": 0.18, "probe_offset_mm": 0.18}, 5,
                   [], {"cone_scale_deg": 5.0}, (-3.0, 3.0), False)
    assert "the joint solve ended at its start: after 5 iterations" in found["undecided"][0]
    assert "no cross-check of the start: 0 leave-one-log-out folds" in found["warnings"][0]
    moved = checks(REAL_FULL, BELIEF, SD, 21, [], {}, (-3.0, 3.0), False)
    assert moved["undecided"] == []


def test_cli_calibrate_exits_3_where_the_logs_do_not_decide_the_globals(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    """The profile is written (its checks say why), the exit is 3, the warnings on stderr."""
    from types import SimpleNamespace

    import tactile_nlp.estimate.calibrate as cal

    checks = {"undecided": ["the joint solve ended at its start: ..."],
              "warnings": ["the cone scale 29.8 deg is far above ..."]}
    prof = PhysicsProfile(1.0, 0.25, 0.0, extra={"checks": checks})
    monkeypatch.setattr(cal, "calibrate", lambda *a, **k: (
        prof, SimpleNamespace(success=True, status="Solved_To_Acceptable_Level"), []))
    import tactile_nlp.output.style as style

    marks, save = [], style.save_figure
    monkeypatch.setattr(style, "save_figure",
                        lambda fig, path: marks.append(list(style._failures)) or save(fig, path))
    out = tmp_path / "p.yaml"
    assert main(["calibrate", str(tmp_path / "a.yaml"), "--out", str(out), "--no-cv"]) == 3
    err = capsys.readouterr().err
    assert "WARNING: the cone scale 29.8 deg" in err
    assert "exit 3: the joint solve ended at its start" in err
    assert load_profile(out).extra["checks"] == checks
    # the figure (no folds: the joint solve's values alone) carries the exit 3's reason
    assert (tmp_path / "p.png").is_file()
    assert marks == [[("the joint solve ended at its start: ...", "p.yaml, checks")]]


def test_a_stalled_joint_solve_is_undecided_with_the_probe_shift_too(
        problems: list[Path], monkeypatch: pytest.MonkeyPatch) -> None:
    """With --probe-shift the profile's offset is the reference fit's (never the start): the
    stall check reads the joint NLP's own values, so a solve that did not move still fails."""
    import tactile_nlp.estimate.calibrate as cal

    def stalled(logs: list, x_start: np.ndarray | None = None, max_iter: int = 300):
        maps, n = cal._maps(logs)
        x0 = cal.joint_start(logs, maps, n)[0]
        return cal.JointSolve(dict(zip(cal.GLOBALS, (float(v) for v in x0[:3]))),
                              {"c_scale": 0.1, "mu_c": 0.1, "probe_offset_mm": 0.1}, x0,
                              True, "Solve_Succeeded", 3, 0.0, 0.0,
                              start=dict(zip(cal.GLOBALS, (float(v) for v in x0[:3]))))

    monkeypatch.setattr(cal, "joint_solve", stalled)
    prof, _, _ = calibrate(problems, cv=False, probe_shift=True)
    assert prof.probe_offset_mm == prof.extra["rig"]["offset_at_reference_mm"] != 0.0
    assert any("ended at its start" in u for u in prof.extra["checks"]["undecided"])


def test_the_folds_hold_out_each_log_shifted_by_their_own_probe_shift(
        problems: list[Path], monkeypatch: pytest.MonkeyPatch) -> None:
    """With --probe-shift each fold's offset is sized for shifted logs: its held-out log is
    solved shifted by that fold's shift (as an import with the fold's profile makes it)."""
    import tactile_nlp.estimate.calibrate as cal

    seen = []
    monkeypatch.setattr(cal, "held_out_error", lambda item, values, log=None: seen.append(
        (item, values, log)) or {"translation_rmse_mm": 1.0, "rotation_rmse_deg": 1.0})
    prof, _, folds = calibrate(problems, cv=True, probe_shift=True)
    rig = prof.extra["rig"]["cross_validation"]["folds"]
    assert len(seen) == len(folds) == 3
    for (item, values, log), f in zip(seen, rig):
        assert values["probe_offset_mm"] == f["offset_at_reference_mm"]
        assert log is not None and np.allclose(log.probe - item.log.probe, f["probe_shift_mm"])


def test_cli_calibrate_refuses_options_that_would_do_nothing(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """--model-error-only sizes no physics: a rig shift or a cross-validation asked with it
    is an error, not silently dropped; so is --shift-logs without the shift."""
    out, a = tmp_path / "p.yaml", str(tmp_path / "a.yaml")
    assert main(["calibrate", a, "--out", str(out), "--model-error-only", "--probe-shift",
                 "--cv"]) == 2
    assert "--probe-shift, --cv: --model-error-only calibrates no physics" in \
        capsys.readouterr().err
    assert main(["calibrate", a, "--out", str(out), "--shift-logs"]) == 2
    assert "it needs --probe-shift" in capsys.readouterr().err
    assert main(["calibrate", a, "--out", str(out), "--model-error", "--model-error-only"]) == 2
    assert "--model-error: --model-error-only calibrates no physics" in capsys.readouterr().err
    # the reference's error is read by the level only
    assert main(["calibrate", a, "--out", str(out), "--reference-std", "0.5,0.5"]) == 2
    assert "--reference-std is the reference poses' own error" in capsys.readouterr().err
    assert not out.exists()


def test_cli_calibrate_model_error_after_a_failed_joint_solve_writes_the_profile(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    """--model-error changes no exit and no file of a failed joint solve: the profile is
    written (no level: none is sized on physics that did not converge), the exit is 3."""
    from types import SimpleNamespace

    import tactile_nlp.estimate.calibrate as cal

    prof = PhysicsProfile(1.0, 0.25, 0.0, extra={"checks": {"undecided": [], "warnings": []}})
    monkeypatch.setattr(cal, "calibrate", lambda *a, **k: (
        prof, SimpleNamespace(success=False, status="Maximum_Iterations_Exceeded"), []))
    out = tmp_path / "p.yaml"
    assert main(["calibrate", str(tmp_path / "a.yaml"), "--out", str(out), "--no-cv",
                 "--model-error"]) == 3
    err = capsys.readouterr().err
    assert "no model-error level sized: the joint solve ended Maximum_Iterations" in err
    assert "exit 3: the joint solve: IPOPT Maximum_Iterations_Exceeded" in err
    assert load_profile(out).model_error is None


# a user's calibration on one real butter push (mit-push, imported truth-free): the sd of
# mu_c exceeds its value
ONE_PUSH = {"c_scale": 0.8473, "mu_c": 0.2598, "probe_offset_mm": 1.434}
ONE_PUSH_SD = {"c_scale": 0.2843, "mu_c": 0.3376, "probe_offset_mm": 0.9493}
# a user's calibration on five real pushes (butter, ellip1, ellip3, hex, hex): the joint
# solution, its sd, and the leave-one-log-out folds with their held-out pose errors
FIVE = {"c_scale": 1.1056, "mu_c": 0.3554, "probe_offset_mm": 1.516}
FIVE_SD = {"c_scale": 0.249, "mu_c": 0.1213, "probe_offset_mm": 0.1177}
FIVE_FOLDS = [{"log": f"mit/{n}/problem.yaml", "c_scale": c, "mu_c": m, "probe_offset_mm": o,
               "translation_rmse_mm": t, "rotation_rmse_deg": r}
              for n, c, m, o, t, r in (("p1", 1.243, 0.4107, 1.418, 2.689, 2.786),
                                       ("p4", 0.8383, 0.2553, 0.509, 8.036, 17.226),
                                       ("p6", 1.1399, 0.3722, 1.643, 2.510, 0.864),
                                       ("p8", 1.1281, 0.3537, 1.922, 1.732, 3.612),
                                       ("p9", 1.1976, 0.3853, 1.830, 2.110, 2.325))]


def test_one_push_that_does_not_decide_mu_c_is_undecided() -> None:
    from tactile_nlp.estimate.calibrate_checks import checks

    found = checks(ONE_PUSH, BELIEF, ONE_PUSH_SD, 21, [], {"cone_scale_deg": 3.39},
                   (-3.0, 3.0), True)
    assert len(found["undecided"]) == 1
    assert "the logs do not decide mu_c 0.26 (sd 0.338)" in found["undecided"][0]
    assert "c_scale" not in found["undecided"][0]  # sd 0.28 of 0.85: decided that far
    # five pushes decide them (sd 0.25 of 1.1, 0.12 of 0.36)
    assert checks(FIVE, BELIEF, FIVE_SD, 44, FIVE_FOLDS, {"cone_scale_deg": 3.0},
                  (-3.0, 3.0), True)["undecided"] == []


def test_calibrate_says_what_the_import_says_of_its_folds() -> None:
    """The offset spread the import clips (3 sd past 3 mm) and a held-out push far off the
    others are said by calibrate itself."""
    from tactile_nlp.config.physics_profile import PhysicsProfile
    from tactile_nlp.estimate.calibrate_checks import checks
    from tactile_nlp.output.import_files import import_notes

    spread = {"cone_scale_deg": 2.99, "probe_offset_sd_mm": 2.271}
    found = checks(FIVE, BELIEF, FIVE_SD, 44, FIVE_FOLDS, spread, (-3.0, 3.0), True)
    text = " | ".join(found["warnings"])
    assert "spread between pushes, 2.27 mm" in text and "folds disagree" in text
    prof = PhysicsProfile(**FIVE, extra={"between_pushes": spread})
    assert import_notes(prof)  # the import says it too, by the same rule
    held = [w for w in found["warnings"] if w.startswith("held out")]
    assert len(held) == 1 and "held out mit/p4/problem.yaml: 8.04 mm, 17.2 deg" in held[0]
    # a spread the import keeps whole is not said
    calm = checks(FIVE, BELIEF, FIVE_SD, 44, FIVE_FOLDS[:1] + FIVE_FOLDS[2:],
                  {"cone_scale_deg": 3.0, "probe_offset_sd_mm": 0.9}, (-3.0, 3.0), True)
    assert calm["warnings"] == []


def test_a_global_on_its_bound_makes_the_calibration_undecided() -> None:
    """Seven hex pushes put c_scale on 0.5003 of its [0.5, 2] and exited 0 with a warning:
    a value on its bound is the bound's, not the logs', so it is a reason for exit 3 that
    names the global and the bound (its small sd and the folds on the same bound agree)."""
    from tactile_nlp.estimate.calibrate_checks import checks

    full = {"c_scale": 0.5003, "mu_c": 0.2984, "probe_offset_mm": 0.6502}
    sd = {"c_scale": 0.18, "mu_c": 0.14, "probe_offset_mm": 0.086}
    folds = [{"c_scale": c, "mu_c": m, "probe_offset_mm": 0.6} for c, m in (
        (0.501, 0.301), (0.502, 0.293), (0.502, 0.295), (0.502, 0.300), (0.501, 0.298),
        (0.503, 0.275), (0.512, 0.834))]
    bounds = {"c_scale": (0.5, 2.0), "mu_c": (0.05, 1.0), "probe_offset_mm": (-3.0, 3.0)}
    free = checks(full, BELIEF, sd, 27, folds, {"cone_scale_deg": 2.3}, (-3.0, 3.0), True)
    assert free["undecided"] == []  # the other checks pass: only the bound tells
    found = checks(full, BELIEF, sd, 27, folds, {"cone_scale_deg": 2.3}, (-3.0, 3.0), True,
                   at_bound=["c_scale"], bounds=bounds)
    (text,) = found["undecided"]
    assert "c_scale 0.5003 on its bound 0.5 (of [0.5, 2])" in text
    assert "mu_c" not in text.split(":")[0]


def test_a_profile_its_calibration_left_undecided_is_said_where_it_is_used(
        tmp_path: Path) -> None:
    """calibrate writes a profile whose physics it could not decide (exit 3, the reasons
    under checks.undecided); an import with it and a solve of a problem using it say so."""
    from tactile_nlp.config.physics_profile import PhysicsProfile, save_profile
    from tactile_nlp.config.problem import load_problem
    from tactile_nlp.output.import_files import import_notes

    reason = "c_scale 0.5023 at its bound 0.5"
    prof = PhysicsProfile(**FIVE, extra={"checks": {"undecided": [reason], "warnings": []}})
    assert prof.undecided() == [reason]
    assert any(reason in n and "undecided" in n for n in import_notes(prof))
    assert PhysicsProfile(**FIVE).undecided() == []
    path = tmp_path / "rig.yaml"
    save_profile(prof, path, "test")
    problem = tmp_path / "p.yaml"
    problem.write_text(yaml.safe_dump({
        "name": "p", "object": {"polygon": [[-40, -40], [40, -40], [40, 40], [-40, 40]]},
        "data": {"simulate": {"steps": 200}},
        "estimation": {"physics": {"profile": str(path)}}}), encoding="utf-8")
    notes = load_problem(problem).profile_notes
    assert any(reason in n for n in notes)


def test_globals_the_logs_carry_no_information_on_are_undecided_not_a_crash() -> None:
    """A pure translation says nothing of c and mu_c: the joint solve's information matrix
    is singular there (it crashed, exit 1); the sd are infinite and the calibration is
    undecided with that reason (the 'ended at its start' test cannot judge an unknown sd)."""
    import scipy.sparse as sp

    from tactile_nlp.estimate.calibrate import GLOBALS, _global_sd
    from tactile_nlp.estimate.calibrate_checks import checks

    n = len(GLOBALS)
    J = np.zeros((6, n + 2))
    J[:3, n], J[3:, n + 1] = 1.0, 1.0  # only the two local variables are seen
    lb, ub = np.full(n + 2, -10.0), np.full(n + 2, 10.0)
    sd = _global_sd(np.ones(6), sp.csr_matrix(J), lb, ub, np.zeros(n + 2))
    assert all(math.isinf(v) for v in sd.values())
    found = checks(FIVE, BELIEF, sd, 12, [], {}, (-3.0, 3.0), False)
    assert found["undecided"][0].startswith("the logs carry no information on c_scale")
    assert not any("ended at its start" in r for r in found["undecided"])


def test_cli_calibrate_refuses_a_folder_as_out_before_any_solve(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    """``--out w/`` (a folder) was found only after the joint solve and the folds (exit 1,
    "Is a directory"): it is refused before them (exit 2), naming the path."""
    import tactile_nlp.estimate.calibrate as cal

    calls = []
    monkeypatch.setattr(cal, "calibrate", lambda *a, **k: calls.append(a))
    folder = tmp_path / "w"
    folder.mkdir()
    assert main(["calibrate", str(tmp_path / "a.yaml"), "--out", str(folder), "--no-cv"]) == 2
    assert "is a folder; expected a file name" in capsys.readouterr().err
    assert calls == []
    under_a_file = tmp_path / "f.txt"
    under_a_file.write_text("x")
    assert main(["calibrate", str(tmp_path / "a.yaml"), "--out",
                 str(under_a_file / "p.yaml"), "--no-cv"]) == 2
    assert calls == []
