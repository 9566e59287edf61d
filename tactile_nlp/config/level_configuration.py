"""The solve configuration a model-error level is valid for.

A level (:mod:`tactile_nlp.posterior.model_error`) is the ratio of an estimator's error to
its robust band on a rig's calibration logs. That ratio belongs to the estimator as it was
run: on the real pushes, a push solved with contacts from the probe, its own probe offset
and the cone's Cauchy loss (what ``import mit-push --physics`` writes) misses the Vicon by
about half as much as the same push solved with fixed contacts and the offset known
(results/uncertainty_level_config.md), so a level sized on the one is too wide on the other.
The level therefore carries the settings of the solves it was sized on
(``model_error.sized_with``), and a solve that applies it to a solve made otherwise says
so (:func:`mismatch`).
"""

from __future__ import annotations

from typing import Any

# the settings that change how an estimate's error relates to its robust band (the
# estimator's structure, not its tolerances)
KEYS = ("mode", "motion", "contacts", "cone_direction", "cone_robust", "limit_surface", "robust",
        "physics.c", "physics.mu_c", "physics.probe_offset", "uncertainty.method")


def configuration(problem: Any) -> dict[str, str]:
    """The problem's values of :data:`KEYS` (``estimation.`` omitted), as strings: the
    problem as solved (its physics profile resolved)."""
    est = problem.estimation
    out = {}
    for key in KEYS:
        v: Any = est
        for part in key.split("."):
            v = getattr(v, part)
        out[key] = str(v)
    return out


def common(configs: list[dict[str, str]]) -> dict[str, Any]:
    """What a level sized on solves of these configurations records: each key's value
    where they agree, else the sorted list of their values (a level pooled over them)."""
    out: dict[str, Any] = {}
    for key in KEYS:
        vals = sorted({c[key] for c in configs if key in c})
        if vals:
            out[key] = vals[0] if len(vals) == 1 else vals
    return out


def mismatch(sized_with: Any, problem: Any) -> list[str]:
    """Where this problem's solve differs from the solves a level was sized on
    (``sized_with``: a level's record, None or not a mapping: nothing recorded, nothing to
    compare): one ``estimation.KEY: VALUE (the level: SIZED)`` per differing key."""
    if not isinstance(sized_with, dict):
        return []
    here = configuration(problem)
    out = []
    for key, want in sized_with.items():
        if key not in here:
            continue
        ok = here[key] in want if isinstance(want, list) else here[key] == str(want)
        if not ok:
            shown = ", ".join(map(str, want)) if isinstance(want, list) else want
            out.append(f"estimation.{key}: {here[key]} (the level: {shown})")
    return out


__all__ = ["KEYS", "common", "configuration", "mismatch"]
