/* tactile_track: the moving-horizon tracker's tracking phase, outside Python.
 *
 * Usage: tactile_track START_DIR SAMPLES.csv OUT_DIR
 *   START_DIR holds the tracker's state when the tracking phase began (written by
 *   `tactile-nlp export-tracker`): x.txt (window solution), p.txt (window parameters:
 *   data, weights, arrival cost), lbx.txt, ubx.txt (bounds: the gauge, a free c),
 *   state.txt ("first", "n_valid", "rows", "period", "max_dropout_samples",
 *   "max_retreat_mm" lines), rows.txt (the raw rows since the newest knot: t probe_x probe_y
 *   contact_x contact_y normal_x normal_y in_contact).
 *   SAMPLES.csv: the rest of the stream, every row (t,probe_x,probe_y,contact_x,contact_y,
 *   normal_x,normal_y,in_contact; nan contact and normal without contact; a header line).
 *   OUT_DIR/track.csv: one row per update (knot, t, x, y, theta, c, iterations,
 *   update_us, s0_x, s0_y, ...): mm, rad; written as track.csv.partial and renamed when
 *   every sample is tracked (a run that stops leaves no partial result, and an earlier
 *   track.csv in place).
 * Each knot: the window shifts (window_shift: the arrival cost of the leaving knot), the new
 * knot's raw steps (make_steps: the time line of tactile_nlp.timeline on the rows since the
 * last knot: contact steps, dropouts bridged, losses held) and predicted pose (predict) enter,
 * and Gauss-Newton
 * steps (window_gn_step, with the merit window_merit for the step length) solve it: the
 * same functions, the same loop as tactile_nlp.window_solvers.GaussNewtonSolver.
 * Exit code: 0 done, 2 bad input (a gap, which the window cannot take; a spacing further
 * than 0.45 period from whole: the Python tracker then counts on a lattice), 1 error. */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>

#include "tactile_track.h"

static int stop(int code); /* a failed run's exit code, its partial track.csv removed */

typedef int (*eval_fn)(const casadi_real **, casadi_real **, casadi_int *, casadi_real *, int);
typedef int (*work_fn)(casadi_int *, casadi_int *, casadi_int *, casadi_int *);

static const casadi_real **g_arg;
static casadi_real **g_res;
static casadi_int *g_iw;
static casadi_real *g_w;

static void grow(casadi_int *s, work_fn work) {
  casadi_int a[4];
  work(&a[0], &a[1], &a[2], &a[3]);
  for (int i = 0; i < 4; ++i)
    if (a[i] > s[i]) s[i] = a[i];
}

static void *need(void *p) {
  if (!p) {
    fprintf(stderr, "tactile_track: out of memory\n");
    exit(stop(1));
  }
  return p;
}

static void alloc_work(void) {
  casadi_int s[4] = {0, 0, 0, 0};
  grow(s, window_gn_step_work);
  grow(s, window_merit_work);
  grow(s, window_shift_work);
  grow(s, predict_work);
  grow(s, shape_c_work);
  g_arg = need(calloc((size_t)s[0] + 1, sizeof *g_arg));
  g_res = need(calloc((size_t)s[1] + 1, sizeof *g_res));
  g_iw = need(calloc((size_t)s[2] + 1, sizeof *g_iw));
  g_w = need(calloc((size_t)s[3] + 1, sizeof *g_w));
}

/* f(in...) -> out...; a failed evaluation is fatal */
static void call(eval_fn f, const char *name, int n_in, const double **in, int n_out,
                 double **out) {
  for (int i = 0; i < n_in; ++i) g_arg[i] = in[i];
  for (int i = 0; i < n_out; ++i) g_res[i] = out[i];
  if (f(g_arg, g_res, g_iw, g_w, 0)) {
    fprintf(stderr, "tactile_track: evaluation of %s failed\n", name);
    exit(stop(1));
  }
}

