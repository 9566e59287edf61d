"""The probe centre's gap to the outline at the first pose of each MIT push: the import's
check that the outline is the push's object (a wrong outline under the right name).

Each push is imported truth-free (contacts from the force, the defaults of ``tactile-nlp
import mit-push``); at its first row in contact (the first pose the import writes, the one
Vicon pose it may use) the gap is the probe centre's distance to the outline minus the
nominal probe radius (negative: the centre inside the outline), with the push's own outline
and with each other shape's outline in its place (the same rows, the poses of that outline's
centroid frame). A push whose force stream is frozen (rect1) is refused by the truth-free
import and not measured.

Usage: ``python -P benchmarks/outline_first_pose_gap.py --data /work/shared/data/mit-push
--out results/outline_first_pose_gap.md``
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from tactile_nlp.data.mit_push import (
    FIRST_POSE_GAP_LIMIT_MM,
    MitPushError,
    centroid_frame,
    centroid_poses,
    first_pose_gap_mm,
    import_push,
    parse_file_name,
)
from tactile_nlp.data.outline import load_npy_outline


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=Path("/work/shared/data/mit-push"))
    ap.add_argument("--out", type=Path, default=None)
    a = ap.parse_args()
    pushes = sorted((a.data / "h5").glob("*.h5"))
    shapes = {f.name.removesuffix("_ext.npy"): f
              for f in sorted((a.data / "shapes").glob("*_ext.npy"))}
    own, wrong, refused = [], [], []
    for h5 in pushes:
        shape = parse_file_name(h5).get("shape")
        try:
            imp = import_push(h5)
        except MitPushError as exc:
            refused.append((h5.name, str(exc).split(": ", 2)[-1][:60]))
            continue
        r = imp.options.detection.probe_radius_mm
        c = imp.detection.in_contact
        g = first_pose_gap_mm(imp.streams.probe, imp.vertices, imp.poses, c, r)
        own.append((h5.name, shape, g))
        for other, f in shapes.items():
            if other == shape:
                continue
            v, cen = centroid_frame(load_npy_outline(f), imp.options.simplify_mm)
            poses = centroid_poses(imp.streams.vicon_pose, cen, imp.options.outline_yaw_offset)
            g = first_pose_gap_mm(imp.streams.probe, v, poses, c, r)
            wrong.append((h5.name, shape, other, g))
    g_own = np.array([g for *_, g in own if g is not None])
    g_wrong = np.array([g for *_, g in wrong if g is not None])
    lines = ["# The probe's gap to the outline at the first pose (a wrong outline at import)", "",
             "Command: `python -P benchmarks/outline_first_pose_gap.py "
             f"{' '.join(sys.argv[1:])}`", "",
             f"{len(pushes)} pushes; {len(own)} imported truth-free, {len(refused)} refused "
             "(frozen force stream: the truth-free import needs a live force). Gap: the probe "
             "centre's distance to the outline minus the nominal radius at the first row in "
             "contact, mm (negative: the centre inside the outline).", "",
             "| outline | pushes | min | 5 % | median | 95 % | max | max abs |",
             "|---|---|---|---|---|---|---|---|"]
    for name, g in (("the push's own", g_own), ("another shape's", g_wrong)):
        q = np.percentile(g, [0, 5, 50, 95, 100])
        lines.append(f"| {name} | {len(g)} | " + " | ".join(f"{v:+.2f}" for v in q)
                     + f" | {np.max(np.abs(g)):.2f} |")
    lines += ["", "Fraction of wrong outlines whose |gap| exceeds a limit (the own outline's "
              "largest |gap| is the floor of any limit):", "",
              "| limit, mm | own outlines past it | wrong outlines past it |", "|---|---|---|"]
    for lim in (2.5, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0):
        lines.append(f"| {lim:g} | {np.sum(np.abs(g_own) > lim)} of {len(g_own)} | "
                     f"{np.mean(np.abs(g_wrong) > lim) * 100:.0f} % of {len(g_wrong)} |")
    lim = FIRST_POSE_GAP_LIMIT_MM
    pairs: dict[tuple[str, str], list[float]] = {}
    for _, shape, other, g in wrong:
        if g is not None:
            pairs.setdefault((shape, other), []).append(abs(g))
    missed = sorted((k, v) for k, v in pairs.items() if np.mean(np.array(v) > lim) < 0.5)
    lines += ["", f"Swaps the import's limit ({lim:g} mm) misses on most of the pushes (the "
              "outline in its place gives a gap as small as the push's own):", "",
              "| pushes of | outline of | pushes | refused | max abs gap, mm |",
              "|---|---|---|---|---|"]
    lines += [f"| {a} | {b} | {len(v)} | {int(np.sum(np.array(v) > lim))} | {max(v):.2f} |"
              for (a, b), v in missed]
    lines += ["", "Per push (own outline):", "", "| push | shape | gap, mm |", "|---|---|---|"]
    lines += [f"| {n} | {s} | {g:+.2f} |" if g is not None else f"| {n} | {s} | no contact |"
              for n, s, g in own]
    if refused:
        lines += ["", "Refused by the truth-free import:", ""]
        lines += [f"- {n}: {why}" for n, why in refused]
    text = "\n".join(lines) + "\n"
    print(text)
    if a.out:
        a.out.write_text(text, encoding="utf-8")


if __name__ == "__main__":
    main()
