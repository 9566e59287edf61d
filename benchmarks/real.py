"""Real pushes: the estimator on the MIT pushes, mode P from the first recorded pose.

For every push of the shared MIT subset (``<shared>/data/mit-push/h5``; shared = the env var
TACTILE_SHARED, else ``<repo>/../shared``, else ``/work/shared``):

1. import it as ``tactile-nlp import mit-push FILE --out DIR`` does (default settings: every
   probe sample, the first recorded pose as ``estimation.initial_guess.pose``, held) into
   ``--work`` (default ``out/real``, not the repository);
2. solve its ``problem.yaml`` in mode P (the outline known, the poses estimated) in each of
   the configurations of :data:`CONFIGS` (``--set`` overrides of the imported file; "as
   imported" is the file unchanged), and compare the poses at the knots with the Vicon
   poses: translation RMSE (mm) and rotation RMSE (deg), no alignment;
3. physics: per push the estimator's own c (``limit_surface: staged``), its mu_c (the grid
   value whose solve has the lowest final cost: what a free mu_c would find) and its
   probe radius (``probe_radius_search``); identified on half the pushes (within each shape,
   alternate files by name, as benchmarks/real_physics.py) as the medians of c / c(uniform
   pressure), mu_c and the radius offset, and tested on the other half with the dead
   reckoning of benchmarks/real_physics.py: the model's measured / predicted rotation with
   nominal and with identified physics;
4. blow-ups: mode PS (shape unknown) on every push, from the paper's guess (as before
   partial-log guesses: ``initial_guess.partial_logs: false``) and with the defaults (the
   partial-log guess and the size prior R), with what the plausibility checks say; with
   ``--rough``, also the rough physics-engine logs (problems/physics_rough_*.yaml).

Writes ``--out`` (default results/real.md). Usage: ``python benchmarks/real.py [--shared
DIR] [--work DIR] [--out FILE] [--rough] [--limit N] [--stride N]`` (``--limit``: the first N
pushes of each shape, for a quick look; ``--stride N``: every N-th push with contacts of the
sorted list, for a shared machine; the committed file says which it used). Units: mm, rad
(tables: degrees where named).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from tactile_nlp.bench.real_physics import Physics, replay, shared_dir, split  # noqa: E402
from tactile_nlp.config.problem import load_problem  # noqa: E402
from tactile_nlp.config.yaml_io import ProblemError  # noqa: E402
from tactile_nlp.data.mit_push import (  # noqa: E402
    NOMINAL_MU_C,
    ImportedPush,
    ImportOptions,
    import_push,
)
from tactile_nlp.estimate import pipeline  # noqa: E402
from tactile_nlp.estimate.data_checks import DataError  # noqa: E402
from tactile_nlp.output.import_files import write_import  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
MU_GRID = (0.1, 0.25, 0.4, 0.6, 0.9)  # mu_c values tried per push; the lowest cost wins
TARGET_MM, TARGET_DEG = 1.5, 1.0  # the target on every shape's median push
SCHEMA_MOTION = ["estimation.motion=hard", "estimation.limit_surface=shape",
                 "estimation.weights.G=0.5", "estimation.weights.L=10"]  # the schema's own


@dataclass(frozen=True)
class Config:
    """A configuration: a label and the ``--set`` overrides of the imported problem file."""

    label: str
    overrides: tuple[str, ...] = ()
    mu_grid: bool = False  # solve once per MU_GRID value, keep the lowest final cost


CONFIGS = (
    Config("hard, nominal physics (the schema's defaults)", tuple(SCHEMA_MOTION)),
    Config("hard, c estimated", (*SCHEMA_MOTION[:1], "estimation.limit_surface=staged",
                                 *SCHEMA_MOTION[2:])),
    Config("as imported: soft, G 10, L 1000, c estimated"),
    Config("as imported, mu_c estimated (grid, lowest cost)", mu_grid=True),
    Config("as imported, probe radius searched", ("estimation.probe_radius_search.enabled=true",)),
)
DEFAULT = 2  # the configuration the importer writes


@dataclass
class Run:
    """One solve of one push."""

    translation_mm: float
    rotation_deg: float
    success: bool
    c_ratio: float  # estimated c / c of the outline under uniform pressure
    mu_c: float
    radius_offset_mm: float  # estimator radius minus the nominal 4.745 mm
    seconds: float


@dataclass
class Push:
    """One push: its import and its runs by configuration."""

    imp: ImportedPush
    folder: Path
    runs: dict[int, Run] = field(default_factory=dict)
    ps: dict[str, dict] = field(default_factory=dict)  # mode PS: 'paper' and 'default'
    ps_refused: str = ""  # why mode PS refused the push's problem (a non-convex outline)

    @property
    def shape(self) -> str:
        return self.imp.shape or "?"

    @property
    def name(self) -> str:
        return self.imp.source.stem.replace("motion_surface=abs_shape=", "")


def solve(folder: Path, overrides: list[str]) -> tuple[pipeline.Estimate, float]:
    problem = load_problem(folder / "problem.yaml", overrides)
    log, truth, _ = pipeline.load_data(problem)
    t0 = time.perf_counter()
    est = pipeline.estimate(problem, log, truth)
    return est, time.perf_counter() - t0


def run_config(push: Push, cfg: Config) -> Run:
    """The push solved in one configuration (the lowest-cost mu_c of the grid if asked)."""
    grid = [f"estimation.friction_mu_c={mu}" for mu in MU_GRID] if cfg.mu_grid else [None]
    best, best_mu, total = None, NOMINAL_MU_C, 0.0
    for mu, extra in zip(MU_GRID if cfg.mu_grid else [NOMINAL_MU_C], grid):
        est, s = solve(push.folder, [*cfg.overrides, *([extra] if extra else [])])
        total += s
        if best is None or est.solve.f < best.solve.f:
            best, best_mu = est, mu
    m = best.metrics
    radius = best.probe_radius if best.probe_radius is not None else best_radius(push)
    return Run(m["translation_rmse_mm"], m["rotation_rmse_deg"], bool(best.solve.success),
               best.c / m["c_true_uniform_mm"], best_mu,
               radius - push.imp.options.detection.probe_radius_mm, total)


def best_radius(push: Push) -> float:
    return push.imp.effective_radius_mm


def run_ps(push: Push) -> None:
    """Mode PS from the paper's guess and with the defaults: what the checks say."""
    for key, extra in (("paper", ["estimation.initial_guess.partial_logs=false"]),
                       ("default", [])):
        try:
            est, s = solve(push.folder, ["estimation.mode=PS", *extra])
        except (ProblemError, DataError) as e:  # mode PS refuses it (exit 2): a non-convex
            # outline, or normals that cover one face only (no closed outline to estimate)
            push.ps_refused = str(e).split(": ", 2)[-1]
            push.ps = {}
            return
        pl = est.plausibility
        push.ps[key] = {
            "status": est.solve.status, "success": bool(est.solve.success), "s": s,
            "shape_mm": None if pl is None else pl.shape_extent_mm,
            "coverage": None if pl is None else pl.coverage,
            "problem": "" if pl is None or pl.ok else pl.problems[0],
            "G_mm": est.metrics.get("G_mm"),
        }


