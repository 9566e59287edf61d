"""Step-by-step check of our pushing model against a physics-engine contact log.

For every pair of consecutive logged steps (k, k+1) of an engine log (no gap in t), the
engine's own data give the model's inputs: contact r = contact_k - centroid_k, the step's
normal ``step_normal(n_k, n_k+1)`` and the probe displacement ``probe_k+1 - probe_k``;
``tactile_nlp.model.mechanics.push_twist`` then predicts the object's displacement, which is
compared with the engine's true one (the true_* columns). Reported (per step, mm and rad):

- ``omega_ratio``: sum |omega_engine| / sum |omega_model| and the least-squares slope of
  omega_engine on omega_model (1 = the model turns the object as much as the engine does);
- ``omega_sign``: fraction of pushing steps with the same sign of rotation;
- ``lin_ratio``: median |v_engine| / |v_model| (centroid displacement);
- ``dir_err_deg``: median angle between the engine's and the model's (vx, vy, c omega);
- ``stick_engine`` / ``stick_model`` / ``stick_agree``: fraction of pushing steps that stick
  (engine: the tangential slip of the contact, probe minus object material point, is below
  10 % of the probe's tangential travel) and the fraction where both agree;
- ``net_rot_engine`` / ``net_rot_model``: sums of omega over the compared steps (rad).

With the engine's probe force (``force_mismatch``): how much of the friction cone the probe's
contact uses and the limit-surface-only twist error. ``--study SHAPE STEPS`` runs short
engine logs from the old set-up to the committed one, one change at a time (needs mujoco).

Usage: ``python benchmarks/physics_compare.py [problems/physics_square.yaml ...]`` (the
committed engine logs by default); ``python benchmarks/physics_compare.py --study square
1000``. Units: mm, rad.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from tactile_nlp.data.contact_log import ContactLog
from tactile_nlp.model.mechanics import (
    Twist,
    contact_point_velocity,
    limit_surface_c,
    push_twist,
    step_normal,
)

ROOT = Path(__file__).resolve().parents[1]


def step_mismatch(log: ContactLog, c: float, mu: float, min_push_mm: float = 1e-3) -> dict:
    """Model-vs-engine figures over the consecutive step pairs of ``log`` (see module doc)."""
    assert log.true_pose is not None
    ok = np.diff(log.t) == 1
    k = np.flatnonzero(ok)
    q0, q1 = log.true_pose[k], log.true_pose[k + 1]
    d_eng = q1 - q0
    d_eng[:, 2] = (d_eng[:, 2] + np.pi) % (2 * np.pi) - np.pi
    r = log.contact[k] - q0[:, :2]
    n = step_normal(log.normal[k], log.normal[k + 1])
    vp = log.probe[k + 1] - log.probe[k]
    res = push_twist(r[:, 0], r[:, 1], n[:, 0], n[:, 1], vp[:, 0], vp[:, 1], c, mu)
    d_mod = np.column_stack([res.twist.vx, res.twist.vy, res.twist.omega]).astype(float)
    push = (np.hypot(d_mod[:, 0], d_mod[:, 1]) > min_push_mm) & (
        np.hypot(d_eng[:, 0], d_eng[:, 1]) > 0.1 * min_push_mm
    )
    e, m = d_eng[push], d_mod[push]
    # engine stick/slide: slip of the probe over the object's material point, tangential part
    ux, uy = contact_point_velocity(r[push, 0], r[push, 1], Twist(e[:, 0], e[:, 1], e[:, 2]))
    tx, ty = -n[push, 1], n[push, 0]
    slip = (vp[push, 0] - ux) * tx + (vp[push, 1] - uy) * ty
    travel = vp[push, 0] * tx + vp[push, 1] * ty
    stick_e = np.abs(slip) < 0.1 * np.abs(travel)
    stick_m = np.asarray(res.sticking, dtype=float)[push] > 0.5
    scale = np.array([1.0, 1.0, c])
    ae, am = e * scale, m * scale
    cosang = np.sum(ae * am, axis=1) / (np.linalg.norm(ae, axis=1) * np.linalg.norm(am, axis=1))
    lin_e, lin_m = np.hypot(e[:, 0], e[:, 1]), np.hypot(m[:, 0], m[:, 1])
    return {
        "pairs": int(len(k)),
        "pushing": int(push.sum()),
        "omega_ratio": float(np.abs(e[:, 2]).sum() / np.abs(m[:, 2]).sum()),
        "omega_slope": float(e[:, 2] @ m[:, 2] / (m[:, 2] @ m[:, 2])),
        "omega_sign": float(np.mean(np.sign(e[:, 2]) == np.sign(m[:, 2]))),
        "lin_ratio": float(np.median(lin_e / lin_m)),
        "dir_err_deg": float(np.degrees(np.nanmedian(np.arccos(np.clip(cosang, -1, 1))))),
        "omega_per_mm_engine": float(np.abs(e[:, 2]).sum() / lin_e.sum()),
        "omega_per_mm_model": float(np.abs(m[:, 2]).sum() / lin_m.sum()),
        "stick_engine": float(stick_e.mean()),
        "stick_model": float(stick_m.mean()),
        "stick_agree": float(np.mean(stick_e == stick_m)),
        "net_rot_engine": float(d_eng[:, 2].sum()),
        "net_rot_model": float(d_mod[:, 2].sum()),
    }


def force_mismatch(log: ContactLog, force: np.ndarray, c: float, mu: float) -> dict:
    """Figures of the engine's own probe force (N, world, one row per log row, the step's mean).

    ``cone_use``: median |f_t| / (mu f_n) (1: the contact slides on the friction-cone edge, as
    Coulomb sliding should); ``ls_dir_err_deg``: median angle between the engine's twist
    (vx, vy, c omega) and the ellipsoidal limit surface's twist for the engine's force at the
    engine's contact (isolates the limit-surface model from the contact model);
    ``ls_omega_ratio``: sum |omega_engine| / sum |omega_LS| with the LS twist scaled to the
    engine's linear displacement.
    """
    from tactile_nlp.model.mechanics import force_twist

    ok = np.diff(log.t) == 1
    k = np.flatnonzero(ok)
    n = log.normal[k]
    f = force[k]
    fn = -(f[:, 0] * n[:, 0] + f[:, 1] * n[:, 1])  # > 0: pushing into the object
    ft = f[:, 0] * -n[:, 1] + f[:, 1] * n[:, 0]
    push = fn > 1e-3
    d_eng = log.true_pose[k + 1] - log.true_pose[k]
    r = log.contact[k] - log.true_pose[k, :2]
    tw = force_twist(r[:, 0], r[:, 1], f[:, 0], f[:, 1], c)
    ls = np.column_stack([tw.vx, tw.vy, tw.omega])[push]
    e = d_eng[push]
    scale = np.array([1.0, 1.0, c])
    ae, al = e * scale, ls * scale
    cosang = np.sum(ae * al, axis=1) / (np.linalg.norm(ae, axis=1) * np.linalg.norm(al, axis=1))
    lin_ratio = np.hypot(e[:, 0], e[:, 1]) / np.hypot(ls[:, 0], ls[:, 1])
    return {
        "force_steps": int(push.sum()),
        "fn_mean_N": float(fn[push].mean()),
        "cone_use": float(np.median(np.abs(ft[push]) / (mu * fn[push]))),
        "ls_dir_err_deg": float(np.degrees(np.nanmedian(np.arccos(np.clip(cosang, -1, 1))))),
        "ls_omega_ratio": float(np.abs(e[:, 2]).sum() / np.abs(ls[:, 2] * lin_ratio).sum()),
    }


def check_problem(path: Path) -> dict:
    """``step_mismatch`` of a physics problem's log, with the true shape's uniform c."""
    from tactile_nlp.config.problem import load_problem
    from tactile_nlp.data.contact_log import load_csv

    pb = load_problem(path)
    log = load_csv(pb.log_path())
    c = float(limit_surface_c(pb.object.vertices())) * pb.object.pressure_c_scale
    return step_mismatch(log, c, pb.friction.mu_c)


def engine_study(shape: str, steps: int) -> list[tuple[str, dict]]:
    """Short engine runs of ``shape`` from the old set-up to the committed one, one change at
    a time; each row: the step figures, ``force_mismatch`` and the support's measured c."""
    from dataclasses import replace

    from tactile_nlp.bench import engine_logs as pl

    old = pl.Engine(probe="mocap", feet="grid", foot_pitch_mm=15.0, noslip_iterations=5,
                    speed_mm_s=10.0, damping=0.05, steep_pushes=False)
    chain = [
        ("old: mocap probe, 15 mm equal feet, 10 mm/s", old),
        ("driven probe", replace(old, probe="driven")),
        ("+ area-weighted 10 mm feet", replace(old, probe="driven", feet="cells",
                                                foot_pitch_mm=10.0)),
        ("+ 5 mm/s", replace(pl.Engine(), speed_mm_s=5.0, steep_pushes=False)),
        ("+ 2 mm/s (committed, without steep pushes)", replace(pl.Engine(), steep_pushes=False)),
        ("committed (2 mm/s, steep pushes)", pl.Engine()),
        ("committed, pyramidal cone", replace(pl.Engine(), cone="pyramidal")),
        ("committed, 1 mm/s", replace(pl.Engine(), speed_mm_s=1.0)),
    ]
    problem = ROOT / "problems" / f"{shape}.yaml"
    from tactile_nlp.config.problem import load_problem

    mu = load_problem(problem).friction.mu_c
    rows = []
    for label, eng in chain:
        log, info = pl.simulate(problem, steps, eng)
        c = info["c_support_mm"]
        out = step_mismatch(log, c, mu)
        out.update(force_mismatch(log, info["probe_force"], c, mu))
        out.update(c_support_mm=c, cop_offset_mm=info["cop_offset_mm"],
                   contact_lost=float(np.mean(info["gap_mm"] > 0)))
        rows.append((label, out))
        print(label, f"{out['omega_ratio']:.3f}", file=sys.stderr, flush=True)
    return rows


