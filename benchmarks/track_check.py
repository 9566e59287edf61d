"""The tracker's plausibility check (tactile_nlp.online.track_check) on data we did not make:
`tactile-nlp track` on every physics-engine log (problems/physics*.yaml and
problems/physics_rough*.yaml), the clean square's and triangle's engine logs cut to one and
two revolutions and the rough square's to one, real MIT pushes imported truth-free, and the
simulated hexagon with a 20-row gap of docs/data.md, and the simulated noise-free ellipse cut
to 1.5 revolutions (read as a recorded log: its start-up runs both batches, c free and the
physics staged and gated). A good track must pass (no false alarm); each row gives the exit
code, the reason of an exit 3, the error against the truth (evaluation only) and how close
each check came to its limit.

    nice -n 10 python benchmarks/track_check.py [--work DIR] [--out results/track_check.md]
        [--pushes 4] [--no-engine] [--no-real] [--only TEXT ...] [--jobs 1] [--reuse]

Each run is `python -m tactile_nlp track PROBLEM --no-plots` in a fresh process (this
checkout's package). The margins are read from result.json's plausibility figures: the
centroid's path over its travel limit (4 x the probe's path + 2 mm), the turn over its limit
(4 x probe path / (2 c) + 0.2 rad), the centroid's path over its push limit (3 x the probe's
push + 2 mm), the largest excess of a pose change across a gap over the probe's travel there
(flagged above 2 mm) and the shape's extent over its limit (5 x the contacts' extent). A
ratio above 1 is flagged. Units: mm, degrees in the rotation errors.
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
from concurrent.futures import ThreadPoolExecutor, as_completed
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
sys.path.insert(0, str(ROOT))

from paths import _shape, cli, cut_log, pick_pushes, reason  # noqa: E402

from tactile_nlp.estimate.plausibility import (  # noqa: E402
    PUSH_FACTOR,
    SHAPE_FACTOR,
    TRAVEL_FACTOR,
    TRAVEL_SLACK_MM,
    TURN_SLACK_RAD,
)

HEX_GAP = ["data.simulate.steps=1500", "data.simulate.step_mm=0.5",
           "data.simulate.noise.contact_mm=0.05", "data.simulate.noise.normal_deg=1.0",
           "data.simulate.gaps=[[1200,1220]]", "data.simulate.seed=9",
           "estimation.control_points=8", "estimation.subsample=5"]


# a new user's log: a simulated ellipse pushed across its long side with a noisy probe
# (0.05 mm on 0.18 mm steps), a 40-row gap, then 4 dropouts (5 rows deleted) and a contact
# loss (8 rows flagged out of contact) made by hand; written as a log (data.log), so its
# physics are a recorded log's (auto: staged), with the outline for evaluation only
USER_ELLIPSE = {
    "name": "user_ellipse", "object": {"ellipse": {"a": 45.0, "b": 25.0, "n_vertices": 48}},
    "probe": {"radius": 5.0}, "friction": {"mu_s": 0.25, "mu_c": 0.25},
    "data": {"simulate": {"steps": 2600, "step_mm": 0.18, "seed": 3, "gaps": [[1400, 1440]],
                          "noise": {"contact_mm": 0.2, "normal_deg": 1.0, "probe_mm": 0.05}}},
    "estimation": {"subsample": 8, "control_points": 10}}
USER_DROPPED = (300, 700, 701, 1100, 1900)  # data rows deleted (dropouts)
USER_LOSS = range(597, 605)  # data rows flagged out of contact (a loss)
# rows deleted from the clean engine square cut at 2 revolutions: 3 dropouts and a 60-row
# absence (every reader must take missing rows)
ENGINE_DROPPED = (500, 1500, 1501, 2500, *range(3500, 3560))


def edited_log(problem: Path, folder: Path, name: str, drop: tuple[int, ...],
               loss: range = range(0), changes: dict | None = None) -> Path:
    """The problem's log with data rows ``drop`` deleted and rows ``loss`` flagged out of
    contact, written with a copy of the problem that reads it (``changes``: top-level keys
    replaced); returns the problem file."""
    import yaml

    from tactile_nlp.config.problem import load_problem

    src = load_problem(problem)
    log_path = (problem.parent / src.data.log).resolve()
    lines = log_path.read_text().splitlines()
    head = [i for i, line in enumerate(lines) if line and not line.startswith("#")][0]
    cols = lines[head].split(",")
    rows = lines[head + 1:]
    if loss and "in_contact" not in cols:  # every row in contact, but the loss's
        lines[head] += ",in_contact"
        cols.append("in_contact")
        rows = [row + ",1" for row in rows]
    flag = cols.index("in_contact") if "in_contact" in cols else None
    for r in loss:
        cells = rows[r].split(",")
        cells[flag] = "0"
        rows[r] = ",".join(cells)
    dropped = set(drop)
    kept = [row for i, row in enumerate(rows) if i not in dropped]
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "contacts.csv").write_text("\n".join(lines[: head + 1] + kept) + "\n")
    d = yaml.safe_load(problem.read_text())
    d.update(changes or {})
    d["name"] = name
    d["data"] = {"log": "contacts.csv"}
    d.setdefault("estimation", {})["subsample"] = src.estimation.subsample
    (folder / "problem.yaml").write_text(yaml.safe_dump(d, sort_keys=False))
    return folder / "problem.yaml"


def user_ellipse(work: Path) -> Path:
    """The new user's ellipse log (:data:`USER_ELLIPSE`): simulated, then edited."""
    import yaml

    folder = work / "logs" / "user_ellipse_sim"
    folder.mkdir(parents=True, exist_ok=True)
    sim = folder / "problem.yaml"
    sim.write_text(yaml.safe_dump(USER_ELLIPSE, sort_keys=False))
    if not (folder / "sim" / "contacts.csv").is_file():
        code, _, _, err = cli(["simulate", str(sim), "--out", str(folder / "sim")])
        if code != 0:
            raise SystemExit(f"simulate {sim}: exit {code}: {reason(code, err)}")
    d = {**USER_ELLIPSE, "data": {"log": "sim/contacts.csv"}}
    sim.write_text(yaml.safe_dump(d, sort_keys=False))
    return edited_log(sim, work / "logs" / "user_ellipse", "user_ellipse", USER_DROPPED,
                      USER_LOSS)


