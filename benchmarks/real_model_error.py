"""Where does the quasi-static pushing model go wrong on the real pushes? A diagnosis.

A study that uses the truth (the Vicon poses and the Vicon-derived contacts) to find what the
estimator's motion model gets wrong; no estimate reads it. Each push of the shared MIT subset
is imported with ``--contacts vicon`` (the contact the closest outline point to the probe at
the Vicon pose, its outline normal, contact detected from that distance) and every raw interval
of the push (row k to k+1) is predicted from the Vicon pose at row k by the estimator's own
motion model and raw steps (tactile_nlp/bench/motion_error.py), with the physics of the
truth-free profiles of results/real_truthfree.md (c = C_SCALE x c(uniform pressure), mu_c MU),
then compared with the Vicon pose at row k+1.

Reported:

- by the phase of the push (the probe's speed against its steady speed: still, starting,
  steady, ending; contact losses inside the push, where the model holds the object still): the
  reference's motion, the model's error accumulated over the phase (``|sum of the one-row
  errors|`` per push, summed over the pushes: the drift the motion term must absorb there) and
  its share;
- the steady phase's net rotation measured against the model's (does the model turn the object
  too little or too much?), by push speed;
- the one-row error relative to the motion, by sticking and sliding (the model's own
  classification at the Vicon pose), by the contact's moment arm about the centroid
  (``|r x n| / c``) and by the probe's acceleration;
- the limit surface per push: c_scale and mu_c fitted per push to the model's open-loop drift
  over windows of WINDOW rows from the Vicon pose (grid), the common values, leave one push
  out, the first half of a push predicting its second half: is the error a rig constant (one
  profile fixes it), or does it vary between pushes (and inside a push)?
- with ``--truthfree`` (folders of truth-free imports, e.g. results/real_truthfree.md's study
  folders): the rows the truth-free contact detection marks as lost inside the push (held
  still by the model) and the Vicon's motion over them, and after the last contact.

    python benchmarks/real_model_error.py --work /tmp/rls --out results/real_model_error.md
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent))
import real_limit_surface as rls  # noqa: E402

from tactile_nlp.bench.limit_surface import C_SCALE, MU  # noqa: E402
from tactile_nlp.bench.motion_error import (  # noqa: E402
    PHASES,
    interval_errors,
    window_errors,
)
from tactile_nlp.data.contact_log import load_csv  # noqa: E402
from tactile_nlp.data.timeline import IntervalKind, classify  # noqa: E402
from tactile_nlp.estimate.metrics import wrap_angle  # noqa: E402
from tactile_nlp.model.mechanics import limit_surface_c  # noqa: E402

WINDOW = 25  # rows of an open-loop window (0.1 s at 250 Hz)
CS = (0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.05, 1.1, 1.2, 1.3, 1.5)
MUS = (0.15, 0.25, 0.35, 0.47, 0.6, 0.8, 1.0)
REF = (CS.index(1.05), MUS.index(0.47))  # the profiles' physics (C_SCALE, MU)
assert (CS[REF[0]], MUS[REF[1]]) == (C_SCALE, MU)


def all_pushes(work: Path, reuse: bool) -> list[Path]:
    """Every shared push imported with --contacts vicon into ``work`` (rect1 too: no force
    is read here)."""
    out = []
    for f in sorted(rls.H5.glob("*.h5")):
        d = work / f.stem
        if not (reuse and (d / "problem.yaml").is_file()):
            rls.subprocess.run(rls.CLI + ["import", "mit-push", str(f), "--contacts", "vicon",
                                          "--out", str(d)], check=False,
                               stdout=rls.subprocess.DEVNULL, stderr=rls.subprocess.DEVNULL)
        if (d / "problem.yaml").is_file():
            out.append(d)
    return out


def push_record(d: Path) -> dict | None:
    log = load_csv(d / "contacts.csv")
    if log.true_pose is None or not np.all(np.isfinite(log.true_pose)):
        return None
    prob = yaml.safe_load((d / "problem.yaml").read_text())
    c0 = float(limit_surface_c(np.asarray(prob["object"]["polygon"], dtype=float)))
    ie = interval_errors(log, C_SCALE * c0, MU)
    name = d.name.replace("motion_surface=abs_shape=", "")
    # the window drift on the (c_scale, mu) grid: per window, weighted cost (rotation x c0)
    grid = np.zeros((len(CS), len(MUS)), dtype=object)
    for a, cs in enumerate(CS):
        for b, mu in enumerate(MUS):
            e = window_errors(log, cs * c0, mu, WINDOW)
            grid[a, b] = np.sum(e[:, :2] ** 2, axis=1) + (e[:, 2] * c0) ** 2
    return {"name": name, "shape": name.split("_")[0],
            "v": float(name.split("_v=")[1].split("_")[0]), "c0": c0, "ie": ie, "grid": grid,
            "path": d}


def accumulated(rec: dict, sel: np.ndarray) -> tuple[float, float]:
    """|sum of the one-row errors| over the rows ``sel``: (mm, deg)."""
    e = rec["ie"].error[sel]
    s = e.sum(axis=0)
    return float(np.hypot(s[0], s[1])), float(np.degrees(abs(s[2])))


def motion(rec: dict, sel: np.ndarray) -> tuple[float, float]:
    """The reference's motion over the rows ``sel``: (sum |dxy| mm, sum |dtheta| deg)."""
    m = rec["ie"].measured[sel]
    return float(np.sum(np.hypot(m[:, 0], m[:, 1]))), float(np.degrees(np.sum(np.abs(m[:, 2]))))


