"""The motion term held where the probe stands still, on held-out real pushes.

    nice -n 10 python benchmarks/real_still_heldout.py --study /tmp/minima/study/rtf \
        --work /tmp/dyn/still --out results/real_still_heldout.md --jobs 2

The protocol and the halves of benchmarks/real_truthfree.py (its functions, reused): the
live-force pushes sorted by file name, every ``--stride``-th, halves A (even) and B (odd); each
push of one half imported truth-free with ``--physics`` the profile calibrated on the other
half (``--study``'s imports are copied when it has them: the same problem files as its column
4, the import's defaults), then solved as imported with ``estimation.motion_still_scale`` null
('legacy': must reproduce the study's column 4) and at each ``--scale`` (the motion rows of a
knot interval where the probe stands still multiplied by it: tactile_nlp/nlp/motion_weight.py).
Beside them the study's column 4 and its Vicon-contact solves (the upper bound; uses the
truth). With ``--oracle DIR`` (a folder of the pushes' ``--contacts vicon`` imports, as
benchmarks/real_model_error.py makes): an oracle that uses the truth, each push solved with
its own limit surface, the (c_scale, mu_c) that fit its Vicon motion best
(real_model_error.py's window fit, on its grid; ``estimation.physics.c_scale``,
``estimation.friction_mu_c``; the cone term keeps the profile's mu_c,
``estimation.cone_mu_c``), without and with the still factor: how far a pushing model
right for each push would take the truth-free estimate. Errors: the estimate's translation
and rotation RMSE over the knots against the Vicon poses; exit codes as the solves return
them (3: a check says the data cannot decide; the estimate is scored all the same).
"""

from __future__ import annotations

import argparse
import shutil
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent))
import real_model_error as rme  # noqa: E402
import real_torque_heldout as rth  # noqa: E402
import real_truthfree as rt  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--study", type=Path, required=True,
                    help="a real_truthfree.py --work folder (profiles and its solves)")
    ap.add_argument("--work", type=Path, required=True)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--scale", type=float, action="append", default=None,
                    help="estimation.motion_still_scale values (repeatable; default 100)")
    ap.add_argument("--stride", type=int, default=4)
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--reuse", action="store_true")
    ap.add_argument("--oracle", type=Path, default=None,
                    help="folder of the pushes' --contacts vicon imports: the oracle columns")
    args = ap.parse_args()
    scales = args.scale or [100.0]
    rt.REUSE = args.reuse
    halves = rt.halves_of(args.stride)
    sets = ([], *([f"estimation.motion_still_scale={s:g}"] for s in scales))
    per: dict[str, dict] = {}
    for cal, test in (("A", "B"), ("B", "A")):
        prof = rt.study_profile(args.study, halves[cal], args.work, cal)

        def one(f: Path, cal: str = cal, prof: Path = prof) -> tuple[Path, dict]:
            folder = args.work / f"tf_{cal}" / f.stem
            src = args.study / f"tf_{cal}" / f.stem
            if (src / "problem.yaml").is_file() and not (folder / "problem.yaml").is_file():
                folder.mkdir(parents=True, exist_ok=True)
                for name in ("problem.yaml", "contacts.csv"):
                    shutil.copy(src / name, folder / name)
            todo = list(sets)
            if args.oracle is not None:
                rec = rme.push_record(args.oracle / f.stem)
                a, b = rme.best(rme.grid_cost(rec))
                prob = yaml.safe_load((folder / "problem.yaml").read_text())
                cone = prob["estimation"].get("cone_mu_c") or prob["estimation"].get(
                    "friction_mu_c") or prob["friction"]["mu_c"]
                # the motion model's physics only: the cone term keeps the profile's mu_c
                own = [f"estimation.physics.c_scale={rme.CS[a]:g}",
                       f"estimation.friction_mu_c={rme.MUS[b]:g}",
                       f"estimation.cone_mu_c={float(cone):.6g}"]
                todo += [own, own + [f"estimation.motion_still_scale={scales[0]:g}"]]
            if (folder / "problem.yaml").is_file():  # the study's import, as it is
                got = [rt.metrics(folder / f"out{k}", rt.solve_code(folder / f"out{k}", over))
                       for k, over in enumerate(todo)]
            else:
                got = rt.import_and_solve(f, folder, ["--physics", str(prof)], tuple(todo))
            return f, {"shape": rt.shape_of(f), "study": rth.cached(src / "out3"),
                       "vicon": rth.cached(args.study / "vicon" / f.stem / "out0"),
                       **{f"c{k}": g for k, g in enumerate(got)}}

        with ThreadPoolExecutor(max_workers=max(1, args.jobs)) as pool:
            for f, got in pool.map(one, halves[test]):
                per[f.stem] = got
                print(f.stem, got, flush=True)
    labels = {"study": "the study's column 4 (the default)", "c0": "legacy: re-solved, key null",
              **{f"c{k + 1}": f"motion_still_scale {s:g}" for k, s in enumerate(scales)},
              **({f"c{len(scales) + 1}": "oracle: the push's own (c_scale, mu_c) (uses the truth)",
                  f"c{len(scales) + 2}": f"the oracle with motion_still_scale {scales[0]:g}"}
                 if args.oracle is not None else {}),
              "vicon": "Vicon contacts (uses the truth)"}
    args.out.write_text("\n".join(table(per, labels, args)) + "\n")
    print(args.out.read_text())
    return 0


