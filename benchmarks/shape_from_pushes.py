"""One outline from several pushes (data.logs, mode PS): simulated partial pushes and the
real MIT pushes of butter, hex and ellip1.

    python benchmarks/shape_from_pushes.py [--mit ../shared/data/mit-push]
        [--out results/shape_from_pushes.md] [--figure results/shape_from_pushes.png]
        [--shapes butter,hex,ellip1] [--contacts force,vicon]
        [--offsets known,own,truth] [--no-soft] [--set KEY=VALUE ...]

Simulated: 3 and 4 pushes of the square and the hexagon, each 1,500 steps (under one
revolution), from other corners and initial poses, contact noise 0.1 mm, normals 0.5 deg,
first poses recorded. Real: every push of a shape imported with `tactile-nlp import
mit-push` (truth-free contacts, the default; and `--contacts vicon`, which uses the truth,
as the upper bound; with `--contacts force,torque,vicon` also the truth-free import with
`--normals force_torque`, the normals from the sensor's torque), one problem over all of
them: mode PS, 16 control points, hard motion (the pushing model as a constraint: each
log's poses follow from its first pose, its contacts and its physics; at most 500
iterations), the importer's weights (G 10, L 1000, subsample 2), c and mu_c free per log
(data.log_physics own, the default), each log's first pose its first Vicon row (held);
then (truth-free) the importer's soft motion. With ``--offsets known,own`` also each
log's own probe offset (free, prior sd 1 mm about the nominal radius, their mean held at
it: data.log_offset_mean held); with ``truth`` the oracle: each log's radius the nominal
plus its probe's mean gap at the truth (uses the truth). The outline is measured where the contacts
touched it: the dataset's outline sampled at 2,000 points in its frame, the points within
3 mm of a contact (every contact row, mapped by the Vicon pose, evaluation only) kept, and
their distance to the estimated outline, placed by the first log's first pose (held at the
Vicon's, so no fitting): RMS.
"""

from __future__ import annotations

import argparse
import contextlib
import re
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
from tactile_nlp.estimate.many_pushes import TOUCHED_WITHIN_MM, solve_many  # noqa: E402

NOISE = {"contact_mm": 0.1, "normal_deg": 0.5}
MIT_SHAPES = ("butter", "hex", "ellip1")
# the schema's limit (the hard-motion joint solves, damped, converge in well under it)
MAX_ITER = 500
MIT_ESTIMATION = {"mode": "PS", "subsample": 2, "motion": "hard", "control_points": 16,
                  "weights": {"G": 10.0, "L": 1000.0},
                  "physics": {"c": "free", "mu_c": "free"}, "solver": {"max_iter": MAX_ITER}}
TARGET_MM = 1.5
VARIANTS = (("defaults", []), ("soft motion", ["estimation.motion=soft"]))
# the real pushes' imports: the truth-free contacts with the friction-cone normals (the
# importer's default), the same contacts with the normals from the sensor's torque, and the
# Vicon's contacts (the truth, the upper bound)
CONTACTS = {"force": ("truth-free", []),
            "torque": ("truth-free, torque normals", ["--normals", "force_torque"]),
            "vicon": ("Vicon contacts (upper bound)", ["--contacts", "vicon"]),
            "probe": ("truth-free, contacts from the probe", [])}
DEFAULT_CONTACTS = ("force", "vicon")
# contacts from the probe (the truth-free import; estimation.contacts: probe): the NLP
# places each contact on the estimated outline from the probe centre and radius; the cone
# term measures the import's normals (the friction-cone model's, which carry the friction
# angle already) as a normal measurement (cone_mu_c 0), through a Cauchy loss
PROBE_ESTIMATION = ["estimation.contacts=probe", "estimation.cone_direction=normal",
                    "estimation.cone_mu_c=0", "estimation.cone_robust=cauchy"]
