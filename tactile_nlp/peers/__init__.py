"""Peer solvers: other optimisers on the same problem as IPOPT, for the benchmarks.

A peer takes what the pipeline takes (the problem, the contact log, the truth, and
optionally a start: an estimate whose shape and poses it starts from instead of the
problem's initial guess) and returns a :class:`PeerResult`: per solve stage, wall times,
evaluation counts, the time spent inside the problem's callbacks, G and the final cost.
Peers reuse the pipeline's NLP (residuals, structured Jacobians, start, fixed variables), so
that a comparison with IPOPT differs in the optimiser only. Today's peer: ``trf``
(scipy ``least_squares``, trust-region-reflective: the paper's MATLAB ``lsqnonlin``).
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np


@dataclass
class PeerStage:
    """One solve of a peer (a coarse stage, or the final solve)."""

    n_knots: int
    n_points: int
    symbolic_s: float  # the pipeline's symbolic NLP construction (as in IPOPT's build)
    build_s: float  # symbolic_s plus the peer's own set-up of functions and structures
    solve_s: float  # the optimiser's wall time
    evaluations: int  # residual (cost) evaluations
    jacobian_evaluations: int
    callback_s: float  # wall time inside the residual and Jacobian callbacks (in solve_s)
    G_mm: float | None  # the paper's metric at the answer (None without truth)
    G_initial_mm: float | None  # G of the start
    cost: float  # the pipeline's cost at the answer (sum of squared residuals)
    constraint_violation: float  # max |g| of the pipeline's constraints at the answer
    status: str
    success: bool
    shape: np.ndarray  # (N, 2) control points, object frame, mm
    poses: np.ndarray  # (T, 3) poses at the knots, mm and rad


@dataclass
class PeerResult:
    """A peer's whole solve: its stages, coarse first, the last the answer."""

    stages: list[PeerStage]
    wall_s: float  # from the first stage's set-up to the last stage's answer
    extra: dict[str, Any] = field(default_factory=dict)  # peer-specific figures

    @property
    def last(self) -> PeerStage:
        return self.stages[-1]

    def total(self, name: str) -> float:
        """A stage figure summed over the stages: ``build_s``, ``solve_s``, ``evaluations``,
        ``jacobian_evaluations`` or ``callback_s``."""
        return sum(getattr(s, name) for s in self.stages)


class Peer(Protocol):
    """What a peer offers: a name and a solve of the problem on a log."""

    name: str

    def solve(self, problem: Any, log: Any, truth: Any, start: Any = None) -> PeerResult:
        """Solve ``problem`` on ``log``; G against ``truth`` (None: unknown). ``start``: an
        estimate to start from (None: the problem's initial guess)."""
        ...


# name -> (module, class): loaded on demand, so that a peer's optional library (scipy,
# gtsam, pyceres) is imported only when that peer runs
PEERS: dict[str, tuple[str, str]] = {
    "trf": ("tactile_nlp.peers.trf", "TrustRegionReflective"),
}


def get_peer(name: str, **options: Any) -> Peer:
    """The peer called ``name`` (a key of :data:`PEERS`), made with ``options``."""
    if name not in PEERS:
        raise ValueError(f"unknown peer {name!r}; known: {', '.join(PEERS)}")
    module, cls = PEERS[name]
    return getattr(importlib.import_module(module), cls)(**options)
