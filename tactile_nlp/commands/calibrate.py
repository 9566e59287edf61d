"""``tactile-nlp calibrate PROBLEM.yaml... --out PROFILE.yaml``: the physics of a surface and
a probe (c scale, mu_c, probe-radius offset), calibrated once over many logs
(tactile_nlp.estimate.calibrate), for every later push (``estimation.physics.profile``)."""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

from tactile_nlp.base.fileio import atomic_path, check_output_file, output_path
from tactile_nlp.commands.common import EXIT_BAD_INPUT, say_failure
from tactile_nlp.commands.common import log as say

CV_MAX_LOGS = 12  # more logs: no leave-one-out unless asked (its cost grows as logs^2)


def cmd_calibrate(args: argparse.Namespace) -> int:
    """Calibrate and write the profile (exit 3 when the joint solve did not converge, or
    the logs do not decide the globals: :mod:`tactile_nlp.estimate.calibrate_checks`)."""
    try:
        from tactile_nlp.estimate.calibrate import calibrate
    except ModuleNotFoundError as exc:  # scipy: its sparse algebra does the joint covariance
        say(f"error: tactile-nlp calibrate needs {exc.name}: pip install {exc.name}")
        return EXIT_BAD_INPUT
    from tactile_nlp.config.physics_profile import PhysicsProfile, save_profile

    unused = _unused_options(args)
    if unused:
        say(f"error: {unused}")
        return EXIT_BAD_INPUT
    check_output_file(args.out)  # before the solves: a folder given as --out loses nothing
    if args.model_error_only:
        prof, full = PhysicsProfile(physics=False, logs=[str(p) for p in args.problems]), None
        header = (f"Model-error level written by `tactile-nlp calibrate --model-error-only` "
                  f"from {len(args.problems)} problem files (the physics is not calibrated).")
    else:
        cv = args.cv if args.cv is not None else len(args.problems) <= CV_MAX_LOGS
        if args.cv is None and not cv:
            say(f"cross-validation skipped: {len(args.problems)} logs, more than "
                f"{CV_MAX_LOGS} (one joint solve per log; --cv runs it)")
        prof, full, folds = calibrate(args.problems, args.overrides, cv=cv, progress=say,
                                      warm=args.warm, probe_shift=args.probe_shift,
                                      shift_logs=args.shift_logs)
        for f in folds:
            say(f"  held out {Path(f['log']).parent.name}: {f['translation_rmse_mm']:.2f} mm, "
                f"{f['rotation_rmse_deg']:.2f} deg (others: c_scale {f['c_scale']:.3f}, mu_c "
                f"{f['mu_c']:.3f}, offset {f['probe_offset_mm']:+.3f} mm)")
        cvr = prof.extra.get("cross_validation")
        if cvr:
            say(f"leave-one-out over {len(folds)} logs: median held-out error "
                f"{cvr['median_translation_rmse_mm']:.2f} mm, "
                f"{cvr['median_rotation_rmse_deg']:.2f} deg (the profile's cross_validation)")
        header = ("Physics profile written by `tactile-nlp calibrate` from "
                  f"{len(args.problems)} problem files.\nc_scale: c / c(uniform pressure) of "
                  "each outline; mu_c: probe-object friction;\nprobe_offset_mm: effective "
                  "minus nominal probe radius (contacts = probe - (r + offset) n).")
        if "probe_shift_mm" in prof.extra.get("rig", {}):
            header += ("\nrig.probe_shift_mm: added to every logged probe position by the "
                       "import (--physics);\nan EXTRINSIC calibration: sized against the "
                       "calibration logs' reference poses (the Vicon), with probe_offset_mm.")
    undecided = None  # why no model-error level was sized (exit 3)
    if (args.model_error or args.model_error_only) and full is not None and not full.success:
        # the profile is written as without --model-error (exit 3 below), with no level
        say(f"WARNING: no model-error level sized: the joint solve ended {full.status}")
    elif args.model_error or args.model_error_only:
        code, undecided = _model_error(args, prof)
        if undecided and args.model_error_only:  # no physics and no level: nothing to write
            say_failure(undecided)
            return 3
        if code:
            return code
    if prof.model_error is not None:
        header += ("\nmodel_error: the rig's model-error level, sized against the "
                   "calibration logs' reference poses (true_*);\na solve with this profile "
                   "widens its pose bands by it and never reads its own truth;\nit holds for "
                   "solves made as its calibration's were (model_error.sized_with): a solve "
                   "made otherwise is warned.")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    tmp = args.out.with_name(args.out.name + ".partial")
    save_profile(prof, tmp, header)
    tmp.replace(args.out)
    print(args.out)
    found = prof.extra.get("checks") or {}
    failure = (f"the joint solve: IPOPT {full.status}" if full is not None and not full.success
               else "; ".join(found["undecided"]) if found.get("undecided") else None)
    if (args.model_error or args.model_error_only) and prof.model_error is None and \
            not failure:  # the physics is written, the level could not be sized
        failure = undecided
    if prof.physics and not args.no_plots:
        print(_figure(args, prof, failure))
    for w in found.get("warnings", []):
        say(f"WARNING: {w}")
    if failure:  # the profile is written, its checks say why it is no success
        say_failure(failure)
        return 3
    return 0


