"""The sweep file: read it, validate it, expand it into cases.

A sweep file (YAML) names a ``base`` problem (a path relative to the sweep file, or an
inline problem mapping) and the variants to run: ``matrix`` (key.path -> list of values,
Cartesian product), ``cases`` (a list of ``{name, set: {key.path: value}}``), or both
(every case crossed with the matrix). Optional ``paper`` (experiment name -> {G_mm,
resnorm, time_s}) is printed beside our numbers, and ``figures`` draws bar charts or Fig. 8
noise-sensitivity plots from the table. Every case's problem is validated here, before
anything runs, and errors name the sweep file and the key.
"""

from __future__ import annotations

import itertools
import json
import logging
import math
import re
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from tactile_nlp.config.problem import Problem, _got, apply_overrides, problem_from_dict
from tactile_nlp.config.schema import did_you_mean
from tactile_nlp.config.yaml_io import ProblemError, read_yaml_mapping
from tactile_nlp.estimate.data_checks import check_simulated_knots
from tactile_nlp.sweep.case_identity import case_id_for, case_settings, settings_hash

SWEEP_KEYS = ("base", "matrix", "cases", "paper", "figures", "description")
PAPER_KEYS = ("G_mm", "resnorm", "time_s")
# At most this many cases in one sweep file: each is validated when the file is read (about
# 3 ms) and solved (1 s for the tiniest problems, minutes for the shipped ones): 10,000 are a
# day of solving on a few cores; a bigger study is several sweep files.
MAX_CASES = 10_000
_log = logging.getLogger("tactile_nlp.sweep")
SEED_KEYS = ("data.simulate.seed",)  # matrix keys aggregated over in summary.md
FORMULATION_KEY = "estimation.motion"  # shown as the ``formulation`` column, not by its name


@dataclass
class Case:
    """One problem of a sweep."""

    case_id: str  # readable name + short hash of the full settings (folder name)
    experiment: str  # the case's name (``cases[i].name``, or the base problem's name)
    matrix: dict[str, Any]  # matrix key.path -> value of this case
    overrides: dict[str, Any]  # all key.path -> value applied to the base problem
    problem: Problem
    settings: dict[str, Any]  # problem.to_dict(), JSON-normalised, resources left out
    settings_hash: str

    @property
    def label(self) -> str:
        """Experiment plus matrix values, e.g. ``P+S motion=hard``."""
        parts = [f"{short_key(k)}={fmt_value(v)}" for k, v in self.matrix.items()]
        return " ".join([self.experiment, *parts])


@dataclass
class Sweep:
    """A validated sweep file."""

    source: str
    cases: list[Case]
    matrix_keys: list[str]
    paper: dict[str, dict[str, float]] = field(default_factory=dict)
    figures: list[dict[str, Any]] = field(default_factory=list)

    def column_keys(self) -> list[str]:
        """Matrix keys that get a column of their own (all but the formulation)."""
        return [k for k in self.matrix_keys if k != FORMULATION_KEY]

    def figure_x_keys(self) -> list[str]:
        """Settings key paths the noise figures plot along x."""
        return [p["x"] for f in self.figures if f["type"] == "noise" for p in f["panels"]]


def short_key(key: str) -> str:
    """The last part of a key path: a column name (``data.simulate.seed`` -> ``seed``)."""
    return key.rsplit(".", 1)[-1]


def fmt_value(v: Any) -> str:
    """A matrix value as it appears in a case label."""
    return json.dumps(v) if not isinstance(v, str) else v


def load_sweep(path: str | Path) -> Sweep:
    """Read and validate a sweep file; every case's problem is validated here, up front."""
    path = Path(path)
    return sweep_from_dict(read_yaml_mapping(path), str(path), path.parent)


