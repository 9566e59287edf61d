"""The limit-surface extensions of benchmarks/real_limit_surface.py: a general 3x3 limit
surface H (object frame, centroid reference) and the fit of its parameters to observed twists.

Today's pushing model (:mod:`tactile_nlp.model.mechanics`) has ``H = diag(c^2, c^2, 1)``: a force
f at r gives the twist ``H (f, r x f)`` up to scale. The study's extensions (a parameter vector
``p``, see ``P0``): ``p[0]`` log of c / c(uniform pressure); ``p[1:3]`` a centre-of-friction
offset o (mm), ``H = S^T H0 S`` with ``S = [[1,0,0],[0,1,0],[o_y,-o_x,1]]`` (the wrench moved
to o, the twist moved back to the centroid); ``p[3:5]`` an anisotropy of the force block
``c^2 R(phi) diag(e^a, e^-a) R(phi)^T``; ``p[5]`` a rotation of the measured force; ``p[6]`` a
centre of friction ``kappa`` mm along each interval's force; ``p[7:9]`` a world-frame force bias
(N); ``p[9]`` a mass (kg): the friction sees the contact wrench minus ``m a`` and
``m c^2 alpha``. The intervals are a dict (see :func:`residual`). Units mm, rad, N, kg.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import least_squares

MOVE_MM = 0.3  # intervals moving less are left out (the force check's FORCE_STEP_MM)
LAGS = range(-12, 13)  # force lags of (d'), samples
MU = 0.47  # mu_c of the profiles of results/real_truthfree.md (0.45, 0.50)
C_SCALE = 1.05  # c / c(uniform pressure) of those profiles (1.07, 1.04)


def rot(a: np.ndarray | float) -> np.ndarray:
    """The 2x2 rotation by a (rad)."""
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s], [s, c]])


# each model frees a subset of the parameter vector (the module docstring); the rest stay at P0
MODELS = {
    "today (c from the profiles)": (),
    "(0) c only": (0,),
    "(a) COF offset": (0, 1, 2),
    "(b) anisotropy": (0, 3, 4),
    "(c) COF + anisotropy": (0, 1, 2, 3, 4),
    "(d) force rotation": (0, 5),
    "(d') force latency": (0,),  # plus the lag grid
    "(e) COF + force rotation": (0, 1, 2, 5),
    "(f) Vicon latency": (0,),  # plus the lag grid of the Vicon stream
    "(g) COF along the force": (0, 6),
    "(h) force bias": (0, 7, 8),
    "(i) inertia": (0, 9),
}
DLAG = "(d') force latency"
P0 = np.array([np.log(C_SCALE), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
# bounds: the COF within c (the outline's uniform-pressure c, mm) of the centroid per axis,
# the axis ratio of the anisotropy within e^(+-2 A_MAX)
A_MAX = 0.7
BIAS_N = 2.0  # bound of the force bias of (h), N per axis
MASS_KG = 5.0  # bound of the mass of (i)
DT = 0.004  # s per probe sample (the dataset's 250 Hz streams)
LO = np.array([np.log(0.3), -1.0, -1.0, -A_MAX, -np.pi, -np.radians(45), -1.0, -BIAS_N,
               -BIAS_N, 0.0])
HI = np.array([np.log(3.0), 1.0, 1.0, A_MAX, np.pi, np.radians(45), 1.0, BIAS_N, BIAS_N,
               MASS_KG])


def hmat(p: np.ndarray, c0: float) -> np.ndarray:
    """H (3x3, object frame) of the parameters p."""
    c2 = (np.exp(p[0]) * c0) ** 2
    R = rot(p[4])
    A = R @ np.diag([np.exp(p[3]), np.exp(-p[3])]) @ R.T
    H0 = np.zeros((3, 3))
    H0[:2, :2] = c2 * A
    H0[2, 2] = 1.0
    S = np.eye(3)
    S[2, 0], S[2, 1] = p[2], -p[1]
    return S.T @ H0 @ S


def predicted(p: np.ndarray, iv: dict, lag: int = 0) -> np.ndarray:
    """Predicted twist directions H w (m, 3) from the measured forces."""
    f = iv["f"][lag] @ rot(p[5]).T
    if p[7] or p[8]:  # (h): the logged force minus a constant world-frame bias b
        c, s = np.cos(iv["th"]), np.sin(iv["th"])
        f = f + np.column_stack([c * p[7] + s * p[8], -s * p[7] + c * p[8]])
    r = iv["r"]
    w = np.column_stack([f, r[:, 0] * f[:, 1] - r[:, 1] * f[:, 0]])
    if p[9]:  # (i): the friction wrench is the contact's minus m a (and I alpha, I = m c^2)
        w = w - p[9] * iv["acc"] * np.array([1.0, 1.0, iv["c0"] ** 2])
    P = w @ hmat(p, iv["c0"]).T
    if p[6]:  # (g): the COF kappa mm along the force from the centroid, interval by interval
        o = p[6] * f / np.maximum(np.hypot(f[:, 0], f[:, 1]), 1e-12)[:, None]
        P[:, :2] += P[:, 2:3] * np.column_stack([o[:, 1], -o[:, 0]])
    return P


def residual(p: np.ndarray, iv: dict, lag: int = 0) -> np.ndarray:
    """Per interval, ``V - lambda H w`` (weighted: rotation times c0) with the best
    ``lambda >= 0``. ``iv``: ``V`` (m, 3) observed twists (mm, mm, rad; object frame), ``r``
    (m, 2) contacts from the centroid (mm), ``f`` {lag: (m, 2)} forces on the object (N,
    object frame), ``th`` (m,) object angles (rad, for the world-frame bias), ``acc`` (m, 3)
    accelerations (m/s^2, m/s^2, rad/s^2 * 1e-3), ``c0`` the outline's uniform-pressure c."""
    Wd = np.array([1.0, 1.0, iv["c0"]])
    V, P = iv["V"] * Wd, predicted(p, iv, lag) * Wd
    lam = np.maximum(np.sum(V * P, axis=1) / np.maximum(np.sum(P * P, axis=1), 1e-30), 0.0)
    return (V - lam[:, None] * P).ravel()