ESTIMATION_BY_CONTACTS = {"probe": PROBE_ESTIMATION}
# the probe offsets of the real pushes' logs: known (the nominal radius for every log: the
# earlier rows) or each log's own, free around the nominal radius (prior sd 1 mm:
# estimation.weights.offset_prior 1, bounds +-3 mm) with their mean held at it
# (data.log_offset_mean: held): the probe's gap beyond its radius is mostly a constant of
# each push (results/shape_contact_error.md)
OFFSETS = {"known": ("", []),
           "own": ("each log's own offset", ["estimation.physics.probe_offset=free",
                                             "data.log_offset_mean=held"]),
           # the oracle (a study setting that uses the truth): each log's believed radius
           # the nominal plus its probe's mean gap at the truth (the dataset's outline at the
           # Vicon poses), known: what a perfect per-log offset would give
           "truth": ("each log's offset at its true gap (uses the truth)", [])}
DEFAULT_OFFSETS = ("known",)


# the plausibility fit check's message: the contacts' distance and the log's limit (mm)
FIT_MESSAGE = re.compile(r"contacts sit ([0-9.eE+-]+) mm .*?\(limit ([0-9.eE+-]+) mm")


def exit3_checks(r) -> str:
    """Which checks made the joint solve exit 3: the solver's status, and per plausibility
    check the number of logs it flagged (fit: contacts off the outline; travel: the
    centroid travels far more than the probe pushes; motion: the poses part from the
    pushing model's; force: it moves off the measured force; turn: the object turns far
    more than the probe pushes); for the fit check also by how much the worst flagged log's
    contacts sit beyond its limit."""
    if r.success:
        return "-"
    counts: dict[str, int] = {}
    fit_over: list[float] = []
    for f in r.failures:
        if f.startswith("IPOPT"):
            counts[f"IPOPT {r.status}"] = 0
            continue
        if f.startswith("implausible outline: "):  # the shared outline's own check
            key = "outline " + ("crosses itself" if "crosses itself" in f else "needle")
            counts[key] = 0
            continue
        if "implausible estimate: " not in f:
            counts["not decided"] = 0
            continue
        previous = None
        for problem in f.split("implausible estimate: ", 1)[1].split("; "):
            key = next((name for words, name in (
                ("contacts sit", "fit"), ("centroid travels", "travel"),
                ("has turned", "motion"), ("hard constraints are violated", "constraints"),
                ("off the measured force", "force"), ("the object turns", "turn"))
                if words in problem), None)
            if key is None and previous is not None:
                continue  # a message's own "; ": the rest of the previous one
            key = key or problem.split(" (")[0][:40]
            m = FIT_MESSAGE.search(problem) if key == "fit" else None
            if m:
                fit_over.append(float(m.group(1)) - float(m.group(2)))
            counts[key] = counts.get(key, 0) + 1
            previous = key
    return ", ".join((f"{k} {v}" if v else k)
                     + (f" (up to {max(fit_over):.2f} mm over)" if k == "fit" and fit_over
                        else "") for k, v in counts.items())


def fit_at_truth(r) -> tuple[int, list[float]]:
    """The plausibility fit check read at the truth (evaluation only): per log, its
    contacts at its knots against the dataset's outline at the Vicon poses, the RMS of the
    closest 90 % (:func:`fit_residual_mm`) and the check's limit for that log (3 x the
    contacts' sample-to-sample scatter + 0.3 mm); with contacts from the probe the probe
    centres' gap beyond the radius and the log's offset (an estimated offset: the log's
    mean gap at the truth) and the probe centres' scatter; the number of logs over it, and
    the distances."""
    from tactile_nlp.estimate.pipeline import estimator_log
    from tactile_nlp.estimate.plausibility import (
        RESIDUAL_FACTOR,
        RESIDUAL_FLOOR_MM,
        contact_noise_mm,
        fit_residual_mm,
        probe_fit_residual_mm,
        probe_gaps_mm,
    )

    over, dists = 0, []
    for i, item in enumerate(r.logs):
        d = item.data
        truth = np.asarray(item.truth.vertices, dtype=float)
        q = item.truth.poses[d.knots]
        elog = estimator_log(item.problem, item.log)
        sel = slice(int(d.knots[0]), int(d.knots[-1]) + 1)
        if item.probe_data is not None:
            # contacts from the probe: the probe centres' gap; an estimated offset at the
            # one the truth gives the log (its mean gap), a known one at the believed
            radius = item.problem.estimator_probe_radius()
            off = (float(np.mean(probe_gaps_mm(truth, q, elog.probe[d.knots], radius)))
                   if "probe_offset" in r.physics[i] else
                   item.problem.estimation.physics.probe_offset_mm)
            dist = probe_fit_residual_mm(truth, q, elog.probe[d.knots], radius + off)
            measured = elog.probe
        else:
            off = float(r.physics[i].get("probe_offset", 0.0) or 0.0)
            dist = fit_residual_mm(truth, q, d.contact - off * d.normal)
            measured = elog.contact
        noise = contact_noise_mm(measured[sel], elog.normal[sel],
                                 None if elog.in_contact is None else elog.in_contact[sel])
        over += dist > RESIDUAL_FACTOR * noise + RESIDUAL_FLOOR_MM
        dists.append(dist)
    return over, dists


