"""``tactile-nlp bench``: scaling of build and solve time, IPOPT iterations, peak memory and
accuracy G in the number of knots T (400 to 10,000 from the problem's 10,000-step log, and
100,000: the same push sampled ten times as often, every sample a knot) and control points
N; the simulator's time; and the peers of :mod:`tactile_nlp.bench.peers.base` (scipy's
trust-region-reflective ``least_squares``, the paper's solver class; GTSAM and Ceres
Levenberg-Marquardt on a factor graph) on the same residuals, start and machine, with their
time to reach G <= 0.05 mm.

Each configuration runs in a fresh subprocess so that its peak resident memory
(VmHWM, which sees CasADi's and IPOPT's C allocations) is its own. Each simulated
contact log is made once per run and handed to the workers as a pickle. Times are wall
seconds on this machine; compare them as ratios within one run (the tables and ratios:
:mod:`tactile_nlp.bench.report`).
"""

from __future__ import annotations

import argparse
import json
import os
import pickle
import platform
import resource
import subprocess
import sys
import tempfile
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from tactile_nlp.base import clock, interrupts
from tactile_nlp.base.fileio import check_output_dir, write_text_atomic
from tactile_nlp.bench.limit import dense_flop_rate
from tactile_nlp.bench.report import (  # noqa: F401 (the bench's tables, public here)
    G_TARGET_MM,
    PEER_SOLVERS,
    exponents,
    fit_exponent,
    peer_summary,
    profile_table,
    ratio_lines,
    table,
    write_markdown,
)
from tactile_nlp.bench.trace import IterationTrace

DEFAULT_PROBLEM = Path("problems/square.yaml")
RAW_STEPS = 10_000  # the square's simulated log length
SUBSAMPLE_FOR_T = {400: 25, 1000: 10, 2500: 4, 10000: 1}
_peer_summary = peer_summary  # the name the tests know


@dataclass
class Config:
    """One benchmark case."""

    T: int  # nominal knot count (the log's rows / subsample)
    N: int  # control points
    motion: str  # hard | soft
    # ipopt | structured (the pipeline with estimation.solver.method: structured) | trf |
    # gtsam | ceres | symforce | ceres_c | gtsam_c (peers: soft cost only) | simulate
    solver: str = "ipopt"
    overrides: list[str] = field(default_factory=list)  # extra problem overrides
    threads: int = 1  # estimation.solver.threads
    stiff: float = 1.0  # the motion weights K and L multiplied by this (soft only)
    base_rows: int = RAW_STEPS  # the problem file's log length (data.simulate.steps)

    @property
    def rows(self) -> int:
        """Rows of the log this case reads: the 10,000-step log, or above 10,000 knots the
        same push sampled T / 10,000 times as often (every sample a knot)."""
        return max(self.base_rows, self.T)

    @property
    def subsample(self) -> int:
        if self.base_rows == RAW_STEPS and self.T in SUBSAMPLE_FOR_T:
            return SUBSAMPLE_FOR_T[self.T]
        return max(1, self.rows // self.T)

    def problem_overrides(self) -> list[str]:
        return [
            f"estimation.subsample={self.subsample}",
            f"estimation.control_points={self.N}",
            f"estimation.motion={self.motion}",
            f"estimation.solver.threads={self.threads}",
            *self.overrides,
        ]

    @property
    def label(self) -> str:
        if self.solver == "simulate":
            return f"simulate {self.rows:,} steps"
        extra = " ".join(self.overrides)
        tags = [f"K,L x{self.stiff:g}"] if self.stiff != 1.0 else []
        tags += [f"threads={self.threads}"] if self.threads != 1 else []
        tags += [extra] if extra else []
        return f"{self.solver} {self.motion} T={self.T} N={self.N}" + "".join(
            f" {t}" for t in tags)

    def load(self, problem_path: Path, extra: list[str] | None = None) -> Any:
        """The configured problem (stiff: the file's K and L times ``stiff``)."""
        from tactile_nlp.config.problem import load_problem

        over = log_overrides(problem_path, self.rows) + self.problem_overrides() + list(
            extra or [])
        problem = load_problem(problem_path, over)
        if self.stiff != 1.0:
            w = problem.estimation.weights
            problem = load_problem(problem_path, over + [
                f"estimation.weights.K={w.K * self.stiff!r}",
                f"estimation.weights.L={w.L * self.stiff!r}"])
        return problem


def log_overrides(problem_path: Path, rows: int) -> list[str]:
    """Problem overrides for a log of ``rows`` rows: the file's push sampled ``rows / steps``
    times as often (steps of that fraction of the length, the probe pushes' period and
    length scaled alike); none at the file's own length."""
    from tactile_nlp.config.problem import load_problem

    sim = load_problem(problem_path).data.simulate
    if sim is None or rows == sim.steps:
        return []
    if rows % sim.steps or sim.gaps:
        raise ValueError(f"{problem_path}: a log of {rows} rows needs a multiple of the "
                         f"file's {sim.steps} steps and no contact gaps")
    k = rows // sim.steps
    pp = sim.probe_pushes
    return [f"data.simulate.steps={rows}", f"data.simulate.step_mm={sim.step_mm / k!r}",
            f"data.simulate.probe_pushes.every={pp.every * k}",
            f"data.simulate.probe_pushes.steps={pp.steps * k}"]


def machine_info() -> dict[str, Any]:
    """CPU, core count and library versions (for results/benchmarks.md)."""
    import casadi
    import scipy

    cpu = platform.processor() or "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    from importlib import metadata

    peers = {}
    for lib in ("gtsam", "pyceres"):
        try:
            peers[lib] = metadata.version(lib)
        except metadata.PackageNotFoundError:
            pass
    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "platform": platform.platform(),
        "python": platform.python_version(),
        "casadi": casadi.__version__,
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "peers": peers,
    }


