"""Does the sensor's torque give the friction angle? The normal from (fx, fy, tz), tested.

    nice -n 10 python benchmarks/real_torque.py --out results/real_torque.md

A study that uses the truth only to evaluate. The MIT ``ft_wrench`` stream is
``[t, fx N, fy N, tz N m]``. For a round probe of radius r whose axis is the sensor's z
axis, the force F (object on probe) acts at the contact point ``c = p - r n`` (n the outward
normal, object -> probe), so ``tz = (c - p) x F = -r |F| sin(a)``, a the signed angle from
n to F: ``a = -asin(tz / (r |F|))`` and ``n = F/|F|`` turned by ``-a``, sticking or sliding,
with no stick/slide model. Each live-force push (rect1's stream is frozen) is imported with
``--contacts vicon`` (the outline normal at the Vicon pose: the reference, evaluation only)
and, on its contact rows, each truth-free normal is compared with that reference:

- the force direction; the import's friction-cone normal (``cone_normals``: mu_c 0.25, the
  slip side from the probe's motion, the default settings);
- the torque normal above, per row (r the nominal 4.745 mm), and with F and tz averaged
  over +-``--window`` rows; and with a rig constant: a torque bias ``b`` (N mm, tz - b) and
  a lever gain ``g`` (the sensor's lever r_t = g r) fitted on the other half's pushes
  against their reference (a rig calibration, as ``calibrate`` sizes the probe shift), and
  the bias alone from the rows without force (no reference at all); and the import's
  ``--normals force_torque`` (``torque_normals``: that tare, the moving mean, the angle
  kept inside the nominal friction cone, atan(0.25)).

Also per push: the friction angle's correlation (torque-predicted against the reference,
over the contact rows) and the torque's noise (the standard deviation of tz on rows with
|F| < 0.2 N, and of the residual of tz against the reference torque ``(c_v - p) x F``);
the torque's reference point: a least-squares fit of ``tz = (c_v - p) x F + b + e x F``
pooled per shape (e the sensor axis's offset from the probe centre, world frame, mm).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from tactile_nlp.data.force_contacts import (
    ForceContactSettings,
    cone_normals,
    torque_normals,
)
from tactile_nlp.data.mit_push import (
    NOMINAL_PROBE_RADIUS_MM,
    ImportOptions,
    force_frozen_fraction,
    import_push,
    read_push,
)

H5 = Path("/work/shared/data/mit-push/h5")
QUIET_N = 0.2  # |F| below this: no contact, the torque's zero


def signed(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Signed angle (R,) from the rows of a to those of b, rad."""
    return np.arctan2(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0], np.sum(a * b, axis=1))


def rotate(u: np.ndarray, ang: np.ndarray) -> np.ndarray:
    c, s = np.cos(ang), np.sin(ang)
    return np.column_stack([c * u[:, 0] - s * u[:, 1], s * u[:, 0] + c * u[:, 1]])


def smooth(x: np.ndarray, w: int) -> np.ndarray:
    """Moving mean over +-w rows (shorter at the ends), per column."""
    if w <= 0:
        return x
    x2 = x.reshape(len(x), -1)
    c = np.vstack([np.zeros((1, x2.shape[1])), np.cumsum(x2, axis=0)])
    i = np.arange(len(x))
    a, b = np.clip(i - w, 0, len(x)), np.clip(i + w + 1, 0, len(x))
    return ((c[b] - c[a]) / (b - a)[:, None]).reshape(x.shape)


def torque_angle(force: np.ndarray, tz: np.ndarray, r: float) -> np.ndarray:
    """The friction angle a (R,) from n to F: ``-asin(tz / (r |F|))`` (clipped)."""
    mag = np.hypot(force[:, 0], force[:, 1])
    return -np.arcsin(np.clip(tz / (r * mag), -1.0, 1.0))


