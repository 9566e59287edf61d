"""The truth-free contacts of the real pushes at the truth: how much of their error is a
constant of each log (a probe offset) and how much varies along the push.

    python benchmarks/shape_contact_error.py [--mit ../shared/data/mit-push]
        [--shapes butter,hex,ellip1] [--contacts force] [--out results/shape_contact_error.md]

Every push of a shape imported as benchmarks/shape_from_pushes.py imports it (truth-free
contacts, the nominal radius, no profile), read as the multi-log problem reads it (its
knots, subsample 2). At each knot, at the Vicon pose and the dataset's outline (evaluation
only):

- the contact's signed distance to the outline (positive outside the object), and
- the probe's gap: the probe centre's signed distance to the outline minus the nominal
  radius (the residual that contacts from the probe measure; the contact's distance when
  the normal is exact).

Each is split per log into its mean (a per-log constant: what a probe offset of the log
absorbs), a straight line in time through the push (a slow drift) and the rest; the table
gives the spread of the per-log means between logs, the within-log RMS around the mean and
around the line, and the share of the total mean square that the per-log means carry. Then
the plausibility fit check read at the truth (the RMS of the closest 90 % of the contacts
from the outline against 3 x the contacts' sample-to-sample scatter + 0.3 mm): how many
logs are over as imported, and with each log's own constant taken off along its normals.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from shape_from_pushes import CONTACTS, mit_problem, signed_distance  # noqa: E402

from tactile_nlp.config.problem import load_problem  # noqa: E402
from tactile_nlp.estimate.many_pushes import read_logs  # noqa: E402
from tactile_nlp.estimate.pipeline import estimator_log  # noqa: E402
from tactile_nlp.estimate.plausibility import (  # noqa: E402
    RESIDUAL_FACTOR,
    RESIDUAL_FLOOR_MM,
    contact_noise_mm,
    fit_residual_mm,
)


def split(values: np.ndarray, t: np.ndarray) -> tuple[float, float, float]:
    """A log's (mean, RMS around the mean, RMS around a straight line in t)."""
    mean = float(np.mean(values))
    around = float(np.sqrt(np.mean((values - mean) ** 2)))
    if len(values) < 3:
        return mean, around, around
    fit = np.polyval(np.polyfit(t, values, 1), t)
    return mean, around, float(np.sqrt(np.mean((values - fit) ** 2)))


def measure(problem_path: Path) -> list[dict[str, float]]:
    """Per log of the problem: the contact and gap splits and the fit check at the truth."""
    problem = load_problem(problem_path)
    radius = problem.probe.radius
    out = []
    for item in read_logs(problem):
        d, outline = item.data, np.asarray(item.truth.vertices, dtype=float)
        poses = item.truth.poses[d.knots]
        t = d.knots.astype(float)
        contact = signed_distance(d.contact, poses, outline)
        gap = signed_distance(item.log.probe[d.knots], poses, outline) - radius
        cm, c_mean_rms, c_line_rms = split(contact, t)
        gm, g_mean_rms, g_line_rms = split(gap, t)
        elog = estimator_log(item.problem, item.log)
        sel = slice(int(d.knots[0]), int(d.knots[-1]) + 1)
        noise = contact_noise_mm(elog.contact[sel], elog.normal[sel],
                                 None if elog.in_contact is None else elog.in_contact[sel])
        limit = RESIDUAL_FACTOR * noise + RESIDUAL_FLOOR_MM
        fit = fit_residual_mm(outline, poses, d.contact)
        fit_own = fit_residual_mm(outline, poses, d.contact - cm * d.normal)
        out.append({"log": item.path.parent.name, "knots": len(t),
                    "contact_mean": cm, "contact_rms": float(np.sqrt(np.mean(contact ** 2))),
                    "contact_within": c_mean_rms, "contact_line": c_line_rms,
                    "gap_mean": gm, "gap_within": g_mean_rms, "gap_line": g_line_rms,
                    "limit": limit, "fit": fit, "fit_own": fit_own})
    return out


