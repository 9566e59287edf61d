"""The files of an imported recording: its contact log (``contacts.csv``), a problem file
that ``tactile-nlp solve`` runs (``problem.yaml``, its header saying where every number came
from) and, if asked, its figure (``import.png``, :mod:`tactile_nlp.output.import_figures`),
written together into the output folder."""

from __future__ import annotations

import json
import math
import textwrap
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from tactile_nlp.base.fileio import staged_outputs
from tactile_nlp.config.physics_profile import (
    CONE_SCALE_DOUBT_DEG,
    OFFSET_BOUND_MAX_MM,
    OFFSET_BOUND_SDS,
    PhysicsProfile,
)
from tactile_nlp.config.problem import problem_from_dict
from tactile_nlp.data.contact_log import save_csv
from tactile_nlp.data.force_contacts import NOMINAL_MU_C, ForceContactSettings
from tactile_nlp.data.mit_push import ImportedPush, MitPushError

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
# the tracker's window for a real push (mode P: only poses in it): 10 knots. On 7 MIT pushes
# outside benchmarks/online.py's set, the translation RMSE of W = 10 was that of W = 20
# within -8 % .. +2 % (median -6 %), at half the time an update (docs/online.md)
REAL_PUSH_ONLINE: dict[str, Any] = {"window_knots": 10}