def simulated_ellipse(work: Path, revolutions: float = 1.5) -> tuple[Path, float, int]:
    """problems/ellipse.yaml simulated by the repository's simulator (its settings:
    noise-free, 10,000 steps, about 4 revolutions), read as a recorded log (``data.log``, so
    its physics are staged as a log's and the tracker's start-up gates them) and cut
    where the probe has gone ``revolutions`` times around; (problem, revolutions, rows)."""
    import yaml

    folder = work / "logs" / "sim_ellipse"
    folder.mkdir(parents=True, exist_ok=True)
    src = ROOT / "problems" / "ellipse.yaml"
    if not (folder / "sim" / "contacts.csv").is_file():
        code, _, _, err = cli(["simulate", str(src), "--out", str(folder / "sim")])
        if code != 0:
            raise SystemExit(f"simulate {src}: exit {code}: {reason(code, err)}")
    d = yaml.safe_load(src.read_text())
    d["data"] = {"log": "sim/contacts.csv"}
    (folder / "problem.yaml").write_text(yaml.safe_dump(d, sort_keys=False))
    return cut_log(folder / "problem.yaml", revolutions,
                   work / "logs" / f"sim_ellipse_{revolutions:g}rev")


def data_sets(work: Path, engine: bool, pushes: int) -> list[tuple[str, Path, list[str]]]:
    """(name, problem file, --set overrides) of every data set."""
    out: list[tuple[str, Path, list[str]]] = []
    if engine:
        for p in sorted((ROOT / "problems").glob("physics*.yaml")):
            kind = "rough engine" if p.stem.startswith("physics_rough") else "clean engine"
            out.append((f"{kind} {p.stem.split('_')[-1]}", p, []))
        for label, shape, revs in (("clean", "square", (1, 1.5, 2)),
                                   ("clean", "triangle", (1, 1.5, 2)),
                                   ("clean", "hexagon", (1.5,)), ("rough", "square", (1,))):
            stem = "physics" if label == "clean" else "physics_rough"
            full = ROOT / "problems" / f"{stem}_{shape}.yaml"
            for rev in revs:
                p, turned, n = cut_log(full, rev, work / "logs" / f"{label}_{shape}_{rev:g}rev")
                if turned >= rev:
                    out.append((f"{label} engine {shape}, {turned:.2f} rev ({n} rows)", p, []))
        out.append(("simulated hexagon, 20-row gap (docs/data.md)",
                    ROOT / "problems" / "hexagon.yaml", HEX_GAP))
        p2, turned, n = cut_log(ROOT / "problems" / "physics_square.yaml", 2,
                                work / "logs" / "clean_square_2rev")
        out.append((f"clean engine square, {turned:.2f} rev, 64 rows deleted",
                    edited_log(p2, work / "logs" / "clean_square_2rev_dropped",
                               "physics_square_2rev_dropped", ENGINE_DROPPED), []))
        out.append(("a user's noisy ellipse log (dropouts, a loss, a gap)", user_ellipse(work),
                    []))
        p, turned, n = simulated_ellipse(work)
        out.append((f"simulated ellipse, noise-free, {turned:.2f} rev ({n} rows)", p, []))
    for h5 in pick_pushes(pushes):
        folder = work / "real" / h5.stem[:80]
        code, _, _, err = cli(["import", "mit-push", str(h5), "--out", str(folder)])
        name = f"real {_shape(h5)} ({h5.stem.split('_i=')[1]})"
        if code != 0:
            print(f"{name}: import exit {code}: {reason(code, err)}", file=sys.stderr)
            continue
        out.append((name, folder / "problem.yaml", []))
        # the same import tracked in mode PS (the outline estimated too): the drift check's
        # case on real data, where a single push turns the contact normal well under the
        # start-up's 1.3 revolutions
        out.append((f"{name}, mode PS", folder / "problem.yaml", ["estimation.mode=PS"]))
    return out


