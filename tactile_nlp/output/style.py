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
# Every uncertainty band and mark of every figure (estimate.png, instants.png, poses.png,
# the tracker's instants): +-BAND_SIGMAS posterior standard deviations, drawn BAND_SCALE
# times as wide as they are (1: true size; the legends say which, see band_note). One
# factor for all, so that figures of one run compare: a band thinner than a line is thin.
BAND_SIGMAS = 2.0
BAND_SCALE = 1.0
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


def band_note(widest_mm: float | None = None) -> str:
    """What a legend says of its band's drawing: 'true size' or 'drawn xk'
    (:data:`BAND_SCALE`), and the widest half-width it has, mm (a reader can tell a band
    too thin to see from none)."""
    size = "true size" if BAND_SCALE == 1.0 else f"drawn x{BAND_SCALE:g}"
    if widest_mm is None or not widest_mm == widest_mm:  # None or NaN
        return size
    return f"{size}, widest ±{widest_mm:.2g} mm"


def wrap_title(text: str, width: int = TITLE_CHARS) -> str:
    """``text`` wrapped onto lines of at most ``width`` characters (a long title otherwise
    runs past the figure)."""
    return "\n".join(fill(line, width) for line in str(text).splitlines() or [""])