def table(per: dict[str, dict], labels: dict[str, str], args: argparse.Namespace) -> list[str]:
    cols = list(labels)
    cmd = (f"nice -n 10 python benchmarks/real_still_heldout.py --study {args.study} "
           f"--work {args.work} --out {args.out}"
           + "".join(f" --scale {s:g}" for s in (args.scale or []))
           + (f" --oracle {args.oracle}" if args.oracle else "")
           + (f" --stride {args.stride}" if args.stride != 4 else "")
           + f" --jobs {args.jobs}" + (" --reuse" if args.reuse else ""))
    lines = ["# The motion term held where the probe stands still: held-out real pushes", "",
             f"Command: `{cmd}`. Method: the docstring of benchmarks/real_still_heldout.py.", "",
             "Median translation / rotation RMSE (mm / deg) over the held-out pushes, each "
             "solved with the profile of the other half; worst push: the largest of each.", "",
             "| shape | pushes | " + " | ".join(labels[c] for c in cols) + " |",
             "|---|---:|" + "---|" * len(cols)]
    lines += rth.shape_rows(per, cols)
    lines += ["", "Exit 0 of the solves: " + "; ".join(
        f"{labels[c]} {sum(v[c][2] == 0 for v in per.values())} / {len(per)}" for c in cols)
        + ".", "", "## Per push (mm / deg; exit code if not 0)", "",
        "| push | " + " | ".join(labels[c] for c in cols) + " |", "|---|" + "---|" * len(cols)]
    for k in sorted(per):
        lines.append(f"| {k.split('shape=')[1]} | "
                     + " | ".join(rth.fmt(per[k][c]) for c in cols) + " |")
    lines += ["", "## The drift before the probe first moves", "",
              "Pushes whose first knot intervals are still (the probe travelling under 5 % of "
              "the median interval's travel, nlp/motion_weight.py): the estimate's error (mm / "
              "deg) at the last knot before the probe first moves, with the key null and at "
              "the first --scale (the Vicon pose is the truth there: the object has not "
              "moved).", "", "| push | still knots at the start | key null | "
              f"{labels['c1']} |", "|---|---:|---|---|"]
    for k in sorted(per):
        got = start_drift(args.work, k)
        if got is not None:
            lines.append(f"| {k.split('shape=')[1]} | {got[0]} | {got[1]} | {got[2]} |")
    return lines


def start_drift(work: Path, stem: str) -> tuple[int, str, str] | None:
    """(still knot intervals at the start, the error at the last of them with the key null
    and at the first scale) of one push, or None if it starts moving."""
    from tactile_nlp.config.problem import load_problem
    from tactile_nlp.estimate.pipeline import estimator_log, load_data, nlp_data, time_line_of
    from tactile_nlp.nlp.formulation import merge_substeps, prepare_data
    from tactile_nlp.nlp.motion_weight import still_intervals

    folder = next((p for p in work.glob(f"tf_*/{stem}") if (p / "problem.yaml").is_file()),
                  None)
    if folder is None:
        return None
    problem = load_problem(folder / "problem.yaml")
    log, _, _ = load_data(problem)
    est = problem.estimation
    timeline = time_line_of(problem, log)
    elog = estimator_log(problem, log)
    data = merge_substeps(prepare_data(elog, est.subsample, est.prediction, timeline),
                          est.max_substeps)
    still = still_intervals(nlp_data(problem, elog, data, timeline).steps)  # as the NLP's
    n = int(np.argmin(still)) if not still.all() else len(still)
    if n == 0:
        return None
    cells = []
    for out in ("out0", "out1"):
        try:
            poses = np.loadtxt(folder / out / "poses.csv", delimiter=",", skiprows=1)
        except OSError:
            cells.append("-")
            continue
        row = int(poses[n, 5])  # the knot's sample (row of the log)
        e = poses[n, 2:5] - log.true_pose[row]
        cells.append(f"{np.hypot(e[0], e[1]):.2f} / {np.degrees(e[2]):.2f}")
    return n, cells[0], cells[1]


if __name__ == "__main__":
    raise SystemExit(main())
