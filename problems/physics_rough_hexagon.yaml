# A rough contact log of hexagon.yaml's object from the MuJoCo engine (benchmarks/physics_rough.py):
# 17745 rows at 50 Hz (t in s, stamps jittered by up to +-0.45 period), probe at 2 mm/s,
# 256 contact flicker events (255 absent rows, 285 rows without contact), 413 engine samples without contact;
# rim-heavy support: the engine's c = 39.18 mm = 1.120 x uniform pressure's. Details: physics_rough/hexagon.json.
# An irregular convex hexagon (unequal sides, 52-76 mm) pushed by a 5 mm-radius probe.
# Same set-up as square.yaml otherwise. Units: mm and radians; _deg keys are degrees.
name: physics_rough_hexagon

# The true object. Vertices are listed counter-clockwise in mm; they are re-centred so that
# the area centroid is the object-frame origin (poses refer to that frame).
object:
  polygon: [[-40, -45], [25, -50], [60, -5], [40, 40], [-10, 55], [-55, 15]]   # CCW
  # True limit-surface constant = pressure_c_scale * c(uniform pressure). 1.0: uniform.
  pressure_c_scale: 1.1202   # the engine's measured c / uniform pressure's

# The probe is a disc of this radius (mm).
probe:
  radius: 5.0

# Coulomb friction: mu_s object-support (no effect on quasi-static motion), mu_c probe-object.
friction:
  mu_s: 0.25
  mu_c: 0.25

# The contact data: a contact-log CSV relative to this file (the engine's, roughened:
# see physics_rough/hexagon.json).
data:
  log: physics_rough/hexagon.csv

# The estimator (the NLP solved by IPOPT).
estimation:
  mode: PS                  # PS: pose and shape | P: pose only | S: shape only
  motion: hard              # motion model as hard constraints or soft cost
  prediction: integrated    # integrated | single
  subsample: 44             # 17745 rows -> about 400 knots
  control_points: 8         # N shape control points
  weights: {D: 10.0, G: 0.5, K: 1.0, L: 10.0, S: 1.0}   # cost weights, as in the paper
  softmin:
    kind: weighted          # weighted | logsumexp
    temperature_mm: 0.3     # smoothing of the distance to the nearest edge, mm
  hessian: gauss-newton     # gauss-newton | exact
  robust: none              # none | huber | soft_l1
  robust_scale: 1.0         # robust-loss scale (mm for D, unit-normal units for G)
  probe_radius: null        # radius the estimator believes, mm (null: probe.radius)
  friction_mu_c: null       # mu_c the estimator believes (null: friction.mu_c)
  limit_surface: shape      # c from the estimated shape (uniform pressure) | free
  c_bounds_scale: [0.5, 1.5]  # bounds of a free c relative to c of the initial shape
  initial_guess:
    kind: paper             # paper: circle at the origin | truth | truth+noise
    radius_mm: auto         # initial circle radius, mm; auto: from the data (the paper: 30)
    noise: {position_mm: 2.0, angle_deg: 2.0, shape_mm: 2.0}   # for truth+noise
    seed: 0
  solver:
    max_iter: 500
    tol: 1.0e-8
    linear_solver: mumps
    print_level: 0          # IPOPT verbosity 0..12
    threads: 1              # threads evaluating the model functions (CasADi thread map)
    ipopt: {}               # extra IPOPT options, passed through verbatim
