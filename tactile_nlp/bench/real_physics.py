"""Real physics: how well the pushing model replays the MIT pushes, and which c, mu_c fit them.

For every push of the shared MIT subset (``<shared>/data/mit-push/h5``; shared = the env var
TACTILE_SHARED, else ``<repo>/../shared``, else ``/work/shared``):

1. import it (:func:`tactile_nlp.data.mit_push.import_push`, default settings) and write
   its contact log and problem file under ``--work`` (default ``out/real_physics``, not the
   repository);
2. dead reckoning: from the measured (Vicon) pose at the first contact row, integrate the
   model through every raw step of the resampled probe stream, as the simulator and the
   estimator's motion model do (:func:`tactile_nlp.model.mechanics.push_twist`, then
   ``step_pose``): contact ``probe_k - r n_k`` (outline normal at the measured pose),
   relative to the *predicted* pose, the step's mid normal, the probe displacement; a step
   pushes only when both of its rows are in contact; nominal physics: mu_c = 0.25, c of
   the outline under uniform pressure, r the nominal radius (4.745 mm) or the push's
   effective radius (nominal + measured offset);
3. figures per push: measured over predicted rotation (first to last contact row), final
   translation and rotation errors of the dead reckoning, the probe offset;
4. identification: a grid over c scale (c = scale * c_uniform), mu_c and the radius (nominal +
   a global offset, or each push's effective radius), chosen on half of the pushes (within
   each shape, alternate files by name) by the mean of (final rotation error in deg)^2 +
   (final translation error in mm)^2, and tested on the other half; once over all shapes and
   once per shape.

Writes the tables to ``--out`` (default results/real_physics.md). Usage:
``python benchmarks/real_physics.py [--shared DIR] [--work out/real_physics] [--out FILE]``.
Units: mm, rad (tables: degrees where named).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from tactile_nlp.data.mit_push import NOMINAL_MU_C, ImportedPush, ImportOptions, import_push
from tactile_nlp.model.mechanics import Twist, limit_surface_c, push_twist, step_normal, step_pose
from tactile_nlp.output.import_files import write_import

ROOT = Path(__file__).resolve().parents[2]
C_SCALES = np.round(np.arange(0.3, 1.6001, 0.05), 3)
MUS = np.round(np.arange(0.0, 1.0001, 0.05), 3)
RADIUS_OFFSETS = (-1.0, -0.5, 0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0)  # mm beyond nominal
MIN_ROTATION_DEG = 2.0  # rotation ratios only for pushes that turn at least this much


def shared_dir() -> Path:
    """TACTILE_SHARED, else <repo>/../shared, else /work/shared."""
    env = os.environ.get("TACTILE_SHARED")
    if env:
        return Path(env)
    beside = ROOT.parent / "shared"
    return beside if beside.is_dir() else Path("/work/shared")


def import_all(h5_dir: Path, work: Path | None) -> list[ImportedPush]:
    """Every push of the folder imported (and written under ``work`` if given); a push with
    fewer than 2 rows in contact is left out, with a note on stderr."""
    pushes = []
    for path in sorted(h5_dir.glob("*.h5")):
        imp = import_push(path, options=ImportOptions(contacts="vicon"))  # a study of the physics
        if imp.detection.in_contact.sum() < 2:
            print(f"{path.name}: fewer than 2 rows in contact, left out", file=sys.stderr)
            continue
        if work is not None:
            write_import(imp, work / path.stem)
        pushes.append(imp)
    return pushes


@dataclass(frozen=True)
class Physics:
    """Model parameters, each an array over M candidate settings (broadcast together)."""

    c_scale: np.ndarray  # (M,) c = c_scale * c_uniform(outline)
    mu_c: np.ndarray  # (M,) probe-object friction
    radius_offset: np.ndarray  # (M,) mm beyond nominal; NaN: the push's effective radius


def replay(imp: ImportedPush, physics: Physics) -> tuple[np.ndarray, np.ndarray]:
    """Dead reckoning over the push's contact span for M settings at once.

    Returns (predicted final poses (M, 3), measured final pose (3,)), from the measured pose
    at the first contact row to the last contact row.
    """
    rows = np.flatnonzero(imp.detection.in_contact)
    a, b = int(rows[0]), int(rows[-1])
    probe, normal = imp.streams.probe, imp.normal
    touching = imp.detection.in_contact
    nominal = imp.options.detection.probe_radius_mm
    off = np.where(np.isnan(physics.radius_offset), imp.detection.offset_mm, physics.radius_offset)
    radius = nominal + off
    c = physics.c_scale * float(limit_surface_c(imp.vertices))
    m = len(radius)
    x, y, th = (np.full(m, v) for v in imp.poses[a])
    n_step = step_normal(normal[a:b], normal[a + 1 : b + 1])
    for j, k in enumerate(range(a, b)):
        if not (touching[k] and touching[k + 1]):
            continue
        vp = probe[k + 1] - probe[k]
        cx = probe[k, 0] - radius * normal[k, 0]
        cy = probe[k, 1] - radius * normal[k, 1]
        tw = push_twist(cx - x, cy - y, n_step[j, 0], n_step[j, 1], vp[0], vp[1],
                        c, physics.mu_c).twist
        x, y, th = step_pose(x, y, th, Twist(tw.vx, tw.vy, tw.omega))
    return np.column_stack([x, y, th]), imp.poses[b].copy()


def one_step_rotation(imp: ImportedPush, mu_c: float = NOMINAL_MU_C) -> float:
    """Sum of the model's per-step rotation, each step from the measured pose (rad), with
    the nominal physics and the logged contacts (closest outline points)."""
    k = np.flatnonzero(imp.detection.in_contact[:-1] & imp.detection.in_contact[1:])
    q = imp.poses[k]
    r = imp.contact[k] - q[:, :2]
    n = step_normal(imp.normal[k], imp.normal[k + 1])
    vp = imp.streams.probe[k + 1] - imp.streams.probe[k]
    c = float(limit_surface_c(imp.vertices))
    tw = push_twist(r[:, 0], r[:, 1], n[:, 0], n[:, 1], vp[:, 0], vp[:, 1], c, mu_c).twist
    return float(np.sum(tw.omega))


@dataclass
class PushErrors:
    """Final dead-reckoning errors of one push for M settings."""

    name: str
    shape: str
    rot_measured: float  # rad, first to last contact row
    rot_predicted: np.ndarray  # (M,) rad
    trans_err_mm: np.ndarray  # (M,)
    rot_err_deg: np.ndarray  # (M,)
    travel_mm: float
    offset_mm: float
    rot_one_step: float  # rad

    def cost(self) -> np.ndarray:
        """(final rotation error in deg)^2 + (final translation error in mm)^2, per setting."""
        return self.rot_err_deg**2 + self.trans_err_mm**2


def push_errors(imp: ImportedPush, physics: Physics) -> PushErrors:
    """Dead-reckoning errors of one push for every setting in ``physics``."""
    pred, meas = replay(imp, physics)
    a = int(np.flatnonzero(imp.detection.in_contact)[0])
    rot_meas = float(meas[2] - imp.poses[a, 2])
    return PushErrors(
        name=imp.source.stem, shape=imp.shape or "?", rot_measured=rot_meas,
        rot_predicted=pred[:, 2] - imp.poses[a, 2],
        trans_err_mm=np.hypot(pred[:, 0] - meas[0], pred[:, 1] - meas[1]),
        rot_err_deg=np.degrees(np.abs(pred[:, 2] - meas[2])),
        travel_mm=float(np.hypot(*(meas[:2] - imp.poses[a, :2]))),
        offset_mm=imp.detection.offset_mm, rot_one_step=one_step_rotation(imp),
    )


def grid() -> tuple[Physics, list[tuple[float, float, float | None]]]:
    """Every (c scale, mu_c, radius offset or None = per-push effective radius)."""
    combos = [(s, mu, off) for s in C_SCALES for mu in MUS for off in (*RADIUS_OFFSETS, None)]
    phys = Physics(
        c_scale=np.array([s for s, _, _ in combos]),
        mu_c=np.array([mu for _, mu, _ in combos]),
        radius_offset=np.array([np.nan if o is None else o for _, _, o in combos]),
    )
    return phys, combos


def nominal_index(combos: list[tuple[float, float, float | None]], effective: bool) -> int:
    """Index of the nominal physics (scale 1, mu 0.25) with nominal or effective radius."""
    return combos.index((1.0, NOMINAL_MU_C, None if effective else 0.0))


def split(errors: list[PushErrors]) -> tuple[list[int], list[int]]:
    """Within each shape, alternate pushes (sorted by name) into train and test halves."""
    train, test = [], []
    for shape in sorted({e.shape for e in errors}):
        idx = sorted((i for i, e in enumerate(errors) if e.shape == shape),
                     key=lambda i: errors[i].name)
        train += idx[0::2]
        test += idx[1::2]
    return train, test


def _q(values: list[float] | np.ndarray, fmt: str = "{:.2f}") -> str:
    """median (quartiles) of values, or '-'."""
    v = np.asarray(values, dtype=float)
    if v.size == 0:
        return "-"
    q1, q2, q3 = np.percentile(v, [25, 50, 75])
    return f"{fmt.format(q2)} ({fmt.format(q1)}-{fmt.format(q3)})"


def ratios(errors: list[PushErrors], j: int) -> list[float]:
    """Measured over predicted rotation for pushes that turn >= MIN_ROTATION_DEG."""
    return [e.rot_measured / e.rot_predicted[j] for e in errors
            if abs(math.degrees(e.rot_measured)) >= MIN_ROTATION_DEG
            and abs(e.rot_predicted[j]) > 1e-9]


def nominal_table(errors: list[PushErrors], combos: list) -> list[str]:
    """Per shape: ratio, final errors (nominal and effective radius), probe offset."""
    jn, je = nominal_index(combos, False), nominal_index(combos, True)
    lines = [
        "| shape | pushes | measured / predicted rotation, r nominal | same, r effective "
        "| same, one step from the measured pose | final translation error (mm), r nominal "
        "| same, r effective | final rotation error (deg), r nominal | same, r effective "
        "| probe offset (mm) |",
        "|---|---:|---|---|---|---|---|---|---|---|",
    ]
    for shape in [*sorted({e.shape for e in errors}), "all"]:
        es = [e for e in errors if shape in ("all", e.shape)]
        one = [e.rot_measured / e.rot_one_step for e in es
               if abs(math.degrees(e.rot_measured)) >= MIN_ROTATION_DEG and e.rot_one_step]
        lines.append(
            f"| {shape} | {len(es)} | {_q(ratios(es, jn))} | {_q(ratios(es, je))} | {_q(one)} "
            f"| {_q([e.trans_err_mm[jn] for e in es], '{:.1f}')} "
            f"| {_q([e.trans_err_mm[je] for e in es], '{:.1f}')} "
            f"| {_q([e.rot_err_deg[jn] for e in es], '{:.1f}')} "
            f"| {_q([e.rot_err_deg[je] for e in es], '{:.1f}')} "
            f"| {_q([e.offset_mm for e in es])} |"
        )
    return lines


def identify(errors: list[PushErrors], subset: list[int], allowed: np.ndarray | None = None) -> int:
    """The grid setting with the lowest mean cost over ``subset`` (among ``allowed``)."""
    cost = np.mean([errors[i].cost() for i in subset], axis=0)
    if allowed is not None:
        cost = np.where(allowed, cost, np.inf)
    return int(np.argmin(cost))


def _label(combo: tuple[float, float, float | None]) -> str:
    s, mu, off = combo
    radius = "effective (per push)" if off is None else f"nominal {off:+.1f} mm"
    return f"c scale {s:.2f}, mu_c {mu:.2f}, radius {radius}"


def identification_table(errors: list[PushErrors], combos: list) -> list[str]:
    """Identified settings and their test errors: all shapes together (radius the effective
    one, or free), then per shape (effective radius)."""
    train, test = split(errors)
    jn = nominal_index(combos, True)
    effective = np.array([off is None for _, _, off in combos])
    lines = [
        "| fitted on | setting | test pushes | final translation error (mm), nominal -> fitted "
        "| final rotation error (deg), nominal -> fitted | measured / predicted rotation, "
        "nominal -> fitted |",
        "|---|---|---:|---|---|---|",
    ]
    groups = [("all shapes", train, test, effective), ("all shapes, radius free", train, test,
                                                        None)]
    groups += [(shape, [i for i in train if errors[i].shape == shape],
                [i for i in test if errors[i].shape == shape], effective)
               for shape in sorted({e.shape for e in errors})]
    for label, tr, te, allowed in groups:
        j = identify(errors, tr, allowed)
        es = [errors[i] for i in te]
        lines.append(
            f"| {label} ({len(tr)} pushes) | {_label(combos[j])} | {len(te)} "
            f"| {_q([e.trans_err_mm[jn] for e in es], '{:.1f}')} -> "
            f"{_q([e.trans_err_mm[j] for e in es], '{:.1f}')} "
            f"| {_q([e.rot_err_deg[jn] for e in es], '{:.1f}')} -> "
            f"{_q([e.rot_err_deg[j] for e in es], '{:.1f}')} "
            f"| {_q(ratios(es, jn))} -> {_q(ratios(es, j))} |"
        )
    return lines


def radius_table(errors: list[PushErrors], combos: list) -> list[str]:
    """How well the fitting half pins the radius: its best cost for each radius option."""
    train, _ = split(errors)
    cost = np.mean([errors[i].cost() for i in train], axis=0)
    lines = ["| radius | best c scale, mu_c | fitting-half cost (deg^2 + mm^2) |",
             "|---|---|---:|"]
    for off in (None, *RADIUS_OFFSETS):
        idx = [k for k, (_, _, o) in enumerate(combos) if o == off]
        k = idx[int(np.argmin(cost[idx]))]
        s, mu, _ = combos[k]
        radius = "effective (per push)" if off is None else f"nominal {off:+.1f} mm"
        lines.append(f"| {radius} | {s:.2f}, {mu:.2f} | {cost[k]:.1f} |")
    return lines


def per_push_table(errors: list[PushErrors], pushes: list[ImportedPush], combos: list) -> list[str]:
    """One row a push: contact rows, travel, rotations, nominal errors (effective radius)."""
    je = nominal_index(combos, True)
    lines = ["| push | rows in contact | travel (mm) | rotation measured (deg) | predicted "
             "| final translation error (mm) | final rotation error (deg) | offset (mm) "
             "| force samples repeated (%) | probe dt max / median |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for e, imp in zip(errors, pushes):
        short = e.name.replace("motion_surface=abs_shape=", "")
        dt = np.diff(imp.streams.t_s)
        lines.append(
            f"| {short} | {int(imp.detection.in_contact.sum())} of {len(imp.poses)} "
            f"| {e.travel_mm:.1f} | {math.degrees(e.rot_measured):+.1f} "
            f"| {math.degrees(e.rot_predicted[je]):+.1f} | {e.trans_err_mm[je]:.1f} "
            f"| {e.rot_err_deg[je]:.1f} | {e.offset_mm:+.2f} "
            f"| {100 * imp.force_frozen_fraction:.0f} | {dt.max() / np.median(dt):.1f} |")
    return lines


def frame_check(pushes: list[ImportedPush]) -> list[str]:
    """Per shape: the median probe-centre distance minus the nominal radius while the object
    moves, with the outline turned by the default quarter turn and without it."""
    lines = ["| shape | pushes | quarter turn (default): median, range of per-push medians (mm) "
             "| no turn: same |", "|---|---:|---|---|"]
    rows: dict[str, tuple[list[float], list[float]]] = {}
    for imp in pushes:
        unturned = replace(imp.options, outline_yaw_offset=0.0,
                           detection=replace(imp.options.detection, probe_offset_mm=0.0))
        other = import_push(imp.source, imp.outline_source, unturned)
        turned_gap, plain_gap = [], []
        for p, out in ((imp, turned_gap), (other, plain_gap)):
            moving = p.detection.moving
            if moving.any():
                out.append(float(np.median(p.detection.gap_mm[moving])))
        t, n = rows.setdefault(imp.shape or "?", ([], []))
        t += turned_gap
        n += plain_gap
    for shape, (t, n) in sorted(rows.items()):
        lines.append(f"| {shape} | {len(t)} | {np.median(t):+.2f} ({min(t):+.2f} to {max(t):+.2f}) "
                     f"| {np.median(n):+.2f} ({min(n):+.2f} to {max(n):+.2f}) |")
    return lines


def findings(errors: list[PushErrors], combos: list) -> list[str]:
    """The headline figures, in words (all computed here)."""
    jn, je = nominal_index(combos, False), nominal_index(combos, True)
    train, test = split(errors)
    effective = np.array([off is None for _, _, off in combos])
    j = identify(errors, train, effective)
    te = [errors[i] for i in test]
    offsets = [e.offset_mm for e in errors]
    s, mu, _ = combos[j]
    return [
        "- Nominal physics under-predicts the rotation: measured / predicted "
        f"{_q(ratios(errors, jn))} over the pushes that turn (r nominal; "
        f"{_q(ratios(errors, je))} with the effective radius); dead reckoning ends "
        f"{_q([e.trans_err_mm[je] for e in errors], '{:.1f}')} mm and "
        f"{_q([e.rot_err_deg[je] for e in errors], '{:.1f}')} deg from the Vicon pose.",
        f"- Probe offset (effective minus nominal radius, per push): median "
        f"{np.median(offsets):+.2f} mm, range {min(offsets):+.2f} to {max(offsets):+.2f} mm; "
        "the radius hardly matters to the motion (table below).",
        f"- Fitted on half the pushes (effective radius): c scale {s:.2f}, mu_c {mu:.2f}; on the "
        "other half the final rotation error goes from "
        f"{_q([e.rot_err_deg[je] for e in te], '{:.1f}')} to "
        f"{_q([e.rot_err_deg[j] for e in te], '{:.1f}')} deg, the translation error from "
        f"{_q([e.trans_err_mm[je] for e in te], '{:.1f}')} to "
        f"{_q([e.trans_err_mm[j] for e in te], '{:.1f}')} mm.",
    ]


def report(errors: list[PushErrors], pushes: list[ImportedPush], combos: list,
           command: str, seconds: float) -> str:
    """The markdown of results/real_physics.md."""
    n_turn = sum(abs(math.degrees(e.rot_measured)) >= MIN_ROTATION_DEG for e in errors)
    text = [
        "# Real physics: the pushing model on the MIT pushes",
        "",
        f"Command: `{command}` ({seconds:.0f} s). Data: {len(errors)} pushes of the shared MIT "
        "subset, imported with the default settings of `tactile-nlp import mit-push` "
        "(README, *Importing MIT pushes*). Method: the docstring of benchmarks/real_physics.py.",
        "",
        *findings(errors, combos),
        "",
        "Dead reckoning from the measured first pose along the measured probe path, nominal "
        f"physics (mu_c = {NOMINAL_MU_C}, c of the outline under uniform pressure). Medians "
        f"(quartiles) over pushes; rotation ratios over the {n_turn} pushes that turn at least "
        f"{MIN_ROTATION_DEG:g} deg. 'r nominal': contacts at probe - 4.745 mm x normal; "
        "'r effective': at the push's effective radius (the logged contact points); 'one step': "
        "each step from the measured pose instead of the predicted one.",
        "",
        *nominal_table(errors, combos),
        "",
        "## Identification: c scale, mu_c and radius fitted on half the pushes, tested on the "
        "other half",
        "",
        f"Grid: c scale {C_SCALES[0]:g}-{C_SCALES[-1]:g} step 0.05, mu_c {MUS[0]:g}-{MUS[-1]:g} "
        "step 0.05, radius nominal + {" + ", ".join(f"{o:g}" for o in RADIUS_OFFSETS)
        + "} mm or each push's effective radius; cost: the mean of (final rotation error, "
        "deg)^2 + (final translation error, mm)^2 over the fitting half. Halves: within each "
        "shape, alternate files sorted by name. 'nominal' = scale 1, mu_c 0.25, effective "
        "radius.",
        "",
        *identification_table(errors, combos),
        "",
        "The radius is hardly identified: the fitting half's best cost for each radius option "
        "(all shapes):",
        "",
        *radius_table(errors, combos),
        "",
        "## Frames: the outline's quarter turn",
        "",
        "Probe-centre distance to the outline minus the nominal radius over the rows where the "
        "object moves (pushes that move), with the outline in the Vicon frame turned by the "
        "importer's default quarter turn, and without it (below -4.745 mm: the probe centre "
        "is inside the outline). ellip1 and rect1 look the same under a quarter turn:",
        "",
        *frame_check(pushes),
        "",
        "## Per push (nominal physics, effective radius)",
        "",
        *per_push_table(errors, pushes, combos),
        "",
    ]
    return "\n".join(text)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], allow_abbrev=False)
    parser.add_argument("--shared", type=Path, default=None, help="shared folder (see doc)")
    parser.add_argument("--work", type=Path, default=ROOT / "out" / "real_physics",
                        help="where the imported logs and problem files go")
    parser.add_argument("--out", type=Path, default=ROOT / "results" / "real_physics.md")
    args = parser.parse_args(argv)
    h5_dir = (args.shared or shared_dir()) / "data" / "mit-push" / "h5"
    if not h5_dir.is_dir():
        print(f"error: {h5_dir}: no such folder (set TACTILE_SHARED or --shared)",
              file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    pushes = import_all(h5_dir, args.work)
    physics, combos = grid()
    errors = []
    for i, imp in enumerate(pushes):
        errors.append(push_errors(imp, physics))
        print(f"[{i + 1}/{len(pushes)}] {imp.source.stem}", file=sys.stderr, flush=True)
    command = "python benchmarks/real_physics.py" + "".join(f" {a}" for a in (argv or []))
    text = report(errors, pushes, combos, command, time.perf_counter() - t0)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text, encoding="utf-8")
    print(args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
