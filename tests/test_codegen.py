"""Export of the NLP as C code, compiled solves (Python and the C driver) against plain ones."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from tactile_nlp import codegen
from tactile_nlp.cli import build_parser, main
from tactile_nlp.pipeline import load_data
from tactile_nlp.problem import load_problem

needs_cc = pytest.mark.skipif(
    not any(shutil.which(c) for c in ("cc", "gcc", "clang")), reason="no C compiler"
)


def _csv(path: Path) -> np.ndarray:
    return np.loadtxt(path, delimiter=",", skiprows=1)


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(a - b) / np.maximum(np.abs(b), 1.0)))


@pytest.fixture(scope="module")
def exported(square_yaml, tiny_overrides, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("export")
    if not any(shutil.which(c) for c in ("cc", "gcc", "clang")):
        pytest.skip("no C compiler")
    args = ["export", str(square_yaml), "--out", str(out)]
    for s in tiny_overrides:
        args += ["--set", s]
    assert main(args) == 0
    return out


@needs_cc
def test_export_writes_documented_folder(exported: Path) -> None:
    m = json.loads((exported / "manifest.json").read_text())
    for name in ("tactile_nlp_nlp.c", "tactile_nlp_nlp.h", "tactile_nlp.h", "Makefile",
                 "README.md", codegen.LIBRARY, codegen.DRIVER, "p.txt", "x0.txt"):
        assert (exported / name).is_file(), name
    assert m["structure"]["n_points"] == 6
    assert m["sizes"]["n_p"] == len(np.loadtxt(exported / "p.txt"))
    readme = (exported / "README.md").read_text()
    for field in m["p_fields"]:
        assert f"`{field}`" in readme
    header = (exported / "tactile_nlp_nlp.h").read_text()
    for name in ("nlp_f", "nlp_grad_f", "nlp_g", "nlp_jac_g", "nlp_hess_l"):
        assert f"int {name}(" in header
    assert m["source"]["bytes"] < 20_000_000  # MX with mapped SX: not a flat expansion
    assert m["time_s"]["library_s"] < 120


@needs_cc
def test_compiled_solve_matches_plain(square_yaml, tiny_overrides, exported: Path) -> None:
    problem = load_problem(square_yaml, tiny_overrides)
    log, truth, _ = load_data(problem)
    est = codegen.estimate_compiled(problem, log, truth, exported)
    ref = json.loads((exported / "manifest.json").read_text())["reference"]
    assert _rel(est.shape, _csv(exported / "reference" / "shape.csv")[:, 1:]) < 1e-6
    assert _rel(est.poses, _csv(exported / "reference" / "poses.csv")[:, 1:]) < 1e-6
    assert est.solve.status == ref["status"]
    assert round(est.metrics["G_mm"], 3) == round(ref["G_mm"], 3)


@needs_cc
def test_c_driver_matches_python(exported: Path, tmp_path: Path) -> None:
    status = codegen.run_driver(exported, tmp_path / "c")
    ref = exported / "reference"
    for name in ("shape.csv", "poses.csv"):
        a, b = _csv(tmp_path / "c" / name), _csv(ref / name)
        assert a.shape == b.shape
        assert _rel(a, b) < 1e-6, name
    ref_status = dict(line.split(" ", 1) for line in (ref / "status.txt").read_text().splitlines())
    assert status["status"] == ref_status["status"]
    assert status["iterations"] == ref_status["iterations"]


@needs_cc
def test_compiled_refuses_other_structure(square_yaml, tiny_overrides, exported: Path) -> None:
    problem = load_problem(square_yaml, [*tiny_overrides[:2], "estimation.control_points=7"])
    log, truth, _ = load_data(problem)
    with pytest.raises(codegen.CodegenError, match="n_points: problem 7, library 6"):
        codegen.estimate_compiled(problem, log, truth, exported)


def test_compiled_needs_export_folder(tmp_path: Path) -> None:
    with pytest.raises(codegen.CodegenError, match="manifest.json"):
        codegen.compiled_solver_factory(tmp_path)


def test_missing_compiler_is_a_clear_error(
    square_yaml: Path, monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    monkeypatch.delenv("CC", raising=False)
    monkeypatch.setattr(codegen.shutil, "which", lambda name: None)
    with pytest.raises(codegen.CodegenError, match="no C compiler found .*cc, gcc, clang"):
        codegen.find_compiler()
    # the CLI reports it as bad input (exit 2) before any solving
    assert main(["export", str(square_yaml), "--out", str(tmp_path / "x")]) == 2


def test_missing_compiler_via_path(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.delenv("CC", raising=False)
    monkeypatch.setenv("PATH", str(tmp_path))
    with pytest.raises(codegen.CodegenError, match="no C compiler"):
        codegen.find_compiler()


def test_export_subcommand_registered(square_yaml) -> None:
    args = build_parser().parse_args(["export", str(square_yaml), "--out", "x", "--opt=-O2"])
    assert args.func is codegen.cmd_export and args.opt == "-O2"


def test_option_lines_types() -> None:
    lines = codegen._option_lines({"ipopt.max_iter": 5, "ipopt.tol": 1e-8, "ipopt.sb": "yes",
                                   "print_time": False})
    assert lines == ["max_iter int 5", "tol num 1e-08", "sb str yes"]
