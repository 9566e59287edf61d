"""What the real pushes allow: the truth-free cost at the Vicon poses, and oracle solves.

A study, never an input: it reads the held-out truth-free imports that
benchmarks/real_truthfree.py left in ``--work`` (``tf_A``/``tf_B``: each push imported with
the profile of the other half; the import's defaults: contacts from the probe, the push's
own offset, the Cauchy cone) and, per push:

1. solves it as imported (the default);
2. measures the model at the Vicon poses (estimate.probe_fit at the knots): the probe's
   distance off the radius (the push's median: the offset the truth implies, and its
   quartile spread within the push) and the force's angle outside the friction cone;
3. evaluates the solve's own cost (every term, the push's offset at the truth's median) at
   the Vicon poses beside its value at the estimate: a lower cost at the estimate says
   the minimum of this cost is not at the truth, whatever the solver does;
4. oracle solves (they use the truth): (a) the offset known at the truth's median;
   (b) the default started at the Vicon poses and the truth's offset: the local optimum
   of the cost nearest the truth, the best any solver of it can reach from a good start.

Errors: translation / rotation RMSE over the knots against the Vicon poses, which carry
the Vicon's own error (about 0.5 mm / 0.5 deg per the dataset's paper): an estimate as
good as the Vicon would score about that, so the "net" columns take it off in quadrature.

    python benchmarks/real_oracle.py --work /tmp/rtf --out results/real_oracle.md
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path

import numpy as np

VICON_MM, VICON_DEG = 0.5, 0.5


def _costs(res, x: np.ndarray) -> dict[str, float]:
    r = np.asarray(res.nlp.residual_function()(x, res.p)).ravel()
    return {k: float(np.sum(r[b] ** 2)) for k, b in res.nlp.residual_blocks.items()}


def one(folder: str, reuse: bool = False) -> dict:
    """All the measurements of one push (a worker process), kept in the push's folder as
    oracle.json (``reuse``: read from there when present)."""
    keep = Path(folder) / "oracle.json"
    if reuse and keep.is_file():
        return json.loads(keep.read_text())
    row = _measure(folder)
    keep.write_text(json.dumps(row), encoding="utf-8")
    return row


def _measure(folder: str) -> dict:
    from tactile_nlp.config.problem import load_problem
    from tactile_nlp.estimate.pipeline import estimate, load_data
    from tactile_nlp.estimate.probe_fit import probe_fit

    problem = load_problem(Path(folder) / "problem.yaml")
    log, truth, _ = load_data(problem)
    res = estimate(problem, log, truth)
    k = res.knots
    est = problem.estimation
    mu = problem.estimator_mu_c()
    cone_mu = est.cone_mu_c if est.cone_mu_c is not None else mu
    true_q = truth.poses[k]
    fit = probe_fit(truth.vertices, true_q, log.probe[k], log.force[k],
                    problem.estimator_probe_radius(), cone_mu, est.softmin.temperature_mm)
    off = fit.median_offset_mm()
    exc = np.degrees(fit.cone_excess_rad[np.isfinite(fit.cone_excess_rad)])
    lay = res.nlp.layout
    x_true = res.solve.x.copy()
    x_true[lay.pose_slice] = true_q.ravel()
    if "probe_offset" in lay.globals:
        i = lay.global_index("probe_offset")
        x_true[i] = np.clip(off, res.lbx[i], res.ubx[i])
    c_est, c_true = _costs(res, res.solve.x), _costs(res, x_true)
    known = load_problem(Path(folder) / "problem.yaml", [
        "estimation.physics.probe_offset=known", f"estimation.physics.probe_offset_mm={off}"])
    oracle_offset = estimate(known, log, truth)
    warm = replace(res, poses=true_q.copy(), physics={**res.physics, "probe_offset": off})
    nearest = estimate(problem, log, truth, warm=warm)

    def rmse(r) -> tuple[float, float]:
        m = r.metrics
        return float(m["translation_rmse_mm"]), float(m["rotation_rmse_deg"])

    return {"push": Path(folder).name.replace("motion_surface=abs_shape=", ""),
            "default": rmse(res), "offset_est": float(res.physics.get("probe_offset", 0.0)),
            "offset_true": off,
            "offset_iqr": float(np.subtract(*np.percentile(fit.offset_mm, [75, 25]))),
            "cone_out": float(np.mean(exc > 0)) if len(exc) else math.nan,
            "cone_p90": float(np.percentile(exc, 90)) if len(exc) else math.nan,
            "cone_max": float(exc.max()) if len(exc) else math.nan,
            "cost_est": sum(c_est.values()), "cost_true": sum(c_true.values()),
            "terms_est": c_est, "terms_true": c_true,
            "oracle_offset": rmse(oracle_offset), "nearest": rmse(nearest)}


DATA, MOTION = ("D_probe", "cone", "D", "G"), ("K_probe", "L_probe", "K", "L")


def part(terms: dict[str, float], names: tuple[str, ...]) -> float:
    return sum(v for k, v in terms.items() if k in names)


def net(v: float, floor: float) -> float:
    return math.sqrt(max(0.0, v * v - floor * floor))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--work", type=Path, required=True, help="real_truthfree.py's --work")
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--reuse", action="store_true",
                    help="read a push's measurements from its oracle.json where a run left one")
    ap.add_argument("--halves", nargs="+", default=["A", "B"], help="tf_<half> folders")
    args = ap.parse_args()
    folders = sorted(str(d) for h in args.halves for d in (args.work / f"tf_{h}").iterdir()
                     if (d / "problem.yaml").is_file())
    with ProcessPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        rows = list(pool.map(one, folders, [args.reuse] * len(folders)))
    for r in rows:
        print(r["push"], r["default"], r["oracle_offset"], r["nearest"], flush=True)
    lines = [
        "# What the real pushes allow: the truth-free cost at the Vicon poses, oracle solves",
        "",
        f"Command: `python benchmarks/real_oracle.py --work {args.work} --out {args.out}"
        + (f" --jobs {args.jobs}" if args.jobs != 1 else "")
        + (" --reuse" if args.reuse else "") + "` (after "
        "benchmarks/real_truthfree.py with that --work). Method: the docstring of "
        "benchmarks/real_oracle.py. A study: the oracle columns use the truth; nothing here "
        "is an input of the estimator.",
        "",
        "| push | default: translation / rotation RMSE (mm / deg) | offset: estimated / the "
        "truth's median (mm) | offset's quartile spread in the push at the truth (mm) | rows "
        "outside the cone at the truth | their 90th pct / max (deg) | cost at the estimate / "
        "at the Vicon poses | of which the data (D, cone) | of which the motion model (K, L) "
        "| oracle offset: RMSE | nearest optimum to the truth: RMSE |",
        "|---|---|---|---:|---:|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['push']} | {r['default'][0]:.2f} / {r['default'][1]:.2f} | "
            f"{r['offset_est']:+.2f} / {r['offset_true']:+.2f} | {r['offset_iqr']:.2f} | "
            f"{100 * r['cone_out']:.0f} % | {r['cone_p90']:.1f} / {r['cone_max']:.1f} | "
            f"{r['cost_est']:.1f} / {r['cost_true']:.1f} | "
            f"{part(r['terms_est'], DATA):.1f} / {part(r['terms_true'], DATA):.1f} | "
            f"{part(r['terms_est'], MOTION):.1f} / {part(r['terms_true'], MOTION):.1f} | "
            f"{r['oracle_offset'][0]:.2f} / {r['oracle_offset'][1]:.2f} | "
            f"{r['nearest'][0]:.2f} / {r['nearest'][1]:.2f} |")

    def med(key: str, j: int) -> float:
        return float(np.median([r[key][j] for r in rows]))

    def worst(key: str, j: int) -> float:
        return float(np.max([r[key][j] for r in rows]))

    lower = sum(r["cost_est"] < r["cost_true"] for r in rows)
    motion_up = sum(part(r["terms_true"], MOTION) > part(r["terms_est"], MOTION) for r in rows)
    data_up = sum(part(r["terms_true"], DATA) > part(r["terms_est"], DATA) for r in rows)
    lines += [
        "",
        "| over the pushes | default | oracle offset | nearest optimum to the truth |",
        "|---|---|---|---|",
        *(f"| {name} translation / rotation (mm / deg) | "
          + " | ".join(f"{f(k, 0):.2f} / {f(k, 1):.2f}"
                       for k in ("default", "oracle_offset", "nearest")) + " |"
          for name, f in (("median", med), ("worst", worst))),
        "| median net of the Vicon's error (quadrature, 0.5 mm / 0.5 deg) | "
        + " | ".join(f"{net(med(k, 0), VICON_MM):.2f} / {net(med(k, 1), VICON_DEG):.2f}"
                     for k in ("default", "oracle_offset", "nearest")) + " |",
        "",
        f"- The cost is lower at the estimate than at the Vicon poses on {lower} of "
        f"{len(rows)} pushes (the minimum is not at the truth there); the motion model's "
        f"part is higher at the Vicon poses on {motion_up}, the data's on {data_up}.",
        f"- Pushes within 1.5 mm and 1.5 deg: default "
        f"{sum(r['default'][0] <= 1.5 and r['default'][1] <= 1.5 for r in rows)}, oracle offset "
        f"{sum(r['oracle_offset'][0] <= 1.5 and r['oracle_offset'][1] <= 1.5 for r in rows)}, "
        f"nearest optimum "
        f"{sum(r['nearest'][0] <= 1.5 and r['nearest'][1] <= 1.5 for r in rows)} of {len(rows)}.",
    ]
    args.out.write_text("\n".join(lines) + "\n", encoding="utf-8")
    print(args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
