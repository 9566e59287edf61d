"""Where each quantity of the tactile NLP sits: the structure that fixes the graph, the
decision vector x (shape, poses, named global scalars) and the parameter vector p (fields
declared by the residual terms of :mod:`tactile_nlp.nlp.terms`).

``x = [shape (N x 2, column-major: all x then all y); poses (3 x T, column-major: x_t, y_t,
theta_t per knot); the global scalars of GLOBALS that are decision variables, in that
order]``. A global scalar is a decision variable in some structures and a known quantity in
others:

- c (limit-surface constant): with ``limit_surface: shape`` a function of the shape (c_scale
  x c(uniform pressure), its Jacobian reaching the shape by the chain rule: 2N dense shape
  entries in every motion row), or, with ``lift_c``, a decision variable tied to it by one
  equality constraint (the ``limit_surface`` term: the same optimum, 40 % fewer KKT
  nonzeros, but another path from the guess: off by default, see README *Speed*); with
  ``free`` a decision variable with a weak prior (the ``c_prior`` term);
- mu (probe-object friction mu_c) and probe_offset (the probe-radius offset delta: contacts
  are probe - (r + delta) n) are parameters, or decision variables with ``friction: free`` /
  ``probe_offset: free`` (each with its weak prior term).

Adding one is one ``GlobalScalar`` in GLOBALS.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from functools import cache
from typing import Any

import casadi as ca
import numpy as np

from tactile_nlp.model.mechanics import limit_surface_c

STEP_FIELDS = 6  # per raw step: contact x, y, normal x, y, probe displacement x, y


@dataclass
class Structure:
    """What fixes the NLP's graph; data and weights do not (they are parameters)."""

    n_points: int  # N, polygon control points
    n_knots: int  # T, estimated poses
    steps_per_interval: int  # raw steps integrated between two knots (padded)
    motion: str = "hard"  # hard | soft
    prediction: str = "integrated"  # integrated | single
    softmin: str = "weighted"  # weighted | logsumexp
    hessian: str = "gauss-newton"  # gauss-newton | exact
    limit_surface: str = "shape"  # shape: c = c(shape) | free: c estimated (weak prior)
    friction: str = "known"  # known: mu_c a parameter | free: estimated (weak prior)
    probe_offset: str = "known"  # known: the offset a parameter (0) | free: estimated
    lift_c: bool = False  # c a decision variable even when it is c(shape) (a constraint)
    robust: str = "none"  # none | huber | soft_l1 (on the terms that declare robust=True)
    hard_linear: bool = True  # hard mode: constrain the linear motion (alpha_K > 0)
    hard_angular: bool = True  # hard mode: constrain the rotation (alpha_L > 0)
    motion_intervals: tuple[int, ...] | None = None  # intervals with a motion term (None: all)
    cut_intervals: tuple[int, ...] = ()  # intervals across a gap: a weak prior, no motion term
    threads: int = 1  # CasADi thread map of the per-knot / per-interval functions (1: serial)
    optional_terms: tuple[str, ...] = ()  # the optional terms (terms.Term.optional) included
    frame_fixed: bool = False  # a known shape and a held first pose: no gauge constraint
    # contacts from the probe (``estimation.contacts: probe``): the contact point and normal
    # functions of the pose (terms D_probe, cone, K_probe, L_probe instead of D, G, K, L)
    probe_contacts: bool = False
    cone_robust: str = "none"  # none | huber | cauchy: the loss on the cone term (probe contacts)

    def intervals(self) -> list[int]:
        if self.motion_intervals is None:
            return list(range(self.n_knots - 1))
        return list(self.motion_intervals)


@dataclass(frozen=True)
class ParamField:
    """A named field of p: one entry (a ``shape`` matrix, stored column-major) shared by all
    items, or one per knot / per interval (``per``), filled from the data or from a value."""

    name: str
    doc: str  # one line: meaning and unit (the exported README's table)
    per: str | None = None  # None (one entry) | "knot" (T entries) | "interval" (T-1 entries)
    shape: tuple[int, int] | Callable[[Structure], tuple[int, int]] = (1, 1)
    from_data: Callable[[Any], np.ndarray] | None = None  # TactileData -> values, entry-major
    default: float | None = None  # used when pack_p is given no value

    def entry_shape(self, structure: Structure) -> tuple[int, int]:
        return self.shape(structure) if callable(self.shape) else self.shape

    def count(self, structure: Structure) -> int:
        """Number of entries: 1, T or T-1."""
        return {None: 1, "knot": structure.n_knots, "interval": structure.n_knots - 1}[self.per]


@cache
def limit_surface_function(n_points: int) -> ca.Function:
    """SX function shape (N x 2) -> c of the polygon under uniform pressure."""
    s = ca.SX.sym("shape", n_points, 2)
    return ca.Function("limit_surface_c", [s], [limit_surface_c(s)])


@dataclass(frozen=True)
class GlobalScalar:
    """A scalar the terms can depend on (``terms.GlobalInput``): a decision variable (in x)
    when ``free(structure)``, else a function of the shape (``of_shape``: its Jacobian
    reaches the shape by the chain rule) or a parameter field."""

    name: str
    doc: str
    free: Callable[[Structure], bool]
    of_shape: Callable[[int], ca.Function] | None = None  # n_points -> SX shape -> value
    parameter: ParamField | None = None
    scale: ParamField | None = None  # a function of the shape: times this parameter

    def source(self, structure: Structure) -> str:
        """'free', 'shape' or 'parameter' in this structure."""
        if self.free(structure):
            return "free"
        return "shape" if self.of_shape is not None else "parameter"


