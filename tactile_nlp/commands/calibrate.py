"""``tactile-nlp calibrate PROBLEM.yaml... --out PROFILE.yaml``: the physics of a surface and
a probe (c scale, mu_c, probe-radius offset), calibrated once over many logs
(tactile_nlp.estimate.calibrate), for every later push (``estimation.physics.profile``)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from tactile_nlp.base.fileio import output_path
from tactile_nlp.commands.common import EXIT_BAD_INPUT, say_failure
from tactile_nlp.commands.common import log as say

CV_MAX_LOGS = 12  # more logs: no leave-one-out unless asked (its cost grows as logs^2)


def cmd_calibrate(args: argparse.Namespace) -> int:
    """Calibrate and write the profile (exit 3 when the joint solve did not converge)."""
    try:
        from tactile_nlp.estimate.calibrate import calibrate
    except ModuleNotFoundError as exc:  # scipy: its sparse algebra does the joint covariance
        say(f"error: tactile-nlp calibrate needs {exc.name}: pip install {exc.name}")
        return EXIT_BAD_INPUT
    from tactile_nlp.config.physics_profile import save_profile

    cv = args.cv if args.cv is not None else len(args.problems) <= CV_MAX_LOGS
    if args.cv is None and not cv:
        say(f"cross-validation skipped: {len(args.problems)} logs, more than {CV_MAX_LOGS} "
            "(one joint solve per log; --cv runs it)")
    prof, full, folds = calibrate(args.problems, args.overrides, cv=cv, progress=say,
                                  warm=args.warm, probe_shift=args.probe_shift,
                                  shift_logs=args.shift_logs)
    for f in folds:
        say(f"  held out {Path(f['log']).parent.name}: {f['translation_rmse_mm']:.2f} mm, "
            f"{f['rotation_rmse_deg']:.2f} deg (others: c_scale {f['c_scale']:.3f}, mu_c "
            f"{f['mu_c']:.3f}, offset {f['probe_offset_mm']:+.3f} mm)")
    header = ("Physics profile written by `tactile-nlp calibrate` from "
              f"{len(args.problems)} problem files.\nc_scale: c / c(uniform pressure) of each "
              "outline; mu_c: probe-object friction;\nprobe_offset_mm: effective minus "
              "nominal probe radius (contacts = probe - (r + offset) n).")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    tmp = args.out.with_name(args.out.name + ".partial")
    save_profile(prof, tmp, header)
    tmp.replace(args.out)
    print(args.out)
    if not full.success:
        say_failure(f"the joint solve: IPOPT {full.status}")
        return 3
    return 0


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
    p.set_defaults(func=cmd_calibrate)
