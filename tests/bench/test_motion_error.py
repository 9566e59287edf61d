"""The motion model's error split by phase (benchmarks/real_model_error.py): a push the model
explains exactly has no error in any phase; a turn the model does not predict, and an object
coasting through a contact loss, land in the phase where they happen, by hand-computed
amounts; the phases of a trapezoidal probe speed."""

from __future__ import annotations

import numpy as np

from tactile_nlp.bench import motion_error as me
from tactile_nlp.data.contact_log import ContactLog

C, MU, HALF, R = 20.0, 0.3, 20.0, 5.0  # limit-surface c, friction, square half side, probe


def _speeds() -> np.ndarray:
    """Probe displacement per row (mm): 10 still, a 10-row ramp to 0.4, 40 steady, a 10-row
    ramp down, 10 still."""
    up = np.linspace(0.04, 0.4, 10)
    return np.concatenate([np.zeros(10), up, np.full(40, 0.4), up[::-1], np.zeros(10)])


def _push(extra_turn: float = 0.0, lost: slice | None = None) -> ContactLog:
    """A probe pushing a square through its centroid along +x (sticking, no turn: the model's
    pose change is the probe's step). ``extra_turn``: rad per steady row the reference turns
    beyond the model (about the centroid); ``lost``: rows logged without contact (the
    reference moving on with the probe there, as if it coasted)."""
    d = _speeds()
    T = len(d) + 1
    x = np.concatenate([[0.0], np.cumsum(d)])
    th = np.zeros(T)
    steady = np.zeros(T - 1)
    steady[20:60] = 1.0
    th[1:] = np.cumsum(steady * extra_turn)
    ic = np.ones(T, dtype=bool)
    if lost is not None:
        ic[lost] = False
    probe = np.column_stack([x - HALF - R, np.zeros(T)])
    contact = np.column_stack([x - HALF, np.zeros(T)])
    normal = np.tile([-1.0, 0.0], (T, 1))
    pose = np.column_stack([x, np.zeros(T), th])
    return ContactLog(t=np.arange(T, dtype=float), probe=probe, contact=contact,
                      normal=normal, true_pose=pose, in_contact=ic)


def test_phases_of_a_trapezoidal_speed():
    log = _push()
    ie = me.interval_errors(log, C, MU)
    ph = dict(zip(ie.rows.tolist(), ie.phase.tolist(), strict=True))
    assert ph[2] == "static" and ph[78] == "static"
    assert ph[14] == "start" and ph[65] == "end"
    assert all(ph[k] == "steady" for k in range(25, 56))
    assert abs(ie.steady_speed - 0.4) < 1e-9


def test_a_push_the_model_explains_has_no_error():
    log = _push()
    ie = me.interval_errors(log, C, MU)
    assert np.max(np.abs(ie.error)) < 1e-12
    pushing = np.isfinite(ie.sticking)  # the rows whose probe step pushes (60 of them)
    assert pushing.sum() == 60 and np.all(ie.sticking[pushing] == 1.0)
    assert np.allclose(ie.lever[pushing], 0.0)  # through the centroid: no moment arm
    assert np.max(np.abs(me.window_errors(log, C, MU, 10))) < 1e-12


def test_an_unpredicted_turn_is_the_steady_phase_error():
    turn = 0.002  # rad a steady row
    ie = me.interval_errors(_push(extra_turn=turn), C, MU)
    steady = ie.phase == "steady"
    # the contact stays on the centroid's line in the log, so the model predicts no turn:
    # the whole 40-row turn is the model's error, all of it in the rows where it happens
    assert np.isclose(ie.error[:, 2].sum(), 40 * turn)
    assert np.isclose(ie.error[steady, 2].sum() + ie.error[ie.phase == "start", 2].sum()
                      + ie.error[ie.phase == "end", 2].sum(), 40 * turn)
    assert np.isclose(ie.error[steady, 2].sum(), turn * np.sum(steady & (ie.rows >= 20)
                                                               & (ie.rows < 60)))


def test_coasting_through_a_loss_is_the_loss_phase_error():
    lost = slice(35, 45)  # 10 rows without contact: longer than a dropout, a loss
    ie = me.interval_errors(_push(lost=lost), C, MU)
    loss = ie.phase == "loss"
    assert loss.sum() == 11  # intervals 34..44: from the last contact to the next
    assert np.allclose(ie.predicted[loss], 0.0)  # the model holds the object still
    # the object moved with the probe: 0.4 mm a row over the loss is the model's error
    assert np.isclose(ie.error[loss, 0].sum(), 11 * 0.4)
    assert np.max(np.abs(ie.error[~loss])) < 1e-12


def test_lever_and_a_sliding_push_by_hand():
    # one step at r = (-20, 5) from the centroid, normal (-1, 0), the probe along the normal:
    # the moment arm |r x n| = 5 mm; the model sticks or slides as push_twist says
    steps = np.zeros((1, 1, 6))
    steps[0, 0] = [-20.0, 5.0, -1.0, 0.0, 0.4, 0.0]
    dq, stick, lever = me.predict(np.zeros((1, 3)), steps, C, MU)
    assert np.isclose(lever[0], 5.0 / C)
    # sticking (eq. 9): v = ((c^2 + rx^2) vp, rx ry vp) / (c^2 + |r|^2), omega = (r x v) / c^2
    den = C**2 + 20.0**2 + 5.0**2
    vx, vy = (C**2 + 400.0) * 0.4 / den, -20.0 * 5.0 * 0.4 / den
    assert stick[0] == 1.0
    assert np.allclose(dq[0], [vx, vy, (-20.0 * vy - 5.0 * vx) / C**2])
    # a push along the surface beyond the friction cone slides: no stick
    steps[0, 0, 4:] = [0.4, 0.4]
    _, stick, _ = me.predict(np.zeros((1, 3)), steps, C, 0.1)
    assert stick[0] == 0.0
