"""Real pushes without the truth: calibrate on one half, solve the other with the profile.

Method. The live-force pushes of the shared MIT subset (rect1's force streams are frozen: no
truth-free import) are sorted by file name and split into halves A (even positions) and B
(odd), optionally every ``--stride``-th push only (CPU). ``tactile-nlp calibrate`` (no
cross-validation, to save CPU; plus any ``--calibrate-arg``, e.g. ``--probe-shift``: the
rig's probe shift sized at the calibration logs' reference poses) runs on the
truth-free imports of A (``tactile-nlp import mit-push``, the nominal radius); each push of
B is then imported truth-free with ``--physics`` that profile and solved (``tactile-nlp
solve``) four times: (1) fixed contacts with the logged normals (``--set
estimation.contacts=fixed``, ``estimation.outline_normals.passes=0``,
``estimation.physics.probe_offset=known``: from the force through the import's cone model,
the profile's offset); (2) the same with ``estimation.outline_normals.passes=3`` (the
normals re-derived from the known outline at the estimated pose, kept inside the friction
cone around the force; three passes); (3) contacts from the probe
(``estimation.contacts=probe``: the contact point and normal functions of the pose inside
the NLP) with the profile's offset and a quadratic cone term
(``estimation.cone_robust=none``); (4) as imported (the import's defaults with a profile:
contacts from the probe, the push's own offset free around the profile's, the cone term
through a Cauchy loss at the profile's scale; plus any ``--probe-set``); and swapped
(calibrate on B, solve A). Each push is also imported with ``--contacts vicon`` (the study
setting that uses the truth: the upper bound) and solved as imported. The nominal-physics
column (truth-free, no profile) is optional (``--nominal``: CPU). Errors: the estimate's
translation and rotation RMSE over the knots against the Vicon poses (result.json metrics).
Exit codes: each solve's (0 done; 3 where the solver or a check says the data cannot decide,
e.g. the soft-motion check on contacts from the probe; the estimate is still written and
scored) and each calibrate's (3 where its logs do not decide the globals; the profile is
still written). Per shape and column: how many pushes exit 0, and the median RMSE of the
exit-0 pushes, of the others, and of all, side by side: whether an exit 3 picks the bad pushes.
``--jobs``: pushes solved in parallel. ``--reuse`` keeps what a run left in ``--work``.

    python benchmarks/real_truthfree.py --work /tmp/rtf --out results/real_truthfree.md
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

H5 = Path("/work/shared/data/mit-push/h5")
KEYS = ("tf", "tf_passes", "tf_probe0", "tf_probe", "vc", "nom")
FIXED = "estimation.physics.probe_offset=known"  # the profile's offset, as before
CLI = [sys.executable, "-m", "tactile_nlp.cli"]


def run(args: list[str]) -> int:
    return subprocess.run(CLI + args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                          check=False).returncode


NAN = float("nan")


def why(failure: object) -> str:
    """A short name of the check behind a solve's exit 3 (result.json ``failure``)."""
    text = str(failure or "")
    for words, name in (("has turned", "turn"), ("centroid travels", "travel"),
                        ("off the measured force", "force")):
        if words in text:
            return name
    return text.split(":")[0].split("(")[0].strip()[:40]


def metrics(out: Path, code: int | None) -> tuple[float, float, int | None, str]:
    """The estimate's (translation RMSE mm, rotation RMSE deg, solve exit code, the check
    that refused it: 'turn' the soft-motion rotation check, 'travel' the centroid's travel
    against the probe's push, '' none)."""
    try:
        d = json.loads((out / "result.json").read_text())
        m = d["metrics"]
        return (float(m["translation_rmse_mm"]), float(m["rotation_rmse_deg"]), code,
                why(d.get("failure")) if code else "")
    except (OSError, KeyError, ValueError):
        return NAN, NAN, code, ""


def solve_code(dest: Path, over: list[str]) -> int | None:
    """Solve into ``dest`` (or, with --reuse, keep what is there): the exit code, kept in
    ``dest/exit_code`` so that a reused solve still reports it (None: unknown)."""
    keep = dest / "exit_code"
    if REUSE and (dest / "result.json").is_file():
        try:
            return int(keep.read_text())
        except (OSError, ValueError):
            return None
    code = run(["solve", str(dest.parent / "problem.yaml"), "--out", str(dest), "--no-plots",
                *sum((["--set", o] for o in over), [])])
    dest.mkdir(parents=True, exist_ok=True)
    keep.write_text(f"{code}\n")
    return code


def shape_of(f: Path) -> str:
    return f.name.split("shape=")[1].split("_")[0]


