"""Every reader of a log on data we did not make: the batch solve, the online tracker, the
exported C solver, the exported C tracker, the exploration loop and calibrate, each run
through the command line on the simulated square (the reference), a clean and a rough
physics-engine log, the clean log cut to one and two revolutions and the rough one to one
(it goes 1.4 times around), and real MIT pushes
imported truth-free (with and without a physics profile calibrated on the other pushes;
where that calibrate exits 3 the push is not imported with its profile, and the row says why).

    nice -n 10 python benchmarks/paths.py [--work DIR] [--out results/paths.md]
        [--pushes 3] [--shape square] [--opt=-O0] [--explore-budget-mm 200]
        [--only solve track ...] [--jobs 1]

Each run is `python -m tactile_nlp ...` in a fresh process (this checkout's package): its
exit code, wall and CPU time, and, from its output, G (mm) or the translation and rotation
RMSE against the truth (the log's true_* columns, the Vicon on the real pushes: evaluation
only; the first true pose is the mode-P start of calibrate, as the importer's is), and the
reason of an exit 2 or 3 (stderr's last line). The exported C solver (`export`, then its
`tactile_solve`) is scored from its own poses.csv and shape.csv; the exported C tracker
(`export-tracker`, then `tactile_track`) by its largest difference from the Python
tracker's updates on the same samples. Units: mm, degrees in the rotation errors.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

PATHS = ("solve", "track", "export", "ctrack", "explore", "calibrate")
REVOLUTIONS = (1, 2)
KINDS = ("simulated", "engine", "short", "real")  # real: with and without a profile


@dataclass
class Run:
    """One reader on one data set."""

    data: str
    path: str
    exit: int | None  # None: not run (``note`` says why)
    wall_s: float = 0.0
    cpu_s: float = 0.0
    G_mm: float | None = None
    trans_mm: float | None = None
    rot_deg: float | None = None
    note: str = ""  # the reason of an exit 2 or 3, or what the figure is


@dataclass
class Data:
    """One data set: a problem file and how to read its truth."""

    name: str
    kind: str  # simulated | engine | short | real | real+profile
    problem: Path
    first_pose: list[float] | None = None  # mode P start for calibrate (the first true pose)
    c_scale: float | None = None  # the true physics (simulated, engine), for calibrate
    mu_c: float | None = None
    runs: list[Run] = field(default_factory=list)


def shared_pushes() -> list[Path]:
    """The MIT pushes (../shared or $TACTILE_SHARED; see docs/data.md)."""
    env = os.environ.get("TACTILE_SHARED")
    base = Path(env) if env else (ROOT.parent / "shared" if (ROOT.parent / "shared").is_dir()
                                  else Path("/work/shared"))
    return sorted((base / "data" / "mit-push" / "h5").glob("*.h5"))


def _shape(h5: Path) -> str:
    return h5.name.split("shape=")[1].split("_")[0]


def cli(args: list[str], timeout: float = 1800.0) -> tuple[int, float, float, str]:
    """Run ``python -m tactile_nlp ARGS``: exit code, wall s, CPU s (user + system of the
    child), stderr."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "tactile_nlp", *args], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=timeout)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return proc.returncode, wall, cpu, proc.stderr


def _exe(cmd: list[str]) -> tuple[int, float, float, str]:
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=1800)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return proc.returncode, wall, cpu, proc.stderr + proc.stdout


def reason(code: int, stderr: str) -> str:
    """What an exit 2 or 3 said (stderr's `exit 3:` line, else its last line)."""
    if code == 0:
        return ""
    lines = [s.strip() for s in stderr.strip().splitlines() if s.strip()]
    for line in reversed(lines):
        if line.startswith("exit 3:"):
            return line[len("exit 3:"):].strip()
    return lines[-1] if lines else ""


def _metrics(run: Run, metrics: dict | None) -> None:
    if metrics:
        run.G_mm = metrics.get("G_mm")
        run.trans_mm = metrics.get("translation_rmse_mm")
        run.rot_deg = metrics.get("rotation_rmse_deg")


def truth(problem: Path) -> tuple[np.ndarray | None, np.ndarray | None, bool]:
    """The problem's true outline and true poses at every row (None without them), and
    whether its outline is known to the estimator (mode P: no G)."""
    from tactile_nlp.config.problem import load_problem
    from tactile_nlp.estimate.pipeline import load_data

    p = load_problem(problem)
    _, tr, _ = load_data(p)
    if tr is None:
        return None, None, p.estimation.mode == "P"
    return tr.vertices, tr.poses, p.estimation.mode == "P"


