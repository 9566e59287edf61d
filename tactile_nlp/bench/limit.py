"""How far a solve is from its limit: per configuration, the measured time per iteration
beside an estimated floor (one derivative pass plus the flops of a structure-aware KKT
factorisation at this machine's measured rate for small dense blocks).

The floor's factorisation: the KKT matrix of the hard-motion NLP is block-banded along the
pose chain (each knot's 3 pose variables and 3 motion multipliers, blocks of 6) with a
dense border of the 2N shape variables and the free globals (``border``). Eliminating the
chain block by block and keeping the border to the end costs per knot about 6^3 (the
block), 2 x 6^2 x border (the border's updates) and 6 x border^2 (its Schur complement)
flop. The derivative pass is the measured time of one evaluation of the compiled
derivative function (``nlp_grad_f``, which fills every derivative of an iterate).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from tactile_nlp.base import clock

BLOCK = 6  # pose (3) + its motion multipliers (3)


def kkt_floor_flops(n_knots: int, border: int) -> float:
    """Flops of one structure-aware factorisation of the KKT matrix (see the module)."""
    b = float(border)
    return float(n_knots) * (BLOCK**3 + 2 * BLOCK**2 * b + BLOCK * b * b)


def dense_flop_rate(n: int = 22, batch: int = 2000, repeats: int = 5) -> float:
    """This machine's rate (flop/s) for the floor's kind of work: Cholesky factorisations of
    ``batch`` small dense blocks of size n (a knot's block of 6 with a border of 16), n^3 / 3
    flop each, best of ``repeats``. (A large dense factorisation runs 10-30 times faster per
    flop and would make the floor unreachably low.)"""
    rng = np.random.default_rng(0)
    a = rng.standard_normal((batch, n, n))
    spd = a @ a.transpose(0, 2, 1) + n * np.eye(n)
    best = np.inf
    for _ in range(repeats):
        t0 = clock.now()  # the bench's clock (wall or CPU), as the rest of a record
        np.linalg.cholesky(spd)
        best = min(best, clock.now() - t0)
    return batch * n**3 / 3.0 / best


def limit_row(rec: dict[str, Any]) -> dict[str, float] | None:
    """Measured and floor seconds per iteration of an IPOPT record's last stage, or None
    (no last-stage iterations, derivative calls or flop rate recorded)."""
    rate = rec.get("flop_rate") or 0.0
    it = rec.get("last_stage_iterations") or 0
    calls = rec.get("derivative_calls") or 0
    if it <= 0 or calls <= 0 or rate <= 0 or "last_stage_solve_s" not in rec:
        return None
    derivative = (rec.get("timing") or {}).get("nlp_grad_f", 0.0) / calls
    factor = kkt_floor_flops(rec["knots"], 2 * rec["config"]["N"] + rec.get("n_globals", 0))
    floor = derivative + factor / rate
    measured = rec["last_stage_solve_s"] / it
    return {"measured": measured, "derivative": derivative, "factor": factor / rate,
            "floor": floor, "gap": measured / floor, "rate": rate}


def limit_table(records: list[dict[str, Any]]) -> str:
    """Markdown: per IPOPT configuration, the last stage's s/iter beside the floor."""
    head = ("The limit (last IPOPT stage; floor = one derivative pass, measured, + the "
            "structure-aware KKT factorisation's flops at the worker's rate for Cholesky "
            "factorisations of 22 x 22 blocks; "
            "tactile_nlp/bench/limit.py):\n\n"
            "| case | T | measured s/iter | derivative pass s | Gflop/s | factorisation "
            "floor s | floor s/iter | measured / floor |\n"
            "|---|---:|---:|---:|---:|---:|---:|---:|")
    rows = [head]
    for r in records:
        if r["config"]["solver"] != "ipopt":
            continue
        lim = limit_row(r)
        if lim is None:
            continue
        rows.append(f"| {r['label']} | {r['knots']} | {lim['measured']:.4f} | "
                    f"{lim['derivative']:.4f} | {lim['rate'] / 1e9:.1f} | {lim['factor']:.4f} | "
                    f"{lim['floor']:.4f} | "
                    f"{lim['gap']:.1f}x |")
    return "\n".join(rows)