def margins(res: dict) -> dict[str, float | None]:
    """Each check's figure over its limit (above 1: flagged), from result.json."""
    p, c = res.get("plausibility") or {}, res.get("c_mm")
    path, push = p.get("probe_path_mm"), p.get("probe_push_mm")
    cen, turn = p.get("centroid_path_mm"), p.get("turn_path_rad")
    out: dict[str, float | None] = {"travel": None, "turn": None, "push": None,
                                    "gap_mm": p.get("gap_excess_mm"), "shape": None,
                                    "force": None}
    limit = ((res.get("settings") or {}).get("estimation") or {}).get("force_check_deg")
    if p.get("force_motion_deg") is not None and limit:
        out["force"] = p["force_motion_deg"] / limit
    if path is not None and cen is not None:
        out["travel"] = cen / (TRAVEL_FACTOR * path + TRAVEL_SLACK_MM)
        if push is not None:
            out["push"] = cen / (PUSH_FACTOR * push + TRAVEL_SLACK_MM)
    if path is not None and turn is not None and c:
        out["turn"] = turn / (TRAVEL_FACTOR * path / (2 * c) + TURN_SLACK_RAD)
    if (p.get("shape_extent_mm") is not None and p.get("contact_extent_mm")
            and res.get("mode") != "P"):  # mode P: the outline is given, not checked
        out["shape"] = p["shape_extent_mm"] / (SHAPE_FACTOR * p["contact_extent_mm"])
    return out


def rotation_error_deg(problem: Path, res: dict) -> tuple[float | None, float | None]:
    """(the worst, the last) |theta - true theta| over the track's knots, deg, where the
    log has true poses (evaluation only; each knot's pose as last estimated)."""
    from tactile_nlp.config.problem import load_problem
    from tactile_nlp.data.contact_log import load_csv

    if not res.get("poses") or not res.get("knots"):
        return None, None
    src = load_problem(problem)
    if src.data.log is None:  # simulated in the run: no log on disk
        return None, None
    log = load_csv((problem.parent / src.data.log).resolve())
    if log.true_pose is None:
        return None, None
    rows = np.asarray(res["knots"], dtype=int)
    th = np.asarray(res["poses"], dtype=float)[:, 2]
    d = np.degrees(np.abs(np.unwrap(th) - np.unwrap(log.true_pose[rows, 2])))
    return float(d.max()), float(d[-1])


