"""``tactile-nlp bench``: scaling of build and solve time, IPOPT iterations, peak memory and
accuracy G in the number of knots T and control points N, and the scipy ``least_squares``
(trust-region-reflective) peer, the paper's solver class (MATLAB lsqnonlin), from
:mod:`tactile_nlp.peers.trf`.

Each configuration runs in a fresh subprocess so that its peak resident memory
(``ru_maxrss``, which sees CasADi's and IPOPT's C allocations) is its own. The simulated
contact log is made once per run and handed to the workers as a pickle. Times are wall
seconds on this machine; compare them as ratios within one run.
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

from tactile_nlp.fileio import write_text_atomic

DEFAULT_PROBLEM = Path("problems/square.yaml")
RAW_STEPS = 10_000  # the square's simulated log length
SUBSAMPLE_FOR_T = {400: 25, 1000: 10, 2500: 4, 10000: 1}


@dataclass
class Config:
    """One benchmark case."""

    T: int  # nominal knot count (the log's rows / subsample)
    N: int  # control points
    motion: str  # hard | soft
    solver: str = "ipopt"  # ipopt | trf (the scipy peer, soft cost only)
    overrides: list[str] = field(default_factory=list)  # extra problem overrides
    threads: int = 1  # estimation.solver.threads
    stiff: float = 1.0  # the motion weights K and L multiplied by this (soft only)

    @property
    def subsample(self) -> int:
        return SUBSAMPLE_FOR_T.get(self.T, max(1, RAW_STEPS // self.T))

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
        extra = " ".join(self.overrides)
        tags = [f"K,L x{self.stiff:g}"] if self.stiff != 1.0 else []
        tags += [f"threads={self.threads}"] if self.threads != 1 else []
        tags += [extra] if extra else []
        return f"{self.solver} {self.motion} T={self.T} N={self.N}" + "".join(
            f" {t}" for t in tags)

    def load(self, problem_path: Path, extra: list[str] | None = None) -> Any:
        """The configured problem (stiff: the file's K and L times ``stiff``)."""
        from tactile_nlp.problem import load_problem

        over = self.problem_overrides() + list(extra or [])
        problem = load_problem(problem_path, over)
        if self.stiff != 1.0:
            w = problem.estimation.weights
            problem = load_problem(problem_path, over + [
                f"estimation.weights.K={w.K * self.stiff!r}",
                f"estimation.weights.L={w.L * self.stiff!r}"])
        return problem


def fit_exponent(ts: list[float], seconds: list[float]) -> float:
    """Least-squares slope of log(seconds) against log(T): time ~ T^slope."""
    if len(ts) < 2:
        return float("nan")
    slope, _ = np.polyfit(np.log(np.asarray(ts, float)), np.log(np.asarray(seconds, float)), 1)
    return float(slope)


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
    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "platform": platform.platform(),
        "python": platform.python_version(),
        "casadi": casadi.__version__,
        "numpy": np.__version__,
        "scipy": scipy.__version__,
    }


def _maxrss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # Linux: KiB


# --------------------------------------------------------------------------------------------
# Workers (run in a subprocess)
# --------------------------------------------------------------------------------------------


def run_ipopt(problem_path: Path, cfg: Config, log: Any, truth: Any) -> dict[str, Any]:
    """One IPOPT solve through the pipeline, as ``tactile-nlp solve`` does it."""
    from tactile_nlp.pipeline import estimate

    problem = cfg.load(problem_path)
    rss0 = _maxrss_mb()
    t0 = time.perf_counter()
    est = estimate(problem, log, truth)
    total = time.perf_counter() - t0
    s = est.solve
    build = est.total_build_s  # every stage (coarse-to-fine continuation included)
    solve_s = est.total_solve_s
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
        "last_stage_solve_s": s.solve_s,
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
        "timing": {k[7:]: v for k, v in s.stats.items() if k.startswith("t_wall_")},
    }


