"""Settings of the true world: the object, the probe and friction (YAML sections
``object``, ``probe``, ``friction``)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from tactile_nlp.config.limits import (
    MAX_ANGLE_RAD,
    MAX_COORD_MM,
    MAX_MU,
    MAX_POSITION_MM,
    MAX_RADIUS_MM,
    MAX_VERTICES,
)
from tactile_nlp.config.schema import Exclusive, KeyPath, rules, setting
from tactile_nlp.model import geometry

_SQUARE: tuple[tuple[float, float], ...] = (
    (-50.0, -50.0),
    (50.0, -50.0),
    (50.0, 50.0),
    (-50.0, 50.0),
)


def polygon_centroid(v: np.ndarray) -> np.ndarray:
    """Area centroid (2,) of a simple polygon given as (n, 2) vertices."""
    return np.array(geometry.polygon_centroid(np.asarray(v, dtype=float)))


# --------------------------------------------------------------------------------------------
# object, probe, friction
# --------------------------------------------------------------------------------------------


def _within(at: KeyPath, values: tuple[float, ...], limits: tuple[float, ...],
            units: tuple[str, ...]) -> None:
    """Each |value| within its limit; the error names the entry and the limit."""
    for i, (v, lim, unit) in enumerate(zip(values, limits, units)):
        if abs(v) > lim:
            raise (at / f"[{i}]").expected(f"a number with |value| <= {lim:g} {unit}", v)


def _check_polygon(pts: tuple[tuple[float, float], ...], at: KeyPath) -> Any:
    """Each vertex once, >= 3 distinct, coordinates within MAX_COORD_MM, a simple polygon (no
    edge crossing or touching another), counter-clockwise, non-zero area."""
    n = len(pts)
    if n > MAX_VERTICES:
        raise at.expected(f"at most {MAX_VERTICES} vertices", f"{n} vertices")
    for i, p in enumerate(pts):
        _within(at / f"[{i}]", p, (MAX_COORD_MM,) * 2, ("mm",) * 2)
    for i in range(n):
        if pts[i] == pts[(i + 1) % n]:
            raise (at / f"[{(i + 1) % n}]").problem(
                f"repeats the previous vertex {list(pts[i])}; list each vertex once "
                "(do not close the polygon)"
            )
    if len(set(pts)) < 3:
        raise at.expected(">= 3 distinct vertices", [list(p) for p in pts])
    first: dict[tuple[float, float], int] = {}
    for i, p in enumerate(pts):
        if p in first:
            raise (at / f"[{i}]").problem(
                f"repeats vertex [{first[p]}] {list(p)}: the outline touches itself there; "
                "a polygon must be simple (each vertex once, no edge meeting another)"
            )
        first[p] = i
    v = np.array(pts, dtype=float)
    area = float(geometry.polygon_area(v))
    if np.linalg.matrix_rank(v - v[0], tol=1e-9 * max(1.0, float(np.abs(v).max()))) < 2:
        raise at.problem("polygon has zero area (its vertices lie on one line)")
    crossing = geometry.polygon_self_intersections(v)
    if crossing:
        i, j = crossing[0]
        raise at.problem(
            f"edge [{i}]-[{(i + 1) % n}] {list(pts[i])}-{list(pts[(i + 1) % n])} crosses or "
            f"touches edge [{j}]-[{(j + 1) % n}] {list(pts[j])}-{list(pts[(j + 1) % n])}: "
            "a polygon must be simple (a bow-tie or a self-touching outline has no inside "
            "the model can use)"
        )
    if abs(area) < 1e-9:
        raise at.problem("polygon has zero area")
    if area < 0:
        raise at.problem(
            f"vertices are clockwise (signed area {area:g} mm^2); list vertices counter-clockwise"
        )
    return pts


def _check_start(start: Any, at: KeyPath) -> Any:
    if not isinstance(start, str):
        _within(at, start, (MAX_COORD_MM,) * 2, ("mm",) * 2)
    return start


def _check_pose(pose: Any, at: KeyPath) -> Any:
    if pose is not None:
        _within(at, pose, (MAX_POSITION_MM, MAX_POSITION_MM, MAX_ANGLE_RAD), ("mm", "mm", "rad"))
    return pose


@dataclass(frozen=True)
class EllipseSpec:
    """An ellipse with semi-axes ``a`` (along x) and ``b`` (along y), discretised CCW."""

    a: float = setting(doc="semi-axis along the object x axis", unit="mm", gt=0, le=MAX_COORD_MM)
    b: float = setting(doc="semi-axis along the object y axis", unit="mm", gt=0, le=MAX_COORD_MM)
    n_vertices: int = setting(
        64, doc="vertices of the polygon that stands for it", ge=8, le=MAX_VERTICES
    )


@rules(Exclusive(("polygon", "ellipse")))
@dataclass(frozen=True)
class ObjectSpec:
    """The true object shape: exactly one of ``polygon`` / ``ellipse``.

    ``polygon`` is stored as written in the file. The object frame used everywhere else
    (poses, ``vertices()``, ``data.simulate.start`` points) has its origin at the area
    centroid: ``vertices()`` returns the polygon re-centred so that its centroid is (0, 0).
    """

    polygon: tuple[tuple[float, float], ...] | None = setting(
        _SQUARE,
        doc="counter-clockwise vertices [x, y], each once; re-centred on the area centroid",
        min_items=3,
        shape="[x, y] (mm)",
        expect=f"a list of >= 3 vertices [x, y] (at most {MAX_VERTICES}; mm, |x|, |y| <= "
        f"{MAX_COORD_MM:g}) of a simple polygon",
        check=_check_polygon,
    )
    ellipse: EllipseSpec | None = setting(None, doc="an ellipse, discretised as a polygon")
    pressure_c_scale: float = setting(
        1.0, doc="true limit-surface c = scale * c(uniform pressure); 1: uniform", gt=0, le=3
    )

    def raw_vertices(self) -> np.ndarray:
        """Vertices (n, 2) as given (polygon) or generated (ellipse), before re-centring."""
        if self.polygon is not None:
            return np.array(self.polygon, dtype=float)
        assert self.ellipse is not None
        e = self.ellipse
        ang = 2.0 * np.pi * np.arange(e.n_vertices) / e.n_vertices
        return np.column_stack([e.a * np.cos(ang), e.b * np.sin(ang)])

    def centroid(self) -> np.ndarray:
        """Area centroid (2,) of ``raw_vertices()`` in the frame the file uses, mm."""
        return polygon_centroid(self.raw_vertices())

    def vertices(self) -> np.ndarray:
        """CCW vertices (n, 2) of the object in its centroid frame, mm."""
        v = self.raw_vertices()
        return v - polygon_centroid(v)


@dataclass(frozen=True)
class ProbeSpec:
    """The probe: a disc."""

    radius: float = setting(5.0, doc="probe radius", unit="mm", gt=0, le=MAX_RADIUS_MM)


@dataclass(frozen=True)
class FrictionSpec:
    """Coulomb friction coefficients."""

    mu_s: float = setting(
        0.25, doc="object-support friction (no effect on quasi-static motion)", ge=0, le=MAX_MU
    )
    mu_c: float = setting(0.25, doc="probe-object friction", ge=0, le=MAX_MU)
