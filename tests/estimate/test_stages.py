"""The stage list and what happens to an implausible estimate: a blow-up that IPOPT calls
solved exits 3, the recovery's order and records (on stand-in solves), later stages that do
not start from a blow-up."""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
import pytest

from tactile_nlp.base import record
from tactile_nlp.cli import main
from tactile_nlp.config.problem import load_problem
from tactile_nlp.data.contact_log import save_csv
from tactile_nlp.estimate import stages
from tactile_nlp.estimate.outcome import Estimate
from tactile_nlp.estimate.pipeline import load_data
from tactile_nlp.estimate.plausibility import Plausibility


@dataclass
class FakeEstimate:
    """What the stages read of an estimate."""

    name: str
    ok: bool
    knots: np.ndarray = field(default_factory=lambda: np.arange(0, 1200, 10))
    shape: np.ndarray = field(default_factory=lambda: np.zeros((8, 2)))
    stages: list = field(default_factory=list)
    warnings: list = field(default_factory=list)
    notes: list = field(default_factory=list)
    guess: object = None
    metrics_initial: dict = field(default_factory=dict)
    guess_s: float = 0.0
    solve: object = None
    plausibility: Plausibility | None = None
    failures: list = field(default_factory=list)
    fail = Estimate.fail  # no success, for a reason said as a warning

    def __post_init__(self) -> None:
        self.plausibility = Plausibility(problems=[] if self.ok else [f"{self.name} blew up"],
                                         codes=[] if self.ok else ["shape"])
        self.solve = type("S", (), {"success": self.ok})()

    def stage_record(self, label: str) -> record.Stage:
        return record.Stage(label, len(self.knots), len(self.shape), "shape", "none",
                            self.name, self.ok, 1, 0.0, 0.0, None, None)


def _unconverged() -> FakeEstimate:
    e = FakeEstimate("main", True)
    e.ok = False
    e.plausibility = Plausibility(problems=["the hard constraints are violated"],
                                  codes=["constraints"])
    return e


def _context(outcomes: dict[str, bool], calls: list[str]) -> stages.StageContext:
    """Solves that are plausible or not by what they solve: 'coarse' (fewer knots),
    'robust' (a robust loss) or 'main', each from the guess or ' warm' (from a start;
    without its own entry, as from the guess)."""

    def solve(problem, warm, final):  # noqa: ANN001, ANN202
        est = problem.estimation
        kind = "robust" if est.robust != "none" else "coarse" if est.subsample > 10 else "main"
        kind += "" if warm is None else " warm"
        calls.append(kind)
        return FakeEstimate(kind, outcomes.get(kind, outcomes.get(kind.split()[0])))

    log = type("L", (), {"__len__": lambda self: 1200, "in_contact": None})()
    return stages.StageContext(log, None, solve)


@pytest.fixture
def problem(square_yaml):
    return load_problem(square_yaml, ["data.simulate.steps=1200", "estimation.subsample=10"])


def test_a_plausible_main_estimate_is_kept(problem):
    calls = []
    ctx = _context({"main": True, "coarse": True, "robust": True}, calls)
    out = stages.run(stages.plan(problem, 1200), ctx, problem)
    assert calls == ["main"] and out.name == "main" and out.stages == []


def test_the_coarse_restart_comes_first(problem):
    calls = []
    ctx = _context({"main": False, "coarse": True, "main warm": True, "robust": True}, calls)
    plan = stages.plan(problem, 1200)
    assert [s.name for s in plan] == ["main", "recover", "spacing check"]
    out = stages.run(plan, ctx, problem)
    # from the guess: 30 knots (a quarter of 120), then the requested size from it
    assert calls == ["main", "coarse", "main warm"]
    assert out.name == "main warm" and out.ok
    assert [s.stage for s in out.stages] == ["implausible (replaced by the recovery)",
                                            "recovery, coarse restart (30 knots): first"]
    assert any("recovered by a coarse restart" in w for w in out.warnings)