def load(f: Path) -> dict:
    """One push's contact rows: force, tz (N mm), probe, Vicon contact and normal, cone normal."""
    raw = read_push(f)
    imp = import_push(f, options=ImportOptions(contacts="vicon"))
    s = imp.streams
    tk = raw.tip_pose[s.sample, 0]
    ft = raw.ft_wrench
    tz = 1000.0 * np.interp(tk, ft[:, 0], ft[:, 3])
    cone, _ = cone_normals(s.probe, s.force, ForceContactSettings())
    c = imp.detection.in_contact
    mag = np.hypot(*s.force.T)
    quiet = mag < QUIET_N
    return {"name": f.stem, "shape": imp.shape, "v": imp.push_params.get("v", math.nan),
            "rows": c, "F": s.force, "tz": tz, "probe": s.probe, "nv": imp.normal,
            "cv": imp.contact, "cone": cone, "quiet_tz": tz[quiet],
            "gap": imp.detection.gap_mm,
            "tip_yaw_range_deg": math.degrees(float(np.ptp(raw.tip_pose[:, 3])))}


def ref_torque(p: dict) -> np.ndarray:
    """The torque (N mm, R) the force would give about the probe centre at the Vicon contact."""
    d = p["cv"] - p["probe"]
    return d[:, 0] * p["F"][:, 1] - d[:, 1] * p["F"][:, 0]


def normal_errors(p: dict, w: int, bias: float, gain: float) -> dict[str, np.ndarray]:
    """|angle| (deg, contact rows) of each truth-free normal from the Vicon normal; and the
    torque-predicted and reference friction angles (deg)."""
    c = p["rows"]
    F, tz, nv = p["F"], p["tz"], p["nv"]
    fh = F / np.hypot(*F.T)[:, None]
    r = NOMINAL_PROBE_RADIUS_MM
    Fs, tzs = smooth(F, w), smooth(tz, w)
    fhs = Fs / np.hypot(*Fs.T)[:, None]
    out = {"force": signed(fh, nv), "cone": signed(p["cone"], nv)}
    a_raw = torque_angle(F, tz, r)
    out["torque"] = signed(rotate(fh, -a_raw), nv)
    a_s = torque_angle(Fs, tzs, r)
    out["torque_smooth"] = signed(rotate(fhs, -a_s), nv)
    a_c = torque_angle(Fs, tzs - bias, gain * r)
    out["torque_rig"] = signed(rotate(fhs, -a_c), nv)
    zb = float(np.median(p["quiet_tz"])) if len(p["quiet_tz"]) else 0.0
    a_z = torque_angle(Fs, tzs - zb, r)
    out["torque_zero"] = signed(rotate(fhs, -a_z), nv)
    # the import's normals force_torque (the importer's own function): tared on the rows
    # without force, the moving mean, inside the nominal cone
    nt, _ = torque_normals(F, tz, r, ForceContactSettings(torque_window=w))
    out["torque_cone"] = signed(nt, nv)
    out = {k: np.degrees(v[c]) for k, v in out.items()}
    out["a_pred"] = np.degrees(a_c[c])
    out["a_ref"] = np.degrees(signed(nv, fh)[c])
    return out


def fit_rig(pushes: list[dict], w: int) -> tuple[float, float]:
    """Torque bias b (N mm) and lever gain g over the pushes' contact rows, least squares of
    ``tz_s = g * (reference torque of the smoothed force) + b`` (a rig calibration that reads
    the calibration pushes' reference)."""
    ys, xs = [], []
    for p in pushes:
        c = p["rows"]
        q = dict(p, F=smooth(p["F"], w))
        xs.append(ref_torque(q)[c])
        ys.append(smooth(p["tz"], w)[c])
    x, y = np.concatenate(xs), np.concatenate(ys)
    A = np.column_stack([x, np.ones_like(x)])
    (g, b), *_ = np.linalg.lstsq(A, y, rcond=None)
    return float(b), float(g)


def offset_fit(pushes: list[dict]) -> tuple[float, float, float, float]:
    """Pooled fit ``tz = k * ref + b + e x F``: (k, b N mm, e_x mm, e_y mm)."""
    rows = []
    for p in pushes:
        c = p["rows"]
        F = p["F"][c]
        rows.append(np.column_stack([ref_torque(p)[c], np.ones(c.sum()), -F[:, 1], F[:, 0],
                                     p["tz"][c]]))
    m = np.vstack(rows)
    coef, *_ = np.linalg.lstsq(m[:, :4], m[:, 4], rcond=None)
    return tuple(float(v) for v in coef)  # type: ignore[return-value]


