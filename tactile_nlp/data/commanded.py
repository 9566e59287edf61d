"""A simulator that takes commands: the probe's motion as a sequence of actions.

Three kinds of action, all run with the mechanics of :mod:`tactile_nlp.data.simulator`
(quasi-static pushing, :func:`tactile_nlp.model.mechanics.push_twist`, the normal at
mid-step) and logged in the same :class:`~tactile_nlp.data.contact_log.ContactLog` format,
one row per probe step:

- :class:`Approach`: travel through free space along ``via`` points, then move along
  ``direction`` towards ``target`` until the first contact (the step is cut exactly there);
  a probe that meets nothing within ``reach_mm`` past the target stops (rows without contact).
- :class:`Push`: move ``distance_mm`` along ``direction`` (position control: the probe goes
  straight, whatever the object does); while touching, the object moves by the push
  mechanics; a probe that leaves the object logs rows without contact.
- :class:`Follow`: follow the contour for ``length_mm`` (the contour simulator's own CasADi
  step, counter-clockwise or clockwise), from a contact.

A free-space move that hits the object pushes it (the probe does not stop): a transit is
honest about an estimate that was wrong.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from tactile_nlp.data.contact_log import ContactLog
from tactile_nlp.data.simulator import _run_steps, _step_inputs, contour_step
from tactile_nlp.model.geometry import closest_boundary_point, rotate, to_object, to_world
from tactile_nlp.model.mechanics import limit_surface_c, push_twist, step_normal

CONTACT_TOL_MM = 1e-6  # a probe this close to its radius from the object touches it
SHORT_FOLLOW = 100  # steps below which a follow calls the one-step Function


@dataclass(frozen=True)
class Approach:
    """Travel through ``via`` (world, mm) in free space, then move along ``direction`` from
    ``target - standoff_mm * direction`` towards ``target`` until the first contact."""

    target: tuple[float, float]
    direction: tuple[float, float]
    standoff_mm: float = 15.0
    reach_mm: float = 15.0
    via: tuple[tuple[float, float], ...] = ()
    kind: str = "approach"


@dataclass(frozen=True)
class Push:
    """Move the probe ``distance_mm`` along the unit ``direction`` (world)."""

    direction: tuple[float, float]
    distance_mm: float
    kind: str = "push"


@dataclass(frozen=True)
class Follow:
    """Follow the contour for ``length_mm`` of probe travel; ``sense`` +1 counter-clockwise,
    -1 clockwise; ``push_angle_deg`` into the object, as the contour simulator."""

    length_mm: float
    sense: int = 1
    push_angle_deg: float = 10.0
    kind: str = "follow"


Action = Approach | Push | Follow


def describe(action: Action) -> str:
    """One line for a CSV cell: the action's kind and numbers, mm."""
    if isinstance(action, Approach):
        return (f"approach ({action.target[0]:.1f} {action.target[1]:.1f}) dir "
                f"({action.direction[0]:.2f} {action.direction[1]:.2f}) via {len(action.via)}")
    if isinstance(action, Push):
        return (f"push {action.distance_mm:.1f} dir "
                f"({action.direction[0]:.2f} {action.direction[1]:.2f})")
    return f"follow {action.length_mm:.1f} sense {action.sense:+d}"