# --------------------------------------------------------------------------------------------
# Tables
# --------------------------------------------------------------------------------------------


def _q(values: list[float], fmt: str = "{:.2f}") -> str:
    """median (quartiles) of values, or '-'."""
    v = np.asarray([x for x in values if x is not None and np.isfinite(x)], dtype=float)
    if v.size == 0:
        return "-"
    q1, q2, q3 = np.percentile(v, [25, 50, 75])
    return f"{fmt.format(q2)} ({fmt.format(q1)}-{fmt.format(q3)})"


def _shapes(pushes: list[Push]) -> list[str]:
    return sorted({p.shape for p in pushes})


def error_table(pushes: list[Push], subset: list[int] | None = None) -> list[str]:
    """Per shape and configuration: translation and rotation RMSE, median (quartiles), the
    target met on the median push, solves that succeeded."""
    idx = range(len(pushes)) if subset is None else subset
    lines = ["| shape | configuration | pushes | translation RMSE (mm) | rotation RMSE (deg) "
             "| target met | success |", "|---|---|---:|---|---|---|---:|"]
    for shape in [*_shapes(pushes), "all"]:
        ps = [pushes[i] for i in idx if shape in ("all", pushes[i].shape)]
        for j, cfg in enumerate(CONFIGS):
            runs = [p.runs[j] for p in ps if j in p.runs]
            if not runs:
                continue
            tr = float(np.median([r.translation_mm for r in runs]))
            rot = float(np.median([r.rotation_deg for r in runs]))
            met = "yes" if tr <= TARGET_MM and rot <= TARGET_DEG else "no"
            lines.append(f"| {shape} | {cfg.label} | {len(runs)} "
                         f"| {_q([r.translation_mm for r in runs])} "
                         f"| {_q([r.rotation_deg for r in runs])} | {met} "
                         f"| {sum(r.success for r in runs)} / {len(runs)} |")
    return lines


