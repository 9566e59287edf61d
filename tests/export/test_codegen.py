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
    assert main(args) == 0  # its reference solve converges, and is plausible
    return out


@needs_cc
def test_export_writes_documented_folder(exported: Path) -> None:
    m = json.loads((exported / "manifest.json").read_text())
    for name in ("tactile_nlp_nlp.c", "tactile_nlp_nlp.h", "tactile_nlp.h", "Makefile",
                 "README.md", codegen.LIBRARY, codegen.DRIVER, "p.txt", "x0.txt"):
        assert (exported / name).is_file(), name
    assert m["structure"]["n_points"] == 6 and m["opt"] == "-O0"
    assert m["reference"]["success"] is True and m["reference"]["failure"] is None
    assert "passed them" in (exported / "README.md").read_text()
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


@needs_cc
@pytest.mark.parametrize("n_x", [1, 2])
def test_c_driver_reads_dense_patterns(tmp_path: Path, n_x: int) -> None:
    """An NLP without constraints (mode P with soft motion: the Jacobian has no rows) and one
    with a 1 x 1 Hessian: CasADi writes these dense patterns in its compact form {nrow, ncol,
    1}, which the driver read as compressed columns (CreateIpoptProblem failed: exit 1)."""
    import casadi as ca

    x = ca.MX.sym("x", n_x)
    p = ca.MX.sym("p", 1)
    target = ca.DM([3.0, -2.0][:n_x])
    solver = ca.nlpsol("toy", "ipopt", {"x": x, "p": p, "f": ca.sumsqr(x - p * target),
                                        "g": ca.MX(0, 1)},
                       {"ipopt.print_level": 0, "print_time": False})
    assert solver.get_function("nlp_jac_g").sparsity_out(1).shape == (0, n_x)
    d = tmp_path / "toy"
    d.mkdir()
    codegen.generate_source(solver, d)
    (d / "tactile_nlp.h").write_text(
        f'#include "{codegen.GENERATED}.h"\n#define TACTILE_N_POINTS {n_x // 2}\n'
        f"#define TACTILE_N_KNOTS 0\n#define TACTILE_POSE_OFFSET 0\n#define TACTILE_N_X {n_x}\n"
        "#define TACTILE_N_G 0\n#define TACTILE_N_P 1\n")
    (d / f"{codegen.DRIVER}.c").write_text(codegen._template(f"{codegen.DRIVER}.c"))
    for name, v in (("x0", [0.0] * n_x), ("lbx", [-10.0] * n_x), ("ubx", [10.0] * n_x),
                    ("lbg", []), ("ubg", []), ("p", [1.0]), ("knots", [])):
        (d / f"{name}.txt").write_text("".join(f"{a}\n" for a in v))
    (d / "ipopt_options.txt").write_text("print_level int 0\n")
    codegen.compile_folder(d, "-O0")
    status = codegen.run_driver(d, tmp_path / "out")
    assert status["status"] == "Solve_Succeeded"
    assert np.allclose(np.loadtxt(tmp_path / "out" / "x.txt", ndmin=1), target.full().ravel(),
                       atol=1e-6)


def test_an_export_whose_reference_solve_fails_exits_3(square_yaml, tiny_overrides,
                                                        tmp_path: Path, capsys) -> None:
    """As `solve` of the same problem: exit 3 and why (it exited 0; on a real push the batch
    exits 3 as implausible while the export and its C program said 0). The export is still
    written, its manifest and README say so."""
    out = tmp_path / "x"
    args = ["export", str(square_yaml), "--out", str(out), "--inputs-only"]
    for s in [*tiny_overrides, "estimation.solver.max_iter=2"]:
        args += ["--set", s]
    assert main(args) == 3
    last = capsys.readouterr().err.strip().splitlines()[-1]
    assert last.startswith("exit 3: the reference solve in Python: ") and "IPOPT" in last
    ref = json.loads((out / "manifest.json").read_text())["reference"]
    assert ref["success"] is False and ref["failure"]
    readme = (out / "README.md").read_text()
    assert "is no success" in readme
    # how another log's inputs are made, and what to compare before running them
    assert "--inputs-only --out NEWDIR" in readme and "`structure` and `sizes`" in readme


@needs_cc
def test_a_compiled_solve_says_which_solves_used_the_library(
        square_yaml, tiny_overrides, exported: Path, tmp_path: Path, capsys) -> None:
    """`solve --compiled` printed and recorded nothing of the library: a user could not
    tell whether it was used at all, or for one stage only."""
    out = tmp_path / "out"
    args = ["solve", str(square_yaml), "--out", str(out), "--no-plots", "--compiled",
            str(exported)]
    for s in tiny_overrides:
        args += ["--set", s]
    assert main(args) == 0
    r = json.loads((out / "result.json").read_text())
    c = r["compiled"]
    assert c["library"] == str(exported / codegen.LIBRARY)
    assert sorted(c["stages"] + c["not_used"]) == sorted(s["stage"] for s in r["stages"])
    assert [s["supplied_solver"] for s in r["stages"]] == [
        s["stage"] in c["stages"] for s in r["stages"]]
    # the main solve used it; here the spacing check's relaxed re-solve (IPOPT built here,
    # capped) is the result, and the record says so
    assert c["stages"] and c["result"] is False
    err = capsys.readouterr().err
    assert f"--compiled: {exported / codegen.LIBRARY} solved '{c['stages'][0]}'" in err
    assert "the result's own solve did not use the library" in err
    plain = tmp_path / "plain"
    assert main(["solve", str(square_yaml), "--out", str(plain), "--no-plots"]
                + [x for s in tiny_overrides for x in ("--set", s)]) == 0
    assert "compiled" not in json.loads((plain / "result.json").read_text())


def test_the_export_of_a_log_says_which_solve_it_is(square_yaml, tiny_overrides,
                                                   tmp_path: Path) -> None:
    """On a log (physics auto: c and mu_c staged) the export's NLP and reference are the
    problem with them free from the start, not what `solve` returns (which may hold mu_c
    at its belief and re-solve): the manifest and the README say which solve it is."""
    from tactile_nlp.data.contact_log import save_csv

    log, _, _ = load_data(load_problem(square_yaml, tiny_overrides))
    save_csv(log, tmp_path / "log.csv")
    (tmp_path / "p.yaml").write_text("probe: {radius: 5.0}\nfriction: {mu_c: 0.25}\n"
                                     "data: {log: log.csv}\n"
                                     "estimation: {subsample: 10, control_points: 6}\n")
    out = tmp_path / "out"
    assert main(["export", str(tmp_path / "p.yaml"), "--out", str(out),
                 "--inputs-only"]) in (0, 3)
    w = json.loads((out / "manifest.json").read_text())["reference"]["solve"]
    assert w["problem"] == "with its staged physics (c, mu_c) free from the start"
    assert w["physics"]["c"]["mode"] == w["physics"]["mu_c"]["mode"] == "free"
    assert w["physics"]["probe_offset"] == {"mode": "known", "value": 0.0}
    assert w["reference_is_library_nlp"] is True
    assert w["as_solve"].startswith("not necessarily what `tactile-nlp solve`")
    readme = (out / "README.md").read_text()
    assert "## Which solve this is" in readme and "c free (" in readme
