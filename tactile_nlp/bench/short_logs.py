"""Short and partial logs as a new user meets them: a simulated push cut to a number of
steps, written as a contact log and solved as ``data.log`` with the defaults (so, on a log,
the physics estimated), through the CLI, for its exit code.

The study (benchmarks/short_logs.py, results/short_logs.md) measures G against the log's
length in revolutions (the probe's turns around the object, from the true poses) and checks
the targets: from 3,000 to 10,000 steps G <= :data:`G_TARGET_MM` or exit 3 with a reason;
under one revolution G <= :data:`G_SHORT_TARGET_MM` or exit 3. Units: mm.
"""

from __future__ import annotations

import json
import subprocess
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from tactile_nlp.config.problem import load_problem
from tactile_nlp.data.contact_log import save_csv
from tactile_nlp.data.simulator import revolutions

G_TARGET_MM = 0.2  # 3,000-10,000 steps
G_SHORT_TARGET_MM = 0.5  # under one revolution
PHYSICS = {"estimated": [],  # the defaults on a log
           "known": ["estimation.physics.c=known", "estimation.physics.mu_c=known"]}


@dataclass
class Case:
    """One solve of a cut log."""

    shape: str
    steps: int
    revolutions: float
    physics: str  # estimated | known
    exit_code: int
    G_mm: float | None
    cost: float | None
    reason: str  # exit 3: the first problem found; exit 2: the refusal; else ""

    def target_mm(self) -> float | None:
        """The G target at this length (None: no target, outside 3,000-10,000 steps and at
        least one revolution)."""
        if self.revolutions < 1.0:
            return G_SHORT_TARGET_MM
        return G_TARGET_MM if 3000 <= self.steps <= 10000 else None

    def verdict(self) -> str:
        """met (G within target, exit 0), exit 3 (no success, with a reason), exit 2
        (refused before the solve), MISSED (exit 0 above the target) or - (no target)."""
        t = self.target_mm()
        if self.exit_code in (2, 3):
            return f"exit {self.exit_code}"
        if t is None:
            return "-"
        return "met" if self.exit_code == 0 and self.G_mm is not None and self.G_mm <= t \
            else "MISSED"


def write_log_problem(problem_file: Path, steps: int, folder: Path,
                      overrides: list[str] | None = None) -> tuple[Path, float]:
    """``problem_file`` simulated for ``steps`` steps (``overrides``: more ``--set``
    changes, e.g. the simulation's noise or seed); the log written to ``folder`` as
    contacts.csv with a problem.yaml that solves it as ``data.log`` (the file's estimator
    settings kept); returns the YAML and the log's revolutions."""
    from tactile_nlp.estimate.pipeline import simulate_problem

    problem = load_problem(problem_file, [f"data.simulate.steps={steps}", *(overrides or [])])
    log, _ = simulate_problem(problem)
    folder.mkdir(parents=True, exist_ok=True)
    save_csv(log, folder / "contacts.csv")
    d = problem.to_dict()
    d["data"] = {"log": "contacts.csv"}
    d["name"] = f"{problem.name}_{steps}"
    (folder / "problem.yaml").write_text(yaml.safe_dump(d, sort_keys=False))
    return folder / "problem.yaml", float(revolutions(log))


def cut_log_problem(problem_file: Path, folder: Path, rows: int | None = None,
                    fraction: float | None = None, suffix: str | None = None,
                    edit: Callable[[str, list[str]], list[str]] | None = None) -> Path:
    """The recorded log of ``problem_file`` (its ``data.log``) cut to its first ``rows``
    data rows, or the first ``fraction`` of them (its comment lines and header kept), and
    ``edit(header, rows)`` applied to the rows kept where given (e.g. sensor noise added);
    written to ``folder`` as contacts.csv with a copy of the problem that reads it, named
    ``<name>_<suffix>`` (default the folder's name); the problem file."""
    if (rows is None) == (fraction is None):
        raise ValueError("cut_log_problem: give rows or fraction, one of them")
    d = yaml.safe_load(problem_file.read_text())
    log = (problem_file.parent / d["data"]["log"]).resolve()
    lines = log.read_text().splitlines()
    head = [line for line in lines if line.startswith("#")]
    body = [line for line in lines if line and not line.startswith("#")]
    header, data = body[0], body[1:]
    data = data[: rows if rows is not None else int(len(data) * fraction)]
    if edit is not None:
        data = edit(header, data)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "contacts.csv").write_text("\n".join(head + [header] + data) + "\n")
    d["name"] = f"{d['name']}_{folder.name if suffix is None else suffix}"
    d["data"] = {"log": "contacts.csv"}
    (folder / "problem.yaml").write_text(yaml.safe_dump(d, sort_keys=False))
    return folder / "problem.yaml"