def score_poses(problem: Path, shape: np.ndarray, poses: np.ndarray,
                knots: np.ndarray) -> dict | None:
    """The metrics of an estimate read from files (the C solver's) against the truth."""
    from tactile_nlp.estimate.metrics import evaluate

    vertices, true_poses, known_outline = truth(problem)
    if vertices is None:
        return None
    m = evaluate(shape, poses, vertices, true_poses[knots])
    if known_outline:
        m["G_mm"] = None  # mode P: the outline is given, G is the pose error's
    return m


# ------------------------------------------------------------------------- the readers


def run_command(d: Data, folder: Path, command: str) -> Run:
    """``tactile-nlp solve`` or ``track`` of the data set, its metrics from result.json."""
    code, wall, cpu, err = cli([command, str(d.problem), "--out", str(folder / command),
                                "--no-plots"])
    r = Run(d.name, command, code, wall, cpu, note=reason(code, err))
    res = folder / command / "result.json"
    if code in (0, 3) and res.is_file():
        _metrics(r, json.loads(res.read_text()).get("metrics"))
    return r


def run_export(d: Data, folder: Path, opt: str) -> Run:
    """`export` (its reference solve, generate, compile at ``opt``), then the C driver
    alone; scored from the driver's files. The note gives the driver's largest difference
    from the export's Python reference."""
    out = folder / "export"
    code, wall, cpu, err = cli(["export", str(d.problem), "--out", str(out), f"--opt={opt}"])
    if code not in (0, 3) or not (out / "tactile_solve").is_file():
        return Run(d.name, "export", code, wall, cpu, note="export: " + reason(code, err))
    c_out = folder / "c_solve"
    dcode, dwall, dcpu, derr = _exe([str(out / "tactile_solve"), str(out), str(c_out)])
    # exit 3 of export: its reference solve in Python is no success (the C program, which
    # judges IPOPT's convergence only, reproduces it)
    r = Run(d.name, "export", 3 if code == 3 and dcode == 0 else dcode, wall + dwall,
            cpu + dcpu)
    if dcode not in (0, 3) or not (c_out / "poses.csv").is_file():
        r.note = f"tactile_solve exit {dcode}: {derr.strip().splitlines()[-1:]}"
        return r
    table = np.genfromtxt(c_out / "poses.csv", delimiter=",", names=True, ndmin=1)
    shape = np.loadtxt(c_out / "shape.csv", delimiter=",", skiprows=1, ndmin=2)[:, 1:]
    reference = np.genfromtxt(out / "reference" / "poses.csv", delimiter=",", names=True,
                              ndmin=1)
    # columns by name: knot (0..K-1), x, y, theta, sample (the log row, where the truth is)
    poses = np.column_stack([table[k] for k in ("sample", "x", "y", "theta")])
    ref = np.column_stack([reference[k] for k in ("sample", "x", "y", "theta")])
    _metrics(r, score_poses(d.problem, shape, poses[:, 1:], poses[:, 0].astype(int)))
    status = dict(line.split(" ", 1) for line in (c_out / "status.txt").read_text()
                  .splitlines())
    manifest = json.loads((out / "manifest.json").read_text())
    diff = float(np.max(np.abs(poses[:, 1:] - ref[:, 1:]))) if poses.shape == ref.shape \
        else float("nan")
    r.note = (f"C {status.get('status')}, {status.get('iterations')} it; max abs diff from "
              f"the Python reference {diff:.1e}; the export's reference solve: "
              f"{manifest['reference']['status']}")
    if dcode == 3:
        r.note = "IPOPT did not converge: " + r.note
    if code == 3:
        r.note = f"export: {reason(code, err)}; tactile_solve exit {dcode}: {r.note}"
    return r


