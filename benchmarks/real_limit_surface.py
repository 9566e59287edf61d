"""Which extension of the limit surface explains how the real objects move? A diagnosis.

A study that uses the truth (the Vicon poses and the Vicon contacts), to decide which model
to build, never an input of an estimate. Each live-force push of the shared MIT subset
(rect1's force stream is frozen) is imported with ``--contacts vicon`` (the contact the
closest outline point at the Vicon pose, its outline normal). The pushing model
(tactile_nlp/model/mechanics.py) has an isotropic ellipsoidal limit surface about the
centroid: a force f at r (object frame, from the centroid) gives the twist ``(c^2 f, r x f)``
up to scale, so the centroid moves along f. In general the twist is ``H w`` with
``w = (f, r x f)`` and H a 3x3 symmetric positive-definite matrix (object frame); this study
fits, per push, the smallest extensions of H:

- (0) c only (the model of today, c free): ``H = diag(c^2, c^2, 1)``;
- (a) a centre-of-friction offset o (object frame, mm): the limit surface is isotropic
  about the point o, ``H = S^T diag(c^2, c^2, 1) S`` with the wrench moved to o,
  ``S = [[1,0,0],[0,1,0],[o_y,-o_x,1]]``;
- (b) an anisotropy: the force block ``c^2 R(phi) diag(e^a, e^-a) R(phi)^T``;
- (c) both (a) and (b);
- (d) a rotation beta of the measured force (a force-sensor frame error) with the model of
  today; (d') a latency: the force taken tau samples later (grid -12..12);
- (e) (a) and (d) together;
- (g) the centre of friction kappa mm from the centroid along the force (the pressure moving
  to the leading side, as a push above the table tilts the load): one parameter;
- (h) a constant bias b of the logged force (world frame, N; the force on the object is
  then -(F - b)): an offset of the sensor's zero;
- (i) inertia: the limit surface sees the contact wrench minus ``m a`` and ``I alpha``
  (``I = m c^2``), a and alpha the centroid's accelerations from the Vicon (central
  differences over the neighbouring intervals), the mass m (kg) fitted: is the push
  quasi-static?
- (f) a latency of the Vicon stream against the probe and the force (grid -6..12, step 2),
  chosen by the one-step prediction below (which reads no force).

Each interval of MIN_STEP samples (both ends in contact, as the solver's knots with
subsample 3; on slow pushes as many as the probe needs to move PROBE_MM) gives the Vicon
twist V (object frame at the interval's mean angle) and the predicted direction ``H w`` from
the mean measured force on the object (minus the logged probe force) and the mean Vicon
contact. The fit minimises ``sum_j |V_j - lambda_j H w_j|_W^2`` with the best ``lambda_j >=
0`` per interval (W weighs the rotation by the outline's uniform-pressure c^2, so rad and mm
compare), over the intervals whose centroid moves at least 0.3 mm or whose rim (c times the
rotation) does.

Reported per model:

- the force-motion angle: the displacement-weighted mean angle between the predicted
  centroid direction and the Vicon centroid displacement (today's model: the force check's
  angle at the Vicon poses, results/real_force_motion.md);
- the unexplained fraction ``sqrt(sum |residual|^2 / sum |V|^2)`` of the twists;
- the one-step pose prediction error of the pushing model itself (``push_twist`` with H:
  sticking or sliding on the friction cone, mu_c MU, from the probe's displacement and the
  Vicon contact and normal; no force): RMS over the intervals of the translation (mm) and
  rotation (deg) error of the pose one interval on, from the Vicon pose;
- consistency: the fitted values per shape (median, spread) and leave-one-push-out: each
  push scored with the median of the other pushes' values of its shape (of all pushes for
  the force rotation: one sensor) - calibratable per object if that keeps most of the gain.

    python benchmarks/real_limit_surface.py --work /tmp/rls --out results/real_limit_surface.md
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

import numpy as np
import yaml

from tactile_nlp.bench.limit_surface import (
    DLAG,
    DT,
    LAGS,
    MODELS,
    MOVE_MM,
    MU,
    P0,
    fit,
    predicted,
    residual,
    scores,
    subset,
)
from tactile_nlp.data.contact_log import load_csv
from tactile_nlp.data.mit_push import contact_geometry
from tactile_nlp.model.mechanics import limit_surface_c

H5 = Path("/work/shared/data/mit-push/h5")
CLI = [sys.executable, "-m", "tactile_nlp.cli"]
MIN_STEP = 3  # samples per interval at least (the importer's subsample)
PROBE_MM = 1.0  # and as many as the probe needs to move this far at its median speed
VICON_LAGS = range(-6, 13, 2)
HELD_OUT_STRIDE = 4  # results/real_truthfree.md: every 4th live-force push


def intervals(path: Path, vicon_lag: int = 0) -> dict | None:
    """The intervals of one imported push, object frame (None: too few). ``vicon_lag``: the
    Vicon pose of sample k + vicon_lag taken for sample k (the contact and normal then
    re-derived from the outline at that pose, as the Vicon import does)."""
    log = load_csv(path / "contacts.csv")
    prob = yaml.safe_load((path / "problem.yaml").read_text())
    poly = np.asarray(prob["object"]["polygon"], dtype=float)
    c0 = float(limit_surface_c(poly))
    T = len(log.t)
    ic = np.asarray(log.in_contact, dtype=bool)
    speed = np.hypot(*np.diff(log.probe, axis=0).T)  # mm per sample
    moving = speed[ic[:-1] & (speed > 1e-3)]
    step = max(MIN_STEP, int(np.ceil(PROBE_MM / np.median(moving)))) if len(moving) else MIN_STEP
    k = np.arange(max(0, -vicon_lag), T - step - max(0, vicon_lag))
    k = k[ic[k] & ic[k + step]]
    # no overlap: every step-th start of the in-contact runs
    k = k[(k - k[0]) % step == 0] if len(k) else k
    if len(k) < 5 or log.force is None:
        return None
    true = log.true_pose
    contact, normal = log.contact, log.normal
    if vicon_lag:
        true = np.full_like(log.true_pose, np.nan)
        src = np.arange(T) + vicon_lag
        ok = (src >= 0) & (src < T)
        true[ok] = log.true_pose[src[ok]]
        contact, normal = np.full((T, 2), np.nan), np.full((T, 2), np.nan)
        rows = np.unique(np.concatenate([k, k + step]))
        cg = contact_geometry(log.probe[rows], poly, true[rows])
        contact[rows], normal[rows] = cg[0], cg[1]
    q0, q1 = true[k], true[k + step]
    # the centroid's acceleration over each interval (world frame; m/s^2, and rad/s^2 * 1e-3
    # so that I alpha = m c^2 alpha comes out in N mm with c in mm), from the Vicon
    qa, qb = true[np.clip(k - step, 0, T - 1)], true[np.clip(k + 2 * step, 0, T - 1)]
    acc = (qb - q1 - q0 + qa) / (2 * (step * DT) ** 2) * 1e-3
    th = 0.5 * (q0[:, 2] + q1[:, 2])
    c, s = np.cos(th), np.sin(th)

    def to_obj(v: np.ndarray) -> np.ndarray:
        return np.column_stack([c * v[:, 0] + s * v[:, 1], -s * v[:, 0] + c * v[:, 1]])

    d = to_obj(q1[:, :2] - q0[:, :2])
    acc = np.column_stack([to_obj(acc[:, :2]), acc[:, 2]])
    om = q1[:, 2] - q0[:, 2]
    mid = 0.5 * (q0[:, :2] + q1[:, :2])
    r = to_obj(0.5 * (contact[k] + contact[k + step]) - mid)
    n = to_obj(0.5 * (normal[k] + normal[k + step]))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    vp = to_obj(log.probe[k + step] - log.probe[k])
    # the probe's speed change over the interval against the next one: acceleration phases
    vnext = np.hypot(*(log.probe[np.minimum(k + 2 * step, T - 1)] - log.probe[k + step]).T)
    accel = np.abs(vnext - np.hypot(vp[:, 0], vp[:, 1])) / np.maximum(
        np.median(np.hypot(vp[:, 0], vp[:, 1])), 1e-9)
    forces = {}
    for lag in LAGS:
        a = np.clip(k + lag, 0, T - 1)
        b = np.clip(k + step + lag, 0, T - 1)
        forces[lag] = to_obj(-0.5 * (log.force[a] + log.force[b]))
    keep = (np.hypot(d[:, 0], d[:, 1]) >= MOVE_MM) | (np.abs(om) * c0 >= MOVE_MM)
    keep &= np.all(np.isfinite(forces[0]), axis=1) & np.all(np.isfinite(r), axis=1)
    if keep.sum() < 5:
        return None
    sel = {lag: f[keep] for lag, f in forces.items()}
    Vk = np.column_stack([d, om])[keep]
    ref = (float(np.sqrt(np.mean(np.sum(Vk[:, :2] ** 2, axis=1)))),
           float(np.degrees(np.sqrt(np.mean(Vk[:, 2] ** 2)))))
    return {"name": path.name.replace("motion_surface=abs_shape=", ""),
            "shape": path.name.split("shape=")[1].split("_")[0], "c0": c0, "step": step,
            "v": float(path.name.split("_v=")[1].split("_")[0]),
            "V": np.column_stack([d, om])[keep], "r": r[keep], "n": n[keep],
            "vp": vp[keep], "accel": accel[keep], "th": th[keep], "acc": acc[keep], "f": sel,
            "q0": q0[keep],
            "ref": ref}


def analyse(iv: dict, path: Path) -> dict:
    out = {}
    for name, free in MODELS.items():
        if name.startswith("(f)"):
            # the Vicon stream shifted against the probe and the force, the lag chosen by the
            # one-step prediction (probe and contact only, no force)
            best = None
            for lag in VICON_LAGS:
                ivl = iv if lag == 0 else intervals(path, lag)
                if ivl is None:
                    continue
                p = fit(ivl, free)
                sc = scores(p, ivl)
                if best is None or sc["t"] < best[2]["t"]:
                    best = (p, lag, sc)
            out[name] = {"p": best[0], "lag": best[1], **best[2]}
        elif name.startswith("(d')"):
            best = None
            for lag in LAGS:
                p = fit(iv, free, lag)
                cost = float(np.sum(residual(p, iv, lag) ** 2))
                if best is None or cost < best[0]:
                    best = (cost, p, lag)
            _, p, lag = best
            out[name] = {"p": p, "lag": lag, **scores(p, iv, lag)}
        else:
            p = fit(iv, free)
            out[name] = {"p": p, "lag": 0, **scores(p, iv)}
    return out


def split_half(iv: dict) -> dict:
    """Each model fitted on the first half of the push's intervals, scored on the second:
    does a per-push value found early in a push predict the rest of it?"""
    m = len(iv["V"])
    first, second = subset(iv, np.arange(m) < m // 2), subset(iv, np.arange(m) >= m // 2)
    out = {}
    for name, free in MODELS.items():
        if name.startswith("(f)"):
            continue
        if name.startswith("(d')"):
            best = min(((float(np.sum(residual(p, first, lag) ** 2)), lag, p) for lag in LAGS
                        for p in [fit(first, free, lag)]), key=lambda t: t[0])
            out[name] = scores(best[2], second, best[1])
        else:
            out[name] = scores(fit(first, free), second)
    return out


def live_force_pushes() -> list[Path]:
    """The shared pushes with a live force stream, sorted by name."""
    return sorted(f for f in H5.glob("*.h5") if "shape=rect1" not in f.name)


def import_all(work: Path, reuse: bool, stride: int = 1) -> list[Path]:
    out = []
    for f in live_force_pushes()[::stride]:
        d = work / f.stem
        if not (reuse and (d / "problem.yaml").is_file()):
            subprocess.run(CLI + ["import", "mit-push", str(f), "--contacts", "vicon",
                                  "--out", str(d)], check=False,
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        if (d / "problem.yaml").is_file():
            out.append(d)
    return out


def med(v: list[float]) -> str:
    v = [x for x in v if x == x]
    return f"{np.median(v):.2f}" if v else "-"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--work", type=Path, required=True, help="folder of the Vicon imports")
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--reuse", action="store_true", help="keep imports already in --work")
    ap.add_argument("--stride", type=int, default=1,
                    help="every stride-th push only (4: the held-out pushes)")
    args = ap.parse_args()
    folders = import_all(args.work, args.reuse, args.stride)
    held = {f.stem for f in live_force_pushes()[::HELD_OUT_STRIDE]}
    rows = []
    for f in folders:
        iv = intervals(f)
        if iv is None:
            continue
        iv["held"] = f.name in held
        iv["path"] = f
        iv["fits"] = analyse(iv, f)
        iv["split"] = split_half(iv) if len(iv["V"]) >= 10 else None
        rows.append(iv)
        print(iv["name"], {k: round(v["angle"], 1) for k, v in iv["fits"].items()}, flush=True)
    write(rows, args)
    print(args.out)
    return 0


def loo(rows: list[dict], model: str, by_shape: bool) -> list[dict]:
    """Each push scored with the median parameters of the other pushes (of its shape)."""
    out = []
    for iv in rows:
        others = [o for o in rows if o is not iv and (not by_shape or o["shape"] == iv["shape"])]
        if not others:
            out.append({"angle": np.nan, "frac": np.nan, "t": np.nan, "r": np.nan})
            continue
        p = np.median([o["fits"][model]["p"] for o in others], axis=0)
        if model.startswith("(d')") or model.startswith("(f)"):
            lag = int(round(float(np.median([o["fits"][model]["lag"] for o in others]))))
            if model.startswith("(f)"):
                lag -= lag % 2  # on the grid
                ivl = iv if lag == 0 else intervals(iv["path"], lag)
                out.append(scores(fit(ivl, (0,)), ivl))
            else:
                out.append(scores(fit(iv, (0,), lag), iv, lag))
            continue
        if model.startswith("(b)") or model.startswith("(c)"):
            # the anisotropy as a tensor: median of (a cos 2phi, a sin 2phi)
            z = np.median([o["fits"][model]["p"][3] * np.exp(2j * o["fits"][model]["p"][4])
                           for o in others])
            p[3], p[4] = abs(z), np.angle(z) / 2
        p[0] = iv["fits"]["(0) c only"]["p"][0]  # c per push as in (0): the extension alone
        out.append(scores(p, iv))
    return out


def phase_angles(iv: dict) -> tuple[float, float]:
    """Today's angle (deg) over the steady and over the accelerating intervals."""
    P = predicted(P0, iv)
    d = iv["V"][:, :2]
    step = np.hypot(d[:, 0], d[:, 1])
    ang = np.abs(np.arctan2(d[:, 0] * P[:, 1] - d[:, 1] * P[:, 0],
                            d[:, 0] * P[:, 0] + d[:, 1] * P[:, 1]))
    out = []
    for sel in (iv["accel"] < 0.1, iv["accel"] >= 0.1):
        k = sel & (step >= MOVE_MM)
        out.append(float(np.degrees(np.sum(ang[k] * step[k]) / np.sum(step[k])))
                   if k.sum() >= 3 else np.nan)
    return out[0], out[1]


