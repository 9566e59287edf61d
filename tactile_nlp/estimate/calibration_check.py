"""A self-check of the bands on the user's own log (``solve ... --calibration-check``): do
the posterior's standard deviations hold for this log, without any truth?

The log is cut into two overlapping parts (rows [0, 0.6 n) and [0.4 n, n)), each solved
with the problem's settings and given its posterior. At the knot both parts share (row
0.5 n; the cut points are moved to multiples of the subsample), both place their outline
in the world: each control point of one part is compared with the other part's outline
along the outline normal, in units of the two parts' standard deviations together
(z = d / sqrt(var_1 + var_2): their data overlap by a fifth of the log, so the z-scores
are somewhat too small, and a check that fails is all the more a failure). The k95 of
these z-scores is the factor the bands would need for 95 % of the points inside 2 sigma;
``holds`` where it is at most :data:`K95_LIMIT`. ``conservative`` where it is below what
bands of the right width give on this many points in all but 1 % of logs
(:func:`conservative_limit`, from the check's own sampling spread): the bands are then too
wide. Mode PS with the posterior on only (mode P: no shape to compare; :func:`not_applicable`
says so before a solve). Units: mm.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from tactile_nlp.model.geometry import closest_boundary_point

__all__ = ["CalibrationCheck", "calibration_check", "conservative_limit", "not_applicable",
           "of_scores"]

K95_LIMIT = 1.5  # bands too narrow by more than this factor: the check fails
CONSERVATIVE_PROBABILITY = 0.01  # right bands read as too wide in this fraction of logs
# the two parts share a third of their rows: their outlines' errors correlate by about
# 1/3, so with right bands d has var (1 - 1/3)(var_1 + var_2), and z is that much smaller
OVERLAP_SCALE = float(np.sqrt(2.0 / 3.0))


@dataclass
class CalibrationCheck:
    """The outcome of :func:`calibration_check`."""

    k95: float  # the factor the stds would need (95.4 % within 2 sigma)
    holds: bool  # k95 <= K95_LIMIT
    conservative: bool = False  # k95 < conservative_limit(len(z)): the bands are too wide
    z: list[float] = field(default_factory=list)  # |d| / sd of each compared point
    parts: list[tuple[int, int]] = field(default_factory=list)  # row ranges solved
    shared_row: int = 0  # the log row both parts compare at
    method: str = ""  # the covariance method checked (estimation.uncertainty.method)
    # each part's solve: rows, success, IPOPT's status, iterations over its stages, why it
    # is no success, its stages that did not converge (a part at the iteration cap was not
    # said: the check read "the bands hold" all the same)
    part_solves: list[dict[str, Any]] = field(default_factory=list)

    def as_dict(self) -> dict[str, Any]:
        decided = self.parts_converged  # a part that is no success: no verdict (null)
        return {"k95": self.k95, "holds": self.holds if decided else None,
                "conservative": self.conservative if decided else None,
                "verdict": self.verdict, "z": self.z, "parts": [list(p) for p in self.parts],
                "shared_row": self.shared_row, "method": self.method, "k95_limit": K95_LIMIT,
                "k95_conservative_below": conservative_limit(len(self.z)),
                "parts_converged": self.parts_converged, "part_solves": self.part_solves}

    @property
    def parts_converged(self) -> bool:
        """Both parts' solves are a success (converged, every check passed)."""
        return all(p["success"] for p in self.part_solves)

    @property
    def verdict(self) -> str:
        """The check's finding in words: none where a part is no success (its outline and
        bands say little, so their comparison decides nothing)."""
        failed = [f"part {k + 1} (rows {p['rows'][0]}-{p['rows'][1]})"
                  for k, p in enumerate(self.part_solves) if not p["success"]]
        if failed:
            return (f"no verdict: {' and '.join(failed)} "
                    f"{'is' if len(failed) == 1 else 'are'} no success, and an unfinished or "
                    "implausible part's outline and bands say little, so the comparison "
                    "(k95) decides nothing about the bands")
        if not self.holds:
            return "the bands are too narrow for this log"
        if self.conservative:
            return (f"the bands look conservative (too wide: right bands give k95 above "
                    f"{conservative_limit(len(self.z)):.2f} on {len(self.z)} points in 99 % "
                    "of logs)")
        return "the bands hold"

    def part_lines(self) -> list[str]:
        """One line a part: how its solve ended."""
        out = []
        for k, p in enumerate(self.part_solves):
            how = "success" if p["success"] else f"no success ({p['failure']})"
            capped = (f"; stages not converged: {', '.join(p['unconverged_stages'])}"
                      if p["unconverged_stages"] else "")
            out.append(f"part {k + 1} (rows {p['rows'][0]}-{p['rows'][1]}): {p['status']}, "
                       f"{p['iterations']} IPOPT iterations over its stages, {how}{capped}")
        return out


