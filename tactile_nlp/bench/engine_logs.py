"""Contact logs from a real physics engine (MuJoCo), not from our pushing model.

An independent check of the estimator: a prism (the problem's polygon, extruded 20 mm) rests
on a frictional floor on small spherical feet (4 DOF x/y/z/yaw: a rigid base that cannot tilt,
so every foot sinks equally and carries a load set by its contact stiffness). The feet sit at
the centroids of a 10 mm grid's cells clipped to the polygon, each with a stiffness
proportional to its cell's area: the support's centre of pressure is the area centroid and its
c (measured from the engine's foot forces) within 1 % of uniform pressure's, as the estimator
assumes. A probe cylinder of the problem's radius, a body on two slide joints whose position
and velocity are set at every engine step (a kinematic probe whose velocity the contact sees;
a mocap body would move with zero velocity and its friction would not drag the object), follows
the contour counter-clockwise with a simple controller on the sensed normal: move ``step_mm``
along the tangent turned ``push_angle_deg`` into the object (``probe_pushes`` steeper); without
contact, move straight back along the last normal. MuJoCo resolves friction (elliptic cones,
impratio 10, noslip; probe-object and floor mu = the problem's) at 2 mm/s, slow enough to be
quasi-static (see ``SPEED``), so the motion comes from the engine, not from
tactile_nlp.model.mechanics.

Each control step logs the probe centre, the sensed object surface point (probe - (radius +
gap) * normal, the normal from the engine's contact frame or, at a gap below 1 mm, along the
shortest segment; object -> probe) and the true pose of the centroid frame (the body origin is
the area centroid; yaw about it). Steps without contact are not logged (a gap in t). Output:
problems/physics/<name>.csv and problems/physics_<name>.yaml (data.log). ``simulate`` also
logs every step (rows without contact), several samples per control step, and a rim-heavy
support (``Engine.rim_power``): benchmarks/physics_rough.py uses them for a rig's rough logs.

Usage: ``python benchmarks/physics_logs.py [square triangle ...] [--steps N]``.
Needs the optional extra: ``pip install -e .[physics]``. Units: mm and rad in the log
(the engine runs in SI).
"""

from __future__ import annotations

import argparse
import re
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tactile_nlp.config.problem import load_problem
from tactile_nlp.data.contact_log import ContactLog, save_csv
from tactile_nlp.model.mechanics import limit_surface_c

ROOT = Path(__file__).resolve().parents[2]
HEIGHT = 0.02  # prism height, m
MASS = 0.2  # object mass, kg
FOOT_R = 0.002  # radius of the support feet, m
# probe speed, m/s. Quasi-static needs the object's coasting distance v^2 / (2 mu g) to be
# far below the probe's push into the object per step (step_mm sin(push angle) = 35 um):
# 10 mm/s coasts 20 um (the object runs ahead and turns half as much as the model says),
# 2 mm/s 0.8 um (the model's rotation within 7 %, see benchmarks/physics_compare.py).
SPEED = 0.002
DT = 0.002  # engine time step, s
SENSE = 0.001  # m: the probe senses the object (normal, gap) up to this distance
PROBE_MASS = 100.0  # kg: the driven probe's velocity is reset every engine step anyway
DMAX = 0.95  # MuJoCo's default solimp dmax


def foot_solref(timeconst: float, weight: float) -> tuple[float, float]:
    """Direct (negative) solref of a foot carrying ``weight`` times the mean foot's load: the
    stiffness and damping of MuJoCo's (timeconst, damping ratio 1) contact, the stiffness
    scaled by the weight (all feet sink equally: rigid base, no tilt)."""
    return -weight / (DMAX**2 * timeconst**2), -2.0 / (DMAX * timeconst)


