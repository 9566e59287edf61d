"""Why the Vicon poses fit the probe-contact data term poorly: structure of the probe's
distance to the outline at the Vicon poses over the real pushes (a study: it uses the truth).

Method. Every live-force MIT push is imported truth-free with the nominal radius
(:func:`tactile_nlp.data.mit_push.import_push`); at each row in contact the probe centre's
distance to the outline at the Vicon pose minus the nominal radius (the *offset*) and the
outline's normal there (world frame) come from :func:`tactile_nlp.estimate.probe_fit.probe_fit`.
Candidate effects, each fitted by least squares over the pushes (every push weighted equally)
and judged by the leave-one-push-out miss of a push's median offset:

- a constant probe offset (an effective radius) alone;
- plus a constant translation ``s`` of the probe frame against the Vicon world frame
  (offset = o - s . n: :func:`tactile_nlp.estimate.rig_shift.calibrate_shift`);
- a time lag between the probe and the Vicon streams (offset ~ lag x the probe's normal
  velocity relative to the object's contact point), fitted to the rows' offsets about
  their push's median after the shift;
- per shape, an offset of the outline against the Vicon marker frame (object frame) on top of
  the shift;
- the force sensor's frame turned (the force's signed angle off the normal at the Vicon pose,
  sliding to either side and sticking: a turned sensor moves all three alike).

    python benchmarks/real_contact.py --out results/real_contact.md \
        --figure results/real_contact.png
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from tactile_nlp.data.mit_push import MitPushError, import_push
from tactile_nlp.estimate.probe_fit import probe_fit
from tactile_nlp.estimate.rig_shift import LogRows, calibrate_shift

H5 = Path("/work/shared/data/mit-push/h5")
R = 4.745  # the nominal probe radius, mm
TEMPERATURE = 0.3  # softmin temperature of the distance, mm (the estimator's default)


def push_rows(f: Path) -> dict | None:
    """A push's rows in contact at the Vicon poses, or None (a frozen force stream)."""
    try:
        imp = import_push(f)
    except MitPushError:
        return None
    c = imp.detection.in_contact
    if c.sum() < 5:
        return None
    poses, probe, force = imp.poses[c], imp.streams.probe[c], imp.streams.force[c]
    fit = probe_fit(imp.vertices, poses, probe, force, R, 0.0, TEMPERATURE)
    t = imp.streams.t_s
    v_probe = np.gradient(imp.streams.probe, t, axis=0)[c]
    v_obj = np.gradient(imp.poses[:, :2], t, axis=0)[c]
    w = np.gradient(imp.poses[:, 2], t)[c]
    arm = probe - poses[:, :2]
    v_point = v_obj + np.column_stack([-w * arm[:, 1], w * arm[:, 0]])
    rel = v_probe - v_point  # the probe's velocity over the object's point under it, mm/s
    n = fit.normal
    ct, st = np.cos(poses[:, 2]), np.sin(poses[:, 2])
    n_obj = np.column_stack([ct * n[:, 0] + st * n[:, 1], -st * n[:, 0] + ct * n[:, 1]])
    tang = np.column_stack([-n[:, 1], n[:, 0]])
    ang = np.arctan2(n[:, 0] * force[:, 1] - n[:, 1] * force[:, 0], np.sum(n * force, axis=1))
    return {"name": f.stem, "shape": imp.shape, "offset": fit.offset_mm, "n": n,
            "n_obj": n_obj, "v_rel_n": np.sum(rel * n, axis=1),
            "slip": np.sum(rel * tang, axis=1), "force_angle": ang, "t": t[c] - t[c][0]}


