"""The checks of an estimate against the data (tactile_nlp.estimate.plausibility), on hand-made
estimates: a balloon, a run-away trajectory, violated constraints, and the outline coverage
of contacts along one side."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from tactile_nlp.estimate.initial_guess import circle_shape
from tactile_nlp.estimate.plausibility import (
    FORCE_ANGLE_DEG,
    FORCE_INTERVALS,
    GAP_SLACK_MM,
    MOTION_RATIO,
    MOTION_SLACK_RAD,
    SHAPE_FACTOR,
    TRAVEL_FACTOR,
    TRAVEL_SLACK_MM,
    check,
    motion_drift,
    motion_gaps,
    outline_coverage,
)


def _along_bottom(square: np.ndarray, n: int = 21):
    """Contacts along the square's bottom edge, x = -40..40 mm, the object at rest at the
    origin, the probe 5 mm below each contact (every knot is a row)."""
    x = np.linspace(-40.0, 40.0, n)
    contact = np.column_stack([x, np.full(n, -50.0)])
    data = SimpleNamespace(contact=contact, knots=np.arange(n), n_knots=n,
                           motion_intervals=tuple(range(n - 1)))
    probe = contact + np.array([0.0, -5.0])
    return data, probe, np.zeros((n, 3))


def test_a_plausible_estimate_passes(square):
    data, probe, poses = _along_bottom(square)
    pl = check(square, poses, 38.26, data, probe, 1e-9, circle_shape(8, 30.0))
    assert pl.ok and pl.problems == []
    assert pl.shape_extent_mm == pytest.approx(100 * np.sqrt(2))
    assert pl.contact_extent_mm == pytest.approx(80.0)
    assert pl.probe_path_mm == pytest.approx(80.0)
    assert pl.centroid_path_mm == 0.0 and pl.turn_path_rad == 0.0


def test_a_balloon_is_implausible(square):
    data, probe, poses = _along_bottom(square)
    balloon = 1e4 * square  # a 1.4 km wide square through nothing the data say
    pl = check(balloon, poses, 382600.0, data, probe, 0.0, circle_shape(8, 30.0))
    assert not pl.ok
    assert "the shape is 1.414e+06 mm across, the contacts span 80 mm" in pl.problems[0]
    # just under the limit is fine: SHAPE_FACTOR x the contacts' 80 mm
    wide = circle_shape(8, 0.49 * SHAPE_FACTOR * 80.0)
    assert check(wide, poses, 100.0, data, probe, 0.0, circle_shape(8, 30.0)).ok
    # and with a known shape (mode P) the shape is not checked
    assert check(balloon, poses, 382600.0, data, probe, 0.0, balloon, shape_known=True).ok


def test_poses_that_outrun_the_probe_are_implausible(square):
    data, probe, poses = _along_bottom(square)
    limit = TRAVEL_FACTOR * 80.0 + TRAVEL_SLACK_MM
    run = poses.copy()
    run[:, 0] = np.linspace(0.0, 1.01 * limit, len(run))
    pl = check(square, run, 38.26, data, probe, 0.0, circle_shape(8, 30.0))
    assert len(pl.problems) == 1 and "centroid travels" in pl.problems[0]
    run[:, 0] = np.linspace(0.0, 0.99 * limit, len(run))
    assert check(square, run, 38.26, data, probe, 0.0, circle_shape(8, 30.0)).ok
    spin = poses.copy()
    spin[:, 2] = np.linspace(0.0, 20.0, len(spin))  # 20 rad for 80 mm of probe at c 38 mm
    pl = check(square, spin, 38.26, data, probe, 0.0, circle_shape(8, 30.0))
    assert any("turns 20 rad" in p for p in pl.problems)


def test_a_pose_jump_across_a_gap_is_implausible(square):
    """An interval cut by a gap has no motion term, only the gap prior c |dtheta| <= s: an
    estimate that turns past it there (the hexagon log with a 20-row gap: 52 deg, c |dtheta|
    = 22 mm against s = 12 mm) is flagged, naming the gap's rows; a small turn is not."""
    data, probe, poses = _along_bottom(square)
    n = len(poses)
    travel = np.full(n - 1, 4.0)
    data = SimpleNamespace(**{**data.__dict__, "travel": travel,
                              "cut_intervals": (10,),
                              "motion_intervals": tuple(j for j in range(n - 1) if j != 10)})
    c = 38.26
    jump = poses.copy()
    jump[11:, 2] = -(4.0 + 1.1 * GAP_SLACK_MM) / c  # past the bound by 1.1 x the slack
    pl = check(square, jump, c, data, probe, 0.0, circle_shape(8, 30.0))
    assert pl.codes == ["gap"] and pl.blow_up
    assert "between log rows 10 and 11 (knots 10 and 11" in pl.problems[0]
    assert "c |dtheta| <= s, s = 4 mm" in pl.problems[0]
    assert pl.gap_excess_mm == pytest.approx(1.1 * GAP_SLACK_MM)
    within = poses.copy()
    within[11:, 2] = -(4.0 + 0.9 * GAP_SLACK_MM) / c
    assert check(square, within, c, data, probe, 0.0, circle_shape(8, 30.0)).ok
    # the same turn on an interval the motion model covers is the other checks' business
    covered = SimpleNamespace(**{**data.__dict__, "cut_intervals": ()})
    assert check(square, jump, c, covered, probe, 0.0, circle_shape(8, 30.0)).ok
    slide = poses.copy()
    slide[11:, 0] = 4.0 + 1.1 * GAP_SLACK_MM  # a translation past the probe's travel
    pl = check(square, slide, c, data, probe, 0.0, circle_shape(8, 30.0))
    assert pl.codes == ["gap"] and "moves 6.2 mm where the probe travels 4 mm" in pl.problems[0]