def test_then_a_robust_restart_then_it_gives_up(problem):
    calls = []
    ctx = _context({"main": False, "coarse": False, "robust": True}, calls)
    out = stages.run(stages.plan(problem, 1200), ctx, problem)
    # the coarse restart's blow-up starts nothing: the final solve and the robust one start
    # from the guess; the requested problem is then solved from the robust estimate
    ctx = _context({"main": False, "coarse": False, "robust": True, "main warm": True}, calls)
    calls.clear()
    out = stages.run(stages.plan(problem, 1200), ctx, problem)
    assert calls == ["main", "coarse", "main", "robust", "main warm"]
    assert out.name == "main warm" and out.ok
    assert any("recovered by a robust (huber) restart" in w for w in out.warnings)
    calls.clear()
    ctx = _context({"main": False, "coarse": False, "robust": False}, calls)
    out = stages.run(stages.plan(problem, 1200), ctx, problem)
    assert out.name == "main" and not out.solve.success
    assert "no recovery found a plausible estimate" in out.warnings[-1]
    assert "coarse restart (30 knots): final: main blew up" in out.warnings[-1]
    assert len(out.stages) == 4  # the coarse restart's two solves, the robust try's two
    calls.clear()  # an unconverged main solve (violated constraints only) is not restarted
    ctx = _context({"main": False}, calls)
    unconverged = stages.plan(problem, 1200)
    out = stages.run(unconverged, type(ctx)(ctx.log, None, lambda p, w, f: _unconverged()),
                     problem)
    assert not out.ok and out.stages == []


def test_no_recovery_when_switched_off_or_from_a_given_start(problem):
    off = stages.plan(replace(problem, estimation=replace(problem.estimation, recover=False)),
                      1200)
    assert [s.name for s in off] == ["main", "spacing check"]
    assert [s.name for s in stages.plan(problem, 1200, warm=True)] == ["main"]


def test_later_stages_do_not_start_from_a_blow_up(problem):
    staged = replace(problem, estimation=replace(problem.estimation, limit_surface="staged",
                                                 recover=False))
    calls = []
    ctx = _context({"main": False, "coarse": True, "robust": True}, calls)
    out = stages.run(stages.plan(staged, 1200), ctx, staged)
    assert calls == ["main"]  # the free-c stage was not run
    assert "stage 'free c' not run" in out.warnings[-1]


def test_an_implausible_later_stage_gives_way_to_the_plausible_one_before(problem):
    """A robust stage that ends with its constraints violated (implausible, not blown up)
    does not replace the plausible main estimate: the main one is returned, no success."""
    robust = replace(problem, estimation=replace(problem.estimation, robust="huber",
                                                 recover=False))
    calls = []

    def solve(p, warm, final):  # noqa: ANN001, ANN202
        calls.append(p.estimation.robust)
        return FakeEstimate("main", True) if p.estimation.robust == "none" else _unconverged()

    ctx = _context({}, calls)
    out = stages.run(stages.plan(robust, 1200), type(ctx)(ctx.log, None, solve), robust)
    assert calls == ["none", "huber"]
    assert out.name == "main" and out.plausibility.ok and not out.solve.success
    assert "stage 'robust' gave an implausible estimate" in out.warnings[-1]
    assert [s.stage for s in out.stages] == ["robust (implausible)"]
    assert stages.worse(_unconverged(), FakeEstimate("main", True))
    assert not stages.worse(FakeEstimate("main", True), _unconverged())
    assert not stages.worse(_unconverged(), _unconverged())


# --- end to end: a blow-up IPOPT calls solved ------------------------------------------


