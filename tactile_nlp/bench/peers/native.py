"""Compiled pieces of the native peers: the factor kinds' CasADi functions as C libraries
and their addresses, and the C++ drivers built once against the peer's library.

A native peer evaluates no residual through Python: each factor kind's residual function
and residual-and-Jacobian function (:class:`tactile_nlp.bench.peers.factors.FactorModel`,
the same expanded SX functions the Python peers call) are generated as C, compiled
(:func:`tactile_nlp.nlp.compiled.library`, cached on disk by their serialised form) and
called from C++ through their addresses. The drivers (``native/*.cpp``) are compiled once
per source and kept in the same cache (``native/`` beside ``functions/``).
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any

import casadi as ca

from tactile_nlp.base.compiler import run_compiler
from tactile_nlp.nlp.compiled import cache_dir, library

SOURCES = Path(__file__).parent / "native"


class NativeUnavailable(RuntimeError):
    """A native peer cannot be built here; the message says what is missing."""


def cxx_path() -> str:
    """The C++ compiler: $CXX when set, else c++, g++ or clang++ on PATH."""
    for name in (os.environ.get("CXX", "").strip(), "c++", "g++", "clang++"):
        if name and shutil.which(name):
            return str(shutil.which(name))
    raise NativeUnavailable("no C++ compiler found (looked for $CXX, c++, g++, clang++)")


def driver(name: str, flags: list[str]) -> ctypes.CDLL:
    """The driver ``native/<name>.cpp`` compiled with ``flags`` (include and link flags of its
    library), loaded; compiled once per source and flags."""
    src = SOURCES / f"{name}.cpp"
    key = hashlib.sha256((src.read_text() + "\0" + " ".join(flags)).encode()).hexdigest()[:24]
    folder = cache_dir().parent / "native"
    lib = folder / f"{name}_{key}.so"
    if not lib.is_file():
        folder.mkdir(parents=True, exist_ok=True)
        part = folder / f".{lib.name}.{os.getpid()}.part"
        with tempfile.TemporaryDirectory(prefix="tactile_native_") as tmp:
            code, err = run_compiler([cxx_path(), "-O2", "-std=c++17", "-fPIC", "-shared",
                                      str(src), "-o", str(part), *flags], Path(tmp))
        if code != 0:
            part.unlink(missing_ok=True)
            raise NativeUnavailable(f"compiling {src.name} failed (are the library's "
                                    f"headers installed?): {err.strip()[-600:]}")
        os.replace(part, lib)
    return ctypes.CDLL(str(lib))


def dense(f: ca.Function) -> ca.Function:
    """``f`` with every output dense (the C caller writes whole arrays)."""
    args = [ca.SX.sym(f.name_in(i), f.sparsity_in(i)) for i in range(f.n_in())]
    return ca.Function(f.name(), args, [ca.densify(o) for o in f.call(args)])


_libs: list[ctypes.CDLL] = []  # loaded function libraries stay loaded (their addresses in use)


def addresses(f: ca.Function) -> tuple[int, int]:
    """The addresses of the compiled ``f`` (CasADi's C calling convention) and of its
    ``_work`` query (the sizes of its work arrays)."""
    path = library(f)
    if path is None:
        raise NativeUnavailable(f"could not compile {f.name()} to C (no C compiler?)")
    lib = ctypes.CDLL(str(path))
    _libs.append(lib)
    name = f.name()
    return (ctypes.cast(getattr(lib, name), ctypes.c_void_p).value or 0,
            ctypes.cast(getattr(lib, f"{name}_work"), ctypes.c_void_p).value or 0)


def pointer(a: Any, ctype: Any) -> Any:
    """A ctypes pointer to a contiguous NumPy array's data."""
    return a.ctypes.data_as(ctypes.POINTER(ctype))
