/* tactile_solve: solve the exported tactile NLP with IPOPT, outside Python.
 *
 * Usage: tactile_solve INPUT_DIR OUT_DIR
 *   INPUT_DIR holds x0.txt lbx.txt ubx.txt lbg.txt ubg.txt p.txt knots.txt (one number per
 *   line; p is precomputed by `tactile-nlp export` from the contact log) and
 *   ipopt_options.txt (lines "name int|num|str value").
 *   OUT_DIR receives shape.csv (point,x,y; mm, object frame), poses.csv (knot,x,y,theta;
 *   mm, rad), x.txt (the raw solution vector) and status.txt.
 * The NLP functions f, grad f, g, jac g and the Hessian of the Lagrangian are the CasADi
 * generated ones in libtactile_nlp.so (the same library `tactile-nlp solve --compiled` loads);
 * IPOPT is driven through its C interface (libipopt.so from the casadi wheel).
 * Exit code: 0 converged, 3 IPOPT did not converge, 1 error. */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include <coin-or/IpStdCInterface.h>

#include "tactile_nlp.h"

typedef int (*oracle_fn)(const casadi_real **, casadi_real **, casadi_int *, casadi_real *, int);

/* One work space large enough for every oracle function (single-threaded). */
static const casadi_real **g_arg;
static casadi_real **g_res;
static casadi_int *g_iw;
static casadi_real *g_w;
static const double *g_p;
static int g_iter = -1;

static void grow(casadi_int *a, casadi_int *r, casadi_int *i, casadi_int *w,
                 int (*work)(casadi_int *, casadi_int *, casadi_int *, casadi_int *)) {
  casadi_int sa, sr, si, sw;
  work(&sa, &sr, &si, &sw);
  if (sa > *a) *a = sa;
  if (sr > *r) *r = sr;
  if (si > *i) *i = si;
  if (sw > *w) *w = sw;
}

static void alloc_work(void) {
  casadi_int a = 0, r = 0, i = 0, w = 0;
  grow(&a, &r, &i, &w, nlp_f_work);
  grow(&a, &r, &i, &w, nlp_grad_f_work);
  grow(&a, &r, &i, &w, nlp_g_work);
  grow(&a, &r, &i, &w, nlp_jac_g_work);
  grow(&a, &r, &i, &w, nlp_hess_l_work);
  g_arg = calloc((size_t)a + 1, sizeof *g_arg);
  g_res = calloc((size_t)r + 1, sizeof *g_res);
  g_iw = calloc((size_t)i + 1, sizeof *g_iw);
  g_w = calloc((size_t)w + 1, sizeof *g_w);
  if (!g_arg || !g_res || !g_iw || !g_w) {
    fprintf(stderr, "tactile_solve: out of memory\n");
    exit(1);
  }
}

static bool call(oracle_fn f, const double *x, const double *in2, const double *in3,
                 double *out0, double *out1) {
  g_arg[0] = x;
  g_arg[1] = g_p;
  g_arg[2] = in2;
  g_arg[3] = in3;
  g_res[0] = out0;
  g_res[1] = out1;
  return f(g_arg, g_res, g_iw, g_w, 0) == 0;
}

static bool eval_f(ipindex n, ipnumber *x, bool new_x, ipnumber *obj, UserDataPtr u) {
  (void)n; (void)new_x; (void)u;
  return call(nlp_f, x, NULL, NULL, obj, NULL);
}

static bool eval_grad_f(ipindex n, ipnumber *x, bool new_x, ipnumber *grad, UserDataPtr u) {
  (void)n; (void)new_x; (void)u;
  return call(nlp_grad_f, x, NULL, NULL, NULL, grad);
}

static bool eval_g(ipindex n, ipnumber *x, bool new_x, ipindex m, ipnumber *g, UserDataPtr u) {
  (void)n; (void)new_x; (void)m; (void)u;
  return call(nlp_g, x, NULL, NULL, g, NULL);
}

/* CasADi compressed-column pattern -> IPOPT triplets, entries in CasADi's order. The Hessian
 * pattern is CasADi's upper triangle, passed as is, as CasADi's own IPOPT interface does (IPOPT
 * accepts either triangle; the same order keeps the iterates bit-identical to Python's).
 * Generated code writes a dense pattern in CasADi's compact form {nrow, ncol, 1} (a 1 where
 * colind[0], always 0 otherwise, would be): a Jacobian with no rows (mode P, soft motion: no
 * constraints) or a 1 x 1 Hessian. */
static int is_dense(const casadi_int *sp) { return sp[2] == 1; }

static casadi_int pattern_nnz(const casadi_int *sp) {
  return is_dense(sp) ? sp[0] * sp[1] : sp[2 + sp[1]];
}

