"""A synthetic MIT-style push file written with h5py, for the importer tests.

The push: an 80 x 60 mm rectangle whose outline file's frame is not at its centroid, pushed
straight through the middle of one side (a pure translation) by a probe of effective radius
``R_EFF`` (nominal 4.745 mm + ``OFFSET``). Phases, in probe samples: ``REST`` at rest 3 mm
clear of the side, ``APPROACH`` closing in, ``PUSH`` pushing (the object moves with the
probe), ``HOLD`` at rest in contact with no force. Known poses, probe path and force.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

NOMINAL = 4.745
OFFSET = 1.2  # effective minus nominal radius, mm
R_EFF = NOMINAL + OFFSET
CENTROID_MM = np.array([12.0, -5.0])  # the centroid in the outline file's frame
VERTICES_MM = np.array([[-30.0, -40.0], [30.0, -40.0], [30.0, 40.0], [-30.0, 40.0]])  # CCW
OUTLINE_MM = VERTICES_MM[::-1] + CENTROID_MM  # as the dataset stores it: clockwise
THETA = 0.3  # centroid-frame orientation, rad (Vicon yaw = THETA - pi/2)
START_XY = np.array([400.0, 100.0])  # centroid at the start, world, mm
REST, APPROACH, PUSH, HOLD = 20, 15, 100, 20
STEP_MM = 0.25  # probe travel per sample
CLEARANCE_MM = 3.0  # probe-to-side gap beyond the effective radius at rest
DT = 0.004  # s
FORCE_N = 3.0
FORCE_ANGLE_DEG = 10.0  # force direction turned from the outline normal
SIDE_OBJ = np.array([-1.0, 0.0])  # outward normal of the pushed side (x = -30 about centroid)


def rot(th: float) -> np.ndarray:
    return np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])


@dataclass
class SyntheticPush:
    """Paths and the ground truth of one synthetic push."""

    h5: Path
    shape: Path
    poses: np.ndarray  # (R, 3) centroid-frame poses at the probe samples, mm, rad
    probe: np.ndarray  # (R, 2) probe centre, mm
    normal: np.ndarray  # (2,) outward normal of the pushed side, world
    phase: np.ndarray  # (R,) 0 rest, 1 approach, 2 push, 3 hold


def build_push(folder: Path, *, frozen: bool = False, datasets: dict | None = None,
               name: str = "motion_surface=abs_shape=sq_a=0_v=60_i=0.000_s=0.500_t=0.000.h5"
               ) -> SyntheticPush:
    """Write ``folder/h5/<name>`` and ``folder/shapes/sq_ext.npy``; ``datasets`` replaces or
    (value None) removes datasets before writing. Skips the test without h5py."""
    h5py = pytest.importorskip("h5py", reason="writing the synthetic push needs h5py ([mit])")
    n = REST + APPROACH + PUSH + HOLD
    phase = np.repeat([0, 1, 2, 3], [REST, APPROACH, PUSH, HOLD])
    n_world = rot(THETA) @ SIDE_OBJ
    push_dir = -n_world
    travel = np.zeros(n)  # object travel along push_dir
    travel[REST + APPROACH :] = STEP_MM * np.minimum(np.arange(PUSH + HOLD), PUSH)
    approach = np.zeros(n)  # probe's clearance beyond the effective radius
    approach[:REST] = CLEARANCE_MM
    approach[REST : REST + APPROACH] = CLEARANCE_MM * (1 - np.arange(1, APPROACH + 1) / APPROACH)
    centre = START_XY[None, :] + travel[:, None] * push_dir[None, :]
    poses = np.column_stack([centre, np.full(n, THETA)])
    side_mid = centre + (rot(THETA) @ np.array([-30.0, 0.0]))[None, :]
    probe = side_mid + (R_EFF + approach)[:, None] * n_world[None, :]
    t = 1462326000.0 + DT * np.arange(n)
    # Vicon pose of the outline file's frame: world = R(yaw + pi/2) V + (x, y), V = p + c
    vicon_xy = centre - (rot(THETA) @ CENTROID_MM)[None, :]
    obj_t = np.r_[t[0] - DT, t, t[-1] + DT]
    obj_xy = np.vstack([vicon_xy[:1], vicon_xy, vicon_xy[-1:]])
    obj = np.column_stack([obj_t, obj_xy / 1000.0, np.full(n + 2, THETA - math.pi / 2)])
    obj[[5, 6]] = obj[[6, 5]]  # two rows out of time order, as in the real files
    tip = np.column_stack([t, probe / 1000.0, np.zeros(n)])
    f_dir = rot(math.radians(FORCE_ANGLE_DEG)) @ n_world
    mag = np.where(phase == 2, FORCE_N, 0.02 + 0.01 * np.sin(np.arange(n)))
    force = np.column_stack([t, mag[:, None] * f_dir[None, :], 1e-4 * np.cos(np.arange(n))])
    if frozen:
        force[:, 1:] = force[0, 1:]
    streams = {"tip_pose": tip, "object_pose": obj, "ft_wrench": force}
    for k, v in (datasets or {}).items():
        if v is None:
            streams.pop(k)
        else:
            streams[k] = v
    (folder / "h5").mkdir(parents=True, exist_ok=True)
    (folder / "shapes").mkdir(parents=True, exist_ok=True)
    h5 = folder / "h5" / name
    with h5py.File(h5, "w") as f:
        for k, v in streams.items():
            f.create_dataset(k, data=v)
    shape = folder / "shapes" / "sq_ext.npy"
    np.save(shape, OUTLINE_MM / 1000.0)
    return SyntheticPush(h5, shape, poses, probe, n_world, phase)


def shared_dir() -> Path:
    """TACTILE_SHARED, else <repo>/../shared, else /work/shared."""
    env = os.environ.get("TACTILE_SHARED")
    if env:
        return Path(env)
    beside = Path(__file__).resolve().parents[1].parent / "shared"
    return beside if beside.is_dir() else Path("/work/shared")
