"""Small CasADi functions compiled to C once and kept on disk, for numeric evaluation.

The structured solver (:mod:`tactile_nlp.nlp.item_blocks`) evaluates a few per-item
functions (a knot's observation rows and Jacobian, an interval's motion rows...) over all
items at every iterate. CasADi's SX virtual machine interprets them; the same function as
generated C runs 2-7x faster (results/structured_vs_ipopt.md). The functions depend on the
problem's structure (control points, raw steps per interval, the active terms), not on the
number of knots, so a library compiled once serves every T: it is kept under
:func:`cache_dir` named by the SHA-256 of its serialised form (:func:`_key`), and a
later process loads it without compiling.

Where no C compiler is found, or compiling fails, :func:`compiled` returns None and the
caller keeps the interpreted function (the same numbers; tests/nlp/test_lazy_nlp.py).
``TACTILE_NLP_INTERPRET=1`` turns compiling off, ``TACTILE_NLP_CACHE`` moves the cache.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import tempfile
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

import casadi as ca

from tactile_nlp.base.compiler import NoCompiler, compiler_path, run_compiler

OPT = "-O1"  # about half -O2's compile time; the item functions run as fast
CACHE_ENV = "TACTILE_NLP_CACHE"
OFF_ENV = "TACTILE_NLP_INTERPRET"  # set to 1: never compile (CasADi's interpreter)
# Functions above this many SX instructions stay interpreted: the compile time grows faster
# than the code (an interval of 25 raw steps, 7,500 instructions: 7 s at -O1; of 250 raw
# steps, 75,000: about 400 s), and such an interval is read once for many raw steps.
MAX_INSTRUCTIONS = 10_000

# seconds spent compiling in this process (the bench and the solver's stats report it)
compile_seconds = [0.0]
# the C kernels loaded in this process (c_kernels): (name, key) -> functions or None
_kernels: dict[tuple[str, str], tuple[object, ...] | None] = {}


def cache_dir() -> Path:
    """Where compiled item functions are kept: $TACTILE_NLP_CACHE, else
    $XDG_CACHE_HOME/tactile_nlp (default ~/.cache/tactile_nlp), subfolder ``functions``."""
    root = os.environ.get(CACHE_ENV) or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.join(Path.home(), ".cache"), "tactile_nlp")
    return Path(root) / "functions"


def compile_wanted() -> bool:
    """Whether the structured solver compiles its item functions: unless
    $TACTILE_NLP_INTERPRET is 1 (a compiler is still needed: else the interpreter)."""
    return os.environ.get(OFF_ENV, "").strip() not in ("1", "true", "yes")


def _source(f: ca.Function, folder: Path) -> Path:
    cg = ca.CodeGenerator(f"{f.name()}.c", {"with_header": False})
    cg.add(f)
    return Path(cg.generate(str(folder) + os.sep))


def _key(f: ca.Function) -> str:
    """The cache name of ``f``'s library: the SHA-256 of its serialised form (what the code
    generator reads), the CasADi version (its code generator) and the compiler flags.
    Serialising takes about half the time of generating the C, and needs no files: a
    library already on disk is found without generating its source."""
    text = f"{f.serialize()}\0{ca.__version__}\0{OPT}\0{f.name()}"
    return hashlib.sha256(text.encode()).hexdigest()[:24]


_loaded: dict[str, ca.Function] = {}  # this process's libraries by key: a later stage of
# the same structure (the fine stage's observation terms are the coarse stage's) reuses them


def compiled(f: ca.Function) -> ca.Function | None:
    """``f`` as a function backed by compiled C (``ca.external``), from the disk cache or
    compiled now; None where no compiler is available, compiling fails or ``f`` is larger
    than MAX_INSTRUCTIONS."""
    try:
        if f.n_instructions() > MAX_INSTRUCTIONS:
            return None
    except RuntimeError:  # not an SX function
        return None
    key = _key(f)
    if key in _loaded:
        return _loaded[key]
    lib = library(f)
    if lib is None:
        return None
    try:
        out = ca.external(f.name(), str(lib))
    except RuntimeError:
        return None
    _loaded[key] = out
    return out


def library(f: ca.Function) -> Path | None:
    """The shared library of ``f``'s generated C (the symbol ``f.name()``), from the disk
    cache or compiled now, whatever its size; None where no compiler is available or
    compiling fails. (The benchmarks' native peers call it from C++.)"""
    return cached_library(f"{f.name()}_{_key(f)}", lambda tmp: _source(f, tmp),
                          (*OPT.split(), "-fPIC", "-shared"), libs=("-lm",),
                          seconds=compile_seconds)


def cached_library(name: str, source: Callable[[Path], Path], flags: Sequence[str],
                   libs: Sequence[str] = (), seconds: list[float] | None = None
                   ) -> Path | None:
    """``cache_dir()/name.so``, or compiled now from the C file ``source(tmp)`` writes in a
    temporary folder, with ``flags`` (and ``libs`` after the source); ``name`` carries the
    hash of what the library is made from. The library appears atomically (a reader never
    sees half of one) and an interrupt keeps no part file. The compile time is added to
    ``seconds[0]``. None where no compiler is available or compiling fails."""
    try:
        cc = compiler_path()
    except NoCompiler:
        return None
    folder = cache_dir()
    lib = folder / f"{name}.so"
    if lib.is_file():
        return lib
    part = folder / f".{lib.name}.{os.getpid()}.part"
    with tempfile.TemporaryDirectory(prefix="tactile_fn_") as tmp:
        src = source(Path(tmp))
        t0 = time.perf_counter()
        try:
            folder.mkdir(parents=True, exist_ok=True)
            code, _ = run_compiler([cc, *flags, "-w", str(src), "-o", str(part), *libs],
                                   Path(tmp))
            if code != 0:
                part.unlink(missing_ok=True)
                return None
            os.replace(part, lib)  # atomic: a reader never sees half a library
        except OSError:
            part.unlink(missing_ok=True)
            return None
        except BaseException:  # an interrupt: the compiler stopped, no part file kept
            part.unlink(missing_ok=True)
            raise
        finally:
            if seconds is not None:
                seconds[0] += time.perf_counter() - t0
    return lib


def c_kernels(name: str, source: str, flags: Sequence[str],
              signatures: Mapping[str, tuple[object, Sequence[object]]]
              ) -> tuple[object, ...] | None:
    """The functions of the C ``source`` as ctypes functions, in the order of
    ``signatures`` (symbol: (restype, argtypes)), or None: $TACTILE_NLP_INTERPRET is 1, no
    compiler, or compiling or loading fails (the caller keeps its NumPy path). The library
    is :func:`cached_library` ``name`` + the SHA-256 of the source and ``flags``, so an
    edited kernel is compiled again; it is looked up once a process."""
    key = hashlib.sha256((source + "\0" + " ".join(flags)).encode()).hexdigest()[:24]
    if (name, key) in _kernels:
        return _kernels[(name, key)]
    fns: tuple[object, ...] | None = None
    if os.environ.get(OFF_ENV, "").strip() not in ("1", "true", "yes"):

        def write(tmp: Path) -> Path:
            src = tmp / f"{name}.c"
            src.write_text(source)
            return src

        lib = cached_library(f"{name}_{key}", write, flags)
        if lib is not None:
            try:
                dll = ctypes.CDLL(str(lib))
                loaded = []
                for symbol, (restype, argtypes) in signatures.items():
                    fn = getattr(dll, symbol)
                    fn.restype = restype
                    fn.argtypes = list(argtypes)
                    loaded.append(fn)
                fns = tuple(loaded)
            except (OSError, AttributeError):
                fns = None
    _kernels[(name, key)] = fns
    return fns
