"""``tactile-nlp import mit-push FILE.h5 --out DIR``: a contact log and a problem file.

Writes DIR/contacts.csv (every probe sample, ``in_contact`` 1 where a contact was detected
and empty contact and normal cells elsewhere, with the Vicon poses as ``true_*``) and
DIR/problem.yaml (the outline as ``object.polygon``, the probe's effective radius, friction,
``data.log``, mode P, the first recorded pose as ``estimation.initial_guess.pose``), so that
``tactile-nlp solve DIR/problem.yaml --out OUT`` runs as is.
Both files are written into a staging folder and moved into place together
(:func:`tactile_nlp.base.fileio.staged_outputs`): an interrupted import never leaves a half-written
file, or a new log beside an old problem file, in place of a finished import.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

from tactile_nlp.base.fileio import check_output_dir
from tactile_nlp.commands.common import add_out_arg
from tactile_nlp.commands.common import log as _log
from tactile_nlp.config.limits import MAX_MU
from tactile_nlp.config.physics_profile import PhysicsProfile, ProfileError, load_profile
from tactile_nlp.data.force_contacts import ForceContactSettings
from tactile_nlp.data.mit_push import (
    NOMINAL_MU_C,
    NOMINAL_PROBE_RADIUS_MM,
    OUTLINE_YAW_OFFSET,
    ContactDetection,
    ImportOptions,
    MissingExtraError,
    MitPushError,
    import_push,
)
from tactile_nlp.data.outline import OutlineError
from tactile_nlp.output.import_files import (
    IMPORT_RECORD,
    KNOTS_TARGET,
    MIN_GUESS_KNOTS,
    PROBLEM_FILE,
    describe,
    import_notes,
    torque_tare_warning,
    write_import,
)

EXIT_OK, EXIT_BAD_INPUT = 0, 2


def import_options(args: argparse.Namespace, profile: PhysicsProfile | None) -> ImportOptions:
    """The import's options from the command line and the physics profile (if any): the
    profile gives mu_c and the probe offset unless the command line does."""
    offset = args.probe_offset
    if offset is None and profile is not None and profile.physics and args.contacts == "force":
        offset = profile.probe_offset_mm
    tolerance = ContactDetection.tolerance_mm if args.tolerance is None else args.tolerance
    det = ContactDetection(
        probe_radius_mm=args.probe_radius, probe_offset_mm=offset,
        tolerance_mm=tolerance, force_threshold_n=args.force_threshold,
    )
    # the cone of the normals: --mu-c, else the nominal, not the profile's mu_c: that one is
    # the motion model's, calibrated on logs whose normals came from the nominal cone (with
    # the profile's 0.45 the sliding normals turned 10 deg more and the held-out pose errors
    # grew 1.5-3x on the MIT pushes)
    cone_mu = NOMINAL_MU_C if args.mu_c is None else float(args.mu_c)
    force = ForceContactSettings(force_threshold_n=args.force_threshold, mu_c=cone_mu,
                                 slide_angle_deg=args.slide_angle_deg)
    shift = args.probe_shift if getattr(args, "probe_shift", None) is not None else (
        profile.probe_shift_mm() if profile is not None else (0.0, 0.0))
    return ImportOptions(
        detection=det, outline_yaw_offset=math.radians(args.outline_yaw_offset_deg),
        simplify_mm=args.simplify, normals=normals_of(args), time_base=args.time_base,
        contacts=args.contacts, force=force, probe_shift_mm=(float(shift[0]), float(shift[1])),
    )


def normals_of(args: argparse.Namespace) -> str:
    """--normals, else the contacts' own: the outline's at the Vicon pose (vicon), the
    friction-cone model's from the force (force)."""
    if args.normals is not None:
        return str(args.normals)
    return "outline" if args.contacts == "vicon" else "force"


def offset_from(args: argparse.Namespace, profile: PhysicsProfile | None) -> str | None:
    """Where the import's probe offset comes from, as its files say it (None: estimated from
    the Vicon, contacts vicon without --probe-offset)."""
    if args.probe_offset is not None:
        return "given, --probe-offset"
    if args.contacts == "vicon":
        if profile is not None and profile.physics:
            return (f"estimated from the Vicon; the profile's {profile.probe_offset_mm:+.3f} "
                    "mm is not used with --contacts vicon")
        return None
    if profile is not None and profile.physics:
        return "from the profile"
    return "none given: 0"


