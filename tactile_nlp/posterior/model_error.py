"""A model-error level carried as prior knowledge: sized on logs with reference poses from
the same rig, applied to the pose bands of every later log of that rig.

Why. The robust covariance (:mod:`tactile_nlp.posterior.robust_posterior`) sees the errors
that vary within a log. An error that is the same at every visit (an engine's soft
contact, a pressure distribution the model lacks) is absorbed by the shape and shows in no
residual, so no truth-free estimator of one log sizes it (docs/uncertainty.md, *What one
log can show*). A metrologist calibrates such an instrument against a reference: logs of
the same rig whose reference poses (motion capture, an engine's own pose) are known. This
module is that calibration's arithmetic; :mod:`tactile_nlp.estimate.rig_calibration` solves
the logs, and ``tactile-nlp calibrate --model-error`` writes the level into the physics
profile.

The model, per pose component q (x mm, y mm, theta rad), at each knot whose robust variance
v_q(t) is not zero (a held first pose stays exact):

    error_q(t) ~ N(0, k_q^2 v_q(t) + s_q^2 + g_q^2 f(t))

k_q >= 1 scales the robust band (its own shape over the log: growing along a hard-motion
chain, flat on soft motion; at least 1: the calibration widens, it never narrows what the
log itself shows); s_q is a floor and g_q a growth (f(t) the knot's fraction of the log, 0
at the first knot and 1 at the last: a random walk over the log), errors of the rig that
the log's residuals do not show at all. All three from the reference poses by maximum
likelihood, every log weighted alike (a long log does not outvote a short one), the
reference's own error r_q added: error_q(t) ~ N(0, k_q^2 v_q(t) + s_q^2 + g_q^2 f(t) +
r_q^2). The standardised errors are serially
correlated; their integrated autocorrelation time (``correlation_knots``) gives the
effective number of independent errors the level rests on (``effective_errors``). The
level's own standard deviation (``level_sd_pct``) is taken from the spread between logs:
the level sized again with each log left out in turn (a jackknife of its band width), since
logs of one rig differ by more than noise (their paths, shapes, solves); the sd they would
have if they differed by noise only, 1 / sqrt(2 n_eff), is kept beside it for comparison.
Both are reported, not added: the bands are marginal per knot.

Assumption: the calibration logs and the later logs are of one rig (object family, surface,
probe, motion, settings), so the estimator's error relative to its robust band is
distributed alike. Nothing here reads a later log's truth.
"""

from __future__ import annotations

import math

import numpy as np

from tactile_nlp.config.physics_profile import (
    COMPONENTS,
    ModelErrorError,
    ModelErrorLevel,
)

MIN_KNOTS = 10  # per component over all logs: fewer, no level


def fraction(T: int) -> np.ndarray:
    """(T,) each knot's fraction of the log: 0 at the first knot, 1 at the last."""
    return np.linspace(0.0, 1.0, T) if T > 1 else np.zeros(T)


def inflate_pose_cov(cov: np.ndarray, level: ModelErrorLevel) -> np.ndarray:
    """(T, 3, 3) pose covariance with the level: D C D + diag(s^2 + g^2 f(t)) where
    D = diag(k), the floor and the growth only on a component whose robust variance is not
    zero (a held pose stays exact)."""
    cov = np.asarray(cov, dtype=float)
    k = np.asarray(level.scale, dtype=float)
    out = cov * k[None, :, None] * k[None, None, :]
    add = (np.asarray(level.floor, dtype=float)[None, :] ** 2
           + np.asarray(level.growth, dtype=float)[None, :] ** 2 * fraction(len(cov))[:, None])
    var = np.diagonal(cov, axis1=1, axis2=2)
    idx = np.arange(3)
    out[:, idx, idx] += np.where(var > 0, add, 0.0)
    return out


def _var(params: np.ndarray, v: np.ndarray, f: np.ndarray, r2: float) -> np.ndarray:
    """k^2 v + s^2 + g^2 f + r^2 with k = sqrt(1 + e^(2 a)) >= 1, s = e^b, g = e^c."""
    return ((1.0 + math.exp(2 * params[0])) * v + math.exp(2 * params[1])
            + math.exp(2 * params[2]) * f + r2)