def physics_table(pushes: list[Push]) -> list[str]:
    """Per shape: the estimator's c / c(uniform), mu_c and radius offset per push."""
    jc, jr = 3, 4
    lines = ["| shape | pushes | c / c(uniform), c estimated (as imported, mu_c grid) "
             "| mu_c (grid, lowest cost) | probe radius offset (mm), searched "
             "| offset measured by the importer (mm) |", "|---|---:|---|---|---|---|"]
    for shape in [*_shapes(pushes), "all"]:
        ps = [p for p in pushes if shape in ("all", p.shape) and jc in p.runs]
        lines.append(
            f"| {shape} | {len(ps)} | {_q([p.runs[jc].c_ratio for p in ps])} "
            f"| {_q([p.runs[jc].mu_c for p in ps])} "
            f"| {_q([p.runs[jr].radius_offset_mm for p in ps if jr in p.runs])} "
            f"| {_q([p.imp.detection.offset_mm for p in ps])} |")
    return lines


def identified(pushes: list[Push], train: list[int]) -> tuple[float, float, float]:
    """(c scale, mu_c, radius offset): medians of the estimates over the training pushes."""
    tr = [pushes[i] for i in train if 3 in pushes[i].runs and 4 in pushes[i].runs]
    return (float(np.median([p.runs[3].c_ratio for p in tr])),
            float(np.median([p.runs[3].mu_c for p in tr])),
            float(np.median([p.runs[4].radius_offset_mm for p in tr])))


def rotation_table(pushes: list[Push], physics: tuple[float, float, float],
                   test: list[int]) -> list[str]:
    """Per shape, test half: the model's measured / predicted rotation (dead reckoning, see
    benchmarks/real_physics.py) with nominal and with the identified physics."""
    s, mu, off = physics
    both = Physics(np.array([1.0, s]), np.array([NOMINAL_MU_C, mu]), np.array([np.nan, off]))
    rows: dict[str, list[tuple[float, float, float, float]]] = {}
    for i in test:
        p = pushes[i]
        pred, meas = replay(p.imp, both)
        a = int(np.flatnonzero(p.imp.detection.in_contact)[0])
        turned = meas[2] - p.imp.poses[a, 2]
        if abs(math.degrees(turned)) < 2.0:
            continue
        predicted = pred[:, 2] - p.imp.poses[a, 2]
        err = np.degrees(np.abs(pred[:, 2] - meas[2]))
        rows.setdefault(p.shape, []).append((turned / predicted[0], turned / predicted[1],
                                             err[0], err[1]))
    lines = ["| shape | test pushes that turn >= 2 deg | measured / predicted rotation, "
             "nominal | same, identified | final rotation error (deg), nominal | same, "
             "identified |", "|---|---:|---|---|---|---|"]
    for shape in [*sorted(rows), "all"]:
        r = [x for k, v in rows.items() if shape in ("all", k) for x in v]
        lines.append(f"| {shape} | {len(r)} | {_q([x[0] for x in r])} | {_q([x[1] for x in r])} "
                     f"| {_q([x[2] for x in r], '{:.1f}')} | {_q([x[3] for x in r], '{:.1f}')} |")
    return lines