@dataclass(frozen=True)
class Engine:
    """Engine set-up. The defaults are the closest the engine gets to quasi-static Coulomb
    pushing on a uniform-pressure support; the alternatives reproduce earlier set-ups."""

    probe: str = "driven"  # driven: slide joints, qpos/qvel set each step | mocap (zero velocity)
    feet: str = "cells"  # cells: area-weighted feet at clipped-cell centroids | grid: equal feet
    foot_pitch_mm: float = 10.0
    cone: str = "elliptic"  # elliptic | pyramidal
    impratio: float = 10.0
    noslip_iterations: int = 20
    speed_mm_s: float = 1000 * SPEED
    steep_pushes: bool = True  # the YAML's probe_pushes (steep pushes that may stick)
    timeconst: float = 0.02  # s, contact softness (MuJoCo's default solref 0.02 1)
    damping: float = 0.0  # joint damping of the object (x, y: N s/m; yaw: N m s / 50 mm^2)
    rim_power: float = 0.0  # feet weights x |r|^p (centre of pressure kept): 0 uniform, 1 rim


def _inside(pts: np.ndarray, v: np.ndarray, margin: float) -> np.ndarray:
    """Points (n, 2) at least ``margin`` inside the convex CCW polygon ``v``."""
    ok = np.ones(len(pts), dtype=bool)
    for a, b in zip(v, np.roll(v, -1, axis=0)):
        e = b - a
        n = np.array([e[1], -e[0]]) / np.hypot(*e)  # outward normal of a CCW edge
        ok &= (pts - a) @ n <= -margin
    return ok