def med_abs(x: np.ndarray) -> float:
    return float(np.median(np.abs(x))) if len(x) else math.nan


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--window", type=int, default=5, help="+- rows of the moving mean")
    args = ap.parse_args()
    files = [f for f in sorted(H5.glob("*.h5"))
             if force_frozen_fraction(read_push(f).ft_wrench) <= 0.5]
    pushes = [load(f) for f in files]
    pushes = [p for p in pushes if p["rows"].sum() >= 20]
    halves = {"A": pushes[0::2], "B": pushes[1::2]}
    rig = {h: fit_rig(halves[h], args.window) for h in halves}
    keys = ("force", "cone", "torque", "torque_smooth", "torque_zero", "torque_rig",
            "torque_cone")
    per = []
    for h, other in (("A", "B"), ("B", "A")):
        b, g = rig[other]
        for p in halves[h]:
            e = normal_errors(p, args.window, b, g)
            res = p["tz"][p["rows"]] - ref_torque(p)[p["rows"]]
            cor = (float(np.corrcoef(e["a_pred"], e["a_ref"])[0, 1])
                   if np.std(e["a_ref"]) > 0 else math.nan)
            per.append({"p": p, "err": {k: med_abs(e[k]) for k in keys}, "corr": cor,
                        "a_ref": float(np.median(e["a_ref"])),
                        "a_pred": float(np.median(e["a_pred"])),
                        "quiet_sd": float(np.std(p["quiet_tz"])) if len(p["quiet_tz"]) > 5
                        else math.nan,
                        "quiet_med": float(np.median(p["quiet_tz"])) if len(p["quiet_tz"]) > 5
                        else math.nan,
                        "res_sd": float(np.std(res)),
                        # the contact point's error of the torque normal: tangential (the
                        # normal's angle at the probe radius) and radial (the probe's gap to
                        # the outline at the Vicon pose, beyond the nominal radius)
                        "tangential_mm": float(np.median(NOMINAL_PROBE_RADIUS_MM * np.abs(
                            np.sin(np.radians(e["torque_cone"]))))),
                        "gap_median_mm": float(np.median(p["gap"][p["rows"]])),
                        "gap_sd_mm": float(np.std(p["gap"][p["rows"]])),
                        "rF": float(np.median(NOMINAL_PROBE_RADIUS_MM
                                              * np.hypot(*p["F"][p["rows"]].T)))})
    lines = write(per, keys, rig, pushes, args)
    args.out.write_text("\n".join(lines) + "\n")
    print("\n".join(lines[:40]))
    return 0


LABEL = {"force": "force direction", "cone": "friction cone (the import's)",
         "torque": "torque, per row", "torque_smooth": "torque, moving mean",
         "torque_zero": "torque, mean, zero from the rows without force",
         "torque_rig": "torque, mean, rig bias and gain of the other half",
         "torque_cone": "**the import's force_torque**: torque, mean, zero, in the nominal cone"}


