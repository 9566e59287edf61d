"""Estimated physics that cannot make an estimate worse: the stage that frees the physics
never returns an estimate costlier than a candidate it had (stand-in solves), and a
quantity the data do not identify is held at its belief (real solves on short logs)."""

from __future__ import annotations

import json
from dataclasses import dataclass, field, replace

import numpy as np
import pytest

from tactile_nlp.base import record
from tactile_nlp.cli import main
from tactile_nlp.config.problem import load_problem
from tactile_nlp.data.contact_log import save_csv
from tactile_nlp.estimate import physics_choice, stages
from tactile_nlp.estimate.outcome import Estimate
from tactile_nlp.estimate.pipeline import load_data
from tactile_nlp.estimate.plausibility import Plausibility

# the outline a log of the simulated square is evaluated against (a problem file says it)
KNOWN_SQUARE = "object: {polygon: [[-50, -50], [50, -50], [50, 50], [-50, 50]]}\n"


@dataclass
class Fake:
    """What the stages read of an estimate, with a cost."""

    name: str
    f: float
    ok: bool = True
    knots: np.ndarray = field(default_factory=lambda: np.arange(0, 1200, 10))
    shape: np.ndarray = field(default_factory=lambda: np.zeros((8, 2)))
    stages: list = field(default_factory=list)
    warnings: list = field(default_factory=list)
    notes: list = field(default_factory=list)
    guess: object = None
    metrics_initial: dict = field(default_factory=dict)
    guess_s: float = 0.0
    physics: dict = field(default_factory=lambda: {"mu": 0.25})
    failures: list = field(default_factory=list)
    fail = Estimate.fail  # no success, for a reason said as a warning
    failure = Estimate.failure

    def __post_init__(self) -> None:
        self.plausibility = Plausibility(problems=[] if self.ok else ["blew up"],
                                         codes=[] if self.ok else ["shape"])
        self.solve = type("S", (), {"success": self.ok, "f": self.f})()

    def stage_record(self, label: str) -> record.Stage:
        return record.Stage(label, len(self.knots), len(self.shape), "shape", "none",
                            self.name, self.ok, 1, 0.0, 0.0, self.f, None)


def _ctx(costs: dict[str, tuple[float, bool]], calls: list[str]) -> stages.StageContext:
    """Solves whose cost depends on what they solve: 'known' (every physics quantity known,
    the main stage), 'free' from the guess or 'free warm' (from the prior physics' solve),
    'held' (some quantity held at its belief, from the free solve)."""

    def solve(problem, warm, final):  # noqa: ANN001, ANN202
        modes = stages.physics_modes(problem)
        free = [q for q, m in modes.items() if m == "free"]
        kind = ("known" if not free else "held" if len(free) < 2 else "free"
                + ("" if warm is None else " warm"))
        calls.append(kind)
        f, ok = costs[kind]
        return Fake(kind, f, ok)

    log = type("L", (), {"__len__": lambda self: 1200, "in_contact": None})()
    return stages.StageContext(log, None, solve)


@pytest.fixture
def on_a_log(square_yaml, tmp_path):
    """The square's problem as a recorded log (physics auto: c and mu_c staged)."""
    p = load_problem(square_yaml, ["data.simulate.steps=1200", "estimation.subsample=10"])
    return replace(p, data=replace(p.data, simulate=None, log="x.csv"))


def _identified(monkeypatch, weak: list[str]) -> None:
    sds = {q: (1.0, 1.0, 0.0) for q in weak}
    monkeypatch.setattr(physics_choice, "unidentified", lambda e, p, q: (weak, sds, None))


def test_auto_on_a_log_solves_the_prior_physics_first(on_a_log):
    plan = stages.plan(on_a_log, 1200)
    assert [s.name for s in plan] == ["main", "recover", "free c", "spacing check"]
    assert plan[-2].from_start and plan[-2].staged == ["c", "mu_c"]
    explicit = replace(on_a_log, estimation=replace(on_a_log.estimation, physics=replace(
        on_a_log.estimation.physics, c="staged", mu_c="staged")))
    assert not stages.plan(explicit, 1200)[-2].from_start