def run_trf(
    problem_path: Path, cfg: Config, log: Any, truth: Any, centroid_weight: float = 1e6,
    max_nfev: int = 1000,
) -> dict[str, Any]:
    """The peer (:mod:`tactile_nlp.peers.trf`) on the configuration's soft cost, as a record
    with the same keys as :func:`run_ipopt` (iterations: residual evaluations)."""
    from tactile_nlp.peers.trf import TrustRegionReflective

    problem = cfg.load(problem_path, ["estimation.motion=soft"])
    rss0 = _maxrss_mb()
    run = TrustRegionReflective(centroid_weight, max_nfev).solve(problem, log, truth)
    last = run.last
    build, solve_s, nfev = run.total("build_s"), run.total("solve_s"), run.total("evaluations")
    return {
        "knots": last.n_knots,
        "symbolic_s": last.symbolic_s,
        "nlpsol_s": last.build_s - last.symbolic_s,
        "build_s": build,
        "solve_s": solve_s,
        "build_solve_s": build + solve_s,
        "pipeline_s": run.wall_s,
        "iterations": nfev,
        "s_per_iter": solve_s / max(nfev, 1),
        "last_stage_solve_s": last.solve_s,
        "stages": [
            f"{st.n_knots} knots, N {st.n_points}: {st.evaluations} "
            f"evaluations, {st.build_s + st.solve_s:.2f} s, G {st.G_mm:.4f} mm"
            for st in run.stages[:-1]
        ],
        "status": last.status,
        "success": last.success,
        "G_mm": last.G_mm,
        "G_initial_mm": run.stages[0].G_initial_mm,
        "cost": last.cost,
        "constraint_violation": last.constraint_violation,
        "rss_before_mb": rss0,
        "timing": {"njev": run.total("jacobian_evaluations"),
                   "callbacks_s": run.total("callback_s")},
    }


def worker(cfg_json: str, log_pickle: Path, problem_path: Path) -> dict[str, Any]:
    """Run one configuration in this process and return its record."""
    cfg = Config(**json.loads(cfg_json))
    with open(log_pickle, "rb") as fh:
        log, truth = pickle.load(fh)
    rec = run_trf(problem_path, cfg, log, truth) if cfg.solver == "trf" else run_ipopt(
        problem_path, cfg, log, truth)
    rec["maxrss_mb"] = _maxrss_mb()
    return rec


# --------------------------------------------------------------------------------------------
# Driver
# --------------------------------------------------------------------------------------------


def simulate_once(problem_path: Path, path: Path) -> float:
    """Simulate the problem's log once and pickle (log, truth); returns seconds."""
    from tactile_nlp.pipeline import load_data
    from tactile_nlp.problem import load_problem

    t0 = time.perf_counter()
    log, truth, _ = load_data(load_problem(problem_path))
    with open(path, "wb") as fh:
        pickle.dump((log, truth), fh)
    return time.perf_counter() - t0


def run_config(cfg: Config, log_pickle: Path, problem_path: Path, timeout: float,
               env: dict[str, str] | None = None) -> dict[str, Any]:
    """Run one configuration in a fresh interpreter; a crash or timeout gives a record too."""
    cmd = [sys.executable, "-m", "tactile_nlp.bench", "--worker", json.dumps(asdict(cfg)),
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
                    soft_max_t: int) -> list[Config]:
    """T sweep at N = 8 and N sweep at the smallest T, for each motion model."""
    cfgs: list[Config] = []
    for motion in motions:
        for t in ts:
            if motion == "soft" and t > soft_max_t:
                continue
            cfgs.append(Config(t, ns[0], motion))
        for n in ns[1:]:
            cfgs.append(Config(ts[0], n, motion))
    return cfgs


def _fmt(v: Any, spec: str) -> str:
    return "-" if v is None else format(v, spec)


