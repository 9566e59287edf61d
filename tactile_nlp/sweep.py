"""``tactile-nlp sweep``: run many variants of one problem, resumably and in parallel.

A sweep file (YAML) names a ``base`` problem (a path relative to the sweep file, or an
inline problem mapping) and the variants to run: ``matrix`` (key.path -> list of values,
Cartesian product), ``cases`` (a list of ``{name, set: {key.path: value}}``), or both
(every case crossed with the matrix). Optional ``paper`` (experiment name -> {G_mm,
resnorm, time_s}) is printed beside our numbers, and ``figures`` draws bar charts or Fig. 8
noise-sensitivity plots from the table.

Every case goes through the same code path as ``tactile-nlp solve`` (pipeline.load_data,
estimate, summary) and writes ``OUT/cases/<case_id>/result.json`` atomically. Simulated
logs are deterministic in ``data`` + ``object`` + ``probe`` + ``friction``, so each distinct
log is simulated once and cached as ``OUT/.logs/<hash>.npz``. A rerun skips cases whose
result.json holds the same settings; a case that raises is written as ``failed.json`` (and
retried on the next run); a worker that dies is detected and the sweep goes on.
Units: mm and rad.
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import csv
import hashlib
import itertools
import json
import math
import os
import re
import shutil
import sys
import tempfile
import time
import traceback
from collections.abc import Callable
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from tactile_nlp.problem import (
    Problem,
    ProblemError,
    _got,
    apply_overrides,
    problem_from_dict,
    read_yaml_mapping,
)
from tactile_nlp.schema import fill_legacy_keys, identity_omissions

EXIT_OK, EXIT_FAILED = 0, 3
SEED_KEYS = ("data.simulate.seed",)  # matrix keys aggregated over in summary.md
LOG_SECTIONS = ("data", "object", "probe", "friction")  # what a simulated log depends on
CASE_FIGURES = ("initial_guess.png", "estimate.png", "instants.png")  # --plots, per case
_SWEEP_KEYS = ("base", "matrix", "cases", "paper", "figures", "description")
_PAPER_KEYS = ("G_mm", "resnorm", "time_s")


# --------------------------------------------------------------------------------------------
# Sweep file
# --------------------------------------------------------------------------------------------


@dataclass
class Case:
    """One problem of a sweep."""

    case_id: str  # readable name + short hash of the full settings (folder name)
    experiment: str  # the case's name (``cases[i].name``, or the base problem's name)
    matrix: dict[str, Any]  # matrix key.path -> value of this case
    overrides: dict[str, Any]  # all key.path -> value applied to the base problem
    problem: Problem
    settings: dict[str, Any]  # problem.to_dict(), JSON-normalised
    settings_hash: str

    @property
    def label(self) -> str:
        """Experiment plus matrix values, e.g. ``P+S motion=hard``."""
        parts = [f"{k.rsplit('.', 1)[-1]}={_fmt_value(v)}" for k, v in self.matrix.items()]
        return " ".join([self.experiment, *parts])


@dataclass
class Sweep:
    """A validated sweep file."""

    source: str
    cases: list[Case]
    matrix_keys: list[str]
    paper: dict[str, dict[str, float]] = field(default_factory=dict)
    figures: list[dict[str, Any]] = field(default_factory=list)


def _fmt_value(v: Any) -> str:
    return json.dumps(v) if not isinstance(v, str) else v


def _normalise(x: Any) -> Any:
    """JSON round trip, so stored and fresh settings compare equal (tuples -> lists)."""
    from tactile_nlp.report import _jsonable

    return json.loads(json.dumps(_jsonable(x), sort_keys=True))


def case_settings(problem: Any) -> dict[str, Any]:
    """A problem's settings as a case stores and compares them: without the keys its
    identity leaves out (machine resources such as threads, and keys at their legacy value:
    :func:`tactile_nlp.schema.identity_omissions`), so that a run with more threads, or a
    version that only added keys, reuses the results."""
    d = _normalise(problem.to_dict())
    for path in identity_omissions(problem):
        node = d
        for key in path[:-1]:
            node = node.get(key, {}) if isinstance(node, dict) else {}
        if isinstance(node, dict):
            node.pop(path[-1], None)
    return d


def _hash(x: Any, n: int = 8) -> str:
    return hashlib.sha1(json.dumps(x, sort_keys=True).encode()).hexdigest()[:n]


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9.+=-]+", "_", text).strip("_")[:60] or "case"


def _range_values(source: str, key: str, v: Any) -> list[Any]:
    """A matrix entry: a non-empty list, or an inclusive integer range string ``"0..9"``."""
    if isinstance(v, str):
        m = re.fullmatch(r"\s*(-?\d+)\s*\.\.\s*(-?\d+)\s*", v)
        if m and int(m.group(1)) <= int(m.group(2)):
            return list(range(int(m.group(1)), int(m.group(2)) + 1))
    if isinstance(v, list) and v:
        return v
    raise ProblemError(
        source,
        key,
        f"expected a non-empty list of values or an integer range 'a..b', got {_got(v)}",
    )


def load_sweep(path: str | Path) -> Sweep:
    """Read and validate a sweep file; every case's problem is validated here, up front."""
    path = Path(path)
    return sweep_from_dict(read_yaml_mapping(path), str(path), path.parent)