def test_violated_constraints_and_nan_are_implausible(square):
    data, probe, poses = _along_bottom(square)
    pl = check(square, poses, 38.26, data, probe, 0.01, circle_shape(8, 30.0))
    assert pl.problems == ["the hard constraints are violated by 0.01 (limit 0.0001 mm, rad)"]
    soft = check(square, poses, 38.26, data, probe, 0.01, circle_shape(8, 30.0),
                 constraints="centroid constraints")
    assert soft.problems == ["the centroid constraints are violated by 0.01 (limit 0.0001 mm, rad)"]
    bad = poses.copy()
    bad[3, 1] = np.nan
    pl = check(square, bad, 38.26, data, probe, 0.0, circle_shape(8, 30.0))
    assert pl.problems == ["the estimate is not finite (NaN or infinite values)"]


def test_few_motion_intervals_are_named_with_an_implausible_estimate(square):
    data, probe, poses = _along_bottom(square)
    data.motion_intervals = (0, 1)
    pl = check(1e4 * square, poses, 1e5, data, probe, 0.0, circle_shape(8, 30.0))
    assert "only 2 of 20 intervals have a motion term" in pl.problems[-1]
    assert check(square, poses, 38.26, data, probe, 0.0, circle_shape(8, 30.0)).ok  # no noise


def test_coverage_of_one_side_and_of_a_revolution(square):
    data, _, poses = _along_bottom(square)
    # 80 of the 400 mm perimeter, within a bin of 0.55 mm at each end
    assert outline_coverage(square, poses, data.contact) == pytest.approx(0.2, abs=0.01)
    t = np.linspace(0, 2 * np.pi, 200, endpoint=False)
    around = np.column_stack([80 * np.cos(t), 80 * np.sin(t)])  # outside, all around
    assert outline_coverage(square, np.zeros((200, 3)), around) == pytest.approx(1.0, abs=0.01)
    # in the object frame: the same contacts with the object turned and moved
    q = np.tile([10.0, -20.0, 0.7], (len(poses), 1))
    c, s = np.cos(0.7), np.sin(0.7)
    world = data.contact @ np.array([[c, s], [-s, c]]) + q[:, :2]
    assert outline_coverage(square, q, world) == pytest.approx(0.2, abs=0.01)


