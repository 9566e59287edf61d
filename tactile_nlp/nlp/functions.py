"""The CasADi SX functions of the residual terms: observation (softmin association), the
motion chain (one raw step, an interval's prediction and its Jacobian), spacing, centroid,
limit surface, gap, free space, convexity and size.

Pure symbolic construction (numpy + CasADi, the model layer below): :mod:`tactile_nlp.nlp.terms`
declares which term uses which function, with what inputs and weight.
"""

from __future__ import annotations

from functools import cache

import casadi as ca

from tactile_nlp.model.geometry import (
    polygon_centroid,
    rotate,
    softmin_closest_point,
    softmin_probe_contact,
)
from tactile_nlp.model.mechanics import limit_surface_c, push_twist, step_pose
from tactile_nlp.nlp.layout import STEP_FIELDS

# ``cse`` (merging repeated subexpressions: 10-20 % fewer instructions) is used on the
# per-knot and per-step functions only; the per-interval ones are chains of the per-step
# one, inlined: for 25 raw steps, 7,339 instructions built in 4.5 ms, against 8,683 in
# 27 ms for a CSE pass over the whole interval's Jacobian. The functions are cached: a
# coarse and a fine stage, the NLP and its Jacobians, the solves of a sweep share them.
SX_OPTIONS = {"cse": True}

FREE_SPACE_SAMPLES = 5  # probe samples per interval the free-space term checks (at most k)
FREE_SPACE_FIELDS = 5  # per sample: probe x, y, fraction, weight, clearance


def free_space_samples(steps_per_interval: int) -> int:
    """Probe samples per interval of the free-space term: every raw row up to
    FREE_SPACE_SAMPLES, else that many spread over the interval's rows."""
    return min(steps_per_interval, FREE_SPACE_SAMPLES)



# --- the SX functions ----------------------------------------------------------------


def robust_residual(r: ca.SX, kind: str, scale: ca.SX) -> ca.SX:
    """Residual whose square is the robust loss: 2 rho(r) (Huber / Cauchy / soft-L1), sign
    kept."""
    if kind == "none":
        return r
    a = ca.fabs(r) / scale
    if kind == "huber":  # rho = a^2/2 (a <= 1), a - 1/2 (a > 1)
        return ca.if_else(a <= 1, r, scale * ca.sign(r) * ca.sqrt(2 * a - 1))
    if kind == "cauchy":  # rho = log(1 + a^2) / 2: a row far out weighs ~ log, not a^2
        return ca.if_else(a <= 1e-8, r, scale * ca.sign(r) * ca.sqrt(ca.log1p(a**2)))
    if kind == "soft_l1":
        # rho = sqrt(1 + a^2) - 1 = a^2 / (1 + sqrt(1 + a^2)): written without the
        # cancellation, whose derivative blew up (1e142 at |r| = 1e-8) at near-exact starts
        return r * ca.sqrt(2 / (1 + ca.sqrt(1 + a**2)))
    raise ValueError(f"unknown robust loss {kind!r}")


@cache
def observation_function(n_points: int, softmin: str, robust: str = "none") -> ca.Function:
    """Per-knot SX function (pose, shape, contact and normal, temperature, scale, probe
    offset) -> (D, G).

    The observed contact, moved by the probe offset delta along the normal (contacts =
    probe - (r + delta) n), and the normal are mapped into the object frame of the pose; D
    is the softmin distance to the polygon, G the observed minus the soft-associated edge
    normal.
    """
    q = ca.SX.sym("q", 3)
    shape = ca.SX.sym("shape", n_points, 2)
    z = ca.SX.sym("z", 4)
    tau = ca.SX.sym("tau")
    scale = ca.SX.sym("scale")
    off = ca.SX.sym("offset")
    px, py = rotate(z[0] - off * z[2] - q[0], z[1] - off * z[3] - q[1], -q[2])
    nx, ny = rotate(z[2], z[3], -q[2])
    dist, snx, sny = softmin_closest_point(px, py, shape, tau, kind=softmin)
    d = robust_residual(dist, robust, scale)
    g = ca.vertcat(robust_residual(nx - snx, robust, scale),
                   robust_residual(ny - sny, robust, scale))
    return ca.Function(
        "observation", [q, shape, z, tau, scale, off], [d, g],
        ["q", "shape", "z", "tau", "scale", "offset"], ["D", "G"], SX_OPTIONS,
    )


