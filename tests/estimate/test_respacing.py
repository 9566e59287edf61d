"""The restart from the estimate's outline with its control points spaced evenly: tried
where bunched points hold much of the cost, kept only where it costs less (stand-in
solves), and the 3,000-step square it was made for (a real solve)."""

from __future__ import annotations

import json
from dataclasses import dataclass, field

import numpy as np
import pytest

from tactile_nlp.base import record
from tactile_nlp.cli import main
from tactile_nlp.config.problem import load_problem
from tactile_nlp.estimate import respacing, stages
from tactile_nlp.estimate.outcome import Estimate
from tactile_nlp.estimate.plausibility import Plausibility

EVEN = np.array([[-50, -50], [0, -50], [50, -50], [50, 0], [50, 50], [0, 50], [-50, 50],
                 [-50, 0]], dtype=float)  # a 100 mm square, 8 points 50 mm apart
# the same square with its points bunched: edges of 2 to 98 mm
BUNCHED = np.array([[-50, -50], [-48, -50], [50, -50], [50, -48], [50, 50], [48, 50],
                    [-50, 50], [-50, 48]], dtype=float)


def test_bunched_points_are_worth_a_restart_even_ones_are_not():
    gain = respacing.spacing_gain(BUNCHED, 1.0)
    assert gain == pytest.approx(respacing.spacing_sum_of_squares(BUNCHED), rel=1e-6)
    assert gain > 9000 and respacing.worth_trying(gain, cost=gain + 100)
    assert not respacing.worth_trying(gain, cost=5 * gain)  # the rest of the cost dominates
    assert respacing.spacing_gain(EVEN, 1.0) == pytest.approx(0.0, abs=1e-9)
    assert respacing.spacing_gain(BUNCHED, 0.0) == 0.0  # no spacing term: nothing to gain
    even = respacing.evenly_spaced(BUNCHED)
    lengths = np.hypot(*(np.roll(even, -1, axis=0) - even).T)
    assert np.allclose(lengths, 50.0)


@dataclass
class Fake:
    name: str
    f: float
    shape: np.ndarray
    knots: np.ndarray = field(default_factory=lambda: np.arange(0, 1200, 10))
    stages: list = field(default_factory=list)
    warnings: list = field(default_factory=list)
    notes: list = field(default_factory=list)
    guess: object = None
    metrics_initial: dict = field(default_factory=dict)
    guess_s: float = 0.0
    failures: list = field(default_factory=list)
    fail = Estimate.fail  # no success, for a reason said as a warning

    def __post_init__(self) -> None:
        self.plausibility = Plausibility()
        self.solve = type("S", (), {"success": True, "f": self.f, "status": "Solve_Succeeded",
                                    "iterations": 3, "solve_s": 0.1})()

    def stage_record(self, label: str) -> record.Stage:
        return record.Stage(label, len(self.knots), 8, "shape", "none", self.name, True, 1,
                            0.0, 0.0, self.f, None)


@pytest.fixture
def known_physics(square_yaml):
    return load_problem(square_yaml, ["data.simulate.steps=1200", "estimation.subsample=10"])


def _run(problem, first: Fake, restart_cost: float) -> tuple[Fake, list[str]]:  # noqa: ANN001
    calls: list[str] = []

    def solve(p, warm, final):  # noqa: ANN001, ANN202
        calls.append("guess" if warm is None else "respaced")
        if warm is None:
            return first
        assert np.allclose(warm.shape, respacing.evenly_spaced(first.shape))
        return Fake("respaced", restart_cost, warm.shape)

    log = type("L", (), {"__len__": lambda self: 1200, "in_contact": None})()
    out = stages.run([stages.Main(final=True)], stages.StageContext(log, None, solve),
                     problem)
    return out, calls


def test_the_restart_is_kept_only_where_it_costs_less(known_physics):
    out, calls = _run(known_physics, Fake("main", 3247.0, BUNCHED), 1.29)
    assert calls == ["guess", "respaced"] and out.name == "respaced"
    assert [s.cost for s in out.stages] == [3247.0]
    assert any("spaced evenly reached cost 1.29" in w for w in out.warnings)
    out, calls = _run(known_physics, Fake("main", 9000.0, BUNCHED), 9500.0)
    assert out.name == "main" and [s.cost for s in out.stages] == [9500.0]
    # the same minimum reached again (cost 1,206 both): the first solve stays, no warning
    out, calls = _run(known_physics, Fake("main", 1205.70, BUNCHED), 1205.69)
    assert out.name == "main" and not out.warnings


def test_no_restart_where_the_points_are_spaced_evenly(known_physics):
    out, calls = _run(known_physics, Fake("main", 2.0, EVEN), 1.0)
    assert calls == ["guess"] and out.name == "main" and not out.stages


