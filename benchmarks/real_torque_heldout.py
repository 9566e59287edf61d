"""Normals from the sensor's torque on held-out real pushes: calibrated on one half, solved
on the other, beside today's truth-free columns.

    nice -n 10 python benchmarks/real_torque_heldout.py --study /tmp/minima/study/rtf \
        --work /tmp/torque/rtf --out results/real_torque_heldout.md --stride 4 --jobs 2

The protocol and the halves of benchmarks/real_truthfree.py (its functions, reused): the
live-force pushes sorted by file name, every ``--stride``-th, halves A (even) and B (odd);
each push of one half imported truth-free with ``--physics`` the profile calibrated on the
other half (``--study``'s profile_A.yaml / profile_B.yaml, made by real_truthfree.py; or
calibrated here into ``--work`` when ``--study`` has none) and ``--normals force_torque``
(the friction angle from the torque, tared on the rows without force, inside the nominal
cone), then solved (T1) with fixed contacts and the logged normals (real_truthfree.py's
column 1: ``estimation.contacts=fixed``, no outline passes, the profile's offset) and (T4)
as imported (its column 4, the default: contacts from the probe, where the logged normals
only give the start), and (T5) as (T4) with ``estimation.cone_direction=normal`` and
``estimation.cone_mu_c=0`` (the cone term measures the torque normals), (T6) the same with
``estimation.cone_mu_c=0.07`` (a free band of 4 deg, the torque normals' median error
against the Vicon normal in results/real_torque.md). Beside them the
study's own solves of the same pushes (column 1, the cone model's normals, and column 4)
and the Vicon contacts (the upper bound, uses the truth). Errors: the estimate's
translation and rotation RMSE over the knots against the Vicon poses.
"""

from __future__ import annotations

import argparse
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import real_truthfree as rt  # noqa: E402

COLS = ("cone_fixed", "torque_fixed", "default", "torque_default", "torque_probe",
        "torque_band", "vicon")
LABEL = {"cone_fixed": "(1) fixed contacts, cone normals (today)",
         "torque_fixed": "(T1) fixed contacts, torque normals",
         "default": "(4) the default: probe contacts (today)",
         "torque_default": "(T4) the default, torque import",
         "torque_probe": "(T5) probe contacts, the cone term on the torque normals",
         "torque_band": "(T6) as T5, a 4 deg band (cone_mu_c 0.07)",
         "vicon": "Vicon contacts (uses the truth)"}


# (T5): the default's probe contacts, own offset and Cauchy loss, with the cone term
# measuring the logged (torque) normals, a cone of zero width
TORQUE_PROBE = ["estimation.cone_direction=normal", "estimation.cone_mu_c=0"]
# (T6): the same with a band of tan(4 deg), the torque normals' median error against the
# Vicon normal (results/real_torque.md), free of cost
TORQUE_BAND = ["estimation.cone_direction=normal", "estimation.cone_mu_c=0.07"]


def cached(out: Path) -> tuple:
    """The metrics and exit code of a solve the study made (never re-solved here)."""
    keep = out / "exit_code"
    return rt.metrics(out, int(keep.read_text()) if keep.is_file() else None)


def fmt(v: tuple) -> str:
    return "-" if v[0] != v[0] else f"{v[0]:.2f} / {v[1]:.2f}" + (
        "" if v[2] == 0 else f" ({v[2]})")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--study", type=Path, required=True,
                    help="a real_truthfree.py --work folder (profiles and its solves)")
    ap.add_argument("--work", type=Path, required=True)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--stride", type=int, default=4)
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--reuse", action="store_true")
    args = ap.parse_args()
    rt.REUSE = args.reuse
    halves = rt.halves_of(args.stride)
    per: dict[str, dict] = {}
    for cal, test in (("A", "B"), ("B", "A")):
        prof = rt.study_profile(args.study, halves[cal], args.work, cal)

        def one(f: Path, cal: str = cal, prof: Path = prof) -> tuple[Path, dict]:
            got = rt.import_and_solve(
                f, args.work / f"tf_{cal}" / f.stem,
                ["--physics", str(prof), "--normals", "force_torque"],
                (["estimation.outline_normals.passes=0", "estimation.contacts=fixed",
                  rt.FIXED], [], TORQUE_PROBE, TORQUE_BAND))
            sd = args.study / f"tf_{cal}" / f.stem
            old = {k: cached(sd / f"out{i}") for k, i in (("cone_fixed", 0), ("default", 3))}
            vc = cached(args.study / "vicon" / f.stem / "out0")
            return f, {"shape": rt.shape_of(f), "torque_fixed": got[0],
                       "torque_default": got[1], "torque_probe": got[2],
                       "torque_band": got[3], "vicon": vc, **old}

        with ThreadPoolExecutor(max_workers=max(1, args.jobs)) as pool:
            for f, got in pool.map(one, halves[test]):
                per[f.stem] = got
                print(f.stem, got, flush=True)
    args.out.write_text("\n".join(table(per, args)) + "\n")
    print(args.out.read_text())
    return 0


def shape_rows(per: dict[str, dict], cols: list[str]) -> list[str]:
    """The table's rows per shape, over all pushes and for the worst push: the median (the
    largest for the worst push) of each column's translation / rotation RMSE, over the
    pushes where it is finite."""
    lines: list[str] = []
    shapes = sorted({v["shape"] for v in per.values()})
    for s in [*shapes, "all", "worst push"]:
        sel = [v for v in per.values() if s in ("all", "worst push", v["shape"])]
        cells = []
        for c in cols:
            a = np.array([v[c][:2] for v in sel], dtype=float)
            ok = np.isfinite(a[:, 0])
            if not ok.any():
                cells.append("-")
                continue
            st = np.max if s == "worst push" else np.median
            cells.append(f"{st(a[ok, 0]):.2f} / {st(a[ok, 1]):.2f}")
        lines.append(f"| {s} | {len(sel) if s != 'worst push' else ''} | "
                     + " | ".join(cells) + " |")
    return lines


def table(per: dict[str, dict], args: argparse.Namespace) -> list[str]:
    lines = ["# Normals from the torque on held-out real pushes", "",
             f"Command: `nice -n 10 python benchmarks/real_torque_heldout.py --study {args.study} "
             f"--work {args.work} --out {args.out} --stride {args.stride} --jobs {args.jobs}"
             + (" --reuse" if args.reuse else "") + "`. Method: the docstring of "
             "benchmarks/real_torque_heldout.py; the comparison columns are the study's "
             "solves (results/real_truthfree.md).", "",
             "Median translation / rotation RMSE (mm / deg) over the held-out pushes, each "
             "solved with the profile of the other half; worst push: the largest of each.", "",
             "| shape | pushes | " + " | ".join(LABEL[c] for c in COLS) + " |",
             "|---|---:|" + "---|" * len(COLS)]
    lines += shape_rows(per, list(COLS))
    lines += ["", "Exit 0 of the solves (the others exit 3 where a check says the data cannot "
              "decide; scored all the same): " + "; ".join(
                  f"{LABEL[c]} {sum(v[c][2] == 0 for v in per.values())} / {len(per)}"
                  for c in COLS) + ".", "", "## Per push (mm / deg; exit code if not 0)", "",
              "| push | " + " | ".join(LABEL[c] for c in COLS) + " |",
              "|---|" + "---|" * len(COLS)]
    for k in sorted(per):
        lines.append(f"| {k.split('shape=')[1]} | "
                     + " | ".join(fmt(per[k][c]) for c in COLS) + " |")
    return lines


if __name__ == "__main__":
    raise SystemExit(main())
