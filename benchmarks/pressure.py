"""Unknown pressure distribution (issue 7, item 2): true c != c(uniform), three estimators.

The simulated square (problems/square.yaml) is pushed with a true limit-surface constant
``c = object.pressure_c_scale * c(uniform pressure)`` for each scale in --scales, and each
log is estimated with ``estimation.limit_surface`` in {shape, free, staged}. Each run is
``tactile-nlp solve problems/square.yaml --set object.pressure_c_scale=S
--set estimation.limit_surface=L --set estimation.motion=M --out DIR`` (the CLI's code
path), one at a time; the table is read back from DIR/result.json and written to --out.

Usage: ``python benchmarks/pressure.py [--scales 0.85 1.0 1.15] [--soft-scales 1.15]
[--out results/pressure.md] [--set KEY=VALUE ...]`` (extra --set applies to every run).
"""

from __future__ import annotations

import argparse
import math
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
from shapes import fmt, run  # noqa: E402  (same CLI runner as benchmarks/shapes.py)

from tactile_nlp.model.mechanics import limit_surface_c, limit_surface_c_quadrature  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
PROBLEM = ROOT / "problems" / "square.yaml"
OPTIONS = ["shape", "free", "staged"]


def _regular(n: int, radius: float) -> np.ndarray:
    a = 2 * math.pi * np.arange(n) / n
    return radius * np.column_stack([np.cos(a), np.sin(a)])


def _square(half: float) -> np.ndarray:
    return np.array([[-half, -half], [half, -half], [half, half], [-half, half]], float)