def run(d: tuple[str, Path, list[str]], work: Path, reuse: bool = False) -> tuple:
    """`track` of one data set: (name, exit, result.json, margins, metrics, CPU s, reason);
    ``reuse``: an earlier run's, where this work folder has one."""
    name, problem, sets = d
    folder = work / "track" / name.replace(" ", "_").replace(",", "")
    run_path = folder.with_name(folder.name + ".run.json")  # exit, CPU, reason (--reuse)
    if reuse and run_path.is_file():
        code, cpu, why = json.loads(run_path.read_text())
    else:
        code, _, cpu, err = cli(["track", str(problem), "--out", str(folder), "--no-plots",
                                 *[a for s in sets for a in ("--set", s)]])
        why = reason(code, err)
        run_path.write_text(json.dumps([code, cpu, why]))
    res_path = folder / "result.json"
    res = json.loads(res_path.read_text()) if res_path.is_file() else {}
    print(f"{name}: exit {code}, {cpu:.0f} s CPU; {why[:200]}", file=sys.stderr, flush=True)
    m = dict(res.get("metrics") or {})
    m["rot_worst_deg"], m["rot_last_deg"] = rotation_error_deg(problem, res)
    m["normal_turn_rev"] = normal_turn_rev(problem, sets)
    return name, code, res, margins(res), m, cpu, why


def normal_turn_rev(problem: Path, sets: list[str]) -> float:
    """How far the logged contact normal turns over the log's rows in contact, revolutions
    (the tracker's start-up ends at online.start_revolutions of the paper guess's period,
    once this is past 0.9)."""
    from tactile_nlp.config.problem import load_problem
    from tactile_nlp.estimate.pipeline import load_data

    # the log is the mode's alike (a mode PS run of a non-convex outline is refused)
    log, _, _ = load_data(load_problem(problem, [s for s in sets
                                                 if not s.startswith("estimation.mode")]))
    n = np.asarray(log.normal, dtype=float)
    if log.in_contact is not None:
        n = n[np.asarray(log.in_contact, dtype=bool)]
    a = np.unwrap(np.arctan2(n[:, 1], n[:, 0]))
    return float(abs(a[-1] - a[0]) / (2 * np.pi)) if len(a) else 0.0


def start_up_cell(res: dict) -> str:
    """Which start-up batch the tracking began from: gated (the batch's physics gate held c:
    c tied to the shape), c free (the gate freed the physics), - : one batch (c not staged,
    mode P, or the start-up never ended)."""
    stages = res.get("stages") or []
    if len(stages) < 2:
        return "-"
    return "gated" if "(c free from the start)" in stages[1]["stage"] else "c free"


def drift_cells(res: dict) -> tuple[str, str]:
    """The drift check's cells: the largest / last turn difference from the batch solve of
    the same log, deg (- : not made; 'batch no success': not checked), and c of the track /
    the batch, mm."""
    d = (res.get("online") or {}).get("drift")
    if not d:
        return "-", "-"
    c = f"{d['track_c_mm']:.3g} / {_f(d.get('batch_c_mm'))}"
    if not d.get("checked"):
        return "batch no success", c
    return f"{d['theta_max_deg']:.2f} / {d['theta_last_deg']:.2f}", c


def drifting(res: dict) -> bool:
    """The drift check flagged the track."""
    d = (res.get("online") or {}).get("drift")
    return bool(d) and not d.get("ok", True)


def _f(v: float | None, fmt: str = ".3g") -> str:
    return "-" if v is None else format(v, fmt)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--work", type=Path, default=Path("track_check_work"))
    ap.add_argument("--out", type=Path, default=ROOT / "results" / "track_check.md")
    ap.add_argument("--pushes", type=int, default=4, help="real pushes (at most 4)")
    ap.add_argument("--no-engine", action="store_true")
    ap.add_argument("--no-real", action="store_true")
    ap.add_argument("--jobs", type=int, default=1, help="tracks run at once")
    ap.add_argument("--only", nargs="+", default=None, metavar="TEXT",
                    help="only the data sets whose name contains one of these")
    ap.add_argument("--reuse", action="store_true",
                    help="take each track an earlier run in this --work made (the file again)")
    args = ap.parse_args()
    args.work.mkdir(parents=True, exist_ok=True)
    sets_ = data_sets(args.work, not args.no_engine, 0 if args.no_real else args.pushes)
    if args.only:
        sets_ = [d for d in sets_ if any(t in d[0] for t in args.only)]
    # the scratch folder as DIR, --reuse left out: the command that makes the file afresh
    argv = ["DIR" if a == str(args.work) else a for a in sys.argv[1:] if a != "--reuse"]
    command = " ".join(["python benchmarks/track_check.py", *argv])
    done: dict[int, tuple] = {}
    with ThreadPoolExecutor(args.jobs) as pool:  # each run is its own process
        futures = {pool.submit(run, d, args.work, args.reuse): k for k, d in enumerate(sets_)}
        for f in as_completed(futures):  # the file so far after each run
            done[futures[f]] = f.result()
            write(args.out, command, [done[k] for k in sorted(done)], len(sets_))
    print(args.out)
    return 0


