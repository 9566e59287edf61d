"""The tables and summary lines of ``tactile-nlp bench`` (results/benchmarks.md), from the
records its workers return (:mod:`tactile_nlp.bench.runner`).

Every ratio is of two rows of the same run (compare ratios measured together: absolute
seconds drift on a shared machine). The peers' time to a given G comes from their G trace
(:meth:`tactile_nlp.bench.peers.base.PeerResult.time_to_G`), IPOPT's and the structured
solver's from their iterates (:class:`tactile_nlp.bench.trace.IterationTrace`), all without
the G evaluations.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from tactile_nlp.base.fileio import write_text_atomic
from tactile_nlp.bench.limit import limit_table

G_TARGET_MM = 0.05  # the accuracy the peers race to (IPOPT hard reaches 0.039-0.040 mm)
PEER_SOLVERS = ("trf", "gtsam", "ceres", "symforce", "ceres_c", "gtsam_c")
PROFILED = ("nlp_f", "nlp_g", "nlp_grad_f", "nlp_jac_g", "nlp_hess_l")
TARGETS = {"10000/400": 2.0, "100000/10000": 12.0, "simulate/400": 2.0, "memory_mb": 1024.0}


def fit_exponent(ts: list[float], seconds: list[float]) -> float:
    """Least-squares slope of log(seconds) against log(T): time ~ T^slope."""
    if len(ts) < 2:
        return float("nan")
    slope, _ = np.polyfit(np.log(np.asarray(ts, float)), np.log(np.asarray(seconds, float)), 1)
    return float(slope)


def _fmt(v: Any, spec: str) -> str:
    return "-" if v is None else format(v, spec)


def _is_variant(c: dict[str, Any]) -> bool:
    return bool(c["overrides"]) or c.get("threads", 1) != 1 or c.get("stiff", 1.0) != 1.0


def table(records: list[dict[str, Any]]) -> str:
    """Markdown table of the solver records (iter: IPOPT iterations, a peer's own)."""
    head = ("| case | T | build s | solve s | build+solve s | iter | s/iter | peak MB | G mm "
            "| status | earlier stages |\n|---|---:|---:|---:|---:|---:|---:|---:|---:|---|---|")
    rows = [head]
    for r in records:
        if r["config"]["solver"] == "simulate":
            continue
        status = str(r.get("status", ""))[:48].replace("|", "/")
        rows.append(
            f"| {r['label']} | {r.get('knots', '-')} | {_fmt(r.get('build_s'), '.2f')} | "
            f"{_fmt(r.get('solve_s'), '.2f')} | {_fmt(r.get('build_solve_s'), '.2f')} | "
            f"{r.get('iterations', '-')} | {_fmt(r.get('s_per_iter'), '.3f')} | "
            f"{_fmt(r.get('maxrss_mb'), '.0f')} | {_fmt(r.get('G_mm'), '.4f')} | {status} | "
            f"{'; '.join(r.get('stages', [])) or '-'} |"
        )
    return "\n".join(rows)


def peer_table(records: list[dict[str, Any]]) -> str:
    """The peers: time to G <= G_TARGET_MM, best G, and where their time went."""
    head = (f"| peer | T | build+solve s | time to G <= {G_TARGET_MM} mm s | best G mm (at s) "
            "| final G mm | iterations | evaluations | in callbacks s | of which CasADi s "
            "| the peer's own s | status |\n"
            "|---|---:|---:|---:|---|---:|---:|---:|---:|---:|---:|---|")
    rows = [head]
    for r in records:
        if r["config"]["solver"] not in PEER_SOLVERS:
            continue
        if "build_solve_s" not in r:
            rows.append(f"| {r['label']} | {r['config']['T']} | - | - | - | - | - | - | - | - "
                        f"| - | {str(r.get('status', ''))[:90]} |")
            continue
        best = r.get("best_G")
        best_txt = "-" if not best else f"{best[1]:.4f} ({best[0]:.2f})"
        own = r["solve_s"] - r["callbacks_s"]
        rows.append(
            f"| {r['label']} | {r['knots']} | {r['build_solve_s']:.2f} | "
            f"{_fmt(r.get('time_to_G_s'), '.2f')} | {best_txt} | {_fmt(r.get('G_mm'), '.4f')} | "
            f"{r.get('peer_iterations', '-')} | {r.get('evaluations', '-')} | "
            f"{r['callbacks_s']:.2f} | {r['model_s']:.2f} | {own:.2f} | "
            f"{str(r.get('status', ''))[:48].replace('|', '/')} |")
    return "\n".join(rows)


def profile_table(records: list[dict[str, Any]]) -> str:
    """Where the time goes: earlier stages (the coarse solve), then the last IPOPT stage's
    build, IPOPT's wall time per callback (nlp_grad_f: the one derivative evaluation per
    iterate; jac_g and hess_l are cache reads), the rest of its solve (IPOPT's own work,
    mostly MUMPS) and its solve."""
    head = ("Profile (s): `earlier`: the stages before the last (the coarse solve); the "
            "rest of the last IPOPT stage: build, callbacks (`nlp_grad_f` holds the one "
            "derivative evaluation per iterate, `nlp_jac_g` and `nlp_hess_l` are cache "
            "reads), `rest`: IPOPT's own work, mostly the MUMPS factorisation:\n\n"
            "| case | build | " + " | ".join(PROFILED) + " | rest | solve | earlier |\n|---|"
            + "---:|" * (len(PROFILED) + 4))
    rows = [head]
    for r in records:
        t = r.get("timing") or {}
        if r["config"]["solver"] != "ipopt" or "last_stage_solve_s" not in r:
            continue
        parts = [t.get(k, 0.0) for k in PROFILED]
        solve = r["last_stage_solve_s"]
        build = r["symbolic_s"] + r["nlpsol_s"]
        earlier = r.get("build_solve_s", build + solve) - build - solve
        rows.append(f"| {r['label']} | {build:.2f} | "
                    + " | ".join(f"{v:.3f}" for v in parts)
                    + f" | {solve - sum(parts):.3f} | {solve:.3f} | {earlier:.2f} |")
    return "\n".join(rows)


def exponents(records: list[dict[str, Any]]) -> dict[str, float]:
    """Growth exponent of build+solve time in T, per solver/motion at N = 8."""
    out: dict[str, float] = {}
    groups: dict[str, tuple[list[float], list[float]]] = {}
    for r in records:
        c = r["config"]
        if c["solver"] == "simulate" or c["N"] != 8 or _is_variant(c) or "build_solve_s" not in r:
            continue
        ts, ss = groups.setdefault(f"{c['solver']} {c['motion']}", ([], []))
        ts.append(r["knots"])
        ss.append(r["build_solve_s"])
    for k, (ts, ss) in groups.items():
        if len(ts) >= 2:
            out[k] = fit_exponent(ts, ss)
    return out


def _find(records: list[dict[str, Any]], **want: Any) -> dict[str, Any] | None:
    for r in records:
        c = r["config"]
        if all(c.get(k, {"threads": 1, "stiff": 1.0}.get(k)) == v for k, v in want.items()) \
                and not c["overrides"] and "build_solve_s" in r:
            return r
    return None


def ratio_lines(records: list[dict[str, Any]]) -> list[str]:
    """The scale targets as ratios of rows of this run (hard motion, N = 8), for IPOPT and,
    where the run has them, the structured solver; and the structured solver against IPOPT
    at each T."""
    lines = []
    rows = {}
    for solver, name in (("ipopt", "IPOPT"), ("structured", "structured")):
        hard = {c: _find(records, solver=solver, motion="hard", N=8, T=c, threads=1,
                         stiff=1.0) for c in (400, 10000, 100000)}
        rows[solver] = hard
        for big, small, key in ((10000, 400, "10000/400"), (100000, 10000, "100000/10000")):
            a, b = hard[big], hard[small]
            if a and b:
                ratio = a["build_solve_s"] / b["build_solve_s"]
                lines.append(
                    f"T={big:,} / T={small:,} build+solve ({name} hard, N = 8): "
                    f"{a['build_solve_s']:.2f} / {b['build_solve_s']:.2f} s = **{ratio:.1f}x** "
                    f"(target <= {TARGETS[key]:g}x: "
                    f"{'met' if ratio <= TARGETS[key] else 'not met'})")
        if hard[100000] and "maxrss_mb" in hard[100000]:
            mb, cap = hard[100000]["maxrss_mb"], TARGETS["memory_mb"]
            lines.append(f"T=100,000 peak memory ({name} hard): **{mb:,.0f} MB** (target < "
                         f"{cap:,.0f} MB: {'met' if mb < cap else 'not met'})")
    for t in (400, 10000, 100000):
        a, b = rows["structured"][t], rows["ipopt"][t]
        if a and b:
            lines.append(
                f"T={t:,} structured against IPOPT (hard, N = 8): build+solve "
                f"{a['build_solve_s']:.2f} / {b['build_solve_s']:.2f} s = "
                f"**{a['build_solve_s'] / b['build_solve_s']:.2f}x**, G "
                f"{_fmt_g(a.get('G_mm'))} / {_fmt_g(b.get('G_mm'))} mm, cost "
                f"{a.get('cost', float('nan')):.6g} / {b.get('cost', float('nan')):.6g}")
    hard = rows["ipopt"]
    sim = next((r for r in records if r["config"]["solver"] == "simulate"
                and "simulate_s" in r), None)
    if sim and hard[400]:
        ratio = sim["simulate_s"] / hard[400]["build_solve_s"]
        lines.append(
            f"simulating the {sim['rows']:,} steps of the problem (a fresh process, CasADi "
            f"functions built included): {sim['simulate_s']:.3f} s = **{ratio:.2f}x** the T=400 "
            f"build+solve (target <= {TARGETS['simulate/400']:g}x: "
            f"{'met' if ratio <= TARGETS['simulate/400'] else 'not met'})")
    return lines


def structured_table(records: list[dict[str, Any]]) -> str:
    """Where the structured solver's time goes in its last stage: the evaluations of the
    terms (with Jacobians, and values only for the line search and the second-order
    correction) and the KKT work (assembly, band factorisation, border)."""
    lines = ["Structured solver, last stage (`eval`: the terms' evaluations, `KKT`: assembly, "
             "band factorisation and border; s):", "",
             "| case | iterations | Jacobian evaluations | value evaluations | eval s | KKT s "
             "| solve s | fell back to IPOPT |", "|---|---:|---:|---:|---:|---:|---:|---|"]
    for r in records:
        st = r.get("structured")
        if r["config"]["solver"] != "structured" or not st:
            continue
        lines.append(
            f"| {r['label']} | {r.get('last_stage_iterations', '-')} | "
            f"{st.get('jacobian_evaluations', '-')} | {st.get('value_evaluations', '-')} | "
            f"{_fmt(st.get('t_eval_s'), '.2f')} | {_fmt(st.get('t_kkt_s'), '.2f')} | "
            f"{_fmt(r.get('last_stage_solve_s'), '.2f')} | "
            f"{st.get('structured_status') or 'no'} |")
    return "\n".join(lines)


def _fmt_g(v: float | None) -> str:
    return "-" if v is None else f"{v:.4f}"


def peer_summary(records: list[dict[str, Any]]) -> list[str]:
    """Per peer row: its time to G <= G_TARGET_MM (or its best G) against IPOPT hard's at
    the same T, N and threads, and its whole run against IPOPT on the same cost (the soft
    row with the same motion weights)."""
    lines = []
    for r in records:
        c = r["config"]
        if c["solver"] not in PEER_SOLVERS or "build_solve_s" not in r:
            continue
        hard = _find(records, solver="ipopt", motion="hard", T=c["T"], N=c["N"],
                     threads=c.get("threads", 1), stiff=1.0)
        same = _find(records, solver="ipopt", motion="soft", T=c["T"], N=c["N"],
                     threads=c.get("threads", 1), stiff=c.get("stiff", 1.0))
        structured = _find(records, solver="structured", motion="hard", T=c["T"], N=c["N"],
                           threads=c.get("threads", 1), stiff=1.0)
        reach = r.get("time_to_G_s")
        if reach is not None:
            got = f"G <= {G_TARGET_MM} mm after {reach:.2f} s"
        else:
            best = r.get("best_G")
            got = (f"never G <= {G_TARGET_MM} mm (best {best[1]:.4f} mm at {best[0]:.2f} s)"
                   if best else "no G trace")
        for o in (hard, same, structured):
            if o is None:
                continue
            both = o is not same and reach is not None and o.get("time_to_G_s") is not None
            mine, theirs = ((reach, o["time_to_G_s"]) if both
                            else (r["build_solve_s"], o["build_solve_s"]))
            what = "time to G" if both else "whole runs"
            lines.append(
                f"peer {r['label']}: {got}, whole run {r['build_solve_s']:.2f} s, final G "
                f"{r['G_mm']:.4f} mm vs {o['label']}: "
                + (f"G <= {G_TARGET_MM} mm after {o['time_to_G_s']:.2f} s, " if both else "")
                + f"whole run {o['build_solve_s']:.2f} s, G {o['G_mm']:.4f} mm: "
                f"{'structured' if o is structured else 'IPOPT'} {mine / theirs:.1f}x faster "
                f"({what})")
    return lines


PEER_TARGETS = {400: 1.0, 10000: 3.0}  # IPOPT hard's lead in time to G: ahead, 3x


def race_lines(records: list[dict[str, Any]]) -> list[str]:
    """Per peer T: IPOPT hard's and the structured solver's time to G <= G_TARGET_MM against
    the fastest peer row's (any peer, any stiffness) that reaches it, with the target lead of
    PEER_TARGETS."""
    lines = []
    for t in sorted({r["config"]["T"] for r in records
                     if r["config"]["solver"] in PEER_SOLVERS}):
        peers = [r for r in records if r["config"]["solver"] in PEER_SOLVERS
                 and r["config"]["T"] == t and r.get("time_to_G_s") is not None]
        for solver, name, short in (("ipopt", "IPOPT hard", "IPOPT"),
                                    ("structured", "the structured solver", "structured")):
            hard = _find(records, solver=solver, motion="hard", T=t, N=8, threads=1,
                         stiff=1.0)
            if hard is None or hard.get("time_to_G_s") is None or not peers:
                continue
            best = min(peers, key=lambda r: r["time_to_G_s"])
            lead = best["time_to_G_s"] / hard["time_to_G_s"]
            want = PEER_TARGETS.get(t)
            verdict = "" if want is None else (
                f" (target {'ahead' if want == 1.0 else f'>= {want:g}x'}: "
                f"{'met' if lead >= want and (want > 1.0 or lead > 1.0) else 'not met'})")
            lines.append(f"T={t:,}: {name} reaches G <= {G_TARGET_MM} mm after "
                         f"{hard['time_to_G_s']:.2f} s, the fastest peer ({best['label']}) "
                         f"after {best['time_to_G_s']:.2f} s: {short} **{lead:.2f}x** "
                         f"faster{verdict}")
    return lines


def write_markdown(path: Path, payload: dict[str, Any]) -> None:
    """results/benchmarks.md: command, machine and load, tables, ratios, exponents, peers,
    profile (the notes section below the marker line is kept across runs)."""
    m = payload["machine"]
    marker = "<!-- notes: kept across bench runs -->"
    notes = ""
    if path.exists():
        old = path.read_text()
        if marker in old:
            notes = old.split(marker, 1)[1]
    recs = payload["records"]
    load = payload.get("load", {})
    sims = ", ".join(f"{rows:,} steps {s:.1f} s" for rows, s in payload["simulate_s"].items())
    body = [
        "# Benchmarks (square, noiseless, mode PS)",
        "",
        f"Command: `{payload['command']}`",
        "",
        f"Machine: {m['cpu']}, {m['cores']} cores, {m['platform']}; Python {m['python']}, "
        f"CasADi {m['casadi']}, NumPy {m['numpy']}, SciPy {m['scipy']}"
        + "".join(f", {k} {v}" for k, v in m.get("peers", {}).items()) + "; "
        f"{m.get('blas_threads', '-')} BLAS/OpenMP thread(s) per worker. "
        f"Load average (1 min) {_fmt(load.get('start'), '.2f')} at the start, "
        f"{_fmt(load.get('end'), '.2f')} at the end.",
        "",
        f"The logs were simulated once each ({sims}; not counted). T <= 10,000 knots come "
        "from the problem's 10,000-step log, subsampled; T = 100,000 from the same push "
        "sampled 10 times as often (100,000 steps of a tenth of the length, the probe pushes "
        "scaled alike: the 400 s log at 250 Hz instead of 25 Hz), every sample a knot. Each "
        "row is a fresh subprocess; build = symbolic + nlpsol; peak MB = the peak resident "
        "memory of that subprocess (VmHWM; includes the interpreter and the loaded log)."
        + (" Times are each worker's CPU seconds (`--clock cpu`: the build, the solves, "
           "the peers' callbacks and their time to G alike), not wall seconds."
           if payload.get("clock") == "cpu" else ""),
        "",
        table(recs),
        "",
    ]
    body += [f"- {line}" for line in ratio_lines(recs)]
    for k, v in payload["exponents"].items():
        body.append(f"- growth exponent of build+solve time in T ({k}, N = 8): **{v:.2f}**")
    body += ["", "Peers (same residuals, same start, same run; stiff: K and L multiplied):",
             "", peer_table(recs), ""]
    body += [f"- {line}" for line in payload.get("skipped", [])]
    body += [f"- {line}" for line in payload["peer"]]
    body += [f"- {line}" for line in race_lines(recs)]
    body += ["", profile_table(recs), "", structured_table(recs), "", limit_table(recs), "",
             marker]
    write_text_atomic(path, "\n".join(body) + (notes if notes else "\n"))