def test_the_3000_step_square_leaves_its_bunched_minimum(tmp_path):
    """The simulated square of 3,000 steps (1.1 revolutions) as a log, physics known: the
    main solve stops at cost 3,247 with bunched points (G 0.25 mm); the restart from its
    outline spaced evenly reaches cost 1.29 (G 0.016 mm)."""
    from pathlib import Path

    from tactile_nlp.bench.short_logs import write_log_problem

    root = Path(__file__).resolve().parents[2]
    yaml_file, _ = write_log_problem(root / "problems" / "square.yaml", 3000, tmp_path / "log")
    out = tmp_path / "out"
    code = main(["solve", str(yaml_file), "--out", str(out), "--no-plots", "--set",
                 "estimation.physics.c=known", "--set", "estimation.physics.mu_c=known",
                 "--set", "estimation.uncertainty.enabled=false"])
    r = json.loads((out / "result.json").read_text())
    (before,) = [s for s in r["stages"] if "before the restart" in s["stage"]]
    assert code == 0 and r["cost"] < 0.01 * before["cost"] and r["G_mm"] < 0.05


# --- the check: does the spacing term, rather than the data, place the outline? -----------


def _check(problem, moved_mm: float, noise_mm: float = 0.0) -> tuple[object, list]:  # noqa: ANN001
    """The check on a stand-in estimate whose relaxed re-solve moves its outline by
    ``moved_mm`` (the square shifted that far)."""
    from types import SimpleNamespace

    calls: list = []
    prev = Fake("result", 1000.0, EVEN)
    prev.poses = np.zeros((5, 3))
    prev.plausibility = Plausibility(contact_noise_mm=noise_mm)
    prev.nlp = SimpleNamespace(structure=SimpleNamespace(
        limit_surface="shape", friction="known", probe_offset="known", robust="none"))

    def solve(p, warm, final):  # noqa: ANN001, ANN202
        calls.append(p.estimation.weights.S)
        e = Fake("relaxed", 100.0, EVEN)
        e.poses = np.zeros((5, 3))
        e.poses[:, 0] = moved_mm
        return e

    log = type("L", (), {"__len__": lambda self: 1200, "in_contact": None})()
    out = stages.SpacingCheck().run(stages.StageContext(log, None, solve), problem, prev)
    return out, calls


def test_the_check_fires_where_the_spacing_term_places_the_outline(known_physics):
    out, calls = _check(known_physics, moved_mm=0.3)
    assert calls == [pytest.approx(0.1 * known_physics.estimation.weights.S)]
    assert out.name == "result" and not out.solve.success
    assert any("the log does not decide the outline" in w for w in out.warnings)
    assert out.stages == []  # the check led to nothing: its figures are plausibility's
    assert out.plausibility.spacing_moved_mm > out.plausibility.spacing_limit_mm == 0.2
    assert out.plausibility.spacing_check["weight_S"] == pytest.approx(0.1)


def test_the_check_passes_where_the_data_place_it(known_physics):
    out, _ = _check(known_physics, moved_mm=0.1)
    assert out.solve.success and not out.warnings
    # noisy contacts may move the outline further: 0.2 mm + 3 x the noise / sqrt(knots
    # per control point) (the stand-in: 120 knots, 8 points)
    out, _ = _check(known_physics, moved_mm=0.3, noise_mm=0.5)
    assert out.solve.success
    assert respacing.decided_limit_mm(0.5, 120 / 8) == pytest.approx(0.2 + 1.5 / 15 ** 0.5)
    out, _ = _check(known_physics, moved_mm=0.4, noise_mm=0.05)  # G 0.28 > 0.239 mm: fires
    assert not out.solve.success


def test_the_check_is_planned_in_mode_PS_only(known_physics):
    from dataclasses import replace

    assert isinstance(stages.plan(known_physics, 1200)[-1], stages.SpacingCheck)
    est = known_physics.estimation
    for changed in (replace(est, mode="P"), replace(est, weights=replace(est.weights, S=0.0))):
        p = replace(known_physics, estimation=changed)
        assert not any(isinstance(s, stages.SpacingCheck) for s in stages.plan(p, 1200))
    assert not any(isinstance(s, stages.SpacingCheck)
                   for s in stages.plan(known_physics, 1200, warm=True))


def test_a_3000_step_hexagon_takes_the_estimate_its_contacts_prefer_to_the_spacing_term(
        tmp_path):
    """The simulated hexagon of 3,000 steps (1.2 revolutions) as a log, physics known: the
    solve with S = 1 ends at G 0.38 mm, its contacts 0.21 mm from the outline (under the
    residual check's 0.3 mm), the spacing term most of its cost; with the spacing weight a
    tenth the outline moves 0.35 mm and fits the contacts better (data terms and residual
    lower): that estimate is the result (G under 0.1 mm, exit 0), with the reason, and its
    own check (S relaxed again) passes."""
    from pathlib import Path

    from tactile_nlp.bench.short_logs import write_log_problem

    root = Path(__file__).resolve().parents[2]
    yaml_file, _ = write_log_problem(root / "problems" / "hexagon.yaml", 3000,
                                     tmp_path / "log")
    out = tmp_path / "out"
    code = main(["solve", str(yaml_file), "--out", str(out), "--no-plots", "--set",
                 "estimation.physics.c=known", "--set", "estimation.physics.mu_c=known",
                 "--set", "estimation.uncertainty.enabled=false"])
    r = json.loads((out / "result.json").read_text())
    (before,) = [s for s in r["stages"] if s["stage"].startswith("spacing weight S 1 ")]
    assert before["G_mm"] > 0.3 and r["G_mm"] < 0.1 and code == 0 and r["success"]
    assert any("the spacing term pulled the outline off its contacts" in w
               for w in r["warnings"])
    pl = r["plausibility"]
    assert pl["spacing_moved_mm"] < pl["spacing_limit_mm"]
    assert pl["spacing_check"]["weight_S"] == pytest.approx(0.01)


