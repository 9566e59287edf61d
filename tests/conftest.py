"""Shared fixtures: the test polygons, the repository's problem files, the overrides that
make the square's problem small, and tiny simulated logs of the square.

Units: mm and rad. The polygons and the simulated logs are made once per session and
shared; the polygons are read-only arrays (an in-place change raises).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]

# the paper's 100 mm square about its centroid, and an irregular convex pentagon off the
# origin (counter-clockwise both)
_SQUARE = ((-50.0, -50.0), (50.0, -50.0), (50.0, 50.0), (-50.0, 50.0))
_PENTAGON = ((3.0, -2.0), (71.0, 5.0), (88.0, 47.0), (40.0, 80.0), (-6.0, 31.0))

# problems/square.yaml made small with these overrides (key.path=value)
TINY = ["data.simulate.steps=600", "estimation.subsample=10", "estimation.control_points=6"]
SHORT = ["data.simulate.steps=2500", "data.simulate.step_mm=0.4", "estimation.subsample=10"]


def _read_only(vertices: tuple) -> np.ndarray:
    a = np.array(vertices, dtype=float)
    a.setflags(write=False)
    return a


@pytest.fixture(scope="session")
def square() -> np.ndarray:
    """The paper's 100 mm square (4, 2), counter-clockwise about its centroid, mm."""
    return _read_only(_SQUARE)


@pytest.fixture(scope="session")
def pentagon() -> np.ndarray:
    """An irregular convex pentagon (5, 2), counter-clockwise, off the origin, mm."""
    return _read_only(_PENTAGON)


@pytest.fixture
def polygon(request: pytest.FixtureRequest) -> np.ndarray:
    """A polygon by name, for ``parametrize("polygon", [...], indirect=True)``: square,
    pentagon, ellipse (60 x 40 mm semi-axes, 64 vertices) or heptagon (regular, radius
    30 mm, turned by 0.3 rad, centred at (5, -9))."""
    from tactile_nlp.geometry import ellipse_polygon, regular_polygon

    name = request.param
    if name == "ellipse":
        return ellipse_polygon(60, 40, 64)
    if name == "heptagon":
        return regular_polygon(7, 30.0, 0.3) + np.array([5.0, -9.0])
    return _read_only({"square": _SQUARE, "pentagon": _PENTAGON}[name])


@pytest.fixture(scope="session")
def problems_dir() -> Path:
    """The repository's problems/ folder."""
    return ROOT / "problems"


@pytest.fixture(scope="session")
def square_yaml(problems_dir: Path) -> Path:
    """problems/square.yaml: the paper's set-up."""
    return problems_dir / "square.yaml"


@pytest.fixture(scope="session")
def tiny_overrides() -> list[str]:
    """The square made tiny: 600 steps, T = 60 knots, 6 control points (a solve in well
    under a second). Shared: add to it (``tiny_overrides + [...]``), do not change it."""
    return TINY


@pytest.fixture(scope="session")
def short_overrides() -> list[str]:
    """The square's short log: 2500 steps of 0.4 mm (about 2 revolutions), T = 250.
    Shared: add to it, do not change it."""
    return SHORT


@pytest.fixture(scope="session")
def square_log(square: np.ndarray) -> Callable[[int], tuple]:
    """``square_log(steps)``: the square pushed ``steps`` steps of 0.2 mm by the 5 mm probe
    (mu 0.25, pushes at 10 deg, the paper's probe pushes), as (ContactLog, info); each log is
    simulated once per session."""
    from tactile_nlp.exploration import contour_following

    made: dict[int, tuple] = {}

    def make(steps: int) -> tuple:
        if steps not in made:
            made[steps] = contour_following(square, 5.0, 0.25, steps, 0.2, 10.0,
                                            probe_pushes=(40, 4, 80.0))
        return made[steps]

    return make


@pytest.fixture
def write_file(tmp_path: Path) -> Callable[..., Path]:
    """``write_file(text, name)``: write UTF-8 text to ``tmp_path / name``; returns the path."""

    def write(text: str, name: str = "file.yaml") -> Path:
        path = tmp_path / name
        path.write_text(text, encoding="utf-8")
        return path

    return write


@pytest.fixture(scope="session")
def make_record() -> Callable[..., object]:
    """``make_record(**changes)``: a complete :class:`tactile_nlp.record.Result` of a small
    solve, with fields replaced by ``changes`` (a test's result.json without solving)."""
    import dataclasses

    from tactile_nlp import record

    def _make(**changes: object) -> record.Result:
        base = record.Result(
            problem="square", source="problems/square.yaml", mode="PS", motion="hard",
            motion_requested="hard", prediction="integrated", hessian="gauss-newton",
            success=True, status="Solve_Succeeded", iterations=12, iterations_last_stage=9,
            G_mm=0.04, G_initial_mm=11.6, metrics={"G_mm": 0.04}, cost=4.5,
            constraint_violation=1e-9, n_timesteps=2, n_control_points=3, c_mm=38.26,
            probe_radius_mm=None,
            guess=record.Guess("corners", 4, 106.3, 0.6),
            time=record.Timing(0.1, 0.05, 0.05, 0.01, 0.2, 0.4),
            stages=[record.Stage("coarse: 400 knots, 8 control points", 400, 8, "shape", "none",
                                 "Maximum_Iterations_Exceeded", False, 3, 0.1, 0.2, 5.0, None)],
            shape=[[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]], poses=[[0, 0, 0], [1, 0, 0.1]],
            knots=[0, 25], warnings=[], settings={"name": "square"},
        )
        return dataclasses.replace(base, **changes)

    return _make


def _assert_structured_derivatives_match_ad(nlp, x: np.ndarray, p: np.ndarray) -> None:
    """jac_g, grad_f, the residual Jacobian and the Gauss-Newton Hessian of the structured
    assembly (values from the same evaluation) against CasADi's own AD of the plain
    expressions."""
    import casadi as ca

    ref = ca.Function("ref", [nlp.x, nlp.p], [
        nlp.g, ca.jacobian(nlp.g, nlp.x), nlp.f, ca.gradient(nlp.f, nlp.x),
        ca.jacobian(nlp.residuals, nlp.x)])
    g0, jg0, f0, gf0, jr0 = (np.asarray(v.full()) for v in ref(x, p))
    g1, jg1 = (np.asarray(v.full()) for v in nlp.jac_g(x, p))
    f1, gf1 = (np.asarray(v.full()) for v in nlp.grad_f(x, p))
    jr1 = np.asarray(ca.Function("J", [nlp.x, nlp.p], [nlp.residual_jacobian])(x, p).full())
    np.testing.assert_allclose(g1, g0, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(jg1, jg0, rtol=1e-9, atol=1e-9)
    assert f1.item() == pytest.approx(f0.item(), rel=1e-12, abs=1e-300)
    np.testing.assert_allclose(gf1, gf0, rtol=1e-8, atol=1e-8 * max(np.max(np.abs(gf0)), 1e-8))
    np.testing.assert_allclose(jr1, jr0, rtol=1e-9, atol=1e-9)
    if nlp.hess_lag is not None:  # Gauss-Newton: 2 J^T J of the same J
        h = np.asarray(nlp.hess_lag(x, p, 1.0, np.zeros(nlp.g.shape[0])).full())
        np.testing.assert_allclose(h, np.triu(2 * jr0.T @ jr0), rtol=1e-9, atol=1e-9)


@pytest.fixture
def check_derivatives() -> Callable[..., None]:
    """``check_derivatives(nlp, x, p)``: the NLP's structured derivatives equal CasADi AD."""
    return _assert_structured_derivatives_match_ad
