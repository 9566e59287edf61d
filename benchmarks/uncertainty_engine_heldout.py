"""The per-kind model-error levels on engine logs no level was sized on: out of sample.

Command: ``nice -n 10 python benchmarks/uncertainty_engine_heldout.py`` (after ``python
benchmarks/uncertainty_collect.py --seeds 0 --pushes 0 --jobs 1 --only "engine clean,engine
rough" --engine-dir out/more --cache out/ucal_engine``, the 14 engine logs the levels and the
kind rule were read off; out/more made as results/uncertainty_calibrated_engine.md says).

What is checked. results/uncertainty_calibrated_engine.md sized a model-error level per kind
of engine log (clean, rough) and results/level_kind.md read the kind off each log (a force
stream: real; an irregular clock, sd / median of the time steps above 0.05, or more than 1
contact on/off change per 1,000 rows: rough engine; else clean), both on the same 14 logs:
in sample. Here the rule (``benchmarks/level_kind.py``'s ``kind_of``) and the levels sized on
the 14 (``tactile_nlp.estimate.rig_calibration.size_model_error``: the clean level on the 7
clean logs, the rough level on the 7 rough ones, each on the solves of them that passed
their checks, as ``calibrate --model-error-only`` sizes them) are applied, unchanged, to
fresh engine logs made here
(``tactile_nlp.bench.engine_logs`` and ``rough_logs``, the generators of the committed logs):
other starts and push angles, two shapes no engine log had (a pentagon, a 120 x 70 mm
rectangle), shorter logs (0.66-1.32 revolutions of the probe around the object; the
3,000-step clean in-sample logs make 1.1, the 18,000-sample rough ones about 1.5), and for
the rough logs other flicker / jitter seeds. Also, apart, the rough logs' physics
(rim-heavy support) recorded cleanly (every control step a row, a regular clock, no
flicker): another rig the rule cannot tell from a clean one. Each log is solved once with
the defaults (``benchmarks/uncertainty_collect.solve_case``: robust covariance; the truth for
evaluation only) and its knots' errors checked against its robust bands widened by the level
of the kind the rule read off it.

Batch 2 (``--batch 2``) is a second set of fresh logs, made after batch 1 had been read (its
logs were looked at when the levels' flaws were found, so they are no longer out of
sample): 6 clean and 3 rough, other corners, push angles and seeds again, and a trapezoid,
a shape no engine log had; the rough ones 6,000 samples (0.4-0.5 revolutions). Batch 3
(``--batch 3``), made after batch 2 had been read: 4 rough logs of 18,000 samples, the
in-sample rough logs' length (about 1.5 revolutions), so that the rough level is checked
on solves that can pass.

Cells: pooled % of knots within 2 sd (k95: the factor the bands would still need); target
80-98 %.

Usage: ``python benchmarks/uncertainty_engine_heldout.py [--batch 1] [--work out/engine_heldout]
[--insample out/ucal_engine] [--jobs 1] [--only NAMES] [--out
results/uncertainty_engine_heldout.md] [--figures docs/figures]``.
"""

from __future__ import annotations

