"""A progress line during a long IPOPT solve: every ``every_s`` seconds the iteration, the
cost, the constraint violation and, when the truth is known, G so far.

CasADi's ``iteration_callback`` calls :class:`ProgressCallback` after every IPOPT iteration;
the call only reads the clock until a line is due, so a solve is not slowed (the values are
copied by CasADi in any case, O(n) against an iteration's factorisation). The line goes to the
``tactile_nlp.estimate.solver`` logger at level INFO: the CLI shows it, a library user sees nothing
unless they configure logging. Units: mm and rad.
"""

from __future__ import annotations

import contextlib
import logging
import time
from collections.abc import Callable, Iterator
from typing import Any

import casadi as ca
import numpy as np

_progress = logging.getLogger("tactile_nlp.estimate.solver")
EVERY_S = 1.5  # seconds between two progress lines
_stage: list[str] = []  # the stage being solved (innermost last), named in each line
_begun: list[int] = []  # the IPOPT solves begun in each of those stages
_why: list[str] = []  # why the next solve runs (innermost last; see attempt())


@contextlib.contextmanager
def stage(label: str) -> Iterator[None]:
    """The solves inside belong to ``label`` (e.g. "stage 2 of 3 (free c)"): their progress
    lines start with it, so a line says which of a job's solves it is about."""
    _stage.append(label)
    _begun.append(0)
    try:
        yield
    finally:
        _stage.pop()
        _begun.pop()


@contextlib.contextmanager
def attempt(why: str) -> Iterator[None]:
    """The solve inside runs for ``why`` (e.g. "a restart from the outline spaced evenly"):
    the line that says a further solve begins within a stage names it."""
    _why.append(why)
    try:
        yield
    finally:
        _why.pop()


def solve_begins(warm: bool) -> str | None:
    """One IPOPT solve begins (``warm``: from an earlier estimate, else from the initial
    guess). From a stage's second solve on, a line says so (its iteration count starts again
    at 0, so its progress lines would otherwise read as going backwards); the line, or
    None."""
    if not _stage:
        return None
    _begun[-1] += 1
    if _begun[-1] < 2:
        return None
    why = _why[-1] if _why else ("from an earlier estimate" if warm
                                 else "from the initial guess")
    line = (f"  {_stage[-1]}: IPOPT solve {_begun[-1]} of this stage begins ({why}); its "
            "iterations count from 0 again")
    _progress.info("%s", line)
    return line


def stage_prefix() -> str:
    """The current stage's label and a colon, or "" outside :func:`stage`."""
    return f"{_stage[-1]}: " if _stage else ""


def wanted() -> bool:
    """Whether anyone shows the progress lines (the CLI does; a library user by default
    not): no callback is attached otherwise."""
    return _progress.isEnabledFor(logging.INFO)


class IterationCallback(ca.Callback):
    """An nlpsol ``iteration_callback`` of ``n_x`` variables and ``n_g`` constraints: CasADi
    calls :meth:`on_iteration` with the iterate's outputs (x, f, g, ...) after every IPOPT
    iteration. The one place of CasADi's callback boilerplate (the progress line here, the
    bench's G trace)."""

    def __init__(self, n_x: int, n_g: int, name: str) -> None:
        ca.Callback.__init__(self)
        self.sizes = {"x": n_x, "lam_x": n_x, "g": n_g, "lam_g": n_g, "f": 1, "lam_p": 0}
        self.construct(name, {})

    def get_n_in(self) -> int:
        return ca.nlpsol_n_out()

    def get_n_out(self) -> int:
        return 1

    def get_name_in(self, i: int) -> str:
        return ca.nlpsol_out(i)

    def get_name_out(self, i: int) -> str:
        return "ret"

    def get_sparsity_in(self, i: int) -> Any:
        n = self.sizes.get(ca.nlpsol_out(i), 0)
        return ca.Sparsity.dense(n, 1) if n else ca.Sparsity(0, 0)

    def eval(self, arg: Any) -> list:
        self.on_iteration(arg)
        return [0]

    def on_iteration(self, arg: Any) -> None:
        """One iteration done (``arg``: nlpsol's outputs in CasADi's order)."""


class ProgressCallback(IterationCallback):
    """The ``iteration_callback`` of an nlpsol of ``n_x`` variables and ``n_g`` equality
    constraints (right-hand sides ``lbg``); ``G_of(x)`` (optional) gives G in mm."""

    def __init__(self, n_x: int, lbg: np.ndarray, G_of: Callable[[np.ndarray], float] | None,
                 every_s: float = EVERY_S, emit: Callable[[str], None] | None = None) -> None:
        self.lbg = np.asarray(lbg, dtype=float).ravel()
        self.G_of, self.every_s = G_of, float(every_s)
        self.emit = emit or (lambda line: _progress.info("%s", line))
        self.iteration = -1
        self.t0 = time.perf_counter()
        self.next_s = self.every_s
        self.lines: list[str] = []
        self.prefix = stage_prefix()  # the stage this solve belongs to
        super().__init__(n_x, self.lbg.size, "tactile_progress")

    def on_iteration(self, arg: Any) -> None:
        """One iteration done: a line when one is due (never an error: a failing progress
        line must not stop the solve)."""
        self.iteration += 1
        if self.iteration == 0:  # the clock starts with IPOPT's first iterate
            self.t0 = time.perf_counter()
        now = time.perf_counter() - self.t0
        if now < self.next_s:
            return
        self.next_s = now + self.every_s
        try:
            self._line(arg, now)
        except Exception as exc:  # noqa: BLE001 - progress is best effort
            self.emit(f"  (progress line failed: {exc})")

    def _line(self, arg: Any, now: float) -> None:
        names = [ca.nlpsol_out(i) for i in range(ca.nlpsol_n_out())]
        f = float(arg[names.index("f")])
        g = np.asarray(arg[names.index("g")]).ravel()
        viol = float(np.max(np.abs(g - self.lbg))) if g.size else 0.0
        line = (f"  {self.prefix}IPOPT iteration {self.iteration}: cost {f:.6g}, "
                f"constraint violation {viol:.2g} (mm, rad)")
        if self.G_of is not None:
            line += f", G so far {self.G_of(np.asarray(arg[0]).ravel()):.4g} mm"
        line += f" ({now:.1f} s)"
        self.lines.append(line)
        self.emit(line)


def progress_callback(nlp: Any, truth: Any = None, knots: np.ndarray | None = None
                      ) -> ProgressCallback:
    """The callback for ``nlp`` (a :class:`~tactile_nlp.nlp.formulation.TactileNLP`); with the
    ``truth`` (a :class:`~tactile_nlp.estimate.pipeline.Truth`) and the solve's ``knots``, G so
    far."""
    lay = nlp.layout
    G_of = None
    if truth is not None and knots is not None and len(truth.vertices):
        from tactile_nlp.estimate.metrics import G_metric

        true_poses = truth.poses[knots]

        def G_of(x: np.ndarray) -> float:  # noqa: N802
            shape, poses, _ = lay.unpack_x(x)
            return float(G_metric(shape, poses, truth.vertices, true_poses))

    return ProgressCallback(lay.n_x, nlp.lbg, G_of, every_s=EVERY_S)