def support_feet(
    v_mm: np.ndarray, pitch_mm: float, kind: str, rim_power: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """Positions (n, 2) mm and weights (n,) (mean 1) of the support feet of polygon ``v_mm``.

    ``cells``: a square grid of ``pitch_mm`` cells clipped to the polygon; a foot at each
    clipped cell's centroid carries a share of the weight proportional to the cell's area
    (the support's centre of pressure is the area centroid, its c within 1 % of uniform
    pressure's). ``grid``: equal feet on a grid at least a foot radius inside the polygon.
    ``rim_power`` p > 0 (cells only): weights also proportional to |r|^p, r from the area
    centroid, times a linear factor 1 + g.r that keeps the centre of pressure there (a
    rim-heavy support: p = 1 gives a disk c 12.5 % above uniform pressure's).
    """
    from matplotlib.path import Path as MplPath

    v = np.asarray(v_mm, dtype=float)
    lo, hi = v.min(axis=0), v.max(axis=0)
    if kind == "grid":
        xs, ys = np.arange(lo[0], hi[0], pitch_mm), np.arange(lo[1], hi[1], pitch_mm)
        gx, gy = np.meshgrid(xs, ys)
        grid = np.column_stack([gx.ravel(), gy.ravel()])
        grid = grid + (v.mean(axis=0) - grid.mean(axis=0))  # centre the grid
        feet = grid[_inside(grid, v, 1000 * FOOT_R)]
        return feet, np.ones(len(feet))
    if kind != "cells":
        raise ValueError(f"feet: {kind!r}")
    n = 24  # sub-samples per cell side
    s = (np.arange(n) + 0.5) / n * pitch_mm
    path = MplPath(v)
    pos, w = [], []
    for x in np.arange(lo[0], hi[0], pitch_mm):
        for y in np.arange(lo[1], hi[1], pitch_mm):
            X, Y = np.meshgrid(x + s, y + s)
            pts = np.column_stack([X.ravel(), Y.ravel()])
            ins = path.contains_points(pts)
            if ins.mean() > 0.02:
                pos.append(pts[ins].mean(axis=0))
                w.append(ins.mean())
    w_arr, pos_arr = np.array(w), np.array(pos)
    if rim_power > 0:
        r = pos_arr - (w_arr @ pos_arr) / w_arr.sum()  # from the area centroid
        w_arr = w_arr * np.hypot(*r.T) ** rim_power
        g = -np.linalg.solve((w_arr[:, None] * r).T @ r, w_arr @ r)  # sum w (1 + g.r) r = 0
        w_arr = w_arr * (1.0 + r @ g)
        if np.any(w_arr <= 0):
            raise ValueError(f"rim_power {rim_power}: a foot weight is not positive")
    return pos_arr, w_arr / w_arr.mean()


def model_xml(
    v_mm: np.ndarray, radius_mm: float, mu_s: float, mu_c: float, eng: Engine = Engine()
) -> str:
    """MJCF of floor, prism on feet (slide x, y, z + hinge z) and the probe."""
    v = v_mm / 1000.0
    verts = " ".join(f"{x:.6f} {y:.6f} {z:.6f}" for z in (0.0, HEIGHT) for x, y in v)
    feet, weight = support_feet(v_mm, eng.foot_pitch_mm, eng.feet, eng.rim_power)
    foot_mass = 0.2 * MASS / len(feet)
    feet_xml = "\n".join(
        f'<geom type="sphere" size="{FOOT_R}" pos="{x / 1000:.6f} {y / 1000:.6f} 0" '
        f'mass="{foot_mass:.6g}" contype="1" conaffinity="1" friction="{mu_s} 0 0" '
        f'priority="1" solref="{k:.6g} {b:.6g}"/>'  # the foot's solref rules its contact
        for (x, y), (k, b) in zip(feet, (foot_solref(eng.timeconst, wi) for wi in weight))
    )
    r = radius_mm / 1000.0
    if eng.probe == "mocap":
        probe_body = f'<body name="probe" mocap="true" pos="0 0 {FOOT_R + HEIGHT / 2}">'
    elif eng.probe == "driven":
        probe_body = (
            f'<body name="probe" pos="0 0 {FOOT_R + HEIGHT / 2}">\n'
            '      <joint name="px" type="slide" axis="1 0 0"/>\n'
            '      <joint name="py" type="slide" axis="0 1 0"/>'
        )
    else:
        raise ValueError(f"probe: {eng.probe!r}")
    dmp = eng.damping
    probe_solref = f' solref="{eng.timeconst} 1"'
    return f"""
<mujoco>
  <option timestep="{DT}" cone="{eng.cone}" impratio="{eng.impratio}"
          noslip_iterations="{eng.noslip_iterations}" gravity="0 0 -9.81"/>
  <asset><mesh name="prism" vertex="{verts}"/></asset>
  <worldbody>
    <geom name="floor" type="plane" size="1 1 0.1" contype="1" conaffinity="1"
          friction="{mu_s} 0 0"/>
    <body name="object" pos="0 0 {FOOT_R}">
      <joint name="x" type="slide" axis="1 0 0" damping="{dmp}"/>
      <joint name="y" type="slide" axis="0 1 0" damping="{dmp}"/>
      <joint name="z" type="slide" axis="0 0 1"/>
      <joint name="yaw" type="hinge" axis="0 0 1" damping="{dmp * 0.0025}"/>
      <geom name="prism" type="mesh" mesh="prism" mass="{0.8 * MASS}" contype="2"
            conaffinity="2" friction="{mu_c} 0 0"/>
      {feet_xml}
    </body>
    {probe_body}
      <geom name="probe" type="cylinder" size="{r} {HEIGHT}" contype="2" conaffinity="2"
            friction="{mu_c} 0 0" mass="{PROBE_MASS}"{probe_solref}/>
    </body>
  </worldbody>
</mujoco>
"""


def require_mujoco(script: str) -> None:
    """Exit with the install hint when MuJoCo (the optional extra ``physics``) is missing:
    the engine logs' scripts need it, nothing else does."""
    import importlib.util

    if importlib.util.find_spec("mujoco") is None:
        sys.exit(f"{script} needs MuJoCo, an optional extra: "
                 'pip install -e ".[physics]" in the repository (or pip install mujoco)')


def support_forces(m, d) -> tuple[np.ndarray, np.ndarray]:  # noqa: ANN001 (mujoco types)
    """World (x, y) mm and normal force N of every foot-floor contact of the current state."""
    import mujoco

    floor = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "floor")
    pos, fn = [], []
    f6 = np.zeros(6)
    for i in range(d.ncon):
        c = d.contact[i]
        if floor in (c.geom1, c.geom2):
            mujoco.mj_contactForce(m, d, i, f6)
            pos.append(np.array(c.pos[:2]) * 1000.0)
            fn.append(f6[0])
    return np.array(pos), np.array(fn)


