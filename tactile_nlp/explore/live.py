"""The policy on a robot: steered by a live online Tracker instead of the batch estimator.

A robot program streams its samples into :meth:`LiveExplorer.feed` (each goes to the
tracker's :meth:`~tactile_nlp.online.tracker.Tracker.update`, the ``track --follow`` path)
and, when the action it executes is done, asks :meth:`LiveExplorer.next_action` for the next
one. The state the policy sees is the tracker's newest published estimate (shape, pose, c)
with a shape covariance that the tracker does not give: the prior (a standard deviation of
``prior_std_mm`` on every control point coordinate) with the linearised information of
every knot's contact so far added (:mod:`tactile_nlp.explore.information`, the contacts put
in the object frame by the tracker's knot poses). Before the tracker's first estimate the
shape is a circle through the first contact about the first pose.

Units mm and rad, world frame for the samples.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from tactile_nlp.config.problem import Problem
from tactile_nlp.data.commanded import Action
from tactile_nlp.explore.information import (
    arc_fraction,
    contact_jacobian,
    outline_point,
    updated_covariance,
)
from tactile_nlp.explore.policies import MacroPolicy
from tactile_nlp.explore.state import ExploreState, Workspace
from tactile_nlp.model.geometry import to_object
from tactile_nlp.model.mechanics import limit_surface_c
from tactile_nlp.online.tracker import Sample, Tracker, TrackState


@dataclass
class LiveExplorer:
    """A policy and a live tracker: ``feed`` the samples, ask ``next_action``.

    ``first_pose`` (3,) is the object's pose when the stream starts (vision); the tracker is
    made from ``problem`` unless one is given."""

    problem: Problem
    policy: MacroPolicy
    first_pose: np.ndarray
    workspace: Workspace = field(default_factory=Workspace)
    prior_std_mm: float = 20.0
    contact_mm: float = 0.3  # contact noise the linearised information assumes, mm
    tracker: Tracker | None = None
    last: TrackState | None = None
    first_contact: np.ndarray | None = None
    samples: int = 0

    def __post_init__(self) -> None:
        self.first_pose = np.asarray(self.first_pose, dtype=float)
        if self.tracker is None:
            self.tracker = Tracker(self.problem)

    def feed(self, sample: Sample) -> TrackState:
        """One sample of the robot's stream into the tracker; its published state."""
        assert self.tracker is not None
        if sample.in_contact and self.first_contact is None:
            self.first_contact = np.asarray(sample.contact, dtype=float).copy()
        self.last = self.tracker.update(sample)
        self.samples += 1
        return self.last

    def state(self, probe: np.ndarray, touching: bool) -> ExploreState:
        """What the policy sees now: the tracker's estimate and the informed covariance."""
        assert self.tracker is not None
        N = self.problem.estimation.control_points
        last = self.last
        solved = (last is not None and last.knot >= 0 and np.all(np.isfinite(last.pose))
                  and np.all(np.isfinite(last.shape)))
        if solved:
            shape, pose, c = np.asarray(last.shape, dtype=float), last.pose, float(last.c)
        else:  # no estimate yet: a circle through the first contact about the first pose
            q = self.first_contact if self.first_contact is not None else np.asarray(probe)
            radius = max(float(np.hypot(*(q - self.first_pose[:2]))), 1.0)
            a = 2 * np.pi * (np.arange(N) + 0.5) / N
            shape = radius * np.column_stack([np.cos(a), np.sin(a)])
            pose, c = self.first_pose, float(limit_surface_c(shape))
        cov = self.prior_std_mm**2 * np.eye(2 * N)
        poses = self.tracker.knot_poses()
        contacts = np.array(self.tracker.knots.contact)
        ok = np.all(np.isfinite(poses), axis=1) if len(poses) else np.zeros(0, dtype=bool)
        if np.any(ok):
            local = np.array([to_object(q[None, :], p)[0]
                              for q, p in zip(contacts[ok], poses[ok])])
            u = np.array([arc_fraction(shape, q) for q in local])
            _, nrm, edge, lam = outline_point(shape, u)
            cov = updated_covariance(cov, contact_jacobian(N, edge, lam, nrm), self.contact_mm)
        mu = self.problem.estimator_mu_c()
        return ExploreState(shape=shape, pose=np.asarray(pose, dtype=float).copy(),
                            shape_cov=cov, physics={"c": c, "mu_c": mu},
                            probe=np.asarray(probe, dtype=float).copy(),
                            probe_radius=self.problem.estimator_probe_radius(),
                            touching=bool(touching), contact_mm=self.contact_mm,
                            workspace=self.workspace)

    def next_action(self, probe: np.ndarray, touching: bool) -> Action:
        """The policy's next action from the tracker's current estimate."""
        return self.policy.next_action(self.state(probe, touching))
