"""The clock the build and solve times are read from.

Wall seconds (``time.perf_counter``) by default. With ``TACTILE_NLP_CLOCK=cpu`` in the
environment, this process's CPU seconds (``time.process_time``) instead: on a machine
shared with other work, a process's wall time grows with everyone else's load, its CPU
time much less, so ``tactile-nlp bench --clock cpu`` compares solvers and sizes by CPU."""

from __future__ import annotations

import os
import time

CLOCK_ENV = "TACTILE_NLP_CLOCK"


def kind() -> str:
    """``wall`` or ``cpu`` (from $TACTILE_NLP_CLOCK; anything else is wall)."""
    return "cpu" if os.environ.get(CLOCK_ENV, "").strip().lower() == "cpu" else "wall"


def now() -> float:
    """Seconds on the chosen clock (differences only)."""
    return time.process_time() if kind() == "cpu" else time.perf_counter()
