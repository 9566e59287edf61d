"""tactile_nlp: shape and pose recovery from planar pushing, as a CasADi NLP solved by IPOPT.

Units everywhere (files, APIs, plots): millimetres and radians, unless a name says ``_deg``.
The Python API (:mod:`tactile_nlp.api`) is importable from here: ``tactile_nlp.load_problem``,
``simulate``, ``solve``, ``Tracker``, ... (loaded on first use, so that the command line's
``--help`` stays quick). The layers of the package: :mod:`tactile_nlp.layers`.
"""

from __future__ import annotations

from typing import Any

__version__ = "0.1.0"

__all__ = [
    "ContactLog", "Estimate", "PipelineError", "Problem", "Result", "Sample", "Tracker",
    "TrackState", "TrackerError", "Truth", "__version__", "load_log", "load_problem",
    "samples_of", "simulate", "solve", "solve_estimate", "track",
]


def __getattr__(name: str) -> Any:
    if name in __all__ and name != "__version__":
        from tactile_nlp import api

        return getattr(api, name)
    raise AttributeError(f"module 'tactile_nlp' has no attribute {name!r}")


def __dir__() -> list[str]:
    """The module's names with the API's (loaded on first use), for ``dir()`` and tab
    completion."""
    return sorted(set(globals()) | set(__all__))
