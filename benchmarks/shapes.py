"""All shapes x {hard, soft} motion: G and solve statistics, written to results/shapes.md.

Each run is ``tactile-nlp solve problems/<shape>.yaml --set estimation.motion=<m> --out DIR``
(the same code path as the CLI); the table is read back from DIR/result.json.

Usage: ``python benchmarks/shapes.py [--shapes square triangle ...] [--jobs 2]
[--out results/shapes.md] [--set KEY=VALUE ...]`` (extra --set applies to every run).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SHAPES = ["square", "triangle", "ellipse", "hexagon"]
MOTIONS = ["hard", "soft"]


def run(problem: Path, motion: str, out: Path, extra: list[str]) -> dict:
    """One CLI solve; returns its result.json (or an error record)."""
    cmd = [
        "tactile-nlp",
        "solve",
        str(problem),
        "--out",
        str(out),
        "--no-plots",
        "--set",
        f"estimation.motion={motion}",
    ]
    for s in extra:
        cmd += ["--set", s]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    res = out / "result.json"
    if not res.exists():
        return {"error": proc.stderr.strip().splitlines()[-1:] or [f"exit {proc.returncode}"]}
    return json.loads(res.read_text())


def fmt(x: float | None, spec: str = ".3f") -> str:
    return "-" if x is None else format(x, spec)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--shapes", nargs="*", default=SHAPES)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", type=Path, default=ROOT / "results" / "shapes.md")
    ap.add_argument("--set", dest="extra", action="append", default=[])
    a = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="shapes_"))
    jobs = [(s, m) for s in a.shapes for m in MOTIONS]
    with ThreadPoolExecutor(a.jobs) as ex:
        futs = {
            j: ex.submit(
                run, ROOT / "problems" / f"{j[0]}.yaml", j[1], tmp / f"{j[0]}_{j[1]}", a.extra
            )
            for j in jobs
        }
        results = {j: f.result() for j, f in futs.items()}
    lines = [
        "# Shapes x motion formulation",
        "",
        f"Command: `python benchmarks/shapes.py {' '.join(sys.argv[1:])}`".rstrip() + " "
        "(each run: `tactile-nlp solve problems/<shape>.yaml --set estimation.motion=<m>`).",
        "Noise-free simulated data, 10,000 steps, about 4 revolutions, subsample 25, "
        "paper initial guess. G: eq. 10 of the paper, mm; pose RMSE gauge-aligned; "
        "shape error: mean boundary distance, mm.",
        "",
        "| shape | N | motion | G mm | G initial mm | shape err mm | pos RMSE mm | rot RMSE deg "
        "| success | iters | guess method (corners) | solve s | total s |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for (s, m), r in results.items():
        if "error" in r:
            lines.append(f"| {s} | | {m} | error: {r['error']} | | | | | | | | | |")
            continue
        me = r["metrics"]
        pos = me.get("aligned_translation_rmse_mm")
        ang = me.get("aligned_rotation_rmse_deg")
        lines.append(
            f"| {s} | {r['n_control_points']} | {m} | {fmt(r['G_mm'])} | "
            f"{fmt(r['G_initial_mm'], '.2f')} | {fmt(me.get('shape_error_mm'))} | {fmt(pos)} | "
            f"{fmt(ang)} | {r['success']} | "
            f"{r['iterations']} | {r['guess']['method']} ({r['guess']['n_corners']}) | "
            f"{r['time']['solve_s']:.1f} | {r['time']['total_s']:.1f} |"
        )
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