static double *read_vector(const char *dir, const char *name, int n) {
  char path[4096];
  snprintf(path, sizeof path, "%s/%s", dir, name);
  FILE *f = fopen(path, "r");
  if (!f) {
    fprintf(stderr, "tactile_track: %s: %s\n", path, strerror(errno));
    exit(2);
  }
  double *v = need(calloc((size_t)n + 1, sizeof *v));
  char tok[64];
  for (int i = 0; i < n; ++i) {
    if (fscanf(f, "%63s", tok) != 1) {
      fprintf(stderr, "tactile_track: %s: expected %d numbers, found %d\n", path, n, i);
      exit(2);
    }
    v[i] = strtod(tok, NULL); /* accepts inf, -inf */
  }
  fclose(f);
  return v;
}

static double state_value(const char *dir, const char *key) {
  char path[4096], name[64];
  double v;
  snprintf(path, sizeof path, "%s/state.txt", dir);
  FILE *f = fopen(path, "r");
  if (!f) {
    fprintf(stderr, "tactile_track: %s: %s\n", path, strerror(errno));
    exit(2);
  }
  while (fscanf(f, "%63s %lf", name, &v) == 2)
    if (!strcmp(name, key)) {
      fclose(f);
      return v;
    }
  fprintf(stderr, "tactile_track: %s: no line '%s'\n", path, key);
  exit(2);
}

/* the window */
static double x[TRK_N_X], p[TRK_N_P], lbx[TRK_N_X], ubx[TRK_N_X], fixed_[TRK_N_X];
static int first, n_valid;
/* raw rows since the newest knot (the open interval), 8 values each (in_contact last) */
static double rows[TRK_MAX_ROWS][8];
static int n_rows, on_rows; /* rows, and rows in contact after the first */
static double period, max_retreat;
static int max_dropout;

static double *pose(int j) { return x + TRK_POSE_OFFSET + 3 * j; }

static double shape_c_of(void) {
  if (TRK_X_C >= 0) return x[TRK_X_C];
  double c;
  const double *in[1] = {x};
  double *out[1] = {&c};
  call(shape_c, "shape_c", 1, in, 1, out);
  return p[TRK_P_C_SCALE] * c; /* c tied to the shape: the believed c_scale x c(shape) */
}

/* The arrival cost of the leaving first knot, then everything moves one knot down. */
static void shift(void) {
  double r[TRK_K * TRK_K], off[TRK_K], gauge = first == 0 ? TRK_GAUGE_WEIGHT : 0.0;
  const double *in[3] = {x, p, &gauge};
  double *out[2] = {r, off};
  call(window_shift, "window_shift", 3, in, 2, out);
  memcpy(p + TRK_P_ARRIVAL_R, r, sizeof r);
  memcpy(p + TRK_P_ARRIVAL_OFFSET, off, sizeof off);
  memmove(pose(0), pose(1), sizeof(double) * 3 * (TRK_W - 1));
  memmove(p + TRK_P_OBS, p + TRK_P_OBS + 4, sizeof(double) * 4 * (TRK_W - 1));
  memmove(p + TRK_P_KNOT_SCALE, p + TRK_P_KNOT_SCALE + 1, sizeof(double) * (TRK_W - 1));
  memmove(p + TRK_P_STEPS, p + TRK_P_STEPS + 6 * TRK_STEPS,
          sizeof(double) * 6 * TRK_STEPS * (TRK_W - 2));
  first += 1;
  n_valid -= 1;
  if (first == 1) { /* the gauge (theta of knot 0) left with it */
    lbx[TRK_POSE_OFFSET + 2] = -INFINITY;
    ubx[TRK_POSE_OFFSET + 2] = INFINITY;
  }
}

/* The raw steps of the rows since the last knot into steps (6 TRK_STEPS, padded), as
 * tactile_nlp.formulation.raw_steps makes them from tactile_nlp.timeline's kinds: a contact
 * interval one step (its contact, the bisector of its normals, the probe step); a dropout
 * (at most max_dropout samples without contact, the probe not backed away by more than
 * max_retreat) one step a sample period, contact and normal interpolated between the two
 * contacts, the probe's displacement split; a loss nothing. Returns the steps, or -1 if
 * they do not fit the window. */
