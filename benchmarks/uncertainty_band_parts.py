"""Which part of a pose band makes it too wide: the robust band of each solve split into its
parts, and the coverage each part gives.

With hard motion (the default job and its family of deterministic logs,
``benchmarks/uncertainty_default_job.py``'s LOGS) the robust pose covariance is a sum
(:func:`tactile_nlp.posterior.uncertainty.posterior`):

- *sandwich*: the block sandwich of the data's errors through the chain (with the
  contacts' and normals' white noise propagated through the motion model);
- *random walk*: the twist's process noise the residuals' excess over white noise sizes
  (``propagated_noise.motion_pct``);
- *drift*: the systematic motion error, each twist component off by a fitted fraction
  delta (``motion_drift_pct``): where the joint chi-square test of all three fires, the
  components each one's own test chooses (forward selection), refitted alone, each with
  variance delta_c^2.

Each part is read off the same posterior (the sandwich before the other two are combined
into it; the drift's low-rank factor), so the three add up to the robust band (checked: the
largest relative difference is printed). For each data set: the median share of the robust
variance each part holds, and the pooled 2-sigma coverage of the sandwich alone, sandwich +
random walk, and all three (the robust band); per log, the same and the drift test's
chi-square and delta against its own sd.

With soft motion (the real pushes, ``--pushes-cache``: the cache of
``benchmarks/uncertainty_level_config.py``, which holds each solve's plain and robust
variances) the robust band is the plain one with each residual group's variance times its
long-run factor. The split there, per held-out push: the plain band against the robust
(long-run) one (a model-error level's scale, floor and growth are in the levels table of
the results file of that run).

Usage: ``python benchmarks/uncertainty_band_parts.py [--cache out/uparts] [--out
results/uncertainty_band_parts.md] [--pushes-cache out/ucal_config/cache]``.
"""

from __future__ import annotations

import argparse
import math
import os
import pickle
import sys
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from uncertainty_default_job import LOGS, job  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
Q = ("x", "y", "theta")


def drift_factor(form: str):  # noqa: ANN201
    """A stand-in for :func:`robust_posterior.systematic_error` that gives the drift's
    low-rank factor in another ``form`` (the same joint test): ``components``, the shipped
    one (the components chosen by their own tests, refitted alone, each with variance
    delta_c^2); the others from the joint fit of all three: ``delta2``, each component's
    variance delta_c^2, independent (the form shipped before the choice); ``debiased``,
    max(delta_c^2 - cov_cc, 0) (the moment estimate: E[delta_c^2] = true_c^2 + cov_cc);
    ``joint``, the positive part of delta delta^T - cov (rank one: the components move
    together); ``signed``, the pose error a drift of exactly delta gives, L0 delta (rank
    one, no debiasing)."""
    from tactile_nlp.posterior import robust_posterior as RP

    shipped = RP.systematic_error

    def systematic_error(lin, tangent, JZ, K, x, rk):  # noqa: ANN001, ANN202
        if form == "components":
            return shipped(lin, tangent, JZ, K, x, rk)
        found = RP._systematic(lin, tangent, JZ, K, x, rk)
        if found is None or found[3] <= RP.SYSTEMATIC_CHI2:
            return np.zeros((lin.n, 0)), np.zeros(3), np.zeros_like(lin.r)
        L0, delta, fit, _, cov = found[:5]
        if form == "delta2":
            return L0 * np.abs(delta), delta, fit
        if form == "debiased":
            return L0 * np.sqrt(np.maximum(delta ** 2 - np.diag(cov), 0.0)), delta, fit
        if form == "signed":
            return L0 @ delta[:, None], delta, fit
        w, U = np.linalg.eigh(np.outer(delta, delta) - cov)
        return L0 @ (U[:, -1:] * np.sqrt(max(w[-1], 0.0))), delta, fit

    return systematic_error


FORMS = ("components", "delta2", "debiased", "joint", "signed")