def process_memory_mb(key: str) -> float:
    """One memory line of this process's /proc/self/status in MB (``key``: e.g. "VmRSS",
    the resident size now, or "VmHWM", its high-water mark); NaN where there is none."""
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith(key + ":"):
                    return int(line.split()[1]) / 1024.0  # kB
    except OSError:
        pass
    return float("nan")


def _maxrss_mb() -> float:
    """This process's peak resident memory, MB: VmHWM of /proc/self/status, the high-water
    mark of this program image. (``ru_maxrss`` keeps the parent's resident size at the fork
    as a floor across exec: the driver's, once it holds the 100,000-row log.)"""
    peak = process_memory_mb("VmHWM")
    if peak == peak:
        return peak
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # Linux: KiB


# --------------------------------------------------------------------------------------------
# Workers (run in a subprocess)
# --------------------------------------------------------------------------------------------


def run_ipopt(problem_path: Path, cfg: Config, log: Any, truth: Any) -> dict[str, Any]:
    """One IPOPT solve through the pipeline, as ``tactile-nlp solve`` does it."""
    from tactile_nlp.estimate.pipeline import estimate

    structured = cfg.solver == "structured"
    problem = cfg.load(problem_path, ["estimation.solver.method=structured"] if structured
                       else None)
    rss0 = _maxrss_mb()
    # the G trace rides on IPOPT's iteration callback, or on the structured solver's hook
    trace = IterationTrace(truth, np.arange(0, len(log), cfg.subsample)) if truth else None
    t0 = clock.now()
    est = estimate(problem, log, truth,
                   solver_factory=None if trace is None or structured else trace.solver,
                   on_iterate=trace.structured if trace is not None and structured else None)
    total = clock.now() - t0
    s = est.solve
    if "structured_status" in s.stats and trace is not None:
        # the structured solver failed and IPOPT solved from the start: the trace's
        # iterates are not the result's (its whole run stands for its time to G)
        trace.points.clear()
    build = est.total_build_s  # every stage (coarse-to-fine continuation included)
    # the G trace's own evaluations (inside IPOPT's iteration callback) are not IPOPT's time
    paused = 0.0 if trace is None else trace.paused_s
    solve_s = est.total_solve_s - paused
    return {
        "knots": int(len(est.knots)),
        "symbolic_s": est.build_s,
        "nlpsol_s": s.solver_build_s,
        "build_s": build,
        "solve_s": solve_s,
        "build_solve_s": build + solve_s,
        "pipeline_s": total,
        "iterations": est.total_iterations,
        "s_per_iter": solve_s / max(est.total_iterations, 1),
        "last_stage_solve_s": s.solve_s - paused,
        "last_stage_iterations": s.iterations,
        "derivative_calls": int(s.stats.get("n_call_nlp_grad_f", 0)),
        "n_globals": len(est.nlp.layout.globals),
        "flop_rate": dense_flop_rate(),  # this worker's (its BLAS threads), for the limit
        "stages": [
            f"{st.n_knots} knots, N {st.n_control_points}: {st.iterations} it, "
            f"{st.build_s + st.solve_s:.2f} s, G "
            + ("-" if st.G_mm is None else f"{st.G_mm:.4f} mm")
            for st in est.stages
        ],
        "status": s.status,
        "success": s.success,
        "G_mm": est.metrics.get("G_mm"),
        "G_initial_mm": est.metrics_initial.get("G_mm"),
        "cost": s.f,
        "constraint_violation": s.constraint_violation,
        "rss_before_mb": rss0,
        # CasADi's own timers on the bench's clock: t_proc_ (CPU) or t_wall_ (both 7 long)
        "timing": {k[7:]: v for k, v in s.stats.items()
                   if k.startswith("t_proc_" if clock.kind() == "cpu" else "t_wall_")},
        "structured": {k: v for k, v in s.stats.items() if k in (
            "t_eval_s", "t_kkt_s", "jacobian_evaluations", "value_evaluations",
            "structured_status")} or None,
        "time_to_G_s": None if trace is None else trace.time_to_G(
            build + est.total_solve_s - s.solve_s, G_TARGET_MM),
        "G_trace_s": paused,
    }


