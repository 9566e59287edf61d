"""A model-error level calibrated on logs with reference poses, checked on held-out logs.

The level (``tactile-nlp calibrate --model-error``; :mod:`tactile_nlp.posterior.model_error`):
per pose component the robust band's scale k and a floor s, error ~ N(0, k^2 v + s^2),
sized by maximum likelihood against the calibration logs' reference poses. Here it is
sized with the same function the command calls
(:func:`tactile_nlp.estimate.rig_calibration.size_model_error`) on the solves that
``benchmarks/uncertainty_collect.py`` cached (each log solved once with the defaults, its
robust covariance; the level changes the bands only, never the estimate, so a held-out
log's solve is the same with or without it), and every log is checked with a level sized
on other logs only:

- *engine logs*: leave one log out over the eight clean and rough engine logs
  (problems/physics*.yaml): each log's bands with the level of the other seven; and, a
  level per kind (a second table), each log's bands with the level of the other three
  logs of its own kind (clean or rough);
- *real pushes*: the pushes in two halves (alternate pushes, as in
  benchmarks/uncertainty_robust.py); half B with the level of half A and half A with that
  of half B. The Vicon's own error (0.5 mm, 0.5 deg) is folded in quadrature, in the
  calibration as the reference's error and in the check as in the robust study;
- *simulated*: the 30 simulated solves in two halves by seed (seeds 0-4, 5-9), each with
  the level of the other (where the model is right the level should stay near 1);
- *default job*: with the level of all 30 simulated solves (the same simulator, other logs).

Cells: pooled % of knots within 2 sd (k95: the factor the bands would still need), target
80-98 %. Reliability diagrams: observed coverage against the claimed level, robust and
calibrated (held out), per data set.

Usage: ``python benchmarks/uncertainty_calibrated.py [--cache out/ucal] [--out
results/uncertainty_calibrated.md] [--figures docs/figures]``.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from uncertainty_collect import load  # noqa: E402
from uncertainty_robust import figure as robust_figure  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
VICON = (0.5, 0.5, math.radians(0.5))
Q = ("x", "y", "theta")


def item(r: dict):  # noqa: ANN201
    from tactile_nlp.estimate.rig_calibration import ReferenceErrors

    return ReferenceErrors(r["name"], r["err"], r["robust"]["var"], r["success"])


def zs(r: dict, level, ref: tuple) -> dict[str, np.ndarray]:  # noqa: ANN001
    """|error| / sqrt(var + ref^2) per component, the level applied (None: robust)."""
    from tactile_nlp.posterior.model_error import inflate_pose_cov

    v = r["robust"]["var"]
    if level is not None:
        c = np.zeros((len(v), 3, 3))
        c[:, range(3), range(3)] = v
        v = np.diagonal(inflate_pose_cov(c, level), axis1=1, axis2=2)
    out = {}
    for i, q in enumerate(Q):
        keep = v[:, i] > 0
        out[q] = np.abs(r["err"][keep, i]) / np.sqrt(v[keep, i] + ref[i] ** 2)
    return out


def cell(z: np.ndarray) -> str:
    return f"**{100 * np.mean(z < 2):.1f}** ({np.quantile(z, 0.9545) / 2:.2f})"


def level_text(lev) -> str:  # noqa: ANN001
    k = ", ".join(f"{v:.2f}" for v in lev.scale)
    return (f"k {k}; s {lev.floor[0]:.3f} mm, {lev.floor[1]:.3f} mm, "
            f"{math.degrees(lev.floor[2]):.3f} deg; g {lev.growth[0]:.3f} mm, "
            f"{lev.growth[1]:.3f} mm, {math.degrees(lev.growth[2]):.3f} deg; correlation "
            + ", ".join(f"{v:.0f}" for v in lev.correlation_knots) + " knots")


def figure(name: str, rows: dict[str, dict[str, np.ndarray]], out: Path) -> Path:
    """Reliability diagrams of one data set: the robust bands and the calibrated ones."""
    return robust_figure(name, rows, out, stem="reliability_rig", legend="lower right",
                         title_size=9)


def lsd_range(levs: list) -> str:  # noqa: ANN001
    """The levels' own sd (level_sd_pct, first order), min-max over levels, x / y / theta."""
    return " / ".join(f"{min(lv.level_sd_pct[i] for lv in levs):.0f}-"
                      f"{max(lv.level_sd_pct[i] for lv in levs):.0f}" for i in range(3))