@cache
def step_function() -> ca.Function:
    """SX function (pose, c, mu, probe offset, one raw step) -> (pose after it, its Jacobian
    with respect to [pose; c; mu; offset], 3 x 6, sparse: theta enters nothing but itself).

    The step's contact is moved by the probe offset delta along the step normal (contacts
    = probe - (r + delta) n: the lever arm of the push)."""
    q = ca.SX.sym("q", 3)
    c = ca.SX.sym("c")
    mu = ca.SX.sym("mu")
    off = ca.SX.sym("offset")
    step = ca.SX.sym("step", STEP_FIELDS)
    px, py, nx, ny, vx, vy = (step[i] for i in range(STEP_FIELDS))
    res = push_twist(px - off * nx - q[0], py - off * ny - q[1], nx, ny, vx, vy, c, mu)
    q_next = ca.vertcat(*step_pose(q[0], q[1], q[2], res.twist))
    # the [q; c] block as one Jacobian, as before mu and the offset were inputs: the same
    # expression graph, so the same rounding (hard solves without part of the motion model,
    # Table I's -K and -L rows, land elsewhere on rounding-level changes)
    jac = ca.horzcat(ca.jacobian(q_next, ca.vertcat(q, c)), ca.jacobian(q_next, mu),
                     ca.jacobian(q_next, off))
    return ca.Function("step", [q, c, mu, off, step], [q_next, jac],
                       ["q", "c", "mu", "offset", "step"], ["q_next", "jac"], SX_OPTIONS)


MOTION_GLOBALS = ("c", "mu", "probe_offset")  # the global inputs of the motion chain, in order


def _chain(steps_per_interval: int, globals_wrt: tuple[int, ...] | None) -> ca.Function:
    """The step function composed over an interval's raw steps (inlined: calling an SX
    function on SX arguments copies its expression graph), with, unless ``globals_wrt`` is
    None, the forward-propagated Jacobian d q_end / d[q; globals ``globals_wrt`` (indices
    into MOTION_GLOBALS)] = A_k (... (A_1 [I 0] + [0 b_1]) ...) + [0 b_k]."""
    q = ca.SX.sym("q", 3)
    c = ca.SX.sym("c")
    mu = ca.SX.sym("mu")
    off = ca.SX.sym("offset")
    data = ca.SX.sym("steps", STEP_FIELDS * steps_per_interval)
    step = step_function()
    q_end = q
    jac = ca.SX.eye(3)  # d q / d q_0; the global columns are kept apart
    cols = [ca.SX(3, 1) for _ in globals_wrt or ()]
    for s in range(steps_per_interval):
        q_end, js = step(q_end, c, mu, off, data[STEP_FIELDS * s : STEP_FIELDS * (s + 1)])
        if globals_wrt is not None:
            a = js[:, 0:3]
            jac = ca.mtimes(a, jac)
            cols = [ca.mtimes(a, col) + js[:, 3 + g] for col, g in zip(cols, globals_wrt)]
    names_in = ["q", "c", "mu", "offset", "steps"]
    if globals_wrt is not None:
        return ca.Function("prediction_jac", [q, c, mu, off, data],
                           [q_end, ca.densify(ca.horzcat(jac, *cols))], names_in,
                           ["q_next", "jac"])
    return ca.Function("prediction", [q, c, mu, off, data], [q_end], names_in, ["q_next"])


@cache
def prediction_function(steps_per_interval: int) -> ca.Function:
    """Per-interval SX function (pose, c, mu, offset, raw steps) -> predicted next pose.

    Integrates :func:`tactile_nlp.model.mechanics.push_twist` through every raw step, each with
    its own observed contact, normal and probe displacement, the contact lever arm taken
    from the current predicted centroid.
    """
    return _chain(steps_per_interval, None)


