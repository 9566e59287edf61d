"""Probe-radius search: the believed probe radius refined by the solve's own cost.

Why: contacts re-derived from the probe centre with a wrong radius shift the outline by the
error, and geometry alone cannot tell the two apart (an offset outline fits them as well).
The mechanics can: the pushes' moment arms and c change with the offset, and the final cost
of the solve is clearly curved in the believed radius (results/imperfect.md, square,
T = 250, true 5 mm: cost 9.7 at 4.5 mm, 2.8 at 4.75, 4.1 at 5.0, 42 at 5.5, 135 at 6.0). A
golden-section search over the radius, each evaluation a solve warm-started from the best so
far, picks the radius the data like best. The cost's minimum is not exactly at the truth
(there: between 4.75 and 5.0 mm), so it pays when the radius may be off by more than about
0.2 mm.
"""

from __future__ import annotations

import math
from collections.abc import Callable

GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0  # 0.618...


def golden_section(
    f: Callable[[float], float], lo: float, hi: float, tol: float
) -> tuple[float, list[tuple[float, float]]]:
    """Minimiser of a unimodal ``f`` on [lo, hi] to within ``tol``, and every (x, f(x)) tried.

    Each step keeps the bracket whose inner point is lower; one new evaluation a step.
    """
    if not hi > lo:
        raise ValueError(f"golden_section: need lo < hi, got [{lo}, {hi}]")
    if not tol > 0:
        raise ValueError(f"golden_section: need tol > 0, got {tol}")
    tried: list[tuple[float, float]] = []

    def ev(x: float) -> float:
        y = float(f(x))
        tried.append((x, y))
        return y

    a, b = lo, hi
    c, d = b - GOLDEN * (b - a), a + GOLDEN * (b - a)
    fc, fd = ev(c), ev(d)
    while b - a > tol:
        if fc <= fd:
            b, d, fd = d, c, fc
            c = b - GOLDEN * (b - a)
            fc = ev(c)
        else:
            a, c, fc = c, d, fd
            d = a + GOLDEN * (b - a)
            fd = ev(d)
    best = min(tried, key=lambda t: t[1])
    return best[0], tried
