# The set-up of Yu et al., "Shape and pose recovery from planar pushing" (IROS 2015):
# a 100 mm square pushed by a 5 mm-radius probe from its lower-left corner.
# Every key, with the default it has when left out (this file = the defaults); a commented
# key line is the alternative to the key above it. Units: mm and radians everywhere; keys
# ending _deg are degrees, _pct percent. `tactile-nlp keys [PREFIX]` prints each key's
# default, unit, range and doc (from tactile_nlp/config/*_settings.py, the schema).
# Override any key from the command line with --set key.path=value, e.g.
# tactile-nlp solve problems/square.yaml --out out --set estimation.motion=soft
name: square                # problem name (default: the file's stem)

# The true object: polygon or ellipse. Poses refer to the object frame, whose origin is
# the area centroid (vertices are re-centred on it).
object:
  polygon: [[-50, -50], [50, -50], [50, 50], [-50, 50]]   # >= 3 vertices [x, y] mm, CCW, once each
  # ellipse: {a: 60.0, b: 40.0, n_vertices: 64}   # instead of polygon (problems/ellipse.yaml):
  #   semi-axes a (along x) and b (along y), mm > 0, required; n_vertices (>= 8) of the
  #   polygon that stands for it
  pressure_c_scale: 1.0     # true limit-surface c = scale * c(uniform pressure), > 0; 1: uniform

# The probe is a disc.
probe:
  radius: 5.0               # mm, > 0

# Coulomb friction, each >= 0.
friction:
  mu_s: 0.25                # object-support (no effect on quasi-static motion)
  mu_c: 0.25                # probe-object

# Where the contact data comes from: a simulated push or a recorded log.
data:
  simulate:
    steps: 10000            # simulation steps, >= 2
    step_mm: 0.2            # probe travel per step, mm > 0
    push_angle_deg: 10.0    # commanded motion angle from the contact tangent, degrees [0, 90)
    start: lower-left       # probe starts in contact nearest this bounding-box corner
                            # (lower-left | lower-right | upper-left | upper-right) or [x, y] mm
    initial_pose: [0.0, 0.0, 0.0]   # true pose at t = 0: [x mm, y mm, theta rad]
    noise:                  # standard deviations >= 0; all zero = noise-free, as in the paper
      contact_mm: 0.0       # additive Gaussian noise on contact points, mm
      normal_deg: 0.0       # Gaussian rotation of the normals, degrees
      motion_pct: 0.0       # multiplicative noise on each true motion step, percent
      probe_mm: 0.0         # additive Gaussian noise on probe positions, mm
    seed: 0                 # random seed of the simulation noise, >= 0
    gaps: []                # [start_step, end_step) ranges without contact (the probe glides,
                            # nothing moves); 0 <= start < end <= steps
    # this fraction [0, 1) of contact points moved by magnitude_mm (> 0) in a random direction
    outliers: {fraction: 0.0, magnitude_mm: 20.0}
    # Every 40 steps (0: never), 4 steps push at 80 deg [0, 90) into the object: inside the
    # motion cone the contact sticks, so the data exercise the sticking and sliding branches.
    probe_pushes: {every: 40, steps: 4, angle_deg: 80.0}
  # log: contacts.csv       # instead of simulate: a contact-log CSV, relative to this file
  # logs: [push1.csv, push2.csv]   # instead of simulate and log: several logs of one object,
  #   one shape shared, each log its own poses (estimation.mode PS; docs/real-robots.md)
  first_poses: recorded     # with logs, each log's first pose: recorded (its first true_* row,
                            # held) | unknown (estimated)
  log_physics: own          # with logs, an estimated c, mu_c, probe offset: own (each log its
                            # own) | shared (one value for all logs)
  log_offset_mean: held     # with logs, each log its own free probe offset: held (their mean
                            # at estimation.physics.probe_offset_mm) | prior (priors only)