def table(records: list[dict[str, Any]]) -> str:
    """Markdown table of the records."""
    head = ("| case | T | build s | solve s | build+solve s | iter | s/iter | peak MB | G mm "
            "| status | earlier stages |\n|---|---:|---:|---:|---:|---:|---:|---:|---:|---|---|")
    rows = [head]
    for r in records:
        status = str(r.get("status", ""))[:48].replace("|", "/")
        rows.append(
            f"| {r['label']} | {r.get('knots', '-')} | {_fmt(r.get('build_s'), '.2f')} | "
            f"{_fmt(r.get('solve_s'), '.2f')} | {_fmt(r.get('build_solve_s'), '.2f')} | "
            f"{r.get('iterations', '-')} | {_fmt(r.get('s_per_iter'), '.3f')} | "
            f"{_fmt(r.get('maxrss_mb'), '.0f')} | {_fmt(r.get('G_mm'), '.4f')} | {status} | "
            f"{'; '.join(r.get('stages', [])) or '-'} |"
        )
    return "\n".join(rows)


PROFILED = ("nlp_f", "nlp_g", "nlp_grad_f", "nlp_jac_g", "nlp_hess_l")


def profile_table(records: list[dict[str, Any]]) -> str:
    """Where the solve time goes: IPOPT's wall time per callback (last stage of each IPOPT
    row), the rest of the solve (IPOPT's own linear algebra and bookkeeping) and the build."""
    head = ("Profile of the last IPOPT stage (s; `rest`: IPOPT's own work, mostly the MUMPS "
            "factorisation):\n\n| case | build | " + " | ".join(PROFILED)
            + " | rest | solve |\n|---|" + "---:|" * (len(PROFILED) + 3))
    rows = [head]
    for r in records:
        t = r.get("timing") or {}
        if r["config"]["solver"] != "ipopt" or "last_stage_solve_s" not in r:
            continue
        parts = [t.get(k, 0.0) for k in PROFILED]
        solve = r["last_stage_solve_s"]
        rows.append(f"| {r['label']} | {r['symbolic_s'] + r['nlpsol_s']:.2f} | "
                    + " | ".join(f"{v:.3f}" for v in parts)
                    + f" | {solve - sum(parts):.3f} | {solve:.3f} |")
    return "\n".join(rows)


def exponents(records: list[dict[str, Any]]) -> dict[str, float]:
    """Growth exponent of build+solve time in T, per solver/motion at the first N."""
    out: dict[str, float] = {}
    groups: dict[str, tuple[list[float], list[float]]] = {}
    for r in records:
        c = r["config"]
        variant = c["overrides"] or c.get("threads", 1) != 1 or c.get("stiff", 1.0) != 1.0
        if c["N"] != 8 or variant or "build_solve_s" not in r:
            continue
        ts, ss = groups.setdefault(f"{c['solver']} {c['motion']}", ([], []))
        ts.append(r["knots"])
        ss.append(r["build_solve_s"])
    for k, (ts, ss) in groups.items():
        if len(ts) >= 2:
            out[k] = fit_exponent(ts, ss)
    return out