def test_the_relaxed_estimate_is_preferred_only_where_it_removes_the_misfit_beyond_noise():
    """The noisy simulated triangle: contacts 0.058 -> 0.041 mm from the outline with 0.052
    mm of scatter (all the misfit beyond the noise removed): preferred. The engine's rough
    triangle: 0.0823 -> 0.0806 mm without scatter (2 % of the misfit, the model's):
    not preferred, although its data terms fall too."""
    from types import SimpleNamespace

    from tactile_nlp.estimate import physics_choice

    def est(residual: float, noise: float, data: float) -> SimpleNamespace:
        return SimpleNamespace(
            plausibility=Plausibility(residual_mm=residual, contact_noise_mm=noise),
            solve=SimpleNamespace(status="Solved_To_Acceptable_Level", f=data + 500.0),
            terms={"D": data, "S": 500.0})

    orig = physics_choice.term_costs
    physics_choice.term_costs = lambda e: e.terms
    try:
        ok, why = respacing.data_prefer_relaxed(est(0.058, 0.0517, 16.1),
                                                est(0.0406, 0.0517, 7.7))
        assert ok and "beyond their noise" in why
        ok, _ = respacing.data_prefer_relaxed(est(0.0823, 0.0, 54.3), est(0.0806, 0.0, 49.2))
        assert not ok
        ok, _ = respacing.data_prefer_relaxed(est(0.2, 0.0, 97.7), est(0.02, 0.0, 98.0))
        assert not ok  # the data terms rose: not preferred
    finally:
        physics_choice.term_costs = orig


def _adopting(problem, monkeypatch, coverage: float, second: str):  # noqa: ANN001, ANN202
    """The check on a stand-in whose relaxed re-solve moves the outline 0.3 mm and fits the
    contacts better; ``second``: what relaxing S once more does ('stays', 'moves' 0.3 mm
    further, 'unfinished')."""
    from types import SimpleNamespace

    monkeypatch.setattr(respacing, "data_prefer_relaxed", lambda a, b: (True, "better"))
    prev = Fake("result", 1000.0, EVEN)
    prev.poses = np.zeros((5, 3))
    prev.plausibility = Plausibility(contact_noise_mm=0.0, coverage=coverage)
    structure = SimpleNamespace(limit_surface="shape", friction="known", probe_offset="known",
                                robust="none")
    prev.nlp = SimpleNamespace(structure=structure)
    calls: list = []

    def solve(p, warm, final):  # noqa: ANN001, ANN202
        calls.append(p.estimation.weights.S)
        e = Fake(f"relaxed {len(calls)}", 100.0, EVEN)
        e.nlp = SimpleNamespace(structure=structure)
        e.poses = np.zeros((5, 3))
        e.poses[:, 0] = 0.3 if len(calls) == 1 or second == "stays" else 0.6
        if len(calls) == 2 and second == "unfinished":
            e.solve.success, e.solve.status = False, "Maximum_Iterations_Exceeded"
        return e

    log = type("L", (), {"__len__": lambda self: 1200, "in_contact": None})()
    out = stages.SpacingCheck().run(stages.StageContext(log, None, solve), problem, prev)
    return out, calls


def test_the_relaxed_estimate_is_the_result_where_the_contacts_saw_it_and_it_is_confirmed(
        known_physics, monkeypatch):
    S = known_physics.estimation.weights.S
    out, calls = _adopting(known_physics, monkeypatch, coverage=1.0, second="stays")
    assert out.name == "relaxed 1" and out.solve.success
    assert calls == [pytest.approx(0.1 * S), pytest.approx(0.01 * S)]
    assert any("the spacing term pulled the outline off its contacts" in w
               for w in out.warnings)
    (before,) = out.stages
    assert before.stage.startswith("spacing weight S 1 (with S x 0.1 the outline moved 0.2")


def test_the_relaxed_estimate_is_not_the_result_unseen_or_unconfirmed(known_physics,
                                                                     monkeypatch):
    """Contacts on 76 % of the outline (the 2,000-step hexagon with 0.05 mm noise, G 7.1
    mm), or a check of the relaxed estimate that does not finish or moves it further: the
    result stays and exits 3 by its own move (0.3 mm over 0.2)."""
    for coverage, second in ((0.76, "stays"), (1.0, "unfinished"), (1.0, "moves")):
        out, _ = _adopting(known_physics, monkeypatch, coverage=coverage, second=second)
        assert out.name == "result" and not out.solve.success, (coverage, second)
        assert any("the log does not decide the outline" in w for w in out.warnings)