def sense(m, d, g_probe: int, g_prism: int) -> tuple[np.ndarray | None, float]:  # noqa: ANN001
    """The probe's tactile reading: (normal object -> probe in the plane, gap mm) or (None, 0).

    A penetrating side contact gives the engine's contact normal and depth; a gap below
    ``SENSE`` gives the direction of the shortest segment between the two geoms.
    """
    import mujoco

    for i in range(d.ncon):
        c = d.contact[i]
        if {c.geom1, c.geom2} == {g_probe, g_prism}:
            n = np.array(c.frame[:2])
            if np.hypot(*n) < 0.5:  # not a side contact
                continue
            n = n / np.hypot(*n)
            return (n if c.geom1 == g_prism else -n), 1000.0 * c.dist  # object -> probe
    fromto = np.zeros(6)
    dist = mujoco.mj_geomDistance(m, d, g_prism, g_probe, SENSE, fromto)
    if 0.0 <= dist < SENSE:
        seg = fromto[3:5] - fromto[0:2]
        if np.hypot(*seg) > 1e-9:
            return seg / np.hypot(*seg), 1000.0 * dist
    return None, 0.0


def probe_force(m, d, g_probe: int, g_prism: int) -> np.ndarray:  # noqa: ANN001
    """World (x, y) force, N, of the probe on the object in the current state."""
    import mujoco

    total = np.zeros(2)
    f6 = np.zeros(6)
    for i in range(d.ncon):
        c = d.contact[i]
        if {c.geom1, c.geom2} == {g_probe, g_prism} and c.efc_address >= 0:
            mujoco.mj_contactForce(m, d, i, f6)
            fw = np.array(c.frame).reshape(3, 3).T @ f6[:3]  # on geom2, world frame
            total += (fw if c.geom2 == g_prism else -fw)[:2]
    return total


class _EngineRun:
    """One engine run: MuJoCo's model and data of the prism and the probe, and the probe's
    drive (a body on two slide joints, or a mocap body)."""

    def __init__(self, v: np.ndarray, r_mm: float, mu_s: float, mu_c: float,
                 eng: Engine) -> None:
        import mujoco

        self.mj = mujoco
        self.m = m = mujoco.MjModel.from_xml_string(model_xml(v, r_mm, mu_s, mu_c, eng))
        self.d = mujoco.MjData(m)
        self.g_probe = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "probe")
        self.g_prism = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "prism")
        self.qx, self.qy, self.qyaw = (self._adr(j) for j in ("x", "y", "yaw"))
        self.driven = eng.probe == "driven"
        if self.driven:
            self.px, self.py = self._adr("px"), self._adr("py")
            self.vx, self.vy = (
                int(m.jnt_dofadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j)])
                for j in ("px", "py"))
        self.z = FOOT_R + HEIGHT / 2

    def _adr(self, j: str) -> int:
        return int(self.m.jnt_qposadr[self.mj.mj_name2id(self.m, self.mj.mjtObj.mjOBJ_JOINT, j)])

    def place_probe(self, p: np.ndarray, vel: np.ndarray) -> None:
        if self.driven:
            self.d.qpos[self.px], self.d.qpos[self.py] = p
            self.d.qvel[self.vx], self.d.qvel[self.vy] = vel
        else:
            self.d.mocap_pos[0] = [*p, self.z]

    def pose_mm(self) -> np.ndarray:
        d = self.d
        return np.array([d.qpos[self.qx], d.qpos[self.qy], d.qpos[self.qyaw]]) * np.array(
            [1e3, 1e3, 1.0])

    def sense(self) -> tuple[np.ndarray | None, float]:
        """The contacts of the current state (the probe was just placed)."""
        self.mj.mj_forward(self.m, self.d)
        return sense(self.m, self.d, self.g_probe, self.g_prism)

    def settle(self, probe: np.ndarray) -> tuple[np.ndarray, float, np.ndarray]:
        """The prism settled on its feet with the probe held: the feet, the support's c and
        its centre of pressure (mm, object frame)."""
        for _ in range(300):
            self.place_probe(probe, np.zeros(2))
            self.mj.mj_step(self.m, self.d)
        fpos, fn = support_forces(self.m, self.d)
        rel = fpos - np.array([self.d.qpos[self.qx], self.d.qpos[self.qy]]) * 1000.0
        return fpos, float(fn @ np.hypot(*rel.T) / fn.sum()), fn @ rel / fn.sum()

    def drive(self, probe: np.ndarray, move: np.ndarray, vel: np.ndarray, j0: int, j1: int,
              sub: int) -> np.ndarray:
        """Engine steps j0..j1 of a control step of ``sub``: the mean force of the probe on
        the object over them, N."""
        f_step = np.zeros(2)
        for j in range(j0, j1):
            self.place_probe(probe + move * j / sub, vel)
            self.mj.mj_step(self.m, self.d)
            f_step += probe_force(self.m, self.d, self.g_probe, self.g_prism) / (j1 - j0)
        return f_step