@pytest.mark.parametrize("costs, chosen, calls", [
    # free from the start ends above the prior physics' solve: freed from that one instead
    ({"known": (2.0, True), "free": (3000.0, True), "free warm": (1.9, True)},
     "free warm", ["known", "free", "free warm"]),
    # both free solves above the prior's: the prior's solve is the result
    ({"known": (2.0, True), "free": (3000.0, True), "free warm": (2.5, True)},
     "known", ["known", "free", "free warm"]),
    # free from the start is the lowest: kept, no second free solve
    ({"known": (2.0, True), "free": (1.5, True), "free warm": (1.0, True)},
     "free", ["known", "free"]),
    # a lower cost that blew up is no candidate
    ({"known": (2.0, True), "free": (0.1, False), "free warm": (1.8, True)},
     "free warm", ["known", "free", "free warm"]),
])
def test_the_result_never_costs_more_than_a_candidate(on_a_log, monkeypatch, costs, chosen,
                                                      calls):
    _identified(monkeypatch, [])
    seen: list[str] = []
    out = stages.run(stages.plan(on_a_log, 1200), _ctx(costs, seen), on_a_log)
    assert seen == calls and out.name == chosen
    candidates = [f for k, (f, ok) in costs.items() if ok and k in seen]
    assert out.f == min(candidates)
    # every other solve is recorded, with its cost
    assert sorted(s.cost for s in out.stages) == sorted(
        costs[k][0] for k in seen if k != chosen)


def test_unidentified_physics_are_held_and_never_cost_more(on_a_log, monkeypatch):
    _identified(monkeypatch, ["mu_c"])
    seen: list[str] = []
    costs = {"known": (2.0, True), "free": (1.5, True), "held": (1.7, True)}
    out = stages.run(stages.plan(on_a_log, 1200), _ctx(costs, seen), on_a_log)
    assert seen == ["known", "free", "held"] and out.name == "held"
    assert any("do not identify mu_c" in w for w in out.warnings)
    seen.clear()  # the held solve above the prior physics' one: the prior's is the result
    costs["held"] = (2.2, True)
    out = stages.run(stages.plan(on_a_log, 1200), _ctx(costs, seen), on_a_log)
    assert out.name == "known" and any("do not identify mu_c" in w for w in out.warnings)


def test_a_plausible_estimate_is_not_held_into_an_implausible_one(on_a_log, monkeypatch):
    """The engine hexagon at subsample 40 (a user's log): free from the start, plausible at
    cost 1,162 (G 1.42 mm), c and mu_c pulled 3.1 and 1.4 sd from the belief but loose; the
    prior physics' solve and the held one both fail the residual check (cost 3,611, G 1.71
    mm). Holding them gave the implausible one (exit 3); the plausible estimate is kept,
    with a warning that its physics are loose and why the belief was not used."""
    sds = {"c": (3.85, 6.81, 3.1), "mu_c": (0.0572, 0.1, 1.4)}
    monkeypatch.setattr(physics_choice, "unidentified",
                        lambda e, p, q: (["c", "mu_c"], sds, None))

    def poor(fake: Fake) -> Fake:  # a poor fit, not a blow-up (no recovery)
        fake.plausibility = Plausibility(problems=["the contacts sit 0.987 mm"],
                                         codes=["residual"])
        fake.solve.success = False
        return fake

    seen: list[str] = []
    ctx = _ctx({"known": (3611.0, True), "free": (1162.0, True)}, seen)  # held: both known
    plain = ctx.solve
    ctx.solve = lambda p, w, f: (lambda e: poor(e) if e.name != "free" else e)(plain(p, w, f))
    plan = [s for s in stages.plan(on_a_log, 1200) if s.name != "spacing check"]
    out = stages.run(plan, ctx, on_a_log)
    assert seen == ["known", "free", "known"] and out.name == "free" and out.solve.success
    (w,) = [w for w in out.warnings if w.startswith("physics:")]
    assert "c 3.1 posterior sd from the belief" in w and "mu_c 1.4" in w
    assert "held at the belief, the solve fails the checks" in w and "0.987 mm" in w
    held = [s for s in out.stages if s.stage.startswith("unidentified physics held")]
    assert held and held[0].stage.endswith("(implausible)")
    # the held solve plausible: it is the result, as before
    seen.clear()
    ctx.solve = plain
    out = stages.run(plan, ctx, on_a_log)
    assert out.name == "known" and any("do not pin it down" in w for w in out.warnings)


