"""Plain against robust covariance where the model is wrong: pooled coverage and reliability
diagrams on every kind of data the project has.

Data sets (each solve once with the defaults, then two covariances of the same solution:
``plain``, white noise of the residuals' size, and ``robust``, the default: with hard
motion the block sandwich and the motion model's error estimated from the residuals, with
soft motion the residuals' long-run variance; with --bootstrap B, on the default job and
the engine logs, a third: the spread of B re-solves of a moving-block bootstrap over the
knots, ``tactile_nlp.estimate.bootstrap``, blocks as long as the robust covariance's):

- *simulated*: problems/square.yaml with contact noise 0.5, 1 and 2 mm, --seeds seeds each;
- *default job*: problems/square.yaml as it is (noiseless: the discretised model's mismatch
  with the simulator is the only error);
- *engine clean* / *engine rough*: problems/physics_<shape>.yaml and
  problems/physics_rough_<shape>.yaml (MuJoCo logs; true_* columns the engine's pose);
- *real pushes*: the shared MIT pushes imported as ``tactile-nlp import mit-push`` does
  (mode P, soft motion, the first Vicon pose held), the first --pushes of each shape
  (CPU is scarce; pushes the truth-free import refuses, a frozen force stream, are left
  out and listed); the Vicon as truth. Also reported in two halves, alternate pushes:
  half B was held out while the soft-motion estimator was chosen. The Vicon's own error
  (about 0.5 mm / 0.5 deg) is folded in quadrature: z = error / sqrt(std^2 + vicon^2), the
  error of a difference of two independent estimates.

Quantities: x, y, theta at every knot whose std is not zero (a held first pose has none),
each control point's offset along the outline normal (edge and corner points apart, as in
results/uncertainty.md). Coverage: the fraction of |z| below 2 pooled over knots and solves
of a data set; k95 the factor the stds would need for 95.4 %. Reliability diagram: for
claimed levels 5-99 %, the observed fraction inside the two-sided Gaussian interval.

Usage: ``python benchmarks/uncertainty_robust.py [--seeds 5] [--pushes 2] [--jobs 2]
[--bootstrap 0] [--check] [--only SETS] [--out results/uncertainty_robust.md] [--figures
docs/figures]``.
"""

from __future__ import annotations

import argparse
import os
import pickle
import sys
import time
import warnings
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from uncertainty import z_scores  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
VICON_MM, VICON_RAD = 0.5, float(np.deg2rad(0.5))
POSE_Q = ("x", "y", "theta")
QUANTITIES = ("x", "y", "theta", "edge point", "corner point")
SKIPPED: list[str] = []  # pushes the truth-free import refuses (their reason)
DEFAULT_OUT = ROOT / "results" / "uncertainty_robust.md"
LEVELS = np.r_[0.05, np.arange(0.1, 0.91, 0.1), 0.95, 0.99]
# the covariances compared on each solution: plain, robust (the block sandwich and the
# motion model's error) and outline (robust with the error by outline stretch)
METHODS = ("plain", "robust", "outline")


def _z_real(res, truth, post) -> dict[str, np.ndarray]:
    """|error| / sqrt(std^2 + vicon^2) of the poses (mode P: no shape)."""
    tp = truth.poses[res.knots]
    err = res.poses - tp
    var = np.diagonal(post.pose_cov(), axis1=1, axis2=2)
    out = {}
    for i, q in enumerate(POSE_Q):
        keep = var[:, i] > 0
        v = var[keep, i] + (VICON_RAD if i == 2 else VICON_MM) ** 2
        out[q] = np.abs(err[keep, i]) / np.sqrt(v)
    return out


class _BootstrapPosterior:
    """The bootstrap's spread in the shape of a posterior (what z_scores reads)."""

    def __init__(self, bt, lin, n_points: int) -> None:  # noqa: ANN001
        self.var = bt.pose_var(lin.poses)
        self.shape = bt.shape_cov(n_points)

    def pose_cov(self) -> np.ndarray:
        T = len(self.var)
        out = np.zeros((T, 3, 3))
        out[:, range(3), range(3)] = self.var
        return out

    def shape_cov(self) -> np.ndarray:
        return self.shape


PHASE_BINS = 36  # the outline's stretches: 10-degree bins of the contact's object-frame angle


