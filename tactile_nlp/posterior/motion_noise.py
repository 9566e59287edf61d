"""The noise of the hard motion model (:mod:`tactile_nlp.posterior.uncertainty`): the pose after an
interval is the motion model integrated through the interval's raw steps from the pose
before (:func:`tactile_nlp.nlp.terms.prediction_function`); its data (each step's contact point
and mid-step normal) are as noisy as the observations, and the truth may not follow the
model (the simulator's ``data.simulate.noise.motion_pct``). Their covariance is propagated
step by step, S <- A_s S A_s^T + (what step s adds), in an SX function mapped over the
intervals like the motion terms themselves. Units: mm, rad.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass
from functools import cache

import casadi as ca
import numpy as np

from tactile_nlp.nlp.assembly import Group, group_terms
from tactile_nlp.nlp.formulation import TactileNLP
from tactile_nlp.nlp.functions import step_function
from tactile_nlp.nlp.item_blocks import ItemArguments
from tactile_nlp.nlp.layout import STEP_FIELDS
from tactile_nlp.nlp.terms import STEPS


@dataclass
class Noise:
    """Standard deviations the motion model's data and process noise are propagated with:
    contact mm, normal rad, motion a fraction of each step's twist component."""

    contact_mm: float = 0.0
    normal_rad: float = 0.0
    motion_frac: float = 0.0

    def variances(self) -> np.ndarray:
        return np.array([self.contact_mm**2, self.normal_rad**2, self.motion_frac**2])




@cache
def step_noise_function(normals: bool) -> ca.Function:
    """SX (q, c, mu, probe offset, one raw step, variances [contact^2, normal^2, motion^2])
    -> (q after
    the step, d q_next / d q, the covariance the step adds): from the step's contact point
    (var contact^2 I), its mid-step normal if ``normals`` (rotated, var normal^2 / 2: the
    bisector of two samples) and the motion itself (each twist component times
    1 + N(0, motion^2), as ``data.simulate.noise.motion_pct`` perturbs the truth).

    The contact enters the step only through the lever arm contact - (x, y), so its
    Jacobian is [I; 0] minus the pose Jacobian's first two columns: no second derivative."""
    q, c, mu, off = ca.SX.sym("q", 3), ca.SX.sym("c"), ca.SX.sym("mu"), ca.SX.sym("offset")
    st, var = ca.SX.sym("step", STEP_FIELDS), ca.SX.sym("var", 3)
    q_next, jac = step_function()(q, c, mu, off, st)
    A = jac[:, 0:3]
    G_contact = ca.vertcat(ca.SX.eye(2), ca.SX(1, 2)) - A[:, 0:2]
    twist = q_next - q
    added = var[0] * ca.mtimes(G_contact, G_contact.T) + var[2] * ca.diag(twist**2)
    if normals:
        G_normal = ca.mtimes(ca.jacobian(q_next, st[2:4]), ca.vertcat(-st[3], st[2]))
        added += 0.5 * var[1] * ca.mtimes(G_normal, G_normal.T)
    return ca.Function("step_noise", [q, c, mu, off, st, var], [q_next, A, added],
                       {"cse": True})


@cache
def motion_noise_function(steps_per_interval: int, normals: bool = False) -> ca.Function:
    """SX (q_j, q_j+1, c, mu, probe offset, raw steps, variances) -> 3 x 3 covariance of the
    motion gap
    [K; L] = q_j+1 - prediction(q_j): the step noise of :func:`step_noise_function`
    propagated through the interval's steps, S <- A_s S A_s^T + added_s (the arguments of
    :func:`tactile_nlp.nlp.terms.motion_gap_function`, plus the variances)."""
    q, q_next, c, mu = ca.SX.sym("q", 3), ca.SX.sym("q_next", 3), ca.SX.sym("c"), ca.SX.sym("mu")
    off = ca.SX.sym("offset")
    data = ca.SX.sym("steps", STEP_FIELDS * steps_per_interval)
    var = ca.SX.sym("var", 3)
    f = step_noise_function(normals)
    S, qs = ca.SX(3, 3), q
    for s in range(steps_per_interval):
        qs, A, added = f(qs, c, mu, off, data[STEP_FIELDS * s: STEP_FIELDS * (s + 1)], var)
        S = ca.mtimes([A, S, A.T]) + added
    return ca.Function("motion_noise", [q, q_next, c, mu, off, data, var], [ca.densify(S)])


@cache
def step_noise_parts_function(normals: bool) -> ca.Function:
    """SX (q, c, mu, probe offset, one raw step) -> (q after the step, d q_next / d q, and
    the three parts of :func:`step_noise_function`'s added covariance at unit variances:
    contact, normal (zero without ``normals``), motion)."""
    q, c, mu, off = ca.SX.sym("q", 3), ca.SX.sym("c"), ca.SX.sym("mu"), ca.SX.sym("offset")
    st = ca.SX.sym("step", STEP_FIELDS)
    q_next, jac = step_function()(q, c, mu, off, st)
    A = jac[:, 0:3]
    G_contact = ca.vertcat(ca.SX.eye(2), ca.SX(1, 2)) - A[:, 0:2]
    twist = q_next - q
    normal = ca.SX(3, 3)
    if normals:
        G_normal = ca.mtimes(ca.jacobian(q_next, st[2:4]), ca.vertcat(-st[3], st[2]))
        normal = 0.5 * ca.mtimes(G_normal, G_normal.T)
    return ca.Function("step_noise_parts", [q, c, mu, off, st],
                       [q_next, A, ca.mtimes(G_contact, G_contact.T), normal,
                        ca.diag(twist**2)], {"cse": True})