def write(per: list[dict], keys: tuple, rig: dict, pushes: list[dict],
          args: argparse.Namespace) -> list[str]:
    """The results file's lines."""
    lines = ["# The normal from the sensor's torque against the Vicon normal", "",
             f"Command: `nice -n 10 python benchmarks/real_torque.py --out {args.out}"
             + (f" --window {args.window}" if args.window != 5 else "") + "`. Method: the "
             "docstring of benchmarks/real_torque.py (the truth only evaluates).", "",
             f"{len(per)} live-force pushes with at least 20 contact rows; moving mean over "
             f"+-{args.window} rows. Rig constants (tz = g (c - p) x F + b, fitted on a half's "
             "reference): " + "; ".join(f"half {h}: b {b:+.2f} N mm, g {g:.2f}"
                                         for h, (b, g) in rig.items()) + ".", "",
             "## Angle of each truth-free normal from the Vicon normal (deg)", "",
             "Per push the median |angle| over its contact rows; per shape the median (and the "
             "worst push) of those.", "",
             "| shape | pushes | " + " | ".join(LABEL[k] for k in keys) + " |",
             "|---|---:|" + "---|" * len(keys)]
    shapes = sorted({q["p"]["shape"] for q in per}) + ["all"]
    for s in shapes:
        sel = [q for q in per if s in ("all", q["p"]["shape"])]
        cells = []
        for k in keys:
            v = np.array([q["err"][k] for q in sel])
            cells.append(f"{np.median(v):.2f} ({np.max(v):.2f})")
        lines.append(f"| {s} | {len(sel)} | " + " | ".join(cells) + " |")
    wins = sum(q["err"]["torque_cone"] < q["err"]["cone"] for q in per)
    lines += ["", f"The import's force_torque normal is closer to the Vicon normal than the "
              f"cone's on {wins} of {len(per)} pushes.", "",
              "## The friction angle and the torque's noise", "",
              "a: the signed angle from the Vicon normal to the force (reference) and the "
              "torque's prediction (rig constants), per push the median over its contact rows; "
              "corr: their correlation over the push's rows; quiet tz: the torque on the rows "
              "with |F| < 0.2 N (median, sd: the sensor's zero and noise); residual sd: of tz "
              "against the reference torque (c_v - p) x F; r|F|: the median torque a 90 deg "
              "angle would give (1 N mm of tz is about 57/r|F| deg).", ""]
    corr = np.array([q["corr"] for q in per])
    ar = np.array([q["a_ref"] for q in per])
    ap_ = np.array([q["a_pred"] for q in per])
    lines += [f"- correlation of the per-push median angles (torque against reference): "
              f"{np.corrcoef(ar, ap_)[0, 1]:.2f}; median |difference| "
              f"{np.median(np.abs(ar - ap_)):.2f} deg; within-push row correlation: median "
              f"{np.nanmedian(corr):.2f} (quartiles {np.nanpercentile(corr, 25):.2f}-"
              f"{np.nanpercentile(corr, 75):.2f})",
              "- quiet tz: median of the pushes' medians "
              f"{np.nanmedian([q['quiet_med'] for q in per]):+.2f} N mm, sd "
              f"{np.nanmedian([q['quiet_sd'] for q in per]):.2f} N mm; residual sd on contact "
              f"{np.median([q['res_sd'] for q in per]):.2f} N mm; r|F| "
              f"{np.median([q['rF'] for q in per]):.1f} N mm",
              "- the probe's yaw over a push (tip_pose): at most "
              f"{max(p['tip_yaw_range_deg'] for p in pushes):.2f} deg (the sensor does not "
              "turn: a sensor-frame offset is a world-frame constant)", ""]
    lines += ["What is left of the contact point's error with the torque normals: the "
              "tangential part (r |sin| of the normal's angle, per push the median over its "
              "rows) against the radial part, the probe's gap to the outline at the Vicon pose "
              "beyond the nominal radius (a profile's single offset takes out one constant; "
              "its spread within a push and between pushes stays):", "",
              f"- tangential: median {np.median([q['tangential_mm'] for q in per]):.2f} mm "
              f"(worst push {np.max([q['tangential_mm'] for q in per]):.2f})",
              f"- radial: the push's median gap {np.median([q['gap_median_mm'] for q in per]):+.2f}"
              f" mm (between pushes: sd {np.std([q['gap_median_mm'] for q in per]):.2f}, range "
              f"{np.min([q['gap_median_mm'] for q in per]):+.2f} to "
              f"{np.max([q['gap_median_mm'] for q in per]):+.2f}); within a push: sd median "
              f"{np.median([q['gap_sd_mm'] for q in per]):.2f} mm", ""]
    lines += ["Reference point, pooled per shape: tz = k (c_v - p) x F + b + e x F:", "",
              "| shape | k | b (N mm) | e_x (mm) | e_y (mm) |", "|---|---|---|---|---|"]
    for s in shapes:
        sel = [q["p"] for q in per if s in ("all", q["p"]["shape"])]
        k, b, ex, ey = offset_fit(sel)
        lines.append(f"| {s} | {k:.2f} | {b:+.2f} | {ex:+.2f} | {ey:+.2f} |")
    lines += ["", "## Per push", "",
              "| push | v (mm/s) | a reference | a torque | corr | quiet tz sd | "
              + " | ".join(LABEL[k] for k in keys) + " |",
              "|---|---:|---|---|---|---|" + "---|" * len(keys)]
    for q in sorted(per, key=lambda q: q["p"]["name"]):
        lines.append(f"| {q['p']['name'].split('shape=')[1]} | {q['p']['v']:.0f} | "
                     f"{q['a_ref']:+.1f} | {q['a_pred']:+.1f} | {q['corr']:.2f} | "
                     f"{q['quiet_sd']:.2f} | "
                     + " | ".join(f"{q['err'][k]:.1f}" for k in keys) + " |")
    return lines


if __name__ == "__main__":
    raise SystemExit(main())