def test_the_held_estimate_goes_through_the_later_checks_too(on_a_log, monkeypatch):
    """The engine hexagon's first 25 % of rows: the free estimate (plausible, physics loose)
    was kept over the implausible held one, then failed the spacing check (its relaxed
    outline unconfirmed: exit 3, G 2.58 mm), where the held one passes it (the relaxed
    spacing adopted: exit 0, G 1.37 mm). Both go through the check; the one that passes
    every check is the result. Where the free one passes, it is the result and the held one
    is not checked."""
    sds = {"c": (19.9, 6.65, 1.1), "mu_c": (0.331, 0.1, 0.54)}
    monkeypatch.setattr(physics_choice, "unidentified",
                        lambda e, p, q: (["c", "mu_c"], sds, None))

    def poor(fake: Fake) -> Fake:
        fake.plausibility = Plausibility(problems=["the contacts sit 0.316 mm"],
                                         codes=["residual"])
        fake.solve.success = False
        return fake

    checked: list[str] = []
    fails_free = {"on": True}

    def spacing(self, ctx, requested, prev):  # noqa: ANN001, ANN202
        checked.append(prev.name)
        if prev.name == "free" and fails_free["on"]:
            prev.fail("the log does not decide the outline")
            return prev
        if prev.name == "known":  # relaxed spacing adopted: it fits, a new estimate
            return Fake("known relaxed", 270.0, True)
        return prev

    monkeypatch.setattr(stages.SpacingCheck, "run", spacing)
    seen: list[str] = []
    ctx = _ctx({"known": (1556.0, True), "free": (1322.0, True)}, seen)
    plain = ctx.solve
    ctx.solve = lambda p, w, f: (lambda e: poor(e) if e.name != "free" else e)(plain(p, w, f))
    plan = stages.plan(on_a_log, 1200)
    assert plan[-1].name == "spacing check"
    out = stages.run(plan, ctx, on_a_log)
    assert checked == ["free", "known"] and out.name == "known relaxed"
    assert stages.passes(out)
    assert any(stages.HELD_TAKEN in n and "does not decide the outline" in n
               for n in out.notes)
    assert any("do not pin it down" in w for w in out.warnings)  # the physics held: said
    assert [s.stage for s in out.stages][-1].startswith("physics free, kept loose")
    # the free one passes the check: it is the result, the held one is not checked
    checked.clear()
    fails_free["on"] = False
    ctx = _ctx({"known": (1556.0, True), "free": (1322.0, True)}, seen)
    plain2 = ctx.solve
    ctx.solve = lambda p, w, f: (lambda e: poor(e) if e.name != "free" else e)(
        plain2(p, w, f))
    out = stages.run(plan, ctx, on_a_log)
    assert checked == ["free"] and out.name == "free" and stages.passes(out)
    # neither passes: the free one's failure is the result's, as before
    checked.clear()
    fails_free["on"] = True
    monkeypatch.setattr(stages.SpacingCheck, "run", lambda self, c, r, prev: (
        checked.append(prev.name), prev.fail(f"{prev.name} undecided"), prev)[-1])
    ctx = _ctx({"known": (1556.0, True), "free": (1322.0, True)}, seen)
    plain3 = ctx.solve
    ctx.solve = lambda p, w, f: (lambda e: poor(e) if e.name != "free" else e)(
        plain3(p, w, f))
    out = stages.run(plan, ctx, on_a_log)
    assert checked == ["free", "known"] and out.name == "free"
    assert out.failures == ["free undecided"]


