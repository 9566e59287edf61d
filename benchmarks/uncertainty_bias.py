"""Where the simulator's theta and corner bands miss: bias or spread.

From the solves of ``benchmarks/uncertainty_collect.py --only "simulated,default job"``
(problems/square.yaml, contact noise 0.5, 1, 2 mm, the same seeds at each level; the
default job: the same log without noise). At each noise level and knot the error of the
seeds splits into its mean over the seeds (what every seed shares: a bias) and each seed's
deviation from it (the spread). The robust bands' claim is compared with each part:

- coverage of the whole error (the study's figure);
- coverage of the deviation, scaled by sqrt(S / (S - 1)) (the spread alone: what the
  covariance is for);
- the rms of each seed's deviation in units of that seed's claimed sd (1: the bands have
  the right width for the spread);
- the bias in units of the claimed sd (rms over knots), beside the noiseless default job's
  error in the same units (the discretised model's mismatch, which no noise level removes):
  a bias that grows with the noise is not the discretisation.

Corner points: the signed normal offset (positive outside) of the points within 3 mm of a
true vertex, pooled; its mean against its spread and the claimed sd.

Usage: ``python benchmarks/uncertainty_bias.py [--cache out/ucal] [--out
results/uncertainty_bias.md]``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from uncertainty_collect import load  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
Q = ("x", "y", "theta")


def cov2(z: np.ndarray) -> float:
    return float(100 * np.mean(np.abs(z) < 2))


def corrected(r: dict, factor: float) -> tuple[np.ndarray, np.ndarray]:
    """(theta error, corner points' normal offset) of one solve with the bias removed, from
    the estimate alone: the corners (the estimated outline's turns of 45 deg or more) moved
    in by b = factor x the contacts' residual std, and the rotation over the log raised by
    the fraction that b's larger c took from it (sqrt(2)/2 b x perimeter / area, as
    ``posterior.uncertainty.not_covered`` sizes it)."""
    from tactile_nlp.posterior.uncertainty import CORNER_TURN_DEG, corner_turns

    s = r["est_shape"]
    b = factor * r["robust"]["residual_D_mm"]
    x, y = s[:, 0], s[:, 1]
    area = 0.5 * abs(float(x @ np.roll(y, -1) - y @ np.roll(x, -1)))
    perim = float(np.sum(np.linalg.norm(s - np.roll(s, -1, axis=0), axis=1)))
    rel = (b / np.sqrt(2)) * perim / (2 * area)
    th = r["est_poses"][:, 2]
    theta = r["err"][:, 2] + rel * (th - th[0])
    moved = corner_turns(s) >= CORNER_TURN_DEG
    return theta, r["point_err"] - np.where(moved, b, 0.0)


def correction(sims: list[dict], m: str) -> list[str]:
    """The bias removed from each solve by its expectation (:func:`corrected`), the corners'
    factor sized on the other half of the seeds (seeds 0-4 for 5-9 and back): coverage of
    theta and of the corner points by the same bands, before and after."""
    runs = [r for r in sims if "residual_D_mm" in r.get(m, {}) and "est_shape" in r]
    if not runs:
        return ["", "(The bias correction needs solves collected with the residual std and "
                "the estimate: rerun benchmarks/uncertainty_collect.py.)"]
    seed = {r["name"]: int(r["name"].rsplit("_", 1)[1]) for r in runs}
    half = {r["name"]: seed[r["name"]] < 5 for r in runs}
    factor = {}
    for h in (True, False):  # the corners' offset per unit residual std, from the other half
        cal = [r for r in runs if half[r["name"]] != h]
        off = np.concatenate([r["point_err"][r["corner"]] for r in cal])
        sd = np.concatenate([np.full(int(r["corner"].sum()), r[m]["residual_D_mm"])
                             for r in cal])
        factor[h] = float(off.mean() / sd.mean())
    lines = ["", "The bias removed by its expectation, held out: each solve's corners moved "
             "in by b = f x its contacts' residual std, along their normals, and its rotation "
             "over the log raised by the fraction b's larger c takes (sqrt(2)/2 b x perimeter "
             "/ area), from the estimate alone (`corrected`); f sized on the other half of "
             "the seeds (the corners' mean offset over the mean residual std: "
             f"{factor[False]:.3f} from seeds 5-9, {factor[True]:.3f} from seeds 0-4; the "
             "library's CORNER_BIAS_PER_NOISE is 0.2). The bands unchanged.", "",
             "| noise mm | theta in 2 sd %: as solved -> corrected | corner points in 2 sd %: "
             "as solved -> corrected | mean corner offset mm: as solved -> corrected |",
             "|---:|---:|---:|---:|"]
    levels = sorted({float(r["overrides"][0].split("=")[1]) for r in runs})
    pool: dict[str, list] = {k: [] for k in ("t0", "t1", "c0", "c1")}
    for c in levels:
        rs = [r for r in runs if float(r["overrides"][0].split("=")[1]) == c]
        t0, t1, c0, c1, o0, o1 = [], [], [], [], [], []
        for r in rs:
            th, pe = corrected(r, factor[half[r["name"]]])
            v = r[m]["var"][:, 2]
            keep = v > 0
            t0.append(r["err"][keep, 2] / np.sqrt(v[keep]))
            t1.append(th[keep] / np.sqrt(v[keep]))
            sd = np.sqrt(r[m]["point_var"][r["corner"]])
            c0.append(r["point_err"][r["corner"]] / sd)
            c1.append(pe[r["corner"]] / sd)
            o0.append(r["point_err"][r["corner"]])
            o1.append(pe[r["corner"]])
        for k, v in (("t0", t0), ("t1", t1), ("c0", c0), ("c1", c1)):
            pool[k] += v
        lines.append(f"| {c:g} | {cov2(np.concatenate(t0)):.1f} -> {cov2(np.concatenate(t1)):.1f}"
                     f" | {cov2(np.concatenate(c0)):.1f} -> {cov2(np.concatenate(c1)):.1f} | "
                     f"{np.concatenate(o0).mean():+.3f} -> {np.concatenate(o1).mean():+.3f} |")
    lines.append(f"| pooled | {cov2(np.concatenate(pool['t0'])):.1f} -> "
                 f"{cov2(np.concatenate(pool['t1'])):.1f} | {cov2(np.concatenate(pool['c0'])):.1f}"
                 f" -> {cov2(np.concatenate(pool['c1'])):.1f} | |")
    return lines


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cache", type=Path, default=ROOT / "out" / "ucal")
    ap.add_argument("--out", type=Path, default=ROOT / "results" / "uncertainty_bias.md")
    ap.add_argument("--method", default="robust")
    a = ap.parse_args(argv)
    sims = load(a.cache, "simulated")
    dj = load(a.cache, "default job")
    m = a.method
    lines = ["# Where the simulator's theta and corner bands miss: bias or spread", "",
             f"Command: `python benchmarks/uncertainty_bias.py` (after `python "
             f"benchmarks/uncertainty_collect.py --seeds 10 --only \"simulated,default job\"`"
             f"; covariance {m}). Every number below comes from it.", "",
             __doc__.split("\n\n", 1)[1].split("Usage:")[0].strip(), "",
             "| noise mm | seeds | q | whole error in 2 sd % | spread in 2 sd % "
             "| rms deviation / claimed sd | bias rms / claimed sd (median) "
             "| default job's error rms / claimed sd |",
             "|---:|---:|---|---:|---:|---:|---:|---:|"]
    d_err = dj[0]["err"] if dj else None
    from tactile_nlp.config.problem import load_problem
    from tactile_nlp.estimate.pipeline import load_data

    truth = load_data(load_problem(ROOT / "problems" / "square.yaml"))[1]
    levels = sorted({float(r["overrides"][0].split("=")[1]) for r in sims})
    pooled: dict[str, list] = {q: [[], []] for q in Q}
    for c in levels:
        runs = [r for r in sims if float(r["overrides"][0].split("=")[1]) == c
                and "var" in r.get(m, {})]
        T = min(len(r["err"]) for r in runs)
        E = np.stack([r["err"][:T] for r in runs])  # (S, T, 3)
        V = np.stack([r[m]["var"][:T] for r in runs])
        S = len(runs)
        mean = E.mean(0)
        dev = (E - mean) * np.sqrt(S / (S - 1))
        for i, q in enumerate(Q):
            keep = np.all(V[:, :, i] > 0, axis=0)
            sd = np.sqrt(V[:, keep, i])
            z_whole = E[:, keep, i] / sd
            z_dev = dev[:, keep, i] / sd
            pooled[q][0].append(z_whole.ravel())
            pooled[q][1].append(z_dev.ravel())
            # per knot, the median claimed sd over the seeds (a seed whose drift test fired
            # has bands a hundred times wider and would dominate a mean)
            claimed = np.median(sd, axis=0)
            bias = mean[keep, i]
            ratio = float(np.sqrt(np.mean(z_dev ** 2)))  # rms of deviation / its own sd
            b = float(np.sqrt(np.mean((bias / claimed) ** 2)))
            if d_err is not None and len(d_err) >= T:
                d = d_err[:T][keep, i]
                dj_rms = float(np.sqrt(np.mean((d / claimed) ** 2)))
            else:
                dj_rms = float("nan")
            lines.append(f"| {c:g} | {S} | {q} | {cov2(z_whole):.1f} | {cov2(z_dev):.1f} | "
                         f"{ratio:.2f} | {b:.2f} | {dj_rms:.2f} |")
    lines += ["", "Pooled over the noise levels:", "",
              "| q | whole error in 2 sd % | spread in 2 sd % |", "|---|---:|---:|"]
    for q in Q:
        lines.append(f"| {q} | {cov2(np.concatenate(pooled[q][0])):.1f} | "
                     f"{cov2(np.concatenate(pooled[q][1])):.1f} |")
    lines += ["", "Corner points (signed normal offset, mm; + outside):", "",
              "| noise mm | points | mean offset | sd of offsets | median claimed sd | "
              "whole in 2 sd % | spread in 2 sd % | mean / claimed sd |",
              "|---:|---:|---:|---:|---:|---:|---:|---:|"]
    offs = []
    for c in levels:
        runs = [r for r in sims if float(r["overrides"][0].split("=")[1]) == c
                and "point_var" in r.get(m, {})]
        ne = np.concatenate([r["point_err"][r["corner"]] for r in runs])
        sd = np.sqrt(np.concatenate([r[m]["point_var"][r["corner"]] for r in runs]))
        mu = float(ne.mean())
        lines.append(f"| {c:g} | {len(ne)} | {mu:+.3f} | {ne.std(ddof=1):.3f} | "
                     f"{np.median(sd):.3f} | {cov2(ne / sd):.1f} | "
                     f"{cov2((ne - mu) / sd):.1f} | {mu / np.median(sd):+.2f} |")
        th = np.array([r["err"][-1, 2] for r in runs])
        offs.append((c, mu, float(th.mean()), float(np.median(
            [np.sqrt(r[m]["var"][-1, 2]) for r in runs]))))
    # the mechanism: the corners' outward offset enlarges the estimated square, so c of the
    # shape (c ~ size) grows and the motion model turns the object less per push
    side = float(np.ptp(np.asarray(truth.vertices)[:, 0]))
    rot = float(truth.poses[-1, 2] - truth.poses[0, 2])
    d0 = float(d_err[-1, 2]) if d_err is not None else 0.0
    lines += ["", "The mechanism, checked on numbers: a corner moved out by d along its "
              "diagonal lengthens each side of the square by sqrt(2) d, so c of the shape "
              "(proportional to its size) grows by sqrt(2) d / side and the rotation over the "
              f"log (true total {rot:.3f} rad) falls by that fraction. Side {side:g} mm; the "
              f"noiseless default job's last-theta error {d0:+.4f} rad (the discretisation) "
              "is subtracted from the seeds' mean.", "",
              "| noise mm | mean corner offset mm | predicted last-theta bias rad | observed "
              "(seeds' mean minus the default job's) | median claimed sd of the last theta |",
              "|---:|---:|---:|---:|---:|"]
    for c, mu, th, sdl in offs:
        pred = -np.sqrt(2) * mu / side * rot
        lines.append(f"| {c:g} | {mu:+.3f} | {pred:+.4f} | {th - d0:+.4f} | {sdl:.4f} |")
    lines += correction(sims, m)
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text("\n".join(lines) + "\n")
    print("\n".join(lines[7:]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