static int make_steps(double *steps) {
  static double lattice[TRK_MAX_ROWS];
  static int periods[TRK_MAX_ROWS];
  int m = 0;
  lattice[0] = 0.0;
  for (int i = 0; i + 1 < n_rows; ++i) {
    int c = (int)rint((rows[i + 1][0] - rows[i][0]) / period);
    periods[i] = c < 1 ? 1 : c;
    lattice[i + 1] = lattice[i] + periods[i];
  }
  for (int a = 0, b = 1; b < n_rows; ++b) {
    if (rows[b][7] == 0.0) continue;
    const double *ra = rows[a], *rb = rows[b];
    if (b == a + 1 && periods[a] == 1) { /* a contact interval */
      if (m >= TRK_STEPS) return -1;
      double sx = ra[5] + rb[5], sy = ra[6] + rb[6], len = sqrt(sx * sx + sy * sy);
      double st[6] = {ra[3], ra[4], sx / len, sy / len, rb[1] - ra[1], rb[2] - ra[2]};
      memcpy(steps + 6 * m++, st, sizeof st);
    } else {
      int missing = (int)(lattice[b] - lattice[a]) - 1;
      double retreat = 0.0;
      for (int i = a + 1; i < b; ++i) {
        double d = (rows[i][1] - ra[1]) * ra[5] + (rows[i][2] - ra[2]) * ra[6];
        if (d > retreat) retreat = d;
      }
      if (missing <= max_dropout && retreat <= max_retreat) { /* a dropout: bridged */
        double span = lattice[b] - lattice[a];
        for (int i = a; i < b; ++i)
          for (int k = 0; k < periods[i]; ++k) {
            if (m >= TRK_STEPS) return -1;
            double u = lattice[i] + k, fc = (u - lattice[a]) / span;
            double fn = (u + 0.5 - lattice[a]) / span;
            double nx = ra[5] + fn * (rb[5] - ra[5]), ny = ra[6] + fn * (rb[6] - ra[6]);
            double len = hypot(nx, ny);
            if (len > 1e-9) {
              nx /= len;
              ny /= len;
            } else {
              nx = ra[5];
              ny = ra[6];
            }
            double st[6] = {ra[3] + fc * (rb[3] - ra[3]), ra[4] + fc * (rb[4] - ra[4]), nx, ny,
                            (rows[i + 1][1] - rows[i][1]) / periods[i],
                            (rows[i + 1][2] - rows[i][2]) / periods[i]};
            memcpy(steps + 6 * m++, st, sizeof st);
          }
      } /* else a loss: nothing pushes (a gap was refused when its row came) */
    }
    a = b;
  }
  for (int k = m; k < TRK_STEPS; ++k) { /* padding: no probe displacement, no motion */
    double pad[6] = {0.0, 0.0, 1.0, 0.0, 0.0, 0.0};
    memcpy(steps + 6 * k, pad, sizeof pad);
  }
  return m;
}

/* A knot at the last raw row: its data, its predicted pose. Returns 0, or -1 if its raw
 * steps do not fit the window. */
static int add_knot(void) {
  double steps[6 * TRK_STEPS];
  if (make_steps(steps) < 0) return -1;
  if (n_valid == TRK_W) shift();
  int j = n_valid; /* the new knot's place in the window */
  memcpy(p + TRK_P_STEPS + 6 * TRK_STEPS * (j - 1), steps, sizeof steps);
  double c = shape_c_of(), mu = p[TRK_P_MU], q[3];
  const double *pin[4] = {pose(j - 1), &c, &mu, steps};
  double *pout[1] = {q};
  call(predict, "predict", 4, pin, 1, pout);
  for (int k = j; k < TRK_W; ++k) { /* the new knot, and the padding after it */
    memcpy(pose(k), q, sizeof q);
    memcpy(p + TRK_P_OBS + 4 * k, &rows[n_rows - 1][3], sizeof(double) * 4);
  }
  p[TRK_P_KNOT_SCALE + j] = 1.0;
  n_valid += 1;
  return 0;
}