def revisit_parts(res, log, err: np.ndarray) -> np.ndarray:
    """(T, 3) the part of each knot's pose error that repeats at every visit of the same
    outline stretch (:func:`tactile_nlp.bench.revisits.repeated_part`; the stretches from
    the estimate, truth-free; the error itself is the truth's)."""
    from tactile_nlp.bench.revisits import contact_angles, repeated_part

    ang = contact_angles(log.contact[np.asarray(res.knots)], res.poses)
    return repeated_part(ang, err, PHASE_BINS)


def _z_revisit(res, log, truth, post, real: bool) -> dict[str, np.ndarray]:
    """|error - its repeated part| / std of x, y, theta: the bands against what varies
    between visits (:func:`revisit_parts`); the repeated part's rms in units of the rms std
    under "<q> repeated/std"."""
    from tactile_nlp.posterior import uncertainty as U

    tp = truth.poses[res.knots]
    if not real:
        tp = U.truth_in_gauge(tp, res.poses)
    err = res.poses - tp
    rep = revisit_parts(res, log, err)
    var = np.diagonal(post.pose_cov(), axis1=1, axis2=2)
    out = {}
    for i, q in enumerate(POSE_Q):
        keep = var[:, i] > 0
        v = var[keep, i] + (((VICON_RAD if i == 2 else VICON_MM) ** 2) if real else 0.0)
        out[q] = np.abs(err[keep, i] - rep[keep, i]) / np.sqrt(v)
        out[q + " repeated/std"] = np.array([np.sqrt(np.mean(rep[keep, i] ** 2) / np.mean(v))])
    return out


def solve_case(job: tuple) -> dict:
    """One solve, its plain and robust covariance (and a moving-block bootstrap where asked):
    z-scores, times."""
    from tactile_nlp.config.problem import load_problem
    from tactile_nlp.estimate.bootstrap import moving_block_bootstrap
    from tactile_nlp.estimate.pipeline import estimate, load_data
    from tactile_nlp.posterior import uncertainty as U

    kind, path, overrides, replicates, check = (*job, False)[:5]
    problem = load_problem(path, overrides + ["estimation.uncertainty.enabled=false"])
    log, truth, _ = load_data(problem)
    t0 = time.perf_counter()
    res = estimate(problem, log, truth)
    out = {"solve_s": time.perf_counter() - t0, "success": bool(res.solve.success)}
    for method in METHODS:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                post = U.posterior(res.nlp, res.solve.x, res.p, res.lbx, res.ubx, None,
                                   "plain" if method == "plain" else "robust",
                                   outline=method == "outline")
            except ValueError as e:
                out[method] = {"error": str(e)}
                continue
        if kind == "real pushes":
            z = _z_real(res, truth, post)
        else:
            z = z_scores(res, truth, post)[0]
            z = {k: v[np.isfinite(v)] for k, v in z.items()}
        out[method + " revisit"] = _z_revisit(res, log, truth, post, kind == "real pushes")
        oe = post.outline_error
        out[method] = {"z": z, "block": post.block_knots,
                       "motion_pct": 100 * post.noise.motion_frac, "time_s": post.time_s,
                       "outline_pct": None if oe is None else (100 * oe).tolist()}
        if method == "robust":
            lin = post.linearization
    if check and "z" in out.get("robust", {}):
        from tactile_nlp.estimate.calibration_check import calibration_check

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            t0 = time.perf_counter()
            try:
                cc = calibration_check(load_problem(path, overrides), log)
                out["check"] = {"k95": cc.k95, "n": len(cc.z),
                                "time_s": time.perf_counter() - t0}
            except ValueError as e:
                out["check"] = {"error": str(e)}
    if replicates and "z" in out.get("robust", {}):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            t0 = time.perf_counter()
            bt = moving_block_bootstrap(res, problem.estimation.solver, replicates,
                                        block=out["robust"]["block"])
        z = z_scores(res, truth, _BootstrapPosterior(bt, lin, res.nlp.layout.n_points))[0]
        out["bootstrap"] = {"z": {k: v[np.isfinite(v)] for k, v in z.items()},
                            "block": bt.block, "motion_pct": 0.0,
                            "time_s": time.perf_counter() - t0, "failed": bt.failed,
                            "replicates": len(bt.replicates)}
    return out


