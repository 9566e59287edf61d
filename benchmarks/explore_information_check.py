"""Is the info policy's predicted information the information the estimator gains?

Usage: python benchmarks/explore_information_check.py [FIRST_MM [NEXT_MM]] [KEY=VALUE ...]
(defaults 440, 40; KEY=VALUE: problem overrides, e.g. estimation.uncertainty.method=plain)
Follows the square of problems/square.yaml counter-clockwise for FIRST_MM with the commanded
simulator (1 mm steps, a knot every 5 mm, the first pose known), solves the batch with its
posterior, and predicts (as the info policy does, on the configured posterior and on the
information-form one the explore loop steers by, :meth:`InfoPolicy.follow_gain`, with the
contact noise the posterior found) the log-det gain of the shape posterior from NEXT_MM more
of following; then follows NEXT_MM, solves again and prints the gain the batch posterior
really shows, log det Sigma_before - log det Sigma_after of the 2N control-point
coordinates (over the eigenvalues that are not null), and the RMS normal standard
deviation of the control points before and after. The last row holds the plain posterior's
variance components at the first solve's (each solve estimates them from its residuals
again, and the posterior scales with them) and predicts with the contact noise the
posterior found (the policy floors it at 0.1 mm): the information the contacts add, alone.
"""

from __future__ import annotations

import sys
from dataclasses import replace

import numpy as np

from tactile_nlp.config.problem import load_problem
from tactile_nlp.data.commanded import Follow
from tactile_nlp.estimate.outcome import Truth
from tactile_nlp.estimate.pipeline import estimate
from tactile_nlp.explore import loop
from tactile_nlp.explore.information import arc_fraction
from tactile_nlp.explore.policies import InfoPolicy
from tactile_nlp.model.geometry import to_object
from tactile_nlp.posterior import uncertainty


def pseudo_logdet(cov: np.ndarray, rel: float = 1e-9) -> tuple[float, int]:
    """The log of the product of the eigenvalues above ``rel`` x the largest (the gauge and
    the centroid constraint leave null directions), and how many were left out."""
    w = np.linalg.eigvalsh(0.5 * (cov + cov.T))
    keep = w > rel * w.max()
    return float(np.sum(np.log(w[keep]))), int(np.sum(~keep))


def main(first_mm: float, next_mm: float, overrides: list[str]) -> None:
    prob = load_problem("problems/square.yaml", ["estimation.subsample=5",
                                                 "estimation.initial_guess.pose=[0, 0, 0]",
                                                 *overrides])
    sim = loop.world(prob, 1.0)
    sim.run(Follow(first_mm, 1))
    log = sim.log()
    before = estimate(prob, log, Truth(sim.vertices, log.true_pose))
    prior = loop.prior_state(prob, sim, loop.Workspace())
    policy = InfoPolicy(follow_mm=next_mm)
    local = to_object(log.contact[-1:], before.poses[-1])[0]
    sim.run(Follow(next_mm, 1))
    log = sim.log()
    after = estimate(prob, log, Truth(sim.vertices, log.true_pose), warm=before)
    print("| posterior steered by | first (mm) | next (mm) | G before, after (mm) | contact "
          "noise the policy assumes (mm) | predicted log-det gain | the posterior's log-det "
          "gain | shape std before, after (mm) |")
    print("|---|---|---|---|---|---|---|---|")
    method = prob.estimation.uncertainty.method
    exact = InfoPolicy(follow_mm=next_mm, contact_floor_mm=0.0)
    plain = replace(prob.estimation.uncertainty, method="plain")
    N = len(before.shape)
    idx = np.r_[np.arange(N), N + np.arange(N)]
    post0, _ = uncertainty.of_estimate(before, plain)
    post1, _ = uncertainty.of_estimate(after, plain, post0.components)
    rows = []
    for name, given in ((f"configured ({method})", None), ("information form (plain)", prob)):
        st0 = loop.state_of(before, prior, sim, given)
        st1 = loop.state_of(after, st0, sim, given)
        rows.append((name, st0, st1, policy))
    held0 = replace(rows[-1][1], shape_cov=post0.covariance(idx))
    held1 = replace(rows[-1][2], shape_cov=post1.covariance(idx))
    rows.append(("plain, the noise held at the first solve's, predicted with the "
                 "posterior's noise", held0, held1, exact))
    for name, st0, st1, pol in rows:
        predicted = pol.follow_gain(st0, arc_fraction(st0.shape, local), 1, with_first=False)
        d0, z0 = pseudo_logdet(st0.shape_cov)
        d1, z1 = pseudo_logdet(st1.shape_cov)
        sigma = max(st0.contact_mm, pol.contact_floor_mm)
        print(f"| {name} | {first_mm:.0f} | {next_mm:.0f} | {before.metrics['G_mm']:.3f}, "
              f"{after.metrics['G_mm']:.3f} | {sigma:.3g} | "
              f"{predicted:.2f} | {d0 - d1:.2f} (null directions {z0}, {z1}) | "
              f"{st0.shape_std_mm():.4f}, {st1.shape_std_mm():.4f} |")
    print(f"\ncontact noise the posterior found: {rows[-1][1].contact_mm:.4f} mm before, "
          f"{rows[-1][2].contact_mm:.4f} mm after")

if __name__ == "__main__":
    nums = [float(a) for a in sys.argv[1:] if "=" not in a]
    main(*(nums + [440.0, 40.0][len(nums):]), [a for a in sys.argv[1:] if "=" in a])