def ps_table(pushes: list[Push]) -> list[str]:
    """Mode PS on every push: from the paper's guess and with the defaults."""
    lines = ["| shape | guess | pushes | exit 0 (success) | exit 3 | of which implausible "
             "| shape extent (mm), median (max) | coverage of the outline |",
             "|---|---|---:|---:|---:|---:|---|---|"]
    for shape in [*_shapes([p for p in pushes if p.ps]), "all"]:
        ps = [p for p in pushes if shape in ("all", p.shape) and p.ps]
        for key, label in (("paper", "paper's (a revolution assumed)"),
                           ("default", "partial-log + size prior (default)")):
            r = [p.ps[key] for p in ps]
            ext = [x["shape_mm"] for x in r if x["shape_mm"] is not None]
            lines.append(
                f"| {shape} | {label} | {len(r)} | {sum(x['success'] for x in r)} "
                f"| {sum(not x['success'] for x in r)} | {sum(bool(x['problem']) for x in r)} "
                f"| {np.median(ext):.4g} ({max(ext):.4g}) "
                f"| {_q([x['coverage'] for x in r])} |")
    return lines


def refused_lines(pushes: list[Push]) -> list[str]:
    """The shapes mode PS refused (non-convex outlines), one line, if any."""
    refused = sorted({p.shape for p in pushes if p.ps_refused})
    if not refused:
        return []
    n = sum(bool(p.ps_refused) for p in pushes)
    why = sorted({p.ps_refused.split(":")[0][:60] for p in pushes if p.ps_refused})
    return [f"Not in the table: {n} pushes of {', '.join(refused)}, which mode PS refuses "
            "(exit 2) before solving: a non-convex outline (the estimated shape is convex; "
            "mode P takes it) or normals covering one face only (no closed outline to "
            f"estimate). Reasons: {'; '.join(why)}.", ""]


def ps_examples(pushes: list[Push], n: int = 5) -> list[str]:
    """The largest shapes from the paper's guess, what the checks said and the default."""
    ps = sorted((p for p in pushes if p.ps), key=lambda p: -(p.ps["paper"]["shape_mm"] or 0))
    lines = ["| push | paper's guess: status, exit, shape (mm), the first problem found "
             "| defaults: status, exit, shape (mm), coverage |", "|---|---|---|"]
    for p in ps[:n]:
        a, b = p.ps["paper"], p.ps["default"]
        lines.append(f"| {p.name} | {a['status']}, exit {0 if a['success'] else 3}, "
                     f"{a['shape_mm']:.4g}; {a['problem'] or '-'} | {b['status']}, exit "
                     f"{0 if b['success'] else 3}, {b['shape_mm']:.4g}, "
                     f"{100 * (b['coverage'] or 0):.0f} % |")
    return lines


def rough_table() -> list[str]:
    """The rough physics-engine logs with the defaults: status, exit code, what was wrong."""
    lines = ["| log | status | exit | G (mm) | intervals with a motion term | the first problem "
             "found (none: plausible) | s |", "|---|---|---:|---:|---|---|---:|"]
    for path in sorted((ROOT / "problems").glob("physics_rough_*.yaml")):
        problem = load_problem(path)
        log, truth, _ = pipeline.load_data(problem)
        t0 = time.perf_counter()
        est = pipeline.estimate(problem, log, truth)
        pl = est.plausibility
        print(f"  {path.name}: {est.solve.status}", file=sys.stderr, flush=True)
        g = est.metrics.get("G_mm")
        lines.append(f"| {path.stem} | {est.solve.status} | {0 if est.solve.success else 3} "
                     f"| {g:.4g} | {pl.motion_intervals} of {pl.intervals} "
                     f"| {pl.problems[0] if pl.problems else '-'} "
                     f"| {time.perf_counter() - t0:.0f} |")
    return lines


# --------------------------------------------------------------------------------------------
# The report
# --------------------------------------------------------------------------------------------