def _figure(args: argparse.Namespace, prof: Any, failure: str | None) -> Path:
    """PROFILE.png beside the profile: the globals by leave-one-out fold, the held-out
    logs' pose errors (:mod:`tactile_nlp.output.calibration_figures`), marked as no success
    where calibrate exits 3."""
    from tactile_nlp.output.calibration_figures import plot_calibration
    from tactile_nlp.output.style import failure_mark

    path = args.out.with_suffix(".png")
    if path == args.out:  # a profile named *.png: its figure beside it, not over it
        path = args.out.with_name(args.out.name + ".png")
    title = (f"{args.out.name}: c_scale {prof.c_scale:.4g}, mu_c {prof.mu_c:.4g}, probe "
             f"offset {prof.probe_offset_mm:+.3f} mm, from {len(prof.logs)} logs")
    with failure_mark(failure, f"{args.out.name}, checks"), \
            atomic_path(path, suffix=".png") as tmp:
        plot_calibration(tmp, prof, title)
    return path


def _unused_options(args: argparse.Namespace) -> str | None:
    """Why options given together do nothing (None: they compose)."""
    if args.model_error_only:
        given = [o for o, v in (("--model-error", args.model_error),
                                ("--probe-shift", args.probe_shift), ("--shift-logs",
                 args.shift_logs), ("--warm", args.warm), ("--cv", args.cv)) if v]
        if given:
            return (f"{', '.join(given)}: --model-error-only calibrates no physics (no joint "
                    "solve, no rig shift); drop them, or use --model-error for both")
    if args.shift_logs and not args.probe_shift:
        return "--shift-logs applies the rig's probe shift: it needs --probe-shift"
    if args.level_as_import and not args.model_error:
        return ("--level-as-import imports each push again with the physics just calibrated: "
                "it needs --model-error (not --model-error-only)")
    if args.reference_std is not None and not (args.model_error or args.model_error_only):
        return ("--reference-std is the reference poses' own error, which only the "
                "model-error level reads: it needs --model-error (or --model-error-only); "
                "the physics alone are calibrated without it")
    return None