def signed_distance(points: np.ndarray, poses: np.ndarray, outline: np.ndarray) -> np.ndarray:
    """World points' signed distance (mm) to the outline at the poses: positive outside."""
    from tactile_nlp.model.geometry import point_polygon_distance, points_in_polygon, to_object

    local = np.array([to_object(p[None, :], q)[0] for p, q in zip(points, poses)])
    d = point_polygon_distance(local, outline)
    return np.where(points_in_polygon(local, outline), -d, d)


def offsets_at_truth(r) -> str | None:
    """Each log's estimated probe offset against its probe's mean gap beyond the nominal
    radius at the truth (the dataset's outline at the Vicon poses, evaluation only): the
    correlation over the logs, the RMS difference, and the same RMS for offsets all 0;
    None where the logs estimate no offset."""
    est = [p.get("probe_offset") for p in r.physics]
    if any(v is None for v in est):
        return None
    gaps = []
    for item in r.logs:
        d = item.data
        dist = signed_distance(item.log.probe[d.knots], item.truth.poses[d.knots],
                               np.asarray(item.truth.vertices, dtype=float))
        gaps.append(float(np.mean(dist)) - item.problem.estimator_probe_radius())
    est, gaps = np.asarray(est, dtype=float), np.asarray(gaps)
    corr = float(np.corrcoef(est, gaps)[0, 1]) if len(est) > 2 else float("nan")
    return (f"estimated {', '.join(f'{v:+.2f}' for v in est)} mm; at the truth "
            f"{', '.join(f'{v:+.2f}' for v in gaps)} mm; correlation {corr:.2f}, RMS "
            f"difference {np.sqrt(np.mean((est - gaps) ** 2)):.2f} mm (offsets 0: "
            f"{np.sqrt(np.mean(gaps ** 2)):.2f} mm)")


def true_gaps(problem) -> list[float]:
    """Each log's probe's mean gap beyond the believed radius at the truth (its contact rows;
    the dataset's outline at the Vicon poses): the oracle's offsets (evaluation only)."""
    from tactile_nlp.data.contact_log import load_csv

    outline = np.asarray(problem.object.vertices(), dtype=float)
    gaps = []
    for path in problem.checked_log_paths():
        log = load_csv(path)
        rows = (np.ones(len(log.t), dtype=bool) if log.in_contact is None
                else np.asarray(log.in_contact, dtype=bool))
        dist = signed_distance(log.probe[rows], log.true_pose[rows], outline)
        gaps.append(float(np.mean(dist)) - problem.estimator_probe_radius())
    return gaps


@contextlib.contextmanager
def radii_at_truth(problem):
    """While solving ``problem``: each log's believed probe radius the nominal plus its mean
    gap at the truth (:func:`true_gaps`), the oracle row (uses the truth)."""
    from tactile_nlp.estimate import many_pushes
    from tactile_nlp.estimate.stages import with_estimation

    radius, gaps = problem.estimator_probe_radius(), true_gaps(problem)
    plain = many_pushes.log_problem

    def at_truth(p, index, path):
        return with_estimation(plain(p, index, path), probe_radius=radius + gaps[index])

    many_pushes.log_problem = at_truth
    try:
        yield
    finally:
        many_pushes.log_problem = plain


