"""The figures' shared style (resolution, colours, arrow sizes) and :func:`save_figure`.

Imported by every figure module (the estimate's, the uncertainty's, the tracker's, the
sweep's); it selects matplotlib's file-only backend (Agg) before pyplot is imported.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402

DPI = 120
MAX_ARROWS = 300
ARROW_MM = 5.0
NEARBY_KNOTS = 5

EST_COLOR = "tab:blue"
TRUE_COLOR = "black"
GUESS_COLOR = "tab:orange"
PROBE_COLOR = "tab:red"
CONTACT_COLOR = "tab:green"


def save_figure(fig: plt.Figure, path: str | Path) -> Path:
    """Write ``fig`` to ``path`` (parents created) and close it."""
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    try:
        fig.savefig(out, dpi=DPI, bbox_inches="tight")
    finally:
        plt.close(fig)
    return out