def run_peer(problem_path: Path, cfg: Config, log: Any, truth: Any) -> dict[str, Any]:
    """A peer (:mod:`tactile_nlp.bench.peers.base`) on the configuration's soft cost, as a record
    with
    the same keys as :func:`run_ipopt` (iterations: the peer's own; trf: its Jacobian
    evaluations) and the peer's: time to G <= G_TARGET_MM, best G, callback times."""
    from tactile_nlp.bench.peers.base import get_peer
    from tactile_nlp.bench.report import G_TARGET_MM

    problem = cfg.load(problem_path, ["estimation.motion=soft"])
    rss0 = _maxrss_mb()
    # the iteration limit of the problem (estimation.solver.max_iter), as IPOPT's; trf counts
    # evaluations, about two an iteration
    cap = problem.estimation.solver.max_iter
    limit = {"max_nfev": 2 * cap} if cfg.solver == "trf" else {"max_iterations": cap}
    peer = get_peer(cfg.solver, **limit)
    run = peer.solve(problem, log, truth)
    last = run.last
    build, solve_s = run.total("build_s"), run.total("solve_s")
    before = sum(s.build_s + s.solve_s for s in run.stages[:-1]) + last.build_s
    best = min(last.trace, key=lambda tg: tg[1], default=None)
    return {
        "knots": last.n_knots,
        "symbolic_s": last.symbolic_s,
        "nlpsol_s": last.build_s - last.symbolic_s,
        "build_s": build,
        "solve_s": solve_s,
        "build_solve_s": build + solve_s,
        "pipeline_s": run.wall_s,
        "iterations": run.total("iterations"),
        "peer_iterations": run.total("iterations"),
        "evaluations": run.total("evaluations"),
        "s_per_iter": solve_s / max(run.total("iterations"), 1),
        "last_stage_solve_s": last.solve_s,
        "stages": [
            f"{st.n_knots} knots, N {st.n_points}: {st.iterations} iterations, "
            f"{st.build_s + st.solve_s:.2f} s, G {st.G_mm:.4f} mm"
            for st in run.stages[:-1]
        ],
        "status": last.status,
        "success": last.success,
        "G_mm": last.G_mm,
        "G_initial_mm": run.stages[0].G_initial_mm,
        "time_to_G_s": run.time_to_G(G_TARGET_MM),
        "best_G": None if best is None else (before + best[0], best[1]),
        "cost": last.cost,
        "constraint_violation": last.constraint_violation,
        "callbacks_s": run.total("callback_s"),
        "model_s": run.total("model_s"),
        "rss_before_mb": rss0,
        "timing": {"njev": run.total("jacobian_evaluations"),
                   "callbacks_s": run.total("callback_s")},
        # the last stage's peer-specific figures (the native Ceres peer: Ceres's own times)
        "peer_extra": dict(getattr(peer, "extra", {}) or {}),
        "last_stage": {"build_s": last.build_s, "solve_s": last.solve_s,
                       "iterations": last.iterations, "callback_s": last.callback_s,
                       "trace": last.trace},
    }


def run_simulate(problem_path: Path, cfg: Config) -> dict[str, Any]:
    """The problem's log simulated in this (fresh) process: CasADi's functions built too."""
    from tactile_nlp.config.problem import load_problem
    from tactile_nlp.estimate.pipeline import simulate_problem

    problem = load_problem(problem_path, log_overrides(problem_path, cfg.rows))
    t0 = clock.now()
    log, _ = simulate_problem(problem)
    return {"simulate_s": clock.now() - t0, "rows": len(log)}