def run(args: argparse.Namespace) -> int:
    """The ``bench`` sub-command."""
    ts = [int(v) for v in args.T.split(",")]
    ns = [int(v) for v in args.N.split(",")]
    motions = args.motion.split(",")
    cfgs = default_configs(ts, ns, motions, args.soft_max_T)
    extra = [f"estimation.solver.ipopt.max_wall_time={args.max_wall}"]
    for c in cfgs:
        c.overrides = []
    if args.peer:
        peer_ts = [int(v) for v in args.peer_T.split(",")] if args.peer_T else ts[:1]
        cfgs += [Config(t, ns[0], "soft", "trf") for t in peer_ts]
        for m in [float(v) for v in args.stiff.split(",")] if args.stiff else []:
            # the peer with stiff motion penalties, and IPOPT on that same cost
            cfgs += [Config(t, ns[0], "soft", solver, stiff=m)
                     for t in peer_ts for solver in ("trf", "ipopt")]
        if args.threads > 1:
            cfgs += [Config(t, ns[0], motion, solver, threads=args.threads)
                     for t in peer_ts for motion, solver in (("hard", "ipopt"), ("soft", "trf"))]
    out_dir = Path(args.out)
    out_dir.mkdir(parents=True, exist_ok=True)
    info = machine_info()
    print(f"machine: {info['cpu']}, {info['cores']} cores; casadi {info['casadi']}",
          file=sys.stderr)
    records: list[dict[str, Any]] = []
    with tempfile.TemporaryDirectory() as tmp:
        log_pickle = Path(tmp) / "log.pkl"
        sim_s = simulate_once(args.problem, log_pickle)
        print(f"simulated the log once in {sim_s:.1f} s (not counted)", file=sys.stderr)
        for cfg in cfgs:
            run_cfg = replace(cfg, overrides=extra if cfg.solver == "ipopt" else [])
            rec = run_config(run_cfg, log_pickle, args.problem, args.timeout)
            rec["config"] = asdict(cfg)
            rec["label"] = cfg.label
            records.append(rec)
            print(f"{cfg.label}: build+solve {_fmt(rec.get('build_solve_s'), '.2f')} s, "
                  f"{rec.get('iterations', '-')} it, G {_fmt(rec.get('G_mm'), '.4f')} mm, "
                  f"{rec.get('status')}", file=sys.stderr, flush=True)
    exps = exponents(records)
    peer = _peer_summary(records)
    text = table(records)
    print(text)
    for k, v in exps.items():
        print(f"growth exponent of build+solve in T ({k}): {v:.2f}")
    for line in peer:
        print(line)
    cmd = "tactile-nlp bench " + " ".join(getattr(args, "argv_echo", sys.argv[2:]))
    payload = {"command": cmd, "machine": info, "simulate_s": sim_s, "records": records,
               "exponents": exps, "peer": peer}
    text_json = json.dumps(payload, indent=2, default=str) + "\n"
    write_text_atomic(out_dir / "benchmarks.json", text_json)
    if args.markdown:
        write_markdown(out_dir / "benchmarks.md", payload, text)
    return 0


def _peer_summary(records: list[dict[str, Any]]) -> list[str]:
    """Lines comparing each trf row with the IPOPT rows at the same T, N and threads: the
    hard default, and the soft cost with the same motion weights (the same cost as the peer)."""
    lines = []
    for r in records:
        c = r["config"]
        if c["solver"] != "trf" or "build_solve_s" not in r:
            continue
        stiff = c.get("stiff", 1.0)
        for o in records:
            oc = o["config"]
            same = (oc["solver"] == "ipopt" and oc["T"] == c["T"] and oc["N"] == c["N"]
                    and oc.get("threads", 1) == c.get("threads", 1) and not oc["overrides"]
                    and "build_solve_s" in o)
            if not same or (oc["motion"], oc.get("stiff", 1.0)) not in (
                    ("hard", 1.0), ("soft", stiff)):
                continue
            ratio = r["build_solve_s"] / o["build_solve_s"]
            lines.append(
                f"peer {r['label']}: {r['build_solve_s']:.2f} s, G {r['G_mm']:.4f} mm vs "
                f"{o['label']}: {o['build_solve_s']:.2f} s, G {o['G_mm']:.4f} mm: "
                f"IPOPT {ratio:.1f}x faster")
    return lines


def write_markdown(path: Path, payload: dict[str, Any], text: str) -> None:
    """results/benchmarks.md: command, machine, table, exponents, peer (the notes section
    below the marker line is kept across runs)."""
    m = payload["machine"]
    marker = "<!-- notes: kept across bench runs -->"
    notes = ""
    if path.exists():
        old = path.read_text()
        if marker in old:
            notes = old.split(marker, 1)[1]
    body = [
        "# Benchmarks (square, noiseless, mode PS)",
        "",
        f"Command: `{payload['command']}`",
        "",
        f"Machine: {m['cpu']}, {m['cores']} cores, {m['platform']}; Python {m['python']}, "
        f"CasADi {m['casadi']}, NumPy {m['numpy']}, SciPy {m['scipy']}.",
        "",
        f"The 10,000-step log was simulated once ({payload['simulate_s']:.1f} s, not counted). "
        "Each row is a fresh subprocess; build = symbolic + nlpsol; peak MB = ru_maxrss of "
        "that subprocess (includes the interpreter and the loaded log).",
        "",
        text,
        "",
    ]
    for k, v in payload["exponents"].items():
        body.append(f"- growth exponent of build+solve time in T ({k}, N = 8): **{v:.2f}**")
    for line in payload["peer"]:
        body.append(f"- {line}")
    body += ["", profile_table(payload["records"]), "", marker]
    write_text_atomic(path, "\n".join(body) + (notes if notes else "\n"))