static double clip(double v, double lo, double hi) { return v < lo ? lo : (v > hi ? hi : v); }

/* At most TRK_MAX_ITER Gauss-Newton steps, each of the first length of TRK_LINE_SEARCH that
 * lowers the merit f + nu |g|_1 (none: stop). Returns the steps taken. */
static int solve(void) {
  static const double alphas[] = TRK_LINE_SEARCH;
  double dx[TRK_N_X], xt[TRK_N_X], f0, g1, nu, ft, gt, gi;
  int taken = 0;
  for (int i = 0; i < TRK_N_X; ++i) {
    x[i] = clip(x[i], lbx[i], ubx[i]);
    fixed_[i] = lbx[i] == ubx[i];
  }
  for (int it = 0; it < TRK_MAX_ITER; ++it) {
    const double *in[3] = {x, p, fixed_};
    double *out[4] = {dx, &f0, &g1, &nu};
    call(window_gn_step, "window_gn_step", 3, in, 4, out);
    int found = 0;
    for (size_t a = 0; a < sizeof alphas / sizeof alphas[0] && !found; ++a) {
      for (int i = 0; i < TRK_N_X; ++i) xt[i] = clip(x[i] + alphas[a] * dx[i], lbx[i], ubx[i]);
      const double *min[2] = {xt, p};
      double *mout[3] = {&ft, &gt, &gi};
      call(window_merit, "window_merit", 2, min, 3, mout);
      if (ft + nu * gt < f0 + nu * g1) {
        memcpy(x, xt, sizeof x);
        found = 1;
        taken += 1;
      }
    }
    if (!found) break;
  }
  return taken;
}

static double now_us(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return 1e6 * (double)ts.tv_sec + 1e-3 * (double)ts.tv_nsec;
}

static FILE *out_file = NULL;  /* the partial track.csv, removed where the run fails */
static char out_partial[4096];

/* The exit code ``code`` of a run that stops: its partial output removed. */
static int stop(int code) {
  if (out_file) {
    fclose(out_file);
    out_file = NULL;
    remove(out_partial);
  }
  return code;
}