STUDY_KEYS = ["omega_ratio", "omega_sign", "lin_ratio", "dir_err_deg", "stick_engine",
              "stick_agree", "cone_use", "ls_dir_err_deg", "contact_lost", "c_support_mm",
              "cop_offset_mm", "net_rot_engine", "net_rot_model"]


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("problems", nargs="*", type=Path)
    ap.add_argument("--study", nargs=2, metavar=("SHAPE", "STEPS"),
                    help="engine set-ups from the old to the committed one on a short run")
    a = ap.parse_args(argv)
    if a.study:
        rows = engine_study(a.study[0], int(a.study[1]))
        print(f"| {a.study[0]}, {a.study[1]} steps | " + " | ".join(STUDY_KEYS) + " |")
        print("|---" * (len(STUDY_KEYS) + 1) + "|")
        for label, out in rows:
            print(f"| {label} | " + " | ".join(f"{out[k]:.3g}" for k in STUDY_KEYS) + " |")
        return
    paths = a.problems or sorted(  # the clean engine logs (the rough ones: physics_rough.py)
        p for p in (ROOT / "problems").glob("physics_*.yaml") if "rough" not in p.stem
    )
    for p in paths:
        out = check_problem(p)
        print(p.name, " ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}"
                                for k, v in out.items()))
    sys.stdout.flush()


if __name__ == "__main__":
    main()