def relative(recs: list[dict], pick) -> tuple[int, float, float, float, float]:
    """Over the rows ``pick(rec)`` of every push: (rows, motion mm, motion deg, sum |one-row
    error| / sum |motion| for translation and for rotation)."""
    n, mt, mr, et, er = 0, 0.0, 0.0, 0.0, 0.0
    for r in recs:
        sel = pick(r)
        e, m = r["ie"].error[sel], r["ie"].measured[sel]
        n += int(sel.sum())
        mt += float(np.sum(np.hypot(m[:, 0], m[:, 1])))
        mr += float(np.sum(np.abs(m[:, 2])))
        et += float(np.sum(np.hypot(e[:, 0], e[:, 1])))
        er += float(np.sum(np.abs(e[:, 2])))
    return n, mt, float(np.degrees(mr)), et / max(mt, 1e-12), er / max(mr, 1e-12)


def grid_cost(rec: dict, windows: slice | np.ndarray | None = None) -> np.ndarray:
    """The summed window cost on the grid (over ``windows``, default all)."""
    out = np.zeros((len(CS), len(MUS)))
    for a in range(len(CS)):
        for b in range(len(MUS)):
            w = rec["grid"][a, b]
            out[a, b] = float(np.sum(w if windows is None else w[windows]))
    return out


def best(G: np.ndarray) -> tuple[int, int]:
    a, b = np.unravel_index(int(np.argmin(G)), G.shape)
    return int(a), int(b)


def loss_rows(folder: Path) -> dict | None:
    """Rows of a truth-free import held still as a contact loss inside the push, and the
    Vicon's motion over them and after the last contact (evaluation only)."""
    try:
        log = load_csv(folder / "contacts.csv")
    except (OSError, ValueError):
        return None
    if log.true_pose is None:
        return None
    tl = classify(log)
    q = log.true_pose
    dq = np.diff(q, axis=0)
    dq[:, 2] = wrap_angle(dq[:, 2])
    k = np.arange(tl.first_contact, tl.last_contact)
    lost = k[tl.kinds[k] == IntervalKind.LOSS]
    after = np.arange(tl.last_contact, len(q) - 1)
    step = np.hypot(dq[:, 0], dq[:, 1])
    return {"name": folder.name.replace("motion_surface=abs_shape=", ""),
            "rows": len(lost), "loss_mm": float(step[lost].sum()),
            "loss_deg": float(np.degrees(np.abs(dq[lost, 2]).sum())),
            "push_mm": float(step[k].sum()), "push_deg": float(np.degrees(np.abs(dq[k, 2]).sum())),
            "after_rows": len(after), "after_mm": float(step[after].sum())}