def jobs_of(a: argparse.Namespace) -> list[tuple[str, str, list[str]]]:
    """(data set, problem file, overrides) of every solve."""
    sq = str(ROOT / "problems" / "square.yaml")
    B = a.bootstrap
    jobs = [("simulated", sq, [f"data.simulate.noise.contact_mm={c}",
                               f"data.simulate.seed={s}"], 0)
            for c in (0.5, 1.0, 2.0) for s in range(a.seeds)]
    jobs.append(("default job", sq, [], B, a.check))
    for p in sorted((ROOT / "problems").glob("physics_*.yaml")):
        jobs.append(("engine rough" if "rough" in p.stem else "engine clean", str(p), [], B,
                     a.check))
    if a.pushes:
        jobs += [("real pushes", str(p), [], 0) for p in import_pushes(a)]
    if a.only:
        jobs = [j for j in jobs if j[0] in a.only.split(",") or Path(j[1]).stem in a.only]
    return jobs


def import_pushes(a: argparse.Namespace) -> list[Path]:
    """The first --pushes pushes of each shape, imported with the defaults into --work."""
    from tactile_nlp.bench.real_physics import shared_dir
    from tactile_nlp.data.mit_push import MitPushError, import_push
    from tactile_nlp.output.import_files import write_import

    h5 = sorted((shared_dir() / "data" / "mit-push" / "h5").glob("*.h5"))
    by_shape: dict[str, list[Path]] = {}
    for f in h5:
        by_shape.setdefault(f.name.split("shape=")[1].split("_")[0], []).append(f)
    out = []
    for files in by_shape.values():
        for f in files[:a.pushes]:
            folder = a.work / f.stem
            if not (folder / "problem.yaml").exists():
                try:
                    write_import(import_push(f), folder)
                except MitPushError as e:  # e.g. a frozen force stream: no truth-free import
                    SKIPPED.append(f"{f.name}: {str(e).split(': ', 2)[-1].split(': ')[0]}")
                    continue
            out.append(folder / "problem.yaml")
    return out


def pooled(runs: list[dict], method: str) -> dict[str, np.ndarray]:
    z = {}
    for r in runs:
        for q, v in r.get(method, {}).get("z", {}).items():
            z.setdefault(q, []).append(v)
    return {q: np.concatenate(v) for q, v in z.items() if sum(map(len, v))}


def reliability(z: np.ndarray) -> np.ndarray:
    """Observed coverage of the two-sided Gaussian intervals at LEVELS."""
    from scipy.stats import norm

    return np.array([np.mean(z < norm.ppf(0.5 + p / 2)) for p in LEVELS])