@cache
def prediction_jacobian(steps_per_interval: int,
                        globals_wrt: tuple[int, ...] = (0,)) -> ca.Function:
    """(q, c, mu, offset, steps) -> (q_next, d q_next / d[q; the globals ``globals_wrt``]),
    3 x (3 + len(globals_wrt)) dense; the default is the c column alone."""
    return _chain(steps_per_interval, tuple(globals_wrt))


def _motion_symbols(steps_per_interval: int) -> list[ca.SX]:
    return [ca.SX.sym("q", 3), ca.SX.sym("q_next", 3), ca.SX.sym("c"), ca.SX.sym("mu"),
            ca.SX.sym("offset"), ca.SX.sym("steps", STEP_FIELDS * steps_per_interval)]


_MOTION_NAMES = ["q", "q_next", "c", "mu", "offset", "steps"]


@cache
def motion_gap_function(steps_per_interval: int) -> ca.Function:
    """Per-interval SX function (q_j, q_j+1, c, mu, offset, raw steps) -> (K, L): the linear
    and the angular gap between q_j+1 and the prediction from q_j."""
    q, q_next, c, mu, off, steps = args = _motion_symbols(steps_per_interval)
    gap = q_next - prediction_function(steps_per_interval)(q, c, mu, off, steps)
    return ca.Function("motion_gap", args, [gap[0:2], gap[2]], _MOTION_NAMES, ["K", "L"])


@cache
def motion_gap_jacobian(steps_per_interval: int, wrt: tuple[int, ...]) -> ca.Function:
    """(q_j, q_j+1, c, mu, offset, steps) -> (K, L, d[K; L] / d[inputs ``wrt``]) from the
    forward-propagated chain: [-dpred/dq, I, -dpred/dc, -dpred/dmu, -dpred/doffset]."""
    if not set(wrt) <= {0, 1, 2, 3, 4}:
        raise NotImplementedError("the motion chain differentiates by q, q_next and the globals")
    q, q_next, c, mu, off, steps = args = _motion_symbols(steps_per_interval)
    globals_wrt = tuple(i - 2 for i in wrt if i >= 2)
    pred, jac = prediction_jacobian(steps_per_interval, globals_wrt)(q, c, mu, off, steps)
    gap = q_next - pred
    blocks = {0: -jac[:, 0:3], 1: ca.SX.eye(3)}
    for k, g in enumerate(globals_wrt):
        blocks[2 + g] = -jac[:, 3 + k]
    return ca.Function("motion_gap_jac", args,
                       [gap[0:2], gap[2], ca.horzcat(*[blocks[i] for i in wrt])])


# --- contacts from the probe (``estimation.contacts: probe``) ------------------------
# The contact point and normal are functions of the pose: the outline point closest to
# the measured probe centre p at the pose (tactile_nlp.model.geometry.softmin_probe_contact)
# and the outline's normal there. The measurement of the contact is "the probe centre
# lies at the probe radius from the outline" (no normal needed); the force direction
# measures the normal only through the friction cone.


def probe_contact_world(q: ca.SX, px: ca.SX, py: ca.SX, shape: ca.SX,
                        tau: ca.SX) -> tuple[ca.SX, ...]:
    """(signed distance of p to the outline at pose q, contact point minus the pose's
    origin (the motion model's lever arm), the outward normal there), the vectors in the
    world frame."""
    ox, oy = rotate(px - q[0], py - q[1], -q[2])
    dist, cx, cy, nx, ny = softmin_probe_contact(ox, oy, shape, tau)
    rx, ry = rotate(cx, cy, q[2])
    wx, wy = rotate(nx, ny, q[2])
    return dist, rx, ry, wx, wy


def cone_excess(nx: ca.SX, ny: ca.SX, fx: ca.SX, fy: ca.SX, mu: ca.SX) -> ca.SX:
    """The angle (rad) by which the force direction f lies outside the friction cone of
    half-angle atan(mu) around the normal n: 0 inside (sticking anywhere in the cone,
    sliding on its edge), the excess beyond it; 0 for f = 0 (no force measured)."""
    ang = ca.atan2(nx * fy - ny * fx, nx * fx + ny * fy)
    return ca.fmax(0.0, ca.fabs(ang) - ca.atan(mu))