def write(out: Path, command: str, rows: list[tuple], total: int) -> None:
    """The results file of the runs so far (``total``: how many the command makes)."""
    lines = [
        "# The tracker's plausibility check on engine logs, short logs and real pushes", "",
        f"`{command}` (Python {platform.python_version()}).", "",
        "Each row is `tactile-nlp track PROBLEM --no-plots`. G: the paper's metric, mm (the "
        "engine and simulated rows); RMSE: translation mm / rotation deg against the Vicon "
        "(the real pushes, mode P; evaluation only). The check's margins: travel, turn, "
        "push and shape are the figure over its limit (flagged above 1); gap is the largest "
        "excess of c |dtheta| or |dx, dy| across a gap over the probe's travel there, mm "
        "(flagged above 2 mm; negative: inside the bound; - : no gap); shape is not checked "
        "where the outline is given (mode P: the real pushes). The centroid's path and the "
        "turn are summed over every W-th knot (the window); force is the centroid's mean "
        "angle off the measured force over its limit (estimation.force_check_deg; - : no "
        "force stream or fewer than 5 moving intervals at that stride); theta worst / last: "
        "|theta - true theta| over the track's knots, each as last estimated, and at the last "
        "knot, deg (evaluation only; - : the log is simulated in the run, or has no true "
        "poses). drift: the drift check (online.drift_check_deg), the largest / last "
        "difference of the track's turn from the batch solve of the same log (relative to "
        "the first knot), deg; batch no success: the batch failed its checks, the drift is "
        "not checked; - : not made (mode P: docs/online.md); c: the track's / the batch's, mm. "
        "start-up: which start-up batch the tracking began from (gated: the batch's physics "
        "gate held c and mu_c, the window ties c to the shape; c free: the gate freed them, "
        "the c-free batch; - : one batch, c not staged, or no start-up ended); normal turn: "
        "how far the logged contact normal turns over the rows in contact, revolutions. "
        "The exit-3 reason of "
        "a start-up that never ended is the tracker's own rule (1.3 revolutions), not this "
        "check.", "",
        "| data set | exit | G (mm) | RMSE (mm / deg) | theta worst / last (deg) | travel | "
        "turn | push | gap (mm) | shape | force | drift (deg) | c (mm) | start-up | normal turn "
        "(rev) | CPU s | reason of an exit 3 |",
        "|---|---:|---:|---|---|---:|---:|---:|---:|---:|---:|---|---|---|---:|---:|---|"]
    for name, code, res, mg, m, cpu, why in rows:
        rmse = ("-" if m.get("translation_rmse_mm") is None else
                f"{m['translation_rmse_mm']:.3g} / {m.get('rotation_rmse_deg', 0):.3g}")
        g = res.get("G_mm") if res.get("mode") != "P" else None
        rot = ("-" if m.get("rot_worst_deg") is None else
               f"{m['rot_worst_deg']:.3g} / {m['rot_last_deg']:.3g}")
        lines.append(f"| {name} | {code} | {_f(g, '.4g')} | {rmse} | {rot} | "
                     f"{_f(mg['travel'])} | {_f(mg['turn'])} | {_f(mg['push'])} | "
                     f"{_f(mg['gap_mm'])} | {_f(mg['shape'])} | {_f(mg.get('force'))} | "
                     f"{' | '.join(drift_cells(res))} | {start_up_cell(res)} | "
                     f"{m.get('normal_turn_rev', 0):.2f} | {cpu:.0f} | {why.replace('|', '/')} |")
    flagged = [r for r in rows if (r[2].get("plausibility") or {}).get("problems")
               or drifting(r[2])]
    lines += ["", f"Flagged by the check: {len(flagged)} of {len(rows)} tracks"
              + (": " + ", ".join(r[0] for r in flagged) if flagged else "") + "."]
    if len(rows) < total:
        lines += ["", f"(The run had made {len(rows)} of its {total} tracks when this was "
                  "written.)"]
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    sys.exit(main())
