"""Policies that choose the probe's next action from the current estimate.

Every policy plans a short *macro* (a transit through free space round the estimated object,
an approach to a point of its outline, a stretch of contour following) and hands its actions
out one at a time (:meth:`Policy.next_action`). Before a macro is accepted it is predicted on
the current estimate with the commanded simulator (:mod:`tactile_nlp.data.commanded`, the
estimated shape, pose and physics): the safety rule rejects a macro whose predicted object
leaves the workspace box or whose transit comes closer to the estimated object than the probe
radius (the probe never moves through the estimated object; the transit is planned with
the workspace's margin on top).

- ``contour``: follow the contour counter-clockwise (the classic exploration).
- ``random``: a random outline point, approached from a random direction within 30 degrees of
  its normal, then followed in a random sense (seeded).
- ``info``: among candidate macros (follow on from here, either sense; approach each of K
  outline points and follow either sense), the largest expected log-det reduction of the
  shape posterior per mm of probe travel (:mod:`tactile_nlp.explore.information`).
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from tactile_nlp.data.commanded import Action, Approach, CommandedSimulator, Follow
from tactile_nlp.explore.information import (
    arc_fraction,
    contact_jacobian,
    logdet_gains,
    outline_point,
)
from tactile_nlp.explore.state import ExploreState
from tactile_nlp.model.geometry import (
    convex_hull,
    point_polygon_distance,
    points_in_polygon,
    polygon_centroid,
    to_object,
    to_world,
)

Macro = tuple[Action, ...]


class NoSafeAction(RuntimeError):
    """No candidate passes the safety rule."""


class Policy(Protocol):
    """Chooses the probe's next action from the state (estimate, posterior, log)."""

    name: str

    def next_action(self, state: ExploreState) -> Action:
        """The next action to execute."""
        ...


PREDICT_STEPS = 20  # the safety prediction steps a follow in at most this many steps