CALIBRATE_ARGS: list[str] = []  # --calibrate-arg: extra options of tactile-nlp calibrate
REUSE = False  # --reuse: keep the imports, profiles and solves a run left in --work


def import_and_solve(f: Path, folder: Path, extra: list[str],
                     sets: tuple[list[str], ...] = ([],)
                     ) -> list[tuple[float, float, int | None, str]]:
    """Import once, solve once per list of ``--set`` overrides: the metrics and exit code of
    each (a failed import: NaN metrics, its exit code negated)."""
    if not (REUSE and (folder / "problem.yaml").is_file()):
        code = run(["import", "mit-push", str(f), "--out", str(folder), *extra])
        if code != 0:
            return [(NAN, NAN, -code, "import")] * len(sets)
    return [metrics(folder / f"out{k}", solve_code(folder / f"out{k}", over))
            for k, over in enumerate(sets)]


PASSES = 3  # outline-normal passes of the other truth-free column


def calibrate_half(files: list[Path], work: Path, name: str
                   ) -> tuple[Path, float, int | None]:
    """Calibrate on ``files``: the profile, the seconds it took and calibrate's exit code."""
    probs = []
    prof = work / f"profile_{name}.yaml"
    if REUSE and prof.is_file():
        return prof, NAN, None
    for f in files:
        d = work / "cal" / f.stem
        if run(["import", "mit-push", str(f), "--out", str(d)]) == 0:
            probs.append(str(d / "problem.yaml"))
    t0 = time.perf_counter()
    code = run(["calibrate", *probs, "--out", str(prof), "--no-cv", *CALIBRATE_ARGS])
    return prof, time.perf_counter() - t0, code


def halves_of(stride: int) -> dict[str, list[Path]]:
    """The live-force pushes (rect1 left out) sorted by file name, every ``stride``-th,
    split into halves A (even) and B (odd)."""
    live = [f for f in sorted(H5.glob("*.h5")) if shape_of(f) != "rect1"][::stride]
    return {"A": live[0::2], "B": live[1::2]}


def study_profile(study: Path, files: list[Path], work: Path, name: str) -> Path:
    """Half ``name``'s profile: ``study``'s profile_NAME.yaml where that run made one, else
    calibrated on ``files`` in ``work``."""
    prof = study / f"profile_{name}.yaml"
    if not prof.is_file():
        prof, _, _ = calibrate_half(files, work, name)
    return prof


def rig_note(profile_text: str) -> str:
    """The profile's rig probe shift, if any (sized at the calibration logs' reference
    poses: an extrinsic calibration)."""
    import yaml

    rig = (yaml.safe_load(profile_text) or {}).get("rig") or {} if profile_text else {}
    if "probe_shift_mm" not in rig:
        return "; no rig probe shift" + (f" ({rig['reason']})" if "reason" in rig else "")
    s, sd = rig["probe_shift_mm"], rig["probe_shift_sd_mm"]
    cv = rig["cross_validation"]
    return (f"; rig probe shift ({s[0]:+.3f}, {s[1]:+.3f}) mm, sd ({sd[0]:.2f}, {sd[1]:.2f}), "
            f"sized at the calibration logs' reference poses (extrinsic), with the offset "
            f"{rig['offset_at_reference_mm']:+.3f} mm; a held-out log's median offset missed "
            f"by {cv['rms_miss_with_shift_mm']:.2f} mm RMS with it, "
            f"{cv['rms_miss_without_shift_mm']:.2f} without")


def median_line(rows: list[tuple]) -> str:
    a = np.array([r[:2] for r in rows], dtype=float).reshape(-1, 2)
    ok = np.isfinite(a[:, 0])
    if not ok.any():
        return "- | -"
    t, r = a[ok, 0], a[ok, 1]
    return (f"{np.median(t):.2f} ({np.percentile(t, 25):.2f}-{np.percentile(t, 75):.2f}) | "
            f"{np.median(r):.2f} ({np.percentile(r, 25):.2f}-{np.percentile(r, 75):.2f})")


def pair(rows: list[tuple]) -> str:
    """The median translation / rotation RMSE of ``rows`` ('-' if none is finite)."""
    a = np.array([r[:2] for r in rows], dtype=float).reshape(-1, 2)
    a = a[np.isfinite(a[:, 0])]
    return f"{np.median(a[:, 0]):.2f} / {np.median(a[:, 1]):.2f}" if len(a) else "-"


