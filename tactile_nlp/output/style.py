"""The figures' shared style (resolution, colours, arrow sizes) and :func:`save_figure`.

Imported by every figure module (the estimate's, the uncertainty's, the tracker's, the
sweep's); it selects matplotlib's file-only backend (Agg) before pyplot is imported.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from textwrap import fill, shorten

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


FAILURE_COLOR = "red"
FAILURE_CHARS = 240  # a failure reason longer than this is shortened on the figure
# the failure marks in force (innermost last): (reason, where the whole reason is written)
_failures: list[tuple[str, str]] = []


@contextmanager
def failure_mark(reason: str | None, where: str = "result.json, failure") -> Iterator[None]:
    """Every figure saved inside carries a red top line 'NO SUCCESS (exit 3): reason' (a
    reader who opens only the PNGs of a failed solve sees that it failed; None: no mark);
    ``where``: the file and field that hold the whole reason (a shortened one says so)."""
    if not reason:
        yield
        return
    _failures.append((str(reason), where))
    try:
        yield
    finally:
        _failures.pop()


ADVICE_CHARS = 100  # a long reason's last clause (its advice) kept if at most this long


def failure_text(reason: str, where: str = "result.json, failure") -> str:
    """``reason`` for a figure: one longer than FAILURE_CHARS keeps its head (within that),
    its last clause (where a reason says what to do; at most ADVICE_CHARS) and says where
    the whole reason is."""
    reason = " ".join(str(reason).split())
    if len(reason) <= FAILURE_CHARS:
        return reason
    tail = reason.rsplit("; ", 1)[-1] if "; " in reason else ""
    tail = tail if len(tail) <= ADVICE_CHARS else ""
    said = f" (the whole reason: {where})"
    head = shorten(reason, FAILURE_CHARS - len(said), placeholder=" ...")
    return head + (f" {tail}" if tail else "") + said


def _mark_failure(fig: plt.Figure) -> None:
    """The failure mark in force, above everything else on the figure."""
    if not _failures:
        return
    text = "NO SUCCESS (exit 3): " + failure_text(*_failures[-1])
    width = max(TITLE_CHARS, int(TITLE_CHARS * fig.get_figwidth() / 6.4))
    fig.text(0.5, 1.0, wrap_title(text, width), color=FAILURE_COLOR, ha="center", va="bottom",
             fontsize="medium", fontweight="bold", transform=fig.transFigure)


def save_figure(fig: plt.Figure, path: str | Path) -> Path:
    """Write ``fig`` to ``path`` (parents created) and close it; marked as a failure inside
    :func:`failure_mark`."""
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    try:
        _mark_failure(fig)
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
