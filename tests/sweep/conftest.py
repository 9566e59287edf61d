"""Fixtures of the sweep tests: a tiny sweep file over the square, and readers of what a
sweep wrote (the root tests/conftest.py applies too)."""

from __future__ import annotations

import csv
from collections.abc import Callable
from pathlib import Path

import pytest

# A tiny, fast problem: 600 steps, T = 60 knots, 6 control points, pose-only (converges in
# ~10 IPOPT iterations). Seeds matter because of the contact noise.
TINY_MATRIX = """
matrix:
  data.simulate.steps: [600]
  data.simulate.noise.contact_mm: [0.1]
  estimation.subsample: [10]
  estimation.control_points: [6]
  estimation.solver.max_iter: [50]
  estimation.motion: [hard, soft]
  data.simulate.seed: [0, 1]
"""
# mode P with the first pose given (the simulation's, as vision would give it): the 600
# steps push one face only, so without it no pose is pinned down by the data (exit 3)
ONE_CASE = ("cases:\n  - {name: P, set: {estimation.mode: P, "
            "estimation.initial_guess.pose: [0, 0, 0]}}\n")


@pytest.fixture
def tiny_sweep_text(square_yaml: Path) -> str:
    """The tiny sweep file's base and matrix (2 formulations x 2 seeds), without cases."""
    return f"base: {square_yaml}\n" + TINY_MATRIX


@pytest.fixture
def tiny_sweep(tiny_sweep_text: str, write_file: Callable[..., Path]) -> Callable[..., Path]:
    """``tiny_sweep(cases=...)``: write the tiny sweep with these ``cases:`` (default: one
    case, P) as ``sweep.yaml``; returns its path."""

    def make(cases: str = ONE_CASE) -> Path:
        return write_file(tiny_sweep_text + cases, "sweep.yaml")

    return make


def result_mtimes(out: Path) -> dict[str, int]:
    """Case folder -> mtime (ns) of its result.json: what a rerun must not touch."""
    return {p.parent.name: p.stat().st_mtime_ns for p in out.glob("cases/*/result.json")}


def table_rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


@pytest.fixture
def mtimes() -> Callable[[Path], dict[str, int]]:
    """``mtimes(out)``: case folder -> mtime (ns) of its result.json."""
    return result_mtimes


@pytest.fixture
def read_csv() -> Callable[[Path], list[dict[str, str]]]:
    """``read_csv(path)``: the rows of a table.csv as dicts."""
    return table_rows