@functools.lru_cache(maxsize=64)
def conservative_limit(n_points: int) -> float:
    """The k95 below which the bands are too wide: the 1 % quantile of the k95 that bands of
    the right width give on ``n_points`` z-scores (each pair of outlines is compared both
    ways, so half as many independent points; the parts' overlap shrinks z by
    :data:`OVERLAP_SCALE`). From 20,000 simulated checks, a fixed seed (the same limit on
    every run)."""
    m = max(int(n_points) // 2, 1)
    z = np.abs(np.random.default_rng(0).standard_normal((20000, m))) * OVERLAP_SCALE
    k95 = np.quantile(z, 0.9545, axis=1) / 2
    return float(np.quantile(k95, CONSERVATIVE_PROBABILITY))


def of_scores(z: list[float], **kw: Any) -> CalibrationCheck:
    """The check's verdict on its z-scores (|d| / sd of each compared point)."""
    k95 = float(np.quantile(z, 0.9545) / 2)
    return CalibrationCheck(k95, k95 <= K95_LIMIT, k95 < conservative_limit(len(z)),
                            list(z), **kw)


def not_applicable(problem: Any) -> str | None:
    """Why the check does not apply to ``problem`` (None: it does), known before a solve."""
    est = problem.estimation
    if est.mode != "PS":
        return (f"the calibration check compares the outlines two parts of the log estimate "
                f"on their own: mode PS only (estimation.mode is {est.mode}: the outline is "
                "given, and a later part has no first pose of its own). For the pose bands of "
                "a push with a known outline, size the rig's model-error level once on pushes "
                "with reference poses (tactile-nlp calibrate CAL1.yaml CAL2.yaml ... "
                "--model-error --reference-std SD_MM,SD_DEG --out profile.yaml) and solve "
                "with that profile (estimation.physics.profile): its bands carry the level "
                "(docs/uncertainty.md, A rig's model-error level)")
    if not est.uncertainty.enabled:
        return ("the calibration check compares the bands: estimation.uncertainty.enabled "
                "is off")
    return None


def _world(res: Any, row: int) -> tuple[np.ndarray, np.ndarray]:
    """The part's control points (N, 2) in the world at the knot of ``row`` and their
    world covariance (N, 2, 2)."""
    k = int(np.argmin(np.abs(np.asarray(res.knots) - row)))
    pose = res.poses[k]
    c, s = np.cos(pose[2]), np.sin(pose[2])
    w = res.shape @ np.array([[c, s], [-s, c]]) + pose[:2]
    return w, res.posterior.world_shape_cov(k, res.shape, pose)


def _cuts(n: int, step: int) -> tuple[int, int, int]:
    """(start of part 2, shared row, end of part 1) on multiples of ``step``."""
    def snap(v: float) -> int:
        return int(round(v / step)) * step
    b, shared = snap(0.4 * n), snap(0.5 * n)
    return b, shared, min(snap(0.6 * n) + 1, n)


def calibration_check(problem: Any, log: Any) -> CalibrationCheck:
    """Solve the two parts of ``log`` with ``problem``'s settings and compare them
    (module docstring). Raises ValueError where it does not apply (mode P; a part
    without a posterior)."""
    from tactile_nlp.estimate.pipeline import estimate

    why = not_applicable(problem)
    if why is not None:
        raise ValueError(why)
    n, step = len(log), problem.estimation.subsample
    b, shared, e = _cuts(n, step)
    parts = [(0, e), (b, n)]
    sols, solves = [], []
    for lo, hi in parts:
        res = estimate(problem, log._take(slice(lo, hi)))
        if res.posterior is None:
            raise ValueError(f"no posterior for rows {lo}-{hi}: {res.warnings[-1:]}")
        sols.append(res)
        solves.append(part_solve(res, lo, hi))
    w = [_world(r, shared - lo) for r, (lo, _) in zip(sols, parts)]
    z = []
    for i, j in ((0, 1), (1, 0)):
        (pts, cov), (other, ocov) = w[i], w[j]
        for p, C in zip(pts, cov):
            q, nrm, _ = closest_boundary_point(p, other)
            k = int(np.argmin(np.linalg.norm(other - q, axis=1)))
            var = float(nrm @ C @ nrm + nrm @ ocov[k] @ nrm)
            z.append(abs(float(np.dot(p - q, nrm))) / np.sqrt(max(var, 1e-300)))
    return of_scores(z, parts=parts, shared_row=shared,
                     method=problem.estimation.uncertainty.method, part_solves=solves)


def part_solve(res: Any, lo: int, hi: int) -> dict[str, Any]:
    """How the solve of one part (rows ``lo``-``hi``, an ``Estimate``) ended."""
    from tactile_nlp.estimate.solver import SUCCESS_STATUSES

    return {"rows": [int(lo), int(hi)], "success": bool(res.solve.success),
            "status": str(res.solve.status), "iterations": int(res.total_iterations),
            "failure": res.failure,
            "unconverged_stages": [st.stage for st in res.stages
                                   if st.status not in SUCCESS_STATUSES]}
