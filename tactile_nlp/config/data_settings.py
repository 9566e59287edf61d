"""Settings of the data source (YAML section ``data``): a log, or a simulation with its
noise, outliers, steep pushes and gaps."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from tactile_nlp.config.limits import (
    MAX_ANGLE_RAD,
    MAX_COORD_MM,
    MAX_LOGS,
    MAX_POSITION_MM,
    MAX_SEED,
    MAX_STEPS,
    Corner,
)
from tactile_nlp.config.schema import Exclusive, KeyPath, rules, setting
from tactile_nlp.config.world_settings import _check_pose, _check_start

# --------------------------------------------------------------------------------------------
# data
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class NoiseSpec:
    """Simulated measurement / motion noise (standard deviations; all zero: noise-free)."""

    contact_mm: float = setting(
        0.0, doc="additive Gaussian noise on contact points", unit="mm", ge=0, le=100
    )
    normal_deg: float = setting(
        0.0, doc="Gaussian rotation of the normals", unit="deg", ge=0, le=180
    )
    motion_pct: float = setting(
        0.0, doc="multiplicative noise on each true motion step", unit="%", ge=0, le=100
    )
    probe_mm: float = setting(
        0.0, doc="additive Gaussian noise on probe positions", unit="mm", ge=0, le=100
    )


@dataclass(frozen=True)
class OutlierSpec:
    """Gross outliers: this fraction of contact points moved by magnitude_mm, random direction."""

    fraction: float = setting(0.0, doc="fraction of rows corrupted", ge=0, lt=1)
    magnitude_mm: float = setting(
        20.0, doc="size of the corruption", unit="mm", gt=0, le=MAX_COORD_MM
    )


@dataclass(frozen=True)
class ProbePushSpec:
    """Periodic steep pushes: they fall inside the motion cone, so the contact sticks."""

    every: int = setting(
        40, doc="period of the steep pushes (0: never)", unit="steps", ge=0, le=MAX_STEPS
    )
    steps: int = setting(4, doc="steps of each period pushed steeply", ge=0, le=MAX_STEPS)
    angle_deg: float = setting(
        80.0, doc="their angle from the contact tangent", unit="deg", ge=0, lt=90
    )


def _gaps_within_steps(values: dict[str, Any], at: KeyPath) -> None:
    steps = values["steps"]
    for i, (a, b) in enumerate(values["gaps"]):
        if not 0 <= a < b <= steps:
            raise (at / "gaps" / f"[{i}]").expected(
                f"[start_step, end_step] integers with 0 <= start < end <= steps ({steps})",
                [a, b],
            )


@rules(_gaps_within_steps)
@dataclass(frozen=True)
class SimulateSpec:
    """Simulate a push to generate the contact log."""

    steps: int = setting(10000, doc="number of simulation steps", ge=2, le=MAX_STEPS)
    step_mm: float = setting(0.2, doc="probe travel per step", unit="mm", gt=0, le=10)
    push_angle_deg: float = setting(
        10.0, doc="commanded motion angle from the contact tangent", unit="deg", ge=0, lt=90
    )
    start: Corner | tuple[float, float] = setting(
        "lower-left",
        doc="the probe starts in contact nearest this bounding-box corner or object-frame point",
        shape=f"[x, y] (mm, |x|, |y| <= {MAX_COORD_MM:g})",
        check=_check_start,
    )
    initial_pose: tuple[float, float, float] = setting(
        (0.0, 0.0, 0.0),
        doc="true pose at t = 0",
        shape=f"[x mm, y mm, theta rad] (|x|, |y| <= {MAX_POSITION_MM:g}, |theta| <= "
        f"{MAX_ANGLE_RAD:g})",
        check=_check_pose,
    )
    noise: NoiseSpec = setting(default_factory=NoiseSpec, doc="measurement / motion noise")
    seed: int = setting(0, doc="random seed of the simulation noise", ge=0, le=MAX_SEED)
    gaps: tuple[tuple[int, int], ...] = setting(
        (),
        doc="[start_step, end_step) ranges without contact (the probe glides, nothing moves)",
        shape="[start_step, end_step]",
        expect="a list of [start_step, end_step] pairs",
    )
    outliers: OutlierSpec = setting(default_factory=OutlierSpec, doc="injected outliers")
    probe_pushes: ProbePushSpec = setting(
        default_factory=ProbePushSpec, doc="periodic steep, sticking pushes"
    )

    def start_point(self, vertices: np.ndarray) -> np.ndarray:
        """The start point (2,) in the object frame: a bounding-box corner of ``vertices``."""
        if not isinstance(self.start, str):
            return np.array(self.start, dtype=float)
        v = np.asarray(vertices, dtype=float)
        x = v[:, 0].min() if self.start.endswith("left") else v[:, 0].max()
        y = v[:, 1].min() if self.start.startswith("lower") else v[:, 1].max()
        return np.array([x, y])


def _one_log_source(values: dict[str, Any], at: KeyPath) -> None:
    """``log`` (one log) and ``logs`` (several logs of one object) exclude each other; a
    list of logs names each log once."""
    logs = values["logs"]
    if logs is None:
        return
    if values["log"] is not None:
        raise at.problem("give exactly one of 'log' (one log) / 'logs' (several logs of one "
                         "object, one shape), not both")
    seen: dict[str, int] = {}
    for i, name in enumerate(logs):
        if name in seen:
            raise (at / "logs" / f"[{i}]").problem(
                f"{name!r} is listed twice (also as [{seen[name]}]): each log once")
        seen[name] = i


def _check_logs(value: Any, at: KeyPath) -> Any:
    """At most MAX_LOGS logs: each is a file to read and an NLP block to build."""
    if value is not None and len(value) > MAX_LOGS:
        raise at.problem(f"{len(value)} logs: at most {MAX_LOGS}")
    return value


FirstPoses = Literal["recorded", "unknown"]
LogPhysics = Literal["own", "shared"]
LogOffsetMean = Literal["held", "prior"]


def _no_own_free_offsets(problem: Any) -> bool:
    """legacy_when of data.log_offset_mean: held changes nothing unless several logs each
    estimate their own probe offset."""
    return (problem.data.logs is None or problem.data.log_physics == "shared"
            or problem.estimation.physics.probe_offset != "free")


@rules(Exclusive(("simulate", "logs")), Exclusive(("simulate", "log")), _one_log_source)
@dataclass(frozen=True)
class DataSpec:
    """Where contact data comes from: exactly one of ``simulate`` / ``log`` / ``logs``."""

    simulate: SimulateSpec | None = setting(
        default_factory=SimulateSpec, doc="simulate a push (the default)"
    )
    log: str | None = setting(
        None,
        doc="contact-log CSV, relative to the problem file",
        expect="a path (string) to a contact-log CSV",
    )
    logs: tuple[str, ...] | None = setting(
        None,
        doc="several contact-log CSVs of one object (relative to the problem file): one shape "
        "shared, each log its own poses (estimation.mode PS)",
        min_items=2,
        check=_check_logs,
        expect=f"a list of 2 to {MAX_LOGS} paths (strings) to contact-log CSVs",
    )
    first_poses: FirstPoses = setting(
        "recorded",
        doc="with logs: each log's first pose; recorded: its first true_x, true_y, true_theta "
        "row (as vision at the start gives it; held), unknown: estimated (the shape alone "
        "places the logs)",
    )
    log_physics: LogPhysics = setting(
        "own",
        doc="with logs, an estimated c, mu_c or probe offset: own (each log its own) | shared "
        "(one value for all logs: one surface, one probe); a calibrated profile "
        "(estimation.physics.profile) makes them known instead",
    )
    log_offset_mean: LogOffsetMean = setting(
        "held",
        doc="with logs, each log its own estimated probe offset (estimation.physics."
        "probe_offset free, log_physics own): held: the logs' offsets average to "
        "estimation.physics.probe_offset_mm (an offset common to every log moves the "
        "contacts as a dilated outline does, which the data do not tell apart: the believed "
        "radius or a profile decides it, each log's deviation from it is estimated; so held "
        "imposes the believed radius on the pushes' mean, and a wrong belief dilates or "
        "shrinks the outline by its error) | prior: "
        "each offset has its prior only (the common part then follows the data and the size "
        "prior)",
        legacy="prior", legacy_when=_no_own_free_offsets,
    )


def simulated_rows(sim: SimulateSpec) -> int:
    """Rows of the log ``sim`` makes: its steps less those inside gaps (the last is kept)."""
    inside = np.zeros(sim.steps, dtype=bool)
    for a, b in sim.gaps:
        inside[a:b] = True
    inside[-1] = False
    return int(sim.steps - inside.sum())

