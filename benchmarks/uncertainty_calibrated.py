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

- *engine logs*: leave one log out over the clean and rough engine logs
  (problems/physics*.yaml, and those that benchmarks/uncertainty_collect.py --engine-dir
  added): each log's bands with the level of all the other engine logs; and (a second
  table) a level per kind, each log's bands with the level of the other logs of its own
  kind (clean or rough), and a relative level of all the other engine logs, whose floor
  and growth are in units of each log's own typical band (told no kind);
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


def typical_sd(r: dict) -> np.ndarray:
    """(3,) the log's own typical band: the median robust sd per component (truth-free, from
    the log's residuals through its robust covariance)."""
    v = r["robust"]["var"]
    return np.array([float(np.median(np.sqrt(v[v[:, i] > 0, i]))) if (v[:, i] > 0).any()
                     else 1.0 for i in range(3)])


def relative_level(rows: list[dict]):  # noqa: ANN201
    """A level whose floor and growth are in units of each log's own typical band
    (:func:`typical_sd`): every calibration log's errors and variances divided by it, then
    sized as the rig's level is. Applied to a later log in that log's own units, so one
    level follows each log's residual statistics (a rough log's wider band, a clean log's
    narrower one) without being told its kind."""
    from tactile_nlp.estimate.rig_calibration import ReferenceErrors

    items = []
    for r in rows:
        m = typical_sd(r)
        items.append(ReferenceErrors(r["name"], r["err"] / m, r["robust"]["var"] / m ** 2,
                                     r["success"]))
    from tactile_nlp.estimate.rig_calibration import size_model_error
    return size_model_error(items)


def zs_relative(r: dict, level) -> dict[str, np.ndarray]:  # noqa: ANN001
    """|error| / sd with a relative level (:func:`relative_level`) in the log's own units."""
    m = typical_sd(r)
    u = dict(r, err=r["err"] / m, robust=dict(r["robust"], var=r["robust"]["var"] / m ** 2))
    return zs(u, level, (0.0, 0.0, 0.0))


def level_text_relative(lev) -> str:  # noqa: ANN001
    return ("k " + ", ".join(f"{v:.2f}" for v in lev.scale) + "; s "
            + ", ".join(f"{v:.2f}" for v in lev.floor) + " typical sd; g "
            + ", ".join(f"{v:.2f}" for v in lev.growth) + " typical sd")


def kind_table(eng: list[dict], levels: dict[str, dict], figures: Path,
               figs: list) -> list[str]:
    """The engine logs, each held out, with every kind of level (``levels``: label -> log
    name -> (the level sized without that log, how to apply it)), pooled per kind of log
    and over all; and per held-out log."""
    zero = (0.0, 0.0, 0.0)

    def z_of(r: dict, label: str) -> dict[str, np.ndarray]:
        if label == "robust":
            return zs(r, None, zero)
        lev, how = levels[label][r["name"]]
        return zs_relative(r, lev) if how == "relative" else zs(r, lev, zero)

    labels = ["robust", *levels]
    lines = ["", "Every level, each engine log held out (its level sized without it): one level "
             "of the other engine logs (both kinds); a level per kind, sized on the other "
             "logs of its own kind only (clean on clean, rough on rough); and one relative "
             "level of the other engine logs (both kinds, told no kind), whose floor and "
             "growth are in units of each log's own typical band (its median robust sd: "
             "truth-free, from its residuals), so that it follows each log's residual "
             "statistics. Level sd: the level's own sd (`level_sd_pct`, first order, from "
             "the calibration logs' effective number of independent errors), min-max over "
             "the held-out levels, x / y / theta %.", "",
             "| data set | solves | level | x | y | theta | level sd % |",
             "|---|---:|---|---:|---:|---:|---|"]
    groups = [("engine clean", [r for r in eng if r["kind"] == "engine clean"]),
              ("engine rough", [r for r in eng if r["kind"] == "engine rough"]),
              ("engine, all", eng)]
    ok = [r for r in eng if r["success"]]
    if len(ok) < len(eng):  # a solve that failed (exit 3) makes no claim a user would keep
        groups += [("engine clean, solves that succeeded",
                    [r for r in ok if r["kind"] == "engine clean"]),
                   ("engine rough, solves that succeeded",
                    [r for r in ok if r["kind"] == "engine rough"])]
    new = [r for r in eng if Path(r["path"]).parent.name != "problems"]
    if new:
        groups += [("engine clean, new logs", [r for r in new if r["kind"] == "engine clean"]),
                   ("engine rough, new logs", [r for r in new if r["kind"] == "engine rough"])]
    for kind, rows in groups:
        if not rows:
            continue
        z = {label: {q: np.concatenate([z_of(r, label)[q] for r in rows]) for q in Q}
             for label in labels}
        for label in labels:
            sd = ("" if label == "robust"
                  else lsd_range([levels[label][r["name"]][0] for r in rows]))
            lines.append(f"| {kind} | {len(rows)} | {label} | "
                         + " | ".join(cell(z[label][q]) for q in Q) + f" | {sd} |")
        if kind in ("engine clean", "engine rough"):
            figs.append(robust_figure(kind, z, figures, stem="reliability_kind",
                                      legend="lower right", title_size=9))
    lines += ["", "Per held-out log (engine): % within 2 sd, " + " -> ".join(labels)
              + " (a failed solve, exit 3, marked).",
              "", "| log | x | y | theta |", "|---|---:|---:|---:|"]
    for r in eng:
        zz = [z_of(r, label) for label in labels]
        lines.append(f"| {r['name']}{'' if r['success'] else ' (failed)'} | " + " | ".join(
            " -> ".join(f"{100 * np.mean(z[q] < 2):.0f}" for z in zz) for q in Q) + " |")
    return lines