def test_the_held_estimate_goes_through_the_hard_motion_check_too(on_a_log, monkeypatch):
    """Soft motion: the kept free estimate passes the spacing check and fails the
    hard-motion check; the held one (made plausible by its spacing check) passes both and
    is the result, each check run on it once, in the plan's order."""
    sds = {"c": (19.9, 6.65, 1.1), "mu_c": (0.331, 0.1, 0.54)}
    monkeypatch.setattr(physics_choice, "unidentified",
                        lambda e, p, q: (["c", "mu_c"], sds, None))
    soft = replace(on_a_log, estimation=replace(on_a_log.estimation, motion="soft"))
    plan = stages.plan(soft, 1200)
    assert [s.name for s in plan][-2:] == ["spacing check", "hard-motion check"]
    checked: list[str] = []

    def spacing(self, ctx, requested, prev):  # noqa: ANN001, ANN202
        checked.append(f"spacing {prev.name}")  # the held one: relaxed spacing adopted
        return Fake("known relaxed", 270.0, True) if prev.name == "known" else prev

    def hard(self, ctx, requested, prev):  # noqa: ANN001, ANN202
        checked.append(f"hard {prev.name}")
        if prev.name == "free":
            prev.fail("hard-motion check: the contacts do not ask for the soft motion")
        return prev

    monkeypatch.setattr(stages.SpacingCheck, "run", spacing)
    monkeypatch.setattr(stages.HardCheck, "run", hard)

    def poor(fake: Fake) -> Fake:
        fake.plausibility = Plausibility(problems=["the contacts sit 0.316 mm"],
                                         codes=["residual"])
        fake.solve.success = False
        return fake

    ctx = _ctx({"known": (1556.0, True), "free": (1322.0, True)}, [])
    plain = ctx.solve

    def solve(p, w, f):  # noqa: ANN001, ANN202
        e = plain(p, w, f)
        return e if e.name == "free" else poor(e)

    ctx.solve = solve
    out = stages.run(plan, ctx, soft)
    assert checked == ["spacing free", "hard free", "spacing known", "hard known relaxed"]
    assert out.name == "known relaxed" and stages.passes(out)
    assert any("hard-motion check: the contacts" in n for n in out.notes)


def test_the_held_physics_warning_says_which_test_each_quantity_failed(on_a_log):
    """A quantity the data pin down (posterior sd a fifth of the prior's) whose estimate
    agrees with the belief is not called unidentified, and not warned about: an
    information line says the data determine it and agree with the belief; one whose
    posterior sd stays near the prior's is not identified: the warning."""
    sds = {"c": (4.08, 6.54, 0.3), "mu_c": (0.02, 0.1, -0.64)}
    w, note = physics_choice.held_physics_lines(["c", "mu_c"], sds, on_a_log)
    assert w.startswith("physics: the data do not identify c (posterior sd 4.08 against the "
                        "prior's 6.54, not below 0.5 x it; the estimate 0.3 posterior sd")
    assert "mu_c" not in w and w.endswith("(the belief) is used instead of the estimate")
    assert note.startswith("physics: the data determine mu_c (posterior sd 0.02 against the "
                           "prior's 0.1) and agree with the belief: the estimate is 0.64 "
                           "posterior sd from it")
    assert "identify" not in note and " c = " not in note
    assert note.endswith("mu_c = 0.25 (the belief) is used instead of the estimate")
    only_agree = physics_choice.held_physics_lines(["mu_c"], sds, on_a_log)
    assert only_agree[0] is None and only_agree[1].startswith("physics: the data determine")


def test_a_quantity_pulled_far_but_loosely_is_not_called_unidentified(on_a_log):
    """mu_c 11 posterior sd from the belief with a posterior sd near the prior's: the data
    moved it, they did not fail to (the short square's case); the warning says so."""
    sds = {"mu_c": (0.0693, 0.1, 11.0)}
    w, note = physics_choice.held_physics_lines(["mu_c"], sds, on_a_log)
    assert note is None and "do not identify mu_c" not in w
    assert ("the data pull mu_c 11 posterior sd from the belief but do not pin it down "
            "(posterior sd 0.0693 against the prior's 0.1, not below 0.5 x it)") in w


# --- real solves -------------------------------------------------------------------------


@pytest.fixture(scope="module")
def short_log(tmp_path_factory):
    """The simulated square of 4,000 steps (1.5 revolutions) as a recorded log: the free
    solve from the paper's guess ends at a cost about 1,000 x the prior physics' solve."""
    folder = tmp_path_factory.mktemp("short")
    log, _, _ = load_data(load_problem(stages_root() / "problems" / "square.yaml",
                                       ["data.simulate.steps=4000"]))
    save_csv(log, folder / "contacts.csv")
    return folder


