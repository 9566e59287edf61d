"""Contact logs from a real physics engine (MuJoCo), not from our pushing model.

An independent check of the estimator: a prism (the problem's polygon, extruded 20 mm) rests
on a frictional floor on a grid of small spherical feet (rigid base, no tilt: an approximately
uniform pressure distribution, as the estimator assumes). A kinematic (mocap) cylinder of the
problem's probe radius follows the contour counter-clockwise with a simple controller on the
measured contact normal: move ``step_mm`` along the tangent turned ``push_angle_deg`` into the
object; without contact, move straight back along the last normal. MuJoCo resolves friction
(elliptic cones, probe-object and floor mu = problem values) and dynamics at a low probe speed
(quasi-static), so the motion comes from the engine, not from tactile_nlp.mechanics.

Each control step logs probe centre, contact = probe - r * normal (normal from the engine's
contact frame, object -> probe) and the true centroid pose; steps without contact are not logged
(a gap in t). Output: problems/physics/<name>.csv and problems/physics_<name>.yaml (data.log).

Usage: ``python benchmarks/physics_logs.py [square triangle ...] [--steps N]``.
Needs the optional extra: ``pip install -e .[physics]``. Units: mm and rad in the log
(the engine runs in SI).
"""

from __future__ import annotations

import argparse
import re
import time
from pathlib import Path

import numpy as np

from tactile_nlp.contact_log import ContactLog, save_csv
from tactile_nlp.problem import load_problem

ROOT = Path(__file__).resolve().parents[1]
HEIGHT = 0.02  # prism height, m
MASS = 0.2  # object mass, kg
FOOT_R = 0.002  # radius of the support feet, m
FOOT_PITCH = 0.015  # spacing of the support-feet grid, m
SPEED = 0.01  # probe speed, m/s (quasi-static: mu g / speed >> 1 / step time)
DT = 0.002  # engine time step, s


def _inside(pts: np.ndarray, v: np.ndarray, margin: float) -> np.ndarray:
    """Points (n, 2) at least ``margin`` inside the convex CCW polygon ``v``."""
    ok = np.ones(len(pts), dtype=bool)
    for a, b in zip(v, np.roll(v, -1, axis=0)):
        e = b - a
        n = np.array([e[1], -e[0]]) / np.hypot(*e)  # outward normal of a CCW edge
        ok &= (pts - a) @ n <= -margin
    return ok


def model_xml(v_mm: np.ndarray, radius_mm: float, mu_s: float, mu_c: float) -> str:
    """MJCF of floor, prism on feet (slide x, y, z + hinge z) and the mocap probe."""
    v = v_mm / 1000.0
    verts = " ".join(f"{x:.6f} {y:.6f} {z:.6f}" for z in (0.0, HEIGHT) for x, y in v)
    lo, hi = v.min(axis=0), v.max(axis=0)
    gx, gy = np.meshgrid(np.arange(lo[0], hi[0], FOOT_PITCH), np.arange(lo[1], hi[1], FOOT_PITCH))
    grid = np.column_stack([gx.ravel(), gy.ravel()])
    grid = grid + (v.mean(axis=0) - grid.mean(axis=0))  # centre the grid
    feet = grid[_inside(grid, v, FOOT_R)]
    foot_mass = 0.2 * MASS / len(feet)
    feet_xml = "\n".join(
        f'<geom type="sphere" size="{FOOT_R}" pos="{x:.6f} {y:.6f} 0" mass="{foot_mass:.6g}" '
        f'contype="1" conaffinity="1" friction="{mu_s} 0 0"/>'
        for x, y in feet
    )
    r = radius_mm / 1000.0
    return f"""
<mujoco>
  <option timestep="{DT}" cone="elliptic" impratio="10" noslip_iterations="5" gravity="0 0 -9.81"/>
  <asset><mesh name="prism" vertex="{verts}"/></asset>
  <worldbody>
    <geom name="floor" type="plane" size="1 1 0.1" contype="1" conaffinity="1"
          friction="{mu_s} 0 0"/>
    <body name="object" pos="0 0 {FOOT_R}">
      <joint name="x" type="slide" axis="1 0 0" damping="0.05"/>
      <joint name="y" type="slide" axis="0 1 0" damping="0.05"/>
      <joint name="z" type="slide" axis="0 0 1"/>
      <joint name="yaw" type="hinge" axis="0 0 1" damping="0.0005"/>
      <geom name="prism" type="mesh" mesh="prism" mass="{0.8 * MASS}" contype="2"
            conaffinity="2" friction="{mu_c} 0 0"/>
      {feet_xml}
    </body>
    <body name="probe" mocap="true" pos="0 0 {FOOT_R + HEIGHT / 2}">
      <geom name="probe" type="cylinder" size="{r} {HEIGHT}" contype="2" conaffinity="2"
            friction="{mu_c} 0 0"/>
    </body>
  </worldbody>
</mujoco>
"""