import argparse
import math
import os
import pickle
import re
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from level_kind import features, kind_of  # noqa: E402
from uncertainty_calibrated import cell, item, level_text, zs  # noqa: E402
from uncertainty_collect import load, map_jobs, solve_case  # noqa: E402
from uncertainty_robust import figure as robust_figure  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
Q = ("x", "y", "theta")
ZERO = (0.0, 0.0, 0.0)
# new objects: (source shape whose YAML is edited, polygon)
NEW_SHAPES = {
    "pentagon": ("square", [[round(55 * math.cos(math.pi / 2 + 2 * math.pi * i / 5), 3),
                             round(55 * math.sin(math.pi / 2 + 2 * math.pi * i / 5), 3)]
                            for i in range(5)]),
    "rectangle": ("square", [[-60, -35], [60, -35], [60, 35], [-60, 35]]),
    "trapezoid": ("square", [[-55, -40], [55, -40], [30, 40], [-30, 40]]),
}
# (made as, shape, start corner, push angle deg, length, seed): clean length in control steps
# of 0.2 mm, rough in 50 Hz samples of 0.04 mm; "rim clean": the rough logs' physics,
# recorded as the clean logs are (length in 50 Hz samples)
LOGS = [
    ("clean", "square", "lower-right", 5.0, 2500, 0),
    ("clean", "triangle", "upper-left", 20.0, 2500, 0),
    ("clean", "hexagon", "lower-right", 12.0, 3000, 0),
    ("clean", "pentagon", "lower-left", 10.0, 3000, 0),
    ("clean", "rectangle", "upper-right", 15.0, 2500, 0),
    ("rough", "square", "upper-left", 20.0, 9000, 7),
    ("rough", "triangle", "lower-right", 5.0, 10000, 11),
    ("rough", "hexagon", "upper-left", 12.0, 10000, 5),
    ("rough", "pentagon", "upper-right", 15.0, 10000, 3),
    ("rough", "rectangle", "lower-left", 8.0, 10000, 9),
    ("rim clean", "square", "lower-right", 10.0, 10000, 0),
]
# a second batch, made after the first had been read (its 11 logs were looked at when the
# levels' flaws were found, so they are no longer out of sample): other corners, angles and
# seeds again, and a trapezoid, a shape no engine log had
LOGS_2 = [
    ("clean", "square", "upper-left", 25.0, 2800, 0),
    ("clean", "triangle", "lower-left", 8.0, 3000, 0),
    ("clean", "hexagon", "upper-right", 18.0, 2600, 0),
    ("clean", "pentagon", "upper-left", 14.0, 2800, 0),
    ("clean", "trapezoid", "lower-right", 10.0, 3000, 0),
    ("clean", "rectangle", "lower-left", 22.0, 2800, 0),
    ("rough", "square", "lower-right", 14.0, 6000, 13),
    ("rough", "triangle", "upper-left", 10.0, 6000, 17),
    ("rough", "hexagon", "lower-left", 18.0, 6000, 19),
]
# (the rough logs of batch 2 are 6,000 samples, 0.4-0.5 revolutions: shorter than any
# in-sample rough log, and every one of them failed its checks, so they say nothing of the
# rough level on solves that pass)
# a third batch, made after the second had been read: rough logs only, 18,000 samples (the
# in-sample rough logs' length, about 1.5 revolutions: results/rough_lengths.md found
# about one revolution the least a rough solve passes at), other corners, angles and seeds
LOGS_3 = [
    ("rough", "square", "upper-right", 8.0, 18000, 23),
    ("rough", "triangle", "lower-left", 16.0, 18000, 29),
    ("rough", "pentagon", "lower-right", 12.0, 18000, 31),
    ("rough", "trapezoid", "upper-left", 6.0, 18000, 37),
]
BATCHES = {"1": LOGS, "2": LOGS_2, "3": LOGS_3}
CORNER = {"lower-left": "ll", "lower-right": "lr", "upper-left": "ul", "upper-right": "ur"}


def tag_of(made: str, shape: str, start: str, angle: float, length: int, seed: int) -> str:
    """The log's name, e.g. ho_square_lr5_n2500 (ho: held out)."""
    s = f"_s{seed}" if made == "rough" else ""
    return f"ho_{shape}_{CORNER[start]}{angle:g}_n{length}{s}"