def stages_root():  # noqa: ANN201
    from pathlib import Path

    return Path(__file__).resolve().parents[2]


def _solve(folder, extra: str, tmp_path) -> tuple[int, dict]:  # noqa: ANN001
    (folder / "p.yaml").write_text(KNOWN_SQUARE + "probe: {radius: 5.0}\nfriction: {mu_c: 0.25}\n"
                                   f"data: {{log: contacts.csv}}\n{extra}")
    out = tmp_path / "out"
    code = main(["solve", str(folder / "p.yaml"), "--out", str(out), "--no-plots"])
    return code, json.loads((out / "result.json").read_text())


def test_a_short_log_with_estimated_physics_is_not_worse_than_known(short_log, tmp_path):
    code, r = _solve(short_log, "", tmp_path)
    known = [s for s in r["stages"] if s["stage"].startswith("physics known")]
    assert code == 0 and known and r["cost"] <= known[0]["cost"]
    free = [s for s in r["stages"] if s["stage"].startswith("physics free from the start")]
    assert free and free[0]["cost"] > 100 * r["cost"]  # G 2.8 mm, the old default's answer
    assert r["G_mm"] < 0.1
    if r["physics"]["c_estimated"]:  # kept: no free solve it had costs less
        assert all(r["cost"] <= s["cost"] for s in r["stages"]
                   if s["stage"].startswith("physics"))
    else:  # held at the belief: a warning (not identified) or a note (it agrees) says so
        assert (any("the data do not identify c" in w for w in r["warnings"])
                or any("the data determine c" in n for n in r["notes"]))
        assert not any("the data determine" in w for w in r["warnings"])


def test_physics_the_data_cannot_move_are_held_at_the_belief(short_log, tmp_path):
    """With priors a million times stronger than the default ones the data add nothing
    measurable to them: c and mu_c are reported at the belief, with a warning."""
    code, r = _solve(short_log, "estimation: {weights: {c_prior: 2.5e7, mu_prior: 1.0e8}}\n",
                     tmp_path)
    assert not r["physics"]["c_estimated"] and not r["physics"]["mu_c_estimated"]
    assert r["physics"]["mu_c"] == 0.25
    assert any("the data do not identify c" in w and "mu_c" in w for w in r["warnings"])


# --- two starts of a partial log -----------------------------------------------------------


def _est(f: float, shift: float = 0.0):  # noqa: ANN202
    from types import SimpleNamespace

    square = np.array([[-50.0, -50.0], [50.0, -50.0], [50.0, 50.0], [-50.0, 50.0]])
    poses = np.zeros((5, 3))
    poses[:, 0] = shift
    return SimpleNamespace(shape=square, poses=poses, solve=SimpleNamespace(f=f), nlp=None)


def test_the_data_decide_between_two_starts_or_the_result_says_they_cannot():
    a, far_and_worse = _est(1.0), _est(100.0, shift=8.0)
    assert physics_choice.decide(a, far_and_worse) == (a, None)  # 100 x: the data decide
    close_costs = _est(2.0, shift=8.0)
    best, why = physics_choice.decide(close_costs, a)
    # G of the 8 mm shifted square against the other: its corners 8 mm off on two edges
    assert best is a and "the log does not decide the estimate" in why and "5.66 mm apart" in why
    same = _est(1.5, shift=0.1)  # the same answer: nothing to decide
    assert physics_choice.decide(same, a) == (a, None)


def test_a_log_under_a_revolution_takes_the_start_the_data_prefer(tmp_path):
    """The square of 2,000 steps (0.75 revolutions), physics known: from the partial-log
    guess the solve ends at G 9.8 mm; the paper's guess, solved too, fits the data 28 x
    better (G 0.18 mm), and is the result."""
    folder = tmp_path / "log"
    folder.mkdir()
    log, _, _ = load_data(load_problem(stages_root() / "problems" / "square.yaml",
                                       ["data.simulate.steps=2000"]))
    save_csv(log, folder / "contacts.csv")
    code, r = _solve(folder, "estimation: {physics: {c: known, mu_c: known}, uncertainty: "
                     "{enabled: false}}\n", tmp_path)
    (partial,) = [s for s in r["stages"] if s["stage"] == "from the partial-log guess"]
    assert code == 0 and r["G_mm"] < 0.5 < partial["G_mm"] and r["cost"] < partial["cost"]
    assert any("the paper's guess (a revolution assumed" in w for w in r["warnings"])