class CommandedWorld:
    """The actions' one stepping loop, for every world that takes them (this module's
    simulator, :class:`tactile_nlp.bench.engine_world.EngineWorld`): :meth:`run` dispatches
    an action, an approach and a push move the probe in straight steps of at most
    ``step_mm`` (:meth:`_move`). A world supplies the hooks: ``probe`` (world, mm),
    ``step_mm``, ``rows``, :meth:`touching`, :meth:`_step` (one probe step by a move, its
    row logged) and :meth:`_follow` (contour following, its own controller)."""

    probe: np.ndarray
    step_mm: float
    rows: list[tuple]

    def touching(self) -> bool:
        """Whether the probe touches (senses) the object now."""
        raise NotImplementedError

    def _step(self, move: np.ndarray, stop_at_contact: bool = False) -> bool:
        """One probe step by ``move`` (mm; a world may cut it at a first contact when
        ``stop_at_contact``), its row logged; returns whether it touches after the step."""
        raise NotImplementedError

    def _follow(self, a: Follow) -> None:
        raise NotImplementedError

    def run(self, action: Action) -> int:
        """Execute one action; returns the number of rows it logged."""
        before = len(self.rows)
        if isinstance(action, Approach):
            self._approach(action)
        elif isinstance(action, Push):
            self._move(self.probe + action.distance_mm * _unit(action.direction),
                       stop_at_contact=False)
        elif isinstance(action, Follow):
            self._follow(action)
        else:
            raise TypeError(f"not an action: {action!r}")
        return len(self.rows) - before

    def _approach(self, a: Approach) -> None:
        d = _unit(a.direction)
        start = np.asarray(a.target, dtype=float) - a.standoff_mm * d
        for point in [*a.via, start]:
            self._move(np.asarray(point, dtype=float), stop_at_contact=False)
        if not self.touching():
            self._move(self.probe + (a.standoff_mm + a.reach_mm) * d, stop_at_contact=True)

    def _move(self, goal: np.ndarray, stop_at_contact: bool) -> None:
        """Straight steps of at most ``step_mm`` to ``goal``; pushes whatever it touches
        (with ``stop_at_contact``: until the step that first touches)."""
        while True:
            delta = goal - self.probe
            dist = float(np.hypot(*delta))
            if dist < 1e-9:
                return
            move = delta if dist <= self.step_mm else delta / dist * self.step_mm
            was_touching = self.touching()
            hit = self._step(move, stop_at_contact)
            if stop_at_contact and hit and not was_touching:
                return