@cache
def motion_noise_parts_function(steps_per_interval: int, normals: bool = False
                                ) -> ca.Function:
    """SX (q_j, q_j+1, c, mu, probe offset, raw steps) -> 3 x 9: the covariance of the motion
    gap of :func:`motion_noise_function` at unit variances of the contact, the normal and
    the motion, side by side. The covariance is linear in the variances (the propagation
    S <- A_s S A_s^T + added_s is), so one evaluation serves any of them: sum_i var_i S_i."""
    q, q_next, c, mu = ca.SX.sym("q", 3), ca.SX.sym("q_next", 3), ca.SX.sym("c"), ca.SX.sym("mu")
    off = ca.SX.sym("offset")
    data = ca.SX.sym("steps", STEP_FIELDS * steps_per_interval)
    f = step_noise_parts_function(normals)
    S, qs = [ca.SX(3, 3)] * 3, q
    for s in range(steps_per_interval):
        qs, A, *added = f(qs, c, mu, off, data[STEP_FIELDS * s: STEP_FIELDS * (s + 1)])
        S = [ca.mtimes([A, Si, A.T]) + ai for Si, ai in zip(S, added)]
    return ca.Function("motion_noise_parts", [q, q_next, c, mu, off, data],
                       [ca.densify(ca.horzcat(*S))])


class _Evaluator:
    """The noise parts of one NLP at (x, p) (:func:`motion_noise_parts_function`), on
    numbers over the intervals in chunks (:meth:`tactile_nlp.nlp.item_blocks.ItemArguments.
    call_items`: a CasADi map over every interval would hold its patterns and buffer in
    proportion to T, some 0.1 GB at T = 100,000); the last (x, p)'s parts are kept, so
    that the covariances of several variances at one solution take one evaluation."""

    def __init__(self, nlp: TactileNLP, group: Group, normals: bool) -> None:
        self.items = ItemArguments(nlp.structure, nlp.terms)
        self.group = group
        self.fun = motion_noise_parts_function(nlp.structure.steps_per_interval, normals)
        self.res = np.zeros(0)
        self.at: tuple[np.ndarray, np.ndarray] | None = None

    def __call__(self, x: np.ndarray, p: np.ndarray, var: np.ndarray) -> np.ndarray:
        """The covariances (3 x 3n, column-major as the mapped function gives them) at the
        variances ``var`` (contact^2, normal^2, motion^2)."""
        x, p = np.asarray(x, dtype=float), np.asarray(p, dtype=float)
        if self.at is None or not (np.array_equal(self.at[0], x)
                                   and np.array_equal(self.at[1], p)):
            self.res = self.items.call_items(self.fun, self.group, x, p)[0]
            self.at = (x.copy(), p.copy())
        parts = self.res.reshape(-1, 3, 3, 3)  # item, part, column, row
        return np.tensordot(np.asarray(var, dtype=float), parts, axes=([0], [1])).ravel()


_EVALUATORS: dict[tuple[int, bool], _Evaluator] = {}


def _evaluator(nlp: TactileNLP, group: Group, normals: bool) -> _Evaluator:
    """One evaluator per built NLP and choice of normal noise (dropped with the NLP)."""
    key = (id(nlp), normals)
    if key not in _EVALUATORS:
        _EVALUATORS[key] = _Evaluator(nlp, group, normals)
        weakref.finalize(nlp, _EVALUATORS.pop, key, None)
    return _EVALUATORS[key]


def forget_solutions() -> None:
    """Drop the kept parts of every evaluator: a new posterior evaluates them anew (one
    posterior's noises share one evaluation; two posteriors do not share theirs)."""
    for ev in _EVALUATORS.values():
        ev.at = None


def _motion_group(nlp: TactileNLP) -> Group | None:
    """The group of terms that reads the raw steps (K, L), if the NLP has one."""
    for g in group_terms(nlp.structure, nlp.terms):
        if STEPS in g.first.inputs:
            return g
    return None


def motion_noise(nlp: TactileNLP, x: np.ndarray, p: np.ndarray,
                 noise: Noise) -> tuple[np.ndarray, np.ndarray]:
    """The hard motion constraints' noise: (rows (items, k) of g, their covariance
    (items, k, k)), one item per interval with a motion constraint (none: empty arrays)."""
    none = np.zeros((0, 0), dtype=int), np.zeros((0, 0, 0))
    group = _motion_group(nlp)
    if group is None or not np.any(noise.variances()) or nlp.constraint_blocks is None:
        return none
    cons = [(t, nlp.constraint_blocks[t.name]) for t, role in group.terms
            if role == "constraint" and t.name in nlp.constraint_blocks]
    if not cons:
        return none
    names = ("q", "q_next", "c", "mu", "probe_offset", "steps")
    inputs = group.first.inputs
    if tuple(inp.name for inp in inputs) != names:
        raise ValueError(f"the motion terms read {[i.name for i in inputs]}, not {names}")
    res = _evaluator(nlp, group, noise.normal_rad > 0)(x, p, noise.variances())
    n = len(group.items)
    cov = res.reshape(n, 3, 3).transpose(0, 2, 1)  # 3 x 3n, column-major: item, column, row
    f = group.function
    offset = np.cumsum([0] + [f.numel_out(o) for o in range(f.n_out())])
    rows, local = [], []
    for t, sl in cons:  # term t's rows of item i: sl.start + k i ... (item-major)
        k = f.numel_out(t.output)
        rows.append(sl.start + k * np.arange(n)[:, None] + np.arange(k)[None, :])
        local += list(range(offset[t.output], offset[t.output] + k))
    return np.hstack(rows), cov[:, local][:, :, local]
