"""The outline check on short logs: `solve --no-plots` on engine logs cut to 2,000, 3,000 and
4,000 rows and to 25, 50 and 75 % of their rows, the 2,000-row hexagon cut with sensor noise
added (seeds 7 and 99: contact 0.1 mm, normal 1 deg, probe 0.002 mm) and the square,
triangle and hexagon cut to 3,000 and 4,000 rows with the same noise (and the hexagon to 2,900,
3,000 and 3,100 rows with three more noise draws), the shortest simulated
logs that exit 0 in results/short_logs.md (:data:`SIMULATED_SHORT`), the whole engine logs
and the shipped simulated problems at their defaults. Each row: G (mm, against the log's
true poses: evaluation only) and the rotation RMSE (deg, the same), the check's signal (the
median posterior sd of the outline's control points along their normals, mm, from
result.json's uncertainty.shape_normal_std; its largest; the fitted motion bias, % of the
twist; the covered share), the exit code, whether the check
(tactile_nlp.estimate.loose_outline) warns, and the reason of an exit 3.

    nice -n 10 python -P benchmarks/short_outline_check.py [--work DIR] [--only TEXT ...]
        [--skip TEXT ...] [--reuse] [--note TEXT] [--out results/short_outline_check.md]

Each solve is a fresh process of this checkout (PYTHONPATH). The exit code is read from
result.json: 0 where the job succeeded or the check's reason is its only failure (a draft
of the check failed the job). ``--reuse`` reads an earlier run's files in --work (made with
or without the check: the exit and the warning are derived the same way). Units: mm.
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
sys.path.insert(0, str(ROOT))

from short_gate import solve  # noqa: E402

from tactile_nlp.bench.short_logs import cut_log_problem  # noqa: E402
from tactile_nlp.estimate import loose_outline  # noqa: E402

ENGINE = ("physics_square", "physics_triangle", "physics_hexagon", "physics_ellipse",
          "physics_rough_square", "physics_rough_triangle", "physics_rough_hexagon",
          "physics_rough_ellipse")
ROWS_LOGS = ("physics_hexagon", "physics_square", "physics_ellipse", "physics_triangle")
SIMULATED = ("square", "ellipse", "hexagon", "triangle")  # fig8.yaml is a sweep
# the shortest simulated logs that exit 0 in results/short_logs.md (0.75 to 1.01 revolutions)
SIMULATED_SHORT = (("square", 2000), ("square", 2500), ("triangle", 2000), ("triangle", 2500),
                   ("hexagon", 2500))
NOISE = {"contact_mm": 0.1, "normal_deg": 1.0, "probe_mm": 0.002}
NOISY_LOGS = ("physics_square", "physics_triangle", "physics_hexagon")


def cut(problem: Path, folder: Path, rows: int | None = None, fraction: float | None = None,
        noise_seed: int | None = None) -> Path:
    """The problem's log cut to its first ``rows`` data rows (or ``fraction`` of them), with
    sensor noise of :data:`NOISE` added where ``noise_seed`` is given (the true columns
    kept), written with a copy of the problem that reads it; the problem file."""
    edit = None if noise_seed is None else (lambda header, data: noisy(header, data,
                                                                       noise_seed))
    return cut_log_problem(problem, folder, rows=rows, fraction=fraction, edit=edit)


def noisy(header: str, data: list[str], seed: int) -> list[str]:
    """The log's data rows (CSV text, columns ``header``) with sensor noise of
    :data:`NOISE` (seeded) on the contacts, the probe and the normals' direction."""
    cols = header.split(",")
    a = np.array([[float(v) for v in r.split(",")] for r in data])
    rng = np.random.default_rng(seed)
    i = {c: cols.index(c) for c in cols}
    for c in ("contact_x", "contact_y"):
        a[:, i[c]] += rng.normal(0.0, NOISE["contact_mm"], len(a))
    for c in ("probe_x", "probe_y"):
        a[:, i[c]] += rng.normal(0.0, NOISE["probe_mm"], len(a))
    turn = np.deg2rad(rng.normal(0.0, NOISE["normal_deg"], len(a)))
    nx, ny = a[:, i["normal_x"]].copy(), a[:, i["normal_y"]].copy()
    a[:, i["normal_x"]] = np.cos(turn) * nx - np.sin(turn) * ny
    a[:, i["normal_y"]] = np.sin(turn) * nx + np.cos(turn) * ny
    return [",".join(repr(float(v)) for v in r) for r in a]