def worker(cfg_json: str, log_pickle: Path, problem_path: Path) -> dict[str, Any]:
    """Run one configuration in this process and return its record."""
    cfg = Config(**json.loads(cfg_json))
    if cfg.solver == "simulate":
        rec = run_simulate(problem_path, cfg)
        rec["maxrss_mb"] = _maxrss_mb()
        return rec
    with open(log_pickle, "rb") as fh:
        log, truth = pickle.load(fh)
    run = run_ipopt if cfg.solver in ("ipopt", "structured") else run_peer
    rec = run(problem_path, cfg, log, truth)
    rec["maxrss_mb"] = _maxrss_mb()
    return rec


# --------------------------------------------------------------------------------------------
# Driver
# --------------------------------------------------------------------------------------------


def simulate_once(problem_path: Path, path: Path, rows: int = RAW_STEPS) -> float:
    """Simulate the problem's log of ``rows`` rows once and pickle (log, truth); returns
    seconds."""
    from tactile_nlp.config.problem import load_problem
    from tactile_nlp.estimate.pipeline import load_data

    t0 = time.perf_counter()
    log, truth, _ = load_data(load_problem(problem_path, log_overrides(problem_path, rows)))
    with open(path, "wb") as fh:
        pickle.dump((log, truth), fh)
    return time.perf_counter() - t0


def run_config(cfg: Config, log_pickle: Path, problem_path: Path, timeout: float,
               env: dict[str, str] | None = None) -> dict[str, Any]:
    """Run one configuration in a fresh interpreter; a crash or timeout gives a record too."""
    cmd = [sys.executable, "-m", "tactile_nlp.commands.bench", "--worker", json.dumps(asdict(cfg)),
           "--log", str(log_pickle), "--problem", str(problem_path)]
    rec: dict[str, Any] = {"config": asdict(cfg), "label": cfg.label}
    t0 = time.perf_counter()
    try:
        out = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout,
                             env={**os.environ, **(env or {})})
    except subprocess.TimeoutExpired:
        rec.update(status=f"timeout after {timeout:.0f} s", success=False)
        return rec
    rec["wall_s"] = time.perf_counter() - t0
    lines = [ln for ln in out.stdout.splitlines() if ln.startswith("{")]
    if out.returncode != 0 or not lines:
        rec.update(status=f"worker failed (exit {out.returncode}): {out.stderr[-500:]}",
                   success=False)
        return rec
    rec.update(json.loads(lines[-1]))
    return rec


def default_configs(ts: list[int], ns: list[int], motions: list[str],
                    soft_max_t: int, solvers: tuple[str, ...] = ("ipopt",)) -> list[Config]:
    """T sweep at N = 8 and N sweep at the smallest T, for each motion model and solver
    (``ipopt``, ``structured``), the solvers alternating within each T."""
    cfgs: list[Config] = []
    for motion in motions:
        for t in ts:
            if motion == "soft" and t > soft_max_t:
                continue
            cfgs += [Config(t, ns[0], motion, solver) for solver in solvers]
        for n in ns[1:]:
            cfgs += [Config(ts[0], n, motion, solver) for solver in solvers]
    return cfgs


def _fmt(v: Any, spec: str) -> str:
    return "-" if v is None else format(v, spec)


def peer_configs(peers: list[str], peer_ts: list[int], n: int, stiff: list[float],
                 threads: int) -> list[Config]:
    """The peer cases: trf on the paper's weights and each stiff factor, GTSAM and Ceres on
    each stiff factor (the paper's weights if none); IPOPT soft on each stiff cost; with
    ``threads`` > 1 IPOPT hard and trf threaded."""
    cfgs: list[Config] = []
    for t in peer_ts:
        for m in [1.0, *stiff]:
            for name in peers:
                if m == 1.0 and name != "trf" and stiff:
                    continue
                cfgs.append(Config(t, n, "soft", name, stiff=m))
            if m != 1.0:
                cfgs.append(Config(t, n, "soft", "ipopt", stiff=m))  # IPOPT on the same cost
    if threads > 1:
        cfgs += [Config(t, n, motion, solver, threads=threads) for t in peer_ts
                 for motion, solver in (("hard", "ipopt"), ("soft", "trf")) if solver in
                 ("ipopt", *peers)]
    return cfgs


def _file_rows(problem_path: Path) -> int:
    """The problem file's log length (its simulated steps)."""
    from tactile_nlp.config.problem import load_problem

    sim = load_problem(problem_path).data.simulate
    if sim is None:
        raise SystemExit(f"bench: {problem_path}: the benchmark simulates its log; this "
                         "problem has no data.simulate section")
    return sim.steps