def _load_base(d: dict, source: str, base_dir: Path) -> tuple[dict, str, Path, str]:
    base = d.get("base")
    if isinstance(base, str):
        p = Path(base).expanduser()
        p = p if p.is_absolute() else base_dir / p
        bd = read_yaml_mapping(p, source=source, key="base", what="problem file")
        return bd, str(p), p.parent, p.stem
    if isinstance(base, dict):
        return base, f"{source}: base", base_dir, Path(source).stem
    raise ProblemError(
        source,
        "base",
        f"expected a problem YAML path or an inline problem mapping, got {_got(base)}",
    )


def sweep_from_dict(d: dict, source: str, base_dir: Path) -> Sweep:
    """Validate a sweep mapping (as read from YAML) and expand it into cases."""
    unknown = [k for k in d if k not in _SWEEP_KEYS]
    if unknown:
        raise ProblemError(
            source, str(unknown[0]), f"unknown key; allowed keys: {', '.join(_SWEEP_KEYS)}"
        )
    base, base_source, problem_dir, base_name = _load_base(d, source, base_dir)
    try:  # the base alone must be a valid problem
        problem_from_dict(base, base_source, base_dir=problem_dir, default_name=base_name)
    except ProblemError as exc:
        raise ProblemError(source, f"base -> {exc.key}" if exc.key else "base", exc.detail) from exc
    default_exp = base.get("name", base_name) if isinstance(base.get("name"), str) else base_name

    matrix_raw = d.get("matrix") or {}
    if not isinstance(matrix_raw, dict):
        raise ProblemError(
            source, "matrix", f"expected a mapping key.path -> list, got {_got(matrix_raw)}"
        )
    matrix = {str(k): _range_values(source, f"matrix.{k}", v) for k, v in matrix_raw.items()}

    cases_raw = d.get("cases")
    specs: list[tuple[str, dict[str, Any], str]] = []  # (name, set, key path for errors)
    if cases_raw is None:
        specs.append((default_exp, {}, "base"))
    else:
        if not isinstance(cases_raw, list) or not cases_raw:
            raise ProblemError(
                source,
                "cases",
                f"expected a non-empty list of {{name, set}}, got {_got(cases_raw)}",
            )
        names: set[str] = set()
        for i, c in enumerate(cases_raw):
            where = f"cases[{i}]"
            if not isinstance(c, dict):
                raise ProblemError(
                    source, where, f"expected a mapping {{name, set}}, got {_got(c)}"
                )
            bad = [k for k in c if k not in ("name", "set")]
            if bad:
                raise ProblemError(
                    source, f"{where}.{bad[0]}", "unknown key; allowed keys: name, set"
                )
            name = c.get("name")
            if not isinstance(name, str) or not name.strip():
                raise ProblemError(
                    source, f"{where}.name", f"expected a non-empty string, got {_got(name)}"
                )
            if name in names:
                raise ProblemError(source, f"{where}.name", f"duplicate case name {name!r}")
            names.add(name)
            sets = c.get("set") or {}
            if not isinstance(sets, dict):
                raise ProblemError(
                    source,
                    f"{where}.set",
                    f"expected a mapping key.path -> value, got {_got(sets)}",
                )
            specs.append((name, {str(k): v for k, v in sets.items()}, where))

    paper = _parse_paper(d.get("paper"), source)
    figures = _parse_figures(d.get("figures"), source)

    # each key path on its own first, so that an error names the line of the sweep file
    checks = [(f"matrix.{k}", k, v[0]) for k, v in matrix.items()]
    checks += [(f"{w}.set.{k}", k, v) for _, sets, w in specs for k, v in sets.items()]
    for where, k, v in checks:
        try:
            apply_overrides(base, [f"{k}={json.dumps(v)}"], base_source)
        except ProblemError as exc:
            raise ProblemError(source, where, exc.detail) from exc

    cases: list[Case] = []
    seen: dict[str, str] = {}
    combos = list(itertools.product(*matrix.values())) if matrix else [()]
    for name, sets, where in specs:
        for combo in combos:
            mvals = dict(zip(matrix.keys(), combo))
            overrides = {**sets, **mvals}
            label = " ".join([name, *(f"{_short(k)}={_fmt_value(v)}" for k, v in mvals.items())])
            ctx = f"{where} ({label})"
            texts = [f"{k}={json.dumps(v)}" for k, v in overrides.items()]
            try:
                pd = apply_overrides(base, texts, base_source)
                pd["name"] = label
                problem = problem_from_dict(
                    pd, base_source, base_dir=problem_dir, default_name=base_name
                )
            except ProblemError as exc:
                raise ProblemError(
                    source, f"{ctx}: {exc.key}" if exc.key else ctx, exc.detail
                ) from exc
            settings = case_settings(problem)
            h = _hash(settings)
            case_id = f"{_slug(label)}-{h}"
            if case_id in seen:
                raise ProblemError(source, ctx, f"same settings as case {seen[case_id]!r}")
            seen[case_id] = label
            cases.append(Case(case_id, name, mvals, overrides, problem, settings, h))
    return Sweep(source, cases, list(matrix), paper, figures)


