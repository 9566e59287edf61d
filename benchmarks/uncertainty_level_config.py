"""Why a model-error level sized by ``calibrate --model-error`` over-covers the real pushes
imported with the same physics profile: the level sized on solves made as calibrate makes
them, against one sized on solves made as a later push is solved, both checked on the other
half's pushes imported with the profile.

The pushes are the imports of benchmarks/uncertainty_collect.py (``--pushes``: the folder
benchmarks/uncertainty_robust.py imports into; made here where it holds none), sorted by
name, in the two halves of
benchmarks/uncertainty_calibrated.py (alternate pushes); ``--stride S`` keeps every S-th push
of each half (the CPU). For each half H and the other half O:

1. ``tactile-nlp calibrate <H> --no-cv --out profile_H.yaml``: the
   physics of H (c scale, mu_c, probe offset), as ``calibrate --model-error`` calibrates it;
2. *calibrate's solves*: each push of H as ``calibrate --model-error`` solves it to size the
   level (the default import, the profile's values known: ``estimate.calibrate.
   profile_problem``, the overrides below);
3. *the import's solves*: each push of H imported with ``tactile-nlp import mit-push
   --physics profile_H.yaml`` and solved (what a later push of the rig gets: contacts
   from the probe, its own probe offset about the profile's, the cone's Cauchy loss);
4. two levels (``estimate.rig_calibration.size_model_error``, the Vicon's 0.5 mm / 0.5 deg
   as the reference's error): from 2 and from 3;
5. the pushes of O imported with ``--physics profile_H.yaml`` and solved: their robust
   bands, with each level, against the Vicon (its error in quadrature); and a third level,
   cross-fitted: sized on the solves of 5 for the other profile (H's pushes imported with
   O's profile: solved as a later push, with physics not fitted on them), which reads H's
   Vicon poses only.

Every solve as benchmarks/uncertainty_collect.py solves (its cache; the estimate is the
same with or without a level). The truth is read for the calibration's reference (H's
Vicon poses, on purpose, as calibrate does) and for evaluation only.

Usage: ``python benchmarks/uncertainty_level_config.py [--work out/ucal_config]
[--pushes out/uncertainty_robust] [--stride 2] [--jobs 1] [--out
results/uncertainty_level_config.md] [--figures docs/figures]``.
"""

from __future__ import annotations

import argparse
import math
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from uncertainty_calibrated import VICON, Q, cell, item, level_text, zs  # noqa: E402
from uncertainty_collect import run  # noqa: E402
from uncertainty_real_physics import h5_of, half_profile, halves, tool  # noqa: E402
from uncertainty_robust import figure as robust_figure  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def calibrate_overrides(profile: Path) -> list[str]:
    """The overrides that make a default import's problem the one ``calibrate
    --model-error`` solves with the profile (``estimate.calibrate.profile_problem``)."""
    from tactile_nlp.config.physics_profile import load_profile

    p = load_profile(profile)
    return ["estimation.physics.c=known", "estimation.physics.mu_c=known",
            "estimation.physics.probe_offset=known",
            f"estimation.physics.c_scale={p.c_scale!r}",
            f"estimation.physics.probe_offset_mm={p.probe_offset_mm!r}",
            f"estimation.friction_mu_c={p.mu_c!r}", "estimation.limit_surface=shape"]


def imported(h5: Path, profile: Path, dest: Path) -> Path | None:
    """The push imported with ``--physics profile`` into ``dest`` (None: the import failed)."""
    if not (dest / "problem.yaml").exists() and not tool(
            "import", "mit-push", str(h5), "--physics", str(profile), "--out", str(dest),
            stop=False):
        return None
    return dest / "problem.yaml"


def configured(r: dict):  # noqa: ANN201
    """The solve's ReferenceErrors with the settings it was solved with."""
    from dataclasses import replace

    from tactile_nlp.config.problem import load_problem
    from tactile_nlp.config.solve_settings import LEVEL_KEYS, SolveSettings

    return replace(item(r), configuration=SolveSettings.of(
        load_problem(r["path"], r["overrides"]), LEVEL_KEYS))