def worst_pair(rows: list[tuple]) -> str:
    """The largest translation / rotation RMSE of ``rows`` ('-' if none is finite)."""
    a = np.array([r[:2] for r in rows], dtype=float).reshape(-1, 2)
    a = a[np.isfinite(a[:, 0])]
    return f"{a[:, 0].max():.2f} / {a[:, 1].max():.2f}" if len(a) else "-"


def exit_cells(rows: list[tuple], stat: Callable[[list[tuple]], str] | None = None) -> str:
    """``n exit 0 / n`` and ``stat`` (default the medians) of the exit-0 pushes, the others
    (their codes, if not all 3) and all, for one column of one shape."""
    zero = [r for r in rows if r[2] == 0]
    rest = [r for r in rows if r[2] != 0]
    codes = sorted({r[2] for r in rest}, key=str)
    tag = "" if codes in ([], [3]) else " (exit " + ", ".join(map(str, codes)) + ")"
    f = stat or pair
    return f"{len(zero)} / {len(rows)} | {f(zero)} | {f(rest)}{tag} | {f(rows)}"


def cell(v: tuple) -> str:
    """One push's RMSE pair, with the exit code (and the check) where it is not 0."""
    return f"{v[0]:.2f} / {v[1]:.2f}" + ("" if v[2] == 0 else
                                         f" (exit {v[2]}" + (f": {v[3]}" if v[3] else "") + ")")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--work", type=Path, required=True)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--stride", type=int, default=1, help="every n-th live push (CPU)")
    ap.add_argument("--jobs", type=int, default=1, help="pushes solved in parallel")
    ap.add_argument("--nominal", action="store_true", help="also the nominal-physics column")
    ap.add_argument("--probe-set", action="append", default=[], metavar="KEY=VALUE",
                    help="extra --set of the contacts-from-the-probe column (repeatable)")
    ap.add_argument("--calibrate-arg", action="append", default=[], metavar="OPTION",
                    help="an extra option of tactile-nlp calibrate (e.g. --no-shift-logs)")
    ap.add_argument("--reuse", action="store_true",
                    help="keep the imports, profiles and solves already in --work (delete a "
                    "column's out<k> folders to redo it)")
    args = ap.parse_args()
    global REUSE
    REUSE = args.reuse
    CALIBRATE_ARGS.extend(args.calibrate_arg)
    halves = halves_of(args.stride)
    rows: dict[str, dict[str, list]] = {}
    per_push: dict[str, list] = {}
    notes = []
    for cal, test in (("A", "B"), ("B", "A")):
        prof, secs, ccode = calibrate_half(halves[cal], args.work, cal)
        p = prof.read_text() if prof.is_file() else ""
        took = ("an earlier run's profile" if secs != secs
                else f"in {secs:.0f} s, calibrate exit {ccode}")
        notes.append(f"- calibrated on {cal} ({len(halves[cal])} pushes) {took}: "
                     + "; ".join(line.strip() for line in p.splitlines()
                                 if line.split(":")[0] in ("c_scale", "mu_c", "probe_offset_mm")
                                 or line.strip().split(":")[0] in ("probe_offset_sd_mm",
                                                                   "cone_scale_deg"))
                     + rig_note(p))

        def one(f: Path, cal: str = cal, prof: Path = prof) -> tuple[Path, list]:
            tf = import_and_solve(f, args.work / f"tf_{cal}" / f.stem, ["--physics", str(prof)],
                                  (["estimation.outline_normals.passes=0",
                                    "estimation.contacts=fixed", FIXED],
                                   [f"estimation.outline_normals.passes={PASSES}",
                                    "estimation.contacts=fixed", FIXED],
                                   ["estimation.outline_normals.passes=0",
                                    "estimation.contacts=probe", FIXED,
                                    "estimation.cone_robust=none"],
                                   list(args.probe_set)))
            vc = import_and_solve(f, args.work / "vicon" / f.stem, ["--contacts", "vicon"])[0]
            nom = (import_and_solve(f, args.work / "nominal" / f.stem, [])[0] if args.nominal
                   else (NAN, NAN, None, ""))
            return f, [tf[0], tf[1], tf[2], tf[3], vc, nom]

        with ThreadPoolExecutor(max_workers=max(1, args.jobs)) as pool:
            for f, got in pool.map(one, halves[test]):
                r = rows.setdefault(shape_of(f), {k: [] for k in KEYS})
                for k, v in zip(KEYS, got):
                    r[k].append(v)
                per_push[f.stem] = got
                print(f.stem, got, flush=True)
    lines = [
        "# Real pushes without the truth: calibrated on one half, solved on the other",
        "",
        f"Command: `python benchmarks/real_truthfree.py --work {args.work} --out {args.out}"
        + (f" --stride {args.stride}" if args.stride != 1 else "")
        + (f" --jobs {args.jobs}" if args.jobs != 1 else "")
        + (" --nominal" if args.nominal else "")
        + "".join(f" --probe-set {o}" for o in args.probe_set)
        + "".join(f" --calibrate-arg={o}" for o in args.calibrate_arg)
        + (" --reuse" if args.reuse else "") + "`"
        + ". Method: the docstring of benchmarks/real_truthfree.py. Medians (quartiles) of "
        "the per-push RMSE over the knots against the Vicon poses; every push counted once, "
        "solved with the profile calibrated on the other half.",
        "",
        *notes,
        "",
        "Columns, all truth-free but the last: (1) the profile of the other half, fixed "
        "contacts with the normals from the force; (2) the same, then "
        f"{PASSES} passes of outline normals in the force's cone; (3) contacts from the probe "
        "(contact and normal functions of the pose in the NLP), the profile's offset, a "
        "quadratic cone term; (4) the import's defaults: contacts from the probe, each push's "
        "own offset around the profile's (prior sd: the profile's spread between pushes), the "
        "cone term through a Cauchy loss at the profile's scale"
        + "".join(f"; {o}" for o in args.probe_set)
        + "; (5) Vicon contacts (the upper bound: uses the truth).",
        "",
        "| shape | pushes | (1) normals from the force: translation RMSE (mm) | rotation RMSE "
        "(deg) | (2) outline passes: translation | rotation | (3) probe contacts, offset "
        "known: translation | rotation | (4) **the default**: probe contacts, own offset, "
        "Cauchy cone: translation | rotation | (5) Vicon contacts: translation | rotation |"
        + (" truth-free, nominal physics (no profile): translation | rotation |"
           if args.nominal else ""),
        "|---|---:|---|---|---|---|---|---|---|---|---|---|" + ("---|---|" if args.nominal else ""),
    ]
    shown = [k for k in KEYS if k != "nom" or args.nominal]

    def row(name: str, r: dict[str, list]) -> str:
        cells = [median_line(r[k]) for k in shown]
        return f"| {name} | {len(r['tf'])} | " + " | ".join(cells) + " |"

    for shape, r in sorted(rows.items()):
        lines.append(row(shape, r))
    everything = {k: sum((r[k] for r in rows.values()), []) for k in KEYS}
    lines.append(row("all", everything))
    worst = []
    for k in shown:
        a = np.array([v[:2] for v in everything[k]], dtype=float)
        worst.append(f"{np.nanmax(a[:, 0]):.2f} | {np.nanmax(a[:, 1]):.2f}" if len(a) else "- | -")
    lines.append("| worst push | | " + " | ".join(worst) + " |")
    names = {"tf": "(1)", "tf_passes": "(2)", "tf_probe0": "(3)", "tf_probe": "(4) default",
             "vc": "(5) Vicon", "nom": "nominal"}
    lines += ["", "Exit codes of the solves: per column, the pushes that exit 0 out of all, and "
              "the median translation / rotation RMSE (mm / deg) of the exit-0 pushes, of the "
              "others (exit 3 unless the cell says otherwise), and of all:", "",
              "| shape | " + " | ".join(f"{names[k]}: exit 0 | exit 0 | others | all"
                                       for k in shown) + " |",
              "|---|" + "---:|---|---|---|" * len(shown)]
    for shape, r in [*sorted(rows.items()), ("all", everything)]:
        lines.append(f"| {shape} | " + " | ".join(exit_cells(r[k]) for k in shown) + " |")
    lines.append("| worst push | " + " | ".join(exit_cells(everything[k], worst_pair)
                                              for k in shown) + " |")
    lines += ["", "Per push (translation / rotation RMSE, mm / deg; where the solve's exit code "
              "is not 0, the code and the check that refused the estimate: 'turn', the "
              "estimate turns the object more than the pushing model does from the same poses; "
              "'travel', its centroid travels more than the probe pushes into it; 'force', its "
              "centroid moves off the measured force; the estimate is scored all the same), "
              "columns as above:", "",
              "| push | " + " | ".join(f"({i + 1})" for i in range(len(shown))) + " |",
              "|---|" + "---|" * len(shown)]
    for stem, got in sorted(per_push.items()):
        lines.append(f"| {stem.replace('motion_surface=abs_shape=', '')} | " + " | ".join(
            cell(got[KEYS.index(k)]) for k in shown) + " |")
    args.out.write_text("\n".join(lines) + "\n", encoding="utf-8")
    print(args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