def _parse_paper(raw: Any, source: str) -> dict[str, dict[str, float]]:
    if raw is None:
        return {}
    if not isinstance(raw, dict):
        raise ProblemError(
            source,
            "paper",
            f"expected a mapping name -> {{G_mm, resnorm, time_s}}, got {_got(raw)}",
        )
    out: dict[str, dict[str, float]] = {}
    for name, vals in raw.items():
        if not isinstance(vals, dict):
            raise ProblemError(source, f"paper.{name}", f"expected a mapping, got {_got(vals)}")
        entry = {}
        for k, v in vals.items():
            if k not in _PAPER_KEYS:
                raise ProblemError(
                    source,
                    f"paper.{name}.{k}",
                    f"unknown key; allowed keys: {', '.join(_PAPER_KEYS)}",
                )
            if not isinstance(v, (int, float)) or isinstance(v, bool):
                raise ProblemError(source, f"paper.{name}.{k}", f"expected a number, got {_got(v)}")
            entry[k] = float(v)
        out[str(name)] = entry
    return out


def _parse_figures(raw: Any, source: str) -> list[dict[str, Any]]:
    if raw is None:
        return []
    if not isinstance(raw, list):
        raise ProblemError(source, "figures", f"expected a list, got {_got(raw)}")
    for i, f in enumerate(raw):
        key = f"figures[{i}]"
        if not isinstance(f, dict) or f.get("type") not in ("bars", "noise"):
            raise ProblemError(source, f"{key}.type", "expected a mapping with type: bars | noise")
        if not isinstance(f.get("file"), str) or not f["file"].endswith(".png"):
            raise ProblemError(
                source, f"{key}.file", f"expected a PNG file name, got {_got(f.get('file'))}"
            )
        if f["type"] == "noise":
            panels = f.get("panels")
            if not isinstance(panels, list) or not panels:
                raise ProblemError(
                    source,
                    f"{key}.panels",
                    "expected a non-empty list of {title, x, xlabel, experiments}",
                )
            for j, p in enumerate(panels):
                if (
                    not isinstance(p, dict)
                    or not isinstance(p.get("x"), str)
                    or not isinstance(p.get("experiments"), list)
                ):
                    raise ProblemError(
                        source,
                        f"{key}.panels[{j}]",
                        "expected x: key.path and experiments: [case names]",
                    )
    return raw


# --------------------------------------------------------------------------------------------
# Work done in worker processes
# --------------------------------------------------------------------------------------------


def log_key(problem: Problem) -> str | None:
    """Cache key of a simulated log (None: the problem reads a log file, nothing to cache)."""
    if problem.data.simulate is None:
        return None
    d = problem.to_dict()
    return _hash(_normalise({k: d[k] for k in LOG_SECTIONS}), 16)


def simulate_to_cache(problem: Problem, path: str) -> float:
    """Simulate the problem's log and save it atomically as NPZ; returns seconds taken."""
    from tactile_nlp.contact_log import save_npz
    from tactile_nlp.pipeline import simulate_problem

    t0 = time.perf_counter()
    log, _ = simulate_problem(problem)
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=p.parent, prefix=f".{p.name}.", suffix=".tmp")
    os.close(fd)
    try:
        save_npz(log, tmp)
        os.replace(tmp, p)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return time.perf_counter() - t0


def run_case(
    problem: Problem, meta: dict[str, Any], log_path: str | None, plots_dir: str | None
) -> dict[str, Any]:
    """Solve one case; returns {"ok": True, "summary": ...} or {"ok": False, "error": ...}.

    Exceptions are caught and returned so that one bad case never stops the sweep. With
    ``plots_dir`` the figures (and poses.csv) are written there, via a temporary folder.
    """
    from tactile_nlp.contact_log import load_npz
    from tactile_nlp.pipeline import Truth, estimate, load_data, summary

    t0 = time.perf_counter()
    try:
        if log_path is not None:
            log = load_npz(log_path)
            truth = Truth(problem.object.vertices(), log.true_pose)
        else:
            log, truth, _ = load_data(problem)
        t_load = time.perf_counter() - t0
        result = estimate(problem, log, truth)
        info = summary(problem, result, time.perf_counter() - t0)
        info["time"]["load_s"] = t_load
        info["sweep"] = meta
        if plots_dir is not None:
            _write_plots(Path(plots_dir), info, result, log, truth, problem)
        return {"ok": True, "summary": info}
    except Exception as exc:  # noqa: BLE001 - recorded as a failed case, the sweep goes on
        tb = traceback.format_exc(limit=4)
        return {
            "ok": False,
            "error": f"{type(exc).__name__}: {exc}",
            "traceback": tb,
            "elapsed_s": time.perf_counter() - t0,
        }