def test_under_a_revolution_one_plausible_start_is_no_success(on_a_log, monkeypatch):
    """The partial-log guess plausible, the paper's guess blown up: nothing confirms the
    estimate, whatever the later stages make of it (the triangle of 1,500 steps: G 31 mm
    from the free physics, exit 0, before)."""
    _identified(monkeypatch, [])
    seen: list[str] = []
    ctx = _ctx({"known": (2.0, True), "free": (1.5, True)}, seen)
    inner = ctx.solve

    def solve(problem, warm, final):  # noqa: ANN001, ANN202
        e = inner(problem, warm, final)
        partial = problem.estimation.initial_guess.partial_logs
        e.guess = type("G", (), {"method": "partial: circle" if partial else "paper"})()
        if not partial:  # the paper's guess blows up
            e.plausibility = Plausibility(problems=["the shape is 1e9 mm across"],
                                          codes=["shape"])
        return e

    ctx.solve = solve
    out = stages.run(stages.plan(on_a_log, 1200), ctx, on_a_log)
    assert out.name == "free" and not out.solve.success
    assert "the log does not decide the estimate" in out.warnings[-1]
    assert "the shape is 1e9 mm across" in out.warnings[-1]


# --- the data must prefer the freed physics ------------------------------------------------


def _terms(monkeypatch, by_name: dict[str, dict[str, float]]) -> None:
    monkeypatch.setattr(physics_choice, "term_costs", lambda e: by_name.get(e.name, {}))


def test_physics_that_only_serve_the_regularisation_are_not_kept(on_a_log, monkeypatch):
    """The free physics lower the cost by 2 (600 to 598) while the data terms rise by 1.5:
    the saving is the spacing term's (a simulated triangle: G 0.2 to 0.3 mm). The prior
    physics' solve is the result, with a warning giving the numbers."""
    _identified(monkeypatch, [])
    _terms(monkeypatch, {"known": {"D": 9.0, "G": 3.0, "S": 588.0},
                         "free": {"D": 10.5, "G": 3.0, "S": 584.0, "c_prior": 0.5}})
    seen: list[str] = []
    costs = {"known": (600.0, True), "free": (598.0, True)}
    out = stages.run(stages.plan(on_a_log, 1200), _ctx(costs, seen), on_a_log)
    assert seen == ["known", "free"] and out.name == "known"
    (w,) = [w for w in out.warnings if "do not prefer" in w]
    assert "lowers the cost by 2" in w and "by -1.5" in w
    assert [s.cost for s in out.stages] == [598.0]  # the free solve is recorded


def test_physics_the_data_prefer_are_kept(on_a_log, monkeypatch):
    """An engine log: the free physics take the data terms from 20,000 to 50, the spacing
    term barely moves: kept."""
    _identified(monkeypatch, [])
    _terms(monkeypatch, {"known": {"D": 15000.0, "G": 22.0, "F": 5000.0, "S": 614.0},
                         "free": {"D": 47.0, "G": 7.5, "S": 609.0, "c_prior": 0.7}})
    seen: list[str] = []
    costs = {"known": (20636.0, True), "free": (664.2, True)}
    out = stages.run(stages.plan(on_a_log, 1200), _ctx(costs, seen), on_a_log)
    assert out.name == "free" and not any("do not prefer" in w for w in out.warnings)


