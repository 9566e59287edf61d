"""A sweep's figures, as its file asks: bar charts of a table column (one bar per
experiment and formulation) and the paper's Fig. 8 panels (G against a noise level, mean ±
std over the seeds, one line per formulation). They read the rows of
:func:`tactile_nlp.sweep.tables.collect_rows`."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from tactile_nlp.sweep.spec import Sweep, short_key
from tactile_nlp.sweep.tables import mean_std


def write_figures(sweep: Sweep, out: Path, rows: list[dict]) -> list[Path]:
    """The figures the sweep file asks for (bars of G, Fig. 8 noise sensitivity)."""
    from tactile_nlp.output import figures as plotting

    written = []
    for f in sweep.figures:
        if f["type"] == "bars":
            brows = _bar_rows(sweep, rows)
            if brows:
                written.append(
                    plotting.plot_bars(
                        out / f["file"],
                        brows,
                        f.get("value", "G_mm"),
                        "bar_label",
                        "formulation",
                        ylabel=f.get("ylabel"),
                    )
                )
            continue
        panels = [_noise_panel(p, rows) for p in f["panels"]]
        written.append(plotting.plot_noise_sensitivity(out / f["file"], panels))
    return written


def _bar_rows(sweep: Sweep, rows: list[dict]) -> list[dict]:
    """The rows that did not fail, each with its bar's label (the experiment and its matrix
    values; the formulation is the bar's group)."""
    brows = [r for r in rows if not r["failed"]]
    for r in brows:
        extra = [f"{k}={r[k]}" for k in (short_key(m) for m in sweep.column_keys())]
        r["bar_label"] = " ".join([r["experiment"], *extra])
    return brows


def _noise_panel(p: dict[str, Any], rows: list[dict]) -> dict[str, Any]:
    """One Fig. 8 panel: per formulation, mean ± std of G at each x of ``p["x"]``."""
    series = []
    for form in dict.fromkeys(r["formulation"] for r in rows):
        pts: dict[float, list[float]] = {}
        for r in rows:
            if (
                r["experiment"] in p["experiments"]
                and r["formulation"] == form
                and not r["failed"]
                and r["G_mm"] is not None
            ):
                pts.setdefault(float(r["x_values"][p["x"]]), []).append(float(r["G_mm"]))
        if pts:
            xs = sorted(pts)
            ms = [mean_std(pts[x]) for x in xs]
            series.append(
                {
                    "x": xs,
                    "mean": [m for m, _ in ms],
                    "std": [s for _, s in ms],
                    "label": f"motion {form}",
                }
            )
    return {"title": p.get("title", ""), "xlabel": p.get("xlabel", p["x"]), "series": series}