def run_ctrack(d: Data, folder: Path, opt: str) -> Run:
    """`export-tracker`, then `tactile_track` on its samples; against the Python tracker's
    updates (reference/track.csv)."""
    out = folder / "xtrack"
    code, wall, cpu, err = cli(["export-tracker", str(d.problem), "--out", str(out),
                                f"--opt={opt}"])
    if code != 0:
        return Run(d.name, "ctrack", code, wall, cpu, note="export-tracker: " +
                   reason(code, err))
    dcode, dwall, dcpu, derr = _exe([str(out / "tactile_track"), str(out / "start"),
                                     str(out / "samples.csv"), str(folder / "c_track")])
    r = Run(d.name, "ctrack", dcode, wall + dwall, cpu + dcpu)
    if dcode != 0:
        r.note = f"tactile_track exit {dcode}: {derr.strip().splitlines()[-1:]}"
        return r
    c = np.genfromtxt(folder / "c_track" / "track.csv", delimiter=",", names=True)
    py = np.genfromtxt(out / "reference" / "track.csv", delimiter=",", names=True)
    if c.shape != py.shape:
        r.note = f"{c.size} C updates against {py.size} Python ones"
        return r
    cols = [k for k in py.dtype.names if k in ("x", "y", "theta") or k.startswith("s")]
    diff = max(float(np.max(np.abs(c[k] - py[k]))) for k in cols)
    r.note = (f"{c.size} updates from knot {int(py['knot'][0])}; max abs diff of poses and "
              f"shape from the Python tracker's {diff:.1e} mm/rad")
    return r


def run_explore(d: Data, folder: Path, budget: float) -> Run:
    """The exploration loop on the data set's problem: its own world on a simulated problem,
    the engine's world on the engine data sets' object; a log or a real push is not a world
    to explore (exit 2 expected, its reason kept)."""
    problem, extra = d.problem, []
    if d.kind == "engine":  # the engine's own world, the same object
        problem, extra = ROOT / "problems" / f"{d.name.split()[-1]}.yaml", ["--world", "engine"]
    code, wall, cpu, err = cli(["explore", str(problem), "--budget-mm", str(budget),
                                "--no-animation", "--out", str(folder / "explore"), *extra])
    r = Run(d.name, "explore", code, wall, cpu, note=reason(code, err))
    res = folder / "explore" / "result.json"
    if code in (0, 3) and res.is_file():
        _metrics(r, json.loads(res.read_text()).get("metrics"))
        world = "engine" if extra else "own"
        r.note = (f"{world} world, {budget:g} mm; " + r.note).strip("; ")
    return r


def run_calibrate(d: Data, folder: Path) -> Run:
    """calibrate on the data set's log in mode P from its first true pose (no
    cross-validation: one log); against the true physics."""
    out = folder / "profile.yaml"
    sets = ["--set", "estimation.mode=P", "--set",
            f"estimation.initial_guess.pose={json.dumps(d.first_pose)}"]
    code, wall, cpu, err = cli(["calibrate", str(d.problem), "--no-cv", "--out", str(out),
                                *sets])
    r = Run(d.name, "calibrate", code, wall, cpu, note=reason(code, err))
    if code in (0, 3) and out.is_file():
        import yaml

        prof = yaml.safe_load(out.read_text())
        r.note = (f"c_scale {prof['c_scale']:.3f} (true {d.c_scale:.3f}), mu_c "
                  f"{prof['mu_c']:.3f} (true {d.mu_c:.2f}), offset "
                  f"{prof['probe_offset_mm']:+.2f} mm (true 0); " + r.note).strip("; ")
    return r


def run_data(d: Data, work: Path, only: list[str], opt: str, budget: float) -> Data:
    """Every reader in ``only`` on one data set, in turn."""
    folder = work / d.name.replace(" ", "_").replace(",", "")
    folder.mkdir(parents=True, exist_ok=True)
    for path in only:
        if path == "calibrate" and d.first_pose is None:
            continue  # the real pushes: one calibrate over all of them (calibrate_real)
        if path in ("solve", "track"):
            r = run_command(d, folder, path)
        elif path == "export":
            r = run_export(d, folder, opt)
        elif path == "ctrack":
            r = run_ctrack(d, folder, opt)
        elif path == "explore":
            if d.kind in ("short", "real+profile") or d.name.startswith("rough engine"):
                continue  # the same world or refusal as the clean log's, the plain import's
            r = run_explore(d, folder, budget)
        else:
            r = run_calibrate(d, folder)
        print(f"{d.name} / {path}: exit {r.exit}, G {r.G_mm}, RMSE {r.trans_mm} mm "
              f"{r.rot_deg} deg, {r.wall_s:.0f} s; {r.note[:160]}", file=sys.stderr, flush=True)
        d.runs.append(r)
    return d


# ------------------------------------------------------------------------ the data sets