def parts_of(jb: tuple) -> dict:
    """One log solved with the defaults; its robust pose variances split into sandwich,
    random walk and drift (T, 3 each), the error against the truth, the drift's delta, its
    covariance and chi-square; and the robust pose variances with the drift in each of
    FORMS (``total_FORM``)."""
    from tactile_nlp.config.problem import load_problem
    from tactile_nlp.estimate.pipeline import estimate, load_data
    from tactile_nlp.posterior import covariance as C
    from tactile_nlp.posterior import robust_posterior as RP
    from tactile_nlp.posterior import uncertainty as U

    kind, name, path, over = jb
    problem = load_problem(path, over + ["estimation.uncertainty.enabled=false"])
    log, truth, _ = load_data(problem)
    t0 = time.perf_counter()
    res = estimate(problem, log, truth)
    seen: dict = {}
    orig_combine, orig_sys = C.NullspaceCovariance.combine, RP._systematic

    def diag(c) -> np.ndarray:  # noqa: ANN001
        return np.diagonal(c, axis1=1, axis2=2).copy()

    def combine(self, other, weight):  # noqa: ANN001, ANN202
        # read here, before the drift's low-rank part is set on the result (which, with no
        # random walk, is this same object)
        out = orig_combine(self, other, weight)
        seen["sandwich"], seen["with_rw"] = diag(self.pose_blocks()), diag(out.pose_blocks())
        return out

    def systematic(*args):  # noqa: ANN002, ANN202
        found = orig_sys(*args)
        if found is not None:
            seen["t2"], seen["delta_fit"], seen["delta_sd"] = (
                found[3], found[1], np.sqrt(np.maximum(np.diag(found[4]), 0.0)))
        return found

    C.NullspaceCovariance.combine, RP._systematic = combine, systematic
    try:  # the parts of the band as shipped
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            post = U.posterior(res.nlp, res.solve.x, res.p, res.lbx, res.ubx, None, "robust")
    finally:
        C.NullspaceCovariance.combine, RP._systematic = orig_combine, orig_sys

    total = diag(post.pose_cov())
    sand = seen.get("sandwich", total)
    rw = seen["with_rw"] - sand if "with_rw" in seen else np.zeros_like(sand)
    drift = total - sand - rw
    err = res.poses - U.truth_in_gauge(truth.poses[res.knots], res.poses)
    forms = {}
    orig = RP.systematic_error
    for form in FORMS:
        RP.systematic_error = drift_factor(form)
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                forms[f"total_{form}"] = diag(U.posterior(res.nlp, res.solve.x, res.p, res.lbx,
                                                          res.ubx, None, "robust").pose_cov())
        finally:
            RP.systematic_error = orig
    return {"kind": kind, "name": name, "success": bool(res.solve.success), "err": err,
            **forms, "sandwich": sand,
            "random_walk": rw, "drift": drift, "total": total,
            "motion_pct": 100 * post.noise.motion_frac,
            "delta": None if post.motion_drift is None else np.array(post.motion_drift),
            "t2": seen.get("t2"), "delta_fit": seen.get("delta_fit"),
            "delta_sd": seen.get("delta_sd"), "solve_s": time.perf_counter() - t0}


def inside(err: np.ndarray, var: np.ndarray) -> np.ndarray:
    keep = var > 0
    return np.abs(err[keep]) < 2 * np.sqrt(var[keep])


def pct(rows: list[dict], q: int, key: tuple[str, ...]) -> str:
    hits = np.concatenate([inside(r["err"][:, q], sum(r[k][:, q] for k in key))
                           for r in rows])
    return f"{100 * hits.mean():.1f}"