def source_yaml(shape: str, start: str, angle: float, work: Path) -> Path:
    """The shape's problem YAML (a new shape: the square's with its polygon) with the start
    corner and push angle set: the engine generators' source."""
    base, poly = NEW_SHAPES.get(shape, (shape, None))
    text = (ROOT / "problems" / f"{base}.yaml").read_text()
    for key, value in (("start", start), ("push_angle_deg", f"{angle:g}")):
        text, n = re.subn(rf"(?m)^(    {key}: )\S+", rf"\g<1>{value}", text)
        if n != 1:
            raise SystemExit(f"problems/{base}.yaml: no single data.simulate.{key} line")
    if poly is not None:
        text, n = re.subn(r"(?m)^(  polygon: ).*$", rf"\g<1>{poly}", text)
        if n != 1:
            raise SystemExit(f"problems/{base}.yaml: no single object.polygon line")
        text = re.sub(r"(?m)^name: .*$", f"name: {shape}", text)
    src = work / "sources" / f"{shape}_{CORNER[start]}{angle:g}.yaml"
    src.parent.mkdir(parents=True, exist_ok=True)
    src.write_text(text)
    return src


def make_log(spec: tuple, work: Path) -> Path:
    """Generate one log and its problem YAML in ``work`` (kept if there)."""
    from dataclasses import replace

    from tactile_nlp.bench import engine_logs as pl
    from tactile_nlp.bench import rough_logs as rl
    from tactile_nlp.data.contact_log import save_csv

    made, shape, start, angle, length, seed = spec
    tag = tag_of(*spec)
    yml = work / (f"physics_rough_{tag}.yaml" if made == "rough" else f"physics_{tag}.yaml")
    if yml.exists():
        return yml
    src = source_yaml(shape, start, angle, work)
    t0 = time.perf_counter()
    (work / "physics").mkdir(parents=True, exist_ok=True)
    if made == "clean":
        log, info = pl.simulate(src, length)
        save_csv(log, work / "physics" / f"{tag}.csv")
        pl.write_problem(tag, src, work)
    elif made == "rough":
        meta = rl.make(tag, length, rl.SPEED_MM_S, seed, src=src, shape=shape, problems=work)
        info = meta["motion"]
    else:  # the rough logs' engine (rim-heavy support, 50 Hz), recorded as a clean log
        eng = replace(pl.Engine(), speed_mm_s=rl.SPEED_MM_S, rim_power=rl.RIM_POWER)
        log, info = pl.simulate(src, length, eng, step_mm=rl.SPEED_MM_S / rl.RATE_HZ)
        save_csv(log, work / "physics" / f"{tag}.csv")
        out = pl.write_problem(tag, src, work)
        sub = max(1, int(round(len(log) / 400)))  # about 400 knots, as the rough logs
        out.write_text(re.sub(r"(?m)^  subsample: .*$", f"  subsample: {sub}", out.read_text()))
    rev = info.get("revolutions", float("nan"))
    (work / f"{tag}.info").write_text(f"{rev:.3f}\n")
    print(f"{tag}: made in {time.perf_counter() - t0:.0f} s, {rev:.2f} revolutions",
          flush=True)
    return yml


def solve(job: tuple) -> str:
    """Make the log if needed, solve it once (cached pickle)."""
    spec, work = job
    tag = tag_of(*spec)
    f = work / "cache" / f"{tag}.pkl"
    if f.exists():
        return tag
    yml = make_log(spec, work)
    t0 = time.perf_counter()
    r = solve_case((spec[0], tag, str(yml), []))
    r["made"] = spec[0]
    r["features"] = features(yml, [])
    r["revolutions"] = float((work / f"{tag}.info").read_text())
    f.parent.mkdir(parents=True, exist_ok=True)
    tmp = f.with_suffix(".partial")
    tmp.write_bytes(pickle.dumps(r))
    tmp.replace(f)
    print(f"{tag}: solved in {time.perf_counter() - t0:.0f} s, success {r['success']}",
          flush=True)
    return tag


LEVEL_OF = {"clean engine or simulator": "clean", "rough engine": "rough"}


def pooled(rows: list[dict], how) -> dict[str, np.ndarray]:  # noqa: ANN001
    """z per component pooled over ``rows``, each with the level ``how(r)`` (None: robust)."""
    return {q: np.concatenate([zs(r, how(r), ZERO)[q] for r in rows]) for q in Q}