def kind_table(kind_sets: dict, pooled_level: dict, figures: Path, figs: list) -> list[str]:
    """A level per kind of engine log, held out: each log with the level of the other logs
    of its kind, beside the level of the other seven (one level for the whole engine)."""
    zero = (0.0, 0.0, 0.0)
    lines = ["", "A level per kind (engine logs): each log held out and checked with the "
             "level sized on the other logs of its kind only (a clean log with the other "
             "three clean ones, a rough log with the other three rough ones), beside the "
             "level of the other seven. Level sd: the level's own sd (`level_sd_pct`, "
             "first order, from the calibration logs' effective number of independent "
             "errors), min-max over the held-out levels, x / y / theta %.", "",
             "| data set | solves | level from | x | y | theta | level sd % |",
             "|---|---:|---|---:|---:|---:|---|"]
    every: dict[str, list] = {"one": [], "kind": []}
    for kind in ("engine clean", "engine rough"):
        rows = kind_sets.get(kind, [])
        if not rows:
            continue
        one = [pooled_level[r["name"]] for r, _ in rows]
        z = {"robust": {q: np.concatenate([zs(r, None, zero)[q] for r, _ in rows])
                        for q in Q},
             "the other seven": {q: np.concatenate([zs(r, pooled_level[r["name"]], zero)[q]
                                                    for r, _ in rows]) for q in Q},
             f"the other {len(rows) - 1} of its kind": {
                 q: np.concatenate([zs(r, lev, zero)[q] for r, lev in rows]) for q in Q}}
        for label, levs in (("the other seven", one),
                            (f"the other {len(rows) - 1} of its kind",
                             [lev for _, lev in rows])):
            lines.append(f"| {kind} | {len(rows)} | {label} | "
                         + " | ".join(cell(z[label][q]) for q in Q)
                         + f" | {lsd_range(levs)} |")
        every["one"] += [(r, pooled_level[r["name"]]) for r, _ in rows]
        every["kind"] += rows
        figs.append(robust_figure(kind, z, figures, stem="reliability_kind",
                                  legend="lower right", title_size=9))
    for label, key in (("the other seven", "one"), ("the other logs of its kind", "kind")):
        z = {q: np.concatenate([zs(r, lev, zero)[q] for r, lev in every[key]]) for q in Q}
        lines.append(f"| engine, all | {len(every[key])} | {label} | "
                     + " | ".join(cell(z[q]) for q in Q)
                     + f" | {lsd_range([lev for _, lev in every[key]])} |")
    lines += ["", "Per held-out log (engine), a level per kind: % within 2 sd, robust -> "
              "the other seven's level -> its kind's.", "", "| log | x | y | theta |",
              "|---|---:|---:|---:|"]
    for r, lev in every["kind"]:
        z0, z1, z2 = zs(r, None, zero), zs(r, pooled_level[r["name"]], zero), zs(r, lev, zero)
        lines.append(f"| {r['name']} | " + " | ".join(
            " -> ".join(f"{100 * np.mean(z[q] < 2):.0f}" for z in (z0, z1, z2))
            for q in Q) + " |")
    return lines