def _write_plots(
    case_dir: Path, info: dict, result: Any, log: Any, truth: Any, problem: Problem
) -> None:
    from tactile_nlp.report import write_estimate

    case_dir.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=case_dir.parent, prefix=f".{case_dir.name}.plots."))
    try:
        files = write_estimate(
            tmp, info, result, log, truth, problem.estimator_probe_radius(), plots=True
        )
        case_dir.mkdir(parents=True, exist_ok=True)
        for f in files:
            if f.name != "result.json":  # the sweep writes result.json last, as the done mark
                os.replace(f, case_dir / f.name)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


# --------------------------------------------------------------------------------------------
# Scheduling
# --------------------------------------------------------------------------------------------


class _Executor:
    """Minimal interface over a process pool or a Dask client: submit and wait."""

    def submit(self, fn: Callable[..., Any], *args: Any) -> Any:
        raise NotImplementedError

    def wait(self, futures: set[Any]) -> set[Any]:
        raise NotImplementedError

    def result(self, fut: Any) -> Any:
        return fut.result()

    def broken(self, exc: BaseException) -> bool:
        return False

    def restart(self) -> None:
        raise NotImplementedError

    def close(self, cancel: bool = False) -> None:
        raise NotImplementedError


class _PoolExecutor(_Executor):
    def __init__(self, workers: int) -> None:
        self.workers = workers
        self.pool = cf.ProcessPoolExecutor(max_workers=workers)

    def submit(self, fn: Callable[..., Any], *args: Any) -> Any:
        return self.pool.submit(fn, *args)

    def wait(self, futures: set[Any]) -> set[Any]:
        done, _ = cf.wait(futures, return_when=cf.FIRST_COMPLETED)
        return done

    def broken(self, exc: BaseException) -> bool:
        return isinstance(exc, BrokenProcessPool)

    def restart(self) -> None:
        self.pool.shutdown(wait=False, cancel_futures=True)
        self.pool = cf.ProcessPoolExecutor(max_workers=self.workers)

    def close(self, cancel: bool = False) -> None:
        self.pool.shutdown(wait=not cancel, cancel_futures=cancel)


class _DaskExecutor(_Executor):
    def __init__(self, address: str) -> None:
        from distributed import Client

        self.client = Client(address)

    def submit(self, fn: Callable[..., Any], *args: Any) -> Any:
        return self.client.submit(fn, *args, pure=False)

    def wait(self, futures: set[Any]) -> set[Any]:
        from distributed import wait

        done, _ = wait(list(futures), return_when="FIRST_COMPLETED")
        return set(done)

    def close(self, cancel: bool = False) -> None:
        self.client.close()


@dataclass
class _Progress:
    total: int
    skipped: int = 0
    done: int = 0
    failed: int = 0
    t0: float = field(default_factory=time.perf_counter)

    def line(self, note: str = "") -> None:
        el = time.perf_counter() - self.t0
        finished = self.done + self.failed
        left = self.total - self.skipped - finished
        eta = "?" if finished == 0 else f"{el / finished * left:.0f} s"
        msg = (
            f"[sweep] {self.skipped + finished}/{self.total} ({self.done} done, "
            f"{self.failed} failed, {self.skipped} skipped), elapsed {el:.0f} s, ETA {eta}"
        )
        print(msg + (f"  {note}" if note else ""), file=sys.stderr, flush=True)


def _case_dir(out: Path, case: Case) -> Path:
    return out / "cases" / case.case_id


def _settings_match(stored: Any, case: Case) -> bool:
    """The stored settings are this case's, read with today's schema.

    A result written before a key existed lacks it; read again through
    :func:`problem_from_dict`, the key gets its default, which does what the old version
    did unless the key declares otherwise in the schema: then it counts as the value the
    old version behaved as, where this case computes the same
    (``legacy`` metadata, :func:`tactile_nlp.schema.fill_legacy_keys`).
    """
    if not isinstance(stored, dict):
        return False
    if stored == case.settings:
        return True
    filled = fill_legacy_keys(stored, case.problem)
    if filled is None:
        return False
    try:
        upgraded = problem_from_dict(filled, case.problem.source, base_dir=case.problem.base_dir)
    except ProblemError:
        return False
    return case_settings(upgraded) == case.settings