def summary(rows: list[dict]) -> str:
    """Median over pushes of the RMS error and of the median robust sd, x / y mm, theta deg;
    their ratio; how many of the solves converged (the solver's success)."""
    rms = np.array([np.sqrt(np.mean(r["err"] ** 2, axis=0)) for r in rows])
    sd = np.array([np.sqrt(np.median(r["robust"]["var"][1:], axis=0)) for r in rows])
    f = np.array([1.0, 1.0, 180 / math.pi])
    a, b = np.median(rms, axis=0) * f, np.median(sd, axis=0) * f
    return (f"{a[0]:.2f} / {a[1]:.2f} / {a[2]:.2f} | {b[0]:.3f} / {b[1]:.3f} / {b[2]:.3f} | "
            + " / ".join(f"{x / y:.1f}" for x, y in zip(a, b))
            + f" | {sum(bool(r['success']) for r in rows)} of {len(rows)}")


def main(argv: list[str] | None = None) -> int:
    from uncertainty_collect import load

    from tactile_nlp.config.physics_profile import PhysicsProfile, save_profile
    from tactile_nlp.estimate.rig_calibration import TooFewSolves, size_model_error

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--work", type=Path, default=ROOT / "out" / "ucal_config")
    ap.add_argument("--pushes", type=Path, default=ROOT / "out" / "uncertainty_robust")
    ap.add_argument("--stride", type=int, default=2)
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--profiles", default="A,B", help="the halves whose profile is "
                    "calibrated and checked on the other half (default both: A,B)")
    ap.add_argument("--out", type=Path,
                    default=ROOT / "results" / "uncertainty_level_config.md")
    ap.add_argument("--figures", type=Path, default=ROOT / "docs" / "figures")
    a = ap.parse_args(argv)
    if not any(a.pushes.glob("*/problem.yaml")):  # the imports of uncertainty_collect.py
        from uncertainty_robust import import_pushes

        import_pushes(argparse.Namespace(work=a.pushes, pushes=100))
    h = {k: v[::a.stride] for k, v in halves(a.pushes).items()}
    if not h["A"] or not h["B"]:
        raise SystemExit(f"{a.pushes}: no imported pushes")
    cache = a.work / "cache"
    cache.mkdir(parents=True, exist_ok=True)
    jobs = []
    for cal, held in (("A", "B"), ("B", "A")):
        if cal not in a.profiles.split(","):
            continue
        prof = half_profile(a.work, cal, h[cal], stop=False)
        over = calibrate_overrides(prof)
        for f in h[cal]:
            jobs.append(("real pushes", f"calib{cal}__{f.name}", str(f / "problem.yaml"), over))
            p = imported(h5_of(f), prof, a.work / f"self_{cal}" / f.name)
            if p is not None:
                jobs.append(("real pushes", f"import{cal}__{f.name}", str(p), []))
        for f in h[held]:
            p = imported(h5_of(f), prof, a.work / f"with_{cal}" / f.name)
            if p is not None:
                jobs.append(("real pushes", f"held{cal}__{f.name}", str(p), []))
    with ProcessPoolExecutor(max_workers=a.jobs) as pool:
        for name in pool.map(run, jobs, [cache] * len(jobs), chunksize=1):
            print(name, flush=True)

    rows = [r for r in load(cache) if "var" in r.get("robust", {})]
    by = {}
    for r in rows:
        tag, name = r["name"].split("__", 1)
        by.setdefault(tag, []).append(r)
    lines = ["# A model-error level sized as calibrate sizes it, against one sized as a later "
             "push is solved", "",
             f"Command: `python benchmarks/uncertainty_level_config.py --stride {a.stride}"
             + ("" if a.profiles == "A,B" else f" --profiles {a.profiles}") + "` "
             "(it imports the pushes first where --pushes holds none, as "
             "benchmarks/uncertainty_collect.py does). Every number below comes from it.", "",
             __doc__.split("\n\n", 1)[1].split("Usage:")[0].strip(), "",
             "The calibration pushes, solved both ways (medians over the pushes): the RMS "
             "error against the Vicon, the median robust sd, and their ratio, x / y mm, "
             "theta deg; passed: the solves that passed their checks (exit 0).", "",
             "| half | solves | pushes | RMS error | robust sd | ratio | passed |",
             "|---|---|---:|---|---|---|---:|"]
    levels: dict[str, dict[str, object]] = {}
    undecided: list[str] = []  # levels no calibration could size (too few solves passed)
    for cal in ("A", "B"):
        for tag, label in ((f"calib{cal}", "as calibrate solves them"),
                           (f"import{cal}", "as the import with the profile")):
            if by.get(tag):
                lines.append(f"| {cal} | {label} | {len(by[tag])} | {summary(by[tag])} |")
                items = [configured(r) for r in by[tag]]
                try:  # the solves that passed their checks, as calibrate sizes it
                    lev = size_model_error(items, VICON)
                except TooFewSolves as e:
                    undecided.append(f"half {cal}, {label}: {e}")
                    lev = None
                if lev is not None:
                    levels.setdefault(cal, {})[label] = lev
                    # the level alone, for `solve --set estimation.uncertainty.model_error=F`
                    save_profile(PhysicsProfile(physics=False, model_error=lev),
                                 a.work / f"level_{cal}_{tag[:-1]}.yaml",
                                 f"Model-error level of benchmarks/uncertainty_level_config."
                                 f"py: half {cal}'s pushes solved {label}.")
                if tag.startswith("calib"):  # as before: the failed solves counted too
                    levels.setdefault(cal, {})[f"{label}, failed solves counted"] = \
                        size_model_error(items, VICON, include_failed=True)
    for cal, other in (("A", "B"), ("B", "A")):  # cross-fitted: out-of-sample physics
        if by.get(f"held{other}"):
            try:
                levels.setdefault(cal, {})["on the other half's held-out solves"] = \
                    size_model_error([configured(r) for r in by[f"held{other}"]], VICON)
            except TooFewSolves as e:
                undecided.append(f"half {cal}, cross-fitted: {e}")
    lines += ["", "Each level is sized, as `calibrate --model-error` sizes it, on the "
              "calibration solves that passed their checks (exit 0); a failed solve is left "
              "out (*failed solves counted*: the level sized on all of them, as before, for "
              "comparison)." + (" Where fewer than three passed, no level:" if undecided
                                else "")]
    lines += [f"- {u}" for u in undecided]
    lines += ["", "Held out: the other half's pushes imported with `--physics profile_H.yaml`; "
              "pooled % of knots within 2 sd (k95), target 80-98 %.", "",
              "| profile of | held-out pushes | bands | x | y | theta |",
              "|---|---:|---|---:|---:|---:|"]
    pooled: dict[str, dict[str, list]] = {}
    for cal in ("A", "B"):
        held = by.get(f"held{cal}", [])
        if not held:
            continue
        bands = [("robust", None)] + [(f"+ level sized {k}", lv)
                                      for k, lv in levels.get(cal, {}).items()]
        for label, lev in bands:
            z = {q: np.concatenate([zs(r, lev, VICON)[q] for r in held]) for q in Q}
            for q in Q:
                pooled.setdefault(label, {}).setdefault(q, []).append(z[q])
            lines.append(f"| {cal} | {len(held)} | {label} | "
                         + " | ".join(cell(z[q]) for q in Q) + " |")
    n = sum(len(by.get(f"held{c}", [])) for c in "AB")
    for label, z in pooled.items():
        lines.append(f"| both | {n} | {label} | "
                     + " | ".join(cell(np.concatenate(z[q])) for q in Q) + " |")
    if pooled:  # the reliability diagram of both halves pooled, one panel a level
        short = {"robust": "robust", "+ level sized as calibrate solves them":
                 "calibrate's level", "+ level sized as calibrate solves them, failed solves "
                 "counted": "calibrate's level, failed counted",
                 "+ level sized as the import with the profile":
                 "level of the import's solves", "+ level sized on the other half's "
                 "held-out solves": "cross-fitted level"}
        fig = robust_figure("real pushes with a profile", {
            short.get(k, k): {q: np.concatenate(v[q]) for q in Q} for k, v in pooled.items()},
            a.figures, stem="reliability_level_config", legend="lower right", title_size=9)
        lines += ["", f"Figure: `{fig.resolve().relative_to(ROOT)}` (both halves pooled)."]
    lines += ["", "The levels:", "", "| half | sized on solves | level |", "|---|---|---|"]
    for cal, levs in levels.items():
        for label, lev in levs.items():
            lines.append(f"| {cal} | {label} | {level_text(lev)} |")
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