def _area(v: np.ndarray) -> float:
    x, y = v[:, 0], v[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def _c_band(outer: np.ndarray, inner: np.ndarray) -> float:
    """c of the region between two concentric polygons with uniform pressure on it.

    ``integral |r| dA`` is additive, so the band's is outer's minus inner's (both centred
    on the origin); c = that integral / the band's area.
    """
    ao, ai = _area(outer), _area(inner)
    return (ao * float(limit_surface_c(outer)) - ai * float(limit_surface_c(inner))) / (ao - ai)


def _c_frame_grid(half: float, inner: float, n: int = 2000) -> float:
    """Midpoint-grid mean |r| over the square frame inner < max(|x|, |y|) < half."""
    g = -half + 2 * half * (np.arange(n) + 0.5) / n
    X, Y = np.meshgrid(g, g)
    band = np.maximum(abs(X), abs(Y)) > inner
    return float(np.hypot(X[band], Y[band]).mean())


def physics_check() -> list[str]:
    """c = m_max / f_max = (integral |r| p dA) / (integral p dA): the pressure-weighted mean
    distance from the centre. Rim-concentrated pressure must give a larger c."""
    R = 50.0
    disk = _regular(720, R)
    rows = [
        ("disk R = 50, uniform (exact 2R/3 = 33.333)", float(limit_surface_c(disk))),
        ("ring 45 < r < 50 (pressure on the rim)", _c_band(disk, _regular(720, 45.0))),
        ("disk r < 25 only (pressure at the centre)", float(limit_surface_c(_regular(720, 25)))),
        ("square 100 mm, uniform", float(limit_surface_c(_square(50)))),
        ("square, uniform (grid quadrature, independent)", limit_surface_c_quadrature(_square(50))),
        ("square frame 90..100 mm (pressure on the rim)", _c_band(_square(50), _square(45))),
        ("square frame, grid quadrature (independent)", _c_frame_grid(50.0, 45.0)),
        ("central 50 mm square only (pressure at the centre)", float(limit_surface_c(_square(25)))),
    ]
    ref = {"disk": rows[0][1], "square": rows[3][1]}
    out = [
        "| pressure support | c (mm) | c / c(uniform) |",
        "|---|---:|---:|",
    ]
    for name, c in rows:
        base = ref["disk"] if name.startswith(("disk", "ring")) else ref["square"]
        out.append(f"| {name} | {c:.3f} | {c / base:.3f} |")
    return out


def _iters(r: dict) -> str:
    """IPOPT iterations of all stages, with the per-stage split when there was more than one."""
    stages = [s["iterations"] for s in r.get("stages", [])]
    last = r.get("iterations_last_stage", r["iterations"])
    if not stages:
        return str(r["iterations"])
    return f"{sum(stages) + last} ({' + '.join(str(i) for i in [*stages, last])})"


def _commit() -> str:
    try:
        out = subprocess.run(
            ["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"],
            capture_output=True,
            text=True,
        )
        return out.stdout.strip() or "unknown"
    except OSError:
        return "unknown"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scales", nargs="*", type=float, default=[0.85, 1.0, 1.15])
    ap.add_argument("--soft-scales", nargs="*", type=float, default=[1.15])
    ap.add_argument("--out", type=Path, default=ROOT / "results" / "pressure.md")
    ap.add_argument("--set", dest="extra", action="append", default=[])
    a = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="pressure_"))
    jobs = [(s, "hard", o) for s in a.scales for o in OPTIONS]
    jobs += [(s, "soft", o) for s in a.soft_scales for o in OPTIONS]
    results = {}
    for s, m, o in jobs:  # one solve at a time (timings on a shared 2-core machine)
        extra = [f"object.pressure_c_scale={s}", f"estimation.limit_surface={o}", *a.extra]
        r = run(PROBLEM, m, tmp / f"{s}_{m}_{o}", extra)
        results[(s, m, o)] = r
        print(f"done scale={s} motion={m} c={o}: G={r.get('G_mm')}", file=sys.stderr, flush=True)

    cmd = f"python benchmarks/pressure.py {' '.join(sys.argv[1:])}".rstrip()
    lines = [
        "# Unknown pressure distribution: true c vs the estimator's c",
        "",
        f"Command: `{cmd}` (each run: `tactile-nlp solve problems/square.yaml --set "
        "object.pressure_c_scale=S --set estimation.limit_surface=L --set "
        f"estimation.motion=M`, one at a time on a loaded 2-core machine; code at {_commit()}).",
        "",
        "The simulated square is pushed with the true limit-surface constant "
        "c = scale x c(uniform) = scale x 38.260 mm (0.85: pressure toward the centre, 1.15: "
        "toward the rim); everything else is problems/square.yaml (noise-free, 10,000 steps, "
        "T = 400, N = 8, paper initial guess). `shape`: c = c(estimated shape), i.e. uniform "
        "pressure assumed; `free`: c a decision variable bounded to [0.5, 1.5] x c(initial "
        "shape), started at c(initial shape); `staged`: `shape` first, then `free` "
        "warm-started from it (iterations and solve s: both stages, iterations as "
        "total (first + second); total s: the whole CLI run, build included).",
        "G: eq. 10 of the paper, mm; pose RMSE gauge-aligned; shape error: mean boundary "
        "distance, mm.",
        "",
        "| scale | motion | c option | G mm | c est mm | c true mm | c est / c true "
        "| shape err mm | pos RMSE mm | rot RMSE deg | iters | solve s | total s | status |",
        "|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|",
    ]
    for (s, m, o), r in results.items():
        if "error" in r:
            lines.append(f"| {s} | {m} | {o} | error: {r['error']} |" + " |" * 10)
            continue
        me = r["metrics"]
        c_true = s * me["c_true_uniform_mm"]
        lines.append(
            f"| {s} | {m} | {o} | {fmt(r['G_mm'])} | {r['c_mm']:.3f} | {c_true:.3f} | "
            f"{r['c_mm'] / c_true:.4f} | {fmt(me.get('shape_error_mm'))} | "
            f"{fmt(me.get('aligned_translation_rmse_mm'))} | "
            f"{fmt(me.get('aligned_rotation_rmse_deg'))} | {_iters(r)} | "
            f"{r['time']['solve_s']:.1f} | {r['time']['total_s']:.1f} | {r['status']} |"
        )
    lines += [
        "",
        "## Physical check: rim pressure gives a larger c",
        "",
        "c = m_max / f_max = (integral |r| p dA) / (integral p dA) (mu cancels): the "
        "pressure-weighted mean distance from the centre of friction, so moving the pressure "
        "outward raises c. Computed with `tactile_nlp.model.mechanics.limit_surface_c` (uniform "
        "pressure on the support; a band's integral is the outer polygon's minus the inner's):",
        "",
        *physics_check(),
        "",
        "For a radial profile p ~ (r/R)^k on a disk, c = R (k+2)/(k+3): 2R/3 for k = 0, "
        "rising toward R as the pressure moves to the rim; p ~ 1 - r/R gives c = R/2 "
        "(scale 0.75). Scales 0.85 and 1.15 are thus moderate centre- and rim-heavy "
        "distributions (a 5 mm rim band alone reaches 1.43, the inner half-size square "
        "alone 0.50).",
    ]
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
