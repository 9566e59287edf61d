# A rough contact log of square.yaml's object from the MuJoCo engine (benchmarks/physics_rough.py):
# 17753 rows at 50 Hz (t in s, stamps jittered by up to +-0.45 period), probe at 2 mm/s,
# 248 contact flicker events (247 absent rows, 296 rows without contact), 0 engine samples without contact;
# rim-heavy support: the engine's c = 43.28 mm = 1.131 x uniform pressure's. Details: physics_rough/square.json.
# The set-up of Yu et al., "Shape and pose recovery from planar pushing" (IROS 2015):
# a 100 mm square pushed by a 5 mm-radius probe from its lower-left corner.
# Every key, with the default it has when left out (this file = the defaults); a commented
# key line is the alternative to the key above it. Units: mm and radians everywhere; keys
# ending _deg are degrees, _pct percent. `tactile-nlp keys [PREFIX]` prints each key's
# default, unit, range and doc (from tactile_nlp/config/*_settings.py, the schema).
# Override any key from the command line with --set key.path=value, e.g.
# tactile-nlp solve problems/square.yaml --out out --set estimation.motion=soft
name: physics_rough_square

# The true object: polygon or ellipse. Poses refer to the object frame, whose origin is
# the area centroid (vertices are re-centred on it).
object:
  polygon: [[-50, -50], [50, -50], [50, 50], [-50, 50]]   # >= 3 vertices [x, y] mm, CCW, once each
  # ellipse: {a: 60.0, b: 40.0, n_vertices: 64}   # instead of polygon (problems/ellipse.yaml):
  #   semi-axes a (along x) and b (along y), mm > 0, required; n_vertices (>= 8) of the
  #   polygon that stands for it
  pressure_c_scale: 1.1313   # the engine's measured c / uniform pressure's

# The probe is a disc.
probe:
  radius: 5.0               # mm, > 0

# Coulomb friction, each >= 0.
friction:
  mu_s: 0.25                # object-support (no effect on quasi-static motion)
  mu_c: 0.25                # probe-object

# Where the contact data comes from: a simulated push or a recorded log.
data:
  log: physics_rough/square.csv

# The estimator (the NLP solved by IPOPT).
estimation:
  mode: PS                  # PS: pose and shape | P: pose only (true shape given) | S: shape
                            # only (true poses given)
  motion: hard              # hard: motion model as constraints | soft: as a cost
  prediction: integrated    # integrated: motion integrated between samples | single: one step
  subsample: 44             # 17753 rows -> about 400 knots
  control_points: 8         # N shape control points, >= 3
  weights:                  # cost weights >= 0
    D: 10.0                 # the paper's: distance,
    G: 0.5                  # normal,
    K: 1.0                  # linear motion,
    L: 10.0                 # angular motion,
    S: 1.0                  # shape
    c_prior: 25.0           # priors on estimated physics, 1 / sd^2: c's relative deviation
    mu_prior: 100.0         # from c_scale x c(uniform pressure); mu_c's from the believed one;
    offset_prior: 1.0       # the probe offset (mm^-2)
    gap: 1.0                # across a gap, pose change beyond the probe's travel (mm^-2)
  softmin:
    kind: weighted          # weighted: never below the true distance | logsumexp: biased low
                            # at ties
    temperature_mm: 0.3     # smoothing of the distance to the nearest edge, mm > 0
  hessian: gauss-newton     # gauss-newton | exact
  robust: none              # robust loss on the D and G residuals: none | huber | soft_l1
  robust_scale: 1.0         # robust-loss scale > 0 (mm for D, unit-normal units for G)
  probe_radius: null        # radius the estimator believes, mm > 0 (null: probe.radius); when
                            # set, contacts are re-derived as probe centre - radius * normal
  # Refine that radius by the solve's cost: golden section over +-half_width_mm (> 0), one
  # warm-started solve per radius tried, to a bracket of tol_mm (> 0; results/imperfect.md).
  probe_radius_search: {enabled: false, half_width_mm: 1.0, tol_mm: 0.1}
  friction_mu_c: null       # mu_c the estimator believes, >= 0 (null: friction.mu_c)
  limit_surface: shape      # shape: c of the estimated shape (uniform pressure) | free: c a
                            # bounded decision variable | staged: shape first, then free
  c_bounds_scale: [0.5, 1.5]  # [lo, hi] with 0 < lo < hi: bounds of a free c relative to c
                              # of the initial shape
  # What the estimator knows of the physics; what it does not know it estimates: a bounded
  # decision variable with a weak prior (estimation.weights.*_prior) around the believed
  # value. Each: auto (staged for data.log, known for data.simulate) | known | staged (known
  # first, then estimated, warm-started) | free (estimated from the start).
  physics:
    c: auto                 # limit-surface c; known: c_scale x c(uniform pressure) of the
                            # estimated shape (limit_surface free/staged frees it too)
    mu_c: auto              # probe-object friction; known: friction_mu_c or friction.mu_c
    probe_offset: known     # probe-radius offset delta, mm: contacts = probe - (r + delta) n
    c_scale: 1.0            # c believed / c(uniform pressure) of the shape, > 0: the known
                            # value or the prior mean
    mu_c_bounds: [0.05, 1.0]              # [lo, hi], 0 < lo < hi: bounds of an estimated mu_c
    probe_offset_bounds_mm: [-3.0, 3.0]   # [lo, hi], lo < hi: bounds of an estimated offset
  # How the log's time line is read (tactile_nlp.timeline): a few samples without contact
  # between two contacts are a dropout, bridged by the motion model; longer, or with the
  # probe moved away, a loss: the object holds still; rows missing for longer, a gap: the
  # interval is cut, only a weak prior (weights.gap) ties its poses.
  time_line:
    max_dropout_samples: 5  # samples (absent rows or rows without contact) a dropout spans, >= 0
    max_retreat_mm: 1.0     # probe motion away from the object that makes a loss, mm >= 0
    counting: auto          # missing samples counted by spacing | lattice (jittered stamps) | auto
  initial_guess:
    kind: paper             # paper: circle at the origin | truth | truth+noise
    radius_mm: auto         # initial circle radius, mm > 0; auto: from the contacts alone
                            # (the paper: 30)
    # for truth+noise: standard deviations >= 0 of pose position (mm), pose angle (degrees)
    # and control points (mm)
    noise: {position_mm: 2.0, angle_deg: 2.0, shape_mm: 2.0}
    seed: 0                 # random seed of the truth+noise perturbation, >= 0
    pose: null              # the first knot's pose for a guess, [x mm, y mm, theta rad];
                            # used by mode P/PS guesses when given
  # Coarse-to-fine start (mode PS, paper guess): with more knots than max_knots (>= 20) or
  # more control points than max_points (>= 3), a problem with at most that many is solved
  # first and its solution (interpolated, resampled) starts the requested one. max_iter
  # (>= 1) caps the coarse solve: it only has to land near the right minimum.
  continuation: {enabled: true, max_knots: 400, max_points: 8, max_iter: 50}
  solver:
    max_iter: 500           # maximum IPOPT iterations, >= 1
    tol: 1.0e-8             # IPOPT convergence tolerance, > 0
    linear_solver: mumps    # mumps | spral | ma27 | ma57 | ma86 | ma97 (HSL: set ipopt.hsllib)
    print_level: 0          # IPOPT verbosity 0..12
    threads: 1              # threads evaluating the model functions, 1..64 (CasADi thread map)
    ipopt: {}               # extra IPOPT options, passed through verbatim
