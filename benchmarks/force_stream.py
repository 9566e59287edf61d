"""What the force-torque stream gives on the real pushes: contact, normals, stick or slide.

For every live-force push of the shared MIT subset (rect1's force is frozen), the truth-free
import (contacts from the force and the probe's motion, normals by the friction-cone model)
is compared with the Vicon (evaluation only):

- contact detection: rows flagged by the force but not by the Vicon-based detection
  (probe-to-outline distance at the Vicon pose within 1 mm of the per-push effective radius,
  and |F| >= 0.5 N) and the reverse, as fractions of the rows;
- normals on the rows both call contact: angle to the outline normal at the Vicon pose, for
  the raw force direction and for the cone model;
- stick or slide: the cone model's side (sign of the slip fraction, where the probe slides)
  against the sign of the tangential slip of the probe over the object measured from the
  Vicon poses, on the rows where that slip exceeds 0.05 mm per sample.

    python benchmarks/force_stream.py --out results/force_stream.md [--mu 0.25]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from tactile_nlp.data.force_contacts import ForceContactSettings
from tactile_nlp.data.mit_push import ImportOptions, import_push

H5 = Path("/work/shared/data/mit-push/h5")


def angle_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.degrees(np.abs(np.arctan2(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0],
                                        np.sum(a * b, axis=1))))


def one_push(f: Path, mu: float) -> dict[str, float]:
    tf = import_push(f, options=ImportOptions(force=ForceContactSettings(mu_c=mu)))
    vc = import_push(f, options=ImportOptions(contacts="vicon"))
    a, b = tf.detection.in_contact, vc.detection.in_contact
    both = a & b
    force = tf.streams.force[both]
    force = force / np.hypot(force[:, 0], force[:, 1])[:, None]
    n_true = vc.normal[both]
    q = vc.poses
    dq = np.gradient(q, axis=0)
    r = vc.contact - q[:, :2]
    v_obj = dq[:, :2] + dq[:, 2:3] * np.column_stack([-r[:, 1], r[:, 0]])
    t = np.column_stack([-vc.normal[:, 1], vc.normal[:, 0]])
    slip = np.sum((np.gradient(tf.streams.probe, axis=0) - v_obj) * t, axis=1)
    sliding = both & (np.abs(slip) > 0.05) & (tf.slip != 0)
    return {
        "false_contact": float(np.mean(a & ~b)), "missed_contact": float(np.mean(~a & b)),
        "force_deg": float(np.median(angle_deg(force, n_true))),
        "cone_deg": float(np.median(angle_deg(tf.normal[both], n_true))),
        # slip fraction +1: the probe slides along -t (t = n turned +90 deg)
        "side_agree": float(np.mean(np.sign(tf.slip[sliding]) == -np.sign(slip[sliding])))
        if sliding.any() else float("nan"),
        "sliding_rows": float(np.mean(np.abs(tf.slip[both]) == 1)),
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--mu", type=float, default=0.25)
    args = ap.parse_args()
    rows: dict[str, list[dict[str, float]]] = {}
    for f in sorted(H5.glob("*.h5")):
        shape = f.name.split("shape=")[1].split("_")[0]
        if shape != "rect1":
            rows.setdefault(shape, []).append(one_push(f, args.mu))
    keys = ("false_contact", "missed_contact", "force_deg", "cone_deg", "side_agree",
            "sliding_rows")
    lines = [
        "# The force-torque stream on the real pushes: contact, normals, stick or slide",
        "",
        f"Command: `python benchmarks/force_stream.py --out {args.out} --mu {args.mu}`. Method: "
        "the docstring of benchmarks/force_stream.py (the Vicon for evaluation only). "
        "Medians over pushes.",
        "",
        "| shape | pushes | force-only contact rows (fraction) | missed contact rows | "
        "normal error, raw force direction (deg) | normal error, cone model (deg) | "
        "cone side = measured slip side | rows on the cone edge |",
        "|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    everything = [r for v in rows.values() for r in v]
    for shape, v in [*sorted(rows.items()), ("all", everything)]:
        med = [np.nanmedian([r[k] for r in v]) for k in keys]
        lines.append(f"| {shape} | {len(v)} | {med[0]:.3f} | {med[1]:.3f} | {med[2]:.1f} | "
                     f"{med[3]:.1f} | {100 * med[4]:.0f} % | {100 * med[5]:.0f} % |")
    args.out.write_text("\n".join(lines) + "\n", encoding="utf-8")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
