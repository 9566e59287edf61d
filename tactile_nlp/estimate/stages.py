"""A job as an explicit list of solve stages, each warm-starting the next.

Some settings need more than one solve; :func:`plan` lists them in the order they run:

- ``coarse`` (``estimation.continuation``, mode PS, paper guess): a problem with more than
  ``max_knots`` knots or ``max_points`` control points is first solved at that size, capped
  at ``max_iter`` iterations (see :mod:`tactile_nlp.estimate.continuation`);
- ``main``: the problem with every later stage's feature turned off;
- ``radius search`` (``estimation.probe_radius_search``): a golden-section search of the
  believed probe radius by the final cost, one warm-started solve per radius (see
  :mod:`tactile_nlp.estimate.radius_search`);
- ``robust`` (``estimation.robust`` other than none): the robust loss, warm-started from the
  plain least-squares solve (from the circle guess a robust loss discounts the very data
  that would pull the shape out of it, tests/test_imperfect.py);
- ``free c`` (``estimation.limit_surface: staged``, or any ``estimation.physics`` quantity
  staged: by default c and mu_c on a recorded log): the staged physics quantities
  estimated, warm-started from the solve with them known (a free c from the paper guess
  runs to its bound);
- ``spacing check`` (mode PS): :class:`SpacingCheck`;
- ``hard-motion check`` (mode PS, soft motion): :class:`HardCheck`, the result re-solved
  with hard motion from it; a soft estimate that such poses explain as well and that
  differs from them is no success.

Every solve is checked against the data (:mod:`tactile_nlp.estimate.plausibility`); an implausible
estimate is no success. When the main solve's has blown up (a check failed other than the
constraints', which an unconverged solve fails too), ``recover`` runs next (where its poses
jump across a gap, with the gap prior stiffer, each try then re-solved as requested): a
coarse restart from the initial guess (a quarter of the knots, at most 100, and at most 8
control points, then the requested problem warm-started), then a robust (Huber) restart
(then the requested problem warm-started from it); the first estimate that has not blown
up replaces the main one, else the job ends there, no success, with what went wrong in its
warnings. A coarse stage that blew up does not start the main solve (the initial guess
does), a later stage never starts from a blow-up, and a later stage that blows up, or is
implausible where the estimate before it is plausible, gives way to that estimate (no
success; a free-c stage keeps the prior physics' solve and says so).

Where the free-c stage keeps a loose free-physics estimate over an implausible one with the
physics held at the belief (:class:`FreeC`), both go through the later checks and the one
that passes them all is the result (both passing: the free one; see :func:`run`).

Each stage takes the problem as configured and the estimate so far, and returns a new
estimate; :func:`run` records the superseded one under ``Estimate.stages`` with a label that
says what the next stage changed. To add a stage: a class with ``run`` (and ``applies``),
and its place in :func:`plan`.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from tactile_nlp.base import record
from tactile_nlp.config.coarse import coarse_stage_of
from tactile_nlp.config.estimation_settings import PHYSICS_QUANTITIES, physics_modes
from tactile_nlp.config.limits import MIN_KNOTS
from tactile_nlp.config.problem import Problem
from tactile_nlp.estimate import physics_choice as choice
from tactile_nlp.estimate import respacing, solve_progress
from tactile_nlp.estimate.outcome import _finite
from tactile_nlp.estimate.radius_search import golden_section
from tactile_nlp.estimate.solver import SUCCESS_STATUSES

if TYPE_CHECKING:  # the pipeline imports this module; the types only, to avoid the cycle
    from tactile_nlp.data.contact_log import ContactLog
    from tactile_nlp.estimate.outcome import Estimate, Truth

_progress = logging.getLogger(__name__)  # each stage as it starts (the CLI shows it)


def with_estimation(problem: Problem, **changes: Any) -> Problem:
    """The problem with some ``estimation`` settings replaced (one stage's variant)."""
    return replace(problem, estimation=replace(problem.estimation, **changes))


@dataclass
class StageContext:
    """What every stage needs: the data and how to run one solve."""

    log: ContactLog
    truth: Truth | None
    # solve(problem, warm, final): one IPOPT solve of ``problem`` from ``warm`` (None: the
    # initial guess); ``final``: it has the requested problem's NLP structure, so a
    # prebuilt solver (a compiled library) may serve it
    solve: Callable[[Problem, Estimate | None, bool], Estimate]
    main_start: Any = None  # the start the main stage solved from (None: the initial guess)
    # estimation changes the main stage settled on, which later stages keep (the paper's
    # guess chosen over the partial-log one: no size prior)
    settled: dict[str, Any] = field(default_factory=dict)
    coarse: Any = None  # the coarse stage that ran, if any (a free-physics start reruns it)
    undecided: str | None = None  # why the log does not decide the estimate (no success)
    # said before each stage's "stage k of n" (a pipeline that runs the stages twice, as
    # contacts from the probe after the fixed contacts' start, tells the runs apart)
    label_prefix: str = ""
    # a second candidate the later checks judge too (the free-c stage's estimate with the
    # physics held at the belief, where a loose free one was kept over it), with the
    # warnings it carries as the result
    alternative: Estimate | None = None
    alternative_warnings: list[str] = field(default_factory=list)

    def n_rows(self) -> int:
        """Rows in contact: the knots are taken from them."""
        mask = self.log.in_contact
        return len(self.log) if mask is None else int(np.sum(mask))


class Stage:
    """One step of a job: ``run`` turns the estimate so far into the next one."""

    name = "stage"
    records_itself = False  # True: run() has recorded the superseded estimate already

    def problem(self, requested: Problem, prev: Estimate | None) -> Problem:
        """The variant this stage solves: the request with later stages' features off."""
        return requested

    def label(self, prev: Estimate) -> str:
        """How the estimate this stage replaces is recorded (what this stage changed)."""
        return self.name

    def run(self, ctx: StageContext, requested: Problem, prev: Estimate | None) -> Estimate:
        raise NotImplementedError


def _carry_radius(problem: Problem, prev: Estimate | None) -> Problem:
    """After a radius search, later stages keep the radius it settled on."""
    if prev is None or not problem.estimation.probe_radius_search.enabled:
        return problem
    off = replace(problem.estimation.probe_radius_search, enabled=False)
    return with_estimation(problem, probe_radius=prev.probe_radius, probe_radius_search=off)


def _physics_as(problem: Problem, staged_to: str) -> dict[str, Any]:
    """The estimation changes that make every staged physics quantity ``staged_to`` (known
    or free), the others resolved as they are (``auto`` no longer depends on the data)."""
    modes = physics_modes(problem)
    resolved = {q: staged_to if m == "staged" else m for q, m in modes.items()}
    est = problem.estimation
    physics = replace(est.physics, **resolved)
    return {"physics": physics,
            "limit_surface": "free" if resolved["c"] == "free" else "shape"}


def physics_free(problem: Problem) -> Problem:
    """The problem with every staged physics quantity free from the start (one solve)."""
    return with_estimation(problem, **_physics_as(problem, "free"))


def staged_physics(problem: Problem) -> list[str]:
    """The physics quantities a later stage estimates (c, mu_c, probe_offset)."""
    modes = physics_modes(problem)
    return [q for q in PHYSICS_QUANTITIES if modes[q] == "staged"]


def auto_physics(problem: Problem) -> list[str]:
    """The quantities ``auto`` stages (on a recorded log): also solved free from the start."""
    modes = physics_modes(problem)
    est = problem.estimation
    return [q for q in PHYSICS_QUANTITIES if modes[q] == "staged"
            and getattr(est.physics, q) == "auto"
            and (q != "c" or est.limit_surface == "shape")]


def _earlier_off(problem: Problem, after: str) -> Problem:
    """``problem`` with the features of every stage after ``after`` turned off."""
    order = ("coarse", "main", "radius search", "robust", "free c")
    later = order[order.index(after) + 1:]
    est = problem.estimation
    changes: dict[str, Any] = {}
    if "free c" in later and staged_physics(problem):
        changes.update(_physics_as(problem, "known"))
    if "robust" in later and est.robust != "none":
        changes["robust"] = "none"
    if "radius search" in later and est.probe_radius_search.enabled:
        changes["probe_radius_search"] = replace(est.probe_radius_search, enabled=False)
    return with_estimation(problem, **changes) if changes else problem


def _fine_stall(problem: Problem) -> Problem:
    """``problem`` with the stall rule of a stage started from a coarse stage
    (``estimation.continuation.fine_stall_iter``; unchanged where that is null)."""
    est = problem.estimation
    k = est.continuation.fine_stall_iter
    if k is None:
        return problem
    return with_estimation(problem, solver=replace(
        est.solver, ipopt={**est.solver.ipopt, "acceptable_iter": int(k)}))


@dataclass
class Coarse(Stage):
    """A smaller problem first: at most ``max_knots`` knots, ``max_points`` points."""

    subsample: int
    n_points: int
    name = "coarse"

    def problem(self, requested: Problem, prev: Estimate | None) -> Problem:
        est = requested.estimation
        cap = min(est.solver.max_iter, est.continuation.max_iter)
        merged = [m for m in (est.max_substeps, est.continuation.max_substeps) if m is not None]
        return with_estimation(
            _earlier_off(requested, "coarse"), subsample=self.subsample,
            control_points=self.n_points, max_substeps=min(merged) if merged else None,
            continuation=replace(est.continuation, enabled=False),
            solver=replace(est.solver, max_iter=cap))

    def run(self, ctx: StageContext, requested: Problem, prev: Estimate | None) -> Estimate:
        ctx.coarse = self
        first = ctx.solve(self.problem(requested, prev), prev, False)
        if first.solve.status == "Maximum_Iterations_Exceeded":  # expected: only a start
            first.warnings = [w for w in first.warnings if "did not converge" not in w]
            pl = first.plausibility
            if pl is not None and not pl.blow_up:  # unconverged constraints, nothing worse
                pl.drop("constraints")
                first.warnings = [w for w in first.warnings
                                  if not w.startswith("implausible estimate")]
            first.failures = [w for w in first.failures if w in first.warnings]
        return first


class Main(Stage):
    """The requested problem, every later stage's feature off."""

    name = "main"

    def __init__(self, final: bool, given_start: bool = False) -> None:
        self.final = final  # no later stage: the requested NLP structure
        self.given_start = given_start  # prev is the caller's start: taken as it is

    def label(self, prev: Estimate) -> str:
        return f"coarse: {len(prev.knots)} knots, {len(prev.shape)} control points"

    def run(self, ctx: StageContext, requested: Problem, prev: Estimate | None) -> Estimate:
        # not from a coarse stage's blow-up (the caller's start is the caller's business)
        start = prev if self.given_start or prev is None or not blown_up(prev) else None
        ctx.main_start = start
        problem = _earlier_off(requested, "main")
        from_coarse = start is not None and not self.given_start
        first = ctx.solve(_fine_stall(problem) if from_coarse else problem, start, self.final)
        if start is not None and self.given_start:
            return first
        if start is not None:  # from a coarse stage
            kept = _or_direct(ctx, problem, first, self.final, "from the guess, no coarse stage")
            if kept is not first:  # later stages start as without the coarse stage too
                ctx.main_start = None
            first = kept
        if not _partial_guess(problem, first):
            return self._respaced(ctx, problem, first)
        # a partial log gets its second start after a coarse stage too: the coarse stage
        # started from the same partial-log guess, so it confirms nothing (the engine's rough
        # ellipse cut to its first 25 % of rows, 0.34 revolutions: one start, exit 0 at G
        # 19.4 mm)
        if len(first.knots) < MIN_KNOTS:  # too few knots for the paper's guess: one start
            # no success, as where the second start fails: of 23 such logs (the simulated
            # square, triangle, hexagon and ellipse cut at 0.07-0.8 revolutions, 2-19 knots)
            # the two that passed their checks from their one start were 19.3 and 19.6 mm
            # off (the ellipse at 10 knots; results/short_partial_knots.md). The solve
            # command refuses such a log before solving it (data_checks.partial_knots_problem)
            ctx.undecided = partial_knots_text(len(first.knots))
            return first
        return self._second_start(ctx, problem, first)

    def _respaced(self, ctx: StageContext, problem: Problem, first: Estimate) -> Estimate:
        """Where the control points bunch up (the spacing term holds much of the cost), a
        second solve from the same outline spaced evenly, the same poses
        (:mod:`tactile_nlp.estimate.respacing`); the lower-cost plausible one is kept, the
        other recorded."""
        if problem.estimation.mode != "PS" or blown_up(first):
            return first
        gain = respacing.spacing_gain(first.shape, problem.estimation.weights.S)
        if gain <= 0 or not respacing.worth_trying(gain, choice.cost(first)):
            return first
        start = replace(first, shape=respacing.evenly_spaced(first.shape))
        with solve_progress.attempt("a restart from the outline spaced evenly: the control "
                                    "points bunched up"):
            second = ctx.solve(problem, start, self.final)
        if blown_up(second) or not respacing.lower_enough(choice.cost(second),
                                                          choice.cost(first)):
            first.stages.append(second.stage_record("from the outline spaced evenly"))
            return first
        second.stages = first.stages + [first.stage_record(
            "before the restart from the outline spaced evenly")] + second.stages
        second.guess, second.metrics_initial = first.guess, first.metrics_initial
        second.guess_s += first.guess_s
        second.warnings = [w for w in second.warnings] + [
            f"the control points bunched up (cost {choice.cost(first):.4g}); a restart from "
            f"the outline spaced evenly reached cost {choice.cost(second):.4g}: its estimate "
            "is the result"]
        return second

    def _second_start(self, ctx: StageContext, problem: Problem, first: Estimate) -> Estimate:
        """A partial log (the normals turned less than a revolution): also solved from the
        paper's guess (a revolution assumed, no size prior); the data decide between the two
        by their costs without the size prior, else the result is no success
        (:func:`tactile_nlp.estimate.physics_choice.decide`). Under a revolution the partial-log
        guess alone ended in the wrong basin of a 2,000-step square (cost 109 with the size
        prior's 80, G 9.8 mm; the paper's guess: cost 1.05, G 0.18 mm)."""
        no_partial = {"initial_guess": replace(problem.estimation.initial_guess,
                                               partial_logs=False)}
        with solve_progress.attempt("a second start from the paper's guess: the log turns "
                                    "less than a revolution"):
            paper = ctx.solve(with_estimation(problem, **no_partial), None, False)
        if blown_up(paper) or blown_up(first):
            best = first if blown_up(paper) else paper
            other = paper if best is first else first
            problems = other.plausibility.problems if other.plausibility else []
            why = (f"the log does not decide the estimate: it turns less than a revolution "
                   f"and only one of two starts gave a plausible estimate (the other: "
                   f"{problems[0] if problems else 'implausible'}), so nothing confirms it")
        else:
            best, why = choice.decide(first, paper)
            other = paper if best is first else first
            if why is None and not (converged(first) and converged(paper)):
                why = choice.unconverged_start(first, paper)
        label = ("from the paper's guess (a revolution assumed)" if other is paper
                 else "from the partial-log guess")
        best.stages.append(other.stage_record(label))
        if best is paper:
            ctx.settled.update(no_partial)
            ctx.main_start = None  # later stages start from the paper's guess, as it did
            best.guess, best.metrics_initial = first.guess, first.metrics_initial
            best.warnings.append("the paper's guess (a revolution assumed, no size prior) fits"
                                 " the data better than the partial-log guess: its estimate "
                                 "is the result")
        ctx.undecided = why
        return best


def _or_direct(ctx: StageContext, problem: Problem, from_coarse: Estimate, final: bool,
               label: str) -> Estimate:
    """A solve started from a coarse stage that did not finish (unconverged) or blew up:
    ``problem`` also solved from the initial guess, as without the coarse stage, and the
    lower-cost of the two kept (converged and plausible first), the other recorded.
    Converged is IPOPT's status, not ``solve.success`` (which a poor fit clears too): the
    engine's clean ellipse with known physics converged from the coarse stage (G 2.09 mm,
    contacts 0.31 mm off: a poor fit, no blow-up), was replaced by the solve from the guess,
    whose last iterate after 500 iterations cost less only by violating the hard constraints
    by 0.6 (G 11.3 mm), and the staged physics started from that (0.56 mm before). The
    coarse stage cannot make things worse than no coarse stage then: the engine's rough
    hexagon at knot stride 40 (443 knots, so a coarse stage of 397) ended unconverged (G
    0.39 mm, exit 3) where stride 44 (403 knots, no coarse stage) converged (G 0.37 mm)."""
    if converged(from_coarse) and not blown_up(from_coarse):
        return from_coarse
    with solve_progress.attempt("from the initial guess, no coarse stage: the solve from the "
                                "coarse stage did not converge or blew up"):
        direct = ctx.solve(problem, None, final)
    cands = [from_coarse, direct]
    best = (choice.lowest(cands, lambda e: converged(e) and plausible(e))
            or choice.lowest(cands, lambda e: converged(e) and not blown_up(e))
            or choice.lowest(cands, lambda e: not blown_up(e)) or from_coarse)
    if best is from_coarse:
        from_coarse.stages.append(direct.stage_record(label))
        return from_coarse
    direct.stages = from_coarse.stages + [from_coarse.stage_record(
        "from the coarse stage (replaced: " + ("unconverged" if not converged(from_coarse)
                                               else "implausible") + ")")] + direct.stages
    direct.warnings.append("the solve from the coarse stage did not finish well; the same "
                           "problem solved from the initial guess is the result")
    return direct


def partial_knots_text(knots: int) -> str:
    """Why a partial log of ``knots`` (< MIN_KNOTS) knots is no success from its one start."""
    return (f"the log does not decide the estimate: it turns less than a revolution and has "
            f"{knots} knots, fewer than the {MIN_KNOTS} a second start from the paper's guess "
            "needs, so nothing confirms the estimate of its one start (a smaller "
            "estimation.subsample gives more knots)")


def _partial_guess(problem: Problem, e: Estimate) -> bool:
    """Mode PS started from the partial-log guess (the log turned less than a revolution)."""
    method = getattr(getattr(e, "guess", None), "method", "") or ""
    return problem.estimation.mode == "PS" and method.startswith("partial")


def converged(e: Estimate) -> bool:
    """IPOPT ended at a converged status (whatever the checks against the data said)."""
    return e.solve.status in SUCCESS_STATUSES


def plausible(e: Estimate) -> bool:
    """The estimate passed the checks against the data (or was not checked)."""
    return e.plausibility is None or e.plausibility.ok


def worse(new: Estimate, old: Estimate) -> bool:
    """Whether ``new`` is a worse answer than ``old`` whatever its cost: it has blown up
    where ``old`` has not, or it is implausible where ``old`` is plausible (a later stage
    never replaces a plausible estimate by an implausible one)."""
    return ((blown_up(new) and not blown_up(old))
            or (not plausible(new) and plausible(old)))


def blown_up(e: Estimate) -> bool:
    """The estimate failed a check other than the constraints' (which an unconverged solve
    fails too: that one is no success, but no reason to restart or to distrust a start)."""
    return e.plausibility is not None and e.plausibility.blow_up


RESTART_KNOTS = 100  # recovery: the coarse restart has at most this many knots
# recovery after a pose jump across a gap: the gap prior's weight this many times higher for
# the restart from the initial guess (a hexagon log with a 20-row gap: every other restart
# turned 52 deg across it again, G 1.6 mm; with the stiff prior G 0.11 mm)
GAP_STIFFEN = 100.0


class Recover(Stage):
    """After an implausible main estimate: a coarse restart from the initial guess, then a
    robust restart (after a pose jump across a gap: both with the gap prior
    :data:`GAP_STIFFEN` x stiffer, each then re-solved with the requested weight); the first
    plausible estimate replaces it (see the module docstring)."""

    name = "recover"
    records_itself = True

    def __init__(self, final: bool) -> None:
        self.final = final

    def tries(self, ctx: StageContext, requested: Problem,
              prev: Estimate) -> list[tuple[str, Callable[[Estimate | None], list[Estimate]]]]:
        """(label, solves from the last try's estimate) of each recovery, in order."""
        base = _earlier_off(requested, "main")
        est = base.estimation
        n_rows = ctx.n_rows()
        knots = max(MIN_KNOTS, min(RESTART_KNOTS, len(prev.knots) // 4))
        sub = max(est.subsample, math.ceil(n_rows / knots))
        out = []
        # a pose jump across a gap: every try with the gap prior stiffer, then the requested
        # weight from where that settled
        gap = (prev.plausibility is not None and "gap" in prev.plausibility.codes
               and est.weights.gap > 0)
        plain, stiff = base, (with_estimation(base, weights=replace(
            est.weights, gap=GAP_STIFFEN * est.weights.gap)) if gap else base)
        base = stiff

        def finish(solves: list[Estimate]) -> list[Estimate]:
            if gap and not blown_up(solves[-1]):
                solves.append(ctx.solve(plain, solves[-1], self.final))
            return solves

        stiffer = f", the gap prior {GAP_STIFFEN:g} x stiffer" if gap else ""
        if len(range(0, n_rows, sub)) >= MIN_KNOTS and sub > est.subsample:
            coarse = with_estimation(
                base, subsample=sub, control_points=min(est.control_points, 8),
                continuation=replace(est.continuation, enabled=False),
                solver=replace(est.solver, max_iter=min(est.solver.max_iter,
                                                        est.continuation.max_iter)))

            def restart(_: Estimate | None) -> list[Estimate]:
                first = ctx.solve(coarse, None, False)
                return finish([first, ctx.solve(base, None if blown_up(first) else first,
                                                self.final)])

            out.append((f"coarse restart ({len(range(0, n_rows, sub))} knots{stiffer})",
                        restart))
        if est.robust == "none":
            robust = with_estimation(base, robust="huber")

            def robust_restart(last: Estimate | None) -> list[Estimate]:
                start = last if last is not None and not blown_up(last) else None
                first = ctx.solve(robust, start, False)  # not the requested structure
                # then the requested (plain) cost from it: the result solves what was asked
                return finish([first, ctx.solve(base, None if blown_up(first) else first,
                                                self.final)])

            out.append((f"robust (huber) restart{stiffer}", robust_restart))
        return out

    def run(self, ctx: StageContext, requested: Problem, prev: Estimate | None) -> Estimate:
        assert prev is not None, "recovery follows the main solve"
        if not blown_up(prev):  # plausible, or only unconverged: no restart
            return prev
        failed: list[tuple[str, Estimate]] = []
        last = None
        for label, attempt in self.tries(ctx, requested, prev):
            solves = attempt(last)
            last = solves[-1]
            if not blown_up(last):
                return _recovered(prev, failed, solves, label)
            failed += [(f"{label}: {'first' if i < len(solves) - 1 else 'final'}", e)
                       for i, e in enumerate(solves)]
        for label, e in failed:
            prev.stages.append(e.stage_record(f"recovery, {label}"))
        what = "; ".join(f"{label}: {', '.join(e.plausibility.problems[:1])}"
                         for label, e in failed if e.plausibility and e.plausibility.problems)
        prev.warnings.append("no recovery found a plausible estimate"
                             + (f" ({what})" if what else " (no recovery applies)")
                             + "; the result is the implausible main estimate")
        return prev


def _recovered(prev: Estimate, failed: list[tuple[str, Estimate]], solves: list[Estimate],
               label: str) -> Estimate:
    """The plausible last of ``solves``, with the implausible estimate, the failed tries and
    the earlier solves of its own try recorded as its stages."""
    best = solves[-1]
    earlier = prev.stages + [prev.stage_record("implausible (replaced by the recovery)")]
    earlier += [e.stage_record(f"recovery, {lab}") for lab, e in failed]
    earlier += [e.stage_record(f"recovery, {label}: " + ("first" if i == 0 else f"step {i + 1}"))
                for i, e in enumerate(solves[:-1])]
    best.stages = earlier + best.stages
    best.guess, best.metrics_initial = prev.guess, prev.metrics_initial
    best.guess_s += prev.guess_s + sum(e.guess_s for e in solves[:-1])
    best.notes = _merged(prev.notes, [superseded("main", w) for w in prev.warnings],
                         best.notes)
    best.warnings = [f"recovered by a {label}: the main solve was implausible"] + best.warnings
    return best


class RadiusSearch(Stage):
    """The lowest-cost solve over believed probe radii (golden section); the solves at the
    other radii are recorded as stages. All have the same size and structure.

    Where the physics are estimated by default (``auto`` on a log: solved with the prior
    values first, then freed), the radii are judged by solves with the staged physics free,
    as the result will be, and as they were judged when ``auto`` meant free from the start:
    the prior physics' cost prefers whatever radius best hides the model's own error (the engine's
    clean square, true radius 5 mm: the prior-physics cost fell from 29,308 at 5.0 mm to
    20,242 at the search's lower end, 4.03 mm, G 1.39 mm; searched with c and mu_c free it
    ended at 4.63-4.67 mm before the prior physics came first). The radius found is then
    solved once with the prior physics, the start the physics stage frees from. Physics
    staged explicitly (``physics.c: staged``, ``limit_surface: staged``) keep the search with
    the prior physics, as they had it, also beside an ``auto`` one (the MIT imports:
    ``limit_surface: staged``, mu_c auto; searched with the physics free, two of three real
    pushes ended 0.4-1.2 % further from the Vicon)."""

    name = "radius search"
    records_itself = True

    def __init__(self, final: bool) -> None:
        self.final = final

    def run(self, ctx: StageContext, requested: Problem, prev: Estimate | None) -> Estimate:
        assert prev is not None, "the radius search starts from the main solve"
        base = _earlier_off(requested, "radius search")
        spec = requested.estimation.probe_radius_search
        r0 = requested.estimator_probe_radius()
        off = replace(spec, enabled=False)
        judged = base
        staged = staged_physics(requested)
        if staged and set(auto_physics(requested)) == set(staged):  # the default physics
            free = with_estimation(requested, **ctx.settled) if ctx.settled else requested
            judged = with_estimation(_earlier_off(free, "free c"),
                                     **_physics_as(free, "free"))
        runs: list[tuple[float, Estimate]] = []
        best = prev  # the warm start of each solve: the lowest-cost one so far
        best_f = float(prev.solve.f) if judged is base else math.inf
        best_r = r0

        def cost(r: float) -> float:
            nonlocal best, best_f, best_r
            e = ctx.solve(with_estimation(judged, probe_radius=r, probe_radius_search=off),
                          best, self.final and judged is base)
            runs.append((r, e))
            if e.solve.f < best_f:
                best, best_f, best_r = e, float(e.solve.f), r
            return e.solve.f

        lo = max(r0 - spec.half_width_mm, 1e-3)
        golden_section(cost, lo, max(r0 + spec.half_width_mm, lo + 2 * spec.tol_mm),
                       spec.tol_mm)
        if judged is base:
            return self._recorded(prev, best, r0, [(f"radius {r:.3f} mm", e) for r, e in runs])
        tried = [(f"radius {r:.3f} mm, physics free", e) for r, e in runs]
        if best is not prev:  # the radius found, with the prior physics (the next start)
            best = ctx.solve(with_estimation(base, probe_radius=best_r,
                                             probe_radius_search=off), best, self.final)
            if blown_up(best) and not blown_up(prev):
                tried.append((f"radius {best_r:.3f} mm, the prior physics (blew up)", best))
                best = prev
        return self._recorded(prev, best, r0, tried)

    @staticmethod
    def _recorded(prev: Estimate, best: Estimate, r0: float,
                  tried: list[tuple[str, Estimate]]) -> Estimate:
        """``best`` with the main solve (``prev``, at radius ``r0``) and the other ``tried``
        solves recorded as its stages."""
        if best is prev:
            earlier = list(prev.stages)
        else:
            earlier = prev.stages + [prev.stage_record(f"radius {r0:.3f} mm")]
        for label, e in tried:
            if e is not best:
                earlier.append(e.stage_record(label))
        best.stages = earlier
        best.guess, best.metrics_initial = prev.guess, prev.metrics_initial
        best.guess_s = prev.guess_s + sum(e.guess_s for _, e in tried if e is not prev)
        if best is not prev:  # the main solve's warnings stay with the main solve's record
            best.warnings = [w for w in prev.warnings if w.startswith("stage ")] + [
                w for w in best.warnings if not w.startswith("stage ")]
            best.notes = _merged(prev.notes, best.notes)
        return best


class Robust(Stage):
    """The robust loss on D and G, warm-started from the plain least-squares solve."""

    name = "robust"

    def __init__(self, final: bool) -> None:
        self.final = final

    def label(self, prev: Estimate) -> str:
        return "without the robust loss"

    def run(self, ctx: StageContext, requested: Problem, prev: Estimate | None) -> Estimate:
        return ctx.solve(_carry_radius(_earlier_off(requested, "robust"), prev), prev,
                         self.final)


class FreeC(Stage):
    """The staged physics quantities (c, mu_c, probe offset) decision variables, warm-started
    from the solve with them known (``auto`` on a log: also solved free from the main
    stage's start, that solve first). Never returns an estimate that costs more than the
    one with the prior physics; a quantity the data do not identify is held at its belief
    (:mod:`tactile_nlp.estimate.physics_choice`), unless held (and with the prior physics)
    the solve fails the checks against the data that the free estimate passes: then the free
    estimate is kept, with a warning that its physics are loose (a user's engine hexagon at
    subsample 40 and 50: exit 3, G 1.71 and 1.73 mm; kept, exit 0, G 0.32 and 0.34 mm; with
    the later stages' changes the data identify the physics there: exit 0, G 0.48 and 0.50
    mm, the rule not needed, results/short_gate.md). The implausible held estimate is then
    the run's second candidate (``ctx.alternative``): where the kept one fails a later
    check, :func:`run` puts the held one through the same checks."""

    name = "free c"
    records_itself = True

    def label(self, prev: Estimate) -> str:
        staged = [q for q in PHYSICS_QUANTITIES if q in self.staged]
        if staged == ["c"]:
            return "c from the shape"
        known = {"c": "c from the shape", "mu_c": f"mu_c = {prev.physics.get('mu', 0):.3g}",
                 "probe_offset": "probe offset 0"}
        return "physics known: " + ", ".join(known[q] for q in staged)

    def __init__(self, staged: list[str] | None = None, from_start: bool = False) -> None:
        self.info: str | None = None  # the held physics' note (the data confirm the belief)
        self.staged = staged or ["c"]
        self.from_start = from_start  # also free from the main stage's start (auto)

    def run(self, ctx: StageContext, requested: Problem, prev: Estimate | None) -> Estimate:
        assert prev is not None, "the physics are freed from the solve with them known"
        requested = with_estimation(requested, **ctx.settled) if ctx.settled else requested
        free = _carry_radius(with_estimation(requested, **_physics_as(requested, "free")),
                             prev)
        tried: list[tuple[str, Estimate]] = []
        if self.from_start:
            with solve_progress.attempt("physics free from the start"):
                tried.append(("physics free from the start", self._from_start(ctx, free)))
        b = tried[0][1] if tried else None
        if b is None or choice.above(b, prev) or blown_up(b) or not b.solve.success:
            with solve_progress.attempt("physics free from the prior physics' solve"):
                tried.append(("physics free from the prior physics' solve",
                              ctx.solve(free, prev, True)))
        cands = [e for _, e in tried]
        # converged before unconverged (the engine's clean triangle: a converged free solve
        # of cost 1,626 lost to a 500-iteration iterate of cost 1,392, both fitting poorly)
        best = (choice.lowest(cands, lambda e: e.solve.success and plausible(e))
                or choice.lowest(cands, lambda e: converged(e) and not blown_up(e))
                or choice.lowest(cands, lambda e: not blown_up(e)))
        if best is not None and worse(best, prev):
            return _keep(prev, tried, "physics: no estimate with the physics free was "
                         "plausible (" + "; ".join(best.plausibility.problems[:1]) + "); the "
                         "result is the plausible solve with the prior physics")
        if best is None or choice.above(best, prev):
            why = ("none was plausible" if best is None else
                   f"the lowest cost {choice.cost(best):.6g} is above the prior physics' "
                   f"{choice.cost(prev):.6g}")
            return _keep(prev, tried, f"physics: the estimated physics did not lower the "
                         f"cost ({why}); the result is the solve with the prior physics")
        prefer, numbers = choice.data_prefer(best, prev)
        if not prefer:
            return _keep(prev, tried, f"physics: the data do not prefer the estimated "
                         f"physics: {numbers}; the rest is the regularisation's, which the "
                         f"physics should not serve; the result is the solve with the prior "
                         f"physics")
        weak, sds, why_not = choice.unidentified(best, requested, self.staged)
        notes = [] if why_not is None else [
            f"physics: whether the data identify the estimate was not tested ({why_not})"]
        if weak:
            best, notes = self._hold(ctx, requested, prev, best, tried, weak, sds)
        out = _choose(prev, best, tried, self.label(prev))
        out.warnings += notes
        if weak and self.info is not None:
            out.notes = out.notes + [self.info]
        return out

    def _from_start(self, ctx: StageContext, free: Problem) -> Estimate:
        """The free problem solved as if the physics had been free all along: from the main
        stage's start, or (after a coarse stage) from a coarse solve with it free too."""
        if ctx.coarse is None or ctx.main_start is None:
            return ctx.solve(free, ctx.main_start, True)
        coarse = ctx.coarse.run(ctx, free, None)
        out = ctx.solve(free, None if blown_up(coarse) else coarse, True)
        out.stages.append(coarse.stage_record("coarse, physics free"))
        return _or_direct(ctx, free, out, True, "physics free from the guess, no coarse stage")

    def _hold(self, ctx: StageContext, requested: Problem, prev: Estimate, best: Estimate,
              tried: list[tuple[str, Estimate]], weak: list[str],
              sds: dict[str, tuple[float, float, float]]) -> tuple[Estimate, list[str]]:
        """The unidentified quantities held at their belief: re-solved from ``best``; the
        prior physics' solve where that holds every quantity and costs less."""
        held = "physics estimated, before the unidentified were held"
        same = [k for k, (_, e) in enumerate(tried) if e is best]  # one solve, one record
        if same:
            tried[same[0]] = (f"{tried[same[0]][0]}; {held}", best)
        else:
            tried.append((held, best))
        physics = _physics_as(requested, "free")["physics"]
        physics = replace(physics, **{q: "known" for q in weak})
        held = with_estimation(requested, physics=physics,
                               limit_surface="free" if physics.c == "free" else "shape")
        with solve_progress.attempt(f"{', '.join(weak)} held at the belief"):
            e = ctx.solve(_carry_radius(held, prev), best, False)
        warning, info = choice.held_physics_lines(weak, sds, requested)
        note = [] if warning is None else [warning]
        self.info = info
        # the prior physics' solve is a point of the held problem too, at its own cost
        kept = prev if worse(e, prev) or choice.above(e, prev) else e
        if plausible(best) and not blown_up(best) and not plausible(kept):
            # the belief does not fit the data where the estimate does: a solve that passes
            # the checks is not replaced by one that fails them (an engine hexagon at
            # subsample 40: free, cost 1,162, G 1.42 mm; held, cost 3,611, G 1.71 mm and the
            # contacts 0.99 mm off the outline). The held one goes through the later checks
            # too (:func:`run`): the spacing check can make it pass where the free one fails
            # (the engine hexagon's first 25 % of rows: free, the check's outline unconfirmed,
            # exit 3, G 2.58 mm; held, relaxed spacing adopted, exit 0, G 1.37 mm)
            tried.append(("unidentified physics held at the belief (implausible)", e))
            ctx.alternative = kept
            ctx.alternative_warnings = note + (
                ["physics: the result is the solve with the prior physics"]
                if kept is prev else [])
            return best, [choice.kept_loose_line(weak, sds, requested, _first_problem(kept))]
        if kept is prev:
            tried.append(("unidentified physics held at the belief", e))
        return kept, note


class SpacingCheck(Stage):
    """Mode PS: the result re-solved with the spacing weight relaxed
    (:data:`tactile_nlp.estimate.respacing.RELAX` x S), warm-started, and what the outline
    did (the figures: under ``plausibility``, spacing_moved_mm, spacing_limit_mm,
    spacing_check):

    - where it moves more than :func:`tactile_nlp.estimate.respacing.adopt_limit_mm` and the
      relaxed estimate fits the contacts better (converged, plausible, lower data terms and
      residual: :func:`tactile_nlp.estimate.respacing.data_prefer_relaxed`), the spacing
      term was pulling a well-observed outline off its contacts, and the relaxed estimate
      is the result where its contacts covered the outline
      (:func:`tactile_nlp.estimate.respacing.well_seen`) and its own check confirms it
      (S relaxed once more, the outline moves within the limit) (simulated logs: the triangle of
      4,000 steps with 0.05 mm contact noise, the spacing term 582 of the cost 598, G 0.205 to
      0.047 mm; hexagons of 3,500 and 7,000 steps, G 0.33 and 0.12 to 0.03 and 0.02 mm);
    - where it still moves more than :func:`tactile_nlp.estimate.respacing.decided_limit_mm`
      (or the relaxed estimate does not fit better), the spacing term rather than the data
      placed it, and the result is no success."""

    name = "spacing check"
    records_itself = True

    def run(self, ctx: StageContext, requested: Problem, prev: Estimate | None) -> Estimate:
        assert prev is not None, "the check follows the solves"
        if blown_up(prev) or getattr(prev, "nlp", None) is None:  # nothing to re-solve
            return prev
        problem = _as_solved(requested, ctx, prev)
        w = problem.estimation.weights
        e, moved, limit = self._relaxed(ctx, problem, prev, respacing.RELAX)
        if e is None:
            return prev
        kpp = len(prev.knots) / max(len(prev.shape), 1)
        noise = prev.plausibility.contact_noise_mm if prev.plausibility is not None else None
        prefer, why = respacing.data_prefer_relaxed(prev, e)
        seen = prev.plausibility is None or respacing.well_seen(prev.plausibility.coverage)
        if moved > respacing.adopt_limit_mm(noise, kpp) and prefer and seen:
            adopted = self._adopt(ctx, problem, prev, e, moved, why)
            if adopted is not None:
                return adopted
        if moved > limit:
            prev.fail(respacing.undecided_warning(moved, limit, w.S))
        return prev

    @staticmethod
    def _relaxed(ctx: StageContext, problem: Problem, prev: Estimate, relax: float
                 ) -> tuple[Estimate | None, float, float]:
        """``problem`` re-solved from ``prev`` with S times ``relax`` (capped iterations):
        the re-solve (None: unfinished, no verdict), how far the outline moved and the
        limit; the figures go to ``prev.plausibility``."""
        est = problem.estimation
        w = est.weights
        cap = min(est.solver.max_iter, respacing.CHECK_MAX_ITER)
        relaxed = with_estimation(problem, weights=replace(w, S=relax * w.S),
                                  solver=replace(est.solver, max_iter=cap))
        with solve_progress.attempt(f"the spacing check: the spacing weight S {relax * w.S:g} "
                                    f"instead of {w.S:g}"):
            e = ctx.solve(relaxed, prev, False)
        pl = prev.plausibility
        if pl is not None:  # the check's own figures (it led to nothing: not a stage)
            pl.spacing_check = {"weight_S": relax * w.S, "status": e.solve.status,
                                "iterations": int(e.solve.iterations),
                                "solve_s": float(e.solve.solve_s)}
        if blown_up(e) or not e.solve.success:  # no verdict from an unfinished re-solve
            return None, 0.0, 0.0
        moved = choice.disagreement_mm(prev, e)
        noise = pl.contact_noise_mm if pl is not None else None
        limit = respacing.decided_limit_mm(noise, len(prev.knots) / max(len(prev.shape), 1))
        if pl is not None:
            pl.spacing_moved_mm, pl.spacing_limit_mm = float(moved), float(limit)
        return e, float(moved), float(limit)

    def _adopt(self, ctx: StageContext, problem: Problem, prev: Estimate, e: Estimate,
               moved: float, why: str) -> Estimate | None:
        """The relaxed estimate ``e`` as the result, ``prev`` recorded, where its own check
        confirms it (its spacing weight relaxed once more, the outline moves within the
        limit); None where it does not (no verdict, or it moves further): ``prev`` stays
        and is judged by its own move (a 2,000-step hexagon with 0.05 mm noise, 0.8
        revolutions: G 7.1 mm, the relaxed estimate 7.7 mm, whose check ran to its cap)."""
        w = problem.estimation.weights
        relaxed = with_estimation(problem, weights=replace(w, S=respacing.RELAX * w.S))
        again, moved2, limit2 = self._relaxed(ctx, relaxed, e, respacing.RELAX)
        if again is None or moved2 > limit2:
            prev.warnings.append(respacing.unconfirmed_warning(
                moved, w.S, None if again is None else moved2, limit2))
            return None
        _supersede(prev, e, f"spacing weight S {w.S:g} (with S x {respacing.RELAX:g} the "
                   f"outline moved {moved:.3g} mm)")
        e.warnings.append(respacing.adopted_warning(moved, w.S, why))
        return e


# the hard re-solve starts at the soft result; its last iterate is judged by the checks
# (the simulated ellipse: within the constraint tolerance and G 0.64 mm by iteration 10)
HARD_CHECK_MAX_ITER = 50
HARD_CHECK_RAD = 0.1  # the soft estimate may turn this much differently from a hard fit
HARD_CHECK_MM = 2.0  # ... and move its centroid this much differently


class HardCheck(Stage):
    """Soft motion, mode PS: the result re-solved with the motion model hard, warm-started
    from it (at most :data:`HARD_CHECK_MAX_ITER` iterations). Where that solve's last
    iterate passes every check against the data (the hard constraints met within their
    tolerance, its contacts on its outline within the residual limit: IPOPT's own
    convergence is not needed, only that such poses exist), the contacts are explained by
    poses that follow the pushing model. A soft estimate that turns more than
    :data:`HARD_CHECK_RAD` differently at some knot (or whose centroid is more than
    :data:`HARD_CHECK_MM` elsewhere) then departed from the model without the data asking
    for it, and the contacts do not decide between the two: no success (the simulated
    ellipse, 16 control points: the soft poses bend by up to 0.48 rad from the truth so that
    the polygon fits the curve better, G 2.36 mm; the hard iterate G 0.64 mm). A hard
    iterate that fails a check (violated constraints, contacts missed) gives no verdict:
    the model may not explain the data, which is what soft motion is for. The figures:
    ``plausibility.hard_check``."""

    name = "hard-motion check"
    records_itself = True

    def run(self, ctx: StageContext, requested: Problem, prev: Estimate | None) -> Estimate:
        assert prev is not None, "the check follows the solves"
        if (getattr(prev, "nlp", None) is None or not prev.solve.success
                or not plausible(prev)):  # exit 3 already: nothing to cross-check
            return prev
        problem = _as_solved(requested, ctx, prev)
        est = problem.estimation
        hard = with_estimation(problem, motion="hard", solver=replace(
            est.solver, max_iter=min(est.solver.max_iter, HARD_CHECK_MAX_ITER)))
        e = ctx.solve(hard, prev, False)
        dq = e.poses - prev.poses
        turn = float(np.max(np.abs(np.angle(np.exp(1j * dq[:, 2])))))
        move = float(np.max(np.hypot(dq[:, 0], dq[:, 1])))
        fits = e.plausibility is not None and plausible(e)

        figures = {"status": e.solve.status, "iterations": int(e.solve.iterations),
                   "constraint_violation": _finite(e.solve.constraint_violation),
                   "solve_s": _finite(e.solve.solve_s), "plausible": bool(fits),
                   "rotation_gap_rad": _finite(turn), "centroid_gap_mm": _finite(move),
                   "residual_mm": None if e.plausibility is None
                   else _finite(e.plausibility.residual_mm)}
        if prev.plausibility is not None:
            prev.plausibility.hard_check = figures
        if fits and (turn > HARD_CHECK_RAD or move > HARD_CHECK_MM):
            res = e.plausibility.residual_mm if e.plausibility is not None else None
            fit = "" if res is None else f" (its contacts {res:.3g} mm RMS from its outline)"
            prev.fail(
                f"hard-motion check: poses that follow the pushing model (a hard-motion solve "
                f"started from this estimate, {e.solve.iterations} iterations) fit the "
                f"contacts too{fit} and pass every check, yet they "
                f"differ from the soft ones by up to {turn:.3g} rad and {move:.3g} mm "
                f"(limit {HARD_CHECK_RAD:g} rad, {HARD_CHECK_MM:g} mm): the contacts do not "
                "ask for the soft motion's departure from the pushing model, and they do not "
                "decide between the two (the soft poses may bend to fit the outline's "
                "polygon); solve with estimation.motion: hard, or log more of the object")
        return prev


def _as_solved(requested: Problem, ctx: StageContext, e: Estimate) -> Problem:
    """The problem ``e`` solves: the request with what the stages settled on and each
    physics quantity free or known as it was in ``e``'s NLP."""
    problem = with_estimation(requested, **ctx.settled) if ctx.settled else requested
    st = e.nlp.structure
    free = {"c": st.limit_surface == "free", "mu_c": st.friction == "free",
            "probe_offset": st.probe_offset == "free"}
    physics = replace(problem.estimation.physics,
                      **{q: "free" if f else "known" for q, f in free.items()})
    robust = problem.estimation.robust if st.robust != "none" else "none"
    return _carry_radius(with_estimation(problem, physics=physics, robust=robust,
                                         limit_surface="free" if free["c"] else "shape"), e)


def _first_problem(e: Estimate) -> str:
    """The first check ``e`` failed ('' where it failed none)."""
    return e.plausibility.problems[0] if e.plausibility and e.plausibility.problems else ""


def _tried_records(tried: list[tuple[str, Estimate]], but: Estimate | None = None
                   ) -> list[record.Stage]:
    """The ``tried`` solves (except ``but``) as stage records, each after its own earlier
    solves (a coarse stage, a solve it replaced), which would otherwise be lost."""
    return [r for label, e in tried if e is not but
            for r in list(e.stages) + [e.stage_record(label)]]


def _keep(prev: Estimate, tried: list[tuple[str, Estimate]], warning: str) -> Estimate:
    """``prev`` kept over the ``tried`` solves, which are recorded as its stages."""
    prev.stages = prev.stages + _tried_records(tried)
    prev.warnings.append(warning)
    return prev


def _choose(prev: Estimate, best: Estimate, tried: list[tuple[str, Estimate]],
            label: str) -> Estimate:
    """``best`` (prev itself, or one of ``tried``, or the re-solve with the unidentified
    physics held) with the others recorded as stages, and a note naming the solve that is
    the result (the stages list only the others: without it a result that is the second of
    two free solves reads as the first)."""
    if best is prev:
        return _keep(prev, tried, "physics: the result is the solve with the prior physics")
    _supersede(prev, best, label)
    best.stages += _tried_records(tried, but=best)
    name = next((lab for lab, e in tried if e is best),
                "unidentified physics held at the belief")
    best.notes = _merged(best.notes, [
        f"the result is the physics stage's solve '{name}' (cost {choice.cost(best):.6g}, against "
        f"{choice.cost(prev):.6g} with the prior physics); result.json stages lists the "
        "others"])
    return best


def plan(problem: Problem, n_rows: int, warm: bool = False) -> list[Stage]:
    """The stages a problem asks for on a log of ``n_rows`` rows. ``warm``: the job starts
    from a given estimate, which replaces the coarse, recovery, radius-search and robust
    stages."""
    est = problem.estimation
    staged = staged_physics(problem)
    free_c = bool(staged)
    robust = est.robust != "none" and not warm
    search = est.probe_radius_search.enabled and not warm
    stages: list[Stage] = []
    coarse = None if warm else coarse_stage_of(problem, n_rows)
    if coarse is not None:
        stages.append(Coarse(coarse.subsample, coarse.n_points))
    after_main = search or robust or free_c
    stages.append(Main(final=not after_main, given_start=warm))
    if est.recover and not warm:  # a given start (a peer's, a warm job's) is taken as it is
        stages.append(Recover(final=not after_main))
    if search:
        stages.append(RadiusSearch(final=not (robust or free_c)))
    if robust:
        stages.append(Robust(final=not free_c))
    if free_c:
        stages.append(FreeC(staged, from_start=bool(auto_physics(problem))))
    if est.mode == "PS" and est.weights.S > 0 and not warm:
        stages.append(SpacingCheck())
    if est.mode == "PS" and est.motion == "soft" and not warm:
        stages.append(HardCheck())
    return stages


def run(stages: list[Stage], ctx: StageContext, requested: Problem,
        warm: Estimate | None = None) -> Estimate:
    """Run the stages in order; each superseded estimate is recorded in the next one's
    ``stages`` (its guess, guess time and warnings carried forward). Where a stage left a
    second candidate (``ctx.alternative``) and the result fails a check, the later checks
    judge that candidate too, and it is the result where it passes them all
    (:func:`_take_back`); where the first passes, it is the result."""
    current = warm
    alt: Estimate | None = None  # the second candidate, and the checks it is to go through
    checks: list[Stage] = []
    for i, stage in enumerate(stages):
        later = not isinstance(stage, (Coarse, Main, Recover))
        if isinstance(stage, (SpacingCheck, HardCheck)) and (current is None
                                                              or blown_up(current)):
            continue  # nothing to check
        if later and current is not None and blown_up(current):
            current.warnings.append(f"stage '{stage.name}' not run: it would start from an "
                                    "implausible estimate")
            continue
        if isinstance(stage, Recover) and current is not None and not blown_up(current):
            continue  # plausible: nothing to recover (and nothing to report)
        est = stage.problem(requested, current).estimation
        n_rows = ctx.n_rows()
        shape = (f"the known outline ({len(ctx.truth.vertices)} vertices)"
                 if est.mode == "P" and ctx.truth is not None
                 else f"{est.control_points} control points")
        label = f"{ctx.label_prefix}{_which(stage, stages)} ({stage.name})"
        _progress.info("%s: %d knots, %s ...", label, len(range(0, n_rows, est.subsample)),
                       shape)
        with solve_progress.stage(label):  # its IPOPT progress lines name it
            nxt = stage.run(ctx, requested, current)
        first_from_warm = i == 0 and warm is not None  # a given start is not a stage
        if later and current is not None and worse(nxt, current):
            _fall_back(current, nxt, stage.name)
            continue
        if current is not None and nxt is not current and not (first_from_warm
                                                                or stage.records_itself):
            _supersede(current, nxt, stage.label(current))
        current = nxt
        if (isinstance(stage, FreeC) and ctx.alternative is not None
                and ctx.alternative is not current):
            alt, checks = ctx.alternative, [s for s in stages[i + 1:]
                                            if isinstance(s, (SpacingCheck, HardCheck))]
    assert current is not None
    if ctx.undecided is not None:  # whatever a later stage made of it
        current.fail(ctx.undecided)
    elif alt is not None and not passes(current):  # the second candidate, checked alike
        for stage in checks:
            alt = _check_alternative(stage, stages, ctx, requested, alt)
        if passes(alt):
            return _take_back(current, alt, ctx.alternative_warnings)
    return current


def passes(e: Estimate) -> bool:
    """The estimate passed every check: a converged solve, plausible, no failure named."""
    return bool(e.solve.success) and plausible(e) and not e.failures


def _check_alternative(stage: Stage, stages: list[Stage], ctx: StageContext,
                       requested: Problem, alt: Estimate) -> Estimate:
    """A check stage run on the second candidate as on the first: nothing done on a
    blow-up; a check's estimate that is worse gives way to it (recorded, no success)."""
    if blown_up(alt):
        return alt
    label = f"{ctx.label_prefix}{_which(stage, stages)} ({stage.name})"
    _progress.info("%s, on the estimate with the physics held at the belief ...", label)
    with solve_progress.stage(f"{label}, held physics"):
        nxt = stage.run(ctx, requested, alt)
    if worse(nxt, alt):
        _fall_back(alt, nxt, stage.name)
        return alt
    return nxt


HELD_TAKEN = "the estimate with the physics held at the belief passes every check"


def _take_back(primary: Estimate, alt: Estimate, held_warnings: list[str]) -> Estimate:
    """``alt`` (the physics held at the belief) as the result over ``primary`` (the loose
    free physics, which failed a later check): ``primary``'s solves that ``alt`` does not
    record already, then ``primary`` itself, become its stages; its warnings, notes."""
    def same(a: record.Stage, b: record.Stage) -> bool:  # one solve, whatever its label
        return replace(a, stage="") == replace(b, stage="")

    label = "physics free, kept loose over the held physics; it failed a later check"
    extra = [s for s in primary.stages if not any(same(s, t) for t in alt.stages)]
    alt.stages = alt.stages + extra + [primary.stage_record(label)]
    alt.notes = _merged(alt.notes, primary.notes,
                        [superseded(label, w) for w in primary.warnings],
                        [f"physics: the estimate with the physics free was kept loose (held "
                         f"at the belief, the solve failed the checks against the data), then "
                         f"failed a later check ({primary.failure}); after the same checks "
                         f"{HELD_TAKEN} and is the result (the free one: result.json, "
                         "stages)"])
    alt.warnings = alt.warnings + [w for w in held_warnings if w not in alt.warnings]
    return alt


def _which(stage: Stage, stages: list[Stage]) -> str:
    """'stage k of n', counting the stages that always run (a recovery runs only after an
    implausible estimate: it is named, not counted)."""
    if isinstance(stage, Recover):
        return "extra stage, the estimate being implausible"
    counted = [s for s in stages if not isinstance(s, Recover)]
    return f"stage {counted.index(stage) + 1} of {len(counted)}"


def _fall_back(kept: Estimate, failed: Estimate, name: str) -> None:
    """A later stage's implausible estimate gives way to the one before it: recorded, and
    the job is no success (it did not do what was asked)."""
    kept.stages = kept.stages + failed.stages + [failed.stage_record(f"{name} (implausible)")]
    problems = "; ".join(failed.plausibility.problems) if failed.plausibility else ""
    kept.fail(f"stage '{name}' gave an implausible estimate ({problems}); the result is the "
              "estimate before it")


def _supersede(first: Estimate, second: Estimate, label: str) -> None:
    """``second`` with ``first`` recorded as its earlier stage."""
    second.stages = first.stages + [first.stage_record(label)] + second.stages
    second.guess, second.metrics_initial = first.guess, first.metrics_initial
    second.guess_s += first.guess_s
    later = set(second.warnings)  # a warning the later stage repeats is said once, by it
    second.notes = _merged(first.notes, [superseded(label, w) for w in first.warnings if w
                                         not in later and w.split(": ", 1)[-1] not in later],
                           second.notes)


def superseded(label: str, warning: str) -> str:
    """An earlier stage's ``warning`` as the result's note: what went wrong in the solve a
    later stage replaced, not a warning of the result."""
    return f"superseded stage '{label}': {warning}"


def _merged(*notes: list[str]) -> list[str]:
    """The ``notes`` lists one after the other, each line once."""
    return list(dict.fromkeys(n for part in notes for n in part))