def _adopt_moved_results(out: Path, cases: list[Case]) -> int:
    """Rename case folders whose id changed (the id hashes the settings, so a new option's
    default changes it) but whose result matches: found by the same label prefix."""
    cases_dir = out / "cases"
    if not cases_dir.is_dir():
        return 0
    moved = 0
    for c in cases:
        target = _case_dir(out, c)
        if (target / "result.json").exists():
            continue
        prefix = c.case_id.rsplit("-", 1)[0] + "-"
        for d in sorted(cases_dir.glob(prefix + "*")):
            rest = d.name[len(prefix):]
            if d == target or not re.fullmatch(r"[0-9a-f]+", rest) or not d.is_dir():
                continue
            stored = _read_json(d / "result.json")
            if stored is not None and _settings_match(stored.get("settings"), c):
                if target.exists():
                    shutil.rmtree(target)
                os.replace(d, target)
                moved += 1
                break
    return moved


def _is_done(out: Path, case: Case, plots: bool = False) -> bool:
    """result.json exists and holds this case's settings (and, with ``plots``, the case's
    figures exist too: a case finished without them is solved again to draw them)."""
    d = _case_dir(out, case)
    try:
        stored = json.loads((d / "result.json").read_text())
    except (OSError, ValueError):
        return False
    if plots and not all((d / f).exists() for f in CASE_FIGURES):
        return False
    return _settings_match(stored.get("settings"), case)


def _meta(case: Case) -> dict[str, Any]:
    return {
        "case_id": case.case_id,
        "experiment": case.experiment,
        "label": case.label,
        "matrix": case.matrix,
        "overrides": case.overrides,
        "settings_hash": case.settings_hash,
    }


def run_sweep(
    sweep: Sweep,
    out: Path,
    *,
    workers: int | None = None,
    force: bool = False,
    plots: bool = False,
    executor: str = "process",
    scheduler: str | None = None,
) -> dict[str, Any]:
    """Run every pending case of ``sweep`` into ``out``; returns counts and wall time."""
    from tactile_nlp.report import write_json_atomic

    out.mkdir(parents=True, exist_ok=True)
    logs_dir = out / ".logs"
    logs_dir.mkdir(exist_ok=True)
    (logs_dir / ".gitignore").write_text("*\n")
    t0 = time.perf_counter()
    moved = _adopt_moved_results(out, sweep.cases)
    if moved:
        print(f"[sweep] {moved} finished cases found under their previous folder names "
              "(renamed)", file=sys.stderr, flush=True)
    pending: list[Case] = []
    prog = _Progress(len(sweep.cases))
    for c in sweep.cases:
        if not force and _is_done(out, c, plots):
            prog.skipped += 1
        else:
            pending.append(c)
    print(
        f"[sweep] {sweep.source}: {len(sweep.cases)} cases, {prog.skipped} already done, "
        f"{len(pending)} to run -> {out}",
        file=sys.stderr,
        flush=True,
    )

    by_log: dict[str, list[Case]] = {}
    ready: list[Case] = []
    for c in pending:
        k = log_key(c.problem)
        if k is None or (logs_dir / f"{k}.npz").exists():
            ready.append(c)
        else:
            by_log.setdefault(k, []).append(c)

    if not pending:
        return {
            "total": len(sweep.cases),
            "skipped": prog.skipped,
            "done": 0,
            "failed": 0,
            "wall_s": time.perf_counter() - t0,
        }

    ex: _Executor
    if executor == "dask":
        if not scheduler:
            raise ProblemError(sweep.source, "", "--executor dask needs --scheduler ADDRESS")
        ex = _DaskExecutor(scheduler)
    else:
        ex = _PoolExecutor(workers or os.cpu_count() or 1)

    running: dict[Any, tuple[str, Any]] = {}  # future -> ("sim", key) | ("case", Case)
    crashes: dict[str, int] = {}
    isolate: list[tuple[str, Any]] = []  # tasks in flight when a worker died: rerun one by one

    def submit(task: tuple[str, Any]) -> None:
        kind, obj = task
        if kind == "sim":
            c0 = by_log[obj][0]
            fut = ex.submit(simulate_to_cache, c0.problem, str(logs_dir / f"{obj}.npz"))
        else:
            k = log_key(obj.problem)
            lp = str(logs_dir / f"{k}.npz") if k is not None else None
            pdir = str(_case_dir(out, obj)) if plots else None
            fut = ex.submit(run_case, obj.problem, _meta(obj), lp, pdir)
        running[fut] = task

    def record_failure(case: Case, error: str, tb: str = "") -> None:
        d = _case_dir(out, case)
        write_json_atomic(
            d / "failed.json",
            {"error": error, "traceback": tb, "sweep": _meta(case), "settings": case.settings},
        )
        (d / "result.json").unlink(missing_ok=True)  # a forced rerun that failed
        prog.failed += 1
        prog.line(f"FAILED {case.case_id}: {error.splitlines()[0][:200]}")

    def finish(task: tuple[str, Any], res: Any, exc: BaseException | None) -> None:
        kind, obj = task
        if kind == "sim":
            if exc is not None:
                for c in by_log[obj]:
                    record_failure(c, f"simulation failed: {type(exc).__name__}: {exc}")
            else:
                for c in by_log[obj]:
                    queue.append(("case", c))
            return
        case: Case = obj
        if exc is not None:
            record_failure(case, f"{type(exc).__name__}: {exc}")
        elif not res["ok"]:
            record_failure(case, res["error"], res.get("traceback", ""))
        else:
            d = _case_dir(out, case)
            write_json_atomic(d / "result.json", res["summary"])
            (d / "failed.json").unlink(missing_ok=True)
            s = res["summary"]
            if s["success"]:
                prog.done += 1
            else:
                prog.failed += 1
            g = s.get("G_mm")
            prog.line(
                f"{case.case_id}: {s['status']}, {s['iterations']} it, "
                f"G = {'n/a' if g is None else f'{g:.3f}'} mm"
            )

    queue: list[tuple[str, Any]] = [("sim", k) for k in by_log] + [("case", c) for c in ready]
    limit = 4 * (workers or os.cpu_count() or 1) if executor != "dask" else 10**9
    try:
        while queue or running or isolate:
            if isolate and not running:
                submit(isolate.pop(0))  # one at a time: a second death is this task's own
            elif not isolate:
                while queue and len(running) < limit:
                    submit(queue.pop(0))
            done = ex.wait(set(running))
            broken = False
            for fut in done:
                task = running.pop(fut)
                try:
                    res, exc = ex.result(fut), None
                except BaseException as e:  # noqa: BLE001 - worker crash or task error
                    if isinstance(e, KeyboardInterrupt):
                        raise
                    res, exc = None, e
                if exc is not None and ex.broken(exc):
                    broken = True
                    name = task[1] if task[0] == "sim" else task[1].case_id
                    crashes[name] = crashes.get(name, 0) + 1
                    if crashes[name] >= 2:
                        finish(
                            task,
                            None,
                            RuntimeError(f"worker process died while running this task ({exc})"),
                        )
                    else:
                        isolate.append(task)
                    continue
                finish(task, res, exc)
            if broken:
                for task in list(running.values()):  # siblings of the crash: rerun them
                    name = task[1] if task[0] == "sim" else task[1].case_id
                    crashes[name] = crashes.get(name, 0) + 1
                    if crashes[name] >= 2:
                        finish(
                            task, None, RuntimeError("worker process died while running this task")
                        )
                    else:
                        isolate.append(task)
                running.clear()
                prog.line("a worker process died; restarting the pool")
                ex.restart()
    except KeyboardInterrupt:
        ex.close(cancel=True)
        raise
    ex.close()
    return {
        "total": len(sweep.cases),
        "skipped": prog.skipped,
        "done": prog.done,
        "failed": prog.failed,
        "wall_s": time.perf_counter() - t0,
    }