def _nll(params: np.ndarray, e: np.ndarray, v: np.ndarray, f: np.ndarray, r2: float,
         w: np.ndarray) -> float:
    """Mean over logs of each log's mean Gaussian negative log-likelihood per knot (``w``:
    each knot's weight, 1 / (its log's knots x logs))."""
    var = _var(params, v, f, r2)
    return 0.5 * float(w @ (np.log(var) + e * e / var))


def integrated_time(z: np.ndarray) -> float:
    """Integrated autocorrelation time 1 + 2 sum rho_l of a series (sum up to the first lag
    whose autocorrelation is not positive; at most half the series)."""
    z = np.asarray(z, dtype=float) - np.mean(z)
    n = len(z)
    d = float(z @ z)
    if n < 4 or d <= 0:
        return 1.0
    tau = 1.0
    for lag in range(1, n // 2):
        rho = float(z[:-lag] @ z[lag:]) / d
        if rho <= 0:
            break
        tau += 2 * rho
    return tau


def _fit_component(groups: list[tuple[np.ndarray, np.ndarray, np.ndarray]], r2: float,
                   start: np.ndarray | None = None
                   ) -> tuple[tuple[float, float, float], np.ndarray]:
    """(k, s, g) of one component by maximum likelihood over ``groups`` (per log: its
    errors, robust variances and knot fractions), every log weighted alike, and the
    optimiser's parameters; ``start``: those of a fit to start from (a leave-one-out refit
    starts at the full fit's, instead of the four cold starts)."""
    from scipy.optimize import minimize

    cat = [np.concatenate([g[i] for g in groups]) for i in range(3)]
    w = np.concatenate([np.full(len(g[0]), 1.0 / (len(g[0]) * len(groups))) for g in groups])
    ms = float(np.mean(cat[0] ** 2)) + 1e-300  # the errors' mean square
    tiny = 0.5 * math.log(1e-8 * ms)
    starts = ([(tiny, tiny, tiny), (0.5 * math.log(8.0), tiny, tiny),
               (tiny, 0.5 * math.log(ms), tiny), (tiny, tiny, 0.5 * math.log(2 * ms))]
              if start is None else [start])
    best = min((minimize(_nll, np.array(s0), args=(*cat, r2, w), method="Nelder-Mead",
                         options={"xatol": 1e-4, "fatol": 1e-10, "maxiter": 4000})
                for s0 in starts), key=lambda o: o.fun)
    a, b, c = best.x
    k = math.sqrt(1.0 + math.exp(2 * a))
    s = math.exp(b) if math.exp(2 * b) > 1e-6 * ms else 0.0  # far below every error: none
    g = math.exp(c) if math.exp(2 * c) > 1e-6 * ms else 0.0
    k = 1.0 if k - 1.0 < 1e-4 else k
    return (k, s, g), best.x


def band_width(groups: list[tuple[np.ndarray, np.ndarray, np.ndarray]],
               ksg: tuple[float, float, float], r2: float = 0.0) -> float:
    """The typical band a level (k, s, g) gives on ``groups``' knots: the geometric mean of
    its sd sqrt(k^2 v + s^2 + g^2 f + r^2) over the knots, every log weighted alike (one
    number to compare levels of different forms by; geometric, so that a log with narrow
    robust bands, whose band is mostly the floor, counts as much as one with wide bands)."""
    k, s, g = ksg
    return math.exp(0.5 * float(np.mean([np.mean(np.log(k * k * v + s * s + g * g * f + r2))
                                         for _, v, f in groups])))


def jackknife_sd(values: list[float]) -> float:
    """The leave-one-out (jackknife) standard deviation of an estimate from its ``values``
    with each of n units left out in turn: sqrt((n - 1) / n sum (v_i - mean)^2); nan for
    fewer than 3 units (a spread of two refits is no spread)."""
    v = np.asarray(values, dtype=float)
    n = len(v)
    if n < 3:
        return math.nan
    return float(math.sqrt((n - 1) / n * np.sum((v - v.mean()) ** 2)))


def fit_level(errors: list[np.ndarray], variances: list[np.ndarray],
              reference_sd: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> ModelErrorLevel:
    """The level from calibration logs: ``errors[i]`` (T_i, 3) the estimate minus the
    reference pose of log i (x mm, y mm, theta rad), ``variances[i]`` (T_i, 3) the robust
    pose variances of the same solve; ``reference_sd`` the reference's own error (mm, mm,
    rad: e.g. a motion capture's). Raises ModelErrorError where a component has fewer than
    MIN_KNOTS knots with a variance.

    The level's own sd (``level_sd_pct``) is the leave-one-log-out (jackknife) sd of its
    band width (:func:`band_width` on all the calibration knots, in % of it): the level
    sized again without each log in turn. It holds the spread between logs, which differ by
    more than noise (paths, shapes, how a solve ended); ``level_sd_noise_pct`` is the first-
    order sd if they differed by noise only, 1 / sqrt(2 n_eff), n_eff the effective number of
    independent errors (the standardised errors' integrated autocorrelation time), for
    comparison. ``extra["held_out_coverage_2sd"]``: each log's fraction of knots within 2 sd
    of the level sized without it, per component (min, max over logs, and pooled)."""
    if len(errors) != len(variances) or not errors:
        raise ModelErrorError("model error: no calibration logs")
    scale, floor, growth, corr, neff, lsd, nsd = [], [], [], [], [], [], []
    held: dict[str, dict[str, float]] = {}
    for q in range(3):
        r2 = float(reference_sd[q]) ** 2
        groups = []
        for e, v in zip(errors, variances):
            e, v = np.asarray(e, dtype=float)[:, q], np.asarray(v, dtype=float)[:, q]
            keep = (v > 0) & np.isfinite(e) & np.isfinite(v)
            if keep.sum() >= 2:
                groups.append((e[keep], v[keep], fraction(len(v))[keep]))
        n = sum(len(g[0]) for g in groups)
        if n < MIN_KNOTS:
            raise ModelErrorError(f"model error: {COMPONENTS[q]}: {n} knots with a variance "
                                  f"in the calibration logs, fewer than {MIN_KNOTS}")
        (k, s, g), x_full = _fit_component(groups, r2)
        taus, n_eff = [], 0.0
        for e, v, f in groups:
            z = e / np.sqrt(k * k * v + s * s + g * g * f + r2)
            t = integrated_time(z)
            taus.append(t)
            n_eff += len(z) / t
        scale.append(k)
        floor.append(s)
        growth.append(g)
        corr.append(float(np.median(taus)))
        neff.append(n_eff)
        nsd.append(100.0 / math.sqrt(2 * max(n_eff, 1.0)))
        # leave one log out: the level without it, its band width on all the knots, and
        # the held-out log's coverage by it
        widths, inside, total, per_log = [], 0, 0, []
        if len(groups) >= 3:
            for i, (e, v, f) in enumerate(groups):
                (ki, si, gi), _ = _fit_component(groups[:i] + groups[i + 1:], r2,
                                                 x_full)
                widths.append(math.log(band_width(groups, (ki, si, gi), r2)))
                ok = np.abs(e) < 2 * np.sqrt(ki * ki * v + si * si + gi * gi * f + r2)
                inside += int(ok.sum())
                total += len(ok)
                per_log.append(float(ok.mean()))
        lsd.append(100.0 * jackknife_sd(widths))
        held[COMPONENTS[q]] = ({"pooled": inside / total, "min": min(per_log),
                                "max": max(per_log)} if total else {})
    extra = {"level_sd_noise_pct": dict(zip(COMPONENTS, nsd))}
    if all(held.values()):
        extra["held_out_coverage_2sd"] = held
    return ModelErrorLevel(scale=tuple(scale), floor=tuple(floor), growth=tuple(growth),
                           correlation_knots=tuple(corr), effective_errors=tuple(neff),
                           level_sd_pct=tuple(lsd), logs=len(errors), extra=extra)


__all__ = ["COMPONENTS", "ModelErrorError", "ModelErrorLevel", "band_width", "fit_level",
           "fraction", "inflate_pose_cov", "integrated_time", "jackknife_sd"]
