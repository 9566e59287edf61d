"""Export of the NLP as C code, compiled solves (Python and the C driver) against plain ones."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from tactile_nlp.cli import build_parser, main
from tactile_nlp.config.problem import load_problem
from tactile_nlp.estimate.pipeline import load_data
from tactile_nlp.export import codegen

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
    # -O0: the same C code compiled in a third of the time of the default -O1 (no fast-math
    # at either: the same arithmetic)
    args = ["export", str(square_yaml), "--out", str(out), "--opt=-O0"]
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
    assert m["structure"]["n_points"] == 6 and m["opt"] == "-O0"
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
    poses = _csv(exported / "reference" / "poses.csv")
    assert _rel(est.poses, poses[:, 1:4]) < 1e-6
    # numbered as solve's poses.csv: knot 0..K-1, the log row last (sample)
    assert np.array_equal(poses[:, 0], np.arange(len(est.knots)))
    assert np.array_equal(poses[:, 4], est.knots)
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
    problem = load_problem(square_yaml, [*tiny_overrides, "estimation.control_points=7"])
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
    monkeypatch.setattr("shutil.which", lambda name: None)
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
    from tactile_nlp.commands import export

    assert args.func is export.cmd_export and args.opt == "-O2"


def test_option_lines_types() -> None:
    lines = codegen._option_lines({"ipopt.max_iter": 5, "ipopt.tol": 1e-8, "ipopt.sb": "yes",
                                   "print_time": False})
    assert lines == ["max_iter int 5", "tol num 1e-08", "sb str yes"]


@needs_cc
def test_manifest_records_the_library_and_a_damaged_copy_is_refused(
        exported: Path, tmp_path: Path, square_yaml, tiny_overrides) -> None:
    import hashlib

    m = json.loads((exported / "manifest.json").read_text())
    lib = (exported / codegen.LIBRARY).read_bytes()
    assert m["files"][codegen.LIBRARY] == {"bytes": len(lib),
                                           "sha256": hashlib.sha256(lib).hexdigest()}
    assert codegen.check_library(exported / codegen.LIBRARY, m) is None
    copy = tmp_path / "copy"
    shutil.copytree(exported, copy)
    (copy / codegen.LIBRARY).write_bytes(lib[: len(lib) - 4096])  # truncated: a bus error once
    with pytest.raises(codegen.CodegenError, match="damaged: .*truncated"):
        codegen.compiled_solver_factory(copy)
    # whole but not the library exported (one flipped bit in its code, or rebuilt): refused
    # before it is loaded, never used (a flipped bit gave a wrong result, or a segfault)
    flipped = bytearray(lib)
    flipped[len(lib) // 2] ^= 0x10
    for other in (bytes(flipped), lib + b"\0" * 16):
        (copy / codegen.LIBRARY).write_bytes(other)
        assert codegen.elf_problem(copy / codegen.LIBRARY) is None  # the ELF check passes
        with pytest.raises(codegen.CodegenError, match="differs from the library the export "
                           "compiled.*not used; export again"):
            codegen.compiled_solver_factory(copy)
    # built by hand after --inputs-only: no record to check against, a note
    del m["files"]
    (copy / codegen.LIBRARY).write_bytes(lib)
    assert "recorded no checksum" in codegen.check_library(copy / codegen.LIBRARY, m)


def test_elf_check_by_hand(tmp_path: Path) -> None:
    import struct

    head = bytearray(64)
    head[:6] = b"\x7fELF\x02\x01"  # 64-bit, little-endian
    struct.pack_into("<QQ", head, 32, 64, 0)  # program headers at 64, no section headers
    struct.pack_into("<HHHH", head, 54, 56, 1, 64, 0)  # one program header of 56 bytes
    ph = struct.pack("<IIQQQQQQ", 1, 5, 0, 0, 0, 200, 200, 4096)  # PT_LOAD, 200 bytes
    f = tmp_path / "lib.so"
    f.write_bytes(bytes(head) + ph + b"\0" * 80)  # 200 bytes: whole
    assert codegen.elf_problem(f) is None
    f.write_bytes(bytes(head) + ph + b"\0" * 10)  # 130 bytes: the segment is cut
    assert "a loadable segment ends at byte 200 of 130" in codegen.elf_problem(f)
    f.write_bytes(bytes(head))  # the program header itself is missing
    assert "headers end beyond" in codegen.elf_problem(f)