static void triplets(const casadi_int *sp, ipindex *irow, ipindex *jcol) {
  casadi_int nrow = sp[0], ncol = sp[1];
  if (is_dense(sp)) { /* column-major, as CasADi stores a dense matrix's nonzeros */
    for (casadi_int c = 0; c < ncol; ++c)
      for (casadi_int r = 0; r < nrow; ++r) {
        irow[c * nrow + r] = (ipindex)r;
        jcol[c * nrow + r] = (ipindex)c;
      }
    return;
  }
  const casadi_int *colind = sp + 2, *row = sp + 2 + ncol + 1;
  for (casadi_int c = 0; c < ncol; ++c)
    for (casadi_int k = colind[c]; k < colind[c + 1]; ++k) {
      irow[k] = (ipindex)row[k];
      jcol[k] = (ipindex)c;
    }
}

static bool eval_jac_g(ipindex n, ipnumber *x, bool new_x, ipindex m, ipindex nele,
                       ipindex *irow, ipindex *jcol, ipnumber *values, UserDataPtr u) {
  (void)n; (void)new_x; (void)m; (void)nele; (void)u;
  if (!values) {
    triplets(nlp_jac_g_sparsity_out(1), irow, jcol);
    return true;
  }
  return call(nlp_jac_g, x, NULL, NULL, NULL, values);
}

static bool eval_h(ipindex n, ipnumber *x, bool new_x, ipnumber obj_factor, ipindex m,
                   ipnumber *lambda, bool new_lambda, ipindex nele, ipindex *irow,
                   ipindex *jcol, ipnumber *values, UserDataPtr u) {
  (void)n; (void)new_x; (void)m; (void)new_lambda; (void)nele; (void)u;
  if (!values) {
    triplets(nlp_hess_l_sparsity_out(0), irow, jcol);
    return true;
  }
  return call(nlp_hess_l, x, &obj_factor, lambda, values, NULL);
}

static bool on_iteration(ipindex alg_mod, ipindex iter, ipnumber obj, ipnumber inf_pr,
                         ipnumber inf_du, ipnumber mu, ipnumber d_norm, ipnumber reg,
                         ipnumber alpha_du, ipnumber alpha_pr, ipindex ls, UserDataPtr u) {
  (void)alg_mod; (void)obj; (void)inf_pr; (void)inf_du; (void)mu; (void)d_norm; (void)reg;
  (void)alpha_du; (void)alpha_pr; (void)ls; (void)u;
  g_iter = (int)iter;
  return true;
}

static FILE *open_in(const char *dir, const char *name, const char *mode) {
  char path[4096];
  snprintf(path, sizeof path, "%s/%s", dir, name);
  FILE *f = fopen(path, mode);
  if (!f) {
    fprintf(stderr, "tactile_solve: cannot open %s: %s\n", path, strerror(errno));
    exit(1);
  }
  return f;
}

/* Read exactly n numbers (inf, -inf allowed) from dir/name. */
static double *read_vector(const char *dir, const char *name, long n) {
  FILE *f = open_in(dir, name, "r");
  double *v = malloc(sizeof(double) * (size_t)(n > 0 ? n : 1));
  long i = 0;
  double d;
  while (fscanf(f, "%lf", &d) == 1) {
    if (i < n) v[i] = d;
    ++i;
  }
  if (!feof(f) || i != n) {
    fprintf(stderr, "tactile_solve: %s/%s: expected %ld numbers, read %ld%s\n", dir, name, n,
            i, feof(f) ? "" : " before an unreadable entry");
    exit(1);
  }
  fclose(f);
  return v;
}

static void read_options(IpoptProblem nlp, const char *dir) {
  FILE *f = open_in(dir, "ipopt_options.txt", "r");
  char name[256], type[16], value[256];
  while (fscanf(f, "%255s %15s %255s", name, type, value) == 3) {
    bool ok;
    if (strcmp(type, "int") == 0) {
      ok = AddIpoptIntOption(nlp, name, (ipindex)strtol(value, NULL, 10));
      if (!ok) ok = AddIpoptNumOption(nlp, name, strtod(value, NULL));
    } else if (strcmp(type, "num") == 0) {
      ok = AddIpoptNumOption(nlp, name, strtod(value, NULL));
    } else {
      ok = AddIpoptStrOption(nlp, name, value);
    }
    if (!ok) {
      fprintf(stderr, "tactile_solve: IPOPT rejected option %s = %s\n", name, value);
      exit(1);
    }
  }
  fclose(f);
}