def register(subparsers: Any) -> None:
    """Add ``bench`` to the CLI."""
    p = subparsers.add_parser(
        "bench", help="scaling benchmark (time, iterations, memory, G) and the trf peer",
        description="Time build and solve for T knots x N control points x motion model, "
        "each in a fresh subprocess (peak memory via ru_maxrss), and compare with scipy "
        "least_squares(method='trf') on the soft cost. Writes OUT/benchmarks.json (and "
        "OUT/benchmarks.md with --markdown).")
    add_arguments(p)
    p.set_defaults(func=run)


def _number_list(kind: type, what: str) -> Any:
    """argparse type: a comma-separated list of positive numbers, kept as the text (the
    command line is echoed into results/benchmarks.md)."""

    def check(text: str) -> str:
        try:
            values = [kind(v) for v in text.split(",")]
        except ValueError:
            values = []
        if not values or any(v <= 0 for v in values):
            raise argparse.ArgumentTypeError(
                f"expected comma-separated positive {what}, e.g. "
                f"{'400,1000' if kind is int else '1e4,1e5'}; got {text!r}")
        return text

    return check


def _positive_int(text: str) -> int:
    """argparse type: an integer >= 1."""
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {text!r}")
    return value


def add_arguments(p: argparse.ArgumentParser) -> None:
    ints, floats = _number_list(int, "integers"), _number_list(float, "numbers")
    p.add_argument("--problem", type=Path, default=DEFAULT_PROBLEM, help="problem YAML")
    p.add_argument("--T", type=ints, default="400,1000,2500,10000",
                   help="knot counts (comma-separated)")
    p.add_argument("--N", type=ints, default="8,16,32",
                   help="control points (first: the T sweep's)")
    p.add_argument("--motion", default="hard,soft", help="motion models")
    p.add_argument("--soft-max-T", type=int, default=10000, help="largest T for soft")
    p.add_argument("--peer", action="store_true", help="also run the scipy trf peer")
    p.add_argument("--peer-T", type=ints, default=None,
                   help="knot counts of the peer runs (comma-separated; default: the first T)")
    p.add_argument("--stiff", type=floats, default=None,
                   help="with --peer: also the peer and IPOPT soft with the motion weights K, L "
                   "multiplied by these factors (comma-separated), a penalty approximation "
                   "of the hard constraints")
    p.add_argument("--threads", type=_positive_int, default=1,
                   help="with --peer: also IPOPT hard and the peer with this many threads "
                   "(estimation.solver.threads) at the peer's T")
    p.add_argument("--max-wall", type=float, default=300.0, help="IPOPT max_wall_time, s")
    p.add_argument("--timeout", type=float, default=900.0, help="per-configuration limit, s")
    p.add_argument("--out", default="results", help="output folder")
    p.add_argument("--markdown", action="store_true", help="also write OUT/benchmarks.md")


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv and argv[0] == "--worker":
        p = argparse.ArgumentParser()
        p.add_argument("--worker")
        p.add_argument("--log", type=Path)
        p.add_argument("--problem", type=Path)
        a = p.parse_args(argv)
        print(json.dumps(worker(a.worker, a.log, a.problem), default=str))
        return 0
    p = argparse.ArgumentParser(prog="python -m tactile_nlp.bench")
    add_arguments(p)
    args = p.parse_args(argv)
    args.argv_echo = argv
    return run(args)


if __name__ == "__main__":
    sys.exit(main())