def log_bootstrap(hits: list[np.ndarray], reps: int = 2000, seed: int = 0) -> str:
    """The 5-95 % interval of the pooled coverage over the logs resampled with replacement
    (each log's knots together: their errors are one correlated draw, so the logs, not the
    knots, are the independent units), in %."""
    rng = np.random.default_rng(seed)
    n = len(hits)
    sums = np.array([h.sum() for h in hits], dtype=float)
    cnts = np.array([len(h) for h in hits], dtype=float)
    idx = rng.integers(0, n, size=(reps, n))
    cov = sums[idx].sum(axis=1) / np.maximum(cnts[idx].sum(axis=1), 1)
    lo, hi = np.quantile(cov, [0.05, 0.95])
    return f"{100 * lo:.0f}-{100 * hi:.0f}"


def share(rows: list[dict], q: int, k: str) -> str:
    s = np.concatenate([r[k][r["total"][:, q] > 0, q] / r["total"][r["total"][:, q] > 0, q]
                        for r in rows])
    return f"{100 * np.median(s):.0f}"


STEPS = (("sandwich",), ("sandwich", "random_walk"), ("sandwich", "random_walk", "drift"))


def hard_tables(rows: list[dict]) -> list[str]:
    ok = [r for r in rows if r["success"]]
    check = max(float(np.max(np.abs(r["sandwich"] + r["random_walk"] + r["drift"] - r["total"])
                             / np.maximum(r["total"], 1e-300))) for r in rows)
    lines = [f"The parts add up to the robust variance to {check:.1e} (largest relative "
             "difference over all knots).", "",
             f"Deterministic logs whose solve passed its checks: {len(ok)} of {len(rows)}. "
             "Median share of the robust variance (% over the knots, x / y / theta) and the "
             "pooled 2-sigma coverage of each partial band (target 80-98 %), with its 5-95 % "
             "interval over the logs resampled with replacement (a log's knots are one "
             "correlated draw: the logs are the independent units):", "",
             "| part | share of the variance | coverage, the part alone or summed | 5-95 % over "
             "logs resampled |", "|---|---|---|---|"]
    labels = ("sandwich", "+ random walk", "+ drift (the robust band)")
    for key, label in zip(STEPS, labels):
        boot = [log_bootstrap([inside(r["err"][:, q], sum(r[k][:, q] for k in key))
                               for r in ok]) for q in range(3)]
        lines.append(f"| {label} | " + " / ".join(share(ok, q, key[-1]) for q in range(3))
                     + " | " + " / ".join(pct(ok, q, key) for q in range(3))
                     + " | " + " / ".join(boot) + " |")
    lines += ["", "Per log: % inside 2 sd (x / y / theta) with the sandwich, + random walk, + "
              "drift; the median share of the variance of each part (x / y); the random walk "
              "(% of the twist); the drift's delta (% of the twist, x / y / theta; 0.00: not "
              "in the bands, the joint test found none or the component's own test did not "
              "choose it), the joint fit's chi-square (the test fires above 11.34) and each "
              "jointly fitted |delta| over its own sd (the fit's block sandwich), fired or "
              "not.", "",
              "| log | exit | sandwich | + random walk | + drift | share x: s / rw / d | "
              "share y | motion % | delta % | chi-square | abs(delta) / sd |",
              "|---|---:|---|---|---|---|---|---:|---|---:|---|"]
    for r in rows:
        cov = [" / ".join(pct([r], q, key) for q in range(3)) for key in STEPS]
        sh = [" / ".join(share([r], q, k) for k in ("sandwich", "random_walk", "drift"))
              for q in range(2)]
        d, t2 = r["delta"], ("-" if r["t2"] is None else f"{r['t2']:.1f}")
        ratio = ("-" if r.get("delta_sd") is None else " / ".join(
            f"{abs(a) / max(b, 1e-300):.1f}" for a, b in zip(r["delta_fit"], r["delta_sd"])))
        lines.append(f"| {r['name']} | {0 if r['success'] else 3} | " + " | ".join(cov)
                     + f" | {sh[0]} | {sh[1]} | {r['motion_pct']:.2f} | "
                     + ("none" if d is None else " / ".join(f"{100 * v:.2f}" for v in d))
                     + f" | {t2} | {ratio} |")
    return lines


