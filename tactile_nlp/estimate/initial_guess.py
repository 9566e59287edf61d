"""Initial guesses for the shape and the pose trajectory (paper, Appendix).

The shape guess is a small circle of control points. The rotation guess follows the paper:
corners are peaks of the second derivative of the contact location; the number of corners
is chosen by the periodicity of the peak spacings; peaks k apart give the period DeltaT
(samples per revolution of the probe around the object); the normals one period apart give
the object rotation per revolution Delta theta; theta_t = t Delta theta / DeltaT. The
translation guess is the mean contact point over the revolution centred at t.

When the contact curvature shows no periodic corners (contact noise buries them), the same
corner search runs on the turn rate of the normals. Without usable corners at all (a disk,
a smooth oval) the period comes from the normals and the contact-radius signature instead
(see :func:`paper_guess`); ``GuessResult.method`` says which path was taken. Units: mm and
rad; t is the knot index.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from tactile_nlp.config.limits import MIN_KNOTS  # noqa: F401 (the guess needs them)

TWO_PI = 2.0 * np.pi


@dataclass
class GuessResult:
    """An initial guess with the diagnostics of how it was obtained."""

    shape: np.ndarray  # (N, 2) control points, object frame, CCW, mm
    poses: np.ndarray  # (T, 3) [x, y, theta] per knot
    corners: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))  # peak knots
    n_corners: int = 0  # chosen number of corners (0 if not corner based)
    period: float = float("nan")  # knots per revolution of the probe around the object
    dtheta_per_rev: float = 0.0  # object rotation per revolution, rad
    method: str = ""  # 'corners', 'normal-turn corners', 'signature', 'normals', 'truth', ...
    # rows of the log that ``poses`` are at (set by the pipeline): a coarse stage's guess,
    # carried to the final estimate, is on the coarse stage's knots, not the final ones
    knots: np.ndarray | None = None


def circle_shape(n_points: int, radius: float) -> np.ndarray:
    """``n_points`` control points on a centred circle of ``radius`` mm, counter-clockwise."""
    phi = TWO_PI * np.arange(n_points) / n_points
    return radius * np.column_stack([np.cos(phi), np.sin(phi)])


def resample_polygon(vertices: np.ndarray, n: int) -> np.ndarray:
    """``n`` points equally spaced by arc length along the closed boundary, from vertex 0."""
    v = np.asarray(vertices, dtype=float)
    closed = np.vstack([v, v[:1]])
    seg = np.hypot(*np.diff(closed, axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    targets = s[-1] * np.arange(n) / n
    return np.column_stack(
        [np.interp(targets, s, closed[:, 0]), np.interp(targets, s, closed[:, 1])]
    )


# ----------------------------------------------------------------------------- helpers


def _normal_angle(normal: np.ndarray) -> np.ndarray:
    """Unwrapped angle (rad) of the normals."""
    return np.unwrap(np.arctan2(normal[:, 1], normal[:, 0]))


def _interp_shift(values: np.ndarray, lag: float) -> tuple[np.ndarray, np.ndarray]:
    """(values[t], values[t + lag]) for every t where t + lag is inside, linear interpolation."""
    t = np.arange(len(values), dtype=float)
    ok = t + lag <= len(values) - 1
    return values[ok], np.interp(t[ok] + lag, t, values)


def _turn_over(phi: np.ndarray, lag: float) -> float:
    """Median turn (rad) of the unwrapped normal angle over ``lag`` knots."""
    a, b = _interp_shift(phi, lag)
    return float(np.median(b - a)) if len(a) else float("nan")


def curvature_profile(contact: np.ndarray, smooth: int = 3) -> np.ndarray:
    """|second difference| of the contact location per knot (mm), 0 at both ends (step 1).

    A centred box filter of ``smooth`` knots merges the few knots a corner spans and averages
    out the jitter of the pushes between knots.
    """
    acc = np.zeros(len(contact))
    acc[1:-1] = np.hypot(*(contact[2:] - 2.0 * contact[1:-1] + contact[:-2]).T)
    if smooth > 1:
        acc = np.convolve(acc, np.ones(smooth) / smooth, mode="same")
    return acc


def turn_profile(normal_angle: np.ndarray, smooth: int = 3) -> np.ndarray:
    """|turn| of the unwrapped normal angle per knot (rad, central difference), 0 at both ends.

    The second signal of a corner: the contact point stalls there while the normal swings
    through the corner's exterior angle. Contact-location noise does not enter it (the
    second difference of noisy contacts buries the corners at 0.5 mm of noise on the square,
    this profile keeps them at 4 mm); normal noise of a few degrees is small against a
    corner's tens of degrees.
    """
    phi = np.asarray(normal_angle, dtype=float)
    acc = np.zeros(len(phi))
    acc[1:-1] = 0.5 * np.abs(phi[2:] - phi[:-2])
    if smooth > 1:
        acc = np.convolve(acc, np.ones(smooth) / smooth, mode="same")
    return acc


def find_peaks(
    profile: np.ndarray, window: int, rel_height: float = 0.25, min_ratio: float = 2.0
) -> np.ndarray:
    """Knots of peaks: maxima of their +-``window`` neighbourhood, above a robust threshold.

    The window suppresses multiple peaks at one corner (step 2); the threshold is the larger
    of median + ``rel_height`` (high percentile - median) and ``min_ratio`` x median, so
    the jitter of a smooth boundary gives no peaks.
    """
    p = np.asarray(profile, dtype=float)
    med, hi = np.median(p), np.percentile(p, 98)
    if hi - med <= 1e-9 * max(hi, 1e-12) or hi <= 0:
        return np.zeros(0, dtype=int)
    thr = max(med + rel_height * (hi - med), min_ratio * med)
    peaks = []
    n = len(p)
    for i in np.flatnonzero(p > thr):
        if i < window or i >= n - window:  # a truncated neighbourhood: not a safe peak
            continue
        lo, up = max(0, i - window), min(n, i + window + 1)
        seg = p[lo:up]
        if p[i] == seg.max() and i == lo + int(np.argmax(seg)):
            peaks.append(i)
    return np.asarray(peaks, dtype=int)


def _score_corners(
    peaks: np.ndarray,
    phi: np.ndarray,
    k_range: range,
    max_cv: float = 0.05,
    max_rotation: float = 0.5 * np.pi,
) -> tuple[int, float, float]:
    """Best number of corners k by the periodicity of peaks k apart (step 3): (k, period, score).

    The score is the coefficient of variation of ``peaks[j + k] - peaks[j]``. Candidates
    whose period does not turn the normal by 2 pi +- ``max_rotation`` (the object's own
    rotation per revolution) are rejected: that removes the ambiguity of a regular polygon,
    where any k gives a periodic spacing. So are those with a coefficient above ``max_cv``
    (not periodic: spurious peaks). Returns (0, nan, inf) if no candidate fits.
    """
    best = (0, float("nan"), float("inf"))
    for k in k_range:
        if len(peaks) < k + 2:
            break
        d = (peaks[k:] - peaks[:-k]).astype(float)
        period = float(d.mean())
        turn = _turn_over(phi, period)
        if not np.isfinite(turn) or abs(abs(turn) - TWO_PI) > max_rotation:
            continue
        cv = float(d.std() / period)
        # on near ties prefer a normal turn nearer 2 pi
        score = cv + 0.01 * abs(abs(turn) - TWO_PI) / np.pi
        if cv <= max_cv and score < best[2]:
            best = (k, period, score)
    return best


def _refine_period(peaks: np.ndarray, k: int) -> float:
    """Period (knots per revolution) as the mean spacing of peaks k apart (step 4)."""
    return float(np.mean(peaks[k:] - peaks[:-k]))


def _running_mean(x: np.ndarray, window: int) -> np.ndarray:
    """Mean of x over the window of ``window`` knots centred at each t, clipped at the ends."""
    T = len(x)
    w = int(np.clip(round(window), 1, T))
    c = np.vstack([np.zeros((1, x.shape[1])), np.cumsum(x, axis=0)])
    start = np.clip(np.arange(T) - w // 2, 0, T - w)
    return (c[start + w] - c[start]) / w


def _signature_period(contact: np.ndarray, phi: np.ndarray) -> tuple[float, str]:
    """Period without corners: the contact-radius signature, else a 2 pi normal turn.

    A first period P0 is the lag over which the normal turns 2 pi (object rotation
    neglected). The radius of the contact about its running mean over P0 is periodic with the
    true period; its autocorrelation peak nearest P0, among lags turning the normal by
    2 pi +- pi/2, is taken if it is clear; otherwise (a disk) P0 is returned.
    """
    T = len(phi)
    total = abs(phi[-1] - phi[0])  # either sense: a clockwise probe turns the normal back
    p0 = TWO_PI * (T - 1) / total if total > 1e-9 else float(T)
    p0 = float(np.clip(p0, 2.0, T - 1))
    if p0 > T / 1.5:  # under 1.5 revolutions: no room for an autocorrelation
        return p0, "normals"
    centre = _running_mean(contact, int(round(p0)))
    r = np.hypot(*(contact - centre).T)
    r = r - r.mean()
    if r.std() < 1e-3 * max(np.abs(np.hypot(*(contact - centre).T)).mean(), 1e-9):
        return p0, "normals"
    lags = np.arange(1, int(min(T - 2, 1.8 * p0)))
    ac = np.array([np.corrcoef(r[:-lag], r[lag:])[0, 1] for lag in lags])
    best_lag, best_ac = None, 0.3
    for j in range(1, len(lags) - 1):
        if ac[j] >= ac[j - 1] and ac[j] >= ac[j + 1] and ac[j] > best_ac:
            turn = _turn_over(phi, float(lags[j]))
            if abs(abs(turn) - TWO_PI) <= 0.5 * np.pi:
                best_lag, best_ac = j, ac[j]
    if best_lag is None:
        return p0, "normals"
    j = best_lag
    # parabolic refinement of the autocorrelation peak
    den = ac[j - 1] - 2 * ac[j] + ac[j + 1]
    off = 0.5 * (ac[j - 1] - ac[j + 1]) / den if den < 0 else 0.0
    return float(lags[j] + np.clip(off, -0.5, 0.5)), "signature"


def _rotation_per_rev(normal_angle: np.ndarray, period: float) -> float:
    """Circular mean of the signed angle between n_t and n_{t+period} (step 5), rad."""
    a, b = _interp_shift(normal_angle, period)
    if len(a) == 0:
        return 0.0
    d = b - a
    return float(np.arctan2(np.mean(np.sin(d)), np.mean(np.cos(d))))


# ----------------------------------------------------------------------------- guesses


def paper_guess(
    contact: np.ndarray,
    normal: np.ndarray,
    n_points: int,
    radius: float,
    probe: np.ndarray | None = None,
    max_corners: int = 12,
) -> GuessResult:
    """The paper's initial guess from the knot samples (Appendix, steps 1-6).

    ``contact``, ``normal``: (T, 2) world frame at the knots (already subsampled). The shape
    is ``circle_shape(n_points, radius)``; theta_0 = 0; the translation is the mean contact
    over the revolution window centred at t. ``probe`` is accepted for API symmetry (unused).
    Falls back to the radius signature / the normal turn when corners are not informative.
    """
    del probe
    contact = np.asarray(contact, dtype=float)
    normal = np.asarray(normal, dtype=float)
    if contact.ndim != 2 or contact.shape[1] != 2 or normal.shape != contact.shape:
        raise ValueError(
            f"contact and normal must both be (T, 2); got {contact.shape}, {normal.shape}"
        )
    T = len(contact)
    if T < MIN_KNOTS:
        raise ValueError(f"paper_guess needs at least {MIN_KNOTS} knots, got T = {T}")
    if not (np.all(np.isfinite(contact)) and np.all(np.isfinite(normal))):
        raise ValueError("paper_guess: contact and normal must be finite")
    phi = _normal_angle(normal)
    total = abs(phi[-1] - phi[0])
    # knots per normal turn of 2 pi: a scale for the peak-suppression window
    p0 = TWO_PI * (T - 1) / total if total > 1e-9 else float(T)
    window = int(max(2, round(p0 / (2 * max_corners))))

    k_range = range(2, max_corners + 1)
    peaks = find_peaks(curvature_profile(contact), window)
    k, period, _ = _score_corners(peaks, phi, k_range)
    method = "corners"
    if k == 0:  # the contact curvature is buried (noise) or absent: the normals' turn rate
        peaks = find_peaks(turn_profile(phi), window)
        k, period, _ = _score_corners(peaks, phi, k_range)
        method = "normal-turn corners"
    if k == 0:
        peaks = np.zeros(0, dtype=int)
        period, method = _signature_period(contact, phi)
    else:
        period = _refine_period(peaks, k)
    period = float(np.clip(period, 2.0, T - 1))
    dtheta = _rotation_per_rev(phi, period)

    t = np.arange(T, dtype=float)
    poses = np.zeros((T, 3))
    poses[:, :2] = _running_mean(contact, int(round(period)))
    poses[:, 2] = t * dtheta / period
    return GuessResult(
        shape=circle_shape(n_points, radius),
        poses=poses,
        corners=peaks,
        n_corners=int(k),
        period=period,
        dtheta_per_rev=dtheta,
        method=method,
    )


def truth_guess(true_vertices_resampled: np.ndarray, true_poses: np.ndarray) -> GuessResult:
    """The ground truth as a guess (control points e.g. from :func:`resample_polygon`)."""
    return GuessResult(
        shape=np.array(true_vertices_resampled, dtype=float),
        poses=np.array(true_poses, dtype=float),
        method="truth",
    )


def noisy_truth_guess(
    shape: np.ndarray,
    poses: np.ndarray,
    position_mm: float,
    angle_deg: float,
    shape_mm: float,
    rng: np.random.Generator,
) -> GuessResult:
    """The truth with Gaussian noise: std ``position_mm`` on x, y, ``angle_deg`` on theta,
    ``shape_mm`` on each control-point coordinate."""
    shape = np.asarray(shape, dtype=float)
    poses = np.asarray(poses, dtype=float)
    noisy = poses.copy()
    noisy[:, :2] += position_mm * rng.standard_normal((len(poses), 2))
    noisy[:, 2] += np.deg2rad(angle_deg) * rng.standard_normal(len(poses))
    return GuessResult(
        shape=shape + shape_mm * rng.standard_normal(shape.shape),
        poses=noisy,
        method="noisy-truth",
    )


def refine_translation(
    contact: np.ndarray,
    normal: np.ndarray,
    theta: np.ndarray,
    period: float,
    smooth: float = 3.0,
    normal_weight: float = 1.0,
) -> np.ndarray:
    """Experimental translation guess (T, 2) that follows the motion within a revolution.

    Linear least squares with the rotation guess fixed: c_t = p_t + R(theta_t) s(tau_t),
    where s is one object-frame boundary point per phase bin (tau = t / period mod 1), the
    chord between bins is orthogonal to the object-frame normal (weight ``normal_weight``),
    p has a second-difference penalty (weight ``smooth``) and mean(s) = 0. The windowed mean
    of :func:`paper_guess` cannot follow the object's once-per-revolution sway (about 17 mm
    RMSE on the default square); this gets about 2-8 mm on the simulated shapes.
    """
    c = np.asarray(contact, dtype=float)
    nrm = np.asarray(normal, dtype=float)
    th = np.asarray(theta, dtype=float)
    T = len(c)
    M = int(max(3, round(period)))
    tau = (np.arange(T) / period) % 1.0 * M
    j0 = np.floor(tau).astype(int) % M
    f = tau - np.floor(tau)
    j1 = (j0 + 1) % M
    nu = 2 * T + 2 * M
    ct, st = np.cos(th), np.sin(th)
    tt = np.arange(T)
    # data rows: x and y of c_t = p_t + R s
    a = np.zeros((2 * T, nu))
    a[2 * tt, 2 * tt] = 1.0
    a[2 * tt + 1, 2 * tt + 1] = 1.0
    for j, w in ((j0, 1.0 - f), (j1, f)):
        np.add.at(a, (2 * tt, 2 * T + 2 * j), w * ct)
        np.add.at(a, (2 * tt, 2 * T + 2 * j + 1), -w * st)
        np.add.at(a, (2 * tt + 1, 2 * T + 2 * j), w * st)
        np.add.at(a, (2 * tt + 1, 2 * T + 2 * j + 1), w * ct)
    # normal rows: (s_j1 - s_j0) . n_obj = 0
    nob = np.column_stack([ct * nrm[:, 0] + st * nrm[:, 1], -st * nrm[:, 0] + ct * nrm[:, 1]])
    b_n = np.zeros((T, nu))
    np.add.at(b_n, (tt, 2 * T + 2 * j0), -nob[:, 0])
    np.add.at(b_n, (tt, 2 * T + 2 * j0 + 1), -nob[:, 1])
    np.add.at(b_n, (tt, 2 * T + 2 * j1), nob[:, 0])
    np.add.at(b_n, (tt, 2 * T + 2 * j1 + 1), nob[:, 1])
    # smoothness rows on p
    k = np.arange(1, T - 1)
    s_rows = np.zeros((2 * (T - 2), nu))
    for d in range(2):
        r = 2 * (k - 1) + d
        s_rows[r, 2 * (k - 1) + d] = smooth
        s_rows[r, 2 * k + d] = -2.0 * smooth
        s_rows[r, 2 * (k + 1) + d] = smooth
    g = np.zeros((2, nu))
    g[0, 2 * T :: 2] = 10.0
    g[1, 2 * T + 1 :: 2] = 10.0
    lhs = np.vstack([a, normal_weight * b_n, s_rows, g])
    rhs = np.concatenate([c.reshape(-1), np.zeros(T + 2 * (T - 2) + 2)])
    x = np.linalg.lstsq(lhs, rhs, rcond=None)[0]
    return x[: 2 * T].reshape(T, 2)


def boundary_radius(contact: np.ndarray, period: float) -> float:
    """Mean distance (mm) of the contacts from their running centre over one revolution.

    For a convex object this is its mean boundary radius, a size estimate from data alone.
    """
    centre = _running_mean(np.asarray(contact, dtype=float), max(2, int(round(period))))
    return float(np.mean(np.hypot(*(contact - centre).T)))


def dead_reckoning_poses(
    contact: np.ndarray,
    normal: np.ndarray,
    probe: np.ndarray,
    start: np.ndarray,
    c: float,
    mu_c: float,
) -> np.ndarray:
    """Poses (R, 3) at every raw sample by integrating the pushing model from ``start``.

    The odometry of tactile SLAM: each raw step pushes by the logged probe displacement at
    the logged contact with the mid-step normal, as the estimator's motion model does.
    """
    from tactile_nlp.model.mechanics import push_twist, step_normal

    n_step = step_normal(normal[:-1], normal[1:])
    vp = np.diff(probe, axis=0)
    poses = np.zeros((len(contact), 3))
    poses[0] = start
    for k in range(len(contact) - 1):
        q = poses[k]
        r = contact[k] - q[:2]
        tw = push_twist(r[0], r[1], n_step[k, 0], n_step[k, 1], vp[k, 0], vp[k, 1], c, mu_c).twist
        poses[k + 1] = q + np.array([tw.vx, tw.vy, tw.omega], dtype=float)
    return poses