C_SCALE = ParamField("c_scale", "c the estimator believes, relative to c(uniform pressure) of "
                     "the estimated shape: its value when known, its prior mean when estimated",
                     default=1.0)
MU_FIELD = ParamField("mu", "probe-object friction coefficient mu_c the estimator believes "
                      "(its value when known, its prior mean when estimated)")
OFFSET_FIELD = ParamField("probe_offset", "probe-radius offset (mm) the estimator believes "
                          "(its value when known, its prior mean when estimated)", default=0.0)
GLOBALS: tuple[GlobalScalar, ...] = (
    GlobalScalar("c", "limit-surface constant c (mm) of the motion model",
                 free=lambda s: s.lift_c or s.limit_surface == "free",
                 of_shape=limit_surface_function, scale=C_SCALE),
    GlobalScalar("mu", "probe-object friction coefficient mu_c of the motion model",
                 free=lambda s: s.friction == "free", parameter=MU_FIELD),
    GlobalScalar("probe_offset", "probe-radius offset delta (mm): contacts = probe - (r + "
                 "delta) n", free=lambda s: s.probe_offset == "free", parameter=OFFSET_FIELD),
)


def global_scalar(name: str) -> GlobalScalar:
    for g in GLOBALS:
        if g.name == name:
            return g
    raise KeyError(f"no global scalar {name!r} (known: {', '.join(g.name for g in GLOBALS)})")


@dataclass
class Layout:
    """Where each quantity sits in x and p."""

    n_points: int
    n_knots: int
    steps_per_interval: int
    globals: tuple[str, ...] = ()  # the free global scalars, in x after the poses
    fields: tuple[ParamField, ...] = ()  # p, in this order
    weight_keys: tuple[str, ...] = ()  # the order of the "weights" field
    n_x: int = 0
    n_p: int = 0
    p_fields: dict[str, slice] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.n_x = 2 * self.n_points + 3 * self.n_knots + len(self.globals)
        structure = Structure(self.n_points, self.n_knots, self.steps_per_interval)
        start = 0
        for f in self.fields:
            rows, cols = f.entry_shape(structure)
            size = rows * cols * f.count(structure)
            self.p_fields[f.name] = slice(start, start + size)
            start += size
        self.n_p = start

    @classmethod
    def for_structure(cls, structure: Structure, fields: tuple[ParamField, ...],
                      weight_keys: tuple[str, ...]) -> Layout:
        free = tuple(g.name for g in GLOBALS if g.free(structure))
        return cls(structure.n_points, structure.n_knots, structure.steps_per_interval, free,
                   fields, weight_keys)

    @property
    def free_c(self) -> bool:
        """c is a decision variable (free, or lifted with its constraint)."""
        return "c" in self.globals

    @property
    def shape_slice(self) -> slice:
        return slice(0, 2 * self.n_points)

    @property
    def pose_slice(self) -> slice:
        return slice(2 * self.n_points, 2 * self.n_points + 3 * self.n_knots)

    def global_index(self, name: str) -> int:
        """Index in x of a free global scalar."""
        return self.pose_slice.stop + self.globals.index(name)

    def pack_x(self, shape: np.ndarray, poses: np.ndarray, c: float | None = None,
               **values: float) -> np.ndarray:
        """x from the shape, the poses and the free globals (by name; missing ones: 0)."""
        values = {"c": c, **values}
        unknown = set(values) - set(self.globals) - {"c"}
        if unknown:
            raise ValueError(f"no free global scalar {sorted(unknown)} in this NLP")
        g = [float(values[n]) if values.get(n) is not None else 0.0 for n in self.globals]
        return np.concatenate([np.asarray(shape, float).T.ravel(),
                               np.asarray(poses, float).ravel(), g])

    def unpack_x(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, float | None]:
        """(shape, poses, c if it is a decision variable else None)."""
        x = np.asarray(x, dtype=float).ravel()
        shape = x[self.shape_slice].reshape(2, self.n_points).T.copy()
        poses = x[self.pose_slice].reshape(self.n_knots, 3).copy()
        return shape, poses, (float(x[self.global_index("c")]) if self.free_c else None)

    def global_values(self, x: np.ndarray) -> dict[str, float]:
        """The free global scalars of x by name."""
        x = np.asarray(x, dtype=float).ravel()
        return {n: float(x[self.global_index(n)]) for n in self.globals}

    def pack_p(self, data: Any, weights: Mapping[str, float], **values: Any) -> np.ndarray:
        """p from the data (fields with ``from_data``), the weights (by key) and the other
        fields' values by name (e.g. ``tau=0.3, mu=0.25``; a field with a default may be
        left out)."""
        names = {f.name for f in self.fields}
        unknown = set(values) - names
        if unknown:
            raise ValueError(f"no parameter field {sorted(unknown)} (fields: {sorted(names)})")
        missing = set(self.weight_keys) - set(weights)
        if missing:
            raise ValueError(f"weights {sorted(missing)} missing")
        p = np.zeros(self.n_p)
        for f in self.fields:
            sl = self.p_fields[f.name]
            if f.name == "weights":
                p[sl] = [float(weights[k]) for k in self.weight_keys]
            elif f.from_data is not None:
                p[sl] = np.asarray(f.from_data(data), dtype=float).ravel()
            elif f.name in values:
                p[sl] = np.asarray(values[f.name], dtype=float).ravel()
            elif f.default is not None:
                p[sl] = f.default
            else:
                raise ValueError(f"parameter field {f.name!r} ({f.doc}) needs a value")
        return p
