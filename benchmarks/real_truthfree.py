"""Real pushes without the truth: calibrate on one half, solve the other with the profile.

Method. The live-force pushes of the shared MIT subset (rect1's force streams are frozen: no
truth-free import) are sorted by file name and split into halves A (even positions) and B
(odd), optionally every ``--stride``-th push only (CPU). Each push is imported twice with
``tactile-nlp import mit-push``: truth-free (the default: contacts from the force, the
nominal radius) and with ``--contacts vicon`` (the study setting that uses the truth: the
upper bound). ``tactile-nlp calibrate`` runs on the truth-free imports of A (no
cross-validation, to save CPU); each push of B is then imported truth-free with ``--physics``
that profile and solved with the defaults (``tactile-nlp solve``); and swapped (calibrate on
B, solve A). The Vicon-contact imports are solved as imported. Errors: the estimate's
translation and rotation RMSE over the knots against the Vicon poses (result.json metrics).

    python benchmarks/real_truthfree.py --work /tmp/rtf --out results/real_truthfree.md
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

H5 = Path("/work/shared/data/mit-push/h5")
CLI = [sys.executable, "-m", "tactile_nlp.cli"]


def run(args: list[str]) -> int:
    return subprocess.run(CLI + args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                          check=False).returncode


def metrics(out: Path) -> tuple[float, float]:
    try:
        m = json.loads((out / "result.json").read_text())["metrics"]
        return float(m["translation_rmse_mm"]), float(m["rotation_rmse_deg"])
    except (OSError, KeyError, ValueError):
        return float("nan"), float("nan")


def shape_of(f: Path) -> str:
    return f.name.split("shape=")[1].split("_")[0]


def import_and_solve(f: Path, folder: Path, extra: list[str]) -> tuple[float, float]:
    if run(["import", "mit-push", str(f), "--out", str(folder), *extra]) != 0:
        return float("nan"), float("nan")
    run(["solve", str(folder / "problem.yaml"), "--out", str(folder / "out")])
    return metrics(folder / "out")


def calibrate_half(files: list[Path], work: Path, name: str) -> tuple[Path, float]:
    probs = []
    for f in files:
        d = work / "cal" / f.stem
        if run(["import", "mit-push", str(f), "--out", str(d)]) == 0:
            probs.append(str(d / "problem.yaml"))
    prof = work / f"profile_{name}.yaml"
    t0 = time.perf_counter()
    run(["calibrate", *probs, "--out", str(prof), "--no-cv"])
    return prof, time.perf_counter() - t0


def median_line(rows: list[tuple[float, float]]) -> str:
    a = np.array(rows, dtype=float)
    ok = np.isfinite(a[:, 0])
    if not ok.any():
        return "- | -"
    t, r = a[ok, 0], a[ok, 1]
    return (f"{np.median(t):.2f} ({np.percentile(t, 25):.2f}-{np.percentile(t, 75):.2f}) | "
            f"{np.median(r):.2f} ({np.percentile(r, 25):.2f}-{np.percentile(r, 75):.2f})")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--work", type=Path, required=True)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--stride", type=int, default=1, help="every n-th live push (CPU)")
    args = ap.parse_args()
    live = [f for f in sorted(H5.glob("*.h5")) if shape_of(f) != "rect1"][:: args.stride]
    halves = {"A": live[0::2], "B": live[1::2]}
    rows: dict[str, dict[str, list]] = {}
    notes = []
    for cal, test in (("A", "B"), ("B", "A")):
        prof, secs = calibrate_half(halves[cal], args.work, cal)
        p = prof.read_text() if prof.is_file() else ""
        notes.append(f"- calibrated on {cal} ({len(halves[cal])} pushes) in {secs:.0f} s: "
                     + "; ".join(line.strip() for line in p.splitlines()
                                 if line.split(":")[0] in ("c_scale", "mu_c", "probe_offset_mm")))
        for f in halves[test]:
            tf = import_and_solve(f, args.work / f"tf_{cal}" / f.stem, ["--physics", str(prof)])
            vc = import_and_solve(f, args.work / "vicon" / f.stem, ["--contacts", "vicon"])
            nom = import_and_solve(f, args.work / "nominal" / f.stem, [])
            r = rows.setdefault(shape_of(f), {"tf": [], "vc": [], "nom": []})
            r["tf"].append(tf)
            r["vc"].append(vc)
            r["nom"].append(nom)
            print(f.stem, tf, vc, nom, flush=True)
    lines = [
        "# Real pushes without the truth: calibrated on one half, solved on the other",
        "",
        f"Command: `python benchmarks/real_truthfree.py --work {args.work} --out {args.out}"
        + (f" --stride {args.stride}`" if args.stride != 1 else "`")
        + ". Method: the docstring of benchmarks/real_truthfree.py. Medians (quartiles) of "
        "the per-push RMSE over the knots against the Vicon poses; every push counted once, "
        "solved with the profile calibrated on the other half.",
        "",
        *notes,
        "",
        "| shape | pushes | truth-free, profile of the other half: translation RMSE (mm) | "
        "rotation RMSE (deg) | truth-free, nominal physics (no profile): translation | "
        "rotation | Vicon contacts (upper bound, uses the truth): translation | rotation |",
        "|---|---:|---|---|---|---|---|---|",
    ]
    for shape, r in sorted(rows.items()):
        lines.append(f"| {shape} | {len(r['tf'])} | {median_line(r['tf'])} | "
                     f"{median_line(r['nom'])} | {median_line(r['vc'])} |")
    allr = {k: sum((r[k] for r in rows.values()), []) for k in ("tf", "nom", "vc")}
    lines.append(f"| all | {len(allr['tf'])} | {median_line(allr['tf'])} | "
                 f"{median_line(allr['nom'])} | {median_line(allr['vc'])} |")
    args.out.write_text("\n".join(lines) + "\n", encoding="utf-8")
    print(args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