def _model_error(args: argparse.Namespace, prof: Any) -> tuple[int, str | None]:
    """Size the model-error level into ``prof`` ((0, None)); or say why not: bad input
    ((2, None)), or fewer calibration solves passed their checks than a level needs ((0,
    the reason): the data do not decide it, calibrate exits 3)."""
    from tactile_nlp.config.physics_profile import ModelErrorError
    from tactile_nlp.estimate.outcome import PipelineError
    from tactile_nlp.estimate.rig_calibration import TooFewSolves, calibrate_model_error

    physics = None
    if prof.physics:
        from tactile_nlp.estimate.calibrate import profile_problem

        values = {q: getattr(prof, q) for q in ("c_scale", "mu_c", "probe_offset_mm")}

        def physics(problem: Any) -> Any:
            return profile_problem(problem, values)
    mm, deg = args.reference_std or (0.0, 0.0)
    say("model error: solving each log, then comparing it with its reference poses "
        "(true_*): a rig calibration")
    try:
        if args.level_as_import:
            level = _level_as_import(args, prof, (mm, mm, math.radians(deg)))
        else:
            # the logs shifted as a later push's import shifts them: the offset is sized for
            # them
            shift = (prof.probe_shift_mm() if prof.physics and any(prof.probe_shift_mm())
                     else None)
            level, _ = calibrate_model_error(args.problems, args.overrides,
                                             (mm, mm, math.radians(deg)), physics, say, shift)
    except TooFewSolves as e:
        say(f"WARNING: {e}")
        return 0, str(e)
    except (PipelineError, ModelErrorError) as e:
        say(f"error: {e}")
        return EXIT_BAD_INPUT, None
    for left in level.extra.get("left_out", []):
        say(f"model error: left out {_short(left['log'])}: {left['why']}")
    cov = level.extra["calibration_coverage_2sd"]
    say("model error: scale x {:.3g}, y {:.3g}, theta {:.3g}; floor {:.3g} mm, {:.3g} mm, "
        "{:.3g} deg; within 2 sd on the calibration logs {:.0f} / {:.0f} / {:.0f} %".format(
            *level.scale, level.floor[0], level.floor[1], math.degrees(level.floor[2]),
            *(100 * cov[q] for q in ("x", "y", "theta"))))
    say("model error: the level holds for solves made as these were ("
        + ", ".join(f"{k.removeprefix('estimation.')} {v}" for k, v in level.sized_with.items()
                    if k in ("estimation.contacts", "estimation.physics.probe_offset",
                             "estimation.cone_robust")) + "); a later solve made "
        "otherwise is warned (model_error.sized_with)" + (
            "" if args.level_as_import or level.sized_with.get("estimation.contacts") == "probe"
            else ". A push imported with `import mit-push --physics` is solved with contacts "
            "from the probe: size its level with --level-as-import (docs/uncertainty.md)"))
    sd = level.level_sd_pct
    say("model error: sized on {} of {} logs (the solves that passed their checks); the "
        "level's sd from the spread between logs (each left out in turn): x {}, y {}, theta "
        "{} % of its band".format(level.logs, level.logs + len(level.extra.get("left_out", [])),
                                  *(f"{v:.0f}" if math.isfinite(v) else "n/a" for v in sd)))
    held = level.extra.get("held_out_coverage_2sd")
    if held:
        say("model error: each log within 2 sd of the level sized without it (pooled, min-max "
            "over logs) " + "; ".join(
                f"{q} {100 * h['pooled']:.0f} % ({100 * h['min']:.0f}-{100 * h['max']:.0f})"
                for q, h in held.items()))
    prof.model_error = level
    return 0, None


def _short(path: str) -> str:
    """A calibration log's name as the progress lines give it (folder/file)."""
    p = Path(path)
    return f"{p.parent.name}/{p.name}" if p.parent.name else p.name


def _level_as_import(args: argparse.Namespace, prof: Any,
                     reference_sd: tuple[float, float, float]) -> Any:
    """The level sized on the calibration pushes imported again with the physics just
    calibrated, each as ``import mit-push --physics`` imports a later push of the rig (the
    importer's own code path, :func:`tactile_nlp.commands.import_data.reimport`), and solved
    so. Raises PipelineError where a push cannot be imported again."""
    import tempfile

    from tactile_nlp.commands.import_data import ReimportError, reimport
    from tactile_nlp.config.physics_profile import ProfileError, save_profile
    from tactile_nlp.data.mit_push import MissingExtraError, MitPushError
    from tactile_nlp.data.outline import OutlineError
    from tactile_nlp.estimate.outcome import PipelineError
    from tactile_nlp.estimate.rig_calibration import calibrate_model_error

    with tempfile.TemporaryDirectory(prefix="tactile-level-") as tmp:
        physics = Path(tmp) / "physics.yaml"  # the profile so far: its physics, no level
        save_profile(prof, physics, "the physics just calibrated (calibrate --level-as-import)")
        again = []
        for i, p in enumerate(args.problems):
            try:
                again.append(reimport(Path(p), physics, Path(tmp) / f"push{i:03d}"))
            except (ReimportError, MitPushError, OutlineError, MissingExtraError,
                    ProfileError) as exc:
                raise PipelineError(f"--level-as-import: {exc}") from None
            say(f"  imported again with the profile: {Path(p).parent.name}")
        level, _ = calibrate_model_error(again, args.overrides, reference_sd, None, say, None)
    # the pushes as given, for their imports again (a temporary folder)
    given = {str(a): str(p) for a, p in zip(again, args.problems)}
    level.extra["calibration_logs"] = [given.get(q, q) for q in level.extra["calibration_logs"]]
    for left in level.extra.get("left_out", []):
        left["log"] = given.get(left["log"], left["log"])
    level.extra["solved_as"] = ("each push imported again with this profile, as `import "
                                "mit-push --physics` imports a later push")
    return level