def test_physics_that_fit_the_data_much_better_are_kept(on_a_log, monkeypatch):
    """A rough engine square pushed from its upper-right corner (the term costs measured):
    the prior physics' solve pays in the data (D 112) and in the spacing term (S 124, the
    contacts pull its control points uneven: it turns 18 deg too far, G 3.95 mm); freed, the
    data terms fall to 10 (91 % of them) and S to 0.03 (G 0.47 mm). Only 47 % of the saving
    is the data's, under DATA_SHARE, but the data fit much better: kept."""
    _identified(monkeypatch, [])
    _terms(monkeypatch, {"known": {"D": 111.85, "G": 4.464, "S": 123.812, "F": 0.502},
                         "free": {"D": 6.76, "G": 3.354, "S": 0.029, "c_prior": 0.281,
                                  "mu_prior": 1.224}})
    seen: list[str] = []
    costs = {"known": (240.628, True), "free": (11.648, True)}
    out = stages.run(stages.plan(on_a_log, 1200), _ctx(costs, seen), on_a_log)
    assert out.name == "free" and not any("do not prefer" in w for w in out.warnings)


def test_the_data_fit_rule():
    """The second way the data prefer the freed physics: their own cost halved. Where the
    data terms rise, no saving elsewhere keeps it."""
    from types import SimpleNamespace

    prior = SimpleNamespace(name="p", solve=SimpleNamespace(f=100.0))
    free = SimpleNamespace(name="f", solve=SimpleNamespace(f=10.0))
    costs = {"p": {"D": 20.0, "S": 80.0}}
    with pytest.MonkeyPatch.context() as m:
        m.setattr(physics_choice, "term_costs", lambda e: costs.get(e.name, {}))
        # the cost falls by 90, the data by 20 - d_free: under 45 always, so only the
        # data's own halving (d_free <= 10) keeps it
        for d_free, kept in [(5.0, True), (10.0, True), (10.01, False), (21.0, False)]:
            costs["f"] = {"D": d_free, "S": 10.0 - d_free if d_free < 10 else 0.0}
            ok, text = physics_choice.data_prefer(free, prior)
            assert ok is kept, d_free
            assert "of their 20" in text
        costs["p"] = {"D": 0.0, "S": 100.0}  # nothing to fit better: the share rule alone
        costs["f"] = {"D": 0.0, "S": 10.0}
        assert physics_choice.data_prefer(free, prior)[0] is False


def test_the_data_share_rule():
    from types import SimpleNamespace

    prior = SimpleNamespace(name="p", solve=SimpleNamespace(f=10.0))
    free = SimpleNamespace(name="f", solve=SimpleNamespace(f=8.0))
    costs = {"p": {"D": 6.0, "S": 4.0}}
    with pytest.MonkeyPatch.context() as m:
        m.setattr(physics_choice, "term_costs", lambda e: costs.get(e.name, {}))
        for d_free, kept in [(5.0, True), (4.99, True), (5.01, False), (7.0, False)]:
            costs["f"] = {"D": d_free, "S": 8.0 - d_free}
            # the cost falls by 2: the data terms must fall by at least 1
            assert physics_choice.data_prefer(free, prior)[0] is kept, d_free
        costs["f"] = {}  # not known (no NLP): not tested, kept
        assert physics_choice.data_prefer(free, prior) == (True, "the terms' costs are not "
                                                                 "known")


def test_a_triangle_log_keeps_the_prior_physics_the_data_do_not_prefer(tmp_path):
    """The simulated triangle of 4,000 steps (1.6 revolutions; the true physics are the
    belief) as a log with the defaults: freed, c and mu_c lowered the cost by 2 while the
    data terms rose (G 0.30 mm, exit 0, before); the prior physics' solve is kept."""
    from tactile_nlp.bench.short_logs import write_log_problem

    yaml_file, _ = write_log_problem(stages_root() / "problems" / "triangle.yaml", 4000,
                                     tmp_path / "log")
    out = tmp_path / "out"
    code = main(["solve", str(yaml_file), "--out", str(out), "--no-plots", "--set",
                 "estimation.uncertainty.enabled=false"])
    r = json.loads((out / "result.json").read_text())
    assert not r["physics"]["c_estimated"] and not r["physics"]["mu_c_estimated"]
    # said by the physics stage, whose estimate the spacing check then replaced: a note
    assert any("do not prefer the estimated physics" in w for w in r["warnings"] + r["notes"])
    assert code == 0 and r["G_mm"] < 0.2
