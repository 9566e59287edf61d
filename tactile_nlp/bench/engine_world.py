"""The commanded probe stepped by the physics engine (MuJoCo): active exploration where the
estimator's pushing model is not the world's.

:class:`EngineWorld` takes the actions of :mod:`tactile_nlp.data.commanded` (approach,
push, follow) and runs them in the engine set-up of :mod:`tactile_nlp.bench.engine_logs`
(the prism on area-weighted feet, the driven probe cylinder, elliptic friction cones, 2 mm/s
while the probe is near the object: quasi-static). The probe moves in straight control steps
of at most ``step_mm``; each step logs a row (the probe centre, the sensed surface point and
normal from the engine's contact, or none, and the true pose of the centroid frame), the
same log format as the commanded simulator. Contour following is the engine logs' own
controller on the sensed normal: ``step_mm`` along the tangent (either sense) turned
``push_angle_deg`` into the object; without contact, straight back along the last normal.
An approach stops at the first step that senses the object (the engine senses up to 1 mm).

Far from the object (its true outline further than a step plus 2 mm from the probe, a
choice of simulation speed only) a step runs a few engine steps instead of the
quasi-static 250 a millimetre: nothing there is in contact.

Needs the optional extra ``pip install -e .[physics]``. Units: mm and rad (the engine runs
in SI).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from tactile_nlp.bench.engine_logs import DT, Engine, _EngineRun
from tactile_nlp.config.problem import Problem
from tactile_nlp.data.commanded import CommandedWorld, Follow, log_of_rows
from tactile_nlp.data.contact_log import ContactLog
from tactile_nlp.model.geometry import closest_boundary_point, to_object

FAR_MM = 2.0  # beyond a step plus this from the true outline, a step is simulated fast
FAR_ENGINE_STEPS = 5


@dataclass
class EngineWorld(CommandedWorld):
    """The true world in the engine, stepped by actions (the commanded simulator's API:
    ``run``, ``log``, ``contact``, ``touching``, ``probe``, ``pose``, ``travel_mm``; the
    stepping loop is :class:`~tactile_nlp.data.commanded.CommandedWorld`'s, around this
    world's :meth:`_step` and :meth:`_follow`)."""

    vertices: np.ndarray
    probe_radius: float
    mu_s: float
    mu_c: float
    start_pose: np.ndarray
    start_probe: np.ndarray
    step_mm: float = 1.0
    engine: Engine = field(default_factory=Engine)
    rows: list[tuple] = field(default_factory=list)
    travel_mm: float = 0.0

    def __post_init__(self) -> None:
        self.vertices = np.asarray(self.vertices, dtype=float)
        self._run = _EngineRun(self.vertices, self.probe_radius, self.mu_s, self.mu_c,
                               self.engine)
        q = np.asarray(self.start_pose, dtype=float)
        d = self._run.d
        d.qpos[self._run.qx], d.qpos[self._run.qy] = q[0] / 1000.0, q[1] / 1000.0
        d.qpos[self._run.qyaw] = q[2]
        self.probe = np.asarray(self.start_probe, dtype=float).copy()
        self._run.settle(self.probe / 1000.0)
        self._n_last = np.zeros(2)
        self._record()

    @property
    def pose(self) -> np.ndarray:
        """The object's true pose now (centroid frame), mm and rad."""
        return self._run.pose_mm()

    # -- sensing ---------------------------------------------------------------------------
    def _sense(self) -> tuple[np.ndarray | None, float]:
        self._run.place_probe(self.probe / 1000.0, np.zeros(2))
        n, gap = self._run.sense()
        if n is not None:
            self._n_last = n
        return n, gap

    def contact(self) -> tuple[np.ndarray, np.ndarray, float]:
        """The sensed surface point and normal (world) and the probe centre's distance to
        the object (mm); without a sensed contact, the true outline's nearest point."""
        n, gap = self._sense()
        if n is not None:
            return self.probe - (self.probe_radius + gap) * n, n, self.probe_radius + gap
        return self._true_nearest()

    def _true_nearest(self) -> tuple[np.ndarray, np.ndarray, float]:
        pose = self.pose
        q, n, d = closest_boundary_point(to_object(self.probe[None, :], pose)[0], self.vertices)
        c, s = np.cos(pose[2]), np.sin(pose[2])
        qw = pose[:2] + np.array([c * q[0] - s * q[1], s * q[0] + c * q[1]])
        return qw, np.array([c * n[0] - s * n[1], s * n[0] + c * n[1]]), float(d)

    def touching(self) -> bool:
        """Whether the probe senses the object now."""
        return self._sense()[0] is not None

    def _record(self) -> bool:
        n, gap = self._sense()
        q = None if n is None else self.probe - (self.probe_radius + gap) * n
        self.rows.append((self.probe.copy(), q, n, self.pose.copy()))
        return n is not None

    def log(self) -> ContactLog:
        """Every row so far (rows without contact have NaN contact and normal)."""
        return log_of_rows(self.rows)

    # -- the hooks of the stepping loop ----------------------------------------------------
    def _step(self, move: np.ndarray, stop_at_contact: bool = False) -> bool:
        """One control step by ``move`` (mm): the engine drives the probe there (slowly
        near the object), a row is logged; returns whether it senses the object after (an
        approach stops at the first step that senses it: the step is not cut)."""
        dist = float(np.hypot(*move))
        far = self._true_nearest()[2] - self.probe_radius > dist + FAR_MM
        sub = FAR_ENGINE_STEPS if far else max(1, int(round(
            dist / self.engine.speed_mm_s / DT)))
        p0 = self.probe / 1000.0
        mv = move / 1000.0
        self._run.drive(p0, mv, mv / (sub * DT), 0, sub, sub)
        self.probe = self.probe + move
        self.travel_mm += dist
        return self._record()

    def _follow(self, a: Follow) -> None:
        if not self.touching():
            raise ValueError("follow: the probe is not in contact")
        beta = np.deg2rad(a.push_angle_deg)
        sense = 1.0 if a.sense >= 0 else -1.0
        for _ in range(max(1, int(round(a.length_mm / self.step_mm)))):
            n, _ = self._sense()
            if n is not None:
                tangent = sense * np.array([-n[1], n[0]])
                move = self.step_mm * (np.cos(beta) * tangent - np.sin(beta) * n)
            else:
                move = -self.step_mm * self._n_last
            self._step(move)


def engine_world(problem: Problem, step_mm: float, engine: Engine | None = None) -> EngineWorld:
    """The engine world of a simulated problem: its object, first pose and the probe just
    outside the start corner's boundary point (as the engine logs start)."""
    sim = problem.data.simulate
    if sim is None:
        raise ValueError(f"{problem.source}: the engine world needs data.simulate")
    v = problem.object.vertices()
    pose = np.asarray(sim.initial_pose, dtype=float)
    start = sim.start_point(v)
    u = start / np.hypot(*start)
    local = start + u * (problem.probe.radius + 0.5)
    c, s = np.cos(pose[2]), np.sin(pose[2])
    probe = pose[:2] + np.array([c * local[0] - s * local[1], s * local[0] + c * local[1]])
    return EngineWorld(v, problem.probe.radius, problem.friction.mu_s, problem.friction.mu_c,
                       pose, probe, step_mm=step_mm, engine=engine or Engine())