static const char *status_name(int s) {
  switch (s) {
    case Solve_Succeeded: return "Solve_Succeeded";
    case Solved_To_Acceptable_Level: return "Solved_To_Acceptable_Level";
    case Infeasible_Problem_Detected: return "Infeasible_Problem_Detected";
    case Search_Direction_Becomes_Too_Small: return "Search_Direction_Becomes_Too_Small";
    case Diverging_Iterates: return "Diverging_Iterates";
    case User_Requested_Stop: return "User_Requested_Stop";
    case Feasible_Point_Found: return "Feasible_Point_Found";
    case Maximum_Iterations_Exceeded: return "Maximum_Iterations_Exceeded";
    case Restoration_Failed: return "Restoration_Failed";
    case Error_In_Step_Computation: return "Error_In_Step_Computation";
    case Maximum_CpuTime_Exceeded: return "Maximum_CpuTime_Exceeded";
    case Maximum_WallTime_Exceeded: return "Maximum_WallTime_Exceeded";
    case Not_Enough_Degrees_Of_Freedom: return "Not_Enough_Degrees_Of_Freedom";
    case Invalid_Problem_Definition: return "Invalid_Problem_Definition";
    case Invalid_Option: return "Invalid_Option";
    case Invalid_Number_Detected: return "Invalid_Number_Detected";
    default: return "Error";
  }
}

int main(int argc, char **argv) {
  if (argc != 3) {
    fprintf(stderr, "usage: %s INPUT_DIR OUT_DIR\n", argv[0]);
    return 1;
  }
  const char *in = argv[1], *out = argv[2];
  if (mkdir(out, 0777) != 0 && errno != EEXIST) {
    fprintf(stderr, "tactile_solve: cannot create %s: %s\n", out, strerror(errno));
    return 1;
  }
  const long nx = TACTILE_N_X, ng = TACTILE_N_G, np = TACTILE_N_P;
  double *x = read_vector(in, "x0.txt", nx);
  double *lbx = read_vector(in, "lbx.txt", nx), *ubx = read_vector(in, "ubx.txt", nx);
  double *lbg = read_vector(in, "lbg.txt", ng), *ubg = read_vector(in, "ubg.txt", ng);
  double *p = read_vector(in, "p.txt", np);
  double *knots = read_vector(in, "knots.txt", TACTILE_N_KNOTS);
  g_p = p;
  alloc_work();

  const casadi_int *jac = nlp_jac_g_sparsity_out(1), *hes = nlp_hess_l_sparsity_out(0);
  ipindex nnz_jac = (ipindex)pattern_nnz(jac), nnz_hes = (ipindex)pattern_nnz(hes);
  IpoptProblem nlp = CreateIpoptProblem((ipindex)nx, lbx, ubx, (ipindex)ng, lbg, ubg, nnz_jac,
                                        nnz_hes, 0, eval_f, eval_g, eval_grad_f, eval_jac_g,
                                        eval_h);
  if (!nlp) {
    fprintf(stderr, "tactile_solve: CreateIpoptProblem failed\n");
    return 1;
  }
  read_options(nlp, in);
  SetIntermediateCallback(nlp, on_iteration);
  double *g = calloc((size_t)ng + 1, sizeof(double)), obj = NAN;
  int status = IpoptSolve(nlp, x, g, &obj, NULL, NULL, NULL, NULL);
  FreeIpoptProblem(nlp);

  int success = status == Solve_Succeeded || status == Solved_To_Acceptable_Level;
  double viol = 0.0;
  for (long i = 0; i < ng; ++i) viol = fmax(viol, fabs(g[i] - lbg[i]));

  FILE *f = open_in(out, "shape.csv", "w");
  fprintf(f, "point,x,y\n");
  for (int i = 0; i < TACTILE_N_POINTS; ++i)
    fprintf(f, "%d,%.17g,%.17g\n", i, x[i], x[TACTILE_N_POINTS + i]);
  fclose(f);
  f = open_in(out, "poses.csv", "w");
  fprintf(f, "knot,x,y,theta\n");
  for (int t = 0; t < TACTILE_N_KNOTS; ++t) {
    const double *q = x + TACTILE_POSE_OFFSET + 3 * t;
    fprintf(f, "%.0f,%.17g,%.17g,%.17g\n", knots[t], q[0], q[1], q[2]);
  }
  fclose(f);
  f = open_in(out, "x.txt", "w");
  for (long i = 0; i < nx; ++i) fprintf(f, "%.17g\n", x[i]);
  fclose(f);
  f = open_in(out, "status.txt", "w");
  fprintf(f, "status %s\ncode %d\nsuccess %d\niterations %d\ncost %.17g\n"
             "constraint_violation %.17g\n",
          status_name(status), status, success, g_iter, obj, viol);
  fclose(f);
  printf("%s after %d iterations, cost %.10g\n", status_name(status), g_iter, obj);
  return success ? 0 : 3;
}
