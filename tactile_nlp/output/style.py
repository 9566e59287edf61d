"""The figures' shared style (resolution, colours, arrow sizes) and :func:`save_figure`.

Imported by every figure module (the estimate's, the uncertainty's, the tracker's, the
sweep's); it selects matplotlib's file-only backend (Agg) before pyplot is imported.
"""

from __future__ import annotations

from pathlib import Path
from textwrap import fill

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402

DPI = 120
MAX_ARROWS = 300
ARROW_MM = 5.0
NEARBY_KNOTS = 5
MAX_BAND_FRACTION = 0.25  # no uncertainty mark wider than this share of the view's half-width
TITLE_CHARS = 60  # titles longer than this wrap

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


def wrap_title(text: str, width: int = TITLE_CHARS) -> str:
    """``text`` wrapped onto lines of at most ``width`` characters (a long title otherwise
    runs past the figure)."""
    return "\n".join(fill(line, width) for line in str(text).splitlines() or [""])