def summary(name: str, rows: list[dict[str, float]], key: str) -> str:
    """One table row: per-log constants (mean, sd between logs), within-log RMS (around the
    mean, around a line), the per-log means' share of the total mean square."""
    means = np.array([r[f"{key}_mean"] for r in rows])
    w = np.array([r["knots"] for r in rows], dtype=float)
    within = np.array([r[f"{key}_within"] for r in rows])
    line = np.array([r[f"{key}_line"] for r in rows])
    total = np.sum(w * (means ** 2 + within ** 2))
    between = np.sum(w * (means - np.average(means, weights=w)) ** 2)
    return (f"| {name} | {len(rows)} | {np.average(means, weights=w):+.2f} | "
            f"{np.std(means):.2f} ({means.min():+.2f} to {means.max():+.2f}) | "
            f"{np.sqrt(np.average(within ** 2, weights=w)):.2f} | "
            f"{np.sqrt(np.average(line ** 2, weights=w)):.2f} | "
            f"{100 * np.sum(w * means ** 2) / total:.0f} % | "
            f"{100 * between / total:.0f} % |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mit", type=Path, default=next(
        (p / "shared" / "data" / "mit-push" for p in ROOT.parents
         if (p / "shared" / "data" / "mit-push").is_dir()), None))
    ap.add_argument("--shapes", default="butter,hex,ellip1")
    ap.add_argument("--contacts", default="force", help=f"imports: {', '.join(CONTACTS)}")
    ap.add_argument("--out", type=Path, default=ROOT / "results" / "shape_contact_error.md")
    args = ap.parse_args()
    per: dict[tuple[str, str], list[dict[str, float]]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for shape in [s for s in args.shapes.split(",") if s]:
            for kind in [c for c in args.contacts.split(",") if c]:
                folder = Path(tmp) / f"{shape}_{kind}"
                per[(shape, kind)] = measure(mit_problem(args.mit, shape, kind, folder))
                print(shape, kind, len(per[(shape, kind)]), "logs", flush=True)
    head = ("| shape, import | logs | mean over logs (mm) | sd of the per-log means between "
            "logs (range) | within-log RMS around the log's mean | within-log RMS around a "
            "line in time | share of the mean square: per-log means | share: the means' "
            "spread between logs |\n|---|---:|---:|---|---:|---:|---:|---:|")
    lines = ["# The truth-free contacts at the truth: per-log constant and drift", "",
             "    python benchmarks/shape_contact_error.py " + " ".join(sys.argv[1:]), "",
             __doc__.split("\n\n", 2)[2].strip(), "",
             "## The contact's signed distance to the outline at the Vicon pose", "", head]
    for (shape, kind), rows in per.items():
        lines.append(summary(f"{shape}, {CONTACTS[kind][0]}", rows, "contact"))
    lines += ["", "## The probe's gap beyond the nominal radius at the Vicon pose", "", head]
    for (shape, kind), rows in per.items():
        lines.append(summary(f"{shape}, {CONTACTS[kind][0]}", rows, "gap"))
    lines += ["", "## The fit check at the truth", "",
              "| shape, import | logs | over the limit as imported | over with each log's own "
              "constant off | fit RMS as imported (median, max) | with the constant off "
              "(median, max) | the check's limit (median) |",
              "|---|---:|---:|---:|---|---|---:|"]
    for (shape, kind), rows in per.items():
        fit = np.array([r["fit"] for r in rows])
        own = np.array([r["fit_own"] for r in rows])
        lim = np.array([r["limit"] for r in rows])
        lines.append(f"| {shape}, {CONTACTS[kind][0]} | {len(rows)} | {int(np.sum(fit > lim))} "
                     f"| {int(np.sum(own > lim))} | {np.median(fit):.2f}, {fit.max():.2f} | "
                     f"{np.median(own):.2f}, {own.max():.2f} | {np.median(lim):.2f} |")
    lines += ["", "## Per log", "",
              "| shape | log | knots | contact: mean, around it, around a line (mm) | gap: "
              "mean, around it, around a line (mm) | fit as imported / constant off / limit "
              "(mm) |", "|---|---|---:|---|---|---|"]
    for (shape, kind), rows in per.items():
        for r in rows:
            lines.append(f"| {shape}, {kind} | {r['log']} | {r['knots']} | "
                         f"{r['contact_mean']:+.2f}, {r['contact_within']:.2f}, "
                         f"{r['contact_line']:.2f} | {r['gap_mean']:+.2f}, "
                         f"{r['gap_within']:.2f}, {r['gap_line']:.2f} | {r['fit']:.2f} / "
                         f"{r['fit_own']:.2f} / {r['limit']:.2f} |")
    args.out.write_text("\n".join(lines) + "\n", encoding="utf-8")
    print(args.out)


if __name__ == "__main__":
    main()