def f2(x: float) -> str:
    return "-" if x != x else f"{x:.2f}"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--work", type=Path, required=True, help="folder of the Vicon imports")
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--reuse", action="store_true", help="keep imports already in --work")
    ap.add_argument("--truthfree", type=Path, action="append", default=[],
                    help="a folder of truth-free imports (one sub-folder a push; repeatable)")
    ap.add_argument("--profiles", type=Path, default=None,
                    help="folder with profile_A.yaml / profile_B.yaml of real_truthfree.py: "
                    "the window fit per calibration half")
    args = ap.parse_args()
    recs = []
    for d in all_pushes(args.work, args.reuse):
        r = push_record(d)
        if r is not None:
            recs.append(r)
            print(r["name"], flush=True)
    held = {f.stem.replace("motion_surface=abs_shape=", "")
            for f in rls.live_force_pushes()[::rls.HELD_OUT_STRIDE]}
    for r in recs:
        r["held"] = r["name"] in held
    write(recs, args)
    print(args.out)
    return 0


def write(recs: list[dict], args: argparse.Namespace) -> None:
    cmd = (f"python benchmarks/real_model_error.py --work {args.work} --out {args.out}"
           + (" --reuse" if args.reuse else "")
           + "".join(f" --truthfree {t}" for t in args.truthfree)
           + (f" --profiles {args.profiles}" if args.profiles else ""))
    L = ["# Where does the quasi-static pushing model go wrong on the real pushes?", "",
         f"Command: `{cmd}`. Method: the docstring of benchmarks/real_model_error.py. A study "
         "that uses the truth (the Vicon poses and the Vicon contacts) to diagnose the motion "
         "model; no estimate reads it.", "",
         f"{len(recs)} pushes ({sum(r['held'] for r in recs)} of them the held-out pushes of "
         f"results/real_truthfree.md); c = {C_SCALE} x c(uniform pressure), mu_c {MU} (the "
         "truth-free profiles' physics); one row = one probe sample (250 Hz).", "",
         "## By phase: where the model's error accumulates", "",
         "Over all pushes: rows, the Vicon's motion (sum of |step|), the model's error "
         "accumulated over each push's phase (|sum of its one-row errors|, summed over the "
         "pushes) and its share of the total; the same for the held-out pushes.", "",
         "| phase | rows | motion (mm) | motion (deg) | accumulated error (mm) | share | "
         "(deg) | share | held-out: error (mm) | (deg) |",
         "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    acc = {p: [accumulated(r, r["ie"].phase == p) for r in recs] for p in PHASES}
    acc_h = {p: [accumulated(r, r["ie"].phase == p) for r in recs if r["held"]] for p in PHASES}
    tot_t = sum(a[0] for p in PHASES for a in acc[p])
    tot_r = sum(a[1] for p in PHASES for a in acc[p])
    for p in PHASES:
        n = sum(int(np.sum(r["ie"].phase == p)) for r in recs)
        mt = sum(motion(r, r["ie"].phase == p)[0] for r in recs)
        mr = sum(motion(r, r["ie"].phase == p)[1] for r in recs)
        et, er = sum(a[0] for a in acc[p]), sum(a[1] for a in acc[p])
        L.append(f"| {p} | {n} | {mt:.1f} | {mr:.1f} | {et:.1f} | {100 * et / tot_t:.0f} % | "
                 f"{er:.1f} | {100 * er / tot_r:.0f} % | {sum(a[0] for a in acc_h[p]):.1f} | "
                 f"{sum(a[1] for a in acc_h[p]):.1f} |")
    # the steady phase's rotation: measured against predicted
    L += ["", "## The steady phase's net rotation: measured against the model's", "",
          "Per push, the net rotation over the steady phase, measured (Vicon) and predicted "
          "(one row at a time from the Vicon pose); pushes turning at least 3 deg. Ratio: "
          "measured / predicted (above 1: the object turns more than the model says).", "",
          "| push speed (mm/s) | pushes | turning 3 deg or more | median ratio | quartiles | "
          "turning more than the model | median accumulated error (deg) |",
          "|---:|---:|---:|---:|---|---:|---:|"]
    for v in sorted({r["v"] for r in recs}) + [None]:
        rs = [r for r in recs if v is None or r["v"] == v]
        rat, errs = [], []
        for r in rs:
            sel = r["ie"].phase == "steady"
            m, p = r["ie"].measured[sel, 2].sum(), r["ie"].predicted[sel, 2].sum()
            if abs(m) >= np.radians(3):
                rat.append(m / p if abs(p) > 1e-9 else np.inf)
                errs.append(np.degrees(abs(m - p)))
        q = np.percentile(rat, [25, 75]) if rat else [np.nan, np.nan]
        L.append(f"| {'all' if v is None else f'{v:g}'} | {len(rs)} | {len(rat)} | "
                 f"{f2(float(np.median(rat))) if rat else '-'} | {f2(q[0])}-{f2(q[1])} | "
                 f"{sum(1 for x in rat if x > 1)} | "
                 f"{f2(float(np.median(errs))) if errs else '-'} |")
    # one-row error relative to the motion, by stick / slide, moment arm, acceleration
    L += ["", "## The one-row error relative to the motion", "",
          "Sum of |one-row error| over sum of |Vicon step| (translation; rotation), over the "
          "rows of each kind in all pushes (the Vicon's own noise per row is part of it: "
          "compare kinds, not the level).", "",
          "| rows | count | motion (mm) | motion (deg) | translation error / motion | rotation "
          "error / motion |", "|---|---:|---:|---:|---:|---:|"]

    def row(label: str, pick) -> None:
        n, mt, mr, rt, rr = relative(recs, pick)
        L.append(f"| {label} | {n} | {mt:.1f} | {mr:.1f} | {rt:.2f} | {rr:.2f} |")

    def moving(r: dict) -> np.ndarray:
        return np.isin(r["ie"].phase, ("start", "steady", "end"))
    row("all pushing rows", moving)
    row("sticking (model, at the Vicon pose)", lambda r: moving(r) & (r["ie"].sticking > 0.5))
    row("sliding", lambda r: moving(r) & (r["ie"].sticking <= 0.5))
    for lo, hi in ((0.0, 0.3), (0.3, 0.6), (0.6, 10.0)):
        row(f"moment arm / c in [{lo:g}, {hi:g})",
            lambda r, lo=lo, hi=hi: moving(r) & (r["ie"].lever >= lo) & (r["ie"].lever < hi))

    def accel(r: dict) -> np.ndarray:
        v = r["ie"].speed
        dv = np.abs(np.gradient(v)) if len(v) > 1 else np.zeros_like(v)
        return dv / max(r["ie"].steady_speed, 1e-12)
    for lo, hi in ((0.0, 0.005), (0.005, 0.02), (0.02, 10.0)):
        row(f"probe acceleration in [{lo:g}, {hi:g}) x steady speed per row",
            lambda r, lo=lo, hi=hi: moving(r) & (accel(r) >= lo) & (accel(r) < hi))
    for p in ("start", "steady", "end"):
        row(f"phase {p}", lambda r, p=p: r["ie"].phase == p)
    # the limit surface per push
    costs = {r["name"]: grid_cost(r) for r in recs}
    ok = [r for r in recs if costs[r["name"]][REF] > 1e-9]
    norm = {r["name"]: costs[r["name"]] / costs[r["name"]][REF] for r in ok}
    bests = {n: best(G) for n, G in norm.items()}
    L += ["", "## The limit surface per push: c_scale and mu_c fitted to the drift", "",
          f"The model's open-loop drift over windows of {WINDOW} rows from the Vicon pose "
          "(weighted: rotation x c(uniform pressure)), on the grid c_scale "
          f"{', '.join(map(str, CS))} and mu_c {', '.join(map(str, MUS))}. Cost ratio: the "
          "summed squared drift with the values shown over that with the profiles' (1.05, 0.47); "
          "rms ratio its square root.", "",
          "| pushes | best c_scale: median (quartiles) | best mu_c: median (quartiles) | "
          "cost ratio at each push's own best: median |",
          "|---:|---|---|---:|"]
    cs_b = [CS[a] for a, _ in bests.values()]
    mu_b = [MUS[b] for _, b in bests.values()]
    own = [norm[n][bests[n]] for n in norm]

    def qtl(v: list[float]) -> str:
        a = np.percentile(v, [25, 50, 75])
        return f"{a[1]:.2f} ({a[0]:.2f}-{a[2]:.2f})"
    L.append(f"| {len(norm)} | {qtl(cs_b)} | {qtl(mu_b)} | {np.median(own):.2f} |")
    L += ["", "| values | chosen on | c_scale | mu_c | cost ratio: median over the pushes "
          "scored | rms ratio: median | pushes worse than with the profiles' |",
          "|---|---|---:|---:|---:|---:|---:|"]
    S = sum(norm.values())
    a, b = best(S)
    sc = [norm[n][a, b] for n in norm]
    L.append(f"| one for all (in-sample) | all pushes | {CS[a]} | {MUS[b]} | {np.median(sc):.2f} | "
             f"{np.median(np.sqrt(sc)):.2f} | {sum(x > 1 for x in sc)} of {len(sc)} |")
    groups = [("one per shape", sh, lambda r, sh=sh: r["shape"] == sh)
              for sh in sorted({r["shape"] for r in ok})]
    groups += [("one per probe speed", f"{v:g} mm/s", lambda r, v=v: r["v"] == v)
               for v in sorted({r["v"] for r in ok})]
    for values, on, member in groups:  # one value fitted in-sample on each group's pushes
        ns = [r["name"] for r in ok if member(r)]
        a, b = best(sum(norm[n] for n in ns))
        sc = [norm[n][a, b] for n in ns]
        L.append(f"| {values} (in-sample) | {on} ({len(ns)}) | {CS[a]} | {MUS[b]} | "
                 f"{np.median(sc):.2f} | {np.median(np.sqrt(sc)):.2f} | "
                 f"{sum(x > 1 for x in sc)} of {len(sc)} |")
    lo_v = []
    for r in ok:
        others = [o["name"] for o in ok if o["v"] == r["v"] and o["name"] != r["name"]]
        if others:
            lo_v.append(norm[r["name"]][best(sum(norm[n] for n in others))])
    L.append(f"| leave one push out, per probe speed | the other pushes at its speed | - | - | "
             f"{np.median(lo_v):.2f} | {np.median(np.sqrt(lo_v)):.2f} | "
             f"{sum(x > 1 for x in lo_v)} of {len(lo_v)} |")
    lo_sc = []
    for n in norm:
        a, b = best(S - norm[n])
        lo_sc.append(norm[n][a, b])
    L.append(f"| leave one push out | the other pushes | - | - | {np.median(lo_sc):.2f} | "
             f"{np.median(np.sqrt(lo_sc)):.2f} | {sum(x > 1 for x in lo_sc)} of {len(lo_sc)} |")
    if args.profiles:
        for h, other in (("A", "B"), ("B", "A")):
            f = args.profiles / f"profile_{h}.yaml"
            if not f.is_file():
                continue
            logs = {Path(p).parent.name.replace("motion_surface=abs_shape=", "")
                    for p in yaml.safe_load(f.read_text())["logs"]}
            cal = [n for n in norm if n in logs]
            test = [r["name"] for r in ok if r["held"] and r["name"] not in logs]
            if not cal or not test:
                continue
            a, b = best(sum(norm[n] for n in cal))
            sc = [norm[n][a, b] for n in test]
            prof = yaml.safe_load(f.read_text())
            L.append(f"| half {h}'s pushes (the truth-free profile there: c_scale "
                     f"{prof['c_scale']:.2f}, mu_c {prof['mu_c']:.2f}) | {len(cal)} pushes of "
                     f"{h}, scored on {other} | {CS[a]} | {MUS[b]} | {np.median(sc):.2f} | "
                     f"{np.median(np.sqrt(sc)):.2f} | {sum(x > 1 for x in sc)} of {len(sc)} |")
    # first half of a push predicting its second half
    sp = []
    for r in ok:
        m = len(r["grid"][0, 0])
        if m < 4:
            continue
        first, second = np.arange(m) < m // 2, np.arange(m) >= m // 2
        G1, G2 = grid_cost(r, first), grid_cost(r, second)
        if G2[REF] <= 1e-9:
            continue
        sp.append((G2[best(G1)] / G2[REF], G2[best(G2)] / G2[REF]))
    if sp:
        sp = np.array(sp)
        L.append(f"| the push's own first half | {len(sp)} pushes, scored on their second half "
                 f"| - | - | {np.median(sp[:, 0]):.2f} | {np.median(np.sqrt(sp[:, 0])):.2f} | "
                 f"{int(np.sum(sp[:, 0] > 1))} of {len(sp)} |")
        L.append(f"| the second half's own best (in-sample) | the same | - | - | "
                 f"{np.median(sp[:, 1]):.2f} | {np.median(np.sqrt(sp[:, 1])):.2f} | "
                 f"{int(np.sum(sp[:, 1] > 1))} of {len(sp)} |")
    if args.truthfree:
        L += ["", "## Truth-free contact detection: rows held still as losses", "",
              "Rows inside the push that the truth-free import marks without contact (a "
              "contact loss: the model holds the object still), the Vicon's motion over them "
              "against the whole push's, and the Vicon's motion after the last contact (not "
              "scored: the knots end there).", "",
              "| push | loss rows | Vicon motion over them (mm / deg) | the push's (mm / deg) | "
              "rows after the last contact | Vicon motion there (mm) |",
              "|---|---:|---|---|---:|---:|"]
        seen = set()
        for t in args.truthfree:
            for d in sorted(p for p in t.iterdir() if (p / "contacts.csv").is_file()):
                lr = loss_rows(d)
                if lr is None or lr["name"] in seen:
                    continue
                seen.add(lr["name"])
                L.append(f"| {lr['name']} | {lr['rows']} | {lr['loss_mm']:.1f} / "
                         f"{lr['loss_deg']:.1f} | {lr['push_mm']:.1f} / {lr['push_deg']:.1f} | "
                         f"{lr['after_rows']} | {lr['after_mm']:.1f} |")
    L += ["", "## Per push (held-out pushes marked *)", "",
          "Steady speed (mm/s), rows per phase (static / start / steady / end / loss), the "
          "accumulated error per phase (deg; start / steady / end / loss), the steady phase's "
          "net rotation measured and predicted (deg), the share of pushing rows the model "
          "sticks, the push's own best (c_scale, mu_c) and its window rms ratio.", "",
          "| push | speed | rows | accumulated error (deg) | steady rotation: Vicon / model | "
          "sticking | own best | rms ratio |", "|---|---:|---|---|---|---:|---|---:|"]
    for r in recs:
        ie = r["ie"]
        rows = " / ".join(str(int(np.sum(ie.phase == p))) for p in PHASES)
        err = " / ".join(f"{accumulated(r, ie.phase == p)[1]:.1f}"
                         for p in ("start", "steady", "end", "loss"))
        st = ie.phase == "steady"
        push = np.isin(ie.phase, ("start", "steady", "end")) & np.isfinite(ie.sticking)
        own_b = bests.get(r["name"])
        L.append(f"| {r['name']}{' *' if r['held'] else ''} | {ie.steady_speed * 250:.0f} | "
                 f"{rows} | {err} | {np.degrees(ie.measured[st, 2].sum()):.1f} / "
                 f"{np.degrees(ie.predicted[st, 2].sum()):.1f} | "
                 f"{f2(float(np.mean(ie.sticking[push] > 0.5))) if push.any() else '-'} | "
                 + (f"({CS[own_b[0]]}, {MUS[own_b[1]]}) | "
                    f"{np.sqrt(norm[r['name']][own_b]):.2f} |" if own_b else "- | - |"))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(L) + "\n", encoding="utf-8")


if __name__ == "__main__":
    sys.exit(main())
