"""Which C compiler to use (``$CC`` when set, else cc, gcc or clang on PATH), and how to
run it so that an interrupt stops all of it.

One lookup for the exported solver (:mod:`tactile_nlp.export.codegen`) and the structured
solver's compiled item functions (:mod:`tactile_nlp.nlp.compiled`)."""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import subprocess
from pathlib import Path

COMPILER_NAMES = ("cc", "gcc", "clang")


class NoCompiler(LookupError):
    """No usable C compiler; the message says what was looked for."""


def compiler_path() -> str:
    """The compiler's path: $CC when set (it must name an executable program), else the first
    of cc, gcc, clang on PATH; :class:`NoCompiler` with a clear message otherwise."""
    cc = os.environ.get("CC", "").strip()
    if cc:
        path = shutil.which(cc)
        if path is None:
            raise NoCompiler(
                f"CC={cc}: not found or not executable (CC must name one compiler program, "
                "on PATH or by its path); fix it, or unset CC to use cc, gcc or clang")
        return path
    for name in COMPILER_NAMES:
        path = shutil.which(name)
        if path:
            return path
    raise NoCompiler(
        f"no C compiler found (looked for {', '.join(COMPILER_NAMES)} on PATH): install one, "
        "e.g. `apt-get install gcc`, or set CC to its path")


def has_compiler() -> bool:
    """Whether :func:`compiler_path` finds a compiler."""
    try:
        compiler_path()
    except NoCompiler:
        return False
    return True


def run_compiler(cmd: list[str], folder: Path) -> tuple[int, str]:
    """Run a compiler call in a process group of its own (exit code, stderr). Interrupted,
    the whole group gets SIGTERM: the driver removes its temporary files and its cc1 stops
    (``subprocess.run`` SIGKILLed the driver alone: its cc1 compiled on, orphaned, and left
    its file in the temporary folder)."""
    proc = subprocess.Popen(cmd, cwd=folder, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)
    try:
        _, stderr = proc.communicate()
    except BaseException:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        raise
    return proc.returncode, stderr
