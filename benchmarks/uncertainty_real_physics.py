"""The real pushes with a rig's physics profile AND its model-error level, held out: each
half's pushes imported with the profile that ``tactile-nlp calibrate --model-error`` sized
on the other half (its physics and its level), then solved.

The halves are those of benchmarks/uncertainty_calibrated.py (the imported pushes of
benchmarks/uncertainty_collect.py, sorted by name, alternate ones). For each half H:
``tactile-nlp calibrate <H's problems> --model-error --reference-std 0.5,0.5 --no-cv``
writes ``<work>/profile_H.yaml`` (the calibration reads H's Vicon poses, on purpose); each
push of the other half is imported with ``tactile-nlp import mit-push FILE.h5 --physics
profile_H.yaml`` (truth-free: the Vicon only as the true_* columns and the first pose) and
solved as benchmarks/uncertainty_collect.py solves (its robust covariance cached,
``estimation.uncertainty.enabled=false``); benchmarks/uncertainty_calibrated.py
``--real-physics <work>`` then applies profile_H's level to those bands, the Vicon's own
error in quadrature, and reports the coverage.

Usage: ``python benchmarks/uncertainty_real_physics.py [--work out/ucal_physics]
[--pushes out/uncertainty_robust] [--jobs 1]``.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from uncertainty_collect import run  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def halves(pushes: Path) -> dict[str, list[Path]]:
    """The imported pushes' folders in the two halves of uncertainty_calibrated.py."""
    names = sorted(p.parent for p in pushes.glob("*/problem.yaml"))
    return {"A": names[0::2], "B": names[1::2]}


def h5_of(folder: Path) -> Path:
    """The MIT push file a folder was imported from (the folder is named after it)."""
    from tactile_nlp.bench.real_physics import shared_dir

    f = shared_dir() / "data" / "mit-push" / "h5" / f"{folder.name}.h5"
    if not f.is_file():
        raise SystemExit(f"{folder}: no push file {f}")
    return f


def tool(*args: str, stop: bool = True) -> bool:
    """``python -m tactile_nlp ARGS`` from this checkout; a failure stops the study (or,
    ``stop`` False, is printed and skipped)."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    done = subprocess.run([sys.executable, "-m", "tactile_nlp", *args], env=env,
                          capture_output=True, text=True)
    if done.returncode:
        msg = (f"tactile-nlp {' '.join(args[:2])} ... exit {done.returncode}: "
               f"{done.stderr.strip()[-800:]}")
        if stop:
            raise SystemExit(msg)
        print("skipped: " + msg, flush=True)
    return done.returncode == 0


def half_profile(work: Path, cal: str, pushes: list[Path], *options: str,
                 stop: bool = True) -> Path:
    """``work/profile_CAL.yaml``: ``tactile-nlp calibrate`` over one half's pushes, no
    cross-validation and ``options``, with the Vicon's 0.5 mm / 0.5 deg as the reference's
    error where ``options`` size a model-error level (the command refuses it otherwise: the
    physics alone do not read it). Made once: an existing profile is reused."""
    prof = work / f"profile_{cal}.yaml"
    level = any(o in ("--model-error", "--model-error-only") for o in options)
    if not prof.exists():
        tool("calibrate", *[str(f / "problem.yaml") for f in pushes], *options,
             *(("--reference-std", "0.5,0.5") if level else ()), "--no-cv", "--out",
             str(prof), stop=stop)
        print(f"profile {cal}: {len(pushes)} pushes -> {prof}", flush=True)
    return prof


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--work", type=Path, default=ROOT / "out" / "ucal_physics")
    ap.add_argument("--pushes", type=Path, default=ROOT / "out" / "uncertainty_robust")
    ap.add_argument("--jobs", type=int, default=1)
    a = ap.parse_args(argv)
    h = halves(a.pushes)
    if not h["A"] or not h["B"]:
        raise SystemExit(f"{a.pushes}: no imported pushes (run benchmarks/"
                         "uncertainty_collect.py first)")
    cache = a.work / "cache"
    cache.mkdir(parents=True, exist_ok=True)
    jobs = []
    for cal, held in (("A", "B"), ("B", "A")):
        prof = half_profile(a.work, cal, h[cal], "--model-error")
        for f in h[held]:
            dest = a.work / f"with_{cal}" / f.name
            if not (dest / "problem.yaml").exists() and not tool(
                    "import", "mit-push", str(h5_of(f)), "--physics", str(prof), "--out",
                    str(dest), stop=False):
                continue
            jobs.append(("real pushes, physics", f"{cal}__{f.name}", str(dest / "problem.yaml"),
                         []))
    with ProcessPoolExecutor(max_workers=a.jobs) as pool:
        for name in pool.map(run, jobs, [cache] * len(jobs), chunksize=1):
            print(name, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
