"""Which estimate of the physics to keep: never one that costs more than the prior's, and
the prior where the data do not identify a quantity.

Estimating c and mu_c from the paper's guess can end in a far worse minimum than the same
solve with the physics known: on a 4,000-step simulated square (1.5 revolutions) the free
solve stopped at cost 2,967 (G 2.83 mm, "Solved_To_Acceptable_Level"), the solve with the
prior physics at cost 2.19 (G 0.021 mm). The stage that estimates the physics
(:class:`tactile_nlp.estimate.stages.FreeC`) therefore starts from the solve with the prior physics
and compares costs: the free problem at the prior solution has exactly the prior solution's
cost (every prior term is zero there), so a free solve that ends above it is no
improvement and the prior solution is returned instead.

A quantity is *identified* when its posterior standard deviation at the free solution
(:mod:`tactile_nlp.posterior.uncertainty`, the prior included) is below :data:`IDENTIFIED_RATIO`
times its prior's (the data then carry at least three times the prior's information about
it) and the estimate lies at least :data:`SHIFT_SDS` posterior sd from the belief (nearer,
the data do not tell the two apart, and the shift is what the free quantity absorbed of the
model's other errors: on simulated triangles of 5,000 and 8,000 steps c and mu_c 0.6-0.9 sd
off took G from 0.08 to 0.48 and 0.23 mm). Otherwise it is held at the believed value with a
warning. The threshold is a compromise, measured: at 2 sd the engine's ellipse and rough
triangle (estimates 1.5 and 1.3 sd off) lost 0.14 and 0.11 mm of G; at 1 sd the simulated
triangles of 4,000 and 6,000 steps (1.2-1.6 sd) keep G 0.30 and 0.36 mm. Where the belief
cannot fit the data (held, the solve fails the checks against the data that the free
estimate passes) the free estimate is kept all the same, said loose
(:func:`kept_loose_line`): a solve that passes the checks is not replaced by one that fails
them. Units: c and the probe offset in mm, mu_c without unit.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from tactile_nlp.model.mechanics import limit_surface_c

if TYPE_CHECKING:
    from tactile_nlp.config.problem import Problem
    from tactile_nlp.estimate.outcome import Estimate

IDENTIFIED_RATIO = 0.5  # posterior sd below this x the prior's: the data identify it
SHIFT_SDS = 1.0  # and the estimate at least this many posterior sd from the belief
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
    from tactile_nlp.posterior import uncertainty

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
    sds = {q: (post[q], prior_sd(problem, q, e.shape), shift_sds(e, problem, q, post[q]))
           for q in quantities if q in post}
    weak = [q for q, (s, s0, z) in sds.items()
            if not (np.isfinite(s) and s < IDENTIFIED_RATIO * s0 and abs(z) >= SHIFT_SDS)]
    return weak, sds, None


def belief(problem: Problem, quantity: str, shape: np.ndarray) -> float:
    """The believed value of a physics quantity (c: c_scale x c(uniform pressure) of
    ``shape``, mm; mu_c; the probe offset: 0 mm)."""
    if quantity == "c":
        return problem.estimation.physics.c_scale * float(limit_surface_c(shape))
    return problem.estimator_mu_c() if quantity == "mu_c" else 0.0


def shift_sds(e: Estimate, problem: Problem, quantity: str, sd: float) -> float:
    """How far the estimate moved from its belief, in posterior standard deviations."""
    value = e.physics[GLOBAL_OF[quantity]]
    return (value - belief(problem, quantity, e.shape)) / sd if sd > 0 else math.inf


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


def held_physics_lines(weak: list[str], sds: dict[str, tuple[float, float, float]],
                       problem: Problem) -> tuple[str | None, str | None]:
    """The (warning, note) for physics held at the belief, each quantity by the test it
    failed. The warning: those the data do not identify (posterior sd not below
    IDENTIFIED_RATIO x the prior's): the value used is the user's belief, not a measurement.
    The note (information, nothing to act on): those the data do determine and whose
    estimate agrees with the belief (within SHIFT_SDS posterior sd of it): the data confirm
    the belief. None where no quantity is of that kind."""
    believed = {"c": f"c_scale {problem.estimation.physics.c_scale:g} x c(uniform pressure)",
                "mu_c": f"{problem.estimator_mu_c():.4g}", "probe_offset": "0 mm"}
    agree, unknown = [], []
    for q in weak:
        s, s0, z = sds[q]
        if np.isfinite(s) and s < IDENTIFIED_RATIO * s0:
            agree.append((q, f"the data determine {q} (posterior sd {s:.3g} against the "
                          f"prior's {s0:.3g}) and agree with the belief: the estimate is "
                          f"{abs(z):.2g} posterior sd from it (an estimate is kept from "
                          f"{SHIFT_SDS:g} sd)"))
        elif np.isfinite(z) and abs(z) >= SHIFT_SDS:  # moved, but not pinned down
            unknown.append((q, f"the data pull {q} {abs(z):.2g} posterior sd from the belief "
                            f"but do not pin it down (posterior sd {s:.3g} against the prior's "
                            f"{s0:.3g}, not below {IDENTIFIED_RATIO:g} x it): an estimate that "
                            "far and that loose is not kept"))
        else:
            unknown.append((q, f"the data do not identify {q} (posterior sd {s:.3g} against "
                            f"the prior's {s0:.3g}, not below {IDENTIFIED_RATIO:g} x it; the "
                            f"estimate {abs(z):.2g} posterior sd from the belief)"))

    def line(parts: list[tuple[str, str]]) -> str | None:
        if not parts:
            return None
        return ("physics: " + "; ".join(t for _, t in parts) + "; "
                + ", ".join(f"{q} = {believed[q]}" for q, _ in parts)
                + " (the belief) is used instead of the estimate")

    return line(unknown), line(agree)


def kept_loose_line(weak: list[str], sds: dict[str, tuple[float, float, float]],
                    problem: Problem, held_problem: str) -> str:
    """The warning for physics the data do not identify but that are kept all the same,
    because held at the belief the solve fails the checks against the data
    (``held_problem``, the first it failed) where the estimate passes them: the estimated
    values are loose (their posterior sd below), the belief is ruled out."""
    believed = {"c": f"c_scale {problem.estimation.physics.c_scale:g} x c(uniform pressure)",
                "mu_c": f"{problem.estimator_mu_c():.4g}", "probe_offset": "0 mm"}
    parts = [f"{q} {abs(sds[q][2]):.2g} posterior sd from the belief {believed[q]} "
             f"(posterior sd {sds[q][0]:.3g} against the prior's {sds[q][1]:.3g})"
             for q in weak]
    return ("physics: the data pull " + "; ".join(parts) + " but do not pin it down "
            f"(posterior sd not below {IDENTIFIED_RATIO:g} x the prior's); held at the "
            f"belief, the solve fails the checks against the data ({held_problem}), so the "
            "estimate with the physics free, which passes them, is kept: its physics values "
            "are loose (result.json: physics, uncertainty)")


# --- what the data gain ----------------------------------------------------------------

# the contacts, the probe's free space, the motion (and their forms with contacts from the
# probe)
DATA_TERMS = ("D", "G", "F", "K", "L", "D_probe", "cone", "K_probe", "L_probe")
DATA_SHARE = 0.5  # freed physics: at least this share of the cost it saves is the data's
# ... or it removes at least this share of the prior physics' own data cost (the data fit
# much better, whatever the regularisation saves besides)
DATA_FIT_SHARE = 0.5


def term_costs(e: Estimate) -> dict[str, float]:
    """Each cost term's share of the estimate's cost (its weighted residuals squared)."""
    nlp = getattr(e, "nlp", None)
    blocks = getattr(nlp, "residual_blocks", None)
    if not blocks:
        return {}
    values = getattr(nlp, "residual_values", None)
    if values is not None:
        r = values(e.solve.x, e.p)
    else:
        import casadi as ca

        r = np.asarray(ca.Function("r", [nlp.x, nlp.p], [nlp.residuals])(e.solve.x, e.p)
                       ).ravel()
    return {k: float(np.sum(r[b] ** 2)) for k, b in blocks.items()}


def data_cost(terms: dict[str, float]) -> float:
    """The part of an estimate's cost (its ``terms``, :func:`term_costs`) that the data
    terms hold (DATA_TERMS: not the spacing or size regularisation, not the priors): what
    a better physics must lower."""
    return sum(v for k, v in terms.items() if k in DATA_TERMS)


def data_prefer(free: Estimate, prior: Estimate) -> tuple[bool, str]:
    """Whether the data prefer the freed physics: at least DATA_SHARE of the cost it saves
    against the prior physics' solve is saved in the data terms, or the data terms fall by
    at least DATA_FIT_SHARE of their own cost in the prior's solve. Where the saving is in
    the regularisation and the data do not fit better, the physics absorbed the shape
    model's error (simulated triangles and hexagons with the true physics at the belief:
    freed, the data cost rose by 1.1 to 23 while the spacing term fell, and G went from
    0.1-0.2 to 0.3-0.97 mm; on the engine logs the data cost falls by 10^4). Where the prior
    physics is wrong, its solve pays in both: the contacts pull the outline's control points
    uneven (a rough engine square pushed from its upper-right corner: D 112 and S 124 with
    the prior physics, 6.8 and 0.03 freed, G 3.95 to 0.47 mm; 47 % of the saving in the
    data, 91 % of the data cost removed). Returns the verdict and its numbers."""
    tf, tp = term_costs(free), term_costs(prior)
    if not tf or not tp:
        return True, "the terms' costs are not known"
    saved, data = cost(prior) - cost(free), data_cost(tp) - data_cost(tf)
    own = data_cost(tp)
    ok = saved <= 0 or data >= DATA_SHARE * saved or (data > 0 and data >= DATA_FIT_SHARE * own)
    return ok, (f"the estimated physics lowers the cost by {saved:.4g}, the data terms' "
                f"({'+'.join(DATA_TERMS)}) by {data:.4g} of their {own:.4g} (needed: "
                f"{DATA_SHARE:g} x {saved:.4g}, or {DATA_FIT_SHARE:g} x {own:.4g})")


# --- two starts of a partial log ----------------------------------------------------------

DECIDED_RATIO = 10.0  # one start's cost this many times below the other's: the data decide
AGREE_MM = 0.5  # two estimates closer than this (G between them): the same answer


def cost_without(e: Estimate, term: str) -> float:
    """The estimate's cost less one term's share (the size prior R, which only the
    partial-log problem has), so that solves with and without it compare."""
    import casadi as ca

    f = cost(e)
    block = getattr(getattr(e, "nlp", None), "residual_blocks", {}).get(term)
    if block is None or not np.isfinite(f):
        return f
    r = np.asarray(ca.Function("r", [e.nlp.x, e.nlp.p], [e.nlp.residuals])(
        e.solve.x, e.p)).ravel()
    return f - float(np.sum(r[block] ** 2))


def disagreement_mm(a: Estimate, b: Estimate) -> float:
    """How far apart two estimates of the same knots are, mm: the G metric of ``a`` with
    ``b`` taken as the truth (its outline and poses)."""
    from tactile_nlp.estimate.metrics import G_metric

    return float(G_metric(a.shape, a.poses, b.shape, b.poses))


def decide(first: Estimate, second: Estimate, term: str = "R"
           ) -> tuple[Estimate, str | None]:
    """Of two plausible estimates from different starts: the one the data prefer (its cost
    without ``term`` DECIDED_RATIO times below the other's), or the lower-cost one with a
    reason to distrust it when they differ by more than AGREE_MM and the costs do not
    decide (the knife edge: the log does not determine the estimate)."""
    fa, fb = cost_without(first, term), cost_without(second, term)
    lo, hi = (first, second) if fa <= fb else (second, first)
    flo, fhi = min(fa, fb), max(fa, fb)
    if fhi > DECIDED_RATIO * max(flo, 1e-12):
        return lo, None
    apart = disagreement_mm(first, second)
    if apart <= AGREE_MM:
        return lo, None
    return lo, (f"the log does not decide the estimate: two starts (the partial-log guess "
                f"and the paper's) end {apart:.3g} mm apart (G of one against the other) at "
                f"costs {fa:.4g} and {fb:.4g} without the size prior (within "
                f"{DECIDED_RATIO:g} x of each other)")


def unconverged_start(first: Estimate, second: Estimate) -> str | None:
    """Why two starts of a partial log do not decide the estimate when one of them did not
    converge: an unfinished iterate's cost is no minimum to compare, so the lower cost
    decides nothing where the two end more than AGREE_MM apart (None: they agree). A
    1,500-step square with 0.08 mm contact noise (0.57 revolutions): the partial-log start
    stopped at the iteration cap at cost 1,389 (G 24.6 mm), the paper's at 5.55 (G 0.59
    mm), exit 0; a hexagon of the same log length: G 21 mm, exit 0."""
    apart = disagreement_mm(first, second)
    if apart <= AGREE_MM:
        return None
    statuses = f"{first.solve.status} and {second.solve.status}"
    return (f"the log does not decide the estimate: it turns less than a revolution, and of "
            f"two starts (the partial-log guess and the paper's), ending {apart:.3g} mm apart "
            f"(G of one against the other), not both converged ({statuses}): an unfinished "
            "solve's cost does not decide between them")