def figure(name: str, by_method: dict[str, dict[str, np.ndarray]], out: Path,
           stem: str = "reliability", legend: str = "upper left",
           title_size: float | None = None) -> Path:
    """Reliability diagram of one data set: claimed level against observed coverage, one
    panel a method (``out/STEM_NAME.png``; benchmarks/uncertainty_calibrated.py too)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    methods = list(by_method)
    fig, axes = plt.subplots(1, len(methods), figsize=(4.5 * len(methods), 4.2), sharey=True)
    for ax, method in zip(np.atleast_1d(axes), methods):
        ax.plot([0, 1], [0, 1], "k:", lw=1, label="calibrated")
        ax.axhspan(0.80, 0.98, xmin=0.9, xmax=1.0, color="g", alpha=0.15,
                   label="target at 2 sd: 80-98 %")
        for q, z in by_method[method].items():
            ax.plot(LEVELS, reliability(z), "o-", ms=3, label=f"{q} ({len(z)})")
        ax.set_title(f"{name}: {method}", **({} if title_size is None else
                                               {"fontsize": title_size}))
        ax.set_xlabel("claimed level")
        ax.set_xlim(0, 1)
        ax.set_ylim(0, 1.02)
        ax.grid(alpha=0.3)
    axes = np.atleast_1d(axes)
    axes[0].set_ylabel("observed coverage")
    axes[-1].legend(fontsize=7, loc=legend)
    fig.tight_layout()
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"{stem}_{name.replace(' ', '_')}.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _cell(z: np.ndarray | None) -> str:
    if z is None or not len(z):
        return "-"
    return f"**{100 * np.mean(z < 2):.1f}** ({np.quantile(z, 0.9545) / 2:.2f})"


def report(a: argparse.Namespace, jobs: list, results: list, wall: float) -> list[str]:
    kinds = list(dict.fromkeys(j[0] for j in jobs))
    by_kind = {k: [r for j, r in zip(jobs, results) if j[0] == k] for k in kinds}
    real = by_kind.get("real pushes", [])
    if real:  # two halves (alternate pushes): the second is held out (docs/uncertainty.md)
        by_kind["real pushes, half A"], by_kind["real pushes, half B (held out)"] = (
            real[0::2], real[1::2])
        kinds += ["real pushes, half A", "real pushes, half B (held out)"]
    lines = ["# Plain and robust covariance on data where the model is wrong", "",
             f"Command: `python benchmarks/uncertainty_robust.py --seeds {a.seeds} --pushes "
             f"{a.pushes} --jobs {a.jobs} --bootstrap {a.bootstrap}"
             f"{' --check' if a.check else ''}"
             f"{f' --only {chr(34)}{a.only}{chr(34)}' if a.only else ''}"
             f"{f' --out {os.path.relpath(a.out, ROOT)}' if a.out != DEFAULT_OUT else ''}"
             f"` ({wall / 60:.0f} min on a "
             f"shared {os.cpu_count()}-core machine). Every number below comes from it.", "",
             __doc__.split("\n\n", 1)[1].split("Usage:")[0].strip(), "",
             "Cells: **% within 2 sigma** (k95), pooled; target 80-98 %.", "",
             "| data set | solves | covariance | " + " | ".join(QUANTITIES)
             + " | block knots (median) | motion model error % (median) "
             "| outline error % x, y, theta (median) |",
             "|---|---:|---|" + "---:|" * (len(QUANTITIES) + 3)]
    figs = []
    for k in kinds:
        runs = by_kind[k]
        methods = [m for m in (*METHODS, "bootstrap")
                   if any("z" in r.get(m, {}) for r in runs)]
        pm = {m: pooled(runs, m) for m in methods}
        for m in methods:
            ok = [r[m] for r in runs if "z" in r.get(m, {})]
            blk = np.median([o["block"] for o in ok]) if ok else float("nan")
            mp = np.median([o["motion_pct"] for o in ok]) if ok else float("nan")
            oe = [o["outline_pct"] for o in ok if o.get("outline_pct") is not None]
            oc = ", ".join(f"{v:.2f}" for v in np.median(oe, axis=0)) if oe else "-"
            lines.append(f"| {k} | {len(ok)} | {m} | "
                         + " | ".join(_cell(pm[m].get(q)) for q in QUANTITIES)
                         + f" | {blk:.0f} | {mp:.2f} | {oc} |")
        if not k.startswith("real pushes,"):
            figs.append(figure(k, pm, a.figures))
    lines += ["", "What repeats at every visit of an outline stretch and what varies between "
              "visits (the pose error split by the contact's body-frame angle in "
              f"{PHASE_BINS} bins, from the estimate: `revisit_parts`): "
              "**% of the varying part within 2 sigma** (k95) and the repeated part's rms in "
              "units of the rms std (the bands' coverage of what a "
              "consistency check between visits could see, and the size of what it cannot).",
              "", "| data set | covariance | x varying | y varying | theta varying "
              "| x repeated / std | y repeated / std | theta repeated / std |",
              "|---|---|---:|---:|---:|---:|---:|---:|"]
    for k in kinds:
        runs = by_kind[k]
        for m in METHODS[1:]:
            zs = [r.get(m + " revisit") for r in runs if r.get(m + " revisit")]
            if not zs:
                continue
            cat = {q: np.concatenate([z[q] for z in zs]) for q in zs[0]}
            rep = [f"{np.median(cat[q + ' repeated/std']):.1f}" for q in POSE_Q]
            lines.append(f"| {k} | {m} | " + " | ".join(_cell(cat[q]) for q in POSE_Q)
                         + " | " + " | ".join(rep) + " |")
    per_log = [(j, r["robust revisit"]) for j, r in zip(jobs, results)
               if j[0] not in ("simulated", "real pushes") and r.get("robust revisit")]
    if per_log:
        lines += ["", "Per log (robust): % of the whole error / of the varying part within 2 "
                  "sigma, and the repeated part's rms / rms std.", "",
                  "| log | x whole / varying | y whole / varying | theta whole / varying "
                  "| x, y, theta repeated / std |", "|---|---:|---:|---:|---:|"]
        for j, z in per_log:
            whole = next(r for jj, r in zip(jobs, results) if jj is j)["robust"]["z"]
            cells = [f"{100 * np.mean(whole[q] < 2):.0f} / {100 * np.mean(z[q] < 2):.0f}"
                     for q in POSE_Q]
            rep = ", ".join(f"{float(z[q + ' repeated/std'][0]):.1f}" for q in POSE_Q)
            lines.append(f"| {Path(j[1]).stem} | " + " | ".join(cells) + f" | {rep} |")
    checked = [(j, r) for j, r in zip(jobs, results) if "k95" in r.get("check", {})]
    if checked:
        lines += ["", "The truth-free self-check (`solve --calibration-check`: two overlapping "
                  "parts of the log solved apart, their outlines compared in units of their "
                  "robust bands) against the truth, per log: the check's k95 and the "
                  "truth's k95 of the robust bands (x, y, theta pooled; the shape's points "
                  "along the normal), the factors the bands would need.", "",
                  "| log | self-check k95 (points) | truth k95 poses | truth k95 shape | "
                  "check s |", "|---|---:|---:|---:|---:|"]
        for j, r in checked:
            z = r["robust"]["z"]
            zp = np.concatenate([z[q] for q in POSE_Q if q in z])
            zs = np.concatenate([z.get("edge point", []), z.get("corner point", [])])
            ks = f"{np.quantile(zs, 0.9545) / 2:.2f}" if len(zs) else "-"
            lines.append(f"| {Path(j[1]).stem} | {r['check']['k95']:.2f} ({r['check']['n']}) "
                         f"| {np.quantile(zp, 0.9545) / 2:.2f} | {ks} "
                         f"| {r['check']['time_s']:.0f} |")
    fails = sum(not r["success"] for r in results)
    errs = sum("error" in r.get("robust", {}) for r in results)
    lines += ["", f"Solves not converged (last iterate kept): {fails}; covariance not "
              f"computed: {errs}.", ""]
    bts = [r["bootstrap"] for r in results if "bootstrap" in r]
    if bts:
        lines += [f"Bootstrap: {len(bts)} logs, {sum(b['replicates'] for b in bts)} converged "
                  f"replicates, {sum(b['failed'] for b in bts)} not converged (left out); "
                  f"median {np.median([b['time_s'] for b in bts]):.0f} s a log.", ""]
    if SKIPPED:
        lines += [f"Pushes the truth-free import refuses ({len(SKIPPED)}, left out):", ""]
        lines += [f"- {s}" for s in SKIPPED] + [""]
    t = np.array([(r["robust"]["time_s"], r["solve_s"]) for r in results
                  if "z" in r.get("robust", {})])
    if len(t):
        lines += [f"Robust covariance time (first call in a worker included): median "
                  f"{np.median(t[:, 0]):.3f} s against a median solve of "
                  f"{np.median(t[:, 1]):.3f} s.", ""]
    t = np.array([(r["outline"]["time_s"], r["solve_s"]) for r in results
                  if "z" in r.get("outline", {}) and r["outline"]["outline_pct"] is not None])
    if len(t):
        lines += [f"Outline covariance time (hard motion, where it is estimated): median "
                  f"{np.median(t[:, 0]):.3f} s against a median solve of "
                  f"{np.median(t[:, 1]):.3f} s ({100 * np.median(t[:, 0] / t[:, 1]):.0f} % "
                  "of the solve, median of the ratios).", ""]
    lines += ["Figures: " + ", ".join(f"`{os.path.relpath(f, ROOT)}`" for f in figs), ""]
    return lines


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--pushes", type=int, default=2)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--bootstrap", type=int, default=0,
                    help="moving-block bootstrap replicates on the default job and engine logs")
    ap.add_argument("--check", action="store_true",
                    help="the truth-free self-check (--calibration-check) on the default job "
                         "and the engine logs, against the truth's k95")
    ap.add_argument("--work", type=Path, default=ROOT / "out" / "uncertainty_robust")
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT)
    ap.add_argument("--figures", type=Path, default=ROOT / "docs" / "figures")
    ap.add_argument("--only", default="", help="comma-separated data sets or problem stems")
    ap.add_argument("--cache", type=Path, default=None, help="pickle of the solves")
    a = ap.parse_args(argv)
    t0 = time.perf_counter()
    if a.cache is not None and a.cache.exists():
        jobs, results, wall, *skipped = pickle.loads(a.cache.read_bytes())
        if skipped:
            SKIPPED.extend(skipped[0])
        elif a.pushes:
            import_pushes(a)  # the refused pushes' reasons again
    else:
        jobs = jobs_of(a)
        with ProcessPoolExecutor(max_workers=a.jobs) as pool:
            results = list(pool.map(solve_case, jobs, chunksize=1))
        wall = time.perf_counter() - t0
        if a.cache is not None:
            a.cache.write_bytes(pickle.dumps((jobs, results, wall, SKIPPED)))
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text("\n".join(report(a, jobs, results, wall)) + "\n")
    print(a.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