# --- the checks that read the log: the probe's push, the fit against the data's noise ----


def _log_rows(data, probe, noise_mm: float = 0.0, seed: int = 0):
    """The estimator log of ``_along_bottom`` (every row a knot), contacts with noise."""
    rng = np.random.default_rng(seed)
    n = len(probe)
    normal = np.tile([0.0, -1.0], (n, 1))
    contact = data.contact + noise_mm * rng.standard_normal(n)[:, None] * [0.0, 1.0]
    return probe, contact, normal, np.ones(n, dtype=bool)


def test_a_centroid_that_outruns_the_probes_push_is_implausible(square):
    """The probe slides 80 mm along the bottom but pushes only 2 mm into it: 30 mm of
    centroid travel is well inside the old limit (4 x the probe's 80 mm path) and far
    beyond 3 x the push."""
    from tactile_nlp.estimate.plausibility import PUSH_FACTOR, probe_push_mm

    data, probe, poses = _along_bottom(square)
    probe = probe + np.column_stack([np.zeros(len(probe)), np.linspace(0.0, 2.0, len(probe))])
    rows = _log_rows(data, probe)
    assert probe_push_mm(rows[0], rows[2], rows[3], 0, len(probe) - 1) == pytest.approx(2.0)
    still = check(square, poses, 38.26, data, probe, 0.0, circle_shape(8, 30.0),
                  log_rows=rows)
    assert still.ok and still.probe_push_mm == pytest.approx(2.0)
    run = poses.copy()
    run[:, 0] = np.linspace(0.0, 30.0, len(run))
    pl = check(square, run, 38.26, data, probe, 0.0, circle_shape(8, 30.0), log_rows=rows)
    assert pl.codes == ["push"] and pl.blow_up
    assert f"pushes 2 mm into it (limit {PUSH_FACTOR * 2 + TRAVEL_SLACK_MM:g} mm" in \
        pl.problems[0]
    # the old check alone does not see it
    assert check(square, run, 38.26, data, probe, 0.0, circle_shape(8, 30.0)).ok


def test_a_fit_far_above_the_data_noise_is_implausible(square):
    """Contacts 1 mm off the estimated outline on noiseless data: flagged; the same offset on
    data that show 1 mm of noise: within 3 x the noise + the floor."""
    from tactile_nlp.estimate.plausibility import contact_noise_mm

    data, probe, poses = _along_bottom(square, n=200)
    rows = _log_rows(data, probe)
    assert check(square, poses, 38.26, data, probe, 0.0, circle_shape(8, 30.0),
                 log_rows=rows).ok
    shrunk = square * 0.98  # the bottom edge 1 mm inside the contacts
    pl = check(shrunk, poses, 38.26, data, probe, 0.0, circle_shape(8, 30.0), log_rows=rows)
    assert pl.codes == ["residual"] and pl.residual_mm == pytest.approx(1.0)
    assert not pl.ok and not pl.blow_up  # no success, but a start for a later stage
    assert "sample-to-sample scatter 0 mm" in pl.problems[0]
    assert "an error that varies slowly along the log" in pl.problems[0]
    noisy = _log_rows(data, probe, noise_mm=1.0)
    assert contact_noise_mm(noisy[1], noisy[2]) == pytest.approx(1.0, rel=0.25)
    data_noisy = SimpleNamespace(**{**data.__dict__, "contact": noisy[1]})
    assert check(shrunk, poses, 38.26, data_noisy, probe, 0.0, circle_shape(8, 30.0),
                 log_rows=noisy).ok
    # an offset that drifts slowly (0-1 mm over the log, as the engine's contact-to-probe
    # distance) is not in the scatter: the message says it measures the white part only
    drift = rows[1] + 0.5 * (1 - np.cos(np.linspace(0, 2 * np.pi, len(rows[1]))))[:, None] \
        * rows[2]
    assert contact_noise_mm(drift, rows[2]) < 1e-3
    # a known outline (mode P): the residuals are the poses' error, not checked
    assert check(shrunk, poses, 38.26, data, probe, 0.0, shrunk, shape_known=True,
                 log_rows=rows).ok


