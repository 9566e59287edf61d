"""The fast simulator (exploration.contour_following, one CasADi call for all steps) against
the step-by-step numpy loop it replaced (benchmarks/reference_simulator.py): the same log,
column by column, on every shape and every kind of perturbation the problems offer.

The logs go through pipeline.simulate_problem both times, so observation noise, outliers
and gaps, which draw from the same generator after the simulation, are compared as well.
"""

from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from tactile_nlp.bench import reference_simulator as reference
from tactile_nlp.config.problem import load_problem
from tactile_nlp.data import simulator as exploration
from tactile_nlp.estimate import pipeline
from tactile_nlp.model.geometry import closest_boundary_point, closest_boundary_point_xy
from tactile_nlp.model.mechanics import push_twist, step_normal_xy

ROOT = Path(__file__).resolve().parents[2]

SQUARE = np.array([[-50.0, -50.0], [50.0, -50.0], [50.0, 50.0], [-50.0, 50.0]])
TOL_MM = 1e-9  # the brief: the same log to 1e-9 mm (and 1e-9 in the unit normals, rad)
SHAPES = ["square", "hexagon", "triangle", "ellipse"]
# everything a simulated problem can perturb: observation noise on contacts, normals and
# probe positions, motion noise, a contact gap, outliers; probe pushes are on by default
PERTURBED = [
    "data.simulate.noise.contact_mm=0.5",
    "data.simulate.noise.normal_deg=2.0",
    "data.simulate.noise.motion_pct=10.0",
    "data.simulate.noise.probe_mm=0.2",
    "data.simulate.gaps=[[100, 130], [300, 310]]",
    "data.simulate.outliers.fraction=0.05",
    "data.simulate.seed=3",
]


def _both(problem):
    """(new log, new info), (old log, old info) of one problem, through the pipeline."""
    new = pipeline.simulate_problem(problem)
    mp = pytest.MonkeyPatch()
    mp.setattr(pipeline, "contour_following", reference.contour_following)
    try:
        old = pipeline.simulate_problem(problem)
    finally:
        mp.undo()
    return new, old


def _assert_same(new, old):
    (a, ia), (b, ib) = new, old
    assert len(a) == len(b)
    np.testing.assert_array_equal(a.t, b.t)
    for col in ("probe", "contact", "normal", "true_pose"):
        diff = np.abs(getattr(a, col) - getattr(b, col)).max()
        assert diff < TOL_MM, f"{col}: {diff:.3g}"
    np.testing.assert_array_equal(ia.sticking, ib.sticking)
    for key in ("c", "revolutions", "stick_fraction", "translation_mm", "path_mm",
                "rotation_rad"):
        assert getattr(ia, key) == pytest.approx(getattr(ib, key), rel=1e-9, abs=1e-9), key
    assert ia.max_contact_error_mm < 1e-9 and ib.max_contact_error_mm < 1e-9


@pytest.mark.parametrize("shape", SHAPES)
def test_same_log_as_the_step_by_step_loop(shape):
    """The problem as committed (noise-free), 500 steps: edges, vertices, steep pushes."""
    problem = load_problem(ROOT / "problems" / f"{shape}.yaml", ["data.simulate.steps=500"])
    _assert_same(*_both(problem))


@pytest.mark.parametrize("shape", SHAPES)
def test_same_log_with_every_perturbation(shape):
    """Noise of every kind, gaps and outliers; 1 mm steps: about a revolution in 500."""
    over = ["data.simulate.steps=500", "data.simulate.step_mm=1.0", *PERTURBED]
    problem = load_problem(ROOT / "problems" / f"{shape}.yaml", over)
    new, old = _both(problem)
    assert len(new[0]) == 500 - 40  # the gap rows are dropped
    assert new[1].revolutions > 0.8
    _assert_same(new, old)


def test_same_log_from_a_point_start_a_moved_pose_and_other_pressure():
    over = ["data.simulate.steps=400", "data.simulate.start=[20.0, 60.0]",
            "data.simulate.initial_pose=[5.0, -3.0, 0.4]", "object.pressure_c_scale=0.8",
            "data.simulate.push_angle_deg=30.0", "friction.mu_c=0.6"]
    _assert_same(*_both(load_problem(ROOT / "problems" / "hexagon.yaml", over)))


@pytest.mark.parametrize("steps", [1, 2, 3])
def test_shortest_logs(steps):
    args = (SQUARE, 5.0, 0.25, steps, 0.2, 10.0)
    log, info = exploration.contour_following(*args)
    old, _ = reference.contour_following(*args)
    assert len(log) == steps and info.sticking.shape == (steps,)
    for col in ("probe", "contact", "normal", "true_pose"):
        assert np.abs(getattr(log, col) - getattr(old, col)).max() < TOL_MM


