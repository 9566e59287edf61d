"""C code generation of the tactile NLP (issue 5): ``tactile-nlp export`` and compiled solves.

The export writes the CasADi-generated oracle functions IPOPT needs (``nlp_f``,
``nlp_grad_f``, ``nlp_g``, ``nlp_jac_g``, ``nlp_hess_l``; plus ``nlp`` and ``nlp_grad`` that
CasADi's nlpsol wants when it loads an oracle from a library) into one C file, compiles it
into ``libtactile_nlp.so`` and builds ``tactile_solve``, a small C driver of IPOPT's C
interface. The MX graph with mapped SX functions is generated as is (no expansion), so the
code size does not grow with the number of knots.

The same library serves Python: :func:`estimate_compiled` loads it with
``nlpsol('tactile_nlp', 'ipopt', 'libtactile_nlp.so', opts)``, after checking that the problem
builds the same NLP structure as the one exported (``manifest.json``) and that the library
is whole: the manifest records its size and SHA-256, and a library that differs (damaged,
or rebuilt with ``make``) is refused before it is loaded (a flipped bit used to give a
wrong result or a segfault, a truncated library a bus error). The export is written into a
staging folder and moved into ``OUT`` when complete (manifest.json last): an interrupted or
failed export leaves an earlier one in place.

CasADi 3.8 can also generate the whole nlpsol call (``solver.generate()`` emits the IPOPT
calls through IpStdCInterface.h), but with the IPOPT options baked into the code and without
the IPOPT return status among its outputs; the hand-written driver reads the options at run
time and reports the status.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import struct
import subprocess
import sys
import time
from importlib import resources
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from tactile_nlp.base.compiler import NoCompiler, compiler_path, run_compiler
from tactile_nlp.base.fileio import jsonable, staged_outputs, write_text_atomic
from tactile_nlp.config.estimation_settings import SolverSpec, physics_modes
from tactile_nlp.config.ipopt import ipopt_options
from tactile_nlp.config.problem import Problem
from tactile_nlp.estimate.data_checks import check_simulated_knots
from tactile_nlp.estimate.outcome import Estimate, PipelineError, Truth, _finite
from tactile_nlp.estimate.pipeline import estimate, load_data
from tactile_nlp.estimate.solver import make_solver
from tactile_nlp.nlp.layout import global_scalar
from tactile_nlp.nlp.terms import WEIGHTS

GENERATED = "tactile_nlp_nlp"  # generated C source and header (without extension)
LIBRARY = "libtactile_nlp.so"
DRIVER = "tactile_solve"
ORACLES = ("nlp_f", "nlp_grad_f", "nlp_g", "nlp_jac_g", "nlp_grad", "nlp_hess_l")
MANIFEST_VERSION = 1
DEFAULT_OPT = "-O1"  # -O1: about half the compile time of -O2, same solve speed here
INPUTS = ("x0", "lbx", "ubx", "lbg", "ubg", "p")  # the driver's input vectors (NAME.txt)
# every file an export writes (relative to OUT): an export replaces all of them
EXPORT_FILES = (f"{GENERATED}.c", f"{GENERATED}.h", "tactile_nlp.h", f"{DRIVER}.c", "Makefile",
                *(f"{n}.txt" for n in INPUTS), "knots.txt", "ipopt_options.txt", "reference",
                "README.md", LIBRARY, DRIVER, "manifest.json")


class CodegenError(PipelineError):
    """An export or compiled solve that cannot proceed (no compiler, wrong library...)."""


def casadi_dir() -> Path:
    """The casadi package folder: it ships libipopt.so, libcasadi.so and the IPOPT headers."""
    return Path(os.path.dirname(ca.__file__))


def find_compiler() -> str:
    """The C compiler: $CC when set (an error if it is not an executable program), else cc,
    gcc or clang on PATH; a clear error when there is none."""
    try:
        return compiler_path()
    except NoCompiler as e:
        raise CodegenError(str(e)) from None


def structure_dict(structure: Any) -> dict[str, Any]:
    """A Structure as JSON-comparable data (tuples as lists), without ``threads`` (the
    thread count of the Python evaluation is not part of the exported library)."""
    d = jsonable(structure)
    d.pop("threads", None)
    return d


def _template(name: str) -> str:
    return resources.files("tactile_nlp.export").joinpath("templates", name).read_text()


def _write_vector(path: Path, v: np.ndarray) -> None:
    np.savetxt(path, np.asarray(v, dtype=float).ravel(), fmt="%.17g")


def _option_lines(opts: dict[str, Any]) -> list[str]:
    """ipopt.* entries of an nlpsol option dict as 'name int|num|str value' lines."""
    lines = []
    for key, value in opts.items():
        if not key.startswith("ipopt."):
            continue
        name = key[len("ipopt."):]
        if isinstance(value, bool):
            lines.append(f"{name} str {'yes' if value else 'no'}")
        elif isinstance(value, int):
            lines.append(f"{name} int {value}")
        elif isinstance(value, float):
            lines.append(f"{name} num {value!r}")
        else:
            text = str(value)
            if not text or any(c.isspace() for c in text):
                raise CodegenError(f"IPOPT option {name}={text!r}: the C driver takes one word")
            lines.append(f"{name} str {text}")
    return lines


def generate_source(solver: ca.Function, folder: Path) -> Path:
    """Write GENERATED.c/.h with the oracle functions of an IPOPT nlpsol (MX, not expanded)."""
    cg = ca.CodeGenerator(f"{GENERATED}.c", {"with_header": True})
    cg.add(solver.oracle())  # 'nlp': (x, p) -> (f, g)
    for name in ORACLES:
        cg.add(solver.get_function(name))
    cg.generate(str(folder) + os.sep)
    return folder / f"{GENERATED}.c"


def compile_commands(folder: Path, cc: str, opt: str) -> list[list[str]]:
    """The compiler calls of the Makefile, as argument lists (run in ``folder``)."""
    cdir = casadi_dir()
    return [
        [cc, *opt.split(), "-fPIC", "-shared", "-w", f"{GENERATED}.c", "-o", LIBRARY, "-lm"],
        [cc, *opt.split(), "-Wall", "-I.", f"-I{cdir / 'include'}", f"{DRIVER}.c", "-o", DRIVER,
         "-L.", f"-l:{LIBRARY}", f"-L{cdir}", "-l:libipopt.so",
         "-Wl,-rpath,$ORIGIN", f"-Wl,-rpath,{cdir}", "-lm"],
    ]


def compile_folder(folder: Path, opt: str = DEFAULT_OPT,
                   commands: Any = None) -> dict[str, float]:
    """Compile the library and the driver in ``folder``; wall time of each (s).
    ``commands(folder, cc, opt)``: other labelled compiler calls [(label, argv), ...] (the
    tracker's export, tactile_nlp.export.tracker)."""
    cc = find_compiler()
    times = {}
    if commands is None:
        labelled = list(zip(("library_s", "driver_s"), compile_commands(folder, cc, opt)))
    else:
        labelled = commands(folder, cc, opt)
    for label, cmd in labelled:
        t0 = time.perf_counter()
        code, stderr = run_compiler(cmd, folder)
        times[label] = time.perf_counter() - t0
        if code != 0:
            raise CodegenError(
                f"compiling in {folder} failed ({' '.join(cmd)}):\n{stderr[-4000:]}"
            )
    return times


def _layout_header(nlp: Any) -> str:
    lay = nlp.layout
    lines = [
        "/* Layout of the exported tactile NLP (generated by `tactile-nlp export`). */",
        "#ifndef TACTILE_NLP_H",
        "#define TACTILE_NLP_H",
        f'#include "{GENERATED}.h" /* entry points: nlp_f, nlp_grad_f, nlp_g, nlp_jac_g, '
        "nlp_hess_l, ... */",
        f"#define TACTILE_N_POINTS {lay.n_points} /* N shape control points */",
        f"#define TACTILE_N_KNOTS {lay.n_knots} /* T poses */",
        f"#define TACTILE_STEPS_PER_INTERVAL {lay.steps_per_interval}",
        f"#define TACTILE_FREE_C {int(nlp.structure.limit_surface == 'free')}"
        " /* c estimated (in x at TACTILE_X_C also when lifted, tied to c(shape)) */",
        f"#define TACTILE_N_X {lay.n_x}",
        f"#define TACTILE_N_G {nlp.g.shape[0]}",
        f"#define TACTILE_N_P {lay.n_p}",
        f"#define TACTILE_POSE_OFFSET {lay.pose_slice.start} /* x[.. + 3t + {{0,1,2}}] */",
    ]
    for name in lay.globals:
        lines.append(f"#define TACTILE_X_{name.upper()} {lay.global_index(name)} "
                     f"/* {global_scalar(name).doc} */")
    for name, sl in lay.p_fields.items():
        lines.append(f"#define TACTILE_P_{name.upper()} {sl.start} /* {sl.stop - sl.start} */")
    for i, w in enumerate(WEIGHTS):
        lines.append(f"#define TACTILE_WEIGHT_{w.key.upper()} {i} "
                     f"/* p[TACTILE_P_WEIGHTS + {i}]: {w.doc} */")
    for kind, blocks in (("R", nlp.residual_blocks), ("G", nlp.constraint_blocks)):
        for name, sl in blocks.items():
            lines.append(f"#define TACTILE_{kind}_{name.upper()} {sl.start} "
                         f"/* {sl.stop - sl.start} rows of {'r' if kind == 'R' else 'g'} */")
    lines += ["#endif", ""]
    return "\n".join(lines)


def _terms_rows(nlp: Any) -> str:
    """Markdown rows: each term of the registry, where it sits in this NLP (r, g or not)."""
    lines = []
    for t in nlp.terms:
        for vec, blocks in (("r", nlp.residual_blocks), ("g", nlp.constraint_blocks)):
            if t.name in blocks:
                sl = blocks[t.name]
                where = f"{vec}[{sl.start}..{sl.stop - 1}]"
                break
        else:
            where = "not in this NLP"
        w = f"`{t.weight.key}`" if t.weight else "-"
        lines.append(f"| {t.name} | {w} | {t.scope.name} | {where} | {t.doc} |")
    return "\n".join(lines)


def _reference_verdict(manifest: dict[str, Any]) -> str:
    ref = manifest["reference"]
    if ref.get("success", True):
        return "The Python solve of these inputs (`reference/`) passed them."
    return (f"The Python solve of these inputs (`reference/`) is no success: "
            f"{ref.get('failure')}. The C program reproduces that solve (its exit code says "
            "only whether IPOPT converged): do not take its result as an estimate.")


def _which_solve_text(manifest: dict[str, Any]) -> str:
    """The README's words for ``manifest['reference']['solve']``."""
    w = manifest["reference"].get("solve")
    if w is None:
        return ""
    phys = ", ".join(
        f"{q} {v['mode']}" + ("" if v["value"] is None else f" ({v['value']:.4g})")
        for q, v in w["physics"].items())
    earlier = ("; earlier solves of the job: " + "; ".join(f"'{x}'" for x in w["earlier_solves"])
               if w["earlier_solves"] else "")
    same = "" if w["reference_is_library_nlp"] else (
        " The reference's NLP is not the library's (another structure): compare with care.")
    return (f"\n## Which solve this is\n\nThe exported NLP and `reference/` are the last "
            f"solve of the problem {w['problem']} (physics: {phys}{earlier}): "
            f"{w['as_solve']}.{same} `manifest.json`: reference.solve.\n")


def _readme(problem: Problem, nlp: Any, manifest: dict[str, Any]) -> str:
    lay = nlp.layout
    rows = "\n".join(
        f"| `{f.name}` | {lay.p_fields[f.name].start}..{lay.p_fields[f.name].stop - 1} "
        f"| {f.doc} |" for f in lay.fields
    )
    x_globals = "".join(f", {name}" for name in lay.globals)
    s = manifest["sizes"]
    return f"""# Exported tactile NLP: {problem.name}

Generated by `tactile-nlp export` (CasADi {ca.__version__}) for a problem with
N = {lay.n_points} control points, T = {lay.n_knots} knots, k = {lay.steps_per_interval} raw
steps per interval ({s['n_x']} variables, {s['n_g']} constraints, {s['n_p']} parameters).
The NLP structure (motion model, Hessian, intervals with a motion term...) is recorded in
`manifest.json`; `tactile-nlp solve --compiled DIR` refuses a problem whose structure differs.
Data, weights and the softmin temperature are parameters: any log of the same structure runs
on the same library. Another log's inputs come from a Python job on it (`tactile-nlp export
PROBLEM --set data.log=NEW.csv --inputs-only --out NEWDIR`, which runs the Python solve: the
inputs are its last solve's start and parameters, which the earlier solves decide); compare
NEWDIR/manifest.json's `structure` and `sizes` with this folder's before running this
`tactile_solve` on them (it refuses an input file of another length, not another structure of
the same sizes).

## Files

- `{GENERATED}.c`, `{GENERATED}.h`: CasADi-generated functions (`nlp_f`, `nlp_grad_f`,
  `nlp_g`, `nlp_jac_g`, `nlp_hess_l` [{problem.estimation.hessian} Hessian, upper triangle],
  `nlp`, `nlp_grad`), each with `_work`, `_sparsity_in/out` helpers. Inputs `(x, p)`, the
  Hessian `(x, p, lam_f, lam_g)`.
- `tactile_nlp.h`: sizes and offsets (`TACTILE_N_X`, `TACTILE_P_OBS`, ...).
- `{LIBRARY}`: the compiled functions (no dependencies besides libm).
- `tactile_solve.c` / `tactile_solve`: IPOPT driver through IPOPT's C interface.
- Inputs for this problem's log: `x0.txt`, `lbx.txt`, `ubx.txt`, `lbg.txt`, `ubg.txt`,
  `p.txt` (one number per line, `inf` allowed), `knots.txt` (log rows of the knots),
  `ipopt_options.txt` (`name int|num|str value`, the problem's `estimation.solver`).
- `reference/`: the plain Python solve of the same inputs (`shape.csv`, `poses.csv`,
  `status.txt`), for comparison.

## Build

    make            # or: make CASADI_DIR=/path/to/site-packages/casadi OPT=-O2

It needs a C compiler and links `libipopt.so` from the casadi wheel
(`python -c "import casadi, os; print(os.path.dirname(casadi.__file__))"`, currently
`{casadi_dir()}`), whose folder also holds the header `include/coin-or/IpStdCInterface.h`;
the rpath points there. libcasadi is not needed by the C program.

## Run

    ./tactile_solve . out     # reads the inputs here, writes out/shape.csv, out/poses.csv,
                              # out/x.txt, out/status.txt; exit 0 converged, 3 not converged

The C program judges IPOPT's convergence only; the checks of the estimate against the data
(`tactile-nlp solve`'s plausibility checks) are Python's. {_reference_verdict(manifest)}
{_which_solve_text(manifest)}
`tactile_solve` reads `p` fully precomputed: the contact log is turned into `p` by Python
(`tactile-nlp export` with another log gives another `p.txt`; `--inputs-only` skips the
compile). Decision variables: `x = [shape x (N), shape y (N), (x, y, theta) per knot
(3T){x_globals}]`, mm and rad, object frame about the polygon's centroid.

## Residual terms

The cost is the sum of squares of the weighted residuals r (sqrt(alpha) times each row);
the constraints are g = 0. Offsets: `TACTILE_R_*`, `TACTILE_G_*` in `tactile_nlp.h`.

| term | weight | scope | rows | meaning |
|---|---|---|---|---|
{_terms_rows(nlp)}

## Parameters `p`

| field | indices | meaning |
|---|---|---|
{rows}
"""


def export(
    problem: Problem,
    folder: Path,
    opt: str = DEFAULT_OPT,
    compile_code: bool = True,
) -> dict[str, Any]:
    """Solve the problem in Python, generate its C code and inputs into ``folder``, compile.

    Returns the manifest (also written as ``folder/manifest.json``).
    """
    # serial maps: a CasADi thread map would generate pthread code the driver does not link
    est = problem.estimation
    if est.solver.threads != 1:
        solver = dataclasses.replace(est.solver, threads=1)
        problem = dataclasses.replace(problem, estimation=dataclasses.replace(est, solver=solver))
    # staged physics (auto on a log) free from the start: the stage that frees it may keep
    # the solve with it known, whose NLP is not the one exported (the reference would not
    # be the library's)
    from tactile_nlp.estimate.stages import physics_free, staged_physics

    freed = staged_physics(problem)
    if freed:
        problem = physics_free(problem)
    check_simulated_knots(problem)
    log, truth, _ = load_data(problem)
    captured: dict[str, Any] = {}

    def factory(nlp: Any, options: SolverSpec) -> ca.Function:
        solver = make_solver(nlp, options, cached=False)  # generated C: no Python callbacks
        captured.update(solver=solver, nlp=nlp, opts=ipopt_options(nlp, options))
        return solver

    t0 = time.perf_counter()
    result = estimate(problem, log, truth, solver_factory=factory)
    reference_s = time.perf_counter() - t0
    solver = captured["solver"]
    for name in ("nlp_grad_f", "nlp_g"):
        f = solver.get_function(name)
        if not f.sparsity_out(f.n_out() - 1).is_dense():
            raise CodegenError(f"{name}: sparse output; the C driver expects it dense")

    with staged_outputs(folder, EXPORT_FILES, last="manifest.json") as stage:
        return _write_export(stage, problem, result, captured, reference_s, opt, compile_code,
                             freed)


def which_solve(problem: Problem, result: Estimate, freed: list[str],
                library_nlp: Any) -> dict[str, Any]:
    """Which solve the export's NLP and its reference are: the physics each quantity had
    (known or free, and its value), the earlier solves of the reference job, whether the
    reference is the library's NLP, and how it relates to ``tactile-nlp solve`` of the
    same problem (``freed``: the staged quantities the export freed from the start)."""
    modes = physics_modes(problem)
    values = {"c": result.physics.get("c"), "mu_c": result.physics.get("mu"),
              "probe_offset": result.physics.get("probe_offset")}
    if freed:
        q = ", ".join(freed)
        as_solve = (f"not necessarily what `tactile-nlp solve` of this problem returns: solve "
                    f"solves {q} known first, then frees them, and may keep the prior "
                    "physics' solve or hold a quantity the data do not identify at its "
                    "belief and re-solve (its result.json stages say which); an export is "
                    f"one NLP, so it frees {q} from the start")
    else:
        as_solve = "the problem as `tactile-nlp solve` solves it (no staged physics)"
    return {"problem": f"with its staged physics ({', '.join(freed)}) free from the start"
            if freed else "as given",
            "physics": {q: {"mode": modes[q], "value": _finite(values[q])}
                        for q in modes},
            "earlier_solves": [st.stage for st in result.stages],
            "reference_is_library_nlp": structure_dict(result.nlp.structure)
            == structure_dict(library_nlp.structure),
            "as_solve": as_solve}


def _write_export(
    folder: Path, problem: Problem, result: Estimate, captured: dict[str, Any],
    reference_s: float, opt: str, compile_code: bool, freed: list[str] | None = None,
) -> dict[str, Any]:
    """Generate, document and (with ``compile_code``) compile the export in ``folder``."""
    nlp, solver = captured["nlp"], captured["solver"]
    t0 = time.perf_counter()
    source = generate_source(solver, folder)
    generate_s = time.perf_counter() - t0
    (folder / "tactile_nlp.h").write_text(_layout_header(nlp))
    (folder / f"{DRIVER}.c").write_text(_template(f"{DRIVER}.c"))
    makefile = _template("Makefile.in")
    for key, value in {"CASADI_DIR": str(casadi_dir()), "OPT": opt, "LIBRARY": LIBRARY,
                       "GENERATED": GENERATED}.items():
        makefile = makefile.replace(f"@{key}@", value)
    (folder / "Makefile").write_text(makefile)
    write_inputs(folder, result, captured["opts"])
    write_solution(folder / "reference", result.solve.x, result, result.solve.status,
                   result.solve.iterations, result.solve.f)

    text = source.read_text()
    manifest: dict[str, Any] = {
        "version": MANIFEST_VERSION,
        "problem": problem.name,
        "casadi": ca.__version__,
        "structure": structure_dict(nlp.structure),
        "sizes": {"n_x": nlp.layout.n_x, "n_p": nlp.layout.n_p, "n_g": int(nlp.g.shape[0]),
                  "nnz_jac_g": int(solver.get_function("nlp_jac_g").sparsity_out(1).nnz()),
                  "nnz_hess_l": int(solver.get_function("nlp_hess_l").sparsity_out(0).nnz())},
        "p_fields": {k: [v.start, v.stop] for k, v in nlp.layout.p_fields.items()},
        "library": LIBRARY,
        "source": {"file": source.name, "bytes": len(text.encode()),
                   "lines": text.count("\n")},
        "time_s": {"reference_solve": reference_s, "generate": generate_s},
        "opt": opt,
        "reference": {"status": result.solve.status, "iterations": result.solve.iterations,
                      "cost": result.solve.f, "solve_s": result.solve.solve_s,
                      "G_mm": result.metrics.get("G_mm"),
                      # the job's verdict (converged and plausible) and why not, as solve's
                      "success": bool(result.solve.success), "failure": result.failure,
                      # which solve this is (stage, physics), and how it relates to solve's
                      "solve": which_solve(problem, result, list(freed or ()), nlp)},
    }
    if compile_code:
        print(f"compiling {LIBRARY} and {DRIVER} ({opt}) ...", file=sys.stderr, flush=True)
        manifest["time_s"].update(compile_folder(folder, opt))
        manifest["files"] = {name: file_record(folder / name) for name in (LIBRARY, DRIVER)}
    write_text_atomic(folder / "manifest.json", json.dumps(manifest, indent=1) + "\n")
    (folder / "README.md").write_text(_readme(problem, nlp, manifest))
    return manifest


def write_inputs(folder: Path, result: Estimate, opts: dict[str, Any]) -> None:
    """The driver's inputs for this log: x0, bounds, p, knots, IPOPT options."""
    nlp = result.nlp
    vectors = dict(x0=result.x0, lbx=result.lbx, ubx=result.ubx, lbg=nlp.lbg, ubg=nlp.ubg,
                   p=result.p)
    for name in INPUTS:
        _write_vector(folder / f"{name}.txt", vectors[name])
    np.savetxt(folder / "knots.txt", result.knots, fmt="%d")
    (folder / "ipopt_options.txt").write_text("\n".join(_option_lines(opts)) + "\n")


def write_solution(
    folder: Path, x: np.ndarray, result: Estimate, status: str, iterations: int, cost: float
) -> None:
    """shape.csv, poses.csv, status.txt in the driver's output format."""
    folder.mkdir(parents=True, exist_ok=True)
    shape, poses, _ = result.nlp.layout.unpack_x(x)
    np.savetxt(folder / "shape.csv", np.column_stack([np.arange(len(shape)), shape]),
               delimiter=",", header="point,x,y", comments="", fmt="%.17g")
    # knot 0..K-1 and the log row last (``sample``), as solve's poses.csv numbers them
    np.savetxt(folder / "poses.csv", np.column_stack([np.arange(len(result.knots)), poses,
                                                      result.knots]),
               delimiter=",", header="knot,x,y,theta,sample", comments="", fmt="%.17g")
    (folder / "status.txt").write_text(
        f"status {status}\niterations {iterations}\ncost {cost!r}\n"
    )


def read_manifest(folder: Path) -> dict[str, Any]:
    """The export's manifest; a clear error when the folder is not an export, or the
    manifest is not one (not JSON, not UTF-8, fields missing)."""
    path = Path(folder) / "manifest.json"
    if not path.is_file():
        raise CodegenError(f"{folder}: no manifest.json: not a `tactile-nlp export` folder")
    try:
        manifest = json.loads(path.read_bytes().decode("utf-8"))
    except (OSError, ValueError) as exc:  # JSONDecodeError and UnicodeDecodeError included
        raise CodegenError(f"{path}: not a readable manifest ({exc}): the export is damaged; "
                           "export again") from None
    if not isinstance(manifest, dict) or manifest.get("version") != MANIFEST_VERSION:
        version = manifest.get("version") if isinstance(manifest, dict) else None
        raise CodegenError(f"{path}: manifest version {version}, "
                           f"expected {MANIFEST_VERSION}: export again")
    bad = [k for k, kind in (("structure", dict), ("sizes", dict)) if
           not isinstance(manifest.get(k), kind)]
    if bad:
        raise CodegenError(f"{path}: {', '.join(bad)} missing or malformed: the export is "
                           "damaged; export again")
    return manifest


def file_record(path: Path) -> dict[str, Any]:
    """Size and SHA-256 of a file, as the manifest records the library and the driver."""
    data = path.read_bytes()
    return {"bytes": len(data), "sha256": hashlib.sha256(data).hexdigest()}


def elf_problem(path: Path) -> str | None:
    """Why ``path`` is not a whole ELF file (None: it is; off Linux, a file that is not ELF
    is not judged): its header, program headers and loadable segments must lie inside the
    file (a truncated library passes ``dlopen``'s first checks and then crashes the process
    with SIGBUS)."""
    data = path.read_bytes()
    if data[:4] != b"\x7fELF":
        return "no ELF header: not a shared library" if sys.platform.startswith("linux") else None
    if len(data) < 64 or data[4] not in (1, 2) or data[5] not in (1, 2):
        return f"an ELF header of {len(data)} bytes"
    wide, end = data[4] == 2, "<" if data[5] == 1 else ">"
    if wide:
        phoff, shoff = struct.unpack_from(end + "QQ", data, 32)
        phentsize, phnum, shentsize, shnum = struct.unpack_from(end + "HHHH", data, 54)
    else:
        phoff, shoff = struct.unpack_from(end + "II", data, 28)
        phentsize, phnum, shentsize, shnum = struct.unpack_from(end + "HHHH", data, 42)
    size = len(data)
    if phoff + phentsize * phnum > size or shoff + shentsize * shnum > size:
        return f"its headers end beyond its {size} bytes (truncated)"
    for i in range(phnum):
        at = phoff + i * phentsize
        if wide:
            kind, _, offset, _, _, filesz = struct.unpack_from(end + "IIQQQQ", data, at)
        else:
            kind, offset, _, _, filesz = struct.unpack_from(end + "IIIII", data, at)
        if kind == 1 and offset + filesz > size:  # PT_LOAD
            return f"a loadable segment ends at byte {offset + filesz} of {size} (truncated)"
    return None


def check_library(lib: Path, manifest: dict[str, Any]) -> str | None:
    """Refuse a library that is damaged or differs from the one the export compiled (size
    or SHA-256 in manifest.json: a flipped bit, a rebuild): it is never loaded, since a
    library that is not what was exported can crash the process or solve another problem.
    A note (not an error) for a library the export did not compile (``--inputs-only``,
    then ``make``): nothing records what it should be."""
    if not lib.is_file():
        raise CodegenError(f"{lib}: missing: run `make` in {lib.parent} or export again")
    why = elf_problem(lib)
    if why is not None:
        raise CodegenError(f"{lib}: damaged: {why}; run `make` in {lib.parent} or export again")
    recorded = manifest.get("files", {}).get(lib.name)
    if not isinstance(recorded, dict):
        return (f"{lib}: built after an export with --inputs-only; the export recorded no "
                "checksum to verify it against")
    have = file_record(lib)
    if have != recorded:
        raise CodegenError(
            f"{lib}: differs from the library the export compiled ({have['bytes']} bytes, "
            f"SHA-256 {have['sha256'][:12]}..., the manifest {recorded.get('bytes')} bytes, "
            f"{str(recorded.get('sha256'))[:12]}...): damaged or rebuilt, it is not used; "
            "export again (`--opt` chooses the compiler flags)")
    return None


def check_structure(manifest: dict[str, Any], nlp: Any, folder: Path) -> None:
    """Refuse a library built for another NLP structure (sizes, motion model, intervals...)."""
    have = structure_dict(nlp.structure)
    want = manifest["structure"]
    diff = [f"{k}: problem {have.get(k)!r}, library {want.get(k)!r}"
            for k in sorted(set(have) | set(want)) if have.get(k) != want.get(k)]
    sizes = {"n_x": nlp.layout.n_x, "n_p": nlp.layout.n_p, "n_g": int(nlp.g.shape[0])}
    diff += [f"{k}: problem {v}, library {manifest['sizes'].get(k)}"
             for k, v in sizes.items() if manifest["sizes"].get(k) != v]
    if diff:
        shown = "; ".join(d if len(d) < 200 else d[:200] + "..." for d in diff)
        raise CodegenError(f"{folder}: the compiled library was exported for another NLP "
                           f"structure ({shown}); export this problem again")


def compiled_solver_factory(folder: Path) -> Any:
    """A pipeline ``solver_factory`` loading IPOPT's oracle from the exported library."""
    folder = Path(folder)
    manifest = read_manifest(folder)
    lib = folder / str(manifest.get("library", LIBRARY))
    note = check_library(lib, manifest)
    if note is not None:
        print(f"note: {note}", file=sys.stderr, flush=True)

    def factory(nlp: Any, options: SolverSpec) -> ca.Function:
        check_structure(manifest, nlp, folder)
        # Function-valued options (hess_lag, jac_g, grad_f...) were compiled into the library's
        # nlp_hess_l, nlp_jac_g, nlp_grad_f: passing them again would run them in Python.
        opts = {k: v for k, v in ipopt_options(nlp, options).items()
                if not isinstance(v, ca.Function)}
        try:
            return ca.nlpsol("tactile_nlp", "ipopt", str(lib.resolve()), opts)
        except RuntimeError as exc:
            raise CodegenError(f"{lib}: CasADi cannot load it as the exported NLP "
                               f"({str(exc).strip().splitlines()[-1]}): export again") from None

    factory.library = str(lib)  # type: ignore[attr-defined]  # what result.json names
    return factory


def estimate_compiled(
    problem: Problem, log: Any, truth: Truth | None, folder: Path
) -> Estimate:
    """:func:`tactile_nlp.estimate.pipeline.estimate`, solving with the compiled library in
    ``folder``."""
    return estimate(problem, log, truth, solver_factory=compiled_solver_factory(folder))


def run_driver(folder: Path, out: Path, inputs: Path | None = None,
               timeout: float = 600.0) -> dict[str, str]:
    """Run the compiled ``tactile_solve`` and return its status.txt as a dict."""
    out.mkdir(parents=True, exist_ok=True)
    exe = Path(folder) / DRIVER
    proc = subprocess.run([str(exe.resolve()), str(inputs or folder), str(out)],
                          capture_output=True, text=True, timeout=timeout)
    if proc.returncode not in (0, 3):
        raise CodegenError(f"{exe} failed ({proc.returncode}): {proc.stderr[-2000:]}")
    status = {}
    for line in (out / "status.txt").read_text().splitlines():
        key, _, value = line.partition(" ")
        status[key] = value
    return status