def test_zero_data_weights_exit_2_naming_the_keys(square_yaml, tmp_path, capsys):
    from tactile_nlp.cli import main
    from tactile_nlp.commands.common import EXIT_BAD_INPUT

    argv = ["solve", str(square_yaml), "--out", str(tmp_path / "o"), "--no-plots",
            "--set", "data.simulate.steps=600", "--set", "estimation.subsample=10",
            "--set", "estimation.weights.D=0", "--set", "estimation.weights.G=0"]
    assert main(argv) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert "estimation.weights.D and estimation.weights.G are both 0" in err
    assert "Traceback" not in err and not (tmp_path / "o" / "result.json").exists()


def test_arc_positions_match_the_closest_boundary_point_knot_by_knot():
    """The vectorised projection of the contacts on the outline gives, knot by knot, the
    arc position of :func:`closest_boundary_point` (placed on the first edge holding it)."""
    from tactile_nlp.estimate.plausibility import _arc_positions
    from tactile_nlp.model.geometry import closest_boundary_point

    rng = np.random.default_rng(3)
    ang = np.sort(rng.uniform(0, 2 * np.pi, 7))
    shape = np.column_stack([40 * np.cos(ang), 30 * np.sin(ang)])
    poses = np.column_stack([rng.normal(0, 5, (50, 2)), rng.normal(0, 1, 50)])
    contact = rng.normal(0, 40, (50, 2))
    nxt = np.roll(shape, -1, axis=0)
    seg = np.hypot(*(nxt - shape).T)
    start = np.r_[0.0, np.cumsum(seg)[:-1]]
    want = []
    for c, q in zip(contact, poses):
        cs, sn = np.cos(q[2]), np.sin(q[2])
        d = c - q[:2]
        b, _, _ = closest_boundary_point(np.array([cs * d[0] + sn * d[1],
                                                   -sn * d[0] + cs * d[1]]), shape)
        i = int(np.argmin([np.hypot(*(b - a)) + np.hypot(*(b - e)) - ln
                           for a, e, ln in zip(shape, nxt, seg)]))
        want.append(start[i] + np.hypot(*(b - shape[i])))
    got = _arc_positions(shape, poses, contact, chunk=16)  # several chunks
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)


def test_a_few_outliers_do_not_make_a_good_fit_implausible(square):
    """5 % of the contacts 20 mm off (what a robust loss ignores): the residual reads the
    closest 90 %, so the good fit stays plausible; 20 % off is flagged."""
    from tactile_nlp.estimate.plausibility import fit_residual_mm

    data, probe, poses = _along_bottom(square, n=200)
    contact = data.contact.copy()
    contact[::20, 1] -= 20.0  # 10 of 200 contacts
    assert fit_residual_mm(square, poses, contact) < 1e-9
    contact[::5, 1] -= 20.0  # 40 of 200
    assert fit_residual_mm(square, poses, contact) > 5.0


def test_the_fit_is_read_with_the_estimated_probe_offset(square):
    """The outline 1 mm inside the logged contacts, an estimate whose probe offset is +1 mm
    (contacts = probe - (r + 1) n: 1 mm further along the inward normal): the contacts as
    the model reads them sit on the outline, so the fit passes; the same contacts read
    without the offset sit 1 mm off (the engine's square believing a 5.5 mm probe: offset
    -0.46 mm, G 0.33 mm, exit 3 from contacts 0.44 mm off as logged)."""
    data, probe, poses = _along_bottom(square, n=200)
    rows = _log_rows(data, probe)
    data = SimpleNamespace(**{**data.__dict__, "normal": rows[2]})
    shrunk = square * 0.98  # the bottom edge 1 mm inside the contacts
    off = check(shrunk, poses, 38.26, data, probe, 0.0, circle_shape(8, 30.0),
                log_rows=rows, probe_offset_mm=1.0)
    assert off.ok and off.residual_mm == pytest.approx(0.0, abs=1e-9)
    pl = check(shrunk, poses, 38.26, data, probe, 0.0, circle_shape(8, 30.0), log_rows=rows)
    assert pl.codes == ["residual"]