def sweep_from_dict(d: dict, source: str, base_dir: Path) -> Sweep:
    """Validate a sweep mapping (as read from YAML) and expand it into cases."""
    unknown = [k for k in d if k not in SWEEP_KEYS]
    if unknown:
        raise ProblemError(
            source, str(unknown[0]), f"unknown key; {did_you_mean(unknown[0], list(SWEEP_KEYS))}"
            f"allowed keys: {', '.join(SWEEP_KEYS)}"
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
    specs = _parse_cases(d.get("cases"), source, default_exp)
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

    base_ctx = (base, base_source, problem_dir, base_name)
    cases = _expand(specs, matrix, base_ctx, source)
    return Sweep(source, cases, list(matrix), paper, figures)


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


def _range_values(source: str, key: str, v: Any) -> list[Any]:
    """A matrix entry: a non-empty list, or an inclusive integer range string ``"0..9"``."""
    if isinstance(v, str):
        m = re.fullmatch(r"\s*(-?\d+)\s*\.\.\s*(-?\d+)\s*", v)
        if m and int(m.group(1)) <= int(m.group(2)):
            a, b = int(m.group(1)), int(m.group(2))
            if b - a + 1 > MAX_CASES:
                raise ProblemError(source, key, f"the range {v.strip()!r} has {b - a + 1:,} "
                                   f"values, more than a sweep's {MAX_CASES:,} cases")
            return list(range(a, b + 1))
    if isinstance(v, list) and v:
        return v
    raise ProblemError(
        source,
        key,
        f"expected a non-empty list of values or an integer range 'a..b', got {_got(v)}",
    )


def _parse_cases(raw: Any, source: str, default_exp: str) -> list[tuple[str, dict, str]]:
    """``cases`` as (name, {key.path: value}, key path for errors); the base alone if none."""
    if raw is None:
        return [(default_exp, {}, "base")]
    if not isinstance(raw, list) or not raw:
        raise ProblemError(
            source, "cases", f"expected a non-empty list of {{name, set}}, got {_got(raw)}"
        )
    specs: list[tuple[str, dict[str, Any], str]] = []
    names: set[str] = set()
    for i, c in enumerate(raw):
        where = f"cases[{i}]"
        if not isinstance(c, dict):
            raise ProblemError(source, where, f"expected a mapping {{name, set}}, got {_got(c)}")
        bad = [k for k in c if k not in ("name", "set")]
        if bad:
            raise ProblemError(source, f"{where}.{bad[0]}", "unknown key; "
                               f"{did_you_mean(bad[0], ['name', 'set'])}allowed keys: name, set")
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
                source, f"{where}.set", f"expected a mapping key.path -> value, got {_got(sets)}"
            )
        specs.append((name, {str(k): v for k, v in sets.items()}, where))
    return specs


def _expand(
    specs: list[tuple[str, dict, str]], matrix: dict[str, list], base_ctx: tuple, source: str
) -> list[Case]:
    """Every case crossed with the matrix, each a validated problem with its id."""
    base, base_source, problem_dir, base_name = base_ctx
    cases: list[Case] = []
    seen: dict[str, str] = {}
    n = len(specs) * math.prod(len(v) for v in matrix.values())
    if n > MAX_CASES:
        sizes = " x ".join([str(len(specs))] * (len(specs) > 1) +
                           [str(len(v)) for v in matrix.values()])
        raise ProblemError(source, "matrix" if matrix else "cases",
                           f"{sizes} = {n:,} cases, more than a sweep's {MAX_CASES:,}: split "
                           "the study into several sweep files")
    combos = list(itertools.product(*matrix.values())) if matrix else [()]
    t_last = time.monotonic()
    if n > 500:
        _log.info("[sweep] %s: validating %d cases ...", source, n)
    for name, sets, where in specs:
        for combo in combos:
            mvals = dict(zip(matrix.keys(), combo))
            overrides = {**sets, **mvals}
            label = " ".join([name, *(f"{short_key(k)}={fmt_value(v)}" for k, v in mvals.items())])
            ctx = f"{where} ({label})"
            texts = [f"{k}={json.dumps(v)}" for k, v in overrides.items()]
            try:
                pd = apply_overrides(base, texts, base_source)
                pd["name"] = label
                problem = problem_from_dict(
                    pd, base_source, base_dir=problem_dir, default_name=base_name
                )
                check_simulated_knots(problem)  # every case is solved
            except ProblemError as exc:
                raise ProblemError(
                    source, f"{ctx}: {exc.key}" if exc.key else ctx, exc.detail
                ) from exc
            settings = case_settings(problem)
            h = settings_hash(settings)
            case_id = case_id_for(label, h)
            if case_id in seen:
                raise ProblemError(source, ctx, f"same settings as case {seen[case_id]!r}")
            seen[case_id] = label
            cases.append(Case(case_id, name, mvals, overrides, problem, settings, h))
            if time.monotonic() - t_last > 5.0:
                t_last = time.monotonic()
                _log.info("[sweep] %d of %d cases validated", len(cases), n)
    return cases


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
            if k not in PAPER_KEYS:
                raise ProblemError(
                    source,
                    f"paper.{name}.{k}",
                    f"unknown key; allowed keys: {', '.join(PAPER_KEYS)}",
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
