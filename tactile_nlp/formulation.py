"""The symbolic NLP of tactile shape and pose recovery (paper section III), in CasADi.

Decision variables ``x = [shape (N x 2, column-major: all x then all y); poses (3 x T,
column-major: x_t, y_t, theta_t per knot); c (only with a free limit surface)]``.
Parameters ``p`` hold everything that can change without rebuilding: the softmin
temperature, mu_c, the five weights, the observations and the raw probe steps.

Residual blocks, weighted by sqrt(alpha) so that the cost is their sum of squares
(eq. 1): D_t (1 per knot), G_t (2 per knot), K_j (2 per interval), L_j (1 per interval),
S_i (1 per control point). With ``motion='hard'`` K and L become equality constraints
``q_{j+1} = prediction(q_j)`` (the linear part when alpha_K > 0, the angular part when
alpha_L > 0) and leave the cost.

Gauge: the object frame is pinned to the estimated polygon: its area centroid is the
origin (two equality constraints), and, when both shape and poses are estimated, theta of
the first knot is fixed at its initial value (a bound). The motion model therefore sees
poses of the centroid, as the limit-surface model requires.

Construction for speed: one SX function per knot (observation residuals) and one per
interval (motion prediction through the raw steps), each mapped over time inside an MX
graph; the graph size does not grow with T.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cache

import casadi as ca
import numpy as np

from tactile_nlp.contact_log import ContactLog
from tactile_nlp.geometry import polygon_centroid, rotate, softmin_closest_point
from tactile_nlp.mechanics import limit_surface_c, push_twist, step_normal, step_pose

WEIGHT_NAMES = ("D", "G", "K", "L", "S")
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
    limit_surface: str = "shape"  # shape | free
    robust: str = "none"  # none | huber | soft_l1 (on D and G)
    hard_linear: bool = True  # hard mode: constrain the linear motion (alpha_K > 0)
    hard_angular: bool = True  # hard mode: constrain the rotation (alpha_L > 0)
    motion_intervals: tuple[int, ...] | None = None  # intervals with a motion term (None: all)
    threads: int = 1  # CasADi thread map of the per-knot / per-interval functions (1: serial)

    def intervals(self) -> list[int]:
        if self.motion_intervals is None:
            return list(range(self.n_knots - 1))
        return list(self.motion_intervals)


@dataclass
class TactileData:
    """Numerical inputs of the NLP prepared from a contact log."""

    knots: np.ndarray  # (T,) indices of the kept raw samples
    contact: np.ndarray  # (T, 2) observed contact points at the knots, world, mm
    normal: np.ndarray  # (T, 2) observed unit normals at the knots
    steps: np.ndarray  # (T-1, k, 6) raw steps per interval (zero-padded)
    motion_intervals: tuple[int, ...]  # intervals whose motion is predicted (no contact gap)

    @property
    def n_knots(self) -> int:
        return len(self.knots)


def prepare_data(
    log: ContactLog,
    subsample: int,
    prediction: str = "integrated",
    max_gap: float | None = None,
) -> TactileData:
    """Knots every ``subsample`` rows from row 0, and the raw steps between them (rows after
    the last knot are not used: 10,000 rows / 25 give knots 0, 25, ..., 9975).

    ``integrated`` keeps every raw step of an interval, each with its mid-step normal
    (:func:`~tactile_nlp.mechanics.step_normal`, as the simulator); ``single`` collapses the
    interval to one step (first contact, whole probe displacement), the paper's prediction. An
    interval whose raw samples are further apart in ``t`` than ``max_gap`` (default: 1.5 x the
    median spacing) crosses a contact loss: it gets no motion term.
    """
    n = len(log)
    knots = np.arange(0, n, subsample)  # 10,000 rows / 25 -> T = 400, as in the paper
    if len(knots) < 2:
        raise ValueError(f"a log of {n} rows subsampled by {subsample} leaves fewer than 2 knots")
    dt = np.diff(log.t)
    gap_limit = 1.5 * float(np.median(dt)) if max_gap is None else max_gap
    k = 1 if prediction == "single" else int(np.max(np.diff(knots)))
    steps = np.zeros((len(knots) - 1, k, STEP_FIELDS))
    active = []
    for j, (a, b) in enumerate(zip(knots[:-1], knots[1:])):
        if np.all(dt[a:b] <= gap_limit):
            active.append(j)
        if prediction == "single":
            steps[j, 0, :4] = np.r_[log.contact[a], log.normal[a]]
            steps[j, 0, 4:] = log.probe[b] - log.probe[a]
        else:
            m = b - a
            steps[j, :m, 0:2] = log.contact[a:b]
            steps[j, :m, 2:4] = step_normal(log.normal[a:b], log.normal[a + 1 : b + 1])
            steps[j, :m, 4:6] = log.probe[a + 1 : b + 1] - log.probe[a:b]
            # padding: zero probe displacement, any normal: predicts no motion
            steps[j, m:, 2] = 1.0
    return TactileData(
        knots=knots,
        contact=log.contact[knots].copy(),
        normal=log.normal[knots].copy(),
        steps=steps,
        motion_intervals=tuple(active),
    )


def _robust(r: ca.SX, kind: str, scale: ca.SX) -> ca.SX:
    """Residual whose square is the robust loss: 2 rho(r) (Huber / soft-L1), sign kept."""
    if kind == "none":
        return r
    a = ca.fabs(r) / scale
    if kind == "huber":  # rho = a^2/2 (a <= 1), a - 1/2 (a > 1)
        return ca.if_else(a <= 1, r, scale * ca.sign(r) * ca.sqrt(2 * a - 1))
    if kind == "soft_l1":
        # rho = sqrt(1 + a^2) - 1 = a^2 / (1 + sqrt(1 + a^2)): written without the
        # cancellation, whose derivative blew up (1e142 at |r| = 1e-8) at near-exact starts
        return r * ca.sqrt(2 / (1 + ca.sqrt(1 + a**2)))
    raise ValueError(f"unknown robust loss {kind!r}")


# The SX functions below are cached: a coarse and a fine stage, the NLP and its structured
# Jacobians, and the solves of a sweep share them (CasADi Functions are immutable). ``cse``
# (merging repeated subexpressions: 10-20 % fewer instructions) is used on the per-knot and
# per-step functions only; the per-interval ones are chains of the per-step one, inlined:
# for 25 raw steps, 7,339 instructions built in 4.5 ms, against 8,683 in 27 ms for a CSE
# pass over the whole interval's Jacobian.
SX_OPTIONS = {"cse": True}


def _map(f: ca.Function, n: int, threads: int) -> ca.Function:
    """f evaluated n times: serially, or in ``threads`` chunks on as many threads (the same
    numbers: each evaluation is independent)."""
    if threads > 1 and n >= 2 * threads:
        return f.map(n, "thread", threads)
    return f.map(n)


@cache
def observation_function(n_points: int, softmin: str, robust: str = "none") -> ca.Function:
    """Per-knot SX function (pose, shape, contact, normal, temperature, scale) -> (D, G).

    The observed contact and normal are mapped into the object frame of the pose; D is the
    softmin distance to the polygon, G the observed minus the soft-associated edge normal.
    """
    q = ca.SX.sym("q", 3)
    shape = ca.SX.sym("shape", n_points, 2)
    z = ca.SX.sym("z", 4)
    tau = ca.SX.sym("tau")
    scale = ca.SX.sym("scale")
    px, py = rotate(z[0] - q[0], z[1] - q[1], -q[2])
    nx, ny = rotate(z[2], z[3], -q[2])
    dist, snx, sny = softmin_closest_point(px, py, shape, tau, kind=softmin)
    d = _robust(dist, robust, scale)
    g = ca.vertcat(_robust(nx - snx, robust, scale), _robust(ny - sny, robust, scale))
    return ca.Function(
        "observation", [q, shape, z, tau, scale], [d, g],
        ["q", "shape", "z", "tau", "scale"], ["D", "G"], SX_OPTIONS,
    )


@cache
def step_function() -> ca.Function:
    """SX function (pose, c, mu, one raw step) -> (pose after it, its Jacobian with respect
    to [pose; c], 3 x 4, sparse: theta enters nothing but itself)."""
    q = ca.SX.sym("q", 3)
    c = ca.SX.sym("c")
    mu = ca.SX.sym("mu")
    step = ca.SX.sym("step", STEP_FIELDS)
    px, py, nx, ny, vx, vy = (step[i] for i in range(STEP_FIELDS))
    res = push_twist(px - q[0], py - q[1], nx, ny, vx, vy, c, mu)
    q_next = ca.vertcat(*step_pose(q[0], q[1], q[2], res.twist))
    return ca.Function("step", [q, c, mu, step], [q_next, ca.jacobian(q_next, ca.vertcat(q, c))],
                       ["q", "c", "mu", "step"], ["q_next", "jac"], SX_OPTIONS)


def _chain(steps_per_interval: int, with_jacobian: bool) -> ca.Function:
    """The step function composed over an interval's raw steps (inlined: calling an SX
    function on SX arguments copies its expression graph), with the forward-propagated
    Jacobian d q_end / d[q; c] = A_k (... (A_1 [I 0] + [0 b_1]) ...) + [0 b_k] if asked."""
    q = ca.SX.sym("q", 3)
    c = ca.SX.sym("c")
    mu = ca.SX.sym("mu")
    data = ca.SX.sym("steps", STEP_FIELDS * steps_per_interval)
    step = step_function()
    q_end = q
    jac = ca.SX.eye(3)  # d q / d q_0; the c column is kept apart
    jac_c = ca.SX(3, 1)
    for s in range(steps_per_interval):
        q_end, js = step(q_end, c, mu, data[STEP_FIELDS * s : STEP_FIELDS * (s + 1)])
        if with_jacobian:
            a = js[:, 0:3]
            jac, jac_c = ca.mtimes(a, jac), ca.mtimes(a, jac_c) + js[:, 3]
    names_in = ["q", "c", "mu", "steps"]
    if with_jacobian:
        return ca.Function("prediction_jac", [q, c, mu, data],
                           [q_end, ca.densify(ca.horzcat(jac, jac_c))], names_in,
                           ["q_next", "jac"])
    return ca.Function("prediction", [q, c, mu, data], [q_end], names_in, ["q_next"])


@cache
def prediction_function(steps_per_interval: int) -> ca.Function:
    """Per-interval SX function (pose, c, mu, raw steps) -> predicted next pose.

    Integrates :func:`tactile_nlp.mechanics.push_twist` through every raw step, each with
    its own observed contact, normal and probe displacement, the contact lever arm taken
    from the current predicted centroid.
    """
    return _chain(steps_per_interval, with_jacobian=False)


def spacing_residuals(shape: ca.MX | ca.SX) -> ca.MX | ca.SX:
    """Eq. (2): mean edge length minus each edge length."""
    nxt = ca.vertcat(shape[1:, :], shape[0, :])
    lengths = ca.sqrt(ca.sum2((nxt - shape) ** 2))
    return ca.sum1(lengths) / shape.shape[0] - lengths


@dataclass
class Layout:
    """Where each quantity sits in x and p."""

    n_points: int
    n_knots: int
    steps_per_interval: int
    free_c: bool
    n_x: int = 0
    n_p: int = 0
    p_fields: dict[str, slice] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.n_x = 2 * self.n_points + 3 * self.n_knots + (1 if self.free_c else 0)
        sizes = [
            ("tau", 1), ("mu", 1), ("weights", 5), ("robust_scale", 1), ("c_fixed", 1),
            ("obs", 4 * self.n_knots),
            ("steps", STEP_FIELDS * self.steps_per_interval * (self.n_knots - 1)),
        ]
        start = 0
        for name, size in sizes:
            self.p_fields[name] = slice(start, start + size)
            start += size
        self.n_p = start

    @property
    def shape_slice(self) -> slice:
        return slice(0, 2 * self.n_points)

    @property
    def pose_slice(self) -> slice:
        return slice(2 * self.n_points, 2 * self.n_points + 3 * self.n_knots)

    def pack_x(self, shape: np.ndarray, poses: np.ndarray, c: float | None = None) -> np.ndarray:
        parts = [np.asarray(shape, float).T.ravel(), np.asarray(poses, float).ravel()]
        if self.free_c:
            parts.append([float(c) if c is not None else 0.0])
        return np.concatenate(parts)

    def unpack_x(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, float | None]:
        x = np.asarray(x, dtype=float).ravel()
        shape = x[self.shape_slice].reshape(2, self.n_points).T.copy()
        poses = x[self.pose_slice].reshape(self.n_knots, 3).copy()
        return shape, poses, (float(x[-1]) if self.free_c else None)

    def pack_p(
        self,
        data: TactileData,
        weights: dict[str, float],
        temperature: float,
        mu_c: float,
        robust_scale: float = 1.0,
        c_fixed: float = 0.0,
    ) -> np.ndarray:
        p = np.zeros(self.n_p)
        p[self.p_fields["tau"]] = temperature
        p[self.p_fields["mu"]] = mu_c
        p[self.p_fields["weights"]] = [float(weights[k]) for k in WEIGHT_NAMES]
        p[self.p_fields["robust_scale"]] = robust_scale
        p[self.p_fields["c_fixed"]] = c_fixed
        p[self.p_fields["obs"]] = np.column_stack([data.contact, data.normal]).ravel()
        p[self.p_fields["steps"]] = data.steps.ravel()
        return p


@dataclass
class TactileNLP:
    """The built NLP: CasADi expressions plus everything a solver needs."""

    structure: Structure
    layout: Layout
    x: ca.MX
    p: ca.MX
    f: ca.MX
    g: ca.MX
    lbg: np.ndarray
    ubg: np.ndarray
    residuals: ca.MX  # r(x, p), cost = sum r^2
    residual_blocks: dict[str, slice]  # where D, G, K, L, S sit in residuals
    hess_lag: ca.Function | None  # Gauss-Newton Hessian of the Lagrangian, if chosen
    c_expr: ca.MX  # the limit-surface constant the motion model uses
    residual_jacobian: ca.MX | None = None  # d residuals / dx, assembled from mapped SX blocks
    jac_g: ca.Function | None = None  # (x, p) -> (g, jac_g_x), from the same blocks
    grad_f: ca.Function | None = None  # (x, p) -> (f, grad_f_x) = 2 J^T r
    # (x, p) -> (f, grad_f_x, g, jac_g_x, triu(2 J^T J) or an empty matrix): every
    # derivative IPOPT asks for at an iterate, from one evaluation of the mapped Jacobians
    derivatives: ca.Function | None = None
    # the (grad_f, jac_g, hess_lag) that ``derivatives`` reproduces: a caller that replaces
    # one of them (e.g. another Hessian) must not be served the built one from the cache
    derivative_sources: tuple = ()

    def nlp_dict(self) -> dict[str, ca.MX]:
        return {"x": self.x, "p": self.p, "f": self.f, "g": self.g}

    def residual_function(self) -> ca.Function:
        return ca.Function("residuals", [self.x, self.p], [self.residuals], ["x", "p"], ["r"])


def build(structure: Structure) -> TactileNLP:
    """Build the symbolic NLP for a structure; fill in data with ``layout.pack_p``."""
    N, T, k = structure.n_points, structure.n_knots, structure.steps_per_interval
    if T < 2:
        raise ValueError("the NLP needs at least 2 knots")
    layout = Layout(N, T, k, structure.limit_surface == "free")
    x = ca.MX.sym("x", layout.n_x)
    p = ca.MX.sym("p", layout.n_p)
    shape = ca.reshape(x[layout.shape_slice], N, 2)
    poses = ca.reshape(x[layout.pose_slice], 3, T)
    pf = layout.p_fields
    tau, mu = p[pf["tau"]], p[pf["mu"]]
    w = p[pf["weights"]]
    sw = {name: ca.sqrt(w[i]) for i, name in enumerate(WEIGHT_NAMES)}
    obs = ca.reshape(p[pf["obs"]], 4, T)
    steps = ca.reshape(p[pf["steps"]], STEP_FIELDS * k, T - 1)

    if structure.limit_surface == "free":
        c_expr = x[-1]
    else:
        c_expr = limit_surface_function(N)(shape)

    active = structure.intervals()
    idx = list(active)
    every = len(idx) == T - 1
    q_now = poses[:, : T - 1] if every else poses[:, idx]
    q_next = poses[:, 1:] if every else poses[:, [j + 1 for j in idx]]
    st = steps if every else steps[:, idx]

    def assemble(D: ca.MX, G: ca.MX, q_pred: ca.MX | None) -> tuple[list, ca.MX]:
        """Residual blocks and g from the observation values and the predicted poses."""
        blocks: list[tuple[str, ca.MX]] = [("D", sw["D"] * D.T), ("G", sw["G"] * ca.vec(G))]
        g_parts: list[ca.MX] = []
        if q_pred is not None:
            gap = q_next - q_pred
            if structure.motion == "soft":
                blocks.append(("K", sw["K"] * ca.vec(gap[0:2, :])))
                blocks.append(("L", sw["L"] * gap[2, :].T))
            else:
                if structure.hard_linear:
                    g_parts.append(ca.vec(gap[0:2, :]))
                if structure.hard_angular:
                    g_parts.append(gap[2, :].T)
        blocks.append(("S", sw["S"] * spacing_residuals(shape)))
        g_parts.append(ca.vertcat(*polygon_centroid(shape)))
        return blocks, ca.vertcat(*g_parts)

    obs_f = observation_function(N, structure.softmin, structure.robust)
    th = structure.threads
    D, G = _map(obs_f, T, th)(poses, shape, obs, tau, p[pf["robust_scale"]])
    q_pred = _map(prediction_function(k), len(idx), th)(q_now, c_expr, mu, st) if idx else None
    blocks, g = assemble(D, G, q_pred)
    g = ca.densify(g)  # IPOPT reads g into a dense array (see grad below)
    residuals = ca.vertcat(*[b for _, b in blocks])
    offsets: dict[str, slice] = {}
    start = 0
    for name, b in blocks:
        offsets[name] = slice(start, start + b.shape[0])
        start += b.shape[0]
    f = ca.sumsqr(residuals)

    J, Jg, values = _structured_jacobians(
        structure, layout, x, p, shape, poses, obs, steps, c_expr, sw, offsets,
        residuals.shape[0], g.shape[0],
    )
    # the derivative functions take the values from their own Jacobian evaluations (same
    # numbers: the SX functions are the same), not from a second evaluation of the model
    blocks_j, g_j = assemble(*values)
    r_j = ca.vertcat(*[b for _, b in blocks_j])
    # dense: a variable that does not enter f (a free c with hard motion) is a structural
    # zero of the gradient, and IPOPT's dense gradient array would keep garbage there
    f_j, grad = ca.sumsqr(r_j), ca.densify(2 * ca.mtimes(J.T, r_j))
    g_j = ca.densify(g_j)
    jac_g = ca.Function("nlp_jac_g", [x, p], [g_j, Jg], ["x", "p"], ["g", "jac_g_x"])
    grad_f = ca.Function("nlp_grad_f", [x, p], [f_j, grad], ["x", "p"], ["f", "grad_f_x"])
    hess_lag = None
    gn = ca.MX(0, 0)
    if structure.hessian == "gauss-newton":
        lam_f = ca.MX.sym("lam_f")
        lam_g = ca.MX.sym("lam_g", g.shape[0])
        gn = ca.triu(2 * ca.mtimes(J.T, J))  # J: the structured Jacobian
        hess_lag = ca.Function(
            "nlp_hess_l", [x, p, lam_f, lam_g], [lam_f * gn],
            ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"],
        )
    derivatives = ca.Function("nlp_derivatives", [x, p], [f_j, grad, g_j, Jg, gn],
                              ["x", "p"], ["f", "grad_f", "g", "jac_g", "hess_gn"])
    zeros = np.zeros(g.shape[0])
    return TactileNLP(structure, layout, x, p, f, g, zeros, zeros.copy(), residuals, offsets,
                      hess_lag, c_expr, J, jac_g, grad_f, derivatives,
                      (grad_f, jac_g, hess_lag))


class _Triplets:
    """Sparse-matrix builder: blocks of (rows, cols, MX nonzeros), assembled once."""

    def __init__(self, n_rows: int, n_cols: int) -> None:
        self.shape = (n_rows, n_cols)
        self.rows: list[np.ndarray] = []
        self.cols: list[np.ndarray] = []
        self.vals: list[ca.MX] = []

    def add(self, rows: np.ndarray, cols: np.ndarray, vals: ca.MX) -> None:
        rows, cols = np.asarray(rows).ravel(), np.asarray(cols).ravel()
        keep = rows >= 0  # row -1: an entry that has no place in this matrix
        if not keep.any():
            return
        if not keep.all():
            vals = vals[np.flatnonzero(keep).tolist()]
        self.rows.append(rows[keep])
        self.cols.append(cols[keep])
        self.vals.append(vals)

    def matrix(self) -> ca.MX:
        if not self.rows:
            return ca.MX(ca.Sparsity(*self.shape))
        rows, cols = np.concatenate(self.rows), np.concatenate(self.cols)
        order = np.lexsort((rows, cols))  # column-major, as CasADi stores nonzeros
        sp = ca.Sparsity.triplet(*self.shape, rows[order].tolist(), cols[order].tolist())
        if sp.nnz() != len(rows):
            raise ValueError("overlapping Jacobian blocks")
        return ca.MX(sp, ca.vertcat(*self.vals)[order.tolist()])


def _dense_jacobian_function(
    f: ca.Function, wrt: list[int], outs: list[int], name: str
) -> ca.Function:
    """SX function with f's inputs and outputs (f's outputs ``outs``, then their dense
    Jacobian, stacked, with respect to inputs ``wrt``, stacked and vectorised column-major).

    The values come with the Jacobian because they share its forward sweep: a caller that
    needs both (``jac_g`` needs g) gets them from one evaluation."""
    args = [ca.SX.sym(f.name_in(i), f.sparsity_in(i)) for i in range(f.n_in())]
    res = f.call(args)
    y = ca.vertcat(*[ca.vec(res[i]) for i in outs])
    z = ca.vertcat(*[ca.vec(args[i]) for i in wrt])
    return ca.Function(name, args, [res[i] for i in outs] + [ca.densify(ca.jacobian(y, z))],
                       SX_OPTIONS)


@cache
def observation_jacobian(n_points: int, softmin: str, robust: str = "none") -> ca.Function:
    """(q, shape, z, tau, scale) -> (D, G, d[D; G]/d[q; vec(shape)]), 3 x (3 + 2N)."""
    return _dense_jacobian_function(observation_function(n_points, softmin, robust), [0, 1],
                                    [0, 1], "observation_jac")


@cache
def limit_surface_function(n_points: int) -> ca.Function:
    """SX function shape (N x 2) -> c of the polygon under uniform pressure."""
    s = ca.SX.sym("shape", n_points, 2)
    return ca.Function("limit_surface_c", [s], [limit_surface_c(s)])


@cache
def limit_surface_jacobian(n_points: int) -> ca.Function:
    """shape -> (c, dc / d vec(shape)), 1 x 2N."""
    return _dense_jacobian_function(limit_surface_function(n_points), [0], [0], "c_jac")


@cache
def prediction_jacobian(steps_per_interval: int) -> ca.Function:
    """(q, c, mu, steps) -> (q_next, d q_next / d[q; c]), 3 x 4 dense."""
    return _chain(steps_per_interval, with_jacobian=True)


def _structured_jacobians(
    structure: Structure,
    layout: Layout,
    x: ca.MX,
    p: ca.MX,
    shape: ca.MX,
    poses: ca.MX,
    obs: ca.MX,
    steps: ca.MX,
    c_expr: ca.MX,
    sw: dict[str, ca.MX],
    offsets: dict[str, slice],
    n_r: int,
    n_g: int,
) -> tuple[ca.MX, ca.MX, tuple[ca.MX, ca.MX, ca.MX | None]]:
    """Jacobians of the residuals and of g, assembled from per-knot / per-interval SX
    Jacobians mapped over time, and the values those evaluations give on the way:
    (D, G, predicted poses or None).

    Why: CasADi's MX Jacobian of the mapped graph propagates every shape direction through
    every raw motion step (c depends on the whole shape), about 20 directions per
    interval; here each interval differentiates only with respect to its pose and the
    scalar c (4 directions), and the chain rule through c is one outer product.
    """
    N, T = layout.n_points, layout.n_knots
    n_s = 2 * N
    pose0 = layout.pose_slice.start
    pf = layout.p_fields
    Jr = _Triplets(n_r, layout.n_x)
    Jg = _Triplets(n_g, layout.n_x)

    # observations: [D; G] per knot w.r.t. [q; vec(shape)], dense 3 x (3 + 2N)
    obs_j = observation_jacobian(N, structure.softmin, structure.robust)
    D, G, M = _map(obs_j, T, structure.threads)(poses, shape, obs, p[pf["tau"]],
                                                p[pf["robust_scale"]])  # M: 3 x T(3 + 2N)
    q_pred = None  # the predicted poses, if there is a motion model
    wts = ca.vertcat(sw["D"], sw["G"], sw["G"])
    M = M * ca.repmat(wts, 1, M.shape[1])
    t_i, c_i, r_i = np.meshgrid(np.arange(T), np.arange(3 + n_s), np.arange(3), indexing="ij")
    rows = np.where(r_i == 0, offsets["D"].start + t_i, offsets["G"].start + 2 * t_i + r_i - 1)
    cols = np.where(c_i < 3, pose0 + 3 * t_i + c_i, c_i - 3)
    Jr.add(rows, cols, ca.vec(M))

    # c as a function of x: its nonzero columns and gradient
    if structure.limit_surface == "free":
        c_cols = np.array([layout.n_x - 1])
        c_grad = ca.MX(1.0)
    else:
        c_cols = np.arange(n_s)
        c_grad = limit_surface_jacobian(N)(shape)[1].T  # 2N x 1

    # motion: gap_i = q_{j+1} - pred(q_j, c) for each active interval j
    active = structure.intervals()
    if active:
        n = len(active)
        idx = np.asarray(active)
        pred_j = prediction_jacobian(layout.steps_per_interval)  # q_next, 3 x 4
        q_now = poses[:, idx.tolist()] if n < T - 1 else poses[:, : T - 1]
        st = steps[:, idx.tolist()] if n < T - 1 else steps
        # A: 3 x 4n, [dq/dq | dq/dc] for each interval
        q_pred, A = _map(pred_j, n, structure.threads)(q_now, c_expr, p[pf["mu"]], st)
        i_i, c_i, r_i = np.meshgrid(np.arange(n), np.arange(4), np.arange(3), indexing="ij")
        cols_q = pose0 + 3 * idx[i_i] + c_i
        # the rows of each gap component, in the residuals (soft) or in g (hard)
        if structure.motion == "soft":
            kr = np.where(np.arange(3)[None, :] < 2,
                          offsets["K"].start + 2 * np.arange(n)[:, None] + np.arange(3)[None, :],
                          offsets["L"].start + np.arange(n)[:, None])
            scale = ca.vertcat(sw["K"], sw["K"], sw["L"])
            target = Jr
        else:
            lin = 2 * n if structure.hard_linear else 0
            kr = np.where(np.arange(3)[None, :] < 2,
                          2 * np.arange(n)[:, None] + np.arange(3)[None, :]
                          if structure.hard_linear else -1,
                          lin + np.arange(n)[:, None] if structure.hard_angular else -1)
            scale = ca.MX.ones(3, 1)
            target = Jg
        kr = np.broadcast_to(kr, (n, 3))
        rows_a = kr[i_i, r_i]
        Aq = -A * ca.repmat(scale, 1, A.shape[1])
        sel = (c_i < 3).ravel()
        nz = ca.vec(Aq)
        target.add(rows_a.ravel()[sel], cols_q.ravel()[sel], nz[np.flatnonzero(sel).tolist()])
        # + identity on q_{j+1}
        i2, r2 = np.meshgrid(np.arange(n), np.arange(3), indexing="ij")
        target.add(kr[i2, r2], pose0 + 3 * (idx[i2] + 1) + r2,
                   ca.repmat(scale, n, 1))
        # chain rule through c: -(dq/dc) (dc/dx), an outer product
        b = nz[np.flatnonzero(~sel).tolist()]  # 3n: interval-major, component
        outer = ca.mtimes(b, c_grad.T)  # 3n x n_c
        k_i, i3, r3 = np.meshgrid(np.arange(len(c_cols)), np.arange(n), np.arange(3),
                                  indexing="ij")
        target.add(kr[i3, r3], c_cols[k_i], ca.vec(outer))

    # spacing residuals and the centroid constraints depend on the shape only
    s_sym = ca.SX.sym("s", N, 2)
    spacing_j = ca.Function("spacing_jac", [s_sym], [ca.densify(
        ca.jacobian(spacing_residuals(s_sym), ca.vec(s_sym)))])(shape)  # N x 2N
    r_i, c_i = np.meshgrid(np.arange(N), np.arange(n_s), indexing="ij")
    Jr.add((offsets["S"].start + r_i).T, c_i.T, ca.vec(sw["S"] * spacing_j))
    cen = ca.vertcat(*polygon_centroid(s_sym))
    cen_j = ca.Function("centroid_jac", [s_sym], [ca.densify(
        ca.jacobian(cen, ca.vec(s_sym)))])(shape)  # 2 x 2N
    r_i, c_i = np.meshgrid(np.arange(2), np.arange(n_s), indexing="ij")
    Jg.add((n_g - 2 + r_i).T, c_i.T, ca.vec(cen_j))
    return Jr.matrix(), Jg.matrix(), (D, G, q_pred)