def _turning(square: np.ndarray, est_turn: float, model_turn: float, jitter: float = 0.0,
             n: int = 41):
    """The bottom-edge push of :func:`_along_bottom` with the estimate turning steadily by
    ``est_turn`` rad in all (plus an alternating ``jitter`` a knot) and motion gaps such
    that the pushing model predicts ``model_turn`` rad for the same poses."""
    data, probe, poses = _along_bottom(square, n)
    poses = poses.copy()
    poses[:, 2] = np.linspace(0.0, est_turn, n) + jitter * (np.arange(n) % 2)
    gaps = np.zeros((n - 1, 3))
    gaps[:, 2] = np.diff(poses[:, 2]) - model_turn / (n - 1)
    return data, probe, poses, gaps


@pytest.mark.parametrize(("est", "model", "jitter", "flagged"), [
    (0.57, 0.136, 0.0, True),    # the real hexagon push's numbers: 4.2 x the model
    (0.136, 0.136, 0.0, False),  # the model's rotation
    (0.40, 0.136, 0.0, False),   # 2.9 x: within the factor (real pushes: 1.0-1.6 x)
    (0.25, 2.9, 0.0, True),      # a twelfth of the model's (the soft square, G 8 mm)
    (1.0, 2.9, 0.0, False),      # a third of it
    (0.05, 0.0, 0.0, False),     # a push the model does not turn: the slack
    (0.0, 0.0, 0.9, True),       # a rotation that jitters by 0.9 rad a knot (probe noise)
    (0.0, 0.0, 0.05, False),     # ... by 0.05 rad
])
def test_a_soft_estimate_that_turns_unlike_its_model_is_implausible(square, est, model,
                                                                    jitter, flagged):
    """Soft motion: the estimate's rotation within MOTION_RATIO either way (+ the slack) of
    the pushing model's prediction for it, else exit 3 naming both; hard motion (no gaps)
    is not checked."""
    data, probe, poses, gaps = _turning(square, est, model, jitter)
    pl = check(square, poses, 38.26, data, probe, 0.0, square, shape_known=True,
               motion_gap=gaps)
    d, e, m = motion_drift(poses, data.motion_intervals, gaps)
    assert m[-1, 2] == pytest.approx(model, abs=1e-9) and np.allclose(e, m + d)
    assert e[-1, 2] == pytest.approx(poses[-1, 2] - poses[0, 2], abs=1e-12)
    assert pl.model_turn_rad == pytest.approx(np.max(np.abs(m[:, 2])))
    excess = np.abs(d[:, 2]) - (MOTION_RATIO - 1) * np.minimum(np.abs(m[:, 2]), np.abs(e[:, 2]))
    assert pl.motion_excess_rad == pytest.approx(excess.max())
    assert (excess.max() > MOTION_SLACK_RAD) == flagged
    assert ("motion" in pl.codes) == flagged  # (the turn check may see a big turn too)
    if flagged:
        text = pl.problems[pl.codes.index("motion")]
        i = int(np.argmax(excess))
        assert text.startswith(f"by knot {i + 1} the estimate has turned {e[i, 2]:.3g} rad "
                               f"where the pushing model")
        limit = abs(d[i, 2]) - excess[i] + MOTION_SLACK_RAD
        assert f"(limit {limit:.3g} rad: {MOTION_RATIO:g} x either way" in text
    if pl.codes == ["motion"]:
        assert not pl.blow_up  # a poor fit: no restart from the guess
    hard = check(square, poses, 38.26, data, probe, 0.0, square, shape_known=True)
    assert "motion" not in hard.codes and hard.motion_drift_rad is None


