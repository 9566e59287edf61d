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
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from tactile_nlp.base.fileio import check_output_dir, staged_outputs
from tactile_nlp.commands.common import add_out_arg
from tactile_nlp.config.limits import MAX_MU
from tactile_nlp.config.physics_profile import PhysicsProfile, ProfileError, load_profile
from tactile_nlp.config.problem import problem_from_dict
from tactile_nlp.data.contact_log import save_csv
from tactile_nlp.data.force_contacts import ForceContactSettings
from tactile_nlp.data.mit_push import (
    NOMINAL_MU_C,
    NOMINAL_PROBE_RADIUS_MM,
    OUTLINE_YAW_OFFSET,
    ContactDetection,
    ImportedPush,
    ImportOptions,
    MissingExtraError,
    MitPushError,
    import_push,
)
from tactile_nlp.data.outline import OutlineError

EXIT_OK, EXIT_BAD_INPUT = 0, 2
KNOTS_TARGET = 50  # default subsample: about this many knots
MIN_GUESS_KNOTS = 20  # the paper's initial guess needs this many knots (initial_guess.MIN_KNOTS)


# The estimator on real pushes (results/real.md, benchmarks/real.py: the best of the
# configurations measured there). The model under-predicts the real rotation (by 1.4 x, with a
# wide spread: results/real_physics.md), so hard motion constraints make the poses the
# model's dead reckoning; as a soft cost, with the normals weighted as the measurements they
# are (G 10, not the paper's 0.5) and the rotation gap as the model's (L 1000), the data
# correct it; c is estimated after a first solve with c from the outline.
REAL_PUSH_ESTIMATION: dict[str, Any] = {
    "motion": "soft", "weights": {"G": 10.0, "L": 1000.0}, "limit_surface": "staged"}