def forms_table(rows: list[dict]) -> list[str]:
    """Pooled 2-sigma coverage per data set with the drift in each of FORMS (the solves that
    passed their checks), and the 5-95 % interval over the logs resampled."""
    lines = ["", "## The drift's variance in other forms, per data set", "",
             "The same solves, the robust band with the drift's part in each form (the joint "
             "test unchanged; `drift_factor`): *components* (the robust band as shipped) the "
             "components their own tests choose, refitted alone, each one's variance "
             "delta_c^2; the others from the joint fit of all three: *delta2* each "
             "component's variance delta_c^2, independent; *debiased* max(delta_c^2 - its "
             "own noise variance, 0); "
             "*joint* the positive part of delta delta^T less delta's covariance (rank one); "
             "*signed* L0 delta, the pose error of a drift of exactly delta. Solves that passed "
             "their checks; pooled % within 2 sd x / y / theta (5-95 % over the logs "
             "resampled), target 80-98 %; fired: the solves whose drift test fired.", "",
             "| data set | solves (fired) | " + " | ".join(FORMS) + " |",
             "|---|---:|" + "---|" * len(FORMS)]
    for kind in dict.fromkeys(r["kind"] for r in rows):
        rs = [r for r in rows if r["kind"] == kind and r["success"]]
        if not rs:
            continue
        fired = sum(r["delta"] is not None and bool(np.any(r["delta"])) for r in rs)
        cells = []
        for form in FORMS:
            hits = [[inside(r["err"][:, q], r[f"total_{form}"][:, q]) for r in rs]
                    for q in range(3)]
            cells.append(" / ".join(f"{100 * np.concatenate(h).mean():.1f}" for h in hits)
                         + " (" + " / ".join(log_bootstrap(h) for h in hits) + ")")
        lines.append(f"| {kind} | {len(rs)} ({fired}) | " + " | ".join(cells) + " |")
    return lines