# The estimator (the NLP solved by IPOPT).
estimation:
  mode: PS                  # PS: pose and shape | P: pose only (true shape given) | S: shape
                            # only (true poses given)
  motion: hard              # hard: motion model as constraints | soft: as a cost
  prediction: integrated    # integrated: motion integrated between samples | single: one step
  subsample: 25             # keep every 25th contact (>= 1): 10000 steps -> T = 400 knots
  max_substeps: null        # integrated: k raw steps an interval in runs of k // this (null:
                            # every raw step; the coarse stage sets it, see continuation)
  control_points: 8         # N shape control points, >= 3
  weights:                  # cost weights >= 0
    D: 10.0                 # the paper's: distance,
    G: 0.5                  # normal,
    K: 1.0                  # linear motion,
    L: 10.0                 # angular motion,
    S: 1.0                  # shape
    F: 10.0                 # free space: the probe's path never overlaps the object
    V: 0.0                  # convexity of the outline (0: off)
    R: 1.0                  # size prior (logs that do not go around the object)
    c_prior: 25.0           # priors on estimated physics, 1 / sd^2: c's relative deviation
    mu_prior: 100.0         # from c_scale x c(uniform pressure); mu_c's from the believed one;
    offset_prior: 1.0       # the probe offset (mm^-2)
    gap: 1.0                # across a gap, pose change beyond the probe's travel (mm^-2)
    cone: 100.0             # contacts probe: force direction inside the friction cone (rad^-2)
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
  free_space_margin_mm: 0.5 # free space (weight F): the probe centre may come this much
                            # closer than the probe radius before it costs, mm >= 0
  friction_mu_c: null       # mu_c the estimator believes, >= 0 (null: friction.mu_c)
  contacts: fixed           # fixed: the log's contacts and normals are the measurements |
                            # probe (mode P): contact point and normal functions of the pose
                            # (the outline point closest to the probe centre); measured: the
                            # probe centre at the radius from the outline (D), the force in
                            # the friction cone around the normal (weight cone)
  cone_mu_c: null           # contacts probe: mu_c of that cone (null: the motion model's)
  cone_direction: force     # contacts probe: what the cone term measures: force | normal
                            # (the log's normals, e.g. an import's from the sensor's torque)
  cone_robust: none         # contacts probe: robust loss on the cone term (none | huber |
                            # cauchy): rows far outside the cone do not drag the pose
  cone_scale_deg: 5.0       # contacts probe: its scale (deg outside the cone)
  motion_accel_scale: null  # contacts probe: the motion term's noise grows where the probe
                            # speeds up or slows down (null: every interval alike)
  motion_still_scale: null  # contacts probe: the factor on the motion rows where the probe
                            # stands still (null: none)
  force_check_deg: 15.0     # a log with a force stream: exit 3 where the estimated centroid
                            # moves further than this off the measured force (null: no check)
  # mode P: after the solve, each contact's normal re-derived from the known outline at the
  # estimated pose, kept inside the friction cone around the log's force (force_x, force_y)
  # and solved again, `passes` times (0: the log's normals); G: the normal weight of those
  # solves; slide_mm (null: never): the probe's slip at the estimated poses that puts the
  # normal on the cone's edge; agree: only where the log's own slip side agrees
  outline_normals: {passes: 0, G: 10.0, slide_mm: null, agree: false}
  limit_surface: shape      # shape: c of the estimated shape (uniform pressure) | free: c a
                            # bounded decision variable | staged: shape first, then free
  c_bounds_scale: [0.5, 1.5]  # [lo, hi] with 0 < lo < hi: bounds of a free c relative to c
                              # of the initial shape
  # What the estimator knows of the physics; what it does not know it estimates: a bounded
  # decision variable with a weak prior (estimation.weights.*_prior) around the believed
  # value. Each: auto (data.log: staged, and free from the start too, the lower cost kept;
  # data.simulate: known) | known | free (estimated from the start) | staged (known first,
  # then estimated, warm-started). An estimate the data do not identify is held at the belief.
  physics:
    c: auto                 # limit-surface c; known: c_scale x c(uniform pressure) of the
                            # estimated shape (limit_surface free/staged frees it too)
    mu_c: auto              # probe-object friction; known: friction_mu_c or friction.mu_c
    probe_offset: known     # probe-radius offset delta, mm: contacts = probe - (r + delta) n
    c_scale: 1.0            # c believed / c(uniform pressure) of the shape, > 0: the known
                            # value or the prior mean
    mu_c_bounds: [0.05, 1.0]              # [lo, hi], 0 < lo < hi: bounds of an estimated mu_c
    probe_offset_bounds_mm: [-3.0, 3.0]   # [lo, hi], lo < hi: bounds of an estimated offset
    probe_offset_mm: 0.0    # offset believed, mm: the known value or the prior mean
    profile: null           # physics profile (tactile-nlp calibrate): c_scale, mu_c and the
                            # offset known at its values (path relative to this file)
  lift_c: false             # true: c a decision variable tied to c(shape) by one constraint
                            # (40 % fewer KKT nonzeros at T = 10,000; another path from the
                            # paper guess, so Table I's r30 row ends at 17 mm, not 0.080)
  # How the log's time line is read (tactile_nlp.timeline): a few samples without contact
  # between two contacts are a dropout, bridged by the motion model; longer, or with the
  # probe moved away, a loss: the object holds still; rows missing for longer, a gap: the
  # interval is cut, only a weak prior (weights.gap) ties its poses.
  time_line:
    max_dropout_samples: 5  # samples (absent rows or rows without contact) a dropout spans, >= 0
    max_retreat_mm: 1.0     # probe motion away from the object that makes a loss, mm >= 0
    counting: auto          # missing samples counted by spacing | lattice (jittered stamps) | auto
    max_normal_jump_deg: 45.0   # a contact whose normal jumps further from both neighbours'
                                # (which agree): a sensing glitch, a row without contact;
                                # (0, 180], 180: off
  recover: true             # an implausible main estimate (a blow-up): try a coarse and a
                            # robust restart before giving up (exit 3)
  initial_guess:
    kind: paper             # paper: circle at the origin | truth | truth+noise
    radius_mm: auto         # initial circle radius, mm > 0; auto: from the contacts alone
                            # (the paper: 30)
    # for truth+noise: standard deviations >= 0 of pose position (mm), pose angle (degrees)
    # and control points (mm)
    noise: {position_mm: 2.0, angle_deg: 2.0, shape_mm: 2.0}
    seed: 0                 # random seed of the truth+noise perturbation, >= 0
    pose: null              # the first knot's pose [x mm, y mm, theta rad] (centroid frame),
                            # e.g. vision at the start: mode P dead-reckons the guess from it,
                            # mode PS starts there
    partial_logs: true      # a log that does not go once around gets a guess that does not
                            # assume a revolution; false: the paper's guess always
    hold_pose: true         # mode P: hold the first knot at pose (measured); false: a guess
  # Coarse-to-fine start (mode PS, paper guess): with more knots than max_knots (>= 20) or
  # more control points than max_points (>= 3), a problem with at most that many is solved
  # first and its solution (interpolated, resampled) starts the requested one. max_iter
  # (>= 1) caps the coarse solve: it only has to land near the right minimum. max_substeps
  # (null or >= 1): the coarse stage's estimation.max_substeps. fine_stall_iter (null or
  # >= 1): the stage after the coarse one stops once the cost has stalled this many
  # iterations (null: the solver's own rule, 3).
  continuation: {enabled: true, max_knots: 400, max_points: 8, max_iter: 50, max_substeps: 25,
                 fine_stall_iter: 1}
  solver:
    method: ipopt           # ipopt | structured (Gauss-Newton, KKT along the pose chain; docs/speed.md)
    max_iter: 500           # maximum IPOPT iterations, >= 1
    tol: 1.0e-8             # IPOPT convergence tolerance, > 0
    linear_solver: mumps    # mumps | spral | ma27 | ma57 | ma86 | ma97 (HSL: set ipopt.hsllib)
    print_level: 0          # IPOPT verbosity 0..12
    threads: 1              # threads evaluating the model functions, 1..64 (CasADi thread map)
    ipopt: {}               # extra IPOPT options, passed through verbatim
  # Posterior covariance at the solution (tactile_nlp/posterior/uncertainty.py; result.json:
  # uncertainty, 2-sigma ellipses and bands in the figures; results/uncertainty.md).
  uncertainty:
    enabled: true           # compute it after the last stage (a few % of the solve time)
    method: robust          # robust: block sandwich + the motion model's error from the
                            # residuals (for a model that is wrong) | plain: white noise
    outline_error: false    # robust, hard motion: add a motion error by position on the
                            # outline, the same at every visit (docs/uncertainty.md: off,
                            # too wide where it fires)
    model_error: profile    # profile: widen the pose bands by the model-error level of
                            # estimation.physics.profile, if it has one (calibrate
                            # --model-error, sized on reference poses of the rig) | none
    noise:                  # sensor noise it assumes, standard deviations >= 0; null: from
                            # the residuals of the solution (variance components)
      contact_mm: null      # contact points, mm (null: from the D residuals)
      normal_deg: null      # normal directions, degrees (null: from the G residuals)
      motion_pct: null      # per-step error of the motion model, % of each step's twist
                            # component (null: robust estimates it from the residuals,
                            # plain takes none)