def cases(work: Path) -> list[tuple[str, Path, list[str]]]:
    """(name, problem file, extra solve arguments) of every case, the new user's first."""
    logs, out = work / "logs", []
    hexagon = ROOT / "problems" / "physics_hexagon.yaml"
    out.append(("physics_hexagon 2000 rows", cut(hexagon, logs / "hexagon_2000", rows=2000),
                []))
    out.append(("physics_hexagon 2000 rows, subsample 10", logs / "hexagon_2000" /
                "problem.yaml", ["--set", "estimation.subsample=10"]))
    for seed in (7, 99):
        out.append((f"physics_hexagon 2000 rows, noise seed {seed}",
                    cut(hexagon, logs / f"hexagon_2000_n{seed}", rows=2000, noise_seed=seed),
                    []))
    # about one to 1.5 revolutions with the same sensor noise: where the check is silent and
    # the physics are held at the believed values (a new user's cuts)
    for name in NOISY_LOGS:
        for rows in (3000, 4000):
            for seed in (7, 99):
                out.append((f"{name} {rows} rows, noise seed {seed}",
                            cut(ROOT / "problems" / f"{name}.yaml",
                                logs / f"{name}_{rows}_n{seed}", rows=rows, noise_seed=seed),
                            []))
    # the hexagon about its spacing check's edge near 1.2 revolutions: other cuts and draws
    for rows in (2900, 3000, 3100):
        for seed in (1, 2, 3):
            out.append((f"physics_hexagon {rows} rows, noise seed {seed}",
                        cut(hexagon, logs / f"hexagon_{rows}_n{seed}", rows=rows,
                            noise_seed=seed), []))
    for name in ROWS_LOGS:
        for rows in (2000, 3000, 4000):
            if (name, rows) != ("physics_hexagon", 2000):
                out.append((f"{name} {rows} rows",
                            cut(ROOT / "problems" / f"{name}.yaml",
                                logs / f"{name}_{rows}", rows=rows), []))
    from tactile_nlp.bench.short_logs import write_log_problem

    for name, steps in SIMULATED_SHORT:
        problem, rev = write_log_problem(ROOT / "problems" / f"{name}.yaml", steps,
                                         logs / f"sim_{name}_{steps}")
        out.append((f"simulated {name} {steps} steps ({rev:.2f} rev)", problem, []))
    for name in ENGINE:
        for f in (0.25, 0.5, 0.75):
            out.append((f"{name} {round(100 * f)} %",
                        cut(ROOT / "problems" / f"{name}.yaml",
                            logs / f"{name}_{round(100 * f)}pc", fraction=f), []))
    for name in ENGINE:
        out.append((f"{name} whole (defaults)", ROOT / "problems" / f"{name}.yaml", []))
    for name in SIMULATED:
        out.append((f"simulated {name} whole (defaults)", ROOT / "problems" / f"{name}.yaml",
                    []))
    return out


def turns(problem: Path) -> float | None:
    """The probe's turns around the object over the problem's log (from its true poses:
    evaluation only); None for a simulated problem."""
    from tactile_nlp.data.contact_log import load_csv
    from tactile_nlp.data.simulator import revolutions

    log = (yaml.safe_load(problem.read_text()).get("data") or {}).get("log")
    return None if log is None else revolutions(load_csv(problem.parent / log))


def signal(out: Path) -> dict:
    """The check's inputs and both exits from a run's result.json (``out``)."""
    res = out / "result.json"
    if not res.is_file():
        return {}
    r = json.loads(res.read_text())
    u = r.get("uncertainty") or {}
    nstd = u.get("shape_normal_std")
    sd = loose_outline.outline_sd_mm(nstd)
    reason = loose_outline.loose_outline_reason(nstd, u.get("motion_drift_pct"))
    failure = r.get("failure") or ""
    # (an earlier wording of the reason held "(median; ")
    check_only = failure.startswith(loose_outline.REASON_START) and \
        "; " not in failure.replace("(median; ", "(median, ")
    before = 0 if r.get("success") or check_only else 3
    cover = (r.get("plausibility") or {}).get("coverage")
    rot = (r.get("metrics") or {}).get("rotation_rmse_deg")
    return {"cover": cover, "rot": rot, "sd": sd, "sd_max": None if sd is None else max(nstd),
            "bias": u.get("motion_drift_pct"), "before": before, "fires": reason is not None}


