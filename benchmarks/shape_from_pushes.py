"""One outline from several pushes (data.logs, mode PS): simulated partial pushes and the
real MIT pushes of butter, hex and ellip1.

    python benchmarks/shape_from_pushes.py [--mit ../shared/data/mit-push]
        [--out results/shape_from_pushes.md]

Simulated: 3 and 4 pushes of the square and the hexagon, each 1,500 steps (under one
revolution), from other corners and initial poses, contact noise 0.1 mm, normals 0.5 deg,
first poses recorded. Real: every push of a shape imported with `tactile-nlp import
mit-push` (truth-free contacts, the default; and `--contacts vicon`, which uses the truth,
as the upper bound), one problem over all of them: mode PS, 16 control points, the
importer's estimation settings (soft motion, G 10, L 1000, subsample 2), c and mu_c free
per log (data.log_physics own, the default), each log's first pose its first Vicon row
(held); then the physics shared and (butter, truth-free) 12 and 24 control points. The
outline is measured where the contacts touched it: the dataset's outline sampled at 2,000
points in its frame, the points within 3 mm of a contact (every contact row, mapped by the
Vicon pose, evaluation only) kept, and their distance to the estimated outline, placed by
the first log's first pose (held at the Vicon's, so no fitting): RMS.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tactile_nlp.bench.partial_pushes import simulate_pushes  # noqa: E402
from tactile_nlp.config.problem import load_problem  # noqa: E402
from tactile_nlp.estimate.many_pushes import solve_many  # noqa: E402

NOISE = {"contact_mm": 0.1, "normal_deg": 0.5}
MIT_SHAPES = ("butter", "hex", "ellip1")
MIT_ESTIMATION = {"mode": "PS", "subsample": 2, "motion": "soft", "control_points": 16,
                  "weights": {"G": 10.0, "L": 1000.0},
                  "physics": {"c": "free", "mu_c": "free"}}
TARGET_MM = 1.5
VARIANTS = (("defaults", []), ("physics shared", ["data.log_physics=shared"]),
            ("12 control points", ["estimation.control_points=12"]),
            ("24 control points", ["estimation.control_points=24"]))


def row(name: str, r, revs: str) -> str:
    o = r.outline
    tr = np.median([m["translation_rmse_mm"] for m in r.metrics])
    rot = np.median([m["rotation_rmse_deg"] for m in r.metrics])
    return (f"| {name} | {len(r.logs)} | {revs} | {100 * o['touched_fraction']:.0f} % | "
            f"{o['touched_rms_mm']:.2f} | {o['touched_median_mm']:.2f} | "
            f"{o['touched_max_mm']:.2f} | {o['start_touched_rms_mm']:.2f} | "
            f"{tr:.2f} / {rot:.2f} | "
            f"{'yes' if r.success else 'no (exit 3)'} | {r.iterations} | {r.solve_s:.1f} |")


HEAD = ("| case | logs | revolutions each | outline touched | RMS (mm) | median (mm) | "
        "max (mm) | start circle's RMS (mm) | per-log median pose RMSE (mm / deg) | success | "
        "iterations | solve (s) |\n"
        "|---|---:|---|---:|---:|---:|---:|---:|---|---|---:|---:|")


def mit_problem(mit: Path, shape: str, contacts: str, folder: Path) -> Path:
    """Import every push of ``shape`` and write the multi-log problem over them."""
    files = sorted((mit / "h5").glob(f"*shape={shape}_*.h5"))
    if not files:
        raise SystemExit(f"{mit / 'h5'}: no push of {shape} (--mit: the MIT data folder)")
    dirs = []
    for f in files:
        d = folder / f.stem.split("shape=")[1]
        cmd = [sys.executable, "-m", "tactile_nlp", "import", "mit-push", str(f), "--out", str(d)]
        if contacts == "vicon":
            cmd += ["--contacts", "vicon"]
        subprocess.run(cmd, check=True, capture_output=True, cwd=ROOT)
        dirs.append(d)
    first = yaml.safe_load((dirs[0] / "problem.yaml").read_text())
    problem = {"name": f"{shape}_{contacts}", "probe": first["probe"],
               "friction": first["friction"], "object": first["object"],
               "data": {"logs": [f"{d.name}/contacts.csv" for d in dirs],
                        "first_poses": "recorded"},
               "estimation": MIT_ESTIMATION}
    path = folder / "problem.yaml"
    path.write_text(yaml.safe_dump(problem), encoding="utf-8")
    return path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mit", type=Path, default=next(
        (p / "shared" / "data" / "mit-push" for p in ROOT.parents
         if (p / "shared" / "data" / "mit-push").is_dir()), None))
    ap.add_argument("--out", type=Path, default=ROOT / "results" / "shape_from_pushes.md")
    ap.add_argument("--figures", type=Path, default=None,
                    help="also write each case's shape.png under this folder")
    args = ap.parse_args()
    t0 = time.perf_counter()
    sim_rows, mit_rows, other_rows = [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        for shape in ("square", "hexagon"):
            for n in (3, 4):
                path, revs = simulate_pushes(Path(tmp) / f"{shape}{n}", shape, n, 1500, NOISE)
                r = solve_many(load_problem(path))
                _figure(args.figures, f"sim_{shape}{n}", r)
                sim_rows.append(row(f"{shape}, simulated", r,
                                    ", ".join(f"{v:.2f}" for v in revs)))
                print(sim_rows[-1], flush=True)
        for shape in MIT_SHAPES:
            for contacts in ("force", "vicon"):
                folder = Path(tmp) / f"{shape}_{contacts}"
                path = mit_problem(args.mit, shape, contacts, folder)
                label = "truth-free" if contacts == "force" else "Vicon contacts (upper bound)"
                for variant, overrides in VARIANTS:
                    if "points" in variant and (contacts != "force" or shape != "butter"):
                        continue
                    r = solve_many(load_problem(path, overrides))
                    _figure(args.figures, f"mit_{shape}_{contacts}_{variant}".replace(" ", "_"),
                            r)
                    rows = mit_rows if variant == "defaults" else other_rows
                    rows.append(row(f"{shape}, {label}" + (f", {variant}" if variant !=
                                                           "defaults" else ""), r,
                                    "one side, straight"))
                    print(rows[-1], flush=True)
    text = "\n".join([
        "# One outline from several pushes", "",
        "    python benchmarks/shape_from_pushes.py --out results/shape_from_pushes.md", "",
        "Mode PS over several logs of one object (`data.logs`): one outline shared, each log "
        "its own poses, each log's first pose its first recorded pose (held). How the "
        "outline is measured: the dataset's (or simulated) outline sampled at 2,000 points, "
        "the points within 3 mm of a contact (all contact rows, mapped into the object frame "
        "by the true poses: evaluation only) are the touched part; their distance to the "
        "estimated outline, which the held first pose of the first log places (no fitting), "
        "is reported as RMS, median and max; beside it the same RMS of the start (a circle "
        "about the first pose through the median first contact, before any solve). The "
        "per-log pose RMSE is against the log's "
        f"true_* columns. Target: RMS at most {TARGET_MM} mm on the real pushes.", "",
        "## Simulated partial pushes", "",
        f"Noise: contacts {NOISE['contact_mm']} mm, normals {NOISE['normal_deg']} deg; each "
        "push 1,500 steps from another corner and initial pose; 8 control points; the "
        "defaults otherwise (hard motion, physics known).", "",
        HEAD, *sim_rows, "",
        "## Real pushes (MIT pushing dataset)", "",
        "Every push of the shape in one problem; estimation: "
        + ", ".join(f"{k} {v}" for k, v in MIT_ESTIMATION.items()) + ".", "",
        HEAD, *mit_rows, "",
        "## Other settings", "",
        "The same problems with one setting changed: the physics shared by the logs "
        "(`data.log_physics=shared`, one c and mu_c for all), and for butter other numbers "
        "of control points.", "",
        HEAD, *other_rows, "",
        f"Total time {time.perf_counter() - t0:.0f} s on the 2-core machine.", ""])
    args.out.write_text(text, encoding="utf-8")
    print(args.out)


def _figure(folder: Path | None, name: str, r) -> None:
    if folder is None:
        return
    from tactile_nlp.estimate.many_pushes import result_dict
    from tactile_nlp.output.pushes_figures import write_many

    write_many(folder / name, result_dict(r, 0.0), r)


if __name__ == "__main__":
    main()