def soft_tables(cache: Path) -> list[str]:
    """The real pushes held out (``held*`` solves of uncertainty_level_config.py's cache):
    plain against robust (the long-run factor) per push."""
    rows = [pickle.loads(f.read_bytes()) for f in sorted(cache.glob("held*.pkl"))]
    rows = [r for r in rows if "var" in r.get("robust", {})]
    if not rows:
        return []
    vicon = (0.5, 0.5, math.radians(0.5))

    def cov(rs: list[dict], method: str, q: int) -> str:
        h = np.concatenate([np.abs(r["err"][r[method]["var"][:, q] > 0, q])
                            < 2 * np.sqrt(r[method]["var"][r[method]["var"][:, q] > 0, q]
                                          + vicon[q] ** 2) for r in rs])
        return f"{100 * h.mean():.1f}"

    lines = ["", "## Real pushes (soft motion), held out", "",
             f"{len(rows)} pushes of {os.path.relpath(cache, ROOT)}: plain, and robust (the "
             "long-run factor); the "
             "Vicon's 0.5 mm / 0.5 deg in quadrature. Per push: the robust / plain sd ratio "
             "(median over the knots), % inside 2 sd, the RMS error (mm, deg) and the median "
             "robust sd.", "",
             "| push | exit | sd ratio x / y / theta | plain % | robust % | RMS error | "
             "robust sd |", "|---|---:|---|---|---|---|---|"]
    for r in rows:
        p, b = r["plain"]["var"], r["robust"]["var"]
        on = p[:, 2] > 0
        ratio = np.median(np.sqrt(b[on] / np.maximum(p[on], 1e-300)), axis=0)
        rms = np.sqrt(np.mean(r["err"] ** 2, axis=0))
        sd = np.sqrt(np.median(b[on], axis=0))
        f = np.array([1, 1, 180 / math.pi])
        lines.append(f"| {r['name'].split('__', 1)[1][:60]} | {0 if r['success'] else 3} | "
                     + " / ".join(f"{v:.2f}" for v in ratio) + " | "
                     + " / ".join(cov([r], "plain", q) for q in range(3)) + " | "
                     + " / ".join(cov([r], "robust", q) for q in range(3)) + " | "
                     + " / ".join(f"{v:.2f}" for v in rms * f) + " | "
                     + " / ".join(f"{v:.2f}" for v in sd * f) + " |")
    ok = [r for r in rows if r["success"]]
    for label, rs in (("all", rows), ("solves that passed", ok)):
        if rs:
            lines.append(f"| pooled, {label} ({len(rs)}) | | | "
                         + " / ".join(cov(rs, "plain", q) for q in range(3)) + " | "
                         + " / ".join(cov(rs, "robust", q) for q in range(3)) + " | | |")

    def hits(r: dict, q: int) -> np.ndarray:
        v = r["robust"]["var"][:, q]
        return np.abs(r["err"][v > 0, q]) < 2 * np.sqrt(v[v > 0] + vicon[q] ** 2)

    lines += ["", f"The robust bands' pooled coverage over the {len(rows)} pushes, 5-95 % over "
              "the pushes resampled with replacement (x / y / theta): "
              + " / ".join(log_bootstrap([hits(r, q) for r in rows]) for q in range(3))
              + " %."]
    return lines


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cache", type=Path, default=ROOT / "out" / "uparts")
    ap.add_argument("--pushes-cache", type=Path, nargs="*",
                    default=[ROOT / "out" / "ucal_config" / "cache"],
                    help="caches of benchmarks/uncertainty_level_config.py runs (their held-out "
                    "solves, held*.pkl), each a table")
    ap.add_argument("--out", type=Path, default=ROOT / "results" / "uncertainty_band_parts.md")
    ap.add_argument("--seeds", type=int, default=10,
                    help="simulated: the square at 0.5, 1 and 2 mm contact noise, seeds 0..N-1")
    ap.add_argument("--engine", default="", help="committed engine logs to add, comma "
                    "separated stems of problems/physics_*.yaml (e.g. physics_square)")
    a = ap.parse_args(argv)
    a.cache.mkdir(parents=True, exist_ok=True)
    sq = str(ROOT / "problems" / "square.yaml")
    jobs = [("default job", *job(spec)[1:]) for spec in LOGS]
    jobs += [("simulated", f"sim_{c}_{s}", sq, [f"data.simulate.noise.contact_mm={c}",
                                                f"data.simulate.seed={s}"])
             for s in range(a.seeds) for c in (0.5, 1.0, 2.0)]
    jobs += [("engine rough" if "rough" in e else "engine clean", e,
              str(ROOT / "problems" / f"{e}.yaml"), []) for e in a.engine.split(",") if e]
    rows = []
    for jb in jobs:
        f = a.cache / f"{jb[1]}.pkl"
        if not f.exists():
            r = parts_of(jb)
            f.write_bytes(pickle.dumps(r))
            print(f"{r['name']}: {r['solve_s']:.0f} s", flush=True)
        rows.append(pickle.loads(f.read_bytes()))
    caches = " ".join(os.path.relpath(c, ROOT) for c in a.pushes_cache)
    lines = ["# Which part of the pose band makes it too wide", "",
             "Command: `nice -n 10 python benchmarks/uncertainty_band_parts.py"
             + (f" --seeds {a.seeds}" if a.seeds != 10 else "")
             + (f" --engine {a.engine}" if a.engine else "")
             + (f" --pushes-cache {caches}` (after `python benchmarks/uncertainty_level_config.py"
                " --stride S --profiles A --work W` for each cache W/cache)." if caches else
                " --pushes-cache` (no real pushes: the drift is a hard-motion part; the soft "
                "motion's real pushes do not use it).")
             + " Every number below comes from it.", "",
             __doc__.split("\n\n", 1)[1].split("Usage:")[0].strip(),
             "", "## The default job's family (hard motion)", ""]
    lines += hard_tables([r for r in rows if r["kind"] == "default job"])
    lines += forms_table(rows)
    for c in a.pushes_cache:
        lines += soft_tables(c)
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