def test_a_blow_up_exits_3_with_what_went_wrong(square_yaml, tmp_path, capsys):
    """A square log whose time stamps jump every other row: every interval reads as a
    contact loss, the poses are free and run away (the object travels metres and spins 50
    rad for 24 cm of probe travel). IPOPT stops as Solved_To_Acceptable_Level; the estimate
    is no solution: exit 3, and the warnings say why (the travel against the probe's, the
    intervals without a motion term), after the recovery tried and failed. (Without the
    free-space term and the gap prior: with them IPOPT does not call this iterate solved.)"""
    sim = load_problem(square_yaml, ["data.simulate.steps=1200"])
    log, _, _ = load_data(sim)
    rows = np.arange(len(log))
    save_csv(replace(log, t=rows + 10.0 * (rows // 2)), tmp_path / "jumpy.csv")
    (tmp_path / "p.yaml").write_text("probe: {radius: 5.0}\ndata: {log: jumpy.csv}\n"
                                     "estimation: {subsample: 10, control_points: 6, "
                                     "weights: {F: 0.0, gap: 0.0}, solver: {max_iter: 100}}\n")
    out = tmp_path / "out"
    assert main(["solve", str(tmp_path / "p.yaml"), "--out", str(out), "--no-plots"]) == 3
    r = record.Result.from_dict(__import__("json").loads((out / "result.json").read_text()))
    assert r.status == "Solved_To_Acceptable_Level" and not r.success  # IPOPT: "solved"
    text = " ".join(r.warnings)
    assert "implausible estimate (IPOPT: Solved_To_Acceptable_Level)" in text
    assert "0 of 119 intervals have a motion term" in text and "no recovery found" in text
    pl = r.plausibility
    assert pl["centroid_path_mm"] > 4 * pl["probe_path_mm"] and pl["problems"]
    # the log turns less than a revolution: the paper's guess was tried too (and blew up)
    assert [s.stage.split(":")[0] for s in r.stages] == [
        "from the paper's guess (a revolution assumed)"] + [
        "recovery, coarse restart (30 knots)"] * 2 + ["recovery, robust (huber) restart"] * 2
    assert "WARNING: implausible estimate" in capsys.readouterr().err


def _costed(name: str, f: float, converged: bool) -> FakeEstimate:
    e = FakeEstimate(name, True)
    status = "Solved_To_Acceptable_Level" if converged else "Maximum_Iterations_Exceeded"
    e.solve = type("S", (), {"success": converged, "f": f, "status": status})()
    return e


def test_a_coarse_start_that_does_not_finish_gives_way_to_the_direct_solve(problem):
    """The coarse-started solve unconverged (the engine's rough hexagon at stride 40): the
    problem is solved from the guess too, and the converged one is kept."""
    calls = []

    def solve(p, warm, final):  # noqa: ANN001, ANN202
        calls.append(warm)
        return _costed("direct", 1699.6, True)

    ctx = stages.StageContext(None, None, solve)
    out = stages._or_direct(ctx, problem, _costed("from coarse", 1706.5, False), True, "d")
    assert calls == [None] and out.name == "direct"
    assert [s.stage for s in out.stages] == ["from the coarse stage (replaced: unconverged)"]
    # the direct solve costlier and unconverged too: the coarse-started one stays
    calls.clear()
    ctx.solve = lambda p, w, f: _costed("direct", 9000.0, False)
    out = stages._or_direct(ctx, problem, _costed("from coarse", 1706.5, False), True, "d")
    assert out.name == "from coarse" and [s.stage for s in out.stages] == ["d"]


def test_a_converged_poor_fit_from_the_coarse_stage_is_kept_over_a_cheaper_unconverged_one(
        problem):
    """The engine's clean ellipse with known physics: the solve from the coarse stage
    converged (IPOPT) but fits the contacts poorly (a residual problem clears
    ``solve.success``, no blow-up); it is kept, and the solve from the guess is not run.
    Where it is run (the coarse-started solve unconverged), a converged one wins over an
    unconverged iterate of lower cost (that cost is bought by violated constraints)."""
    ctx = stages.StageContext(None, None, lambda p, w, f: pytest.fail("no second solve"))
    poor = _costed("from coarse", 25688.0, True)
    poor.solve.success = False  # the residual check's verdict
    poor.plausibility = Plausibility(problems=["the contacts sit 0.31 mm"], codes=["residual"])
    assert stages._or_direct(ctx, problem, poor, True, "d") is poor
    unconverged = _costed("from coarse", 1076.0, False)
    unconverged.plausibility = Plausibility(problems=["violated"], codes=["constraints"])
    direct = _costed("direct", 25688.0, True)
    direct.solve.success = False
    direct.plausibility = Plausibility(problems=["the contacts sit 0.31 mm"],
                                       codes=["residual"])
    ctx.solve = lambda p, w, f: direct
    assert stages._or_direct(ctx, problem, unconverged, True, "d") is direct


def test_a_coarse_start_that_finishes_is_not_doubled(problem):
    ctx = stages.StageContext(None, None, lambda p, w, f: pytest.fail("no second solve"))
    first = _costed("from coarse", 12.0, True)
    assert stages._or_direct(ctx, problem, first, True, "d") is first


def test_the_radius_search_judges_radii_with_the_staged_physics_free(square_yaml,
                                                                     monkeypatch):
    """On a log (c and mu_c staged) each radius is judged by a solve with them free, as the
    physics stage will leave them: a cost that only the prior physics' solve prefers at
    the bracket's end (the engine's square: 4.03 mm, G 1.39 mm) does not pick the radius.
    The radius found is then solved once with the prior physics (the physics stage's
    start)."""
    p = load_problem(square_yaml, ["data.simulate.steps=1200", "estimation.subsample=10",
                                   "estimation.probe_radius_search.enabled=true",
                                   "estimation.physics.c=staged",
                                   "estimation.physics.mu_c=staged"])
    calls = []

    def solve(problem, warm, final):  # noqa: ANN001, ANN202
        ph = problem.estimation.physics
        r = problem.estimator_probe_radius()
        free = ph.c == "free"
        calls.append((round(r, 3), free))
        # the prior physics' cost falls toward small radii, the free physics' is least at 4.8
        f = (r - 4.8) ** 2 if free else 100.0 * r
        e = _costed(f"r {r:.3f} {'free' if free else 'prior'}", f, True)
        e.probe_radius = r
        return e

    ctx = stages.StageContext(None, None, solve)
    main_solve = _costed("main", 500.0, True)
    # physics staged explicitly (an MIT import): judged with the prior physics, as before
    out = stages.RadiusSearch(final=False).run(ctx, p, main_solve)
    assert not any(free for _, free in calls) and out.probe_radius < 4.1
    calls.clear()
    # the physics estimated by default (auto on a log: staged, freed after the prior's solve)
    monkeypatch.setattr(stages, "auto_physics", lambda problem: ["mu_c"])  # c explicit
    stages.RadiusSearch(final=False).run(ctx, p, main_solve)
    assert not any(free for _, free in calls)
    calls.clear()
    monkeypatch.setattr(stages, "auto_physics", lambda problem: ["c", "mu_c"])
    out = stages.RadiusSearch(final=False).run(ctx, p, main_solve)
    searched = [c for c in calls[:-1]]
    assert all(free for _, free in searched) and len(searched) >= 8
    assert calls[-1][1] is False  # the prior physics at the radius found
    assert calls[-1][0] == pytest.approx(4.8, abs=0.1)
    assert out.name.endswith("prior") and out.probe_radius == pytest.approx(4.8, abs=0.1)
    assert "radius 5.000 mm" in [s.stage for s in out.stages]


def test_the_physics_stage_prefers_a_converged_free_solve_to_a_cheaper_unconverged_one(
        square_yaml, monkeypatch):
    """The engine's clean triangle: neither free solve fits within the residual limit; the
    one from the start converged (cost 1,626), the one from the prior physics' solve ran to
    the iteration cap at a lower cost (1,392). The converged one is the result."""
    from tactile_nlp.estimate import physics_choice

    p = load_problem(square_yaml, ["data.simulate.steps=1200", "estimation.subsample=10",
                                   "estimation.physics.c=staged",
                                   "estimation.physics.mu_c=staged"])

    def poor(name: str, f: float, conv: bool) -> FakeEstimate:
        e = _costed(name, f, conv)
        e.solve.success = False
        e.plausibility = Plausibility(problems=["the contacts sit 0.34 mm"], codes=["residual"])
        e.physics = {"mu": 0.25}
        return e

    prior = poor("prior", 59075.0, True)
    ctx = stages.StageContext(None, None, lambda pr, warm, final: (
        poor("capped", 1392.0, False) if warm is prior else poor("from start", 1626.0, True)))
    monkeypatch.setattr(physics_choice, "unidentified", lambda e, pr, q: ([], {}, None))
    out = stages.FreeC(["c", "mu_c"], from_start=True).run(ctx, p, prior)
    assert out.name == "from start"


def test_the_physics_stage_names_the_free_solve_it_keeps_and_records_the_others_stages(
        square_yaml, monkeypatch):
    """A short engine square: the prior physics' solve implausible (cost 1,026), the free
    solve from the start plausible (3,055, after a coarse solve of its own), the free solve
    from the prior physics' solve the result (4.44). The result's stages listed only the
    other two, nothing said the result was the second free solve, and the from-start solve's
    own coarse stage was dropped."""
    from tactile_nlp.estimate import physics_choice

    p = load_problem(square_yaml, ["data.simulate.steps=1200", "estimation.subsample=10",
                                   "estimation.physics.c=staged",
                                   "estimation.physics.mu_c=staged"])
    prior = _costed("prior", 1026.0, True)
    prior.plausibility = Plausibility(problems=["the contacts sit 0.546 mm"],
                                      codes=["residual"])
    prior.physics = {"mu": 0.25}
    start = _costed("from start", 3054.7, True)
    start.stages = [record.Stage("coarse, physics free", 40, 8, "free", "none",
                                 "Maximum_Iterations_Exceeded", False, 50, 0.0, 0.0, 900.0,
                                 None)]

    def solve(pr, warm, final):  # noqa: ANN001, ANN202
        return _costed("from prior", 4.44, True) if warm is prior else start

    monkeypatch.setattr(stages.FreeC, "_from_start", lambda self, ctx, free: solve(
        free, None, True))
    monkeypatch.setattr(physics_choice, "data_prefer", lambda b, pr: (True, ""))
    monkeypatch.setattr(physics_choice, "unidentified", lambda e, pr, q: ([], {}, None))
    out = stages.FreeC(["c", "mu_c"], from_start=True).run(stages.StageContext(
        None, None, solve), p, prior)
    assert out.name == "from prior"
    assert [s.stage for s in out.stages] == [
        "physics known: c from the shape, mu_c = 0.25", "coarse, physics free",
        "physics free from the start"]
    assert any("the result is the physics stage's solve 'physics free from the prior "
               "physics' solve'" in n
               for n in out.notes)


def test_two_starts_of_a_partial_log_decide_only_where_both_converged(problem):
    """A 1,500-step square with 0.08 mm noise (0.57 revolutions): the partial-log start at
    the iteration cap (cost 1,389, G 24.6 mm), the paper's at cost 5.55 (G 0.59 mm): the
    cost ratio decides nothing, the two disagree, no success. Both converged at the same
    costs: the data decide (the 2,000-step square: 109.9 against 2.19, G 0.083 mm)."""
    for conv, ok in ((False, False), (True, True)):
        first = _costed("partial", 1389.0, conv)
        first.poses = np.zeros((len(first.knots), 3))
        paper = _costed("paper", 5.55, True)
        paper.poses = np.zeros((len(paper.knots), 3))
        paper.poses[:, 0] = 20.0  # 20 mm apart
        square = np.array([[-50, -50], [0, -50], [50, -50], [50, 0], [50, 50], [0, 50],
                           [-50, 50], [-50, 0]], dtype=float)
        first.shape, paper.shape = square, square.copy()
        ctx = stages.StageContext(None, None, lambda p, w, f, paper=paper: paper)
        best = stages.Main(final=True)._second_start(ctx, problem, first)
        assert best is paper
        assert (ctx.undecided is None) is ok, conv
        if not ok:
            assert "not both converged" in ctx.undecided


def test_a_partial_log_gets_its_second_start_after_a_coarse_stage_too(problem):
    """The engine's rough ellipse cut to its first 25 % of rows (0.34 revolutions, a coarse
    stage of 8 control points): the main stage started from the coarse stage, which started
    from the same partial-log guess, and no second start ran: exit 0 at G 19.4 mm. The
    paper's guess is solved too; where the two starts end apart at costs that do not
    decide, the log does not decide the estimate (no success)."""
    from types import SimpleNamespace

    square = np.array([[-50, -50], [0, -50], [50, -50], [50, 0], [50, 50], [0, 50],
                       [-50, 50], [-50, 0]], dtype=float)
    calls: list = []

    def solve(p, warm, final):  # noqa: ANN001, ANN202
        partial = p.estimation.initial_guess.partial_logs
        calls.append(("partial" if partial else "paper", warm is not None))
        e = _costed("partial" if partial else "paper", 100.0 if partial else 110.0, True)
        e.guess = SimpleNamespace(method="partial: circle behind the first contact"
                                  if partial else "paper")
        e.shape, e.poses = square.copy(), np.zeros((len(e.knots), 3))
        e.poses[:, 0] = 0.0 if partial else 20.0  # 20 mm apart
        return e

    ctx = stages.StageContext(None, None, solve)
    coarse = _costed("coarse", 50.0, True)
    best = stages.Main(final=True).run(ctx, problem, coarse)
    assert calls == [("partial", True), ("paper", False)]
    assert best.name == "partial" and "the log does not decide" in ctx.undecided
    assert [s.stage for s in best.stages] == ["from the paper's guess (a revolution assumed)"]


# --- soft motion: the hard-motion check ----------------------------------------------------


def _hard_check(problem, turn_rad: float, move_mm: float, hard_ok: bool  # noqa: ANN001
                ) -> tuple[object, list]:
    """The check on a stand-in soft estimate whose hard-motion re-solve ends ``turn_rad``
    and ``move_mm`` away at the last knot, plausible (``hard_ok``) or not."""
    from types import SimpleNamespace

    calls: list = []
    prev = FakeEstimate("soft", True)
    prev.poses = np.zeros((len(prev.knots), 3))
    prev.solve = SimpleNamespace(success=True, iterations=40, status="Solve_Succeeded",
                                 constraint_violation=1e-9, solve_s=1.0)
    prev.nlp = SimpleNamespace(structure=SimpleNamespace(
        limit_surface="shape", friction="known", probe_offset="known", robust="none"))

    def solve(p, warm, final):  # noqa: ANN001, ANN202
        calls.append((p.estimation.motion, p.estimation.solver.max_iter, warm is prev))
        e = FakeEstimate("hard", hard_ok)
        e.poses = np.zeros_like(prev.poses)
        e.poses[-1] = [move_mm, 0.0, turn_rad]
        e.plausibility.residual_mm = 0.25
        e.solve = SimpleNamespace(success=hard_ok, iterations=12, status="Solve_Succeeded",
                                  constraint_violation=1e-6, solve_s=1.0)
        return e

    log = type("L", (), {"__len__": lambda self: 1200, "in_contact": None})()
    out = stages.HardCheck().run(stages.StageContext(log, None, solve), problem, prev)
    return out, calls


@pytest.fixture
def soft(square_yaml):
    return load_problem(square_yaml, ["data.simulate.steps=1200", "estimation.subsample=10",
                                      "estimation.motion=soft"])


@pytest.mark.parametrize("n_knots", [19, 20])
def test_a_partial_log_under_20_knots_is_no_success_from_its_one_start(problem, n_knots):
    """Under 20 knots the paper's guess cannot make the second start: the one start's
    estimate is no success (the simulated ellipse cut at 0.41 revolutions, 10 knots, passed
    its checks from one start 19.3 mm off); at 20 the second start runs."""
    from types import SimpleNamespace

    calls: list = []

    def solve(p, warm, final):  # noqa: ANN001, ANN202
        partial = p.estimation.initial_guess.partial_logs
        calls.append("partial" if partial else "paper")
        e = _costed(calls[-1], 100.0 if partial else 1.0, True)
        e.knots = np.arange(n_knots) * 10
        e.guess = SimpleNamespace(method="partial: circle behind the first contact"
                                  if partial else "paper")
        e.poses = np.zeros((n_knots, 3))
        return e

    ctx = stages.StageContext(None, None, solve)
    best = stages.Main(final=True).run(ctx, problem, None)
    if n_knots < 20:
        assert calls == ["partial"] and best.name == "partial"
        assert "has 19 knots, fewer than the 20 a second start" in ctx.undecided
        assert "does not decide the estimate" in ctx.undecided
    else:
        assert calls == ["partial", "paper"] and best.name == "paper"  # 100 times cheaper
        assert ctx.undecided is None


def test_a_soft_estimate_a_plausible_hard_fit_turns_differently_from_is_no_success(soft):
    """The simulated ellipse's soft solve exited 0 at G 2.36 mm, turned up to 0.47 rad off
    the truth, where poses that follow the motion model fit the contacts too (G 0.64 mm):
    the hard re-solve from it passes every check and turns 0.47 rad differently."""
    out, calls = _hard_check(soft, turn_rad=0.47, move_mm=0.5, hard_ok=True)
    assert calls == [("hard", stages.HARD_CHECK_MAX_ITER, True)]
    assert not out.solve.success and out.name == "soft"
    (w,) = [w for w in out.warnings if w.startswith("hard-motion check")]
    assert "0.47 rad" in w and "limit 0.1 rad" in w and "estimation.motion: hard" in w
    assert out.plausibility.hard_check["rotation_gap_rad"] == pytest.approx(0.47)
    out, _ = _hard_check(soft, turn_rad=0.0, move_mm=3.0, hard_ok=True)  # the centroid
    assert not out.solve.success


def test_a_soft_estimate_that_agrees_with_a_hard_fit_or_that_no_hard_fit_explains_stays(soft):
    """Within the limits the two agree: kept. A hard iterate that fails a check (the motion
    model does not explain the contacts: what soft motion is for) gives no verdict."""
    for turn, move, ok in ((0.05, 1.0, True), (0.9, 20.0, False)):
        out, _ = _hard_check(soft, turn_rad=turn, move_mm=move, hard_ok=ok)
        assert out.solve.success and not any("hard-motion" in w for w in out.warnings)
        assert out.plausibility.hard_check["plausible"] is ok


def test_the_hard_check_is_planned_for_soft_motion_in_mode_PS_only(soft, problem):
    assert isinstance(stages.plan(soft, 1200)[-1], stages.HardCheck)
    assert not any(isinstance(s, stages.HardCheck) for s in stages.plan(problem, 1200))
    known = replace(soft, estimation=replace(soft.estimation, mode="P"))
    assert not any(isinstance(s, stages.HardCheck) for s in stages.plan(known, 1200))
    assert not any(isinstance(s, stages.HardCheck) for s in stages.plan(soft, 1200, warm=True))


@pytest.mark.slow  # 7-13 s: the default suite keeps the cheaper tests of this path
def test_the_simulated_ellipse_solved_soft_exits_3_from_the_hard_motion_check(problems_dir,
                                                                              tmp_path):
    """The ellipse of 4,000 steps solved with soft motion converges, passes every other
    check (its contacts on its 16-point outline) and is wrong: G 2.1 mm, poses bent up to
    0.37 rad from the truth so the polygon fits the curve. It exited 0; the hard re-solve
    from it fits the contacts too and turns that much differently: exit 3, with why."""
    import json

    out = tmp_path / "ell"
    code = main(["solve", str(problems_dir / "ellipse.yaml"), "--out", str(out), "--no-plots",
                 "--set", "estimation.motion=soft", "--set", "data.simulate.steps=4000",
                 "--set", "estimation.uncertainty.enabled=false"])
    r = json.loads((out / "result.json").read_text())
    assert code == 3 and not r["success"] and r["status"] in ("Solve_Succeeded",
                                                              "Solved_To_Acceptable_Level")
    assert r["plausibility"]["problems"] == []  # no other check objects
    hc = r["plausibility"]["hard_check"]
    assert hc["plausible"] and hc["rotation_gap_rad"] > stages.HARD_CHECK_RAD
    assert r["metrics"]["rotation_rmse_deg"] > 3.0 and r["G_mm"] > 1.0  # it was wrong
    assert any(w.startswith("hard-motion check:") for w in r["warnings"])


def test_a_superseded_stage_warning_is_a_note_of_the_result():
    """What went wrong in a replaced solve is a note of the result (result.json: notes),
    not one of its warnings; the earlier stage's own notes come first, each line once."""
    first, second = FakeEstimate("coarse", False), FakeEstimate("main", True)
    first.warnings = ["implausible estimate (x)", "the result's own"]
    first.notes = ["superseded stage 'before': y", "a note"]
    second.warnings = ["the result's own"]
    second.notes = ["a note", "the second's note"]
    stages._supersede(first, second, "coarse")
    assert second.warnings == ["the result's own"]
    assert second.notes == ["superseded stage 'before': y", "a note",
                            "superseded stage 'coarse': implausible estimate (x)",
                            "the second's note"]


def test_a_recovery_and_a_radius_search_carry_the_replaced_solve_as_notes():
    """The implausible main solve's warnings become the recovered result's notes (with the
    main solve's own notes); a radius search keeps the main solve's notes and its stage
    warnings ('stage ... not run'), not its other warnings."""
    prev, best = FakeEstimate("main", False), FakeEstimate("main warm", True)
    prev.warnings, prev.notes = ["implausible estimate (x)"], ["superseded stage 'c': y"]
    best.warnings, best.notes = ["its own"], ["its note"]
    out = stages._recovered(prev, [], [best], "coarse restart")
    assert out.notes == ["superseded stage 'c': y",
                         "superseded stage 'main': implausible estimate (x)", "its note"]
    assert out.warnings == ["recovered by a coarse restart: the main solve was implausible",
                            "its own"]
    prev, best = FakeEstimate("main", True), FakeEstimate("r 4.8", True)
    prev.warnings = ["stage 'x' not run: it would start from an implausible estimate", "old"]
    prev.notes, best.warnings, best.notes = ["a note"], ["new"], ["b"]
    out = stages.RadiusSearch._recorded(prev, best, 5.0, [])
    assert out.warnings == [prev.warnings[0], "new"] and out.notes == ["a note", "b"]


def test_a_pose_jump_across_a_gap_is_restarted_with_the_gap_prior_stiffer(problem):
    """The recovery of a main estimate whose poses jump across a gap (the hexagon log with a
    20-row gap: only the stiff prior's restart left the wrong minimum) solves its tries with
    the gap prior GAP_STIFFEN x stiffer, then the requested weight from where they settled."""
    calls = []

    def solve(p, warm, final):  # noqa: ANN001, ANN202
        est = p.estimation
        kind = "coarse" if est.subsample > 10 else "main"
        kind += " stiff" if est.weights.gap > problem.estimation.weights.gap else ""
        kind += "" if warm is None else " warm"
        calls.append(kind)
        e = FakeEstimate(kind, kind != "main")
        if kind == "main":
            e.plausibility = Plausibility(problems=["across the gap ..."], codes=["gap"])
        return e

    log = type("L", (), {"__len__": lambda self: 1200, "in_contact": None})()
    ctx = stages.StageContext(log, None, solve)
    out = stages.run(stages.plan(problem, 1200), ctx, problem)
    assert stages.GAP_STIFFEN > 1
    assert calls[:4] == ["main", "coarse stiff", "main stiff warm", "main warm"]
    assert out.name == "main warm" and out.ok
    assert [s.stage for s in out.stages] == [
        "implausible (replaced by the recovery)",
        f"recovery, coarse restart (30 knots, the gap prior {stages.GAP_STIFFEN:g} x stiffer)"
        ": first",
        f"recovery, coarse restart (30 knots, the gap prior {stages.GAP_STIFFEN:g} x stiffer)"
        ": step 2"]