def row(name: str, r, revs: str) -> str:
    o = r.outline
    over, dists = fit_at_truth(r)
    tr = np.median([m["translation_rmse_mm"] for m in r.metrics])
    rot = np.median([m["rotation_rmse_deg"] for m in r.metrics])
    return (f"| {name} | {len(r.logs)} | {revs} | {100 * o['touched_fraction']:.0f} % | "
            f"{o['touched_rms_mm']:.2f} | {o['touched_median_mm']:.2f} | "
            f"{o['touched_max_mm']:.2f} | {o['start_touched_rms_mm']:.2f} | "
            f"{tr:.2f} / {rot:.2f} | "
            f"{'yes' if r.success else 'no (exit 3)'} | {exit3_checks(r)} | "
            f"{over} ({min(dists):.2f}-{max(dists):.2f}) | {r.iterations} | "
            f"{r.solve_s:.1f} |")


HEAD = ("| case | logs | revolutions each | outline touched | RMS (mm) | median (mm) | "
        "max (mm) | start circle's RMS (mm) | per-log median pose RMSE (mm / deg) | success | "
        "exit 3 from (logs flagged) | fit check at the truth: logs over (mm) | iterations | "
        "solve (s) |\n"
        "|---|---:|---|---:|---:|---:|---:|---:|---|---|---|---|---:|---:|")