def refused(args: argparse.Namespace) -> str | None:
    """Why the options contradict each other (None: they do not): an option that means
    nothing with the contacts asked for is refused, not silently ignored."""
    if args.contacts == "force" and args.normals == "outline":
        return ("--normals outline is the study setting's (--contacts vicon: the outline's "
                "normal at the Vicon pose, which uses the truth); the truth-free import "
                "(--contacts force) makes its normals from the force: --normals force (the "
                "friction-cone model, the default) or force_torque (the sensor's torque)")
    if args.contacts == "force" and args.tolerance is not None:
        return ("--tolerance is the contact band of --contacts vicon (the probe's distance "
                "to the outline at the Vicon pose); the truth-free import (--contacts force) "
                "detects contact from the force: give --force-threshold, or --contacts vicon")
    return None


def mu_c_of(args: argparse.Namespace, profile: PhysicsProfile | None) -> float:
    """--mu-c, else the profile's, else the nominal."""
    if args.mu_c is not None:
        return float(args.mu_c)
    return float(profile.mu_c) if profile is not None and profile.physics else NOMINAL_MU_C


def _import(args: argparse.Namespace) -> tuple[PhysicsProfile | None, Any, tuple[Path, ...]]:
    """The import itself (the profile, the imported push, the files written); raises
    MitPushError, OutlineError, MissingExtraError or ProfileError."""
    profile = None if args.physics is None else load_profile(args.physics)
    opts = import_options(args, profile)
    imp = import_push(args.file, args.shape_file, opts)
    source = offset_from(args, profile)
    _log(describe(imp, source))
    files = write_import(imp, args.out, name=args.name, mu_c=mu_c_of(args, profile),
                         subsample=args.subsample, initial_pose=args.initial_pose,
                         profile=profile,
                         profile_path=None if profile is None else args.physics.resolve(),
                         record=import_record(args),
                         figure=not getattr(args, "no_plots", False), offset_from=source)
    return profile, imp, files


# not the import's own options: what a re-import (reimport) gives anew or leaves out (a
# re-import draws no figure, whatever the first import did)
_NOT_RECORDED = ("func", "out", "physics", "command", "format", "no_plots")


def import_record(args: argparse.Namespace) -> dict[str, Any]:
    """OUT/import.json's content: the push file (absolute) and every option this import was
    given but --physics and --out, so that the same import can be made again with a
    profile (:func:`reimport`)."""
    out: dict[str, Any] = {}
    for k, v in sorted(vars(args).items()):
        if k in _NOT_RECORDED:
            continue
        if isinstance(v, Path):
            v = str(v.resolve())
        elif isinstance(v, (list, tuple)):
            v = [float(x) for x in v]
        out[k] = v
    return {"command": "import mit-push", "arguments": out}


class ReimportError(ValueError):
    """A problem file that cannot be imported again (no import record beside it)."""


def reimport(problem: Path, profile: Path, out: Path) -> Path:
    """Import the push behind ``problem`` (the problem file of an ``import mit-push``, its
    import.json beside it) again into ``out`` with ``--physics profile``: the importer's own
    code path with the options that import was given, as a later push of the rig is imported.
    Returns the new problem file. Draws no import.png (a re-import's problem is solved, not
    looked at), whether or not the record has ``no_plots`` (records from before it was
    recorded, or since it is not, have none). Raises ReimportError (no record), MitPushError,
    OutlineError, MissingExtraError or ProfileError."""
    rec_path = Path(problem).parent / IMPORT_RECORD
    try:
        rec = json.loads(rec_path.read_text(encoding="utf-8"))
        given = dict(rec["arguments"])
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise ReimportError(
            f"{problem}: no readable {IMPORT_RECORD} beside it ({exc.__class__.__name__}): "
            "only a push imported by `tactile-nlp import mit-push` (this version, which "
            "writes it) can be imported again with the profile") from None
    args = argparse.Namespace(**given)
    args.physics, args.out, args.no_plots = Path(profile), Path(out), True
    args.file = Path(args.file)
    args.shape_file = None if args.shape_file is None else Path(args.shape_file)
    if args.probe_shift is not None:
        args.probe_shift = tuple(args.probe_shift)
    _, _, files = _import(args)
    (problem_file,) = (f for f in files if f.name == PROBLEM_FILE)
    return problem_file