def _reference_std(text: str) -> tuple[float, float]:
    try:
        mm, deg = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected MM,DEG (two numbers), got {text!r}") \
            from None
    if not (mm >= 0 and deg >= 0 and math.isfinite(mm) and math.isfinite(deg)):
        raise argparse.ArgumentTypeError(f"expected two numbers >= 0, got {text!r}")
    return mm, deg


def register(subparsers: Any) -> None:
    """Add ``calibrate`` to the CLI."""
    p = subparsers.add_parser(
        "calibrate", help="physics profile (c scale, mu_c, probe offset) from many logs",
        description="One joint NLP over the problems' logs (each mode P, its own poses and "
        "first pose) sharing c (as c_scale x c of uniform pressure), mu_c and the probe-"
        "radius offset; writes PROFILE.yaml with the standard deviations and a leave-one-"
        "log-out cross-validation.")
    p.add_argument("problems", nargs="+", type=Path, help="problem YAML files (mode P)")
    p.add_argument("--out", type=output_path, required=True, metavar="PROFILE.yaml",
                   help="the profile file written (replaced only when the solve is done)")
    p.add_argument("--set", dest="overrides", action="append", default=[],
                   metavar="KEY.PATH=VALUE", help="override a key of every problem")
    p.add_argument("--no-plots", action="store_true",
                   help="skip the figure (PROFILE.png beside the profile: each global by "
                   "leave-one-out fold, each held-out log's pose error)")
    p.add_argument("--cv", action=argparse.BooleanOptionalAction, default=None,
                   help="leave-one-log-out cross-validation (one joint solve per log; "
                   f"default: with at most {CV_MAX_LOGS} logs)")
    p.add_argument("--probe-shift", action=argparse.BooleanOptionalAction, default=False,
                   help="size the rig's probe shift (the probe frame's offset from the pose "
                   "reference's) and the probe offset against the logs' reference poses (an "
                   "extrinsic calibration: it reads their true_* columns); the import with "
                   "--physics then shifts the probe (default: off)")
    p.add_argument("--shift-logs", action=argparse.BooleanOptionalAction, default=False,
                   help="solve the joint NLP (c_scale, mu_c) on the logs with the probe shift "
                   "applied (default: on the logs as imported; the shift is written for the "
                   "import either way)")
    p.add_argument("--warm", action="store_true",
                   help="start each log's poses at a solve with the believed physics")
    p.add_argument("--model-error", action="store_true",
                   help="also size the rig's model-error level against the logs' reference "
                   "poses (true_*): each log solved with the calibrated physics, its error "
                   "against the reference compared with its robust bands, on the solves "
                   "that pass their checks (each failed one said and left out; exit 3 where "
                   "fewer than 3 pass); a solve with the profile widens its pose bands by it "
                   "(docs/uncertainty.md)")
    p.add_argument("--model-error-only", action="store_true",
                   help="size the model-error level only (no physics: e.g. mode PS logs); "
                   "the profile then leaves every problem's physics as it is")
    p.add_argument("--level-as-import", action="store_true",
                   help="with --model-error: size the level on the calibration pushes "
                   "imported again with the physics just calibrated, as `import mit-push "
                   "--physics` imports a later push (each problem must be an import's, its "
                   "import.json beside it), instead of on the problems as they are")
    p.add_argument("--reference-std", type=_reference_std, default=None,
                   metavar="MM,DEG", help="with --model-error or --model-error-only (refused "
                   "otherwise): the reference poses' own error (e.g. 0.5,0.5 for a motion "
                   "capture), added in quadrature; default 0,0")
    p.set_defaults(func=cmd_calibrate)