def pct(z: np.ndarray) -> str:
    return f"{100 * np.mean(z < 2):.0f}"


def main(argv: list[str] | None = None) -> int:
    from tactile_nlp.estimate.rig_calibration import size_model_error

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batch", choices=sorted(BATCHES), default="1",
                    help="which fresh logs: 1 (the first 11), 2 (the second batch, made "
                    "after the first had been read) or 3 (rough logs of the in-sample length, "
                    "made after the second had been read)")
    ap.add_argument("--work", type=Path, default=None,
                    help="default out/engine_heldout (batch 1), out/engine_heldoutN (batch N)")
    ap.add_argument("--insample", type=Path, default=ROOT / "out" / "ucal_engine",
                    help="the 14 engine solves the levels are sized on "
                    "(benchmarks/uncertainty_collect.py --cache)")
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--only", default="", help="comma-separated log names (ho_...) to make "
                    "and solve; the report uses every cached one")
    ap.add_argument("--no-report", action="store_true")
    ap.add_argument("--out", type=Path, default=None, help="default results/"
                    "uncertainty_engine_heldout.md (batch 1), ..._heldoutN.md (batch N)")
    ap.add_argument("--figures", type=Path, default=ROOT / "docs" / "figures")
    a = ap.parse_args(argv)
    suffix = "" if a.batch == "1" else a.batch
    a.work = a.work or ROOT / "out" / f"engine_heldout{suffix}"
    a.out = a.out or ROOT / "results" / f"uncertainty_engine_heldout{suffix}.md"
    logs = BATCHES[a.batch]
    a.work.mkdir(parents=True, exist_ok=True)
    specs = [s for s in logs if not a.only or tag_of(*s) in a.only.split(",")]
    jobs = [(s, a.work) for s in specs]
    map_jobs(solve, jobs, a.jobs)
    if a.no_report:
        return 0

    ins = [r for r in load(a.insample) if r["kind"].startswith("engine")
           and "var" in r.get("robust", {})]
    by = {k: [r for r in ins if r["kind"] == f"engine {k}"] for k in ("clean", "rough")}
    if not all(by.values()):
        raise SystemExit(f"{a.insample}: no clean or no rough engine solve to size on")
    # the kind's level as calibrate --model-error sizes it: on the in-sample solves that
    # passed their checks; and as before, the failed solves counted too (for comparison)
    levels = {k: size_model_error([item(r) for r in rows]) for k, rows in by.items()}
    one = size_model_error([item(r) for r in ins])
    levels_ok = {k: size_model_error([item(r) for r in rows], include_failed=True)
                 for k, rows in by.items()}
    order = {tag_of(*s): i for i, s in enumerate(logs)}
    new = sorted((r for r in load(a.work / "cache") if r["name"] in order),
                 key=lambda r: order[r["name"]])
    for r in new:
        r["rule"] = kind_of(r["features"])
        r["level"] = levels.get(LEVEL_OF.get(r["rule"], ""))
        r["level_ok"] = levels_ok.get(LEVEL_OF.get(r["rule"], ""))
    for r in new:  # what more paths would do: the kind's logs and the other new ones
        k = LEVEL_OF.get(r["rule"], "")
        more = [o for o in new if o is not r and LEVEL_OF.get(o["rule"], "") == k
                and o["made"] != "rim clean"]
        r["level_more"] = (size_model_error([item(o) for o in by[k] + more])
                           if k in by else None)
    sd_text = {k: "level sd (leave one log out) " + " / ".join(
        f"{v:.0f}" for v in lv.level_sd_pct) + " % (noise only: " + " / ".join(
        f"{lv.extra['level_sd_noise_pct'][q]:.0f}" for q in Q) + " %); each calibration log "
        "with the level of the others: " + " / ".join(
        f"{100 * lv.extra['held_out_coverage_2sd'][q]['pooled']:.0f}" for q in Q)
        + " % pooled, per log " + " / ".join(
        f"{100 * lv.extra['held_out_coverage_2sd'][q]['min']:.0f}-"
        f"{100 * lv.extra['held_out_coverage_2sd'][q]['max']:.0f}" for q in Q) + " %; left out: "
        + (", ".join(f"{Path(d['log']).name} ({d['why'][:60]})" for d in lv.extra["left_out"])
           or "none") for k, lv in levels.items()}
    expect = {"clean": "clean engine or simulator", "rough": "rough engine",
              "rim clean": "clean engine or simulator"}

    batch = "" if a.batch == "1" else f" --batch {a.batch}"
    lines = ["# The per-kind model-error levels on engine logs they were not sized on"
             + ("" if a.batch == "1" else f" (batch {a.batch})"), "",
             f"Command: `nice -n 10 python benchmarks/uncertainty_engine_heldout.py{batch}` "
             "(after "
             "`python benchmarks/uncertainty_collect.py --seeds 0 --pushes 0 --jobs 1 --only "
             "\"engine clean,engine rough\" --engine-dir out/more --cache out/ucal_engine`; "
             "out/more as results/uncertainty_calibrated_engine.md says). Every number "
             "below comes from it.", "",
             __doc__.split("\n\n", 2)[2].split("Usage:")[0].strip(), "",
             f"The in-sample solves read ({os.path.relpath(a.insample, ROOT)}): "
             f"{len(by['clean'])} clean ({', '.join(r['name'] for r in by['clean'])}) and "
             f"{len(by['rough'])} rough ({', '.join(r['name'] for r in by['rough'])}).", "",
             f"The levels, sized as `calibrate --model-error` sizes them: on the in-sample "
             f"engine solves ({len(by['clean'])} clean, {len(by['rough'])} rough) that passed "
             "their checks (exit 0), each failed one left out (k: the robust band's scale x, "
             "y, theta; s: the floor; g: the growth, its sd at the log's end):", "",
             *(f"- {k}, of the {sum(r['success'] for r in by[k])} solves that passed: "
               f"{level_text(levels[k])}; {sd_text[k]}" for k in levels),
             f"- one level of all {sum(r['success'] for r in ins)} that passed (for "
             f"comparison): {level_text(one)}",
             *(f"- {k}, all {len(by[k])} counted, the failed too (as before): "
               f"{level_text(lv)}" for k, lv in levels_ok.items()), "",
             "## The logs and the kind the rule reads off each", "",
             "| log | made as | rows | knots | revolutions | clock cv | dropouts /1000 rows | "
             "the rule says | right? | solve |", "|---|---|---:|---:|---:|---:|---:|---|---|---|"]
    for r in new:
        f = r["features"]
        ok = r["rule"] == expect[r["made"]]
        lines.append(f"| {r['name']} | {r['made']} | {f['rows']} | {len(r['knots'])} | "
                     f"{r['revolutions']:.2f} | {f['clock_cv']:.3f} | {f['dropouts']:.1f} | "
                     f"{r['rule']} | {'yes' if ok else 'NO'} | "
                     f"{'ok' if r['success'] else 'failed (exit 3)'} |")
    n_ok = sum(r["rule"] == expect[r["made"]] for r in new if r["made"] != "rim clean")
    n_kind = sum(r["made"] != "rim clean" for r in new)
    lines += ["", f"The rule reads the kind the log was made as on {n_ok} of {n_kind} "
              "clean and rough logs. The rim-support logs recorded cleanly are read as clean "
              "by construction (the rule reads the recording, not the physics).", "",
              "## Coverage", "",
              "Pooled % of knots within 2 sd (k95). *The kind's level*: the level of the kind "
              "the rule read off the log; *one level*: the level of all in-sample engine "
              "logs, told no kind; *+ the other new logs*: the kind's level sized again on "
              "its in-sample logs and the other new logs of the kind (each new log held "
              "out): what calibration logs over more paths would give; *failed counted*: "
              "the kind's level sized on all its in-sample solves, the failed too (as "
              "before).",
              "",
              "| logs | solves | bands | x | y | theta |", "|---|---:|---|---:|---:|---:|"]
    groups = [("clean, new", [r for r in new if r["made"] == "clean"]),
              ("rough, new", [r for r in new if r["made"] == "rough"]),
              ("clean and rough, new", [r for r in new if r["made"] != "rim clean"]),
              ("clean, new, solves that succeeded",
               [r for r in new if r["made"] == "clean" and r["success"]]),
              ("rough, new, solves that succeeded",
               [r for r in new if r["made"] == "rough" and r["success"]]),
              ("rim support recorded cleanly", [r for r in new if r["made"] == "rim clean"])]
    figs = []
    for name, rows in groups:
        if not rows:
            continue
        z = {"robust": pooled(rows, lambda r: None),
             "the kind's level": pooled(rows, lambda r: r["level"]),
             "one level": pooled(rows, lambda r: one),
             "+ the other new logs": pooled(rows, lambda r: r["level_more"]),
             "failed counted": pooled(rows, lambda r: r["level_ok"])}
        for label, zz in z.items():
            lines.append(f"| {name} | {len(rows)} | {label} | "
                         + " | ".join(cell(zz[q]) for q in Q) + " |")
        if name in ("clean, new", "rough, new"):
            figs.append(robust_figure(name.replace(", ", " "), z, a.figures,
                                      stem=f"reliability_heldout{suffix}_engine",
                                      legend="lower right", title_size=9))
    lines += ["", "Per log: % within 2 sd, robust -> the kind's level -> one level -> + the "
              "other new logs -> failed counted; the error "
              "RMS and the median robust sd (x / y mm, theta deg); the robust bands' k95 "
              "(the factor they would need on this log alone).", "",
              "| log | x | y | theta | RMS error | median robust sd | robust k95 |",
              "|---|---:|---:|---:|---|---|---|"]
    for r in new:
        zz = [zs(r, lv, ZERO) for lv in (None, r["level"], one, r["level_more"],
                                          r["level_ok"])]
        e = r["err"][1:]
        rms = np.sqrt(np.mean(e ** 2, axis=0))
        v = r["robust"]["var"]
        sd = [float(np.median(np.sqrt(v[v[:, i] > 0, i]))) for i in range(3)]
        lines.append(f"| {r['name']}{'' if r['success'] else ' (failed)'} | " + " | ".join(
            " -> ".join(pct(z[q]) for z in zz) for q in Q)
            + f" | {rms[0]:.2f} / {rms[1]:.2f} / {math.degrees(rms[2]):.2f} | "
            f"{sd[0]:.2f} / {sd[1]:.2f} / {math.degrees(sd[2]):.2f} | "
            + " / ".join(f"{np.quantile(zz[0][q], 0.9545) / 2:.2f}" for q in Q) + " |")
    lines += ["", "The in-sample logs the levels were sized on, for comparison: the robust "
              "bands' k95 per log, x / y / theta (how far each log's own factor lies from "
              "the others': the spread a level sized on a few logs inherits).", "",
              "| log | kind | solve | robust k95 |", "|---|---|---|---|"]
    for r in ins:
        z = zs(r, None, ZERO)
        lines.append(f"| {r['name']} | {r['kind']} | {'ok' if r['success'] else 'failed'} | "
                     + " / ".join(f"{np.quantile(z[q], 0.9545) / 2:.2f}" for q in Q) + " |")
    lines += ["", "Figures: " + ", ".join(f"`{os.path.relpath(p, ROOT)}`" for p in figs), ""]
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text("\n".join(lines) + "\n")
    print("\n".join(lines[lines.index("## The logs and the kind the rule reads off each"):]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
