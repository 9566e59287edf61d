"""How far does each calibrated physics parameter move a held-out real push's estimate?

A study of the truth-free imports benchmarks/real_truthfree.py left in ``--work``
(``tf_<half>/<push>/problem.yaml``: each push imported with the profile of the other half,
the import's defaults). Each push is solved as imported (its ``out3`` solve is read, not
redone) and again, from its own start, with one of the profile's values changed
(``--set``): c_scale x 0.85 and x 1.15 (a moderately centre- and rim-heavy pressure,
results/pressure.md), mu_c -0.15 and +0.15 (about the profiles' Gauss-Newton sd, 0.12, plus),
and the prior mean of the push's own probe offset -0.5 and +0.5 mm. Per push and variant:
the estimate's translation / rotation RMSE against the Vicon poses (evaluation only) and,
in brackets, its RMS distance from the default estimate over the knots (truth-free: how
much the answer depends on that value). The best variant per push (by the larger of the
translation RMSE / 1.5 mm and the rotation RMSE / 1.5 deg) is an oracle: what choosing
that value per push with the truth would give. Each push's solves are kept in its
``sens.json`` (``--reuse``: read from there).

    python benchmarks/real_physics_sensitivity.py --work /tmp/rtf --out sensitivity.md
"""

from __future__ import annotations

import argparse
import json
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import yaml


def variants(problem: Path) -> dict[str, list[str]]:
    """The ``--set`` overrides of each variant of one import."""
    p = yaml.safe_load(problem.read_text())
    cs = p["estimation"]["physics"]["c_scale"]
    mu = p["estimation"]["friction_mu_c"]
    out = {f"c x {f:g}": [f"estimation.physics.c_scale={cs * f}"] for f in (0.85, 1.15)}
    for d in (-0.15, 0.15):
        m = max(0.05, mu + d)
        out[f"mu_c {d:+g}"] = [f"estimation.friction_mu_c={m}", f"friction.mu_c={m}"]
    for d in (-0.5, 0.5):
        out[f"offset prior {d:+g} mm"] = [f"estimation.physics.probe_offset_mm={d}"]
    return out


def one(problem: str, reuse: bool) -> dict:
    """Every variant of one import (a worker process), kept in its sens.json."""
    from tactile_nlp.config.problem import load_problem
    from tactile_nlp.estimate.pipeline import estimate, load_data

    keep = Path(problem).parent / "sens.json"
    done = json.loads(keep.read_text()) if reuse and keep.is_file() else {}
    for name, sets in variants(Path(problem)).items():
        if name in done:
            continue
        pr = load_problem(problem, sets)
        log, truth, _ = load_data(pr)
        r = estimate(pr, log, truth)
        done[name] = {"poses": np.asarray(r.poses).tolist(),
                      "t": float(r.metrics["translation_rmse_mm"]),
                      "r": float(r.metrics["rotation_rmse_deg"])}
        keep.write_text(json.dumps(done), encoding="utf-8")
    return done


def apart(a: list, b: list) -> tuple[float, float]:
    """RMS distance (mm, deg) between two pose sequences at the same knots."""
    p, q = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return (float(np.sqrt(np.mean(np.sum((p[:, :2] - q[:, :2]) ** 2, axis=1)))),
            float(np.degrees(np.sqrt(np.mean((p[:, 2] - q[:, 2]) ** 2)))))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--work", type=Path, required=True, help="real_truthfree.py's --work")
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--reuse", action="store_true", help="keep the solves in sens.json files")
    args = ap.parse_args()
    probs = sorted(str(d / "problem.yaml") for h in ("A", "B")
                   for d in (args.work / f"tf_{h}").iterdir()
                   if (d / "problem.yaml").is_file() and (d / "out3" / "result.json").is_file())
    with ProcessPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        got = list(pool.map(one, probs, [args.reuse] * len(probs)))
    names = list(variants(Path(probs[0])))
    lines = ["# How far each calibrated physics value moves a held-out real push's estimate", "",
             f"Command: `python benchmarks/real_physics_sensitivity.py --work {args.work} --out "
             f"{args.out}" + (f" --jobs {args.jobs}" if args.jobs != 1 else "")
             + (" --reuse" if args.reuse else "") + "` (after benchmarks/real_truthfree.py "
             "with that --work). Method: the docstring of benchmarks/real_physics_sensitivity.py."
             " Cells: RMSE against the Vicon, mm / deg [RMS distance from the default "
             "estimate, mm / deg].", "",
             "| push | default | " + " | ".join(names) + " | best (oracle) |",
             "|---|---|" + "---|" * (len(names) + 1)]
    moved: dict[str, dict[str, list]] = {}
    for prob, done in zip(probs, got):
        base = json.loads((Path(prob).parent / "out3" / "result.json").read_text())
        t0, r0 = base["metrics"]["translation_rmse_mm"], base["metrics"]["rotation_rmse_deg"]
        push = Path(prob).parent.name.replace("motion_surface=abs_shape=", "")
        cells, best = [], (max(t0 / 1.5, r0 / 1.5), "default", t0, r0)
        for n in names:
            v = done[n]
            d = apart(base["poses"], v["poses"])
            moved.setdefault(push.split("_")[0], {}).setdefault(n, []).append(d)
            cells.append(f"{v['t']:.2f} / {v['r']:.2f} [{d[0]:.2f} / {d[1]:.2f}]")
            best = min(best, (max(v["t"] / 1.5, v["r"] / 1.5), n, v["t"], v["r"]))
        lines.append(f"| {push} | {t0:.2f} / {r0:.2f} | " + " | ".join(cells)
                     + f" | {best[2]:.2f} / {best[3]:.2f} ({best[1]}) |")
    lines += ["", "Largest distance from the default estimate per shape (mm / deg):", "",
              "| shape | " + " | ".join(names) + " |", "|---|" + "---|" * len(names)]
    for shape, per in sorted(moved.items()):
        lines.append(f"| {shape} | " + " | ".join(
            f"{max(d[0] for d in per[n]):.2f} / {max(d[1] for d in per[n]):.2f}"
            for n in names) + " |")
    args.out.write_text("\n".join(lines) + "\n", encoding="utf-8")
    print(args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