def real_physics_rows(work: Path, plain: list) -> list[str]:
    """The real pushes imported with the other half's physics profile and solved
    (benchmarks/uncertainty_real_physics.py), their bands with that profile's level."""
    from tactile_nlp.config.physics_profile import load_profile

    rows = load(work / "cache") if (work / "cache").is_dir() else []
    if not rows:
        return []
    lev = {h: load_profile(work / f"profile_{h}.yaml").model_error for h in ("A", "B")
           if (work / f"profile_{h}.yaml").is_file()}
    rows = [r for r in rows if r["name"].split("__")[0] in lev]
    if not rows:
        return []
    n_of = {h: sum(r["name"].startswith(h + "__") for r in rows) for h in ("A", "B")}
    got = {r["name"].split("__", 1)[1] for r in rows}
    same = [(r, lv, ref) for r, lv, ref in plain if r["name"] in got]
    z = {label: {q: np.concatenate([zs(r, lev[r["name"].split("__")[0]] if use else None,
                                       VICON)[q] for r in rows]) for q in Q}
         for label, use in (("robust", False), ("calibrated, held out", True))}
    z0 = {label: {q: np.concatenate([zs(r, lv if use else None, ref)[q]
                                     for r, lv, ref in same]) for q in Q}
          for label, use in (("robust", False), ("calibrated, held out", True))}
    lines = ["", "The real pushes with a rig's physics profile and its level "
             "(`benchmarks/uncertainty_real_physics.py`: `tactile-nlp calibrate "
             "--model-error --reference-std 0.5,0.5` on one half, then each push of the "
             "other half imported with `--physics` that profile and solved; the level of the "
             "profile on its bands), beside the same pushes imported without a profile (the "
             f"table above's level). Half A's profile checked on {n_of['A']} pushes of half "
             f"B, half B's on {n_of['B']} of half A.", "",
             "| data set | solves | import | bands | x | y | theta |",
             "|---|---:|---|---|---:|---:|---:|"]
    for label in ("robust", "calibrated, held out"):
        lines.append(f"| real pushes | {len(same)} | default | {label} | "
                     + " | ".join(cell(z0[label][q]) for q in Q) + " |")
    for label in ("robust", "calibrated, held out"):
        lines.append(f"| real pushes | {len(rows)} | `--physics` of the other half | "
                     f"{label} | " + " | ".join(cell(z[label][q]) for q in Q) + " |")
    lines += ["", "Their levels: " + "; ".join(f"half {h}: {level_text(lv)}"
                                                for h, lv in lev.items())]
    return lines