def simulate(problem_path: Path, steps: int) -> tuple[ContactLog, dict[str, float]]:
    """Run the engine for ``steps`` control steps of the problem's contour following."""
    import mujoco

    pb = load_problem(problem_path)
    sim = pb.data.simulate
    assert sim is not None
    v = pb.object.vertices()
    r_mm = pb.probe.radius
    m = mujoco.MjModel.from_xml_string(model_xml(v, r_mm, pb.friction.mu_s, pb.friction.mu_c))
    d = mujoco.MjData(m)
    g_probe = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "probe")
    g_prism = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "prism")
    qx, qy, qyaw = (
        m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j)] for j in ("x", "y", "yaw")
    )
    for _ in range(300):  # settle on the feet
        mujoco.mj_step(m, d)

    # start: probe just outside the lower-left bounding-box corner's nearest boundary point
    start = sim.start_point(v)
    u = start / np.hypot(*start)
    probe = (start + u * (r_mm + 0.5)) / 1000.0
    n_last = u.copy()
    z = FOOT_R + HEIGHT / 2
    beta = np.deg2rad(sim.push_angle_deg)
    step = sim.step_mm / 1000.0
    sub = max(1, int(round(step / SPEED / DT)))
    rows: list[list[float]] = []
    lost = 0
    for k in range(steps):
        contact_n = None
        for i in range(d.ncon):
            c = d.contact[i]
            if {c.geom1, c.geom2} == {g_probe, g_prism}:
                n = np.array(c.frame[:2])
                if np.hypot(*n) < 0.5:  # not a side contact
                    continue
                n = n / np.hypot(*n)
                contact_n = n if c.geom1 == g_prism else -n  # object -> probe
                break
        pose = np.array([d.qpos[qx], d.qpos[qy], d.qpos[qyaw]]) * np.array([1e3, 1e3, 1.0])
        p_mm = probe * 1000.0
        if contact_n is not None:
            rows.append([k, *p_mm, *(p_mm - r_mm * contact_n), *contact_n, *pose])
            n_last = contact_n
            tangent = np.array([-n_last[1], n_last[0]])  # CCW around the object
            move = step * (np.cos(beta) * tangent - np.sin(beta) * n_last)
        else:
            lost += 1
            move = -step * n_last
        for j in range(sub):
            d.mocap_pos[0] = [*(probe + move * (j + 1) / sub), z]
            mujoco.mj_step(m, d)
        probe = probe + move
    arr = np.array(rows)
    log = ContactLog(
        t=arr[:, 0],
        probe=arr[:, 1:3],
        contact=arr[:, 3:5],
        normal=arr[:, 5:7],
        true_pose=arr[:, 7:10],
    )
    ang = np.unwrap(np.arctan2(*(log.probe - log.true_pose[:, :2]).T[::-1]) - log.true_pose[:, 2])
    info = {
        "rows": len(log),
        "lost_steps": lost,
        "revolutions": float(abs(ang[-1] - ang[0]) / (2 * np.pi)),
        "rotation_rad": float(log.true_pose[-1, 2] - log.true_pose[0, 2]),
        "translation_mm": float(np.hypot(*(log.true_pose[-1, :2] - log.true_pose[0, :2]))),
    }
    return log, info


def write_problem(name: str, source: Path) -> Path:
    """problems/physics_<name>.yaml: the source problem with ``data: {log: ...}``."""
    text = source.read_text()
    text = re.sub(r"(?ms)^data:\n.*?(?=^\S)", f"data:\n  log: physics/{name}.csv\n\n", text)
    text = re.sub(r"(?m)^name: .*$", f"name: physics_{name}", text)
    text = re.sub(
        r"(?m)^# Where the contact data comes from:.*\n#.*\n",
        "# The contact data: a contact-log CSV relative to this file (the engine's; steps without\n"
        "# contact are absent, a gap in t).\n",
        text,
    )
    header = (
        f"# Contact log of {source.name}'s object from the MuJoCo engine "
        "(benchmarks/physics_logs.py),\n# not from tactile_nlp's model; true_* columns are "
        "the engine's centroid pose.\n"
    )
    out = ROOT / "problems" / f"physics_{name}.yaml"
    out.write_text(header + text)
    return out


def main() -> None:
    """Generate the logs and YAMLs of the named shapes."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("shapes", nargs="*", default=["square", "triangle"])
    ap.add_argument("--steps", type=int, default=None, help="control steps (default: YAML's)")
    ap.add_argument("--yaml-only", action="store_true", help="rewrite the YAMLs only")
    a = ap.parse_args()
    (ROOT / "problems" / "physics").mkdir(parents=True, exist_ok=True)
    for name in a.shapes:
        src = ROOT / "problems" / f"{name}.yaml"
        if a.yaml_only:
            print(write_problem(name, src))
            continue
        steps = a.steps or load_problem(src).data.simulate.steps
        t0 = time.perf_counter()
        log, info = simulate(src, steps)
        save_csv(log, ROOT / "problems" / "physics" / f"{name}.csv")
        yml = write_problem(name, src)
        print(f"{name}: {time.perf_counter() - t0:.1f} s, {info} -> {yml.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
