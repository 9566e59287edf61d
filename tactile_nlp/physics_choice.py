"""Which estimate of the physics to keep: never one that costs more than the prior's, and
the prior where the data do not identify a quantity.

Estimating c and mu_c from the paper's guess can end in a far worse minimum than the same
solve with the physics known: on a 4,000-step simulated square (1.5 revolutions) the free
solve stopped at cost 2,967 (G 2.83 mm, "Solved_To_Acceptable_Level"), the solve with the
prior physics at cost 2.19 (G 0.021 mm). The stage that estimates the physics
(:class:`tactile_nlp.stages.FreeC`) therefore starts from the solve with the prior physics
and compares costs: the free problem at the prior solution has exactly the prior solution's
cost (every prior term is zero there), so a free solve that ends above it is no
improvement and the prior solution is returned instead.

A quantity is *identified* when its posterior standard deviation at the free solution
(:mod:`tactile_nlp.uncertainty`, the prior included) is below :data:`IDENTIFIED_RATIO`
times its prior's: the data then carry at least three times the prior's information about
it. Otherwise its value comes from the prior and a local minimum, not from the data, and it
is held at the believed value with a warning. Units: c and the probe offset in mm, mu_c
without unit.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from tactile_nlp.mechanics import limit_surface_c

if TYPE_CHECKING:
    from tactile_nlp.pipeline import Estimate
    from tactile_nlp.problem import Problem

IDENTIFIED_RATIO = 0.5  # posterior sd below this x the prior's: the data identify it
COST_RTOL = 1e-9  # a cost above another by more than this (relative): above it
GLOBAL_OF = {"c": "c", "mu_c": "mu", "probe_offset": "probe_offset"}  # layout names


def prior_sd(problem: Problem, quantity: str, shape: np.ndarray) -> float:
    """The prior standard deviation of an estimated physics quantity (inf: no prior): c's is
    relative to c_scale x c(uniform pressure) of ``shape``, so in mm here."""
    w = problem.estimation.weights
    weight = {"c": w.c_prior, "mu_c": w.mu_prior, "probe_offset": w.offset_prior}[quantity]
    if weight <= 0:
        return math.inf
    sd = 1.0 / math.sqrt(weight)
    if quantity == "c":
        sd *= problem.estimation.physics.c_scale * float(limit_surface_c(shape))
    return sd


def posterior_sds(e: Estimate, problem: Problem) -> dict[str, float]:
    """The posterior standard deviation of each free physics quantity of ``e`` (by its
    settings name). Raises ValueError where the posterior cannot be computed."""
    from tactile_nlp import uncertainty

    lay = e.nlp.layout
    post = uncertainty.posterior(e.nlp, e.solve.x, e.p, e.lbx, e.ubx,
                                 problem.estimation.uncertainty.noise)
    out = {}
    for q, g in GLOBAL_OF.items():
        if g in lay.globals:
            var = float(post.covariance(np.array([lay.global_index(g)]))[0, 0])
            out[q] = math.sqrt(max(var, 0.0))
    return out


def unidentified(e: Estimate, problem: Problem, quantities: list[str]
                 ) -> tuple[list[str], dict[str, tuple[float, float]], str | None]:
    """The ``quantities`` the data do not identify at ``e`` (posterior sd not below
    IDENTIFIED_RATIO x the prior's), each quantity's (posterior sd, prior sd), and why the
    test could not be made (None: it was)."""
    try:
        post = posterior_sds(e, problem)
    except (ValueError, np.linalg.LinAlgError) as exc:
        return [], {}, str(exc)
    sds = {q: (post[q], prior_sd(problem, q, e.shape)) for q in quantities if q in post}
    weak = [q for q, (s, s0) in sds.items()
            if not (np.isfinite(s) and s < IDENTIFIED_RATIO * s0)]
    return weak, sds, None


def cost(e: Estimate) -> float:
    """The estimate's final cost (inf where it is not finite)."""
    f = float(e.solve.f)
    return f if np.isfinite(f) else math.inf


def above(e: Estimate, ref: Estimate) -> bool:
    """``e`` costs more than ``ref`` (beyond rounding)."""
    return cost(e) > cost(ref) + COST_RTOL * max(1.0, abs(cost(ref)))


def lowest(candidates: list[Estimate], usable: Any) -> Estimate | None:
    """The candidate of least cost among those ``usable(e)`` accepts (None: none)."""
    ok = [e for e in candidates if usable(e) and np.isfinite(cost(e))]
    return min(ok, key=cost) if ok else None


def not_identified_warning(weak: list[str], sds: dict[str, tuple[float, float]],
                           problem: Problem) -> str:
    """The warning for physics held at the prior because the data do not identify it."""
    believed = {"c": f"c_scale {problem.estimation.physics.c_scale:g} x c(uniform pressure)",
                "mu_c": f"{problem.estimator_mu_c():.4g}", "probe_offset": "0 mm"}
    parts = [f"{q} (posterior sd {sds[q][0]:.3g} against the prior's {sds[q][1]:.3g})"
             for q in weak]
    return ("physics: the data do not identify " + ", ".join(parts) + f" (identified: "
            f"posterior sd below {IDENTIFIED_RATIO:g} x the prior's); "
            + ", ".join(f"{q} = {believed[q]}" for q in weak)
            + " (the belief) is used instead of the estimate")
