"""What a policy sees: the current estimate, its posterior, the log so far, the workspace."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from tactile_nlp.data.contact_log import ContactLog
from tactile_nlp.model.geometry import to_world


@dataclass(frozen=True)
class Workspace:
    """The box the object must stay inside (world, mm) and the probe's safety margin."""

    lo: tuple[float, float] = (-150.0, -150.0)
    hi: tuple[float, float] = (150.0, 150.0)
    margin_mm: float = 5.0  # the probe keeps this clearance in transit, beyond its radius

    def contains(self, points: np.ndarray) -> bool:
        """Whether every world point (m, 2) is inside the box."""
        p = np.asarray(points, dtype=float)
        return bool(np.all(p >= np.asarray(self.lo)) and np.all(p <= np.asarray(self.hi)))


@dataclass
class ExploreState:
    """The estimate a policy steers by, and the log so far.

    ``shape`` (N, 2) object frame, mm (counter-clockwise about the centroid); ``pose`` (3,)
    the object's current pose (the last knot's: without contact since, it held still);
    ``shape_cov`` (2N, 2N) the posterior covariance of (x_0..x_N-1, y_0..y_N-1) (a broad prior
    before the first estimate); ``physics``: c (mm) and mu_c of the estimate; ``contact_mm``
    the contact noise the posterior found (mm); ``probe`` the probe's world position now;
    ``band_std_mm`` the reported band (the configured posterior's RMS normal standard
    deviation) when ``shape_cov`` is another (the information form the policy steers by);
    ``held``: the last update did not converge, and this is an earlier state (or the prior)
    held, with the new contacts' linearised information added: its outline and pose are
    stale (the object has moved under the pushes since), so a policy does not reverse on it;
    ``prior``: no estimate has converged yet, the outline is the prior circle."""

    shape: np.ndarray
    pose: np.ndarray
    shape_cov: np.ndarray
    physics: dict[str, float]
    probe: np.ndarray
    probe_radius: float
    log: ContactLog | None = None
    touching: bool = False
    contact_mm: float = 0.3
    workspace: Workspace = field(default_factory=Workspace)
    travel_mm: float = 0.0
    band_std_mm: float | None = None  # the reported band, when not the steering covariance's
    held: bool = False  # an earlier state held: the last update did not converge
    prior: bool = False  # the prior circle (no estimate has converged yet)

    @property
    def n_points(self) -> int:
        """N, the control points."""
        return len(self.shape)

    def world_shape(self) -> np.ndarray:
        """The estimated outline placed at the current pose, world (N, 2)."""
        return to_world(np.asarray(self.shape, dtype=float), np.asarray(self.pose, dtype=float))

    def band_mm(self) -> float:
        """The shape band reported: ``band_std_mm`` if set, else :meth:`shape_std_mm`."""
        return self.shape_std_mm() if self.band_std_mm is None else float(self.band_std_mm)

    def shape_std_mm(self) -> float:
        """RMS normal standard deviation of the control points (mm), from ``shape_cov``."""
        N = self.n_points
        chord = np.roll(self.shape, -1, axis=0) - np.roll(self.shape, 1, axis=0)
        n = np.column_stack([chord[:, 1], -chord[:, 0]])
        n /= np.linalg.norm(n, axis=1, keepdims=True)
        i = np.arange(N)
        C = self.shape_cov
        var = (n[:, 0] ** 2 * C[i, i] + 2 * n[:, 0] * n[:, 1] * C[i, N + i]
               + n[:, 1] ** 2 * C[N + i, N + i])
        return float(np.sqrt(np.mean(np.maximum(var, 0.0))))