# --------------------------------------------------------------------------------------------
# Tables and figures
# --------------------------------------------------------------------------------------------

COLUMNS = (
    "case_id",
    "experiment",
    "formulation",
    "G_mm",
    "resnorm",
    "time_s",
    "iterations",
    "status",
    "failed",
    "paper_G_mm",
    "paper_resnorm",
    "paper_time_s",
    "error",
)


def _short(key: str) -> str:
    return key.rsplit(".", 1)[-1]


def collect_rows(sweep: Sweep, out: Path) -> list[dict[str, Any]]:
    """One row per case, from the files under OUT/cases (pending cases included)."""
    rows = []
    for c in sweep.cases:
        d = _case_dir(out, c)
        row: dict[str, Any] = {
            "case_id": c.case_id,
            "experiment": c.experiment,
            "formulation": c.problem.estimation.motion,
        }
        for k in sweep.matrix_keys:
            if k != "estimation.motion":
                row[_short(k)] = c.matrix[k]
        for k in ("G_mm", "resnorm", "time_s", "iterations"):
            row[k] = None
        row.update(status="pending", failed=True, error="")
        res = _read_json(d / "result.json")
        if res is not None and _settings_match(res.get("settings"), c):
            t = res["time"]
            row.update(
                G_mm=res.get("G_mm"),
                resnorm=res.get("cost"),
                time_s=t["build_s"] + t["guess_s"] + t["solve_s"],
                iterations=res.get("iterations"),
                status=res.get("status"),
                failed=not res.get("success"),
            )
            if not res.get("success"):
                row["error"] = "; ".join(res.get("warnings", []))
        else:
            fail = _read_json(d / "failed.json")
            if fail is not None and _settings_match(fail.get("settings"), c):
                row.update(status="error", error=fail.get("error", ""))
        p = sweep.paper.get(c.experiment, {})
        for k in _PAPER_KEYS:
            row[f"paper_{k}"] = p.get(k)
        row["x_values"] = {k: _get_path(c.settings, k) for k in _figure_keys(sweep)}
        rows.append(row)
    return rows


