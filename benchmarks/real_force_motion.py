"""Does the real object move along the force it is pushed with? The force check on real pushes.

A study of the solves benchmarks/real_truthfree.py left in ``--work`` (no solve is run).
The pushing model's limit surface (an ellipsoid about the centroid) moves the centroid
parallel to the contact force whether the probe sticks or slides, so the angle between the
measured force on the object (minus the logged probe force) and the centroid's displacement
over a knot interval is zero under the model. Per push, the displacement-weighted mean of
that angle over the knot intervals that move the centroid at least FORCE_STEP_MM
(:func:`tactile_nlp.estimate.plausibility.force_motion_angles`, the force check's own
computation) at three sets of poses:

- the default truth-free estimate (``tf_<half>/<push>/out3``: contacts from the probe, the
  profile of the other half), what the check reads;
- the estimate with the Vicon contacts (``vicon/<push>/out0``, the upper bound);
- the Vicon poses themselves at the default estimate's knots (a study column: how far the
  real object departs from the model's premise; never an input).

Beside each: the estimate's translation / rotation RMSE against the Vicon poses and its
exit code as recorded by the run (a run before the force check existed records the codes
without it). The summary splits the pushes at the check's limit FORCE_ANGLE_DEG.

    python benchmarks/real_force_motion.py --work /tmp/rtf --out results/real_force_motion.md
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from tactile_nlp.data.contact_log import load_csv
from tactile_nlp.estimate.plausibility import (
    FORCE_ANGLE_DEG,
    FORCE_INTERVALS,
    FORCE_STEP_MM,
    force_motion_angles,
)

NAN = float("nan")


def mean_angle(poses: np.ndarray, force: np.ndarray) -> tuple[float, int]:
    """(the displacement-weighted mean angle in deg, or NaN under FORCE_INTERVALS moving
    intervals; how many intervals moved at least FORCE_STEP_MM) of poses at knots whose
    logged probe force is ``force``."""
    ang, step = force_motion_angles(poses, range(len(poses) - 1), force)
    keep = step >= FORCE_STEP_MM
    n = int(np.sum(keep))
    if n < FORCE_INTERVALS:
        return NAN, n
    return float(np.degrees(np.sum(ang[keep] * step[keep]) / np.sum(step[keep]))), n


def solved(folder: Path) -> dict | None:
    """The poses, knots, metrics and exit code of one solve folder (None: no result)."""
    try:
        d = json.loads((folder / "result.json").read_text())
    except (OSError, ValueError):
        return None
    code = folder / "exit_code"
    return {"poses": np.asarray(d["poses"], dtype=float), "knots": np.asarray(d["knots"]),
            "t": float(d["metrics"]["translation_rmse_mm"]),
            "r": float(d["metrics"]["rotation_rmse_deg"]),
            "code": code.read_text().strip() if code.is_file() else "?"}


def row(push: Path, work: Path) -> dict | None:
    est = solved(push / "out3")
    if est is None:
        return None
    log = load_csv(push / "contacts.csv")
    force = log.force[est["knots"]]
    vic = solved(work / "vicon" / push.name / "out0")
    truth = log.true_pose[est["knots"]]
    out = {"push": push.name.replace("motion_surface=abs_shape=", ""), "est": est,
           "angle": mean_angle(est["poses"], force), "truth": mean_angle(truth, force),
           "vicon": vic}
    if vic is not None:
        out["vicon_angle"] = mean_angle(vic["poses"], load_csv(
            work / "vicon" / push.name / "contacts.csv").force[vic["knots"]])
    return out


def fmt(v: float) -> str:
    return "-" if v != v else f"{v:.1f}"


def med(rows: list[dict], key: str) -> str:
    if not rows:
        return "-"
    return (f"{np.median([r[key]['t'] for r in rows]):.2f} / "
            f"{np.median([r[key]['r'] for r in rows]):.2f}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--work", type=Path, required=True, help="real_truthfree.py's --work")
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args()
    rows = [r for h in ("A", "B") for p in sorted((args.work / f"tf_{h}").iterdir())
            if (p / "problem.yaml").is_file() and (r := row(p, args.work)) is not None]
    rows.sort(key=lambda r: r["push"])
    lines = [
        "# Does the real object move along the force it is pushed with?",
        "",
        f"Command: `python benchmarks/real_force_motion.py --work {args.work} --out {args.out}`"
        " (after benchmarks/real_truthfree.py with that --work). Method: the docstring of "
        "benchmarks/real_force_motion.py. The Vicon column is a study (it uses the truth); "
        "the force check reads only the estimate's own column.",
        "",
        f"Mean angle (deg, weighted by the displacement; intervals moving at least "
        f"{FORCE_STEP_MM:g} mm, '-' where fewer than {FORCE_INTERVALS}) between the measured "
        "force on the object and the centroid's motion; the check's limit is "
        f"{FORCE_ANGLE_DEG:g} deg.",
        "",
        "| push | default estimate: angle | its RMSE (mm / deg) | its exit code | the Vicon "
        "poses: angle | Vicon-contact estimate: angle | its RMSE | its exit code |",
        "|---|---:|---|---|---:|---:|---|---|",
    ]
    for r in rows:
        e, v = r["est"], r["vicon"]
        lines.append(
            f"| {r['push']} | {fmt(r['angle'][0])} | {e['t']:.2f} / {e['r']:.2f} | {e['code']} "
            f"| {fmt(r['truth'][0])} | "
            + (f"{fmt(r['vicon_angle'][0])} | {v['t']:.2f} / {v['r']:.2f} | {v['code']} |"
               if v is not None else "- | - | - |"))
    over = [r for r in rows if r["angle"][0] > FORCE_ANGLE_DEG]
    under = [r for r in rows if not r["angle"][0] > FORCE_ANGLE_DEG]
    good = [r for r in rows if r["est"]["t"] <= 1.5 and r["est"]["r"] <= 1.5]
    truth_over = [r for r in rows if r["truth"][0] > FORCE_ANGLE_DEG]
    lines += [
        "",
        f"- The default estimate over the limit: {len(over)} of {len(rows)} pushes, median "
        f"RMSE {med(over, 'est')} (mm / deg); at or under it (or not checked): {len(under)}, "
        f"{med(under, 'est')}.",
        f"- Default estimates within 1.5 mm and 1.5 deg: {len(good)}; of them over the limit: "
        f"{sum(r in over for r in good)}.",
        f"- The Vicon poses over the limit on {len(truth_over)} pushes "
        f"({', '.join(r['push'].split('_')[0] for r in truth_over) or 'none'}); the angle at "
        "the Vicon poses of the pushes the default gets within 1.5 mm / 1.5 deg: "
        + (", ".join(fmt(r["truth"][0]) for r in good) or "none") + " deg.",
    ]
    args.out.write_text("\n".join(lines) + "\n", encoding="utf-8")
    print(args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