def split_in_sample(iv: dict, name: str) -> dict:
    """Model ``name`` fitted and scored on the second half of the push's intervals."""
    m = len(iv["V"])
    second = subset(iv, np.arange(m) >= m // 2)
    free = MODELS[name]
    if name.startswith("(d')"):
        best = min(((float(np.sum(residual(p, second, lag) ** 2)), lag, p) for lag in LAGS
                    for p in [fit(second, free, lag)]), key=lambda t: t[0])
        return scores(best[2], second, best[1])
    return scores(fit(second, free), second)


def write(rows: list[dict], args: argparse.Namespace) -> None:
    names = list(MODELS)
    lines = [
        "# Which extension of the limit surface explains how the real objects move?",
        "",
        f"Command: `python benchmarks/real_limit_surface.py --work {args.work} --out {args.out}"
        + (" --reuse" if args.reuse else "") + (f" --stride {args.stride}" if args.stride > 1
                                                else "") + "`."
        " Method: the docstring of benchmarks/real_limit_surface.py. A study that uses the truth"
        " (Vicon poses and Vicon contacts) to choose a model; no estimate reads it.",
        "",
        f"{len(rows)} live-force pushes ({sum(r['held'] for r in rows)} of them the held-out "
        f"pushes of results/real_truthfree.md); intervals of {MIN_STEP} samples or more (the probe "
        f"moving {PROBE_MM:g} mm); mu_c {MU} for the "
        "one-step prediction.",
        "",
        "## Fitted per push: medians over the pushes",
        "",
        "Angle: force-motion angle (deg) between the predicted and the Vicon centroid motion; "
        "unexplained: the fraction of the twist the model misses; one-step: the pushing "
        "model's pose prediction one interval on (mm / deg, RMS over the intervals).",
        "",
        "| model | parameters | angle, all | angle, held-out | angle, pushes over 10 deg today "
        "| unexplained, all | one-step, all | one-step, held-out |",
        "|---|---:|---:|---:|---:|---:|---|---|",
    ]
    bad = [r for r in rows if r["fits"]["today (c from the profiles)"]["angle"] > 10]
    held = [r for r in rows if r["held"]]
    for m in names:
        npar = len(MODELS[m]) + (1 if m.startswith("(d')") else 0)

        def col(rs: list[dict], key: str, m: str = m) -> str:
            return med([r["fits"][m][key] for r in rs])
        lines.append(
            f"| {m} | {npar} | {col(rows, 'angle')} | {col(held, 'angle')} | {col(bad, 'angle')} "
            f"| {col(rows, 'frac')} | {col(rows, 't')} / {col(rows, 'r')} "
            f"| {col(held, 't')} / {col(held, 'r')} |")
    lines.append(
        "| scale: the Vicon motion per interval (predicting no motion) | | | | | | "
        f"{med([r['ref'][0] for r in rows])} / {med([r['ref'][1] for r in rows])} | "
        f"{med([r['ref'][0] for r in held])} / {med([r['ref'][1] for r in held])} |")
    lines += ["", f"Pushes over 10 deg today: {len(bad)} of {len(rows)}.", "",
              "## Per shape: the angle (deg) per model, median over the shape's pushes", "",
              "| shape | pushes | " + " | ".join(names) + " |",
              "|---|---:|" + "---:|" * len(names)]
    shapes = sorted({r["shape"] for r in rows})
    for s in shapes:
        rs = [r for r in rows if r["shape"] == s]
        lines.append(f"| {s} | {len(rs)} | " + " | ".join(
            med([r["fits"][m]["angle"] for r in rs]) for m in names) + " |")
    lines += ["", "## Today's model by push speed and by phase", "",
              "The angle (deg) of today's model (median over the pushes of each speed): all "
              "intervals, and the intervals where the probe's speed changes by under 10 % of its "
              "median to the next interval (steady pushing) or by more (starting, stopping).",
              "", "| push speed (mm/s) | pushes | angle, all | steady | accelerating |",
              "|---:|---:|---:|---:|---:|"]
    for v in sorted({r["v"] for r in rows}):
        rs = [r for r in rows if r["v"] == v]
        ph = [phase_angles(r) for r in rs]
        lines.append(f"| {v:g} | {len(rs)} | "
                     f"{med([r['fits']['today (c from the profiles)']['angle'] for r in rs])} | "
                     f"{med([a for a, _ in ph])} | {med([b for _, b in ph])} |")
    lines += ["", "## Consistency of the fitted values", "",
              "Median (quartiles) per shape of the fitted values: the COF offset of (a) in the "
              "object frame (mm), |o| (mm) and the outline's c (mm) for scale; the anisotropy of "
              "(b) (a: log axis ratio / 2, phi deg); the force rotation of (d) (deg); the latency "
              "of (d') (samples).", "",
              "| shape | c (mm) | (a) o_x | o_y | abs(o) | (b) a | phi | (d) beta | (d') lag "
              "| (f) Vicon lag | (g) kappa (mm) | (i) mass (kg) |",
              "|---|---:|---|---|---|---|---|---|---|---|---|---|"]

    def q(v: list[float], f: str = ".1f") -> str:
        a = np.percentile(v, [25, 50, 75])
        return f"{a[1]:{f}} ({a[0]:{f}} to {a[2]:{f}})"
    for s in shapes + ["all"]:
        rs = [r for r in rows if s in ("all", r["shape"])]
        fa = [r["fits"]["(a) COF offset"]["p"] for r in rs]
        fb = [r["fits"]["(b) anisotropy"]["p"] for r in rs]
        lines.append(
            f"| {s} | {np.median([r['c0'] for r in rs]):.1f} | {q([p[1] for p in fa])} | "
            f"{q([p[2] for p in fa])} | {q([np.hypot(p[1], p[2]) for p in fa])} | "
            f"{q([p[3] for p in fb], '.2f')} | "
            f"{q([np.degrees((p[4] + np.pi / 2) % np.pi - np.pi / 2) for p in fb])} | "
            f"{q([np.degrees(r['fits']['(d) force rotation']['p'][5]) for r in rs])} | "
            f"{q([r['fits'][DLAG]['lag'] for r in rs], '.0f')} | "
            f"{q([r['fits']['(f) Vicon latency']['lag'] for r in rs], '.0f')} | "
            f"{q([r['fits']['(g) COF along the force']['p'][6] for r in rs])} | "
            f"{q([r['fits']['(i) inertia']['p'][9] for r in rs], '.2f')} |")
    lines += ["", "## Calibratable? Leave one push out", "",
              "Each push scored with the median of the other pushes' fitted values (its shape's; "
              "for the force rotation and latency all pushes': one sensor), c per push as in "
              "(0). Median angle (deg) / one-step error (mm / deg).", "",
              "| model | fitted per push: angle | one-step | other pushes' median: angle | "
              "one-step | held-out pushes, other pushes' median: angle |",
              "|---|---:|---|---:|---|---:|"]
    for m in names[2:]:
        lo = loo(rows, m, by_shape=not (m.startswith("(d") or m.startswith("(f)")))
        hl = [s for s, r in zip(lo, rows, strict=True) if r["held"]]
        lines.append(
            f"| {m} | {med([r['fits'][m]['angle'] for r in rows])} | "
            f"{med([r['fits'][m]['t'] for r in rows])} / {med([r['fits'][m]['r'] for r in rows])} "
            f"| {med([s['angle'] for s in lo])} | {med([s['t'] for s in lo])} / "
            f"{med([s['r'] for s in lo])} | {med([s['angle'] for s in hl])} |")
    sp = [r for r in rows if r["split"] is not None]
    lines += ["", "## Estimated per push? Fitted on the first half of a push, scored on the second",
              "", f"{len(sp)} pushes with at least 10 intervals. Median angle (deg) and one-step "
              "error (mm / deg) on the second half of each push: the values fitted on the same "
              "second half (in-sample) beside those fitted on the first half (the prediction).",
              "", "| model | in-sample angle | predicted angle | in-sample one-step "
              "| predicted one-step |", "|---|---:|---:|---|---|"]
    for m in names:
        if m.startswith("(f)"):
            continue
        ins = [split_in_sample(r, m) for r in sp]
        pr = [r["split"][m] for r in sp]
        lines.append(f"| {m} | {med([a['angle'] for a in ins])} | "
                     f"{med([a['angle'] for a in pr])} | {med([a['t'] for a in ins])} / "
                     f"{med([a['r'] for a in ins])} | {med([a['t'] for a in pr])} / "
                     f"{med([a['r'] for a in pr])} |")
    lines += ["", "## Per push (held-out pushes marked *)", "",
              "Angle (deg) today / (0) / (a) / (b) / (c) / (d) / (d') / (h) / (i); one-step (mm / "
              "deg) today, (0), (a), (c); the fitted COF offset of (a) (mm); beta of (d) (deg); "
              "the force lag of (d') (samples); the mass of (i) (kg).", "",
              "| push | speed (mm/s) | angle: today | (0) | (a) | (b) | (c) | (d) | (d') | (h) "
              "| (i) | one-step: today | (0) | (a) | (c) | (a) o (mm) | (d) beta | (d') lag "
              "| (i) mass |",
              "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|---|---|---|---|---:|"
              "---:|---:|"]
    for r in rows:
        F = r["fits"]
        o = F["(a) COF offset"]["p"]
        ang = ("today (c from the profiles)", "(0) c only", "(a) COF offset", "(b) anisotropy",
               "(c) COF + anisotropy", "(d) force rotation", DLAG, "(h) force bias",
               "(i) inertia")
        one = ("today (c from the profiles)", "(0) c only", "(a) COF offset",
               "(c) COF + anisotropy")
        lines.append(
            f"| {r['name']}{' *' if r['held'] else ''} | {r['v']:g} | "
            + " | ".join(f"{F[m]['angle']:.1f}" for m in ang) + " | "
            + " | ".join(f"{F[m]['t']:.2f} / {F[m]['r']:.2f}" for m in one)
            + f" | ({o[1]:.1f}, {o[2]:.1f}) | {np.degrees(F['(d) force rotation']['p'][5]):.1f} "
            f"| {F[DLAG]['lag']} | {F['(i) inertia']['p'][9]:.2f} |")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(lines) + "\n", encoding="utf-8")


if __name__ == "__main__":
    sys.exit(main())
