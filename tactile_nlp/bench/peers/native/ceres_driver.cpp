// The Ceres peer without Python in its inner loop: a ceres::Problem whose residual blocks
// are the factors of tactile_nlp.bench.peers.factors, each evaluated by the CasADi
// functions of its kind compiled to C (the same expanded SX functions the Python Ceres
// peer calls through CasADi's buffer interface). Python hands over the factor tables and
// the functions' addresses once (ctypes), Ceres runs its whole solve in C++, and the
// iterates are copied out after each iteration for the G trace (computed afterwards).
//
// Timing: the solve and the evaluation passes are timed on the bench's clock (process CPU
// or wall). A pass is timed from the first residual block's call to the last one's return
// (Ceres evaluates every block of the problem in order in each pass, one thread), so the
// per-block work has no clock call in it.
#include <ceres/ceres.h>

#include <cstdint>
#include <cstring>
#include <ctime>
#include <string>
#include <vector>

typedef long long int casadi_int;
typedef int (*casadi_fn)(const double** arg, double** res, casadi_int* iw, double* w, int mem);
typedef int (*casadi_work)(casadi_int* sz_arg, casadi_int* sz_res, casadi_int* sz_iw,
                           casadi_int* sz_w);

namespace {

double now(int cpu) {
  timespec ts;
  clock_gettime(cpu ? CLOCK_PROCESS_CPUTIME_ID : CLOCK_MONOTONIC, &ts);
  return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

struct Fn {
  casadi_fn f = nullptr;
  std::vector<const double*> arg;
  std::vector<double*> res;
  std::vector<casadi_int> iw;
  std::vector<double> w;
  void init(casadi_fn fn, casadi_work work) {
    f = fn;
    casadi_int a = 0, r = 0, i = 0, ww = 0;
    work(&a, &r, &i, &ww);
    arg.assign(a < 2 ? 2 : a, nullptr);
    res.assign(r < 2 ? 2 : r, nullptr);
    iw.assign(i + 1, 0);
    w.assign(ww + 1, 0.0);
  }
};

struct Kind {
  int nx, np, rows, ncols;
  const double* x_template;  // items x nx, row-major
  const double* params;      // items x np, row-major
  Fn r, rj;
  std::vector<double> x, rout, jout;  // jout: rows x ncols, column-major
};

struct Timer {
  int cpu = 0;
  long long calls = 0;
  long long blocks = 0;
  double pass_start = 0.0;
  double pass_s = 0.0;
  long long passes = 0;
};

class FactorCost : public ceres::CostFunction {
 public:
  FactorCost(Kind* kind, int item, std::vector<const int*> positions,
             std::vector<const int*> jcols, std::vector<int> sizes, Timer* timer)
      : kind_(kind), item_(item), positions_(positions), jcols_(jcols), sizes_(sizes),
        timer_(timer) {
    set_num_residuals(kind->rows);
    for (int s : sizes) mutable_parameter_block_sizes()->push_back(s);
  }

  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override {
    Timer* t = timer_;
    if (t->calls % t->blocks == 0) t->pass_start = now(t->cpu);
    Kind* k = kind_;
    double* x = k->x.data();
    std::memcpy(x, k->x_template + (size_t)item_ * k->nx, sizeof(double) * k->nx);
    for (size_t v = 0; v < sizes_.size(); ++v) {
      const int* pos = positions_[v];
      for (int e = 0; e < sizes_[v]; ++e) x[pos[e]] = parameters[v][e];
    }
    const double* p = k->params + (size_t)item_ * k->np;
    bool ok;
    if (jacobians == nullptr) {
      Fn& f = k->r;
      f.arg[0] = x;
      f.arg[1] = p;
      f.res[0] = residuals;
      ok = f.f(f.arg.data(), f.res.data(), f.iw.data(), f.w.data(), 0) == 0;
    } else {
      Fn& f = k->rj;
      f.arg[0] = x;
      f.arg[1] = p;
      f.res[0] = residuals;
      f.res[1] = k->jout.data();
      ok = f.f(f.arg.data(), f.res.data(), f.iw.data(), f.w.data(), 0) == 0;
      const double* J = k->jout.data();
      const int rows = k->rows;
      for (size_t v = 0; v < sizes_.size(); ++v) {
        double* out = jacobians[v];
        if (out == nullptr) continue;
        const int n = sizes_[v];
        const int* jc = jcols_[v];
        for (int i = 0; i < rows; ++i)
          for (int e = 0; e < n; ++e) out[i * n + e] = J[(size_t)jc[e] * rows + i];
      }
    }
    t->calls += 1;
    if (t->calls % t->blocks == 0) {
      t->pass_s += now(t->cpu) - t->pass_start;
      t->passes += 1;
    }
    return ok;
  }

 private:
  Kind* kind_;
  int item_;
  std::vector<const int*> positions_, jcols_;
  std::vector<int> sizes_;
  Timer* timer_;
};

class Snapshots : public ceres::IterationCallback {
 public:
  Snapshots(const std::vector<double*>& blocks, const std::vector<int>& sizes, int total,
            double* out, double* times, int capacity, int cpu, double t0)
      : blocks_(blocks), sizes_(sizes), total_(total), out_(out), times_(times),
        capacity_(capacity), cpu_(cpu), t0_(t0) {}
  ceres::CallbackReturnType operator()(const ceres::IterationSummary& s) override {
    if (s.iteration == 0 || count < 0 || count >= capacity_)
      return ceres::SOLVER_CONTINUE;
    double t = now(cpu_);
    double* dst = out_ + (size_t)count * total_;
    for (size_t b = 0; b < blocks_.size(); ++b) {
      std::memcpy(dst, blocks_[b], sizeof(double) * sizes_[b]);
      dst += sizes_[b];
    }
    times_[count] = t - t0_;
    count += 1;
    double spent = now(cpu_) - t;  // the copy is left out of the recorded times
    t0_ += spent;
    paused += spent;
    return ceres::SOLVER_CONTINUE;
  }
  int count = 0;
  double paused = 0.0;

 private:
  std::vector<double*> blocks_;
  std::vector<int> sizes_;
  int total_;
  double* out_;
  double* times_;
  int capacity_;
  int cpu_;
  double t0_;
};

}  // namespace

extern "C" {

// kinds: n_kinds entries of each array. fns: per kind 4 addresses (r, r_work, rj, rj_work).
// Factors: kind, item, and their (variable, entry offset) pairs from pair_start[f] to
// pair_start[f + 1]; a pair's positions and Jacobian columns are var_size[var] ints at
// entries[offset]. values: the variables' values, concatenated (var_offset), updated.
// options: max_iterations, function_tolerance, parameter_tolerance, cpu clock (0/1),
// linear solver (0 sparse normal Cholesky / SuiteSparse, 1 the same with Eigen's sparse,
// 2 CGNR), snapshot capacity.
// stats (out, 16): iterations, successful, residual evals, jacobian evals, solve s, pass s,
// passes, Ceres's residual s, jacobian s, linear solver s, minimizer s, preprocessor s,
// termination type, snapshots, initial cost, final cost.
int tactile_ceres_solve(int n_kinds, const int* kind_sizes, const uint64_t* fns,
                        const uint64_t* tables, int n_factors, const int* factor_kind,
                        const int* factor_item, const int* pair_start, const int* pair_var,
                        const int* pair_offset, const int* entries_pos,
                        const int* entries_col, int n_vars, const int* var_size,
                        const int* var_offset, double* values, const double* options,
                        double* snapshots, double* snap_times, double* stats, char* message,
                        int message_len) {
  std::vector<Kind> kinds(n_kinds);
  for (int k = 0; k < n_kinds; ++k) {
    Kind& kd = kinds[k];
    kd.nx = kind_sizes[4 * k];
    kd.np = kind_sizes[4 * k + 1];
    kd.rows = kind_sizes[4 * k + 2];
    kd.ncols = kind_sizes[4 * k + 3];
    kd.x_template = reinterpret_cast<const double*>(tables[2 * k]);
    kd.params = reinterpret_cast<const double*>(tables[2 * k + 1]);
    kd.r.init(reinterpret_cast<casadi_fn>(fns[4 * k]), reinterpret_cast<casadi_work>(fns[4 * k + 1]));
    kd.rj.init(reinterpret_cast<casadi_fn>(fns[4 * k + 2]),
               reinterpret_cast<casadi_work>(fns[4 * k + 3]));
    kd.x.assign(kd.nx, 0.0);
    kd.jout.assign((size_t)kd.rows * kd.ncols, 0.0);
  }
  const int cpu = options[3] != 0.0;
  Timer timer;
  timer.cpu = cpu;
  timer.blocks = n_factors;
  ceres::Problem::Options popts;
  popts.cost_function_ownership = ceres::TAKE_OWNERSHIP;
  ceres::Problem problem(popts);
  std::vector<double*> blocks(n_vars);
  std::vector<int> sizes(n_vars);
  int total = 0;
  for (int v = 0; v < n_vars; ++v) {
    blocks[v] = values + var_offset[v];
    sizes[v] = var_size[v];
    total += var_size[v];
  }
  for (int f = 0; f < n_factors; ++f) {
    std::vector<const int*> pos, col;
    std::vector<int> sz;
    std::vector<double*> pb;
    for (int j = pair_start[f]; j < pair_start[f + 1]; ++j) {
      pos.push_back(entries_pos + pair_offset[j]);
      col.push_back(entries_col + pair_offset[j]);
      sz.push_back(var_size[pair_var[j]]);
      pb.push_back(blocks[pair_var[j]]);
    }
    problem.AddResidualBlock(
        new FactorCost(&kinds[factor_kind[f]], factor_item[f], pos, col, sz, &timer), nullptr,
        pb);
  }
  ceres::Solver::Options o;
  o.minimizer_type = ceres::TRUST_REGION;
  o.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
  int ls = (int)options[4];
  if (ls == 2) {
    o.linear_solver_type = ceres::CGNR;
  } else {
    o.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
    o.sparse_linear_algebra_library_type =
        ls == 1 ? ceres::EIGEN_SPARSE : ceres::SUITE_SPARSE;
  }
  o.max_num_iterations = (int)options[0];
  o.function_tolerance = options[1];
  o.parameter_tolerance = options[2];
  o.num_threads = 1;
  o.logging_type = ceres::SILENT;
  o.minimizer_progress_to_stdout = false;
  o.update_state_every_iteration = true;
  const double t0 = now(cpu);
  Snapshots snaps(blocks, sizes, total, snapshots, snap_times, (int)options[5], cpu, t0);
  o.callbacks.push_back(&snaps);
  ceres::Solver::Summary summary;
  ceres::Solve(o, &problem, &summary);
  const double solve_s = now(cpu) - t0 - snaps.paused;
  stats[0] = summary.num_successful_steps + summary.num_unsuccessful_steps;
  stats[1] = summary.num_successful_steps;
  stats[2] = summary.num_residual_evaluations;
  stats[3] = summary.num_jacobian_evaluations;
  stats[4] = solve_s;
  stats[5] = timer.pass_s;
  stats[6] = (double)timer.passes;
  stats[7] = summary.residual_evaluation_time_in_seconds;
  stats[8] = summary.jacobian_evaluation_time_in_seconds;
  stats[9] = summary.linear_solver_time_in_seconds;
  stats[10] = summary.minimizer_time_in_seconds;
  stats[11] = summary.preprocessor_time_in_seconds;
  stats[12] = (double)summary.termination_type;
  stats[13] = snaps.count;
  stats[14] = summary.initial_cost;
  stats[15] = summary.final_cost;
  std::string msg = std::string(ceres::TerminationTypeToString(summary.termination_type)) +
                    ": " + summary.message;
  std::strncpy(message, msg.c_str(), message_len - 1);
  message[message_len - 1] = '\0';
  return summary.termination_type == ceres::CONVERGENCE ? 0 : 1;
}

}  // extern "C"