def _figure_keys(sweep: Sweep) -> list[str]:
    return [p["x"] for f in sweep.figures if f["type"] == "noise" for p in f["panels"]]


def _get_path(d: dict, key: str) -> Any:
    node: Any = d
    for k in key.split("."):
        if not isinstance(node, dict) or k not in node:
            return None
        node = node[k]
    return node


def _read_json(p: Path) -> dict | None:
    try:
        return json.loads(p.read_text())
    except (OSError, ValueError):
        return None


def _cell(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        if v == 0:
            return "0"
        return f"{v:.3g}" if abs(v) >= 1e-3 and abs(v) < 1e5 else f"{v:.2e}"
    return str(v)


def _columns(sweep: Sweep, rows: list[dict]) -> list[str]:
    extra = [_short(k) for k in sweep.matrix_keys if k != "estimation.motion"]
    cols = ["case_id", "experiment", *extra, *COLUMNS[2:]]
    if not sweep.paper:
        cols = [c for c in cols if not c.startswith("paper_")]
    return cols


def write_tables(sweep: Sweep, out: Path, rows: list[dict]) -> list[Path]:
    """OUT/table.csv, OUT/table.md (one row per case) and OUT/summary.md (over seeds)."""
    cols = _columns(sweep, rows)
    csv_path, md_path, sum_path = out / "table.csv", out / "table.md", out / "summary.md"
    _atomic_text(csv_path, _csv_text(cols, rows))
    head = {
        "G_mm": "G (mm)",
        "resnorm": "Resnorm",
        "time_s": "time (s)",
        "iterations": "IPOPT it",
        "paper_G_mm": "paper G (mm)",
        "paper_resnorm": "paper Resnorm",
        "paper_time_s": "paper time (s)",
    }
    md_cols = [c for c in cols if c not in ("case_id", "error")]
    lines = [
        f"# {Path(sweep.source).name}: one row per case",
        "",
        "G: the paper's metric (Eq. 10, mm); Resnorm: final cost; time: build + guess + "
        "IPOPT wall time of the case (the shared, cached log simulation is excluded); "
        "failed: raised or IPOPT did not converge.",
        "",
        "| " + " | ".join(head.get(c, c) for c in md_cols) + " |",
        "|" + "|".join("---" for _ in md_cols) + "|",
    ]
    for r in rows:
        lines.append("| " + " | ".join(_cell(r.get(c)) for c in md_cols) + " |")
    errs = [r for r in rows if r.get("error")]
    if errs:
        lines += ["", "Errors:", ""] + [f"- {r['case_id']}: {r['error']}" for r in errs]
    _atomic_text(md_path, "\n".join(lines) + "\n")
    _atomic_text(sum_path, _summary_md(sweep, rows))
    return [csv_path, md_path, sum_path]


def _csv_text(cols: list[str], rows: list[dict]) -> str:
    import io

    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)
    for r in rows:
        w.writerow(["" if r.get(c) is None else r.get(c) for c in cols])
    return buf.getvalue()


def group_rows(sweep: Sweep, rows: list[dict]) -> dict[tuple, list[dict]]:
    """Rows grouped by everything but the seed-like matrix keys."""
    keys = [
        "experiment",
        *[_short(k) for k in sweep.matrix_keys if k not in SEED_KEYS and k != "estimation.motion"],
        "formulation",
    ]
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        groups.setdefault(tuple((k, r.get(k)) for k in keys), []).append(r)
    return groups


def _mean_std(vals: list[float]) -> tuple[float, float]:
    m = sum(vals) / len(vals)
    s = math.sqrt(sum((v - m) ** 2 for v in vals) / (len(vals) - 1)) if len(vals) > 1 else 0.0
    return m, s


