"""IPOPT options checked when the problem file is read, not after the simulation.

``estimation.solver.ipopt`` passes options through to IPOPT verbatim, and IPOPT reads them
only when a solve starts: an unknown name (``foo_bar``), a value of the wrong type or out of
IPOPT's range (``tol: -1``), or a linear solver this installation lacks (``ma57`` without
HSL) used to surface as a RuntimeError traceback, or the status ``Invalid_Option``, after the
whole simulation. :func:`option_problem` runs IPOPT once on a one-variable problem with the
same options (about 5 ms) and, when it refuses them, finds the option to blame and IPOPT's
own explanation (which it prints on stdout, captured here).
"""

from __future__ import annotations

import os
import sys
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from functools import lru_cache
from types import SimpleNamespace
from typing import Any

from tactile_nlp import interrupts


@contextmanager
def _stdout_captured(into: list[str]) -> Iterator[None]:
    """File descriptor 1 redirected to a temporary file for the block (IPOPT writes there
    from C); its text is appended to ``into``."""
    sys.stdout.flush()
    saved = os.dup(1)
    with tempfile.TemporaryFile() as tmp:
        os.dup2(tmp.fileno(), 1)
        try:
            yield
        finally:
            os.dup2(saved, 1)
            os.close(saved)
            tmp.seek(0)
            into.append(tmp.read().decode("utf-8", errors="replace"))


def _run(opts: dict[str, Any]) -> str | None:
    """None if IPOPT accepts ``opts`` (nlpsol options) on a trivial problem; else why not."""
    import casadi as ca

    x = ca.MX.sym("x")
    printed: list[str] = []
    try:
        with _stdout_captured(printed):
            solver = ca.nlpsol("ipopt_option_check", "ipopt", {"x": x, "f": (x - 1) ** 2}, opts)
            try:
                solver(x0=0.0)
            finally:
                interrupts.check()  # CasADi turns a signal inside IPOPT into a status
        status = str(solver.stats().get("return_status"))
    except RuntimeError as exc:
        lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip()]
        return _explain(printed[0] if printed else "",
                        lines[-1].split(": ", 1)[-1] if lines else "refused")
    if status == "Invalid_Option":
        return "IPOPT returned Invalid_Option (a linear solver this installation lacks?)"
    return None


def _explain(printed: str, why: str) -> str:
    """IPOPT's own words on a refused option (its first complaint, the valid settings or
    range), else CasADi's ``why``."""
    lines = printed.splitlines()
    said = [ln.strip().replace(" Check the option documentation.", "").rstrip(".")
            for ln in lines if ln.startswith(("Setting:", "Tried to set"))]
    if not said:
        return why if why != "type mismatch" else "a value of another type is expected"
    parts = said[:1]
    if "Valid Settings:" in lines:
        i = lines.index("Valid Settings:") + 1
        valid = []
        while i < len(lines) and lines[i].startswith("\t"):
            valid.append(lines[i].strip().split(" (", 1)[0])
            i += 1
        parts.append("valid settings: " + ", ".join(valid))
    ranges = [ln.strip() for ln in lines if "<=" in ln or " < " in ln]
    if ranges:
        parts.append(f"IPOPT's range: {ranges[0]} (the default in parentheses)")
    return "; ".join(parts)


def _nlpsol_options(linear_solver: str, print_level: int, extra: dict[str, Any]) -> dict:
    """The options a solve passes (solver.ipopt_options, on an NLP without derivatives of
    its own), with ``extra`` as ``estimation.solver.ipopt``."""
    from tactile_nlp.settings import SolverSpec
    from tactile_nlp.solver import ipopt_options

    spec = SolverSpec(linear_solver=linear_solver, print_level=print_level, ipopt=extra,
                      max_iter=3)
    nlp = SimpleNamespace(hess_lag=None, jac_g=None, grad_f=None)
    return ipopt_options(nlp, spec)  # type: ignore[arg-type]


@lru_cache(maxsize=256)
def _problem(linear_solver: str, items: tuple[tuple[str, Any], ...]) -> tuple[str, str] | None:
    why = _run(_nlpsol_options(linear_solver, 0, dict(items)))
    if why is None:
        return None
    if _run(_nlpsol_options(linear_solver, 0, {})) is not None:
        return "linear_solver", f"IPOPT cannot use linear solver {linear_solver!r}: {why}"
    for key, value in items:  # the first option that IPOPT refuses on its own
        alone = _run(_nlpsol_options(linear_solver, 0, {key: value}))
        if alone is not None:
            return f"ipopt.{key}", f"IPOPT refuses {key} = {value!r}: {alone}"
    return "ipopt", f"IPOPT refuses these options together: {why}"


def option_problem(linear_solver: str, ipopt: dict[str, Any]) -> tuple[str, str] | None:
    """(key below ``estimation.solver``, message) of the first option IPOPT refuses, or None.
    Results are cached: a sweep's cases share their solver settings."""
    try:
        items = tuple(sorted(ipopt.items()))
        hash(items)
    except TypeError:
        return None  # the schema's own check reports values that are not scalars
    return _problem(linear_solver, items)