@dataclass
class MacroPolicy:
    """Shared machinery: a queue of planned actions, the transit and the safety rule."""

    follow_mm: float = 40.0  # contour following per macro, mm
    standoff_mm: float = 10.0  # approach starts this far out along the normal
    predict_step_mm: float = 2.0  # step of the safety prediction, mm
    # senses of contour following the policy may choose (+1 counter-clockwise, -1 clockwise)
    senses: tuple[int, ...] = (1, -1)
    name: str = "macro"
    queue: list[Action] = field(default_factory=list)
    rejected: int = 0  # macros the safety rule turned down

    def next_action(self, state: ExploreState) -> Action:
        """The next queued action; plans a new macro when the queue is empty, or when a
        follow is next but the approach before it missed (the estimate was wrong)."""
        if self.queue and isinstance(self.queue[0], Follow) and not state.touching:
            self.queue.clear()
        if not self.queue:
            self.queue = list(self.plan(state))
        return self.queue.pop(0)

    def plan(self, state: ExploreState) -> Macro:  # pragma: no cover - overridden
        raise NotImplementedError

    def approach_geometry(self, state: ExploreState, u: float, turn_rad: float = 0.0
                          ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(target, direction, start) of an approach to the outline point at arc fraction
        ``u`` along its inward normal turned by ``turn_rad`` (world, mm)."""
        pts, nrm, _, _ = outline_point(state.shape, np.array([u]))
        th = state.pose[2]
        c, s = math.cos(th), math.sin(th)
        R = np.array([[c, -s], [s, c]])
        target = to_world(pts, state.pose)[0]
        n = R @ nrm[0]
        ct, st = math.cos(turn_rad), math.sin(turn_rad)
        d = -np.array([ct * n[0] - st * n[1], st * n[0] + ct * n[1]])
        return target, d, target - (state.probe_radius + self.standoff_mm) * d

    def approach_macro(self, state: ExploreState, u: float, sense: int,
                       turn_rad: float = 0.0, follow_mm: float | None = None) -> Macro:
        """Approach the outline point at arc fraction ``u`` along its inward normal (turned by
        ``turn_rad``) after a safe transit, then follow ``follow_mm`` (default: the policy's)
        in ``sense``."""
        target, d, start = self.approach_geometry(state, u, turn_rad)
        via = transit(state, start)
        return (Approach(target=tuple(target), direction=tuple(d),
                         standoff_mm=state.probe_radius + self.standoff_mm,
                         reach_mm=self.standoff_mm + 20.0, via=tuple(map(tuple, via))),
                Follow(self.follow_mm if follow_mm is None else follow_mm, sense))

    def is_safe(self, state: ExploreState, macro: Macro) -> bool:
        """The safety rule on the macro's prediction on the current estimate."""
        clearance = state.probe_radius - 1e-6  # the transit leaves from a contact
        for a in macro:
            if isinstance(a, Approach) and a.via:
                path = np.vstack([state.probe, np.asarray(a.via)])
                if path_clearance(state, path[:2]) < clearance and not radial(state, path):
                    return False  # the first leg may leave an estimate the probe is in
                if len(path) > 2 and path_clearance(state, path[1:]) < clearance:
                    return False
        longest = max([a.length_mm for a in macro if isinstance(a, Follow)], default=0.0)
        # at most PREDICT_STEPS steps a follow: the prediction is on an estimate anyway
        sim = predictor(state, max(self.predict_step_mm, longest / PREDICT_STEPS))
        hull = sim.vertices
        for a in macro:
            if isinstance(a, Approach):  # the transit was checked: jump to its end
                sim.probe = np.asarray(a.target) - a.standoff_mm * np.asarray(a.direction)
                sim.run(Approach(a.target, a.direction, a.standoff_mm, a.reach_mm))
            elif isinstance(a, Follow) and not sim.touching():
                return True  # the approach misses the estimate: nothing is pushed
            else:
                sim.run(a)
        poses = np.array([r[3] for r in sim.rows])
        for q in poses[:: max(1, len(poses) // 20)].tolist() + [poses[-1].tolist()]:
            if not state.workspace.contains(to_world(hull, np.asarray(q))):
                return False
        return True

    def first_safe(self, state: ExploreState, macros: Sequence[Macro]) -> Macro:
        """The first macro of ``macros`` that passes the safety rule."""
        for m in macros:
            if self.is_safe(state, m):
                return m
            self.rejected += 1
        raise NoSafeAction(f"{self.name}: none of {len(macros)} candidate actions is safe")


@dataclass
class ContourPolicy(MacroPolicy):
    """Follow the contour counter-clockwise; re-approach the estimate if contact is lost."""

    name: str = "contour"

    def plan(self, state: ExploreState) -> Macro:
        """Follow on if touching, else approach the nearest outline point."""
        if state.touching:
            return self.first_safe(state, [(Follow(self.follow_mm * f, 1),)
                                           for f in (1.0, 0.5, 0.25)])
        local = to_object(state.probe[None, :], state.pose)[0]
        return self.first_safe(state, [self.approach_macro(state, arc_fraction(
            state.shape, local), 1)])


@dataclass
class RandomPolicy(MacroPolicy):
    """Random outline points and approach directions, then a follow in a random sense."""

    seed: int = 0
    name: str = "random"
    rng: np.random.Generator | None = None

    def plan(self, state: ExploreState) -> Macro:
        """Up to 20 random draws, the first safe one."""
        if self.rng is None:
            self.rng = np.random.default_rng(self.seed)
        draws = [self.approach_macro(state, float(self.rng.random()),
                                     int(self.rng.choice(self.senses)),
                                     float(self.rng.uniform(-1, 1)) * math.radians(30))
                 for _ in range(20)]
        return self.first_safe(state, draws)


@dataclass
class InfoPolicy(MacroPolicy):
    """The candidate with the largest expected log-det gain per mm of probe travel."""

    n_targets: int = 12  # outline points the candidates approach
    knot_mm: float = 5.0  # probe travel between the estimator's knots (one contact each)
    # follow lengths of the candidates, in follow_mm: a follow of one follow_mm often stays
    # on an edge already known (the polygon's information saturates there), while following
    # on a few is the cheapest way to the next unknown one
    lengths: tuple[float, ...] = (1.0, 2.0, 4.0)
    # the contact noise (mm) the prediction assumes is the posterior's, at least this: on
    # noise-free data the residuals (0.02 mm on the square) are the model's error, not a
    # sensor's; 0 predicts with the posterior's own noise (the check against its re-solve)
    contact_floor_mm: float = 0.1
    receding: bool = True  # execute only follow_mm of a chosen follow (:meth:`executed`)
    name: str = "info"
    last_scores: list[tuple[float, Macro]] = field(default_factory=list)
    last_follow: Follow | None = None  # the action just handed out, if a follow

    def next_action(self, state: ExploreState) -> Action:
        """As :meth:`MacroPolicy.next_action`, the planned macro cut to what is executed
        before the next decision (:meth:`executed`); remembers a follow handed out, so that a
        follow back the other way is scored as what it is (see :meth:`ranked`)."""
        if self.queue and isinstance(self.queue[0], Follow) and not state.touching:
            self.queue.clear()
        if not self.queue:
            self.queue = list(self.executed(self.plan(state)))
        a = self.queue.pop(0)
        self.last_follow = a if isinstance(a, Follow) else None
        return a

    def executed(self, macro: Macro) -> Macro:
        """The part of a chosen macro run before the next decision: with ``receding``, its
        follow is cut to ``follow_mm`` (after the stretch a follow back re-travels): the
        longer follows are a lookahead that scores the way on to an unknown side, and
        deciding again after each ``follow_mm`` steers by an estimate updated as often as
        contour following's (receding horizon)."""
        f = macro[-1]
        if not self.receding or not isinstance(f, Follow):
            return macro
        back = self.last_follow
        again = (back.length_mm if len(macro) == 1 and back is not None
                 and back.sense == -f.sense else 0.0)
        return (*macro[:-1], Follow(min(f.length_mm, again + self.follow_mm), f.sense))

    def candidates(self, state: ExploreState) -> list[tuple[float, Macro]]:
        """(score, macro) of every candidate, best first; score = gain / travel (1/mm)."""
        return list(self.ranked(state, lazy=False))

    def ranked(self, state: ExploreState, lazy: bool = True) -> Iterator[tuple[float, Macro]]:
        """The candidates best first, (score, macro); score = gain / travel (1/mm).

        Lazily (best-first search): an approach's gain does not depend on its transit, and its
        travel is at least the straight distance to its start plus the approach and the
        follow, so its score has an upper bound without planning the transit; a transit is
        planned only when that bound could still beat the best candidate scored so far. The
        order is the same as scoring every candidate (``lazy=False``).

        Right after a follow, following back the other way first re-travels that stretch:
        its gain is that of the contacts beyond, its travel both (on a wrong minimum's band
        the policy went back and forth over the same 25 mm of the hexagon)."""
        heap: list[tuple[float, int, bool, Any]] = []  # (-score or -bound, tie, exact, item)
        lengths = [f * self.follow_mm for f in self.lengths]
        starts = [(u, sense, L) for u in (np.arange(self.n_targets) + 0.5) / self.n_targets
                  for sense in self.senses for L in lengths]
        gains = np.concatenate([self.follow_gains(
            state, [u for u, _, L_ in starts if L_ == L], [s_ for _, s_, L_ in starts if L_ == L],
            with_first=True, length_mm=L) for L in lengths]) if starts else np.zeros(0)
        starts = [x for L in lengths for x in starts if x[2] == L]  # the order of ``gains``
        if state.touching:
            local = to_object(state.log.contact[-1:], state.pose)[0] if state.log is not None \
                else to_object(state.probe[None, :], state.pose)[0]
            u0 = arc_fraction(state.shape, local)
            perim = float(np.sum(np.hypot(*(np.roll(state.shape, -1, 0) - state.shape).T)))
            back = self.last_follow  # a follow back over it first re-travels what it saw
            for L in lengths:
                for sense in self.follow_senses(state):
                    again = back.length_mm if back is not None and back.sense == -sense else 0.0
                    gain = self.follow_gains(state, [u0 + sense * again / perim], [sense],
                                             with_first=again > 0, length_mm=L)[0]
                    heap.append((_key(float(gain) / (again + L)), len(heap), True,
                                 (Follow(again + L, sense),)))
        reach: dict[float, float] = {}
        for (u, sense, L), gain in zip(starts, gains):
            if u not in reach:  # travel >= the straight way to the start, approach, follow
                start = self.approach_geometry(state, u)[2]
                reach[u] = float(np.hypot(*(start - state.probe))) + self.standoff_mm
            if lazy:
                heap.append((_key(float(gain) / max(reach[u] + L, 1.0)), len(heap), False,
                             (float(gain), u, sense, L)))
            else:
                m = self.approach_macro(state, u, sense, follow_mm=L)
                heap.append((_key(float(gain) / max(macro_travel(state, m), 1.0)), len(heap),
                             True, m))
        heapq.heapify(heap)
        while heap:
            key, tie, exact, item = heapq.heappop(heap)
            if exact:
                yield -key, item
                continue
            gain, u, sense, L = item
            m = self.approach_macro(state, u, sense, follow_mm=L)
            heapq.heappush(heap, (_key(gain / max(macro_travel(state, m), 1.0)), tie, True, m))

    def follow_senses(self, state: ExploreState) -> list[int]:
        """The senses a follow on from here may take, in the order ties are broken: the last
        follow's sense first, else counter-clockwise. On a held state (the last update did
        not converge) only the last follow's sense: a reversal re-travels the last stretch,
        and the held outline and pose cannot justify it (the object moved under the pushes
        since; on the hexagon, steering by one, info went 50 mm back, 75 on, 100 back). On the
        prior circle (no estimate yet) only the first of them: the two senses' scores differ
        there only by where the circle's control points happen to sit about the first contact
        (on the triangle and the ellipse that chose clockwise, whose log the estimator solved
        less well than its mirror image)."""
        last = self.last_follow.sense if self.last_follow is not None else None
        senses = sorted(self.senses, key=lambda s_: s_ != last)
        if state.held and last in senses:
            return [last]
        if state.prior:  # a circle: the senses differ only by where its points sit
            return senses[:1]
        return senses

    def follow_gain(self, state: ExploreState, u0: float, sense: int,
                    with_first: bool, length_mm: float | None = None) -> float:
        """Expected log-det gain of the contacts of a follow of ``length_mm`` (default
        ``follow_mm``) from arc fraction ``u0``: one contact a knot (every ``knot_mm``), on
        the estimated outline."""
        return float(self.follow_gains(state, [u0], [sense], with_first, length_mm)[0])

    def follow_gains(self, state: ExploreState, u0: Sequence[float], senses: Sequence[int],
                     with_first: bool, length_mm: float | None = None) -> np.ndarray:
        """:meth:`follow_gain` of several follows at once (one stacked log-det)."""
        perim = float(np.sum(np.hypot(*(np.roll(state.shape, -1, 0) - state.shape).T)))
        length = self.follow_mm if length_mm is None else float(length_mm)
        k = np.arange(0 if with_first else 1, int(length // self.knot_mm) + 1)
        u = (np.asarray(u0, dtype=float)[:, None]
             + np.asarray(senses, dtype=float)[:, None] * k[None, :] * self.knot_mm / perim)
        _, nrm, edge, lam = outline_point(state.shape, u.ravel())
        J = contact_jacobian(state.n_points, edge, lam, nrm).reshape(len(u), len(k), -1)
        return logdet_gains(state.shape_cov, J, max(state.contact_mm, self.contact_floor_mm))

    def plan(self, state: ExploreState) -> Macro:
        """The best safe candidate (``last_scores``: those scored, best first)."""
        self.last_scores = []
        for score, m in self.ranked(state):
            self.last_scores.append((score, m))
            if self.is_safe(state, m):
                return m
            self.rejected += 1
        raise NoSafeAction(f"{self.name}: none of the candidate actions is safe")


def make_policy(name: str, seed: int = 0, follow_mm: float = 40.0,
                senses: tuple[int, ...] = (1, -1)) -> MacroPolicy:
    """A policy by name: contour | random | info; ``senses`` of following they may choose."""
    if name == "contour":
        return ContourPolicy(follow_mm=follow_mm)
    if name == "random":
        return RandomPolicy(follow_mm=follow_mm, seed=seed, senses=senses)
    if name == "info":
        return InfoPolicy(follow_mm=follow_mm, senses=senses)
    raise ValueError(f"unknown policy {name!r} (contour | random | info)")


def _key(score: float) -> float:
    """The heap key of a score: its negative to 9 significant digits, so that scores equal
    but for rounding (the two senses on a symmetric estimate, e.g. the prior circle) tie and
    the order of the candidates breaks the tie (:meth:`InfoPolicy.follow_senses`), not the
    rounding."""
    return -float(f"{score:.9g}")


# -- transit and prediction ---------------------------------------------------------------
def predictor(state: ExploreState, step_mm: float) -> CommandedSimulator:
    """A commanded simulator of the estimate: its convex hull, pose and physics."""
    hull = convex_hull(np.asarray(state.shape, dtype=float))
    cx, cy = polygon_centroid(hull)
    return CommandedSimulator(hull - [cx, cy], state.probe_radius, state.physics["mu_c"],
                              np.asarray(state.pose, dtype=float) + [cx, cy, 0.0],
                              np.asarray(state.probe, dtype=float), step_mm=step_mm,
                              c=state.physics["c"])


def transit(state: ExploreState, goal: np.ndarray) -> np.ndarray:
    """Via points (k, 2) from the probe to ``goal`` in free space: straight if it keeps the
    clearance, else out along the ray from the estimated centroid, round a circle that clears
    the estimate, and in along the goal's ray (each leg's distance to a convex object only
    grows outwards)."""
    goal = np.asarray(goal, dtype=float)
    clearance = state.probe_radius + state.workspace.margin_mm
    if path_clearance(state, np.vstack([state.probe, goal])) >= clearance:
        return goal[None, :]
    world = state.world_shape()
    centre = world.mean(axis=0)
    a0 = math.atan2(*(state.probe - centre)[::-1])
    a1 = math.atan2(*(goal - centre)[::-1])
    da = (a1 - a0 + math.pi) % (2 * math.pi) - math.pi
    n = max(2, int(abs(da) / math.radians(15)) + 2)
    # the chords of the arc keep R cos(half their angle) from the centre
    half = 0.5 * abs(da) / (n - 1)
    radius = (float(np.max(np.hypot(*(world - centre).T))) + clearance) / math.cos(half) + 0.5
    r0 = max(radius, float(np.hypot(*(state.probe - centre))))
    arc = [centre + radius * np.array([math.cos(a0 + da * t), math.sin(a0 + da * t)])
           for t in np.linspace(0, 1, n)]
    arc[0] = centre + r0 * np.array([math.cos(a0), math.sin(a0)])
    return np.vstack([*arc, goal])


def radial(state: ExploreState, path: np.ndarray) -> bool:
    """Whether the path's first leg runs straight out from the estimated centroid (the way
    out of an estimate that the probe, in contact with the true object, is inside of)."""
    centre = state.world_shape().mean(axis=0)
    a, b = path[0] - centre, path[1] - centre
    cross = abs(a[0] * b[1] - a[1] * b[0])
    return bool(cross <= 1e-6 * max(np.hypot(*a) * np.hypot(*b), 1e-12)
                and np.dot(a, b) > 0 and np.hypot(*b) >= np.hypot(*a))


def path_clearance(state: ExploreState, path: np.ndarray, step_mm: float = 1.0) -> float:
    """The smallest distance (mm) of the polyline ``path`` from the estimated object."""
    pts = [path[0][None, :]]
    for a, b in zip(path[:-1], path[1:]):
        m = max(1, int(np.ceil(np.hypot(*(b - a)) / step_mm)))
        pts.append(a + np.linspace(0, 1, m + 1)[1:, None] * (b - a))
    local = to_object(np.vstack(pts), state.pose)
    hull = convex_hull(np.asarray(state.shape, dtype=float))
    d = point_polygon_distance(local, hull)
    d[points_in_polygon(local, hull)] = 0.0
    return float(d.min())


def macro_travel(state: ExploreState, macro: Macro) -> float:
    """Probe travel (mm) of a macro: the transit, the approach to the estimate, the follow."""
    total, at = 0.0, np.asarray(state.probe, dtype=float)
    for a in macro:
        if isinstance(a, Approach):
            for p in a.via:
                total += float(np.hypot(*(np.asarray(p) - at)))
                at = np.asarray(p)
            total += a.standoff_mm - state.probe_radius
        elif isinstance(a, Follow):
            total += a.length_mm
    return total