@pytest.fixture(scope="module")
def soft_nlp(square_yaml):
    """The built NLP of a short simulated square with soft motion (K 4, L 9), its start x0
    and parameters p."""
    from tactile_nlp.config.problem import load_problem
    from tactile_nlp.estimate import pipeline

    def build(*extra: str):  # noqa: ANN202
        problem = load_problem(square_yaml, ["data.simulate.steps=600",
                                             "estimation.subsample=10", *extra])
        log, truth, _ = pipeline.load_data(problem)
        prep = pipeline._prepare(problem, log, truth, None)
        x0, _, _, p = pipeline._start(problem, prep, truth, None)
        return prep, x0, p

    return build


def test_motion_gaps_are_the_soft_motion_terms_unweighted(soft_nlp):
    """motion_gaps reads the K and L residuals of the built NLP and undoes their weights: a
    pose moved by (dx, dy, dtheta) moves the gap of the interval it ends by exactly that;
    hard motion (constraints, not costs) and a zero weight give None."""
    prep, x0, p = soft_nlp("estimation.motion=soft", "estimation.weights.K=4",
                           "estimation.weights.L=9")
    lay = prep.nlp.layout
    g0 = motion_gaps(prep.nlp, x0, p)
    assert g0.shape == (len(prep.data.motion_intervals), 3) and np.all(np.isfinite(g0))
    j = 7  # move knot j + 1: the gap of interval j (pose j+1 minus the prediction from j)
    x = x0.copy()
    x[lay.pose_slice.start + 3 * (j + 1): lay.pose_slice.start + 3 * (j + 2)] += [0.3, -0.2,
                                                                                   0.01]
    g1 = motion_gaps(prep.nlp, x, p)
    assert np.allclose(g1[j] - g0[j], [0.3, -0.2, 0.01], atol=1e-9)
    others = np.delete(np.arange(len(g0)), [j, j + 1])
    assert np.array_equal(g1[others], g0[others])  # interval j+1 starts there: it changes
    prep, x0, p = soft_nlp("estimation.motion=hard")
    assert motion_gaps(prep.nlp, x0, p) is None
    prep, x0, p = soft_nlp("estimation.motion=soft", "estimation.weights.L=0")
    assert motion_gaps(prep.nlp, x0, p) is None


@pytest.mark.parametrize("names", [("K", "L"), ("K_probe", "L_probe")])
def test_motion_gaps_read_either_motion_terms(names: tuple[str, str]) -> None:
    """The logged contacts' motion terms K, L or the probe's K_probe, L_probe (contacts from
    the probe): the same gaps, unweighted (the probe's were not read: no motion check)."""
    import casadi as ca

    from tactile_nlp.estimate.plausibility import motion_gaps

    x = ca.SX.sym("x", 3)
    p = ca.SX.sym("p", 2)  # the weights K, L
    residuals = ca.vertcat(ca.sqrt(p[0]) * x[0], ca.sqrt(p[0]) * x[1], ca.sqrt(p[1]) * x[2])
    terms = [SimpleNamespace(name=n, weight=SimpleNamespace(key=k))
             for n, k in zip(names, ("K", "L"))]
    nlp = SimpleNamespace(x=x, p=p, residuals=residuals, terms=terms,
                          residual_blocks={names[0]: slice(0, 2), names[1]: slice(2, 3)},
                          layout=SimpleNamespace(weight_keys=["K", "L"],
                                                 p_fields={"weights": slice(0, 2)}))
    gaps = motion_gaps(nlp, np.array([1.0, -2.0, 0.5]), np.array([4.0, 9.0]))
    np.testing.assert_allclose(gaps, [[1.0, -2.0, 0.5]])