def cut_log(src_problem: Path, revolutions: float, folder: Path) -> tuple[Path, float, int]:
    """The problem's log cut where the probe has gone ``revolutions`` times around the
    object (counted from the true poses: the study's set-up, not an input), written with a
    copy of the problem that reads it; returns the problem file, the revolutions and rows."""
    import yaml

    from tactile_nlp.config.problem import load_problem
    from tactile_nlp.data.contact_log import load_csv

    problem = load_problem(src_problem)
    log_path = (src_problem.parent / problem.data.log).resolve()
    log = load_csv(log_path)
    q = log.true_pose
    ang = np.unwrap(np.arctan2(log.probe[:, 1] - q[:, 1], log.probe[:, 0] - q[:, 0]) - q[:, 2])
    turned = np.abs(ang - ang[0]) / (2 * np.pi)
    if turned[-1] < revolutions:
        return src_problem, float(turned[-1]), len(log)
    n = int(np.argmax(turned >= revolutions)) + 1
    folder.mkdir(parents=True, exist_ok=True)
    lines = log_path.read_text().splitlines()
    head = [i for i, line in enumerate(lines) if line and not line.startswith("#")][0]
    (folder / "contacts.csv").write_text("\n".join(lines[: head + 1 + n]) + "\n")
    d = yaml.safe_load(src_problem.read_text())
    d["name"] = f"{d['name']}_{revolutions:g}rev"
    d["data"] = {"log": "contacts.csv"}
    est = d.setdefault("estimation", {})
    # the same knot spacing in rows as the full log's (its subsample made ~400 knots)
    est["subsample"] = problem.estimation.subsample
    (folder / "problem.yaml").write_text(yaml.safe_dump(d, sort_keys=False))
    return folder / "problem.yaml", float(turned[n - 1]), n


def first_true_pose(problem: Path) -> list[float]:
    _, poses, _ = truth(problem)
    return [float(v) for v in poses[0]]


def engine_data(shape: str, work: Path) -> list[Data]:
    from tactile_nlp.config.problem import load_problem

    out = []
    for kind, name, path in (("simulated", f"simulated {shape}", f"{shape}.yaml"),
                             ("engine", f"clean engine {shape}", f"physics_{shape}.yaml"),
                             ("engine", f"rough engine {shape}", f"physics_rough_{shape}.yaml")):
        p = ROOT / "problems" / path
        prob = load_problem(p)
        out.append(Data(name, kind, p, first_true_pose(p), prob.object.pressure_c_scale,
                        prob.friction.mu_c))
    # the clean log goes about 3.8 times around, the rough one (2 mm/s at 50 Hz) 1.4 times
    for label, path in (("clean", f"physics_{shape}.yaml"),
                        ("rough", f"physics_rough_{shape}.yaml")):
        full = ROOT / "problems" / path
        prob = load_problem(full)
        for rev in REVOLUTIONS:
            p, turned, n = cut_log(full, rev, work / "logs" / f"{label}_{shape}_{rev}rev")
            if turned < rev:  # shorter than that: the full log's row
                continue
            out.append(Data(f"{label} engine {shape}, {turned:.2f} rev ({n} rows)", "short", p,
                            first_true_pose(p), prob.object.pressure_c_scale,
                            prob.friction.mu_c))
    return out


