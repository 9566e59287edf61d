# A rough contact log of square.yaml's object from the MuJoCo engine (benchmarks/physics_rough.py):
# 11809 rows at 100 Hz (t in s, stamps jittered by up to +-0.45 period), probe at 6 mm/s,
# 163 contact flicker events (191 absent rows, 170 rows without contact), 0 engine samples without contact;
# rim-heavy support: the engine's c = 43.28 mm = 1.131 x uniform pressure's. Details: physics_rough/square.json.
# The set-up of Yu et al., "Shape and pose recovery from planar pushing" (IROS 2015):
# a 100 mm square pushed by a 5 mm-radius probe from its lower-left corner.
# Units: mm and radians everywhere; keys ending _deg are degrees, _pct percent.
# Override any key from the command line with --set key.path=value, e.g.
# tactile-nlp solve problems/square.yaml --out out --set estimation.motion=soft
name: physics_rough_square

# The true object. Vertices are listed counter-clockwise in mm; they are re-centred so that
# the area centroid is the object-frame origin (poses refer to that frame).
object:
  polygon: [[-50, -50], [50, -50], [50, 50], [-50, 50]]
  # instead of polygon: ellipse: {a: 60.0, b: 40.0, n_vertices: 64}  (semi-axes mm, and the
  # vertex count of the polygon that stands for it; see problems/ellipse.yaml)
  # True limit-surface constant = pressure_c_scale * c(uniform pressure). 1.0: uniform.
  pressure_c_scale: 1.1313   # the engine's measured c / uniform pressure's

# The probe is a disc of this radius (mm).
probe:
  radius: 5.0

# Coulomb friction: mu_s object-support (no effect on quasi-static motion), mu_c probe-object.
friction:
  mu_s: 0.25
  mu_c: 0.25

# The contact data: a contact-log CSV relative to this file (the engine's, roughened:
# see physics_rough/square.json).
data:
  log: physics_rough/square.csv

# The estimator (the NLP solved by IPOPT).
estimation:
  mode: PS                  # PS: pose and shape | P: pose only | S: shape only
  motion: hard              # motion model as hard constraints or soft cost
  prediction: integrated    # integrated | single
  subsample: 30             # 11809 rows -> about 400 knots
  control_points: 8         # N shape control points
  weights: {D: 10.0, G: 0.5, K: 1.0, L: 10.0, S: 1.0}   # cost weights, as in the paper
  softmin:
    kind: weighted          # weighted | logsumexp
    temperature_mm: 0.3     # smoothing of the distance to the nearest edge, mm
  hessian: gauss-newton     # gauss-newton | exact
  robust: none              # none | huber | soft_l1
  robust_scale: 1.0         # robust-loss scale (mm for D, unit-normal units for G)
  probe_radius: null        # radius the estimator believes, mm (null: probe.radius); when
                            # set, contacts are re-derived as probe centre - radius * normal
  # Refine that radius by the solve's cost: golden section over +-half_width_mm, one
  # warm-started solve per radius tried, to a bracket of tol_mm (results/imperfect.md).
  probe_radius_search: {enabled: false, half_width_mm: 1.0, tol_mm: 0.1}
  friction_mu_c: null       # mu_c the estimator believes (null: friction.mu_c)
  limit_surface: shape      # shape: c of the estimated shape (uniform pressure) | free: c a
                            # bounded decision variable | staged: shape first, then free
  c_bounds_scale: [0.5, 1.5]  # bounds of a free c relative to c of the initial shape
  initial_guess:
    kind: paper             # paper: circle at the origin | truth | truth+noise
    radius_mm: auto         # initial circle radius, mm; auto: from the data (the paper: 30)
    noise: {position_mm: 2.0, angle_deg: 2.0, shape_mm: 2.0}   # for truth+noise
    seed: 0                 # random seed of the truth+noise perturbation
  # Coarse-to-fine start (mode PS, paper guess): with more knots than max_knots or more
  # control points than max_points, a problem with at most that many is solved first and
  # its solution (interpolated, resampled) starts the requested one. max_iter caps the
  # coarse solve: it only has to land near the right minimum.
  continuation: {enabled: true, max_knots: 400, max_points: 8, max_iter: 50}
  solver:
    max_iter: 500
    tol: 1.0e-8
    linear_solver: mumps
    print_level: 0          # IPOPT verbosity 0..12
    threads: 1              # threads evaluating the model functions (CasADi thread map)
    ipopt: {}               # extra IPOPT options, passed through verbatim