def _row(k: int, pose: np.ndarray, contact_n: np.ndarray | None, gap_mm: float,
         p_mm: np.ndarray, r_mm: float) -> list[float]:
    """A log row: t, probe, the object's surface point (probe centre - (radius + gap) along
    the normal) and the normal, the true pose; NaN contact without contact."""
    if contact_n is None:
        return [k, *p_mm, np.nan, np.nan, np.nan, np.nan, *pose]
    return [k, *p_mm, *(p_mm - (r_mm + gap_mm) * contact_n), *contact_n, *pose]


def _log_and_info(rows: list[list[float]], all_rows: bool) -> tuple[ContactLog, np.ndarray]:
    """The rows as a ContactLog (only those in contact unless ``all_rows``) and which rows
    were kept."""
    arr = np.array(rows)
    log = ContactLog(t=arr[:, 0], probe=arr[:, 1:3], contact=arr[:, 3:5], normal=arr[:, 5:7],
                     true_pose=arr[:, 7:10], in_contact=np.isfinite(arr[:, 3]))
    keep = log.in_contact if not all_rows else np.ones(len(log), dtype=bool)
    return (log.in_contact_rows() if not all_rows else log), keep


def simulate(
    problem_path: Path,
    steps: int,
    eng: Engine = Engine(),
    step_mm: float | None = None,
    all_rows: bool = False,
    samples_per_step: int = 1,
) -> tuple[ContactLog, dict[str, float]]:
    """Run the engine for ``steps`` control steps of the problem's contour following.

    The log has a row per step in contact (t = step index); with ``all_rows`` every step is
    a row, those where the probe senses no contact without contact (``in_contact`` False;
    ``probe_force`` and ``gap_mm`` follow the rows either way). ``step_mm``: probe travel per
    step (default: the YAML's), the steep pushes' cadence scaled to keep their length in mm;
    ``samples_per_step``: rows logged per control step (a sensor faster than the controller;
    t = sample index), each with its own sensing of the contact."""
    pb = load_problem(problem_path)
    sim = pb.data.simulate
    assert sim is not None
    v, r_mm = pb.object.vertices(), pb.probe.radius
    run = _EngineRun(v, r_mm, pb.friction.mu_s, pb.friction.mu_c, eng)
    # start: probe just outside the lower-left bounding-box corner's nearest boundary point
    start = sim.start_point(v)
    u = start / np.hypot(*start)
    probe = (start + u * (r_mm + 0.5)) / 1000.0
    run.place_probe(probe, np.zeros(2))
    fpos, c_support, cop = run.settle(probe)

    n_last = u.copy()
    beta, pp = np.deg2rad(sim.push_angle_deg), sim.probe_pushes
    step = (step_mm or sim.step_mm) / 1000.0
    scale = sim.step_mm / (1000.0 * step)  # steep pushes every ``pp.every`` YAML steps
    pp_every, pp_steps = int(round(pp.every * scale)), int(round(pp.steps * scale))
    sub = max(1, int(round(step / (eng.speed_mm_s / 1000.0) / DT)))
    rows: list[list[float]] = []
    forces: list[np.ndarray] = []  # mean force of the probe on the object during each step, N
    gaps: list[float] = []  # probe-object distance at each logged step, mm (< 0: penetration)
    lost, sps = 0, samples_per_step
    if sps < 1 or sub % sps:
        raise ValueError(f"samples_per_step {sps}: must divide the {sub} engine steps a step")
    per = sub // sps  # engine steps per logged sample
    for k in range(steps):
        contact_n, gap_mm = run.sense()
        if contact_n is not None:
            n_last = contact_n
            tangent = np.array([-n_last[1], n_last[0]])  # CCW around the object
            steep = eng.steep_pushes and pp_every > 0 and k % pp_every < pp_steps
            b = np.deg2rad(pp.angle_deg) if steep else beta
            move = step * (np.cos(b) * tangent - np.sin(b) * n_last)
        else:
            lost += 1
            move = -step * n_last
        vel = move / (sub * DT)
        for i in range(sps):  # the samples of this control step
            if i:
                contact_n, gap_mm = run.sense()
            rows.append(_row(k * sps + i, run.pose_mm(), contact_n, gap_mm,
                             (probe + move * i / sps) * 1000.0, r_mm))
            gaps.append(gap_mm if contact_n is not None else np.nan)
            forces.append(run.drive(probe, move, vel, i * per, (i + 1) * per, sub))
        probe = probe + move
        run.place_probe(probe, np.zeros(2))
    log, keep = _log_and_info(rows, all_rows)
    ang = np.unwrap(np.arctan2(*(log.probe - log.true_pose[:, :2]).T[::-1]) - log.true_pose[:, 2])
    return log, {
        "rows": int(keep.sum()),
        "lost_steps": lost,
        "revolutions": float(abs(ang[-1] - ang[0]) / (2 * np.pi)),
        "rotation_rad": float(log.true_pose[-1, 2] - log.true_pose[0, 2]),
        "translation_mm": float(np.hypot(*(log.true_pose[-1, :2] - log.true_pose[0, :2]))),
        "feet": len(fpos),
        "c_support_mm": c_support,
        "c_uniform_mm": float(limit_surface_c(v)),
        "cop_offset_mm": float(np.hypot(*cop)),
        "probe_force": np.array(forces)[keep],
        "gap_mm": np.array(gaps)[keep],
    }