def pick_pushes(n: int) -> list[Path]:
    """Up to ``n`` (at most 4) pushes with a live force stream (rect1's is frozen): the
    middle file of the sorted list of hex, butter, ellip1 and ellip3, in that order."""
    files = shared_pushes()
    out = []
    for s in ("hex", "butter", "ellip1", "ellip3"):
        fs = [f for f in files if _shape(f) == s]
        if fs:
            out.append(fs[len(fs) // 2])
    return out[:n]


def cross_validation(r: Run, profile: Path) -> None:
    """The held-out figures of calibrate's cross-validation (the profile's
    ``cross_validation`` folds) into ``r``: the median translation / rotation RMSE and each
    fold's in the note, after the reason of an exit 3 (calibrate writes the profile and its
    folds all the same; the figures say how far off the refused profile is)."""
    if not profile.is_file():
        return
    import yaml

    cv = (yaml.safe_load(profile.read_text()) or {}).get("cross_validation") or {}
    folds = [f for f in cv.get("folds") or []
             if f.get("translation_rmse_mm") is not None and f.get("rotation_rmse_deg") is not None]
    if not folds:
        return
    trans = [float(f["translation_rmse_mm"]) for f in folds]
    rot = [float(f["rotation_rmse_deg"]) for f in folds]
    r.trans_mm, r.rot_deg = float(np.median(trans)), float(np.median(rot))
    figures = ("cross-validation, median of the held-out pushes (each solved with the "
               "others' profile): " + "; ".join(
                   f"{t:.2f} mm / {o:.2f} deg" for t, o in zip(trans, rot)))
    r.note = f"{r.note}; {figures}" if r.note else figures


def real_data(n: int, work: Path) -> tuple[list[Data], list[Run]]:
    """The pushes imported truth-free, and again with a profile calibrated on the other
    pushes (calibrate's cross-validation does the same held out); plus that calibrate's
    runs."""
    pushes = pick_pushes(n)
    if not pushes:
        return [], []
    plain: list[Data] = []
    runs: list[Run] = []
    for h5 in pushes:
        d = work / "real" / h5.stem[:80]
        code, wall, cpu, err = cli(["import", "mit-push", str(h5), "--out", str(d / "import")])
        name = f"real {_shape(h5)} ({h5.stem.split('_i=')[1]})"
        if code != 0:
            runs.append(Run(name, "import", code, wall, cpu, note=reason(code, err)))
            continue
        plain.append(Data(name, "real", d / "import" / "problem.yaml"))
    with_profile: list[Data] = []
    if len(plain) >= 2:
        # calibrate over all the pushes with its cross-validation: the held-out figures
        folder = work / "real" / "calibrate"
        folder.mkdir(parents=True, exist_ok=True)
        code, wall, cpu, err = cli(["calibrate", *(str(d.problem) for d in plain), "--cv",
                                    "--out", str(folder / "profile.yaml")])
        r = Run(f"real, {len(plain)} pushes", "calibrate", code, wall, cpu,
                note=reason(code, err))
        cross_validation(r, folder / "profile.yaml")
        runs.append(r)
        for k, d in enumerate(plain):
            h5 = pushes[k]
            folder = work / "real" / h5.stem[:80]
            name = d.name + " + profile"
            prof, refused = others_profile(d, plain, folder, name)
            if refused is not None:  # a user would not import with a refused profile
                runs.append(refused)
                continue
            code, wall, cpu, err = cli(["import", "mit-push", str(h5), "--out",
                                        str(folder / "import_profile"), "--physics", str(prof)])
            if code != 0:
                runs.append(Run(name, "import", code, wall, cpu, note=reason(code, err)))
                continue
            with_profile.append(Data(name, "real+profile",
                                     folder / "import_profile" / "problem.yaml"))
    return plain + with_profile, runs


def others_profile(d: Data, plain: list[Data], folder: Path, name: str
                   ) -> tuple[Path, Run | None]:
    """``calibrate`` of the pushes other than ``d`` (no cross-validation): the profile, and
    None, or where calibrate exits non-zero (3: the joint solve failed or the logs do not
    decide a global; it writes the profile all the same) the run that says so, named
    ``name``, in place of the push's rows with that profile."""
    prof = folder / "others_profile.yaml"
    others = [str(o.problem) for o in plain if o is not d]
    code, wall, cpu, err = cli(["calibrate", *others, "--no-cv", "--out", str(prof)])
    if code == 0:
        return prof, None
    note = reason(code, err)
    note = (f"calibrate of the {len(others)} other pushes: {note}; the push is not imported "
            "with that profile")
    return prof, Run(name, "calibrate", code, wall, cpu, note=note)


# --------------------------------------------------------------------------- the report


def _f(v: float | None, digits: int = 3) -> str:
    return "-" if v is None else f"{v:.{digits}g}"


def markdown(datas: list[Data], extra: list[Run], command: str, opt: str) -> str:
    runs = [r for d in datas for r in d.runs] + extra
    order = {d.name: i for i, d in enumerate(datas)}
    order.update({r.data: len(order) + i for i, r in enumerate(extra) if r.data not in order})
    lines = [
        "# Every reader of a log on engine logs, short logs and real pushes",
        "",
        f"`{command}` (Python {platform.python_version()}, a shared 2-core machine; times "
        "under load are for comparison within this file only).",
        "",
        "Each run is a fresh `python -m tactile_nlp` process on the data set's problem file: "
        "*solve* (the batch), *track* (the online tracker, as fast as possible), *export* "
        f"(`export --opt={opt}`, then its C program `tactile_solve` alone, scored from its "
        f"own poses.csv and shape.csv), *ctrack* (`export-tracker --opt={opt}`, then "
        "`tactile_track`, against the Python tracker's updates on the same samples), "
        "*explore* (the exploration loop: its own world on the simulated square, the "
        "engine's world on the engine rows; a log is not a world, so an exit 2 is the "
        "expected answer there), *calibrate* (mode P from the first true pose, against the "
        "true physics; on the real pushes one calibrate over all with its leave-one-out "
        "cross-validation). G: the paper's metric, mm (mode PS); RMSE: translation mm / "
        "rotation degrees at the knots against the true poses (the Vicon's on the real "
        "pushes, evaluation only). Time: wall s (CPU s of the process). The simulated "
        "square's rows are the reference the others compare with.",
        "",
        "## Summary: exit code and figure",
        "",
        "Exit code, then G (mm) on the mode-PS rows, translation (mm) / rotation (deg) RMSE "
        "on the real pushes (mode P: the outline is known). ctrack: the C tracker's figure "
        "is its difference from the Python tracker (below).",
        "",
        "| data set | " + " | ".join(PATHS) + " |",
        "|---|" + "---|" * len(PATHS),
    ]
    for name in sorted({r.data for r in runs}, key=lambda n: order.get(n, 99)):
        cells = []
        for path in PATHS:
            rs = [r for r in runs if r.data == name and r.path == path]
            if not rs:
                cells.append("")
                continue
            r = rs[0]
            # mode PS: G; mode P (the real pushes, the outline known): the pose RMSE
            fig = (f"G {_f(r.G_mm)}" if r.G_mm is not None and not name.startswith("real")
                   else f"{_f(r.trans_mm)} / {_f(r.rot_deg)}" if r.trans_mm is not None
                   else "")
            cells.append(f"{r.exit}" + (f": {fig}" if fig else ""))
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    lines += ["", "## Every run", "",
              "| data set | path | exit | G (mm) | translation RMSE (mm) | rotation RMSE (deg) | "
              "time: wall (CPU) s | reason (exit 2, 3) or note |",
              "|---|---|---:|---:|---:|---:|---|---|"]
    for r in sorted(runs, key=lambda r: (order.get(r.data, 99), PATHS.index(r.path)
                                         if r.path in PATHS else -1)):
        note = r.note.replace("|", "/").replace("\n", " ")
        lines.append(f"| {r.data} | {r.path} | {r.exit} | {_f(r.G_mm)} | {_f(r.trans_mm)} | "
                     f"{_f(r.rot_deg)} | {r.wall_s:.1f} ({r.cpu_s:.1f}) | {note} |")
    return "\n".join(lines) + "\n"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--work", type=Path, default=Path("/tmp/paths"))
    ap.add_argument("--out", type=Path, default=ROOT / "results" / "paths.md")
    ap.add_argument("--shape", default="square", help="the engine logs' shape")
    ap.add_argument("--pushes", type=int, default=3, help="real pushes (0: none)")
    ap.add_argument("--opt", default="-O0", help="the exports' compiler flags")
    ap.add_argument("--explore-budget-mm", type=float, default=200.0)
    ap.add_argument("--only", nargs="+", default=list(PATHS), choices=list(PATHS))
    ap.add_argument("--data", nargs="+", default=list(KINDS), choices=list(KINDS),
                    help="which data sets (default: all)")
    ap.add_argument("--jobs", type=int, default=1, help="data sets run in parallel")
    args = ap.parse_args()
    args.work.mkdir(parents=True, exist_ok=True)
    datas = [d for d in engine_data(args.shape, args.work) if d.kind in args.data]
    wants_real = args.pushes and "real" in args.data
    real, extra = real_data(args.pushes, args.work) if wants_real else ([], [])
    if "calibrate" not in args.only:
        extra = [r for r in extra if r.path != "calibrate"]
    datas += real
    if args.jobs > 1:
        with ProcessPoolExecutor(args.jobs) as pool:
            futures = [pool.submit(run_data, d, args.work, args.only, args.opt,
                                   args.explore_budget_mm) for d in datas]
            datas = [f.result() for f in futures]
    else:
        datas = [run_data(d, args.work, args.only, args.opt, args.explore_budget_mm)
                 for d in datas]
    command = " ".join(["python benchmarks/paths.py", *sys.argv[1:]])
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(markdown(datas, extra, command, args.opt))
    (args.work / "paths.json").write_text(json.dumps(
        [asdict(r) for d in datas for r in d.runs] + [asdict(r) for r in extra], indent=1))
    print(args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