@pytest.mark.slow
def test_the_motion_check_runs_with_contacts_from_the_probe(tmp_path: Path) -> None:
    """Contacts from the probe (the import's default with a profile) name their motion
    terms K_probe and L_probe: the soft-motion check found no K and L and did not run (a
    real butter push exited 0 at 10.5 mm and 13.8 deg RMSE; with the check, exit 3). Its
    gaps are those of the fixed contacts' terms where both see the same contacts."""
    from mit_synthetic import build_push

    from tactile_nlp.cli import main
    from tactile_nlp.config.problem import load_problem
    from tactile_nlp.estimate.pipeline import estimate, load_data
    from tactile_nlp.estimate.plausibility import motion_gaps

    push = build_push(tmp_path)
    assert main(["import", "mit-push", str(push.h5), "--out", str(tmp_path / "i")]) == 0
    problem = load_problem(tmp_path / "i" / "problem.yaml", ["estimation.contacts=probe"])
    log, truth, _ = load_data(problem)
    result = estimate(problem, log, truth)
    assert "K_probe" in result.nlp.residual_blocks and "K" not in result.nlp.residual_blocks
    gaps = motion_gaps(result.nlp, result.solve.x, result.p)
    assert gaps is not None and gaps.shape == (len(result.knots) - 1, 3)
    assert result.plausibility.motion_drift_rad is not None
    assert result.plausibility.motion_drift_rad == pytest.approx(
        float(np.max(np.abs(np.cumsum(gaps[:, 2])))))


def _pushed_up(n: int = 21, step_mm: float = 1.0):
    """The square pushed straight up at the middle of its bottom edge, ``step_mm`` a knot:
    the probe (5 mm below the contact) and the object move together (every knot a row)."""
    y = step_mm * np.arange(n)
    poses = np.column_stack([np.zeros(n), y, np.zeros(n)])
    contact = np.column_stack([np.zeros(n), y - 50.0])
    data = SimpleNamespace(contact=contact, knots=np.arange(n), n_knots=n,
                           motion_intervals=tuple(range(n - 1)))
    return data, contact + np.array([0.0, -5.0]), poses


@pytest.mark.parametrize("turn_deg, flagged", [(0.0, False), (0.8 * FORCE_ANGLE_DEG, False),
                                               (1.5 * FORCE_ANGLE_DEG, True)])
def test_a_centroid_that_moves_off_the_force_is_implausible(square, turn_deg, flagged):
    """The logged probe force points from the object into the probe (here down): the
    object's centroid should move along its opposite, the force on the object."""
    data, probe, poses = _pushed_up()
    a = np.radians(turn_deg)
    force = np.tile([2.0 * np.sin(a), -2.0 * np.cos(a)], (len(poses), 1))
    pl = check(square, poses, 38.26, data, probe, 1e-9, square, shape_known=True, force=force)
    assert pl.force_intervals == len(poses) - 1
    assert pl.force_motion_deg == pytest.approx(turn_deg, abs=1e-9)
    assert ("force" in pl.codes) == flagged and not pl.blow_up
    flipped = check(square, poses, 38.26, data, probe, 1e-9, square, shape_known=True,
                    force=-force)  # the probe pulling it: 180 deg off
    assert flipped.codes == ["force"] and flipped.force_motion_deg == pytest.approx(
        180.0 - turn_deg)


def test_the_force_check_needs_a_force_and_motion(square):
    data, probe, poses = _pushed_up()
    force = np.tile([2.0, 0.0], (len(poses), 1))  # 90 deg off: flagged where checked
    assert check(square, poses, 38.26, data, probe, 1e-9, square, shape_known=True).ok
    still = poses.copy()
    still[FORCE_INTERVALS:, 1] = still[FORCE_INTERVALS - 1, 1] + 1e-3 * np.arange(
        len(poses) - FORCE_INTERVALS)  # only the first intervals move more than jitter
    pl = check(square, still, 38.26, data, probe, 1e-9, square, shape_known=True, force=force)
    assert pl.ok and pl.force_intervals == FORCE_INTERVALS - 1 and pl.force_motion_deg is None
    nan = force.copy()
    nan[::2] = np.nan  # every interval has a row without a reading: none is checked
    pl = check(square, poses, 38.26, data, probe, 1e-9, square, shape_known=True, force=nan)
    assert pl.ok and pl.force_intervals == 0