BLAS_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def blas_env(threads: int) -> dict[str, str]:
    """The workers' BLAS and OpenMP thread counts (the same for every solver). On this shared
    2-core machine a second BLAS thread spins against the other processes: in a loaded run
    it made trf 9x and IPOPT 2x slower at T = 2,500 and 10,000 than one thread did."""
    return {k: str(threads) for k in BLAS_THREAD_VARIABLES}


def _load_average() -> float | None:
    try:
        return float(os.getloadavg()[0])
    except OSError:
        return None


def run(args: argparse.Namespace) -> int:
    """The ``bench`` sub-command."""
    from tactile_nlp.bench.peers.base import missing_library

    ts = [int(v) for v in args.T.split(",")]
    ns = [int(v) for v in args.N.split(",")]
    motions = args.motion.split(",")
    solvers = tuple(getattr(args, "solver", "ipopt").split(","))
    cfgs = default_configs(ts, ns, motions, args.soft_max_T, solvers)
    extra = [f"estimation.solver.ipopt.max_wall_time={args.max_wall}"]
    skipped: list[str] = []
    if args.peer:
        peers = []
        for name in args.peer.split(","):
            why = missing_library(name)
            if why is None:
                peers.append(name)
            else:
                skipped.append(f"{why}: its rows are left out")
                print(f"bench: {skipped[-1]}", file=sys.stderr)
        peer_ts = [int(v) for v in args.peer_T.split(",")] if args.peer_T else ts[:1]
        stiff = [float(v) for v in args.stiff.split(",")] if args.stiff else []
        cfgs += peer_configs(peers, peer_ts, ns[0], stiff, args.threads)
    if args.simulate:
        cfgs.insert(0, Config(RAW_STEPS, 0, "-", "simulate"))
    base = _file_rows(args.problem)
    cfgs = [replace(c, base_rows=base, T=base if c.solver == "simulate" else c.T) for c in cfgs]
    out_dir = check_output_dir(args.out)  # before hours of benchmarks
    info = machine_info()
    load = {"start": _load_average()}
    print(f"machine: {info['cpu']}, {info['cores']} cores; casadi {info['casadi']}; load "
          f"{_fmt(load['start'], '.2f')}", file=sys.stderr)
    records: list[dict[str, Any]] = []
    sim_s: dict[int, float] = {}
    with tempfile.TemporaryDirectory() as tmp:
        pickles = {}
        for rows in sorted({c.rows for c in cfgs if c.solver != "simulate"}):
            pickles[rows] = Path(tmp) / f"log_{rows}.pkl"
            sim_s[rows] = simulate_once(args.problem, pickles[rows], rows)
            print(f"simulated the {rows:,}-row log once in {sim_s[rows]:.1f} s (not counted)",
                  file=sys.stderr)
        for cfg in cfgs:
            run_cfg = replace(cfg, overrides=extra if cfg.solver in ("ipopt", "structured")
                              else [])
            rec = run_config(run_cfg, pickles.get(cfg.rows, Path(tmp) / "none"), args.problem,
                             args.timeout, env={**blas_env(args.blas_threads),
                                                clock.CLOCK_ENV: getattr(args, "clock", "wall")})
            rec["config"] = asdict(cfg)
            rec["label"] = cfg.label
            records.append(rec)
            what = (f"{_fmt(rec.get('simulate_s'), '.3f')} s" if cfg.solver == "simulate" else
                    f"build+solve {_fmt(rec.get('build_solve_s'), '.2f')} s, "
                    f"{rec.get('iterations', '-')} it, G {_fmt(rec.get('G_mm'), '.4f')} mm, "
                    f"{rec.get('status')}")
            print(f"{cfg.label}: {what}", file=sys.stderr, flush=True)
    load["end"] = _load_average()
    exps = exponents(records)
    peer = peer_summary(records)
    text = table(records)
    print(text)
    for line in ratio_lines(records):
        print(line)
    for k, v in exps.items():
        print(f"growth exponent of build+solve in T ({k}): {v:.2f}")
    for line in skipped + peer:
        print(line)
    cmd = "tactile-nlp bench " + " ".join(getattr(args, "argv_echo", sys.argv[2:]))
    info["blas_threads"] = args.blas_threads
    payload = {"command": cmd, "machine": info, "load": load, "simulate_s": sim_s,
               "clock": getattr(args, "clock", "wall"),
               "records": records, "exponents": exps, "peer": peer, "skipped": skipped}
    text_json = json.dumps(payload, indent=2, default=str) + "\n"
    out_dir.mkdir(parents=True, exist_ok=True)
    with interrupts.deferred():  # both files of this run, or neither
        write_text_atomic(out_dir / "benchmarks.json", text_json)
        if args.markdown:
            write_markdown(out_dir / "benchmarks.md", payload)
    return 0