def fit(iv: dict, free: tuple, lag: int = 0) -> np.ndarray:
    """The best parameters (the others at P0) over a few starts."""
    if not free:
        return P0.copy()
    idx = list(free)

    def fun(x: np.ndarray) -> np.ndarray:
        p = P0.copy()
        p[idx] = x
        return residual(p, iv, lag)

    scale = np.array([1.0, iv["c0"], iv["c0"], 1.0, 1.0, 1.0, iv["c0"], 1.0, 1.0, 1.0])
    lo, hi = (LO * scale)[idx], (HI * scale)[idx]
    best, cost = None, np.inf
    starts = [P0[idx]]
    if 3 in free:
        for phi in (np.pi / 4, np.pi / 2, -np.pi / 4):
            s = P0.copy()
            s[3], s[4] = 0.3, phi
            starts.append(s[idx])
    if 1 in free:
        for o in ((0.3, 0.0), (0.0, 0.3), (-0.3, 0.0), (0.0, -0.3)):
            s = P0.copy()
            s[1], s[2] = o[0] * iv["c0"], o[1] * iv["c0"]
            starts.append(s[idx])
    if 9 in free:  # the mass's starts replace the others (no model frees it with o or a)
        starts = []
        for mass in (0.3, 1.0, 2.5):
            s = P0.copy()
            s[9] = mass
            starts.append(s[idx])
    if 6 in free:
        for kap in (0.2, -0.2):
            s = P0.copy()
            s[6] = kap * iv["c0"]
            starts.append(s[idx])
    for x0 in starts:
        sol = least_squares(fun, x0, bounds=(lo, hi), method="trf")
        if sol.cost < cost:
            best, cost = sol.x, sol.cost
    p = P0.copy()
    p[idx] = best
    return p


def push_twist_h(H: np.ndarray, r: np.ndarray, n: np.ndarray, vp: np.ndarray,
                 mu: float) -> np.ndarray:
    """The pushing model with a general H: sticking, or sliding on the nearer cone edge
    (mechanics.push_twist when H = diag(c^2, c^2, 1)); no push where the probe retreats."""
    J = np.array([[1.0, 0.0, -r[1]], [0.0, 1.0, r[0]]])
    if vp @ n >= 0:
        return np.zeros(3)
    edges = []
    for sgn in (1.0, -1.0):  # right, left
        f = rot(-sgn * np.arctan(mu)) @ (-n)
        V = H @ J.T @ f
        edges.append((V, J @ V))
    (Vr, vr), (Vl, vl) = edges
    cross_r = vr[0] * vp[1] - vr[1] * vp[0]
    cross_l = vp[0] * vl[1] - vp[1] * vl[0]
    if cross_r >= 0 and cross_l >= 0:  # inside the motion cone: sticks
        M = J @ H @ J.T
        return H @ J.T @ np.linalg.solve(M, vp)
    V, v = (Vr, vr) if cross_r < 0 else (Vl, vl)
    return (vp @ n) / (v @ n) * V


def one_step(p: np.ndarray, iv: dict) -> tuple[float, float]:
    """RMS (mm, deg) of the pushing model's one-interval pose prediction."""
    f = iv["f"][0]
    err = []
    for j in range(len(iv["V"])):
        q = p.copy()
        if p[6]:  # (g): the COF along the interval's measured force (an approximation)
            q[1:3] = p[6] * f[j] / max(float(np.hypot(*f[j])), 1e-12)
        H = hmat(q, iv["c0"])
        err.append(push_twist_h(H, iv["r"][j], iv["n"][j], iv["vp"][j], MU) - iv["V"][j])
    err = np.array(err)
    return (float(np.sqrt(np.mean(np.sum(err[:, :2] ** 2, axis=1)))),
            float(np.degrees(np.sqrt(np.mean(err[:, 2] ** 2)))))


def scores(p: np.ndarray, iv: dict, lag: int = 0) -> dict:
    """The displacement-weighted force-motion angle (deg), the unexplained fraction of the
    twists and the one-step prediction (mm, deg) of parameters p on the intervals iv."""
    P = predicted(p, iv, lag)
    d = iv["V"][:, :2]
    step = np.hypot(d[:, 0], d[:, 1])
    ang = np.abs(np.arctan2(d[:, 0] * P[:, 1] - d[:, 1] * P[:, 0],
                            d[:, 0] * P[:, 0] + d[:, 1] * P[:, 1]))
    k = step >= MOVE_MM
    angle = float(np.degrees(np.sum(ang[k] * step[k]) / np.sum(step[k]))) if k.sum() else np.nan
    res = residual(p, iv, lag)
    Wd = np.array([1.0, 1.0, iv["c0"]])
    frac = float(np.sqrt(np.sum(res**2) / np.sum((iv["V"] * Wd) ** 2)))
    t, r = one_step(p, iv)
    return {"angle": angle, "frac": frac, "t": t, "r": r}


def subset(iv: dict, keep: np.ndarray) -> dict:
    """The intervals ``keep`` of ``iv``."""
    out = dict(iv)
    for key in ("V", "r", "n", "vp", "accel", "q0", "th", "acc"):
        out[key] = iv[key][keep]
    out["f"] = {lag: f[keep] for lag, f in iv["f"].items()}
    return out