def main(argv: list[str] | None = None) -> int:
    from tactile_nlp.estimate.rig_calibration import size_model_error

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cache", type=Path, default=ROOT / "out" / "ucal")
    ap.add_argument("--out", type=Path, default=ROOT / "results" / "uncertainty_calibrated.md")
    ap.add_argument("--figures", type=Path, default=ROOT / "docs" / "figures")
    ap.add_argument("--real-physics", type=Path, default=ROOT / "out" / "ucal_physics",
                    help="the work folder of benchmarks/uncertainty_real_physics.py (the "
                    "real pushes with a physics profile and its level); absent: no such rows")
    ap.add_argument("--collect-args", default="--seeds 10 --pushes 100 --jobs 2 --engine-dir "
                    "out/more", help="the arguments benchmarks/uncertainty_collect.py filled "
                    "--cache with (named in the output's first lines)")
    a = ap.parse_args(argv)
    own = "".join(f" --{k} {os.path.relpath(v, ROOT)}" for k, v, d in (
        ("cache", a.cache, ROOT / "out" / "ucal"),
        ("out", a.out, ROOT / "results" / "uncertainty_calibrated.md")) if v.resolve() != d)
    allr = [r for r in load(a.cache) if "var" in r.get("robust", {})]
    sets: dict[str, list[tuple[dict, object, tuple]]] = {}  # name -> (solve, level, ref)
    levels: list[str] = []
    zero = (0.0, 0.0, 0.0)

    eng = [r for r in allr if r["kind"].startswith("engine")]
    n_eng = len(eng)
    other = f"the other {n_eng - 1}"
    kind_levels: dict[str, dict] = {other: {}, "its kind": {}, f"{other}, relative": {}}
    for r in eng:
        lev = size_model_error([item(o) for o in eng if o is not r])
        kind_levels[other][r["name"]] = (lev, "absolute")
        sets.setdefault("engine clean" if r["kind"] == "engine clean" else "engine rough",
                        []).append((r, lev, zero))
        sets.setdefault("engine, all", []).append((r, lev, zero))
        levels.append(f"| engine, without {r['name']} | {n_eng - 1} | {level_text(lev)} |")
    for r in eng:  # a level per kind: each log with the level of the other logs of its kind
        same = [o for o in eng if o["kind"] == r["kind"] and o is not r]
        if not same:
            continue
        lev = size_model_error([item(o) for o in same])
        kind_levels["its kind"][r["name"]] = (lev, "absolute")
        levels.append(f"| {r['kind']}, without {r['name']} | {len(same)} | "
                      f"{level_text(lev)} |")
    for r in eng:  # one relative level, told no kind
        lev = relative_level([o for o in eng if o is not r])
        kind_levels[f"{other}, relative"][r["name"]] = (lev, "relative")
        levels.append(f"| engine, relative, without {r['name']} | {n_eng - 1} | "
                      f"{level_text_relative(lev)} |")
    n_kind = {k: sum(r["kind"] == k for r in eng) for k in ("engine clean", "engine rough")}
    kind_levels[f"the other {'/'.join(str(n - 1) for n in n_kind.values())} of its kind"] = (
        kind_levels.pop("its kind"))
    kind_levels[f"{other}, relative"] = kind_levels.pop(f"{other}, relative")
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
             "", f"Command: `python benchmarks/uncertainty_calibrated.py{own}` (after `python "
             f"benchmarks/uncertainty_collect.py {a.collect_args}`, the more engine logs in "
             "out/more made by `python "
             "benchmarks/physics_logs.py square triangle hexagon --start upper-right "
             "--push-angle 15 --steps 3000 --problems-dir out/more` and `python "
             "benchmarks/physics_rough.py "
             "square triangle hexagon --start upper-right --push-angle 15 --samples 12000 "
             "--problems-dir out/more`; and `python benchmarks/uncertainty_real_physics.py`"
             " for the real pushes with a physics profile). Every number below comes from it.",
             "",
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
                  f"level of all {len(eng)} engine logs, the engine logs with that of all "
                  f"{len(real)} pushes.", "", "| data set | level from | x | y | theta |",
                  "|---|---|---:|---:|---:|"]
        for rows, src, ref_rows, ref in ((real, eng, VICON, zero), (eng, real, zero, VICON)):
            lev = size_model_error([item(o) for o in src], ref)
            z = {q: np.concatenate([zs(r, lev, ref_rows)[q] for r in rows]) for q in Q}
            lines.append(f"| {'real pushes' if rows is real else 'engine, all'} | "
                         f"{'engine' if src is eng else 'real pushes'} | "
                         + " | ".join(cell(z[q]) for q in Q) + " |")
    lines += real_physics_rows(a.real_physics, sets.get("real pushes", []))
    if eng and all(kind_levels.values()):
        lines += kind_table(eng, kind_levels, a.figures, figs)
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
