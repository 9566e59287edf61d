"""Physics-engine contact logs as rough as a real rig's (MuJoCo, benchmarks/physics_logs.py).

The clean engine logs (problems/physics/) are what an ideal sensor would give. These add what
a real rig does to a log, each recorded so the estimator can be checked against it:

- a ``RATE_HZ`` sensor: one row per sample, the probe at every sample and the contact only when
  the engine has one (rows without contact keep t, the probe and the true pose);
- contact flicker: the sensor misses the contact while the probe keeps pushing (the engine
  run is unaffected), about ``FLICKER_PCT`` % of the samples, half the events single samples,
  half runs of 2-5, each event written at random either as absent rows (a jump in t) or as
  rows without contact (empty contact cells, ``in_contact`` = 0);
- time-stamp jitter: t = period * (sample index + u), u uniform in +-``JITTER`` periods;
- a rim-heavy support: the feet's weights times |r| (centre of pressure kept at the
  centroid), so that the engine's c is 12-17 % above uniform pressure's; the YAML's
  ``object.pressure_c_scale`` records the engine's measured c over uniform pressure's;
- the probe at ``SPEED_MM_S``, the clean logs' 2 mm/s: an earlier version pushed at 6 mm/s,
  where the engine turned the object only 0.54-0.65 x as much per step as the quasi-static
  model (least-squares slope; 0.87 at 3 mm/s, 0.76 at 4 mm/s, 1.02 at 2 mm/s on 4,000 samples
  of the square): not a property a quasi-static estimator should be asked to absorb. How
  quasi-static the push is, is measured on the engine's own rows
  (benchmarks/physics_compare.step_mismatch with the engine's c) and written to the JSON.

Output per shape: problems/physics_rough/<shape>.csv (1e-6 mm, 1e-6 rad, 1e-6 s),
problems/physics_rough/<shape>.json (the set-up, the flicker events, the quasi-static
figures) and problems/physics_rough_<shape>.yaml (default settings but subsample = rows / 400
and, for the ellipse, 32 control points).

Usage: ``python benchmarks/physics_rough.py [square triangle hexagon ellipse] [--samples N]``;
``python benchmarks/physics_rough.py square --speed-study 2,3,4,6 --samples 4000 --rate 100``
prints how quasi-static the engine is at each speed (the study behind ``SPEED_MM_S``).
(18,000 samples at 50 Hz each, about 1.5 revolutions; 3-10 min a shape). Needs the optional
extra: ``pip install -e .[physics]``.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import time
import zlib
from dataclasses import replace
from pathlib import Path

import numpy as np

from tactile_nlp.bench import engine_logs as pl
from tactile_nlp.config.problem import load_problem
from tactile_nlp.data.contact_log import ContactLog, save_csv

ROOT = Path(__file__).resolve().parents[2]
RATE_HZ = 50.0  # sensor rate: one row per sample
SAMPLES = 18000  # 720 mm of probe travel, about 1.5 revolutions
SPEED_MM_S = 2.0  # probe speed: the clean logs'
RIM_POWER = 1.0  # feet weights x |r|
FLICKER_PCT = 3.0  # samples whose contact the sensor misses
JITTER = 0.45  # time-stamp jitter, +- periods
DECIMALS = 6  # in the CSV: 1e-6 mm, rad, s
SEED = 0
CONTROL_POINTS = {"ellipse": 32}  # N where the source YAML's is too coarse for the shape
G_ACC = 9.81  # m/s^2


def flicker_events(
    on: np.ndarray, rng: np.random.Generator, pct: float
) -> list[tuple[int, int, str]]:
    """(first sample, length, ``absent`` | ``no_contact``) of sensor flicker events covering
    ``pct`` % of the samples, each inside a run of engine contact: a contact sample on each
    side, none next to another event or to an engine sample without contact."""
    n = len(on)
    target = int(round(pct / 100.0 * n))
    free = on.copy()  # samples an event may touch (contact, no event within one sample)
    events: list[tuple[int, int, str]] = []
    covered = 0
    for _ in range(100 * n):
        if covered >= target:
            break
        length = 1 if rng.random() < 0.5 else int(rng.integers(2, 6))
        s = int(rng.integers(2, n - length - 2))
        if not free[s - 2 : s + length + 2].all():
            continue
        free[s - 1 : s + length + 1] = False
        events.append((s, length, "absent" if rng.random() < 0.5 else "no_contact"))
        covered += length
    return sorted(events)


def roughen(
    log: ContactLog, rng: np.random.Generator, period: float = 1.0 / RATE_HZ,
    flicker_pct: float = FLICKER_PCT, jitter: float = JITTER,
) -> tuple[ContactLog, dict]:
    """The rig's log of an engine log with a row per sample (t = sample index, rows without
    contact where the engine had none): flicker, jittered time stamps in seconds."""
    assert log.in_contact is not None and np.array_equal(log.t, np.arange(len(log)))
    events = flicker_events(log.in_contact, rng, flicker_pct)
    absent = np.zeros(len(log), dtype=bool)
    missed = np.zeros(len(log), dtype=bool)
    for s, length, how in events:
        (absent if how == "absent" else missed)[s : s + length] = True
    u = rng.uniform(-jitter, jitter, len(log))
    keep = ~absent
    rough = ContactLog(
        t=period * (log.t + u)[keep],
        probe=log.probe[keep],
        contact=log.contact[keep],
        normal=log.normal[keep],
        true_pose=None if log.true_pose is None else log.true_pose[keep],
        in_contact=(log.in_contact & ~missed)[keep],
    )
    lengths = [e[1] for e in events]
    stats = {
        "samples": len(log),
        "rows": len(rough),
        "period_s": period,
        "jitter_periods": jitter,
        "jitter_max_periods": float(np.max(np.abs(u))),
        "engine_samples_without_contact": int(np.sum(~log.in_contact)),
        "flicker_events": len(events),
        "flicker_samples": int(sum(lengths)),
        "flicker_events_by_length": {str(k): lengths.count(k) for k in range(1, 6)},
        "absent_rows": int(absent.sum()),
        "flicker_rows_without_contact": int(missed.sum()),
        "rows_without_contact": int(np.sum(~rough.in_contact)),
        "events": [[s, length, how] for s, length, how in events],
    }
    return rough, stats


def quasi_static(log: ContactLog, info: dict, mu_c: float, mu_s: float, step_mm: float,
                 push_angle_deg: float, speed_mm_s: float) -> dict:
    """How quasi-static the engine's push is: the model-vs-engine step figures of
    benchmarks/physics_compare (engine's c) on consecutive rows in contact, and the object's
    coasting distance v^2 / (2 mu_s g) against the probe's push into it per sample."""
    import physics_compare as pc

    figures = pc.step_mismatch(log.in_contact_rows(), info["c_support_mm"], mu_c)
    v = speed_mm_s / 1000.0
    keys = ("omega_ratio", "omega_slope", "omega_sign", "lin_ratio", "dir_err_deg",
            "stick_engine", "stick_model", "net_rot_engine", "net_rot_model")
    return {
        **{k: figures[k] for k in keys},
        "coast_um": 1e6 * v**2 / (2 * mu_s * G_ACC),
        "push_in_per_sample_um": float(1000.0 * step_mm * np.sin(np.deg2rad(push_angle_deg))),
    }


def write_meta(path: Path, meta: dict) -> None:
    """The JSON beside a rough log: indented, the flicker events one per line."""
    head = {k: v for k, v in meta.items() if k != "flicker_events"}
    text = json.dumps(head, indent=1)[:-2]  # without the closing "\n}"
    events = ",\n  ".join(json.dumps(e) for e in meta["flicker_events"])
    path.write_text(f'{text},\n "flicker_events": [\n  {events}\n ]\n}}\n')


def write_rough_problem(name: str, source: Path, rows: int, c_scale: float, note: str,
                        problems: Path | None = None, shape: str | None = None) -> Path:
    """<problems>/physics_rough_<name>.yaml (default problems/): the source problem with the
    rough log, the engine's c scale, subsample = rows / 400 and the shape's control points
    (``shape``: the object's name where the log's is a variant's, default ``name``)."""
    text = pl.log_problem_text(
        source, f"physics_rough_{name}", f"physics_rough/{name}.csv",
        "# The contact data: a contact-log CSV relative to this file (the engine's, roughened:\n"
        f"# see physics_rough/{name}.json).\n",
    )
    text = re.sub(
        r"(?m)^  pressure_c_scale: .*$",
        f"  pressure_c_scale: {c_scale:.4f}   # the engine's measured c / uniform pressure's",
        text,
    )
    sub = max(1, int(round(rows / 400)))
    text = re.sub(r"(?m)^  subsample: .*$",
                  f"  subsample: {sub}             # {rows} rows -> about 400 knots", text)
    if (shape or name) in CONTROL_POINTS:
        text = re.sub(r"(?m)^  control_points: .*$",
                      f"  control_points: {CONTROL_POINTS[shape or name]}        "
                      "# N shape control points",
                      text)
    header = (
        f"# A rough contact log of {source.name}'s object from the MuJoCo engine "
        "(benchmarks/physics_rough.py):\n" + "".join(f"# {line}\n" for line in note.splitlines())
    )
    out = (problems or ROOT / "problems") / f"physics_rough_{name}.yaml"
    out.write_text(header + text)
    return out


def make(name: str, samples: int, speed_mm_s: float, seed: int, src: Path | None = None,
         shape: str | None = None, problems: Path | None = None) -> dict:
    """Simulate, roughen and write one log, JSON and YAML (into ``problems``, default
    problems/); returns the JSON. ``src``: the source YAML (default problems/<name>.yaml;
    another start or push angle of object ``shape``, pl.variant_source)."""
    problems = problems or ROOT / "problems"
    src = src or ROOT / "problems" / f"{name}.yaml"
    shape = shape or name
    pb = load_problem(src)
    sim = pb.data.simulate
    assert sim is not None
    step_mm = speed_mm_s / RATE_HZ
    eng = replace(pl.Engine(), speed_mm_s=speed_mm_s, rim_power=RIM_POWER)
    t0 = time.perf_counter()
    log, info = pl.simulate(src, samples, eng, step_mm=step_mm, all_rows=True)
    engine_s = time.perf_counter() - t0
    rough, stats = roughen(log, np.random.default_rng([seed, zlib.crc32(name.encode())]),
                           period=1.0 / RATE_HZ)
    qs = quasi_static(log, info, pb.friction.mu_c, pb.friction.mu_s, step_mm,
                      sim.push_angle_deg, speed_mm_s)
    c_scale = info["c_support_mm"] / info["c_uniform_mm"]
    out_dir = problems / "physics_rough"
    out_dir.mkdir(parents=True, exist_ok=True)
    save_csv(rough, out_dir / f"{name}.csv", decimals=DECIMALS)
    meta = {
        "source": os.path.relpath(src, ROOT),
        "engine": {"speed_mm_s": speed_mm_s, "rate_hz": RATE_HZ, "step_mm": step_mm,
                   "rim_power": RIM_POWER, "seed": seed, "engine_s": round(engine_s, 1)},
        "support": {k: info[k] for k in ("feet", "c_support_mm", "c_uniform_mm",
                                         "cop_offset_mm")} | {"c_scale": c_scale},
        "motion": {k: info[k] for k in ("revolutions", "rotation_rad", "translation_mm")},
        "quasi_static": qs,
        "log": {k: v for k, v in stats.items() if k != "events"},
        "flicker_events": stats["events"],
    }
    write_meta(out_dir / f"{name}.json", meta)
    note = (
        f"{stats['rows']} rows at {RATE_HZ:g} Hz (t in s, stamps jittered by up to "
        f"+-{JITTER} period), probe at {speed_mm_s:g} mm/s,\n"
        f"{stats['flicker_events']} contact flicker events ({stats['absent_rows']} absent "
        f"rows, {stats['flicker_rows_without_contact']} rows without contact), "
        f"{stats['engine_samples_without_contact']} engine samples without contact;\n"
        f"rim-heavy support: the engine's c = {info['c_support_mm']:.2f} mm = {c_scale:.3f} x "
        "uniform pressure's. Details: physics_rough/" + name + ".json."
    )
    write_rough_problem(name, src, stats["rows"], c_scale, note, problems, shape)
    return meta


def speed_study(name: str, samples: int, speeds: list[float], rate_hz: float) -> None:
    """How quasi-static the engine is at each probe speed: the step figures of ``samples``
    rim-supported samples at ``rate_hz`` (nothing written)."""
    pb = load_problem(ROOT / "problems" / f"{name}.yaml")
    sim = pb.data.simulate
    assert sim is not None
    print("| speed mm/s | samples | omega_slope | omega_ratio | dir_err_deg | net_rot_engine | "
          "net_rot_model | revolutions |")
    print("|---:|---:|---:|---:|---:|---:|---:|---:|")
    for v in speeds:
        step_mm = v / rate_hz
        eng = replace(pl.Engine(), speed_mm_s=v, rim_power=RIM_POWER)
        log, info = pl.simulate(ROOT / "problems" / f"{name}.yaml", samples, eng,
                                step_mm=step_mm, all_rows=True)
        q = quasi_static(log, info, pb.friction.mu_c, pb.friction.mu_s, step_mm,
                         sim.push_angle_deg, v)
        print(f"| {v:g} | {samples} | {q['omega_slope']:.3f} | {q['omega_ratio']:.3f} | "
              f"{q['dir_err_deg']:.2f} | {q['net_rot_engine']:.3f} | {q['net_rot_model']:.3f} "
              f"| {info['revolutions']:.3f} |", flush=True)


def main() -> None:
    """Generate the rough logs, JSONs and YAMLs of the named shapes (or, with
    ``--speed-study``, only measure how quasi-static the engine is at several speeds)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    ap.add_argument("shapes", nargs="*", default=["square", "triangle", "hexagon", "ellipse"])
    ap.add_argument("--samples", type=int, default=SAMPLES, help="sensor samples")
    ap.add_argument("--speed", type=float, default=SPEED_MM_S, help="probe speed, mm/s")
    ap.add_argument("--seed", type=int, default=SEED,
                    help="flicker and jitter seed (with the shape's name)")
    ap.add_argument("--speed-study", type=str, default=None, metavar="SPEEDS",
                    help="comma-separated speeds (mm/s): print the step figures of each on "
                    "the first shape (e.g. --speed-study 2,3,4,6 --samples 4000 --rate 100)")
    ap.add_argument("--rate", type=float, default=RATE_HZ, help="sensor rate of the study, Hz")
    pl.add_variant_args(ap)
    a = ap.parse_args()
    pl.require_mujoco("physics_rough.py")
    if a.speed_study:
        speed_study(a.shapes[0], a.samples, [float(v) for v in a.speed_study.split(",")],
                    a.rate)
        return
    for name in a.shapes:
        t0 = time.perf_counter()
        tag, src = pl.source_of(name, a)
        meta = make(tag, a.samples, a.speed, a.seed, src, name, a.problems_dir)
        size = (a.problems_dir / "physics_rough" / f"{tag}.csv").stat().st_size
        print(f"{tag}: {time.perf_counter() - t0:.0f} s, {size / 1e6:.2f} MB, "
              f"log {meta['log']}, c x{meta['support']['c_scale']:.3f}, "
              f"quasi-static {meta['quasi_static']}", flush=True)


if __name__ == "__main__":
    main()