@cache
def probe_observation_function(n_points: int, robust: str = "none",
                               cone_robust: str = "none") -> ca.Function:
    """Per-knot SX function (pose, shape, probe centre and force direction, temperature,
    robust scale, probe offset, probe radius, cone mu, cone loss scale) -> (D, cone).

    D: the softmin signed distance from the probe centre to the outline at the pose minus
    the probe's radius (r + delta); cone: :func:`cone_excess` of the force direction
    around the outline's normal at the contact, through the robust loss ``cone_robust``
    at the scale ``cone_scale`` (rad): rows far outside the cone (a force that is not the
    contact's: a second contact, a snag, a sensor transient) then pull with a bounded
    (Huber) or vanishing (Cauchy) gradient instead of dragging the pose."""
    q = ca.SX.sym("q", 3)
    shape = ca.SX.sym("shape", n_points, 2)
    z = ca.SX.sym("z", 4)
    tau, scale, off = ca.SX.sym("tau"), ca.SX.sym("scale"), ca.SX.sym("offset")
    radius, mu = ca.SX.sym("probe_r"), ca.SX.sym("cone_mu")
    cone_scale = ca.SX.sym("cone_scale")
    dist, _, _, nx, ny = probe_contact_world(q, z[0], z[1], shape, tau)
    d = robust_residual(dist - radius - off, robust, scale)
    cone = robust_residual(cone_excess(nx, ny, z[2], z[3], mu), cone_robust, cone_scale)
    return ca.Function(
        "probe_observation", [q, shape, z, tau, scale, off, radius, mu, cone_scale],
        [d, cone],
        ["q", "shape", "z", "tau", "scale", "offset", "probe_r", "cone_mu", "cone_scale"],
        ["D", "cone"], SX_OPTIONS)


@cache
def probe_step_function(n_points: int) -> ca.Function:
    """SX function (pose, c, mu, shape, temperature, one raw step: probe x, y, (unused x2),
    probe dx, dy) -> the pose after it: the push of the probe at the outline point closest
    to it at the pose, along the outline's normal there (the simulator's step)."""
    q = ca.SX.sym("q", 3)
    c, mu, tau = ca.SX.sym("c"), ca.SX.sym("mu"), ca.SX.sym("tau")
    shape = ca.SX.sym("shape", n_points, 2)
    step = ca.SX.sym("step", STEP_FIELDS)
    _, rx, ry, nx, ny = probe_contact_world(q, step[0], step[1], shape, tau)
    res = push_twist(rx, ry, nx, ny, step[4], step[5], c, mu)
    q_next = ca.vertcat(*step_pose(q[0], q[1], q[2], res.twist))
    return ca.Function("probe_step", [q, c, mu, shape, tau, step], [q_next],
                       ["q", "c", "mu", "shape", "tau", "step"], ["q_next"], SX_OPTIONS)


@cache
def probe_prediction_function(n_points: int, steps_per_interval: int) -> ca.Function:
    """Per-interval SX function (q_j, c, mu, shape, temperature, raw steps) -> the pose
    predicted at the interval's end, each step's contact and normal from the predicted
    pose before it (:func:`probe_step_function` chained, inlined)."""
    q = ca.SX.sym("q", 3)
    c, mu, tau = ca.SX.sym("c"), ca.SX.sym("mu"), ca.SX.sym("tau")
    shape = ca.SX.sym("shape", n_points, 2)
    data = ca.SX.sym("steps", STEP_FIELDS * steps_per_interval)
    step = probe_step_function(n_points)
    pred = q
    for s in range(steps_per_interval):
        pred = step(pred, c, mu, shape, tau, data[STEP_FIELDS * s : STEP_FIELDS * (s + 1)])
    return ca.Function("probe_prediction", [q, c, mu, shape, tau, data], [pred],
                       ["q", "c", "mu", "shape", "tau", "steps"], ["q_next"])