def report(pushes: list[Push], rough: list[str] | None, command: str, seconds: float,
           stride: int = 1) -> str:
    train, test = split_pushes(pushes)
    phys = identified(pushes, train)
    targets = [line for line in error_table(pushes)[2:]
               if "| as imported: " in line and not line.startswith("| all |")]
    met = [t.split("|")[1].strip() for t in targets if "| yes |" in t]
    text = [
        "# Real pushes: the estimator on the MIT pushes, mode P from the first recorded pose",
        "",
        "**These figures use contacts from the Vicon pose** (the import's study setting "
        "`--contacts vicon`, which uses the truth). The truth-free import (contacts from the "
        "force and the probe, the default) with a calibrated physics profile is in "
        "results/real_truthfree.md and results/real_truthfree_probe_shift.md; what the data "
        "allow at all, in results/real_oracle.md; the probe-contact data at the Vicon poses, in "
        "results/real_contact.md; what the force stream gives, in results/force_stream.md.",
        "",
        f"Command: `{command}` ({seconds / 60:.0f} min). Data: {len(pushes)} pushes"
        + (f" (every {stride}-th of those with contacts, `--stride {stride}`: the CPU a shared "
           "machine leaves)" if stride > 1 else "") + " of the shared "
        "MIT subset imported with the defaults of `tactile-nlp import mit-push` (README, "
        "*Importing MIT pushes*) but `--contacts vicon`. Exit: 3 where the solve failed or a "
        "plausibility check refused it (the force check, `estimation.force_check_deg`, "
        "included). Method: the docstring of benchmarks/real.py. Errors: the "
        "estimated poses at the knots against the Vicon poses, RMSE over the knots, no "
        "alignment; medians (quartiles) over pushes. Target: translation RMSE <= "
        f"{TARGET_MM} mm and rotation RMSE <= {TARGET_DEG} deg on every shape's median push.",
        "",
        f"- As imported (soft motion, G 10, L 1000, c estimated), the target is met on "
        f"{len(met)} of {len(targets)} shapes ({', '.join(met) if met else 'none'}).",
        f"- Identified on {len(train)} pushes (medians of the estimator's own estimates): c = "
        f"{phys[0]:.2f} x c(uniform pressure), mu_c = {phys[1]:.2f}, probe radius offset "
        f"{phys[2]:+.2f} mm; the model's rotation ratio on the other {len(test)} pushes in "
        "the table *Physics*.",
        "- The importer's configuration was chosen among those below on these same pushes "
        "(optimistic); the table *Held out* gives the figures on the half not used to choose.",
        "",
        "## Pose errors by configuration",
        "",
        *error_table(pushes),
        "",
        "## Held out: the same on the test half",
        "",
        *error_table(pushes, test),
        "",
        "## Physics: what the estimator estimates",
        "",
        *physics_table(pushes),
        "",
        "The model's measured / predicted rotation on the test half, dead reckoning from the "
        f"first pose (nominal: c(uniform), mu_c {NOMINAL_MU_C}, the importer's effective "
        "radius; identified: the medians above from the training half):",
        "",
        *rotation_table(pushes, phys, test),
        "",
        "## Blow-ups: mode PS (shape unknown) on one-sided pushes",
        "",
        "Every push touches one side of the block. From the paper's guess (which assumes the "
        "contacts go once around) IPOPT can stop 'successfully' at a shape many times the "
        "block; the plausibility checks (tactile_nlp.estimate.plausibility) make such a "
        "solve exit 3 "
        "with what is wrong. The defaults guess from the contacts seen (a circle behind the "
        "first contact) and hold the unseen size with the prior R:",
        "",
        *ps_table(pushes),
        "",
        *refused_lines(pushes),
        "The largest shapes from the paper's guess:",
        "",
        *ps_examples(pushes),
        "",
    ]
    if rough is not None:
        text += ["## Blow-ups: the rough physics-engine logs (defaults)", "",
                 "Their time stamps jitter by up to 0.45 period, so today's contact-loss rule "
                 "(a jump of more than 1.5 x the median spacing) leaves most intervals "
                 "without a motion term and the poses free; the checks say so (exit 3) where "
                 "the previous version exited 0 at G ~ 1e5-1e6 mm:", "", *rough, ""]
    text += ["## Per push (as imported)", "", *per_push(pushes), ""]
    return "\n".join(text)