def mit_problem(mit: Path, shape: str, contacts: str, folder: Path) -> Path:
    """Import every push of ``shape`` and write the multi-log problem over them."""
    files = sorted((mit / "h5").glob(f"*shape={shape}_*.h5"))
    if not files:
        raise SystemExit(f"{mit / 'h5'}: no push of {shape} (--mit: the MIT data folder)")
    dirs = []
    for f in files:
        d = folder / f.stem.split("shape=")[1]
        cmd = [sys.executable, "-m", "tactile_nlp", "import", "mit-push", str(f), "--out", str(d),
               *CONTACTS[contacts][1]]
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
    ap.add_argument("--figure", type=Path, default=ROOT / "results" / "shape_from_pushes.png",
                    help="the estimated outlines against the dataset's, one panel a shape")
    ap.add_argument("--figures", type=Path, default=None,
                    help="also write each case's shape.png under this folder")
    ap.add_argument("--shapes", default=",".join(MIT_SHAPES),
                    help="the MIT shapes solved (comma-separated)")
    ap.add_argument("--contacts", default=",".join(DEFAULT_CONTACTS),
                    help="the real pushes' imports solved (comma-separated): force (truth-free, "
                    "the cone model's normals), torque (truth-free, --normals force_torque), "
                    "vicon (the truth's contacts), probe (truth-free, contacts from the probe: "
                    "estimation.contacts probe)")
    ap.add_argument("--offsets", default=",".join(DEFAULT_OFFSETS),
                    help="the real pushes' probe offsets (comma-separated): known (the nominal "
                    "radius, every log), own (each log's own, free, their mean held at the "
                    "nominal), truth (each log's radius the nominal plus its mean gap at the "
                    "truth: an oracle that uses the truth)")
    ap.add_argument("--no-soft", action="store_true",
                    help="skip the soft-motion rows (section: Other settings)")
    ap.add_argument("--set", dest="overrides", action="append", default=[],
                    metavar="KEY=VALUE",
                    help="a setting of the real pushes' problems over the table's (e.g. "
                    "estimation.subsample=7; repeatable; the table's heading names them)")
    args = ap.parse_args()
    shapes = [s for s in args.shapes.split(",") if s]
    kinds = [c for c in args.contacts.split(",") if c]
    unknown = sorted(set(kinds) - set(CONTACTS))
    if unknown:
        raise SystemExit(f"--contacts: unknown {', '.join(unknown)} (known: "
                         f"{', '.join(CONTACTS)})")
    offsets = [o for o in args.offsets.split(",") if o]
    if sorted(set(offsets) - set(OFFSETS)):
        raise SystemExit(f"--offsets: unknown {', '.join(sorted(set(offsets) - set(OFFSETS)))}"
                         f" (known: {', '.join(OFFSETS)})")
    panels: dict[str, dict[str, object]] = {}
    t0 = time.perf_counter()
    sim_rows, mit_rows, other_rows, offset_lines = [], [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        for shape in ("square", "hexagon"):
            for n in (3, 4):
                path, revs = simulate_pushes(Path(tmp) / f"{shape}{n}", shape, n, 1500, NOISE)
                r = solve_many(load_problem(path))
                _figure(args.figures, f"sim_{shape}{n}", r)
                sim_rows.append(row(f"{shape}, simulated", r,
                                    ", ".join(f"{v:.2f}" for v in revs)))
                print(sim_rows[-1], flush=True)
        for shape in shapes:
            for contacts in kinds:
                folder = Path(tmp) / f"{shape}_{contacts}"
                path = mit_problem(args.mit, shape, contacts, folder)
                label = CONTACTS[contacts][0]
                for (variant, overrides), offset in ((v, o) for v in VARIANTS
                                                     for o in offsets):
                    if variant != "defaults" and (contacts != "force" or args.no_soft
                                                  or offset != "known"):
                        continue
                    problem = load_problem(path, overrides + OFFSETS[offset][1]
                                           + ESTIMATION_BY_CONTACTS.get(contacts, [])
                                           + args.overrides)
                    if offset == "truth":
                        with radii_at_truth(problem):
                            r = solve_many(problem)
                    else:
                        r = solve_many(problem)
                    if variant == "defaults":
                        panels.setdefault(shape, {})[(contacts, offset)] = r
                    _figure(args.figures, f"mit_{shape}_{contacts}_{offset}_{variant}"
                            .replace(" ", "_"), r)
                    rows = mit_rows if variant == "defaults" else other_rows
                    name = ", ".join(x for x in (shape, label, OFFSETS[offset][0],
                                                 variant if variant != "defaults" else "")
                                     if x)
                    rows.append(row(name, r, "one side, straight"))
                    print(rows[-1], flush=True)
                    found = offsets_at_truth(r)
                    if found:
                        offset_lines.append(f"- {name}: {found}")
                        print(offset_lines[-1], flush=True)
    text = "\n".join([
        "# One outline from several pushes", "",
        "    nice -n 10 python benchmarks/shape_from_pushes.py " + " ".join(sys.argv[1:]),
        "", f"(figure: {_shown(args.figure)})", "",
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
        + ", ".join(f"{k} {v}" for k, v in MIT_ESTIMATION.items()) + "."
        + (" Rows with each log's own offset: estimation.physics.probe_offset free "
           "(each log its own, prior sd 1 mm about the nominal radius, bounds +-3 mm), "
           "data.log_offset_mean held (their mean at the nominal radius)."
           if "own" in offsets else "")
        + (" Rows with each log's offset at its true gap (an oracle that uses the truth): "
           "each log's believed probe radius the nominal plus its probe's mean gap at the "
           "truth (its contact rows, the dataset's outline at the Vicon poses), known."
           if "truth" in offsets else "")
        + (" Over that (--set): " + ", ".join(args.overrides) + "."
           if args.overrides else ""), "",
        HEAD, *mit_rows, "",
        *(["Each log's own offset against its probe's mean gap beyond the nominal radius "
           "at the truth (the dataset's outline at the Vicon poses, evaluation only), "
           "in the order of data.logs:", "", *offset_lines, ""] if offset_lines else []),
        *(["## Other settings", "",
           "The truth-free problems with the importer's soft motion (the "
           "pushing model as a cost, L 1000; this table's default until the joint solve was "
           "damped).", "",
           HEAD, *other_rows, ""] if other_rows else []),
        f"Total time {time.perf_counter() - t0:.0f} s on the 2-core machine, shared with "
        "other jobs (solve times are not comparable across rows).", ""])
    args.out.write_text(text, encoding="utf-8")
    print(args.out)
    if panels and args.figure is not None:
        outline_figure(args.figure, panels)
        print(args.figure)


def _shown(path: Path | None) -> str:
    """A path as the results file names it: relative to the repository where inside it."""
    if path is None:
        return "none"
    try:
        return str(path.resolve().relative_to(ROOT))
    except ValueError:
        return str(path)


def touched_points(r) -> np.ndarray:
    """The dataset's outline points within TOUCHED_WITHIN_MM of a contact (every contact row
    mapped into the object frame by its Vicon pose: evaluation only), as the RMS counts."""
    from tactile_nlp.estimate.initial_guess import resample_polygon
    from tactile_nlp.estimate.many_pushes import contacts_in_true_frame

    tru = resample_polygon(np.asarray(r.logs[0].truth.vertices, dtype=float), 2000)
    pts = contacts_in_true_frame(r)
    near = np.array([np.min(np.hypot(*(pts - p).T)) for p in tru])
    return tru[near <= TOUCHED_WITHIN_MM]


def outline_figure(path: Path, panels: dict[str, dict[str, object]]) -> None:
    """Per shape: the dataset's outline, the truth-free estimate and the estimate from the
    Vicon's contacts (each placed by the first log's held first pose, no fitting), the
    touched part of the dataset's outline marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(panels), figsize=(5.2 * len(panels), 6.4), squeeze=False)
    for ax, (shape, runs) in zip(axes[0], panels.items()):
        first = next(iter(runs.values()))
        truth = np.asarray(first.logs[0].truth.vertices)
        closed = np.vstack([truth, truth[:1]])
        ax.plot(closed[:, 0], closed[:, 1], "k-", lw=1.2, label="dataset's outline")
        touched = touched_points(first)
        ax.plot(touched[:, 0], touched[:, 1], ".", color="0.6", ms=3,
                label=f"touched (within {TOUCHED_WITHIN_MM:g} mm of a contact)")
        # beside each log's own offset, the known-offset curves say theirs (else the red one
        # read as the truth-free estimate, the magenta one as something else)
        known = (", offsets known (nominal radius)"
                 if any(o == "own" for _, o in runs) else "")
        for key, style, name in ((("force", "known"), "r-", "truth-free" + known),
                                 (("force", "own"), "m-", "truth-free, each log's own offset"),
                                 (("torque", "known"), "g-.",
                                  "truth-free, torque normals" + known),
                                 (("torque", "own"), "c-.",
                                  "truth-free, torque normals, each log's own offset"),
                                 (("probe", "known"), "y-",
                                  "truth-free, contacts from the probe" + known),
                                 (("probe", "own"), "m--",
                                  "truth-free, contacts from the probe, each log's own offset"),
                                 (("probe", "truth"), "g:",
                                  "contacts from the probe, each log's offset at its true "
                                  "gap (uses the truth)"),
                                 (("vicon", "known"), "b--",
                                  "Vicon contacts (uses the truth)" + known),
                                 (("vicon", "own"), "k:",
                                  "Vicon contacts, each log's own offset")):
            if key not in runs:
                continue
            r = runs[key]
            est = np.asarray(r.outline["aligned_shape"])
            est = np.vstack([est, est[:1]])
            ax.plot(est[:, 0], est[:, 1], style, lw=1.2,
                    label=f"{name}: {r.outline['touched_rms_mm']:.2f} mm RMS where touched"
                    + ("" if r.success else " (exit 3)"))
        ax.set_title(f"{shape}: {len(first.logs)} pushes, one outline")
        ax.set_aspect("equal")
        ax.set_xlabel("x (mm, the dataset's object frame)")
        ax.set_ylabel("y (mm)")
        # below the axes: inside them it covered the touched outline
        ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.14), frameon=False)
    fig.tight_layout()
    fig.savefig(path, dpi=110, bbox_inches="tight")  # the legends below the axes too
    plt.close(fig)


def _figure(folder: Path | None, name: str, r) -> None:
    if folder is None:
        return
    from tactile_nlp.estimate.many_pushes import result_dict
    from tactile_nlp.output.pushes_figures import write_many

    write_many(folder / name, result_dict(r, 0.0), r)


if __name__ == "__main__":
    main()