@cache
def probe_motion_gap_function(n_points: int, steps_per_interval: int) -> ca.Function:
    """Per-interval SX function (q_j, q_j+1, c, mu, shape, temperature, raw steps) -> (K,
    L): the gap between q_j+1 and :func:`probe_prediction_function` from q_j."""
    q, q_next = ca.SX.sym("q", 3), ca.SX.sym("q_next", 3)
    c, mu, tau = ca.SX.sym("c"), ca.SX.sym("mu"), ca.SX.sym("tau")
    shape = ca.SX.sym("shape", n_points, 2)
    data = ca.SX.sym("steps", STEP_FIELDS * steps_per_interval)
    pred = probe_prediction_function(n_points, steps_per_interval)(q, c, mu, shape, tau, data)
    gap = q_next - pred
    return ca.Function("probe_motion_gap", [q, q_next, c, mu, shape, tau, data],
                       [gap[0:2], gap[2]],
                       ["q", "q_next", "c", "mu", "shape", "tau", "steps"], ["K", "L"])


@cache
def scaled_probe_motion_gap_function(n_points: int, steps_per_interval: int) -> ca.Function:
    """:func:`probe_motion_gap_function` with each interval's (K, L) times a scale: the
    square root of the interval's relative motion weight (terms.MOTION_SCALE; 1 where the
    probe's speed is steady), so an interval where the quasi-static model is less trusted
    counts less."""
    q, q_next = ca.SX.sym("q", 3), ca.SX.sym("q_next", 3)
    c, mu, tau = ca.SX.sym("c"), ca.SX.sym("mu"), ca.SX.sym("tau")
    shape = ca.SX.sym("shape", n_points, 2)
    data = ca.SX.sym("steps", STEP_FIELDS * steps_per_interval)
    w = ca.SX.sym("motion_scale")
    k, lo = probe_motion_gap_function(n_points, steps_per_interval)(q, q_next, c, mu, shape,
                                                                    tau, data)
    return ca.Function("scaled_probe_motion_gap", [q, q_next, c, mu, shape, tau, data, w],
                       [w * k, w * lo],
                       ["q", "q_next", "c", "mu", "shape", "tau", "steps", "motion_scale"],
                       ["K", "L"])


def spacing_residuals(shape: ca.MX | ca.SX) -> ca.MX | ca.SX:
    """Eq. (2): mean edge length minus each edge length."""
    nxt = ca.vertcat(shape[1:, :], shape[0, :])
    lengths = ca.sqrt(ca.sum2((nxt - shape) ** 2))
    return ca.sum1(lengths) / shape.shape[0] - lengths


@cache
def spacing_function(n_points: int) -> ca.Function:
    """SX function shape -> the N spacing residuals of eq. (2)."""
    s = ca.SX.sym("shape", n_points, 2)
    return ca.Function("spacing", [s], [spacing_residuals(s)], ["shape"], ["S"])


@cache
def centroid_function(n_points: int) -> ca.Function:
    """SX function shape -> its area centroid (the gauge: constrained to the origin)."""
    s = ca.SX.sym("shape", n_points, 2)
    return ca.Function("centroid", [s], [ca.vertcat(*polygon_centroid(s))], ["shape"],
                       ["centroid"])


@cache
def limit_surface_function(n_points: int) -> ca.Function:
    """SX function (c, shape, scale) -> (c - scale c(shape) in mm: the constraint of a known
    c; c / (scale c(shape)) - 1: the relative deviation a prior on an estimated c weighs),
    with c(shape) the uniform-pressure constant of the polygon."""
    c, scale = ca.SX.sym("c"), ca.SX.sym("c_scale")
    shape = ca.SX.sym("shape", n_points, 2)
    c_shape = scale * limit_surface_c(shape)
    return ca.Function("limit_surface", [c, shape, scale], [c - c_shape, c / c_shape - 1],
                       ["c", "shape", "c_scale"], ["constraint", "prior"], SX_OPTIONS)


@cache
def deviation_function(name: str) -> ca.Function:
    """SX function (value, prior mean) -> value - mean (a scalar prior's residual)."""
    v, m = ca.SX.sym("value"), ca.SX.sym("mean")
    return ca.Function(name, [v, m], [v - m], ["value", "mean"], ["deviation"])


GAP_EPS = 1e-6  # smooths |.| at zero in the gap prior (mm, rad)