def main(argv: list[str] | None = None) -> int:
    from tactile_nlp.estimate.rig_calibration import size_model_error

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cache", type=Path, default=ROOT / "out" / "ucal")
    ap.add_argument("--out", type=Path, default=ROOT / "results" / "uncertainty_calibrated.md")
    ap.add_argument("--figures", type=Path, default=ROOT / "docs" / "figures")
    a = ap.parse_args(argv)
    allr = [r for r in load(a.cache) if "var" in r.get("robust", {})]
    sets: dict[str, list[tuple[dict, object, tuple]]] = {}  # name -> (solve, level, ref)
    levels: list[str] = []
    zero = (0.0, 0.0, 0.0)

    eng = [r for r in allr if r["kind"].startswith("engine")]
    pooled_level: dict[str, object] = {}  # log -> the level of the other seven
    for r in eng:
        lev = size_model_error([item(o) for o in eng if o is not r])
        pooled_level[r["name"]] = lev
        sets.setdefault("engine clean" if r["kind"] == "engine clean" else "engine rough",
                        []).append((r, lev, zero))
        sets.setdefault("engine, all", []).append((r, lev, zero))
        levels.append(f"| engine, without {r['name']} | 7 | {level_text(lev)} |")
    kind_sets: dict[str, list[tuple[dict, object]]] = {}  # kind -> (solve, level of its kind)
    for r in eng:  # a level per kind: each log with the level of the other logs of its kind
        same = [o for o in eng if o["kind"] == r["kind"] and o is not r]
        if not same:
            continue
        lev = size_model_error([item(o) for o in same])
        kind_sets.setdefault(r["kind"], []).append((r, lev))
        levels.append(f"| {r['kind']}, without {r['name']} | {len(same)} | "
                      f"{level_text(lev)} |")
    real = [r for r in allr if r["kind"] == "real pushes"]
    if len(real) >= 2:
        halves = {"A": real[0::2], "B": real[1::2]}
        for held, cal in (("B", "A"), ("A", "B")):
            lev = size_model_error([item(o) for o in halves[cal]], VICON)
            sets.setdefault(f"real pushes, half {held}", []).extend(
                (r, lev, VICON) for r in halves[held])
            sets.setdefault("real pushes", []).extend((r, lev, VICON) for r in halves[held])
            levels.append(f"| real pushes, half {cal} | {len(halves[cal])} | "
                          f"{level_text(lev)} |")
    sim = [r for r in allr if r["kind"] == "simulated"]
    if sim:
        seed = {r["name"]: int(r["name"].rsplit("_", 1)[1]) for r in sim}
        halves = {"0-4": [r for r in sim if seed[r["name"]] < 5],
                  "5-9": [r for r in sim if seed[r["name"]] >= 5]}
        for held, cal in (("5-9", "0-4"), ("0-4", "5-9")):
            lev = size_model_error([item(o) for o in halves[cal]])
            sets.setdefault("simulated", []).extend((r, lev, zero) for r in halves[held])
            levels.append(f"| simulated, seeds {cal} | {len(halves[cal])} | "
                          f"{level_text(lev)} |")
        dj = [r for r in allr if r["kind"] == "default job"]
        if dj:
            lev = size_model_error([item(o) for o in sim])
            sets["default job"] = [(dj[0], lev, zero)]
            levels.append(f"| simulated, all seeds | {len(sim)} | {level_text(lev)} |")

    order = ["simulated", "default job", "engine clean", "engine rough", "engine, all",
             "real pushes",
             "real pushes, half A", "real pushes, half B"]
    lines = ["# A model-error level calibrated on reference poses, checked on held-out logs",
             "", "Command: `python benchmarks/uncertainty_calibrated.py` (after `python "
             "benchmarks/uncertainty_collect.py --seeds 10 --pushes 100 --jobs 2`). Every "
             "number below comes from it.", "",
             __doc__.split("\n\n", 1)[1].split("Usage:")[0].strip(), "",
             "| data set | solves | bands | x | y | theta |", "|---|---:|---|---:|---:|---:|"]
    figs = []
    for name in order:
        if name not in sets:
            continue
        rows = sets[name]
        pooled = {}
        for label, use in (("robust", False), ("calibrated, held out", True)):
            z = {q: np.concatenate([zs(r, lev if use else None, ref)[q]
                                    for r, lev, ref in rows]) for q in Q}
            pooled[label] = z
            lines.append(f"| {name} | {len(rows)} | {label} | "
                         + " | ".join(cell(z[q]) for q in Q) + " |")
        if not name.startswith("real pushes,") and name != "engine, all":
            figs.append(figure(name, pooled, a.figures))
    if eng and real:  # another rig's level: the assumption the level rests on, tested
        lines += ["", "Another rig's level (not a valid use; the assumption it breaks: the "
                  "later logs are of the calibration logs' rig): the real pushes with the "
                  "level of all eight engine logs, the engine logs with that of all 57 "
                  "pushes.", "", "| data set | level from | x | y | theta |",
                  "|---|---|---:|---:|---:|"]
        for rows, src, ref_rows, ref in ((real, eng, VICON, zero), (eng, real, zero, VICON)):
            lev = size_model_error([item(o) for o in src], ref)
            z = {q: np.concatenate([zs(r, lev, ref_rows)[q] for r in rows]) for q in Q}
            lines.append(f"| {'real pushes' if rows is real else 'engine, all'} | "
                         f"{'engine' if src is eng else 'real pushes'} | "
                         + " | ".join(cell(z[q]) for q in Q) + " |")
    if kind_sets:
        lines += kind_table(kind_sets, pooled_level, a.figures, figs)
    lines += ["", "Per held-out log (engine): % within 2 sd, robust -> calibrated.", "",
              "| log | x | y | theta |", "|---|---:|---:|---:|"]
    for name in ("engine clean", "engine rough"):
        for r, lev, ref in sets.get(name, []):
            z0, z1 = zs(r, None, ref), zs(r, lev, ref)
            lines.append(f"| {r['name']} | " + " | ".join(
                f"{100 * np.mean(z0[q] < 2):.0f} -> {100 * np.mean(z1[q] < 2):.0f}"
                for q in Q) + " |")
    lines += ["", "The levels (k: the robust band's scale x, y, theta; s: the floor; g: the "
              "growth, its sd at the log's end; the standardised errors' correlation "
              "length, median over the calibration logs):", "",
              "| calibrated on | logs | level |", "|---|---:|---|", *levels, "",
              "Figures: " + ", ".join(f"`{os.path.relpath(f, ROOT)}`" for f in figs), ""]
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text("\n".join(lines) + "\n")
    print("\n".join(lines[lines.index("| data set | solves | bands | x | y | theta |"):]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