def cmd_mit_push(args: argparse.Namespace) -> int:
    """Import one push and write DIR/contacts.csv, DIR/problem.yaml, DIR/import.json and
    DIR/import.png."""
    why = refused(args)
    if why is not None:
        _log(f"error: {why}")
        return EXIT_BAD_INPUT
    check_output_dir(args.out)  # before the import's work (an OutputError: exit 2)
    try:
        profile, imp, files = _import(args)
    except (MitPushError, OutlineError, MissingExtraError, ProfileError) as exc:
        _log(f"error: {exc}")
        return EXIT_BAD_INPUT
    tare = torque_tare_warning(imp)
    if tare is not None:
        _log(f"WARNING: {tare}")
    for note in import_notes(profile) if imp.options.contacts != "vicon" else []:
        _log(f"WARNING: {note}")
    differ = _level_differs(profile, args.out)
    if differ:
        _log(f"WARNING: the profile's model-error level was sized on solves made otherwise "
             f"than this push's ({'; '.join(differ)}): its bands need not hold here; size "
             "a level on the calibration pushes imported with this profile "
             "(docs/uncertainty.md, *A level for solves with a physics profile*)")
    if imp.detection.in_contact.sum() < MIN_GUESS_KNOTS and not args.initial_pose:
        _log(f"WARNING: fewer than {MIN_GUESS_KNOTS} rows in contact: without a first pose "
             "the guess needs that many knots, so `tactile-nlp solve` will refuse this log")
    for f in files:
        print(f)
    return EXIT_OK


def _level_differs(profile: PhysicsProfile | None, out: Path) -> list[str]:
    """Where the imported problem's solve differs from the solves the profile's level was
    sized on (:meth:`tactile_nlp.config.solve_settings.SolveSettings.differences`; none: no
    level, or one that records nothing)."""
    if profile is None or profile.model_error is None:
        return []
    from tactile_nlp.config.problem import load_problem

    return profile.model_error.sized_with.differences(load_problem(out / "problem.yaml"))


def _positive(kind: type, zero: bool = False, most: float | None = None) -> Any:
    """argparse type: a number > 0 (>= 0 with ``zero``; at most ``most``)."""
    what = f"{'non-negative' if zero else 'positive'} {'integer' if kind is int else 'number'}"
    if most is not None:
        what += f" <= {most:g}"

    def check(text: str) -> Any:
        try:
            v = kind(text)
        except ValueError:
            v = None
        if (v is None or not math.isfinite(v) or not (v >= 0 if zero else v > 0)
                or (most is not None and v > most)):
            raise argparse.ArgumentTypeError(f"expected a {what}, got {text!r}")
        return v

    return check


def _finite(text: str) -> float:
    """argparse type: a finite number."""
    try:
        v = float(text)
    except ValueError:
        v = math.nan
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return v