def log_problem_text(source: Path, name: str, log: str, data_comment: str) -> str:
    """The source problem's YAML text renamed ``name``, its data section ``log: <log>``
    (relative to problems/) with ``data_comment`` (comment lines) above it."""
    text = source.read_text()
    text = re.sub(r"(?ms)^data:\n.*?(?=^\S)", f"data:\n  log: {log}\n\n", text)
    text = re.sub(r"(?m)^name: .*$", f"name: {name}", text)
    return re.sub(r"(?m)^# Where the contact data comes from:.*\n#.*\n", data_comment, text)


def write_problem(name: str, source: Path, problems: Path | None = None) -> Path:
    """<problems>/physics_<name>.yaml (default problems/): the source problem with
    ``data: {log: physics/<name>.csv}``."""
    text = log_problem_text(
        source, f"physics_{name}", f"physics/{name}.csv",
        "# The contact data: a contact-log CSV relative to this file (the engine's; steps without\n"
        "# contact are absent, a gap in t).\n",
    )
    header = (
        f"# Contact log of {source.name}'s object from the MuJoCo engine "
        "(benchmarks/physics_logs.py),\n# not from tactile_nlp's model; true_* columns are "
        "the engine's centroid pose.\n"
    )
    out = (problems or ROOT / "problems") / f"physics_{name}.yaml"
    out.write_text(header + text)
    return out


