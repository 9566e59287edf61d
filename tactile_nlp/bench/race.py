"""Where the time to a given G goes, solver by solver, from one bench run's records.

``tactile-nlp bench`` measures each solver's time until an iterate of its last stage has
G <= 0.05 mm (its G trace). This splits that time into the stages before the last (the
coarse solve), the last stage's build and the last stage's iterations until that G, with
the last stage's time per iteration: whether a solver is ahead by its iterations or by what
an iteration costs. A record without a G trace (a structured solve that fell back to IPOPT)
counts its whole run instead. Units: seconds on the bench's clock (CPU or wall, as the run says).
"""

from __future__ import annotations

from typing import Any

from tactile_nlp.bench.report import G_TARGET_MM, PEER_SOLVERS


def split(r: dict[str, Any]) -> dict[str, Any] | None:
    """One record's time split (None for a record without a result)."""
    if "build_solve_s" not in r:
        return None
    solver = r["config"]["solver"]
    if solver in PEER_SOLVERS:
        last = r.get("last_stage")
        if last is None:
            return None
        build, solve, iters = last["build_s"], last["solve_s"], last["iterations"]
        reach = next((i for i, (_, g) in enumerate(last["trace"]) if g <= G_TARGET_MM), None)
        iters_to_g = None if reach is None else reach + 1
    else:
        build = r["symbolic_s"] + r["nlpsol_s"]
        solve, iters = r["last_stage_solve_s"], r["last_stage_iterations"]
        iters_to_g = None
    earlier = r["build_solve_s"] - build - solve
    to_g = r.get("time_to_G_s")
    return {
        "label": r["label"], "T": r["config"]["T"], "solver": solver,
        "earlier_s": earlier, "build_s": build, "iterations": iters,
        "s_per_iteration": solve / max(iters, 1), "solve_s": solve,
        "to_G_in_last_s": None if to_g is None else to_g - earlier - build,
        "iterations_to_G": iters_to_g, "time_to_G_s": to_g,
        "whole_s": r["build_solve_s"], "G_mm": r.get("G_mm"),
    }


def _f(v: float | None, spec: str = ".2f") -> str:
    return "-" if v is None else format(v, spec)


def table(records: list[dict[str, Any]]) -> str:
    """Markdown: per T, each solver's split, the fastest to G first."""
    rows = [s for s in (split(r) for r in records) if s is not None]
    out = [f"| case | earlier stages s | last stage build s | last stage iterations "
           f"(s each) | of them until G <= {G_TARGET_MM} mm (s) | time to G s | whole run s "
           "| final G mm |", "|---|---:|---:|---:|---:|---:|---:|---:|"]
    for t in sorted({s["T"] for s in rows}):
        here = [s for s in rows if s["T"] == t]
        here.sort(key=lambda s: s["time_to_G_s"] if s["time_to_G_s"] is not None
                  else s["whole_s"])
        for s in here:
            until = ("-" if s["to_G_in_last_s"] is None else
                     f"{_f(s['iterations_to_G'], 'd')} ({s['to_G_in_last_s']:.2f})"
                     if s["iterations_to_G"] is not None else f"({s['to_G_in_last_s']:.2f})")
            out.append(
                f"| {s['label']} | {s['earlier_s']:.2f} | {s['build_s']:.2f} | "
                f"{s['iterations']} ({s['s_per_iteration']:.3f}) | {until} | "
                f"{_f(s['time_to_G_s'])} | {s['whole_s']:.2f} | {_f(s['G_mm'], '.4f')} |")
    return "\n".join(out)


def leads(records: list[dict[str, Any]]) -> list[str]:
    """Per T: the fastest peer to G against IPOPT hard's and the structured solver's time to
    G (a record without one: its whole run, an upper bound of its time to G)."""
    rows = [s for s in (split(r) for r in records) if s is not None]
    lines = []
    for t in sorted({s["T"] for s in rows}):
        peers = [s for s in rows if s["T"] == t and s["solver"] in PEER_SOLVERS
                 and s["time_to_G_s"] is not None]
        if not peers:
            continue
        best = min(peers, key=lambda s: s["time_to_G_s"])
        for s in rows:
            if s["T"] != t or s["solver"] not in ("ipopt", "structured") or \
                    "soft" in s["label"]:
                continue
            mine = s["time_to_G_s"] if s["time_to_G_s"] is not None else s["whole_s"]
            what = "time to G" if s["time_to_G_s"] is not None else "whole run"
            lines.append(f"T={t:,}: {s['label']} ({what} {mine:.2f} s) against the fastest "
                         f"peer, {best['label']} (time to G {best['time_to_G_s']:.2f} s): "
                         f"{best['time_to_G_s'] / mine:.2f}x as fast")
    return lines


def ceres_lines(records: list[dict[str, Any]]) -> list[str]:
    """The native Ceres peer's own account of its last stage (Ceres's summary: wall
    seconds) beside the bench's (its clock)."""
    lines = []
    for r in records:
        x = r.get("peer_extra") or {}
        if r["config"]["solver"] != "ceres_c" or "ceres_linear_solver_s" not in x:
            continue
        last = r["last_stage"]
        lines.append(
            f"{r['label']}, last stage: {last['iterations']} iterations, solve "
            f"{last['solve_s']:.2f} s, of it {last['callback_s']:.2f} s in the compiled "
            f"residual blocks' evaluation passes (bench clock); Ceres's summary (wall): "
            f"residuals {x['ceres_residual_s']:.2f} s, Jacobians {x['ceres_jacobian_s']:.2f} s, "
            f"linear solver {x['ceres_linear_solver_s']:.2f} s, minimizer "
            f"{x['ceres_minimizer_s']:.2f} s")
    return lines