int main(int argc, char **argv) {
  if (argc != 4) {
    fprintf(stderr, "usage: %s START_DIR SAMPLES.csv OUT_DIR\n", argv[0]);
    return 2;
  }
  const char *start = argv[1];
  alloc_work();
  double *v = read_vector(start, "x.txt", TRK_N_X);
  memcpy(x, v, sizeof x);
  v = read_vector(start, "p.txt", TRK_N_P);
  memcpy(p, v, sizeof p);
  v = read_vector(start, "lbx.txt", TRK_N_X);
  memcpy(lbx, v, sizeof lbx);
  v = read_vector(start, "ubx.txt", TRK_N_X);
  memcpy(ubx, v, sizeof ubx);
  first = (int)state_value(start, "first");
  n_valid = (int)state_value(start, "n_valid");
  n_rows = (int)state_value(start, "rows");
  period = state_value(start, "period");
  max_dropout = (int)state_value(start, "max_dropout_samples");
  max_retreat = state_value(start, "max_retreat_mm");
  if (n_rows < 1 || n_rows >= TRK_MAX_ROWS || !(period > 0)) {
    fprintf(stderr, "tactile_track: %s/state.txt: rows %d not in 1..%d or period %g\n", start,
            n_rows, TRK_MAX_ROWS - 1, period);
    return 2;
  }
  v = read_vector(start, "rows.txt", 8 * n_rows);
  on_rows = 0;
  for (int i = 0; i < n_rows; ++i) {
    memcpy(rows[i], v + 8 * i, sizeof rows[i]);
    if (i > 0 && rows[i][7] != 0.0) on_rows += 1;
  }

  FILE *in = fopen(argv[2], "r");
  if (!in) {
    fprintf(stderr, "tactile_track: %s: %s\n", argv[2], strerror(errno));
    return 2;
  }
  mkdir(argv[3], 0777);
  char path[4096], line[4096];
  snprintf(path, sizeof path, "%s/track.csv", argv[3]);
  snprintf(out_partial, sizeof out_partial, "%s/track.csv.partial", argv[3]);
  FILE *out = fopen(out_partial, "w");
  if (!out) {
    fprintf(stderr, "tactile_track: %s: %s\n", out_partial, strerror(errno));
    return 1;
  }
  out_file = out;
  fprintf(out, "knot,t,x,y,theta,c,iterations,update_us");
  for (int i = 0; i < TRK_N; ++i) fprintf(out, ",s%d_x,s%d_y", i, i);
  fprintf(out, "\n");
  long line_no = 1;
  if (!fgets(line, sizeof line, in)) return stop(2); /* header */
  while (fgets(line, sizeof line, in)) {
    double r[8];
    line_no += 1;
    if (sscanf(line, "%lf,%lf,%lf,%lf,%lf,%lf,%lf,%lf", &r[0], &r[1], &r[2], &r[3], &r[4],
               &r[5], &r[6], &r[7]) != 8) {
      fprintf(stderr, "tactile_track: %s, line %ld: expected 8 numbers\n", argv[2], line_no);
      return stop(2);
    }
    double ratio = (r[0] - rows[n_rows - 1][0]) / period;
    int samples = (int)rint(ratio);
    if (samples - 1 > max_dropout) {
      fprintf(stderr, "tactile_track: %s, line %ld: a contact gap (t %g after %g, %d samples "
              "missing): it cuts the interval, which the exported window cannot take; track in "
              "Python\n", argv[2], line_no, r[0], rows[n_rows - 1][0], samples - 1);
      return stop(2);
    }
    if (fabs(ratio - (samples < 1 ? 1 : samples)) > 0.45) {
      fprintf(stderr, "tactile_track: %s, line %ld: a spacing of %.3g periods: stamps "
              "jittered this much are counted on a lattice; track in Python\n", argv[2],
              line_no, ratio);
      return stop(2);
    }
    if (n_rows >= TRK_MAX_ROWS) {
      fprintf(stderr, "tactile_track: %s, line %ld: more than %d rows between two knots\n",
              argv[2], line_no, TRK_MAX_ROWS);
      return stop(2);
    }
    memcpy(rows[n_rows++], r, sizeof r);
    if (r[7] != 0.0) on_rows += 1;
    if (on_rows < TRK_S) continue;
    double t0 = now_us();
    if (add_knot()) {
      fprintf(stderr, "tactile_track: %s, line %ld: the knot interval has more raw steps than "
              "the window's %d\n", argv[2], line_no, TRK_STEPS);
      return stop(2);
    }
    int it = solve();
    double us = now_us() - t0;
    const double *q = pose(n_valid - 1);
    fprintf(out, "%d,%.17g,%.17g,%.17g,%.17g,%.17g,%d,%.1f", first + n_valid - 1, r[0], q[0],
            q[1], q[2], shape_c_of(), it, us);
    for (int i = 0; i < TRK_N; ++i) fprintf(out, ",%.17g,%.17g", x[i], x[TRK_N + i]);
    fprintf(out, "\n");
    memcpy(rows[0], rows[n_rows - 1], sizeof rows[0]);
    n_rows = 1;
    on_rows = 0;
  }
  out_file = NULL;
  if (fclose(out) != 0 || rename(out_partial, path) != 0) {
    fprintf(stderr, "tactile_track: %s: %s\n", path, strerror(errno));
    remove(out_partial);
    return 1;
  }
  fclose(in);
  return 0;
}