@cache
def gap_function() -> ca.Function:
    """SX function (q_j, q_j+1, c, probe travel s) -> the hinges max(0, |dx, dy| - s) and
    max(0, c |dtheta| - s) (mm): zero while the object moved no further than the probe
    travelled, and turned no more than a push over s can turn it (|omega| <= |v| / (2c) for
    a push anywhere; bounded here by s / c, a factor 2 of slack)."""
    q, q1 = ca.SX.sym("q", 3), ca.SX.sym("q_next", 3)
    c, s = ca.SX.sym("c"), ca.SX.sym("travel")
    d = q1 - q
    lin = ca.sqrt(d[0] ** 2 + d[1] ** 2 + GAP_EPS**2)
    ang = c * ca.sqrt(d[2] ** 2 + GAP_EPS**2)
    return ca.Function("gap", [q, q1, c, s], [ca.vertcat(ca.fmax(lin - s, 0), ca.fmax(ang - s, 0))],
                       ["q", "q_next", "c", "travel"], ["gap"])


@cache
def free_space_function(n_points: int, samples: int, softmin: str) -> ca.Function:
    """Per-interval SX function (q_j, q_j+1, shape, probe samples, temperature) -> the
    free-space rows: w * max(0, clearance - d) per probe sample, with d the softmin signed
    distance (negative inside) of the probe centre to the polygon, in the object frame of
    the pose interpolated linearly between the two knots at the sample's fraction.

    The probe disc never overlaps the object: its centre stays at least the probe radius
    from the outline at every sample, not only where the contact is logged; a control point
    that no contact pins (a spike past a corner the probe rounded) is pushed back out of
    the probe's path.
    """
    q, q_next = ca.SX.sym("q", 3), ca.SX.sym("q_next", 3)
    shape = ca.SX.sym("shape", n_points, 2)
    z = ca.SX.sym("free", FREE_SPACE_FIELDS * samples)
    tau = ca.SX.sym("tau")
    rows = []
    for i in range(samples):
        px, py, lam, w, clearance = (z[FREE_SPACE_FIELDS * i + j] for j in range(5))
        qi = q + lam * (q_next - q)
        ox, oy = rotate(px - qi[0], py - qi[1], -qi[2])
        dist, _, _ = softmin_closest_point(ox, oy, shape, tau, kind=softmin)
        rows.append(w * ca.fmax(0.0, clearance - dist))
    return ca.Function("free_space", [q, q_next, shape, z, tau], [ca.vertcat(*rows)],
                       ["q", "q_next", "shape", "free", "tau"], ["F"], SX_OPTIONS)


def turn_angles(shape: ca.SX | ca.MX) -> ca.SX | ca.MX:
    """Signed turn (rad) of the outline at each control point, from edge i-1 into edge i:
    positive at a convex corner of a counter-clockwise polygon, negative at a dent."""
    nxt = ca.vertcat(shape[1:, :], shape[0, :])
    prev = ca.vertcat(shape[-1, :], shape[:-1, :])
    a, b = shape - prev, nxt - shape
    cross = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    dot = a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1]
    return ca.atan2(cross, dot)


@cache
def convexity_function(n_points: int) -> ca.Function:
    """SX function shape -> max(0, -turn) at each control point (rad): the objects are
    convex, so a dent is penalised and a straight or convex corner costs nothing."""
    s = ca.SX.sym("shape", n_points, 2)
    return ca.Function("convexity", [s], [ca.fmax(0.0, -turn_angles(s))], ["shape"], ["V"],
                       SX_OPTIONS)


@cache
def size_function(n_points: int) -> ca.Function:
    """SX function (shape, prior mean radius) -> mean distance of the control points from
    the centroid (the object frame's origin) minus the prior: a weak pull on the size where
    the contacts cannot tell it (a log seen from one side)."""
    s = ca.SX.sym("shape", n_points, 2)
    r0 = ca.SX.sym("size")
    mean = ca.sum1(ca.sqrt(ca.sum2(s**2))) / n_points
    return ca.Function("size", [s, r0], [mean - r0], ["shape", "size"], ["R"], SX_OPTIONS)