CORNERS = {"lower-left": "ll", "lower-right": "lr", "upper-left": "ul", "upper-right": "ur"}


def variant_source(name: str, start: str | None, push_angle_deg: float | None,
                   problems: Path) -> tuple[str, Path]:
    """(log name, source YAML) of problems/<name>.yaml's object pushed from the bounding-box
    corner ``start`` and/or at ``push_angle_deg`` instead of the YAML's: more engine logs of
    one object with another contact sequence. The source goes to <problems>/sources/, the
    log is named <name>_<corner initials><angle> (e.g. square_ur15)."""
    text = (ROOT / "problems" / f"{name}.yaml").read_text()
    tag = name + "_"
    for key, value, label in (("start", start, CORNERS.get(start or "", "")),
                              ("push_angle_deg", push_angle_deg, f"{push_angle_deg or 0:g}")):
        if value is None:
            continue
        text, n = re.subn(rf"(?m)^(    {key}: )\S+", rf"\g<1>{value}", text)
        if n != 1:
            raise SystemExit(f"problems/{name}.yaml: no single data.simulate.{key} line")
        tag += label
    src = problems / "sources" / f"{tag}.yaml"
    src.parent.mkdir(parents=True, exist_ok=True)
    src.write_text(text)
    return tag, src


def add_variant_args(ap: argparse.ArgumentParser) -> None:
    """--start, --push-angle and --problems-dir of the engine logs' scripts."""
    ap.add_argument("--start", default=None, choices=sorted(CORNERS),
                    help="push from this bounding-box corner instead of the YAML's")
    ap.add_argument("--push-angle", type=float, default=None,
                    help="commanded push angle from the tangent, deg (default: the YAML's); "
                    "with --start, the log is named <shape>_<corner initials><angle>")
    ap.add_argument("--problems-dir", type=Path, default=ROOT / "problems",
                    help="where the YAMLs and the logs go (default: problems/)")


def source_of(name: str, a: argparse.Namespace) -> tuple[str, Path]:
    """(log name, source YAML) of a shape under the variant arguments (add_variant_args)."""
    if a.start is None and a.push_angle is None:
        return name, ROOT / "problems" / f"{name}.yaml"
    return variant_source(name, a.start, a.push_angle, a.problems_dir)


def main() -> None:
    """Generate the logs and YAMLs of the named shapes."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    ap.add_argument("shapes", nargs="*", default=["square", "triangle"])
    ap.add_argument("--steps", type=int, default=None, help="control steps (default: YAML's)")
    ap.add_argument("--yaml-only", action="store_true", help="rewrite the YAMLs only")
    add_variant_args(ap)
    a = ap.parse_args()
    if not a.yaml_only:
        require_mujoco("physics_logs.py")
    (a.problems_dir / "physics").mkdir(parents=True, exist_ok=True)
    for name in a.shapes:
        tag, src = source_of(name, a)
        if a.yaml_only:
            print(write_problem(tag, src, a.problems_dir))
            continue
        steps = a.steps or load_problem(src).data.simulate.steps
        t0 = time.perf_counter()
        log, info = simulate(src, steps)
        save_csv(log, a.problems_dir / "physics" / f"{tag}.csv")
        yml = write_problem(tag, src, a.problems_dir)
        info = {k: v for k, v in info.items() if not isinstance(v, np.ndarray)}
        print(f"{tag}: {time.perf_counter() - t0:.1f} s, {info} -> {yml}", flush=True)


if __name__ == "__main__":
    main()