# The online tracker (`tactile-nlp track`): a moving window of the last knots, solved once
# per knot from the previous solution; what left the window is summarised by an arrival
# cost (README, *Online*).
online:
  window_knots: 20          # knots W in the moving window, >= 2
  solver: gn                # gn: max_iter full Gauss-Newton steps | ipopt: warm-started IPOPT
                            # | sqp: CasADi's sqpmethod with qrqp
  max_iter: 3               # iteration budget of each window solve, >= 1 (gn: exactly this many)
  start_radius_mm: 50.0     # start circle's radius, mm > 0, when initial_guess.radius_mm is auto
  start_revolutions: 1.3    # the start-up ends once the knots cover this many revolutions (>= 1,
                            # by the paper guess's period): the batch solves the data so far
  start_window_knots: 160   # the start-up's window grows (doubling from window_knots) to this
                            # many knots, >= 2: the early estimate sees every contact so far
  shape_prior_mm: 20.0      # std of the start-up's prior holding the control points at the start
                            # circle, mm > 0 (null: none); dropped when the start-up ends
  time_unit_s: 0.004        # seconds per unit of the log's t, > 0 (0.004: samples at 250 Hz)
  drift_check_deg: 5.0      # deg > 0 (null: none): at the end of a replay the batch solves the
                            # same log; a track turning further from it at any knot is exit 3