def fmt(v: float | None, spec: str = ".3f") -> str:
    """``v`` formatted, or a dash."""
    return "-" if v is None else format(v, spec)


def markdown(rows: list[tuple[str, dict]], command: str, note: str = "") -> str:
    """The results file (``note``: a line under the command)."""
    lines = ["# The outline check on short logs", "", f"`{command}`", "",
             *([note, ""] if note else []),
             "*rev*: the probe's turns around the object (from the true poses); G (mm, "
             "against the log's true poses: evaluation only) and the rotation RMSE (deg) "
             "of `tactile-nlp solve "
             "--no-plots` with each problem's settings; *outline sd*: the median posterior "
             "standard deviation of the outline's control points along their normals (mm, "
             "result.json uncertainty.shape_normal_std), the signal of the check (limit "
             f"{loose_outline.OUTLINE_SD_LIMIT_MM:g} mm); *max sd*: the largest; *motion "
             "bias*: the fitted motion-model bias (% of the twist, x/y/theta; named in the "
             "reason, not used); *covered*: the share of the outline the contacts touched "
             "(result.json plausibility.coverage); the exit code; whether the check warns. "
             "Exit-3 reasons are below the table.", "",
             "| case | rev | G mm | rotation RMSE deg | outline sd mm | max sd mm | "
             "motion bias % | covered % | exit | warns |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    why = []
    for name, r in rows:
        bias = "-" if not r.get("bias") else "/".join(f"{v:+.0f}" for v in r["bias"])
        cover = "-" if r.get("cover") is None else f"{100 * r['cover']:.0f}"
        lines.append(f"| {name} | {fmt(r.get('rev'), '.2f')} | {fmt(r.get('G_mm'))} | "
                     f"{fmt(r.get('rot'), '.2f')} | {fmt(r.get('sd'), '.2f')} | "
                     f"{fmt(r.get('sd_max'), '.2f')} | {bias} | {cover} | "
                     f"{r.get('before', '-')} | {'yes' if r.get('fires') else ''} |")
        if r.get("why") and r.get("before") == 3:
            why.append(f"- {name}: {r['why']}")
    exit0 = [r for _, r in rows if r.get("before") == 0]
    warned = [f"{n} (G {fmt(r.get('G_mm'))})" for n, r in rows
              if r.get("before") == 0 and r.get("fires")]
    lines += ["", f"{len(rows)} cases; {len(exit0)} exit 0; the check warns on "
              f"{len(warned)} of them: {', '.join(warned) or 'none'}."]
    quiet = [r["sd"] for r in exit0 if r.get("sd") is not None and not r.get("fires")]
    if quiet:
        lines.append(f"Largest outline sd of an exit-0 case without the warning: "
                     f"{max(quiet):.2f} mm.")
    return "\n".join(lines + [""] + why) + "\n"


def main() -> int:
    """Run the cases, print each row, write the results file."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--work", type=Path, default=Path("/tmp/short_outline_check"))
    ap.add_argument("--only", nargs="*", default=None, help="cases whose name has one of these")
    ap.add_argument("--skip", nargs="*", default=(), help="leave out cases whose name has one")
    ap.add_argument("--reuse", action="store_true")
    ap.add_argument("--note", default="", help="a line under the command (the code it ran)")
    ap.add_argument("--out", type=Path, default=ROOT / "results" / "short_outline_check.md")
    args = ap.parse_args()
    command = "python -P benchmarks/short_outline_check.py " + " ".join(
        shlex.quote(a) for a in sys.argv[1:])
    rows = []
    for name, problem, extra in cases(args.work):
        if args.only and not any(t in name for t in args.only) or \
                any(t in name for t in args.skip):
            continue
        out = args.work / "runs" / name.replace(" ", "_").replace(",", "").replace("%", "pc")
        r = solve(ROOT, problem, extra, out, reuse=args.reuse)
        r.update(signal(out), rev=turns(problem))
        rows.append((name, r))
        print(f"{name}: G {fmt(r.get('G_mm'))} mm, outline sd {fmt(r.get('sd'), '.2f')} mm "
              f"(max {fmt(r.get('sd_max'), '.2f')}), exit {r.get('before')}, "
              f"warns {bool(r.get('fires'))} (run: {r['exit']})", flush=True)
    args.out.write_text(markdown(rows, command.strip(), args.note))
    print(args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