def default_subsample(n_rows: int) -> int:
    """About ``KNOTS_TARGET`` knots (every row for short logs)."""
    return max(1, n_rows // KNOTS_TARGET)


def problem_dict(
    imp: ImportedPush, name: str, mu_c: float, subsample: int, initial_pose: bool,
    profile: PhysicsProfile | None = None,
) -> dict[str, Any]:
    """The problem file's content (mode P: the outline is known, the poses are estimated),
    with the estimator settings :data:`REAL_PUSH_ESTIMATION` for real pushes; with a physics
    ``profile``, c (as its c_scale) and mu_c known at its values (the probe offset is in
    the contacts and the radius already) instead of estimated per push."""
    est: dict[str, Any] = {"mode": "P", "subsample": subsample, **REAL_PUSH_ESTIMATION}
    if profile is not None:
        est["limit_surface"] = "shape"
        est["friction_mu_c"] = float(profile.mu_c)
        est["physics"] = {"c": "known", "mu_c": "known", "probe_offset": "known",
                          "c_scale": float(profile.c_scale)}
    if initial_pose:
        est["initial_guess"] = {"pose": first_pose(imp)}
    return {
        "name": name,
        "probe": {"radius": round(imp.effective_radius_mm, 4)},
        "friction": {"mu_s": mu_c, "mu_c": mu_c},
        "object": {"polygon": [[float(x), float(y)] for x, y in imp.vertices]},
        "data": {"log": "contacts.csv"},
        "estimation": est,
    }


def first_pose(imp: ImportedPush) -> list[float]:
    """The object pose (centroid frame) at the log's first row in contact (the first knot
    of the estimator, which reads the rows in contact)."""
    first = int(np.flatnonzero(imp.detection.in_contact)[0])
    return [float(v) for v in imp.poses[first]]


def _contacts_lines(imp: ImportedPush, profile_path: Path | None) -> list[str]:
    """How the contacts were made: truth-free from the force, or the study setting."""
    o = imp.options
    if o.contacts == "vicon":
        return ["STUDY SETTING THAT USES THE TRUTH: contacts: vicon: each contact is the closest "
                "outline point",
                "  to the probe at the Vicon pose and contact is detected from that distance; a "
                "robot has",
                "  no Vicon while it pushes (the default, contacts: force, is truth-free)."]
    f = o.force or ForceContactSettings(force_threshold_n=o.detection.force_threshold_n)
    lines = ["contacts: force (truth-free): contact where |F| >= "
             f"{f.force_threshold_n:g} N and the probe does not retreat;",
             f"  normals by the friction-cone model (mu_c {f.mu_c:g}, cone edge at "
             f"{f.slide_angle_deg:g} deg of probe motion off the force line);",
             "  contact = probe - r n; the Vicon pose only as true_* and the first pose."]
    if profile_path is not None:
        lines.append(f"physics: the profile {profile_path} (c_scale, mu_c, probe offset).")
    return lines


def _header(imp: ImportedPush, profile_path: Path | None = None) -> list[str]:
    s = imp.summary()
    o = imp.options
    cx, cy = imp.outline_centroid
    how = ("estimated" if s["probe_offset_estimated"] else
           "from the profile" if profile_path is not None else "given")
    return [
        "Imported by `tactile-nlp import mit-push` (MIT pushing dataset) from",
        f"  {imp.source.name}",
        *_contacts_lines(imp, profile_path),
        f"object.polygon: {imp.outline_source.name} in mm, turned by the outline yaw offset "
        f"{math.degrees(o.outline_yaw_offset):g} deg,",
        f"  counter-clockwise, simplified to {len(imp.vertices)} of {imp.n_outline_raw} vertices "
        f"(Ramer-Douglas-Peucker, {o.simplify_mm:g} mm),",
        f"  about its area centroid ({cx:.4f}, {cy:.4f}) mm of the outline file's frame.",
        f"data.log: all {s['rows']} probe samples, {s['in_contact']} in contact (in_contact "
        "1; the others with",
        "  empty contact and normal cells); t = "
        + ("probe-stream sample index;" if o.time_base == "samples" else "seconds;")
        + " true_* = the Vicon pose of the centroid frame.",
        f"probe.radius: effective radius = nominal {o.detection.probe_radius_mm:g} mm "
        f"{s['probe_offset_mm']:+.3f} mm ({how}).",
        "estimation: soft motion, G 10, L 1000, "
        + ("c and mu_c from the profile:" if profile_path is not None
           else "c estimated (staged): the settings for real"),
        "  pushes of results/real.md (the paper's hard motion from the schema: motion: hard).",
        "estimation.initial_guess.pose: the Vicon pose (centroid frame, mm, rad) at the first "
        "row in contact,",
        "  as vision at the start would give it; mode P holds the first knot there "
        "(initial_guess.hold_pose).",
    ]


IMPORT_FILES = ("contacts.csv", "problem.yaml")  # what an import writes


def write_import(
    imp: ImportedPush,
    out: Path,
    *,
    name: str | None = None,
    mu_c: float = NOMINAL_MU_C,
    subsample: int | None = None,
    initial_pose: bool = True,
    profile: PhysicsProfile | None = None,
    profile_path: Path | None = None,
) -> tuple[Path, Path]:
    """Write OUT/contacts.csv and OUT/problem.yaml (validated before writing); with
    ``initial_pose``, the first recorded pose as ``estimation.initial_guess.pose``."""
    log = imp.contact_log()
    n_contact = int(log.in_contact.sum())
    if n_contact < 2:
        raise MitPushError(f"{imp.source}: {n_contact} rows in contact: nothing to write")
    name = name or imp.source.stem
    sub = subsample or default_subsample(n_contact)
    d = problem_dict(imp, name, mu_c, sub, initial_pose, profile)
    problem_from_dict(d, str(out / "problem.yaml"), base_dir=out)
    header = _header(imp, profile_path)
    header = header if initial_pose else header[:-2]
    text = "".join(f"# {line}\n" for line in header)
    text += yaml.safe_dump(d, sort_keys=False, default_flow_style=None, width=100)
    with staged_outputs(out, IMPORT_FILES) as stage:
        save_csv(log, stage / "contacts.csv")
        (stage / "problem.yaml").write_text(text, encoding="utf-8")
    return out / "contacts.csv", out / "problem.yaml"


def describe(imp: ImportedPush) -> str:
    """One paragraph for stderr: what was detected."""
    s = imp.summary()
    text = (f"{imp.source.name}: {s['rows']} probe samples, {s['in_contact']} in contact "
            f"({s['contact_segments']} contact segments)")
    if s["in_contact"]:
        text += (f"; push {s['push_length_mm']:.1f} mm, object travel "
                 f"{s['object_travel_mm']:.1f} mm, rotation "
                 f"{math.degrees(s['object_rotation_rad']):+.1f} deg")
    how = "estimated" if s["probe_offset_estimated"] else "given"
    text += (f"; probe offset {s['probe_offset_mm']:+.2f} mm ({how}; effective radius "
             f"{s['effective_radius_mm']:.3f} mm); force stream "
             + ("frozen (not used)" if s["force_frozen"] else "live"))
    return text + "".join(f"\n  note: {n}" for n in imp.notes)


def import_options(args: argparse.Namespace, profile: PhysicsProfile | None) -> ImportOptions:
    """The import's options from the command line and the physics profile (if any): the
    profile gives mu_c and the probe offset unless the command line does."""
    offset = args.probe_offset
    if offset is None and profile is not None and args.contacts == "force":
        offset = profile.probe_offset_mm
    det = ContactDetection(
        probe_radius_mm=args.probe_radius, probe_offset_mm=offset,
        tolerance_mm=args.tolerance, force_threshold_n=args.force_threshold,
    )
    # the cone of the normals: --mu-c, else the nominal, not the profile's mu_c: that one is
    # the motion model's, calibrated on logs whose normals came from the nominal cone (with
    # the profile's 0.45 the sliding normals turned 10 deg more and the held-out pose errors
    # grew 1.5-3x on the MIT pushes)
    cone_mu = NOMINAL_MU_C if args.mu_c is None else float(args.mu_c)
    force = ForceContactSettings(force_threshold_n=args.force_threshold, mu_c=cone_mu,
                                 slide_angle_deg=args.slide_angle_deg)
    return ImportOptions(
        detection=det, outline_yaw_offset=math.radians(args.outline_yaw_offset_deg),
        simplify_mm=args.simplify, normals=args.normals, time_base=args.time_base,
        contacts=args.contacts, force=force,
    )


def mu_c_of(args: argparse.Namespace, profile: PhysicsProfile | None) -> float:
    """--mu-c, else the profile's, else the nominal."""
    if args.mu_c is not None:
        return float(args.mu_c)
    return float(profile.mu_c) if profile is not None else NOMINAL_MU_C


def cmd_mit_push(args: argparse.Namespace) -> int:
    """Import one push and write DIR/contacts.csv and DIR/problem.yaml."""
    check_output_dir(args.out)  # before the import's work (an OutputError: exit 2)
    try:
        profile = None if args.physics is None else load_profile(args.physics)
        opts = import_options(args, profile)
        imp = import_push(args.file, args.shape_file, opts)
        _log(describe(imp))
        files = write_import(imp, args.out, name=args.name, mu_c=mu_c_of(args, profile),
                             subsample=args.subsample, initial_pose=args.initial_pose,
                             profile=profile,
                             profile_path=None if profile is None else args.physics.resolve())
    except (MitPushError, OutlineError, MissingExtraError, ProfileError) as exc:
        _log(f"error: {exc}")
        return EXIT_BAD_INPUT
    if imp.detection.in_contact.sum() < MIN_GUESS_KNOTS and not args.initial_pose:
        _log(f"WARNING: fewer than {MIN_GUESS_KNOTS} rows in contact: without a first pose "
             "the guess needs that many knots, so `tactile-nlp solve` will refuse this log")
    for f in files:
        print(f)
    return EXIT_OK


def _log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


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
        "detect contact (probe-to-outline distance within --tolerance of the effective radius, "
        "and |F| >= --force-threshold where the force stream is live), and write "
        "OUT/contacts.csv and OUT/problem.yaml (mode P).")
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
                   "and c instead of per-push estimates")
    p.add_argument("--slide-angle-deg", type=_positive(float), default=10.0,
                   help="probe motion this far off the force line puts the force on the "
                   "friction cone's edge (contacts force)")
    p.add_argument("--normals", choices=("outline", "force"), default="outline",
                   help="with --contacts vicon: normals from the outline at the Vicon pose "
                   "(default) or the force direction (refused on a frozen force stream)")
    p.add_argument("--time-base", choices=("samples", "seconds"), default="samples",
                   help="log t: probe-stream sample index (default; a dropped row is a contact "
                   "loss) or seconds (the stream's timing jitter then reads as gaps)")
    p.add_argument("--probe-radius", type=_positive(float), default=NOMINAL_PROBE_RADIUS_MM,
                   help=f"nominal probe radius, mm (default {NOMINAL_PROBE_RADIUS_MM})")
    p.add_argument("--probe-offset", type=float, default=None, metavar="MM",
                   help="effective minus nominal radius, mm (default: the profile's, else 0 "
                   "with --contacts force; estimated per push from the Vicon with vicon)")
    p.add_argument("--tolerance", type=_positive(float), default=ContactDetection.tolerance_mm,
                   metavar="MM", help="contact band half-width around the effective radius")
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
    p.set_defaults(func=cmd_mit_push)


def register(subparsers: Any) -> None:
    """Add ``import <format>`` to the CLI."""
    p = subparsers.add_parser(
        "import", help="import a recording in a foreign format (contact log + problem file)",
        description="Convert a recording into the project's contact log (CSV) and a problem "
        "file that `tactile-nlp solve` runs.")
    sub = p.add_subparsers(dest="format", required=True, metavar="FORMAT")
    _add_mit_push(sub)