def split_pushes(pushes: list[Push]) -> tuple[list[int], list[int]]:
    """Within each shape, alternate pushes (sorted by name) into train and test halves."""
    names = [type("E", (), {"shape": p.shape, "name": p.name})() for p in pushes]
    return split(names)


def per_push(pushes: list[Push]) -> list[str]:
    lines = ["| push | rows in contact | translation RMSE (mm) | rotation RMSE (deg) | exit "
             "| mu_c (grid) | c / c(uniform) | s |", "|---|---:|---:|---:|---:|---:|---:|---:|"]
    for p in pushes:
        r, g = p.runs.get(DEFAULT), p.runs.get(3)
        if r is None:
            continue
        lines.append(f"| {p.name} | {int(p.imp.detection.in_contact.sum())} "
                     f"| {r.translation_mm:.2f} | {r.rotation_deg:.2f} "
                     f"| {0 if r.success else 3} | {'-' if g is None else f'{g.mu_c:.2f}'} "
                     f"| {r.c_ratio:.2f} | {r.seconds:.1f} |")
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--shared", type=Path, default=None, help="shared folder (see doc)")
    parser.add_argument("--work", type=Path, default=ROOT / "out" / "real")
    parser.add_argument("--out", type=Path, default=ROOT / "results" / "real.md")
    parser.add_argument("--rough", action="store_true", help="also the rough engine logs")
    parser.add_argument("--limit", type=int, default=None, help="first N pushes per shape")
    parser.add_argument("--stride", type=int, default=1,
                        help="every n-th push of the sorted list with contacts (CPU)")
    args = parser.parse_args(argv)
    h5_dir = (args.shared or shared_dir()) / "data" / "mit-push" / "h5"
    if not h5_dir.is_dir():
        print(f"error: {h5_dir}: no such folder (set TACTILE_SHARED or --shared)",
              file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    pushes: list[Push] = []
    seen: dict[str, int] = {}
    kept = 0  # pushes with contacts so far (the stride counts these)
    for path in sorted(h5_dir.glob("*.h5")):
        # results/real.md: contacts from the Vicon pose (the study setting that uses the truth;
        # the truth-free study is benchmarks/real_truthfree.py)
        imp = import_push(path, options=ImportOptions(contacts="vicon"))
        shape = imp.shape or "?"
        if imp.detection.in_contact.sum() < 2 or (args.limit and seen.get(shape, 0) >= args.limit):
            continue
        kept += 1
        if (kept - 1) % max(args.stride, 1):
            continue
        seen[shape] = seen.get(shape, 0) + 1
        folder = args.work / path.stem
        write_import(imp, folder)
        pushes.append(Push(imp, folder))
    refused: list[str] = []
    for n, push in enumerate(list(pushes)):
        try:
            for j, cfg in enumerate(CONFIGS):
                push.runs[j] = run_config(push, cfg)
        except (DataError, ProblemError, pipeline.PipelineError) as e:  # exit 2 in the CLI
            refused.append(f"- {push.name}: {str(e).split(': ', 1)[-1]}")
            pushes.remove(push)
            print(f"[{n + 1}] {push.name}: refused: {e}", file=sys.stderr, flush=True)
            continue
        run_ps(push)
        r = push.runs[DEFAULT]
        print(f"[{n + 1}] {push.name}: {r.translation_mm:.2f} mm, "
              f"{r.rotation_deg:.2f} deg", file=sys.stderr, flush=True)
    rough = rough_table() if args.rough else None
    command = "python benchmarks/real.py" + "".join(f" {a}" for a in (argv or []))
    text = report(pushes, rough, command, time.perf_counter() - t0, args.stride)
    if refused:
        text += ("\n## Pushes the estimator refused (exit 2 in the CLI)\n\n"
                 + "\n".join(refused) + "\n")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text, encoding="utf-8")
    print(args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
