"""Can a log tell which kind of rig it comes from (so which model-error level to apply)?
Truth-free features of each log, as the estimator reads it: a force stream, the clock's
regularity, the contact's dropouts, the contact points' jitter.

The kinds: the simulator (problems/square.yaml, noiseless and with 0.5-2 mm contact noise),
the clean and the rough engine logs (problems/physics*.yaml, and with --engine-dir those
benchmarks/physics_logs.py and physics_rough.py wrote there), the real MIT pushes (the
imports in --pushes, every --stride-th). Features per log: ``force`` (a force column with
values), ``clock cv`` (sd / median of the time steps), ``dropouts`` (contact on/off changes
per 1,000 rows), ``jitter`` (median |second difference| of the contact points over their
median step: the probe-noise check's measure applied to the contacts), and the rule's kind:
force: real; else clock cv > 0.05 or dropouts > 1: rough engine; else clean engine or
simulator (the rule cannot tell these two apart when both are noiseless).

Usage: ``python benchmarks/level_kind.py [--engine-dir out/more] [--pushes
out/uncertainty_robust] [--stride 8] [--out results/level_kind.md]``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def features(problem_path: Path, overrides: list[str]) -> dict[str, float | bool]:
    """The log's truth-free features (see the module's text)."""
    from tactile_nlp.config.problem import load_problem
    from tactile_nlp.estimate.pipeline import load_data

    log, _, _ = load_data(load_problem(problem_path, overrides))
    t = np.asarray(log.t, dtype=float)
    dt = np.diff(t)
    ic = np.asarray(log.in_contact, dtype=bool)
    force = getattr(log, "force", None)
    has_force = force is not None and bool(np.any(np.isfinite(np.asarray(force, float))
                                                  & (np.asarray(force, float) != 0)))
    c = np.asarray(log.contact, dtype=float)[ic]
    step = np.linalg.norm(np.diff(c, axis=0), axis=1)
    second = np.linalg.norm(c[2:] - 2 * c[1:-1] + c[:-2], axis=1)
    med = float(np.median(step[step > 0])) if np.any(step > 0) else float("nan")
    return {"force": has_force,
            "clock_cv": float(np.std(dt) / np.median(dt)) if len(dt) else float("nan"),
            "dropouts": 1000.0 * float(np.sum(ic[1:] != ic[:-1])) / max(len(ic), 1),
            "jitter": float(np.median(second)) / med if len(second) and med > 0 else 0.0,
            "rows": len(t)}


def kind_of(f: dict) -> str:
    """The rule's kind (see the module's text)."""
    if f["force"]:
        return "real"
    if f["clock_cv"] > 0.05 or f["dropouts"] > 1.0:
        return "rough engine"
    return "clean engine or simulator"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--engine-dir", type=Path, default=None)
    ap.add_argument("--pushes", type=Path, default=ROOT / "out" / "uncertainty_robust")
    ap.add_argument("--stride", type=int, default=8)
    ap.add_argument("--out", type=Path, default=ROOT / "results" / "level_kind.md")
    a = ap.parse_args(argv)
    sq = ROOT / "problems" / "square.yaml"
    cases = [("simulator", "square (default job)", sq, [])]
    cases += [("simulator", f"square, contact noise {c} mm", sq,
               [f"data.simulate.noise.contact_mm={c}", "data.simulate.seed=0"])
              for c in (0.5, 1.0, 2.0)]
    engine = sorted((ROOT / "problems").glob("physics_*.yaml"))
    if a.engine_dir:
        engine += sorted(a.engine_dir.glob("physics_*.yaml"))
    cases += [("rough engine" if "rough" in p.stem else "clean engine", p.stem, p, [])
              for p in engine]
    pushes = sorted(a.pushes.glob("*/problem.yaml"))[::a.stride]
    cases += [("real", p.parent.name.split("shape=")[-1], p, []) for p in pushes]
    lines = ["# Which kind of rig a log comes from, from the log alone", "",
             "Command: `python benchmarks/level_kind.py"
             + (f" --engine-dir {a.engine_dir}" if a.engine_dir else "")
             + f" --stride {a.stride}` (the real pushes: the imports that "
             "benchmarks/uncertainty_collect.py and uncertainty_level_config.py make into "
             "out/uncertainty_robust).", "",
             __doc__.split("\n\n", 1)[1].split("Usage:")[0].strip(), "",
             "| kind | log | rows | force | clock cv | dropouts /1000 rows | jitter | "
             "the rule says |", "|---|---|---:|---|---:|---:|---:|---|"]
    right = vague = wrong = 0
    for kind, name, path, over in cases:
        f = features(path, over)
        said = kind_of(f)
        right += said == kind
        vague += said != kind and kind in said
        wrong += kind not in said
        lines.append(f"| {kind} | {name} | {f['rows']} | {'yes' if f['force'] else 'no'} | "
                     f"{f['clock_cv']:.3f} | {f['dropouts']:.1f} | {f['jitter']:.3f} | "
                     f"{said} |")
        print(lines[-1], flush=True)
    lines += ["", f"Of {right + vague + wrong} logs the rule names the kind of {right}, leaves "
              f"{vague} between two kinds (one of them the log's) and is wrong on {wrong}."]
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text("\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