def default_subsample(n_rows: int) -> int:
    """About ``KNOTS_TARGET`` knots (every row for short logs)."""
    return max(1, n_rows // KNOTS_TARGET)


def problem_dict(
    imp: ImportedPush, name: str, mu_c: float, subsample: int, initial_pose: bool,
    profile: PhysicsProfile | None = None, profile_path: Path | None = None,
) -> dict[str, Any]:
    """The problem file's content (mode P: the outline is known, the poses are estimated),
    with the estimator settings :data:`REAL_PUSH_ESTIMATION` for real pushes; with a physics
    ``profile``, c (as its c_scale) and mu_c known at its values (the probe offset is in
    the contacts and the radius already) instead of estimated per push; a profile with a
    model-error level (``profile_path``) widens the pose bands by it."""
    est: dict[str, Any] = {"mode": "P", "subsample": subsample, **REAL_PUSH_ESTIMATION}
    if profile is not None and profile.model_error is not None and profile_path is not None:
        est["uncertainty"] = {"model_error": str(profile_path)}  # the rig's level
    if profile is not None and profile.physics:
        est["limit_surface"] = "shape"
        est["friction_mu_c"] = float(profile.mu_c)
        est["physics"] = {"c": "known", "mu_c": "known", "probe_offset": "known",
                          "c_scale": float(profile.c_scale)}
        if imp.options.contacts != "vicon":
            _probe_contacts(est, profile)
    if initial_pose:
        est["initial_guess"] = {"pose": first_pose(imp)}
    return {
        "name": name,
        "probe": {"radius": round(imp.effective_radius_mm, 4)},
        "friction": {"mu_s": mu_c, "mu_c": mu_c},
        "object": {"polygon": [[float(x), float(y)] for x, y in imp.vertices]},
        "data": {"log": "contacts.csv"},
        "estimation": est,
        "online": dict(REAL_PUSH_ONLINE),
    }


# the probe offset's sd between pushes where the profile does not give it (calibrate gives
# it with its cross-validation): the MIT pushes' offsets span about 2.6 mm (the dataset's notes)
OFFSET_PRIOR_SD_MM = 1.0


def _probe_contacts(est: dict[str, Any], profile: PhysicsProfile) -> None:
    """Contacts from the probe (the contact and normal functions of the pose in the NLP),
    with the profile: each push's own
    offset a bounded variable around the profile's (already in the radius) with the
    between-push sd as its prior (``OFFSET_PRIOR_SD_MM`` where the profile has none), and
    the friction-cone term through a Cauchy loss at the profile's scale (5 deg where it has
    none) (results/real_truthfree.md: better on held-out pushes by median and
    worst case than the force's normals)."""
    sd = profile.offset_spread_mm() or OFFSET_PRIOR_SD_MM
    est["contacts"] = "probe"
    est["cone_robust"] = "cauchy"
    est["cone_scale_deg"] = round(profile.cone_scale_deg() or 5.0, 3)
    bound = round(min(OFFSET_BOUND_SDS * sd, OFFSET_BOUND_MAX_MM), 3)
    sd = min(sd, bound)  # a prior wider than the bounds says nothing the bounds do not
    est["physics"].update({"probe_offset": "free", "probe_offset_mm": 0.0,
                           "probe_offset_bounds_mm": [-bound, bound]})
    est["weights"] = {**est.get("weights", {}), "offset_prior": round(1.0 / sd**2, 4)}


def import_notes(profile: PhysicsProfile | None) -> list[str]:
    """What the import made of a profile's between-push numbers that are out of the range
    real pushes give (the offset bounds clipped; a cone scale said): in the problem file
    and on stderr."""
    sd = None if profile is None else profile.offset_spread_mm()
    cone = None if profile is None else profile.cone_scale_deg()
    out = [] if profile is None or not profile.undecided() else [profile.undecided_note()]
    if sd is not None and OFFSET_BOUND_SDS * sd > OFFSET_BOUND_MAX_MM:
        out.append(
            f"the profile's probe offset spread between pushes, {sd:.3g} mm, would bound this "
            f"push's offset at +-{OFFSET_BOUND_SDS * sd:.3g} mm ({OFFSET_BOUND_SDS:g} sd); "
            f"clipped to +-{OFFSET_BOUND_MAX_MM:g} mm (the estimator's offset bounds; real "
            "offsets span about 2.6 mm): a spread that wide is not one of pushes but of "
            "calibration folds that disagree (check the profile's cross_validation)")
    if cone is not None and cone > CONE_SCALE_DOUBT_DEG:
        out.append(f"the profile's cone scale {cone:.3g} deg is far above the 3.7-6.8 deg "
                   "calibrated on real pushes (docs/real-robots.md): its joint solution "
                   "leaves many rows far outside the friction cone (check the profile)")
    return out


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
    f = _force_settings(imp)
    how = (f"  normals from the sensor's torque (the friction angle asin(tz / r|F|), "
           f"+-{f.torque_window} rows, {_tare_words(imp)}, inside the cone of mu_c {f.mu_c:g});"
           if o.normals == "force_torque" else
           f"  normals by the friction-cone model (mu_c {f.mu_c:g}, cone edge at "
           f"{f.slide_angle_deg:g} deg of probe motion off the force line);")
    lines = ["contacts: force (truth-free): contact where |F| >= "
             f"{f.force_threshold_n:g} N and the probe does not retreat;", how,
             "  contact = probe - r n; the Vicon pose only as true_* and the first pose."]
    if profile_path is not None:
        lines.append(f"physics: the profile {profile_path} (c_scale, mu_c, probe offset, "
                     "where it calibrated them; its model-error level, where it has one).")
    return lines


def _tare_words(imp: ImportedPush) -> str:
    """How the torque's zero was set, for the problem file's comment."""
    if imp.torque_tare is None:
        return "tared"
    zero, rows = imp.torque_tare
    if rows < _force_settings(imp).torque_zero_rows:
        return f"not tared: {rows} rows without force, the zero taken as 0"
    return f"tared at {zero:+.3g} N mm from {rows} rows without force"


def _force_settings(imp: ImportedPush) -> ForceContactSettings:
    """The force-contact settings the import used (its options', else the defaults at its
    detection threshold)."""
    o = imp.options
    return o.force or ForceContactSettings(force_threshold_n=o.detection.force_threshold_n)


def torque_tare_warning(imp: ImportedPush) -> str | None:
    """Where the torque's normals had too few rows without force to tare the sensor's zero
    (a push that starts under a preload): the zero is 0 and a sensor offset turns every
    normal by asin(offset / r|F|); None where it was tared (or no torque was read)."""
    if imp.torque_tare is None:
        return None
    _, rows = imp.torque_tare
    s = _force_settings(imp)
    if rows >= s.torque_zero_rows:
        return None
    return (f"the torque's zero is not tared: {rows} rows have |F| below "
            f"{s.torque_zero_n:g} N (at least {s.torque_zero_rows} needed; this push starts "
            "under force), so the zero is taken as 0 N mm and a sensor offset turns the "
            "torque's normals (record a moment without contact before the push)")


def _header(imp: ImportedPush, profile_path: Path | None = None,
            offset_from: str | None = None) -> list[str]:
    s = imp.summary()
    o = imp.options
    cx, cy = imp.outline_centroid
    how = offset_from or ("estimated" if s["probe_offset_estimated"] else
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
        *([f"data.log probe_x, probe_y: the logged probe positions + ({o.probe_shift_mm[0]:+.3f}, "
           f"{o.probe_shift_mm[1]:+.3f}) mm,", "  the rig's probe shift (the probe frame's offset "
           "from the first pose's frame" + (", from the profile)." if profile_path is not None
                                            else ", --probe-shift).")]
          if any(o.probe_shift_mm) else []),
        "estimation: soft motion, G 10, L 1000, "
        + ("c and mu_c known at the profile's values;" if profile_path is not None
           else "c estimated (staged):"),
        "  the settings for real pushes of results/real.md (the paper's hard motion from the "
        "schema: motion: hard).",
        "estimation.initial_guess.pose: the Vicon pose (centroid frame, mm, rad) at the first "
        "row in contact,",
        "  as vision at the start would give it; mode P holds the first knot there "
        "(initial_guess.hold_pose).",
    ]


PROBLEM_FILE = "problem.yaml"  # the problem that `tactile-nlp solve` runs
IMPORT_RECORD = "import.json"  # the push file and the import's options (an import again)
IMPORT_FIGURE = "import.png"  # the import's figure (output.import_figures)
IMPORT_FILES = ("contacts.csv", PROBLEM_FILE, IMPORT_RECORD, IMPORT_FIGURE)  # what it writes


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
    record: dict[str, Any] | None = None,
    figure: bool = False,
    offset_from: str | None = None,
) -> tuple[Path, ...]:
    """Write OUT/contacts.csv and OUT/problem.yaml (validated before writing), and with
    ``figure`` OUT/import.png; with ``initial_pose``, the first recorded pose as
    ``estimation.initial_guess.pose``; with ``record`` (the push file and the import's
    options), OUT/import.json, so that the same import can be made again with a profile
    (``calibrate --level-as-import``). ``offset_from``: where the probe offset came from, for
    the problem file's comment (None: estimated, else the profile's where a profile is
    given, else given). The files written: the csv, the yaml, then the record and the
    figure where written."""
    log = imp.contact_log()
    n_contact = int(log.in_contact.sum())
    if n_contact < 2:
        raise MitPushError(f"{imp.source}: {n_contact} rows in contact: nothing to write")
    name = name or imp.source.stem
    sub = subsample or default_subsample(n_contact)
    d = problem_dict(imp, name, mu_c, sub, initial_pose, profile, profile_path)
    problem_from_dict(d, str(out / "problem.yaml"), base_dir=out)
    header = _header(imp, profile_path, offset_from)
    header = header if initial_pose else header[:-2]
    e = d["estimation"]
    if e.get("contacts") == "probe":
        lo, hi = e["physics"]["probe_offset_bounds_mm"]
        header += [
            "estimation.contacts: probe: the contact and normal are functions of the pose in "
            "the NLP; this push's",
            f"  own probe offset is estimated within [{lo:g}, {hi:g}] mm of the profile's "
            f"(prior weight {e['weights']['offset_prior']:g} mm^-2:",
            "  the profile's spread between pushes); the force inside the friction cone, "
            f"Cauchy loss at {e['cone_scale_deg']:g} deg."]
        for n in import_notes(profile):
            header += textwrap.wrap("note: " + n, 100, subsequent_indent="  ")
    text = "".join(f"# {line}\n" for line in header)
    text += yaml.safe_dump(d, sort_keys=False, default_flow_style=None, width=100)
    with staged_outputs(out, IMPORT_FILES) as stage:
        save_csv(log, stage / "contacts.csv")
        (stage / "problem.yaml").write_text(text, encoding="utf-8")
        if record is not None:
            (stage / IMPORT_RECORD).write_text(json.dumps(record, indent=1) + "\n",
                                               encoding="utf-8")
        if figure:
            from tactile_nlp.output.import_figures import plot_import

            plot_import(stage / IMPORT_FIGURE, imp)
    return (out / "contacts.csv", out / PROBLEM_FILE,
            *([out / IMPORT_RECORD] if record is not None else []),
            *([out / IMPORT_FIGURE] if figure else []))


def describe(imp: ImportedPush, offset_from: str | None = None) -> str:
    """One paragraph for stderr: what was detected (``offset_from``: where the probe offset
    came from; None: estimated or given)."""
    s = imp.summary()
    text = (f"{imp.source.name}: {s['rows']} probe samples, {s['in_contact']} in contact "
            f"({s['contact_segments']} contact segments)")
    if s["in_contact"]:
        text += (f"; push {s['push_length_mm']:.1f} mm, object travel "
                 f"{s['object_travel_mm']:.1f} mm, rotation "
                 f"{math.degrees(s['object_rotation_rad']):+.1f} deg")
    how = offset_from or ("estimated" if s["probe_offset_estimated"] else "given")
    text += (f"; probe offset {s['probe_offset_mm']:+.2f} mm ({how}; effective radius "
             f"{s['effective_radius_mm']:.3f} mm); force stream "
             + ("frozen (not used)" if s["force_frozen"] else "live"))
    return text + "".join(f"\n  note: {n}" for n in imp.notes)