@dataclass
class CommandedSimulator(CommandedWorld):
    """The true world (a convex polygon, its pose, the probe) stepped by actions.

    ``vertices`` about the centroid, counter-clockwise, mm; the probe starts at ``probe``
    (world). Every step appends a row; :meth:`log` returns them as a ContactLog with the true
    poses."""

    vertices: np.ndarray
    probe_radius: float
    mu_c: float
    pose: np.ndarray
    probe: np.ndarray
    step_mm: float = 1.0
    c: float | None = None
    rows: list[tuple] = field(default_factory=list)  # (probe, contact|None, normal|None, pose)
    travel_mm: float = 0.0

    def __post_init__(self) -> None:
        self.vertices = np.asarray(self.vertices, dtype=float)
        self.pose = np.asarray(self.pose, dtype=float).copy()
        self.probe = np.asarray(self.probe, dtype=float).copy()
        if self.c is None:
            self.c = float(limit_surface_c(self.vertices))
        self._record()

    # -- geometry of the true world --------------------------------------------------------
    def contact(self, probe: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, float]:
        """World contact point, outward normal and the probe centre's distance to the object."""
        p = self.probe if probe is None else probe
        q, n, d = closest_boundary_point(to_object(p[None, :], self.pose)[0], self.vertices)
        return to_world(q[None, :], self.pose)[0], np.array(rotate(n[0], n[1], self.pose[2])), d

    def touching(self) -> bool:
        """Whether the probe touches the object now."""
        return self.contact()[2] <= self.probe_radius + CONTACT_TOL_MM

    def _record(self) -> None:
        q, n, d = self.contact()
        touch = d <= self.probe_radius + CONTACT_TOL_MM
        self.rows.append((self.probe.copy(), q if touch else None, n if touch else None,
                          self.pose.copy()))

    def log(self) -> ContactLog:
        """Every row so far (rows without contact have NaN contact and normal)."""
        return log_of_rows(self.rows)

    # -- the hooks of the stepping loop ----------------------------------------------------
    def _step(self, vp: np.ndarray, stop_at_contact: bool = False) -> bool:
        """One probe step by ``vp`` (cut at a first contact when ``stop_at_contact``), its
        row logged; returns whether it touches after the step."""
        hit = self._push_step(vp, stop_at_contact)
        self._record()
        return hit

    def _push_step(self, vp: np.ndarray, stop_at_contact: bool) -> bool:
        """The step's mechanics (quasi-static push, the normal at mid-step)."""
        q, n, d = self.contact()
        r = self.probe_radius
        if d > r + CONTACT_TOL_MM:  # free space: cut the step at the first contact
            s = self._first_contact(vp)
            self.probe = self.probe + s * vp
            self.travel_mm += s * float(np.hypot(*vp))
            if s >= 1.0 or stop_at_contact:
                return self.touching()
            vp = (1.0 - s) * vp
            q, n, d = self.contact()
        self.travel_mm += float(np.hypot(*vp))
        n_mid = n
        for _ in range(4):  # the normal at mid-step (fixed point on the next normal)
            tw = push_twist(q[0] - self.pose[0], q[1] - self.pose[1], n_mid[0], n_mid[1],
                            vp[0], vp[1], self.c, self.mu_c).twist
            pose = self.pose + np.array([tw.vx, tw.vy, tw.omega], dtype=float)
            p_obj = to_object((self.probe + vp)[None, :], pose)[0]
            _, n1, _ = closest_boundary_point(p_obj, self.vertices)
            n_mid = step_normal(n, np.array(rotate(n1[0], n1[1], pose[2])))
        self.pose, self.probe = pose, self.probe + vp
        qn, nn, dn = self.contact()
        if dn < r:  # compliant contact: never inside the object
            self.probe = qn + r * nn
        return dn <= r + CONTACT_TOL_MM

    def _first_contact(self, vp: np.ndarray) -> float:
        """Fraction s in (0, 1] of the step ``vp`` at which the probe first touches (1: not)."""
        r = self.probe_radius

        def gap(s: float) -> float:
            p = to_object((self.probe + s * vp)[None, :], self.pose)[0]
            return closest_boundary_point(p, self.vertices)[2] - r

        if gap(1.0) > 0:  # a convex object and a step shorter than the probe: no tunnel
            return 1.0
        lo, hi = 0.0, 1.0
        for _ in range(50):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if gap(mid) > 0 else (lo, mid)
        return hi

    def _follow(self, a: Follow) -> None:
        if not self.touching():
            raise ValueError("follow: the probe is not in contact")
        n_steps = max(1, int(round(a.length_mm / self.step_mm)))
        q, n, _ = self.contact()
        tangent = np.array([-n[1], n[0]]) * (1 if a.sense >= 0 else -1)
        state0 = np.concatenate([self.pose, self.probe, q, n, 1e-3 * tangent])
        inputs = _step_inputs(n_steps, self.step_mm, a.push_angle_deg, (0, 0, 80.0), 0.0,
                              np.random.default_rng(0), None)
        param = np.array([self.probe_radius, self.c, self.mu_c])
        if n_steps >= SHORT_FOLLOW:
            states, _ = _run_steps(state0, inputs, self.vertices, param, 6)
        else:  # a short follow: step by step (a call runs a whole chunk of steps)
            step, states, state = contour_step(len(self.vertices), 6), [], state0
            for row in inputs:
                state = np.asarray(step(state, row, self.vertices, param)[0]).ravel()
                states.append(state)
        for s in states:
            self.travel_mm += float(np.hypot(*(s[3:5] - self.probe)))
            self.pose, self.probe = s[0:3].copy(), s[3:5].copy()
            self._record()


def _unit(v: tuple[float, float] | np.ndarray) -> np.ndarray:
    a = np.asarray(v, dtype=float)
    norm = float(np.hypot(*a))
    if norm <= 0:
        raise ValueError("a direction must not be zero")
    return a / norm


def log_of_rows(rows: list) -> ContactLog:
    """A commanded world's rows (probe, contact or None, normal or None, true pose) as a
    contact log, one row a step: rows without contact have NaN contact and normal."""
    nan = np.full(2, np.nan)
    return ContactLog(
        t=np.arange(len(rows), dtype=float),
        probe=np.array([r[0] for r in rows]),
        contact=np.array([nan if r[1] is None else r[1] for r in rows]),
        normal=np.array([nan if r[2] is None else r[2] for r in rows]),
        true_pose=np.array([r[3] for r in rows]),
        in_contact=np.array([r[1] is not None for r in rows]),
    )