def loo_miss(pushes: list[dict], design) -> float:
    """RMS over the pushes of the leave-one-push-out miss of its median offset."""
    miss = []
    for k, p in enumerate(pushes):
        X, y, w = [], [], []
        for q in pushes[:k] + pushes[k + 1:]:
            X.append(design(q))
            y.append(q["offset"])
            w.append(np.full(len(q["offset"]), 1 / math.sqrt(len(q["offset"]))))
        A, b, wt = np.vstack(X), np.concatenate(y), np.concatenate(w)
        beta, *_ = np.linalg.lstsq(A * wt[:, None], b * wt, rcond=None)
        miss.append(float(np.median(p["offset"] - design(p) @ beta)))
    return float(np.sqrt(np.mean(np.square(miss))))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--figure", type=Path, default=None)
    args = ap.parse_args()
    pushes = [p for p in (push_rows(f) for f in sorted(H5.glob("*.h5"))) if p is not None]
    rig = calibrate_shift([LogRows(p["name"], p["offset"], p["n"]) for p in pushes])
    s, o = np.array(rig["probe_shift_mm"]), rig["offset_at_reference_mm"]
    cv = rig["cross_validation"]
    lines = [
        "# The probe's distance to the outline at the Vicon poses: what makes the truth fit "
        "the data term poorly",
        "",
        "Command: `python benchmarks/real_contact.py --out results/real_contact.md --figure "
        "results/real_contact.png`. Method: the docstring of benchmarks/real_contact.py. A "
        "study (it uses the Vicon poses).",
        "",
        f"{len(pushes)} live-force pushes, {sum(len(p['offset']) for p in pushes)} rows in "
        "contact (the truth-free contact detection). Offset: the probe centre's distance to "
        "the outline at the Vicon pose minus the nominal radius 4.745 mm.",
        "",
        "| model of a push's offset | leave-one-push-out RMS miss of a push's median offset "
        "(mm) |",
        "|---|---:|",
        f"| a constant (the effective radius) | {cv['rms_miss_without_shift_mm']:.3f} |",
        f"| a constant + the probe frame shifted against the Vicon frame, o - s . n | "
        f"{cv['rms_miss_with_shift_mm']:.3f} |",
    ]
    shapes = sorted({p["shape"] for p in pushes})
    for sh in shapes:
        sub = [p for p in pushes if p["shape"] == sh]

        def d_shift(p: dict) -> np.ndarray:
            return np.column_stack([np.ones(len(p["offset"])), p["n"]])

        def d_outline(p: dict) -> np.ndarray:
            return np.column_stack([d_shift(p), p["n_obj"]])

        lines.append(f"| {sh} ({len(sub)} pushes): shift fitted on this shape only / plus the "
                     f"outline offset against the marker frame | {loo_miss(sub, d_shift):.3f} / "
                     f"{loo_miss(sub, d_outline):.3f} |")
    sd = rig["probe_shift_sd_mm"]
    lines += [
        "",
        f"The shift over all pushes: s = ({s[0]:+.3f}, {s[1]:+.3f}) mm (jackknife sd "
        f"{sd[0]:.3f}, {sd[1]:.3f}), o = {o:+.3f} mm (sd "
        f"{rig['offset_at_reference_sd_mm']:.3f}); the pushes' median offsets left: sd "
        f"{rig['pushes_median_offset_sd_mm']:.3f} mm. The probe centre is really at the "
        "logged position + s in the Vicon's frame.",
    ]
    # the time lag, within pushes (about each push's median), after the shift
    dev = np.concatenate([p["offset"] + p["n"] @ s - np.median(p["offset"] + p["n"] @ s)
                          for p in pushes])
    vr = np.concatenate([p["v_rel_n"] for p in pushes])
    lag = float(np.sum(vr * dev) / np.sum(vr * vr))
    lines += [
        "",
        f"Time lag: the rows' offsets about their push's median against the probe's normal "
        f"velocity over the object (mm/s): a lag of {1000 * lag:+.2f} ms; the RMS of the "
        f"deviations {np.sqrt(np.mean(dev ** 2)):.3f} mm before, "
        f"{np.sqrt(np.mean((dev - lag * vr) ** 2)):.3f} mm after: no lag to calibrate "
        f"(the rows with the probe approaching faster than 10 mm/s: {int(np.sum(vr < -10))}).",
    ]
    ang = np.degrees(np.concatenate([p["force_angle"] for p in pushes]))
    slip = np.concatenate([p["slip"] for p in pushes])
    groups = (("sliding to +t (> 3 mm/s)", slip > 3), ("sliding to -t (< -3 mm/s)", slip < -3),
              ("sticking (|slip| < 1 mm/s)", np.abs(slip) < 1))
    lines += ["", "The force's signed angle off the outline normal at the Vicon pose (deg):",
              "", "| rows | count | median | quartiles |", "|---|---:|---:|---|"]
    med = {}
    for label, sel in groups:
        q1, q2, q3 = np.percentile(ang[sel], [25, 50, 75])
        med[label] = q2
        lines.append(f"| {label} | {int(sel.sum())} | {q2:+.2f} | {q1:+.2f} .. {q3:+.2f} |")
    a, b, c = med.values()
    lines += ["", f"A turned force sensor would move all three alike: the two sliding sides' "
              f"mean is {(a + b) / 2:+.2f} deg, the sticking rows' median {c:+.2f} deg, a "
              f"degree at most, not a calibration worth its parameter; the friction cone's "
              f"half-angle at the Vicon poses is about {(b - a) / 2:.1f} deg (mu_c "
              f"{math.tan(math.radians((b - a) / 2)):.2f})."]
    args.out.write_text("\n".join(lines) + "\n", encoding="utf-8")
    if args.figure is not None:
        figure(pushes, s, o, args.figure)
    print(args.out)
    return 0


def figure(pushes: list[dict], s: np.ndarray, o: float, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    colours = {sh: f"C{k}" for k, sh in enumerate(sorted({p["shape"] for p in pushes}))}
    fig, ax = plt.subplots(1, 3, figsize=(16, 4.8))
    for p in pushes:
        a = math.degrees(math.atan2(*np.median(p["n"], axis=0)[::-1]))
        col = colours[p["shape"]]
        ax[0].plot(a, np.median(p["offset"]), "o", color=col)
        ax[1].plot(a, np.median(p["offset"] + p["n"] @ s), "o", color=col)
        dev = p["offset"] + p["n"] @ s
        ax[2].plot(p["t"], dev - np.median(dev), "-", lw=0.5, color=col)
    th = np.radians(np.linspace(-180, 180, 181))
    ax[0].plot(np.degrees(th), o - (s[0] * np.cos(th) + s[1] * np.sin(th)), "k-",
               label=f"o - s . n, s = ({s[0]:.2f}, {s[1]:.2f}) mm")
    ax[0].legend(loc="upper center")
    ax[0].set(xlabel="direction of the outline normal at the contact, world (deg)",
              ylabel="push's median offset at the Vicon pose (mm)", title="as logged")
    ax[1].set(xlabel="direction of the outline normal, world (deg)",
              ylabel="median offset with the probe + s (mm)", title="with the rig's probe shift",
              ylim=ax[0].get_ylim())
    for sh, col in colours.items():
        ax[1].plot([], [], "o", color=col, label=sh)
    ax[1].legend()
    # every row inside the axis (a fixed +-2 mm clipped the start-of-contact excursions)
    spread = max(float(np.max(np.abs(p["offset"] + p["n"] @ s
                                     - np.median(p["offset"] + p["n"] @ s)))) for p in pushes)
    ax[2].set(xlabel="time in contact (s)", ylabel="row offset - push median (mm)",
              ylim=(-1.05 * spread, 1.05 * spread),
              title="within a push (shifted): every row")
    fig.tight_layout()
    fig.savefig(path, dpi=80)


if __name__ == "__main__":
    raise SystemExit(main())
