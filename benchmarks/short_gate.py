"""The physics gate on short engine logs: `solve --no-plots` on the first 25 % and 50 % of
the rows of five physics-engine logs (problems/physics_{square,triangle,hexagon}.yaml and
problems/physics_rough_{square,triangle}.yaml, each with its problem's settings; ``--logs``
names others, e.g. physics_ellipse physics_rough_hexagon physics_rough_ellipse), on the
engine hexagon's whole log at subsample 40 and 50 (the case the kept-loose rule was made
on) and on the new user's ellipse of benchmarks/track_check.py (``USER_ELLIPSE``: simulated,
dropouts and a loss edited in). Each row: the exit code, G (mm, against the log's true
poses: evaluation only), whether the physics gate kept a loose free-physics estimate over an
implausible held one ("kept loose"), whether the held one was taken back after the checks
("held taken"), and the reason of an exit 3.

    nice -n 10 python benchmarks/short_gate.py [--code LABEL=DIR ...] [--work DIR]
        [--fractions 0.25 0.5] [--logs NAME ...] [--no-whole] [--no-user] [--only TEXT ...]
        [--reuse]
        [--out results/short_gate.md]

``--code`` runs `python -m tactile_nlp` with PYTHONPATH=DIR (default: this checkout, label
"this"); given twice (e.g. ``--code before=/tmp/before --code after=.``), each row has one
cell group per checkout, so a rule's change is measured in one run. Each solve is a fresh
process. Units: mm.
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
sys.path.insert(0, str(ROOT))

from tactile_nlp.bench.short_logs import cut_log_problem  # noqa: E402

LOGS = ("physics_square", "physics_triangle", "physics_hexagon", "physics_rough_square",
        "physics_rough_triangle")
WHOLE = (("physics_hexagon", 40), ("physics_hexagon", 50))  # (log, subsample)
LOOSE = "are loose"  # the kept-loose warning's words (physics_choice.kept_loose_line)
# the take-back note's words (tactile_nlp.estimate.stages.HELD_TAKEN)
HELD_TAKEN = "the estimate with the physics held at the belief passes every check"


def cut(problem: Path, fraction: float, folder: Path) -> Path:
    """The problem's log cut to its first ``fraction`` of data rows (its comment lines and
    header kept), written with a copy of the problem that reads it; the problem file."""
    return cut_log_problem(problem, folder, fraction=fraction,
                           suffix=str(round(100 * fraction)))


def cases(work: Path, fractions: list[float], user: bool, logs: tuple[str, ...] = LOGS,
          whole: bool = True) -> list[tuple[str, Path, list[str]]]:
    """(name, problem file, extra solve arguments) of every case."""
    out = []
    for name in logs:
        for f in fractions:
            out.append((f"{name} {round(100 * f)} %",
                        cut(ROOT / "problems" / f"{name}.yaml", f,
                            work / "logs" / f"{name}_{round(100 * f)}"), []))
    for name, sub in WHOLE if whole else ():
        out.append((f"{name} whole, subsample {sub}", ROOT / "problems" / f"{name}.yaml",
                    ["--set", f"estimation.subsample={sub}"]))
    if user:
        from track_check import user_ellipse

        out.append(("new user's ellipse (USER_ELLIPSE)", user_ellipse(work), []))
    return out


def solve(code: Path, problem: Path, extra: list[str], out: Path, reuse: bool = False
          ) -> dict:
    """One `solve --no-plots` with PYTHONPATH=``code``: exit, G, the gate's lines, reason.
    ``reuse``: read an earlier run's files in ``out`` instead where they are there (its
    exit code from OUT.exit, else from stderr's `exit N:` line, 0 without one)."""
    err_file, exit_file = out.parent / f"{out.name}.stderr", out.parent / f"{out.name}.exit"
    if reuse and err_file.is_file():
        err = err_file.read_text()
        said = [s.split(":")[0].split()[-1] for s in err.splitlines() if s.startswith("exit ")]
        code_ = int(exit_file.read_text()) if exit_file.is_file() else int(said[-1]) if said \
            else 0
    else:
        env = {**os.environ, "PYTHONPATH": str(code)}
        # -P: the checkout ``code`` is imported, not the working directory's (ROOT's), which
        # `python -m` would otherwise put first on sys.path
        proc = subprocess.run([sys.executable, "-P", "-m", "tactile_nlp", "solve", str(problem),
                               "--out", str(out), "--no-plots", *extra], cwd=ROOT, env=env,
                              capture_output=True, text=True, timeout=3600)
        err, code_ = proc.stderr, proc.returncode
        out.parent.mkdir(parents=True, exist_ok=True)
        err_file.write_text(err)
        exit_file.write_text(str(code_))
    g = None
    res = out / "result.json"
    if res.is_file():
        g = json.loads(res.read_text()).get("metrics", {}).get("G_mm")
    why = ""
    if code_:
        lines = [s for s in err.splitlines() if s.strip()]
        exits = [s for s in lines if s.startswith("exit ")]
        why = (exits[-1] if exits else lines[-1] if lines else "")[:140]
    return {"exit": code_, "G_mm": g, "loose": LOOSE in err,
            "held": HELD_TAKEN in err, "why": why}