def _summary_md(sweep: Sweep, rows: list[dict]) -> str:
    groups = group_rows(sweep, rows)
    gkeys = [k for k, _ in next(iter(groups))] if groups else []
    cols = [*gkeys, "n ok / n", "G (mm) mean ± std", "Resnorm mean ± std", "time (s) mean ± std"]
    if sweep.paper:
        cols.append("paper G (mm)")
    seeds = [k for k in sweep.matrix_keys if k in SEED_KEYS]
    lines = [
        f"# {Path(sweep.source).name}: aggregated over {', '.join(seeds) or 'nothing'}",
        "",
        "Mean ± sample std over the converged cases of each group.",
        "",
        "| " + " | ".join(cols) + " |",
        "|" + "|".join("---" for _ in cols) + "|",
    ]
    for g, rs in groups.items():
        ok = [r for r in rs if not r["failed"] and r["G_mm"] is not None]
        cells = [_cell(v) for _, v in g] + [f"{len(ok)} / {len(rs)}"]
        for k in ("G_mm", "resnorm", "time_s"):
            if ok:
                m, s = _mean_std([float(r[k]) for r in ok])
                cells.append(f"{_cell(m)} ± {_cell(s)}")
            else:
                cells.append("")
        if sweep.paper:
            cells.append(_cell(rs[0].get("paper_G_mm")))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _atomic_text(path: Path, text: str) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_figures(sweep: Sweep, out: Path, rows: list[dict]) -> list[Path]:
    """The figures the sweep file asks for (bars of G, Fig. 8 noise sensitivity)."""
    from tactile_nlp import plotting

    written = []
    for f in sweep.figures:
        if f["type"] == "bars":
            value = f.get("value", "G_mm")
            brows = [r for r in rows if not r["failed"]]
            for r in brows:  # one bar per experiment label; matrix values join the label
                extra = [
                    f"{k}={r[k]}"
                    for k in (_short(m) for m in sweep.matrix_keys if m != "estimation.motion")
                ]
                r["bar_label"] = " ".join([r["experiment"], *extra])
            if brows:
                written.append(
                    plotting.plot_bars(
                        out / f["file"],
                        brows,
                        value,
                        "bar_label",
                        "formulation",
                        ylabel=f.get("ylabel"),
                    )
                )
            continue
        panels = []
        for p in f["panels"]:
            series = []
            for form in dict.fromkeys(r["formulation"] for r in rows):
                pts: dict[float, list[float]] = {}
                for r in rows:
                    if (
                        r["experiment"] in p["experiments"]
                        and r["formulation"] == form
                        and not r["failed"]
                        and r["G_mm"] is not None
                    ):
                        pts.setdefault(float(r["x_values"][p["x"]]), []).append(float(r["G_mm"]))
                if pts:
                    xs = sorted(pts)
                    ms = [_mean_std(pts[x]) for x in xs]
                    series.append(
                        {
                            "x": xs,
                            "mean": [m for m, _ in ms],
                            "std": [s for _, s in ms],
                            "label": f"motion {form}",
                        }
                    )
            panels.append(
                {"title": p.get("title", ""), "xlabel": p.get("xlabel", p["x"]), "series": series}
            )
        written.append(plotting.plot_noise_sensitivity(out / f["file"], panels))
    return written


# --------------------------------------------------------------------------------------------
# Command line
# --------------------------------------------------------------------------------------------


def register(subparsers: Any) -> None:
    """Add the ``sweep`` sub-command."""
    p = subparsers.add_parser(
        "sweep",
        help="run a sweep file's cases in parallel; write per-case results and tables",
        description="Expand a sweep file (base problem x matrix / cases), solve every case in "
        "parallel worker processes (or on a Dask cluster), write OUT/cases/<id>/result.json, "
        "OUT/table.csv, OUT/table.md, OUT/summary.md and figures. Resumable: finished cases "
        "with unchanged settings are skipped. Exit code 3 if any case failed.",
    )
    p.add_argument("sweep", type=Path, help="sweep YAML file")
    p.add_argument("--out", type=Path, required=True, help="output folder")
    p.add_argument(
        "--workers", type=int, default=None, help="worker processes (default: os.cpu_count())"
    )
    p.add_argument("--force", action="store_true", help="redo cases that are already done")
    p.add_argument(
        "--plots",
        action="store_true",
        help="also write each case's figures (re-solving finished cases that lack them)",
    )
    p.add_argument(
        "--executor",
        choices=("process", "dask"),
        default="process",
        help="local process pool (default) or an existing Dask cluster",
    )
    p.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="Dask scheduler address, e.g. tcp://127.0.0.1:8786",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run the sweep, then write tables and figures; 0 if every case succeeded, else 3."""
    sweep = load_sweep(args.sweep)
    out: Path = args.out
    rows: list[dict[str, Any]] = []
    stats: dict[str, Any] = {}
    try:
        stats = run_sweep(
            sweep,
            out,
            workers=args.workers,
            force=args.force,
            plots=args.plots,
            executor=args.executor,
            scheduler=args.scheduler,
        )
    finally:  # also after Ctrl-C: tables of what is finished
        if out.exists():
            rows = collect_rows(sweep, out)
            write_tables(sweep, out, rows)
    files = write_figures(sweep, out, rows)
    n_bad = sum(1 for r in rows if r["failed"])
    print(
        f"[sweep] finished in {stats['wall_s']:.1f} s: {stats['done']} solved, "
        f"{stats['failed']} failed, {stats['skipped']} skipped; {n_bad} of {len(rows)} rows "
        "failed or pending",
        file=sys.stderr,
        flush=True,
    )
    for f in [out / "table.csv", out / "table.md", out / "summary.md", *files]:
        print(f)
    return EXIT_OK if n_bad == 0 else EXIT_FAILED