def test_the_implausible_hint_blames_probe_radius_only_where_it_is_off() -> None:
    """Contacts that fit probe.radius, with the model's radius moved by a profile's probe
    offset: the hint says it is the offset (it said "check probe.radius first", though the
    same contacts solved to 1.5 mm with the profile's settings); contacts off probe.radius
    itself still get it; a problem off its profile's settings is said first."""
    from tactile_nlp.data.contact_log import ContactLog
    from tactile_nlp.estimate.pipeline import implausible_hint

    n = 20
    normal = np.tile([0.0, -1.0], (n, 1))
    contact = np.column_stack([np.linspace(-40, 40, n), np.full(n, -50.0)])

    def log(at: float) -> ContactLog:
        return ContactLog(t=np.arange(n, dtype=float), probe=contact + at * normal,
                          contact=contact, normal=normal)

    hint = implausible_hint(log(4.745), 4.745, 0.65)
    assert "as probe.radius 4.745 mm says; the probe offset +0.65 mm" in hint
    assert "check probe.radius" not in hint
    assert "check probe.radius first: the contacts sit 7" in implausible_hint(log(7.0), 4.745,
                                                                           0.0)
    assert implausible_hint(log(4.745), 4.745, 0.0) == ""
    first = implausible_hint(log(4.745), 4.745, 0.0, profile_differs=True)
    assert first.startswith(" (first: this problem sets estimation settings other than")


def test_the_motion_check_says_which_contacts_the_model_was_run_with(square):
    """The soft-motion check's sentence names the contacts the pushing model's prediction
    used: the logged ones, or with contacts from the probe (K_probe, L_probe) those the
    probe puts on the outline at the estimated poses, of which the logged ones were only
    the start."""
    from tactile_nlp.estimate.plausibility import PROBE_CONTACTS, motion_contacts

    data, probe, poses = _pushed_up()
    gaps = np.zeros((len(poses) - 1, 3))
    gaps[:, 2] = 0.05  # the model turns the object 1 rad where the estimate does not
    said = {}
    for blocks in ({"K": 0, "L": 1}, {"K_probe": 0, "L_probe": 1}):
        words = motion_contacts(SimpleNamespace(residual_blocks=blocks))
        pl = check(square, poses, 38.26, data, probe, 1e-9, square, shape_known=True,
                   motion_gap=gaps, motion_contacts=words)
        assert "motion" in pl.codes
        said[next(iter(blocks))] = pl.problems[pl.codes.index("motion")]
    assert "from the same poses and the logged contacts, turns it" in said["K"]
    assert f"from the same poses and {PROBE_CONTACTS}, turns it" in said["K_probe"]
    assert "logged contacts only started the solve" in said["K_probe"]


def test_contacts_from_the_probe_are_checked_by_the_probe_gap(square):
    """With contacts from the probe (probe_radius_mm) the fit check reads the probe centres'
    distance to the outline minus the radius and offset, not the logged contacts: logged
    contacts 1 mm off (a wrong normal or probe gap at import) do not flag the true outline;
    an outline 1 mm inside the probe's reach is flagged (1 mm, on a probe track without
    scatter), unless the log's probe offset is that 1 mm."""
    data, probe, poses = _along_bottom(square, n=200)
    p, contact, normal, on = _log_rows(data, probe)
    off = (p, contact + [0.0, 1.0], normal, on)  # the logged contacts 1 mm inside
    moved = SimpleNamespace(**{**data.__dict__, "contact": off[1]})
    assert not check(square, poses, 38.26, moved, probe, 0.0, circle_shape(8, 30.0),
                     log_rows=off).ok
    assert check(square, poses, 38.26, moved, probe, 0.0, circle_shape(8, 30.0),
                 log_rows=off, probe_radius_mm=5.0).ok
    shrunk = square * 0.98  # the bottom edge 1 mm further from the probe
    pl = check(shrunk, poses, 38.26, moved, probe, 0.0, circle_shape(8, 30.0), log_rows=off,
               probe_radius_mm=5.0)
    assert pl.codes == ["residual"] and pl.residual_mm == pytest.approx(1.0)
    assert check(shrunk, poses, 38.26, moved, probe, 0.0, circle_shape(8, 30.0),
                 log_rows=off, probe_radius_mm=5.0, probe_offset_mm=1.0).ok