def _add_mit_push(sub: Any) -> None:
    p = sub.add_parser(
        "mit-push", help="one push of the MIT pushing dataset (h5; needs the [mit] extra)",
        description="Read one push (tip_pose, object_pose, ft_wrench), resample it onto the "
        "probe stream, convert m -> mm and the Vicon pose to the outline's centroid frame, "
        "make the contacts and write OUT/contacts.csv and OUT/problem.yaml (mode P). By "
        "default (--contacts force) truth-free: contact where |F| >= --force-threshold and "
        "the probe does not retreat, normals by the friction-cone model, contact = probe - r "
        "n; the Vicon pose only as the log's true_* columns and the first pose. With "
        "--contacts vicon (a study setting that uses the truth): contact where the "
        "probe-to-outline distance at the Vicon pose is within --tolerance of the effective "
        "radius (and |F| >= --force-threshold where the force stream is live), the contact "
        "the closest outline point.")
    p.add_argument("file", type=Path, help="push file, motion_surface=..._shape=<shape>_....h5")
    p.add_argument("--shape-file", type=Path, default=None, metavar="SHAPE_ext.npy",
                   help="outline (m); default: ../shapes/<shape>_ext.npy beside the file")
    add_out_arg(p)
    p.add_argument("--name", default=None, help="problem name (default: the file's stem)")
    p.add_argument("--contacts", choices=("force", "vicon"), default="force",
                   help="force (default, truth-free): contact from the force and the probe's "
                   "motion, normals by the friction-cone model, contact = probe - r n; vicon: "
                   "the closest outline point at the Vicon pose (a study setting that uses the "
                   "truth; the only one for a frozen force stream)")
    p.add_argument("--physics", type=Path, default=None, metavar="PROFILE.yaml",
                   help="physics profile from `tactile-nlp calibrate`: its probe offset, mu_c "
                   "and c instead of per-push estimates, and its rig probe shift if any")
    p.add_argument("--probe-shift", type=_finite, nargs=2, default=None, metavar=("X", "Y"),
                   help="added to every probe position, mm: the probe frame's offset from the "
                   "first pose's frame (default: the profile's rig.probe_shift_mm, else 0 0)")
    p.add_argument("--slide-angle-deg", type=_positive(float), default=10.0,
                   help="probe motion this far off the force line puts the force on the "
                   "friction cone's edge (contacts force)")
    p.add_argument("--normals", choices=("outline", "force", "force_torque"),
                   default=None,
                   help="with --contacts vicon: normals from the outline at the Vicon pose "
                   "(outline, the default) or the force direction (force; refused on a "
                   "frozen force stream); with --contacts force: from the force by the "
                   "friction-cone model's slip side (force, the default) or with the "
                   "friction angle from the sensor's torque about the probe axis "
                   "(force_torque: tz = -r |F| sin a); outline is refused there")
    p.add_argument("--time-base", choices=("samples", "seconds"), default="samples",
                   help="log t: probe-stream sample index (default; a dropped row is a contact "
                   "loss) or seconds (the stream's timing jitter then reads as gaps)")
    p.add_argument("--probe-radius", type=_positive(float), default=NOMINAL_PROBE_RADIUS_MM,
                   help=f"nominal probe radius, mm (default {NOMINAL_PROBE_RADIUS_MM})")
    p.add_argument("--probe-offset", type=float, default=None, metavar="MM",
                   help="effective minus nominal radius, mm (default: the profile's, else 0 "
                   "with --contacts force; estimated per push from the Vicon with vicon)")
    p.add_argument("--tolerance", type=_positive(float), default=None, metavar="MM",
                   help="contact band half-width around the effective radius (--contacts "
                   f"vicon only, refused otherwise; default {ContactDetection.tolerance_mm:g})")
    p.add_argument("--force-threshold", type=_positive(float, zero=True),
                   default=ContactDetection.force_threshold_n, metavar="N",
                   help="minimum force of a contact where the stream is live")
    p.add_argument("--outline-yaw-offset-deg", type=_finite,
                   default=math.degrees(OUTLINE_YAW_OFFSET),
                   help="outline frame = Vicon frame turned by this, degrees (default 90)")
    p.add_argument("--simplify", type=_positive(float, zero=True),
                   default=ImportOptions.simplify_mm, metavar="MM",
                   help="outline simplification tolerance, mm (0: only collinear points)")
    p.add_argument("--mu-c", type=_positive(float, zero=True, most=MAX_MU), default=None,
                   help=f"probe-object friction, 0..{MAX_MU:g}: the normals' cone (default "
                   f"{NOMINAL_MU_C}) and the motion model's (default: the profile's, else the "
                   "same)")
    p.add_argument("--subsample", type=_positive(int), default=None,
                   help=f"estimation.subsample (default: about {KNOTS_TARGET} knots)")
    p.add_argument("--initial-pose", action=argparse.BooleanOptionalAction, default=True,
                   help="write estimation.initial_guess.pose, the Vicon pose at the first row "
                   "in contact (default; --no-initial-pose: the solve then guesses it from "
                   "the contacts)")
    p.add_argument("--no-plots", action="store_true",
                   help="skip the figure (import.png: the probe path, the contacts and the "
                   "outline at the first pose; the force over time)")
    p.set_defaults(func=cmd_mit_push)


def register(subparsers: Any) -> None:
    """Add ``import <format>`` to the CLI."""
    p = subparsers.add_parser(
        "import", help="import a recording in a foreign format (contact log + problem file)",
        description="Convert a recording into the project's contact log (CSV) and a problem "
        "file that `tactile-nlp solve` runs.")
    sub = p.add_subparsers(dest="format", required=True, metavar="FORMAT")
    _add_mit_push(sub)