def markdown(rows: list[tuple[str, dict[str, dict]]], labels: list[str], command: str,
             notes: list[str] | None = None) -> str:
    """The table: one row a case, one cell group a checkout (``notes``: lines under the
    command, e.g. what each checkout is)."""
    head = "| case | " + " | ".join(f"{lab}: exit | {lab}: G mm | {lab}: kept loose | "
                                     f"{lab}: held taken" for lab in labels) + " |"
    lines = [f"# The physics gate on short engine logs\n\n`{command}`\n",
             *[f"{n}\n" for n in notes or []],
             "Exit code and G (mm, against the log's true poses, evaluation only) of "
             "`tactile-nlp solve --no-plots` on each case, with each problem's settings. "
             "*kept loose*: the physics gate kept a plausible free-physics estimate over an "
             "implausible held one; *held taken*: that held estimate passed every check "
             "after the spacing and hard-motion checks where the free one failed one, and "
             "was taken back. The exit-3 reasons are below the table.\n", head,
             "|" + "---|" * (1 + 4 * len(labels))]
    reasons = []
    for name, by in rows:
        cells = []
        for lab in labels:
            r = by[lab]
            g = "-" if r["G_mm"] is None else f"{r['G_mm']:.3f}"
            cells += [str(r["exit"]), g, "yes" if r["loose"] else "", "yes" if r["held"]
                      else ""]
            if r["why"]:
                reasons.append(f"- {name} ({lab}): {r['why']}")
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines + [""] + reasons) + "\n"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--code", action="append", default=[], metavar="LABEL=DIR")
    ap.add_argument("--work", type=Path, default=Path("/tmp/short_gate"))
    ap.add_argument("--fractions", nargs="+", type=float, default=[0.25, 0.5])
    ap.add_argument("--no-user", action="store_true", help="without the new user's ellipse")
    ap.add_argument("--logs", nargs="+", default=list(LOGS),
                    help="the engine logs cut (problems/NAME.yaml; default the five)")
    ap.add_argument("--no-whole", action="store_true",
                    help="without the whole hexagon log at subsample 40 and 50")
    ap.add_argument("--only", nargs="+", default=[], help="cases whose name has this text")
    ap.add_argument("--reuse", action="store_true",
                    help="read the runs already in --work (WORK/runs/LABEL/...) instead of "
                    "solving again")
    ap.add_argument("--out", type=Path, default=ROOT / "results" / "short_gate.md")
    ap.add_argument("--note", action="append", default=[],
                    help="a line under the command in --out (what a checkout is)")
    args = ap.parse_args()
    codes = [c.split("=", 1) for c in args.code] or [["this", str(ROOT)]]
    labels = [lab for lab, _ in codes]
    rows = []
    for name, problem, extra in cases(args.work, args.fractions, not args.no_user,
                                      tuple(args.logs), not args.no_whole):
        if args.only and not any(t in name for t in args.only):
            continue
        by = {}
        for lab, code in codes:
            slug = name.replace(" ", "_").replace("%", "pc").replace("'", "")
            slug = "".join(ch for ch in slug if ch.isalnum() or ch in "_-")
            by[lab] = solve(Path(code).resolve(), problem, extra,
                            args.work / "runs" / lab / slug, args.reuse)
            r = by[lab]
            print(f"{name} [{lab}]: exit {r['exit']}, G {r['G_mm']}, loose {r['loose']}, "
                  f"held {r['held']} {r['why'][:90]}", file=sys.stderr, flush=True)
        rows.append((name, by))
    command = "python benchmarks/short_gate.py " + shlex.join(sys.argv[1:])
    args.out.write_text(markdown(rows, labels, command.strip(), args.note))
    print(args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
