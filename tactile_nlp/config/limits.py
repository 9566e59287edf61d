"""The types and plausibility limits shared by the settings sections (mm, rad).

Every number of a problem file has a plausible range, upper bounds included: far beyond any
committed problem, sweep or import, and far below what would overflow, exhaust memory or run
for hours.
"""

from __future__ import annotations

from typing import Literal

Mode = Literal["PS", "P", "S"]
Motion = Literal["hard", "soft"]
Prediction = Literal["integrated", "single"]
SoftminKind = Literal["weighted", "logsumexp"]
Hessian = Literal["gauss-newton", "exact"]
Robust = Literal["none", "huber", "soft_l1"]
LimitSurface = Literal["shape", "free", "staged"]
PhysicsMode = Literal["auto", "known", "staged", "free"]
Counting = Literal["auto", "spacing", "lattice"]
InitialGuessKind = Literal["paper", "truth", "truth+noise"]
LinearSolver = Literal["mumps", "spral", "ma27", "ma57", "ma86", "ma97"]
Corner = Literal["lower-left", "lower-right", "upper-left", "upper-right"]

# Plausibility limits of numbers that appear in several keys (mm, rad)
MAX_COORD_MM = 1.0e4  # a vertex or start point within 10 m of the object frame's origin
MAX_POSITION_MM = 1.0e5  # a pose within 100 m of the world origin
MAX_ANGLE_RAD = 1.0e3  # a pose angle within about 160 turns
# an outline's vertices: a CAD export of a curved part has 1,000s (the MIT outlines <= 99); a
# simulated step and the metrics are O(n), the simplicity check O(n^2) (2.5 s at 4,096)
MAX_VERTICES = 4096
MAX_SEED = 2**32 - 1  # a 32-bit random seed
MAX_MU = 2.0  # a friction coefficient (rubber on rough ground is about 1-2)
MAX_RADIUS_MM = 500.0  # a probe radius
MAX_STEPS = 1_000_000  # simulated steps (12 s of simulation), a knot stride
MAX_KNOTS = 100_000  # knots of a solve: a 400 s log at 250 Hz, unsubsampled
# N: the NLP's dense block is 2N wide. The square at T = 400 (the shipped problem, 2 shared
# cores): N = 64 solves in 10 s, N = 128 in 64 s (36 iterations), N = 256 was still in its
# main stage after 5 minutes; a long solve logs its progress every 15 s.
MAX_CONTROL_POINTS = 128
MAX_LOGS = 1000  # logs of one multi-log problem (data.logs)
MAX_ITERATIONS = 100_000  # IPOPT iterations
MAX_WEIGHT = 1.0e9  # a cost weight (the stiff-penalty studies use 1e6)
MIN_KNOTS = 20  # knots the initial guess needs (it finds the period of the contact normals)

# The bounds the physics is estimated within (calibrate's joint NLP, a solve with the
# physics free): c_scale (c / c(uniform pressure)), mu_c, the probe-radius offset (mm). A
# physics profile's values are refused outside them (a profile calibrate could not write);
# mu_c's and the offset's are the defaults of estimation.physics.mu_c_bounds and
# probe_offset_bounds_mm (a profile calibrated under others records them: solve.bounds)
C_SCALE_BOUNDS = (0.5, 2.0)
MU_C_BOUNDS = (0.05, 1.0)
PROBE_OFFSET_BOUNDS_MM = (-3.0, 3.0)