def test_symbolic_closest_point_is_the_numeric_one():
    """closest_boundary_point_xy on CasADi symbols (the step's) gives the numpy values,
    including at a vertex (ties go to the first edge, as np.argmin) and on an edge."""
    hexagon = np.array([[-40, -45], [25, -50], [60, -5], [40, 40], [-10, 55], [-55, 15]], float)
    p, v = ca.SX.sym("p", 2), ca.SX.sym("v", 6, 2)
    f = ca.Function("f", [p, v], [ca.vertcat(*closest_boundary_point_xy(p[0], p[1], v))])
    rng = np.random.default_rng(5)
    points = np.vstack([rng.uniform(-90, 90, (200, 2)), hexagon + [[3.0, -4.0]], hexagon[:1],
                        [[0.0, 0.0]]])
    for point in points:
        q, n, d = closest_boundary_point(point, hexagon)
        got = np.asarray(f(point, hexagon)).ravel()
        np.testing.assert_allclose(got, np.r_[q, n, d], rtol=0, atol=1e-12)


def test_one_step_pushes_by_the_shared_mechanics():
    """A step from a known state moves the object by push_twist with the mid-step normal
    of the step's own start and end normals (the fixed point the step iterates to)."""
    step = exploration.contour_step(4)
    radius, c, mu = 5.0, 38.26, 0.25
    # probe below the bottom edge, moving right: it pushes the edge up-right, mostly slides
    state = np.array([0, 0, 0, 10.0, -55.0, 10.0, -50.0, 0.0, -1.0, 0.0, 0.0])
    along, into = 0.2 * np.cos(0.3), 0.2 * np.sin(0.3)
    nxt, stick = step(state, [along, into, 1, 1, 1, 0], SQUARE, [radius, c, mu])
    nxt = np.asarray(nxt).ravel()
    sx, sy = step_normal_xy(0.0, -1.0, nxt[7], nxt[8])
    vp = nxt[9:11]  # the pusher's displacement: glide along the edge, then into it
    np.testing.assert_allclose(vp, [along - into * sx, -into * sy], atol=1e-12)
    tw = push_twist(10.0, -50.0, sx, sy, vp[0], vp[1], c, mu).twist
    np.testing.assert_allclose(nxt[:3], [tw.vx, tw.vy, tw.omega], atol=1e-12)
    assert nxt[1] > 0 and nxt[2] != 0 and float(stick) == 0.0  # 0.3 rad: outside the cone
    # the probe ends one radius from the moved object, the contact on it
    np.testing.assert_allclose(np.hypot(*(nxt[3:5] - nxt[5:7])), radius, atol=1e-12)
    # no push: the object stays put, the probe glides
    still, _ = step(state, [along, into, 1, 1, 1, 1], SQUARE, [radius, c, mu])
    assert np.all(np.asarray(still).ravel()[:3] == 0.0)


@pytest.mark.slow
@pytest.mark.parametrize("perturbed", [False, True], ids=["plain", "perturbed"])
@pytest.mark.parametrize("shape", SHAPES)
def test_full_logs_are_the_same(shape, perturbed):
    """The committed problems' full 10,000 steps (slow: the old loop takes 10-20 s each)."""
    over = [p.replace("[300, 310]", "[3000, 3100]") for p in PERTURBED] if perturbed else []
    _assert_same(*_both(load_problem(ROOT / "problems" / f"{shape}.yaml", over)))


def test_a_signal_while_the_step_function_is_built_stops_the_simulation(square, monkeypatch):
    """CasADi swallows the exception of a signal that arrives while it builds the steps'
    mapaccum; the signal is still recorded, and the simulation stops at its first chunk
    (it ran to its end: a SIGINT in the first moments of `simulate` was lost)."""
    from tactile_nlp.base import interrupts

    built = exploration._steps_function

    def swallowed(*args):  # noqa: ANN002, ANN202
        try:
            interrupts.raise_interrupt(2)  # as the handler does, inside the CasADi call
        except interrupts.Interrupted:
            pass  # ... and CasADi drops it
        return built(*args)

    monkeypatch.setattr(exploration, "_steps_function", swallowed)
    interrupts.reset()
    try:
        with pytest.raises(interrupts.Interrupted):
            exploration.contour_following(square, 5.0, 0.25, 2000, 0.2, 10.0)
    finally:
        interrupts.reset()