def solve_case(yaml_file: Path, out: Path, overrides: list[str]) -> tuple[int, dict[str, Any]]:
    """``tactile-nlp solve yaml_file --out out --no-plots [--set ...]``: exit code and
    result.json (where none was written: its ``failure`` the last ``error:`` line, if any).
    Run as a user runs it (``python -m tactile_nlp``, a process of its own); its output is
    swallowed."""
    argv = [sys.executable, "-m", "tactile_nlp", "solve", str(yaml_file), "--out", str(out),
            "--no-plots"]
    for s in overrides:
        argv += ["--set", s]
    run = subprocess.run(argv, capture_output=True, text=True)
    path = out / "result.json"
    if path.exists():
        return run.returncode, json.loads(path.read_text())
    errors = [ln for ln in run.stderr.splitlines() if ln.startswith("error:")]
    return run.returncode, {"failure": errors[-1]} if errors else {}  # refused: why


def reason(result: dict[str, Any]) -> str:
    """Why a result is no success: its ``failure`` (the reason the solve found), else (an
    older file) that the log does not decide it, else its first plausibility problem, else
    its first warning that says so."""
    if result.get("failure"):
        return str(result["failure"])
    warnings = result.get("warnings", [])
    for w in warnings:
        if "does not decide" in w:
            return w
    pl = result.get("plausibility") or {}
    if pl.get("problems"):
        return str(pl["problems"][0])
    for w in warnings:
        if "implausible" in w or "not converge" in w:
            return w
    return ""


def run_case(problem_file: Path, shape: str, steps: int, physics: str,
             work: Path, overrides: list[str] | None = None) -> Case:
    """One case: the log written (once per shape and length), solved, summarised.
    ``overrides``: ``--set`` changes of the simulation (noise, seed)."""
    tag = "".join(f"_{o}" for o in overrides or []).replace("/", "-")
    folder = work / f"{shape}_{steps}{tag}"
    yaml_file, revs = write_log_problem(problem_file, steps, folder, overrides)
    code, r = solve_case(yaml_file, folder / physics, PHYSICS[physics])
    return Case(shape, steps, revs, physics, code, r.get("G_mm"), r.get("cost"),
                reason(r) if code in (2, 3) else "")


def markdown(cases: list[Case], command: str) -> str:
    """The G-against-length table of ``cases`` with the command in its header."""
    lines = ["# Short logs: G against the log's length, physics known and estimated", "",
             f"Command: `{command}`", "",
             "Each log: the shape's problem file simulated for the given steps, written as a "
             "contact log (with the true poses, used only for G) and solved as `data.log` "
             "with the file's estimator settings, through `tactile-nlp solve ... --no-plots`"
             " (exit code shown). *estimated*: the defaults on a log (c and mu_c estimated); "
             "*known*: `estimation.physics.c=known`, `mu_c=known`. Target: 3,000-10,000 "
             f"steps G <= {G_TARGET_MM} mm or exit 3; under one revolution G <= "
             f"{G_SHORT_TARGET_MM} mm or exit 3; never exit 0 above those.", "",
             "| shape | steps | revolutions | physics | exit | G mm | cost | verdict | reason "
             "(exit 2, 3) |", "|---|---:|---:|---|---:|---:|---:|---|---|"]
    for c in cases:
        g = "-" if c.G_mm is None else f"{c.G_mm:.3g}"
        f = "-" if c.cost is None else f"{c.cost:.4g}"
        lines.append(f"| {c.shape} | {c.steps} | {c.revolutions:.2f} | {c.physics} | "
                     f"{c.exit_code} | {g} | {f} | {c.verdict()} | {c.reason[:160]} |")
    missed = [c for c in cases if c.verdict() == "MISSED"]  # exit 0 only
    lines += ["", f"Missed (exit 0 above the target): {len(missed)} of "
              f"{sum(c.target_mm() is not None for c in cases)} cases with a target."]
    return "\n".join(lines) + "\n"
