"""One push of the MIT pushing dataset (Yu, Bauza, Fazeli, Rodriguez, IROS 2016) -> contact log.

A push file (h5) holds three datasets, each ``(n, 4)`` float64 with column 0 a Unix time in s,
about 250 Hz, the streams not synchronised: ``tip_pose`` [t, x m, y m, yaw] (the probe
centre, world frame), ``object_pose`` [t, x m, y m, yaw rad] (the block's Vicon frame) and
``ft_wrench`` [t, fx N, fy N, tz N m] (the probe force, world frame). The outline
(``shapes/<shape>_ext.npy``) is in metres in the block's own frame.

The import, one function a step:

1. :func:`read_push`: the three streams, validated (a malformed file names the file, the
   dataset and what was expected); each stream's rows sorted by time, repeated stamps dropped.
2. :func:`resample`: object pose (yaw unwrapped) and force interpolated linearly onto the probe
   stream's samples; probe samples outside the other streams' span are dropped (no
   extrapolation); m -> mm.
3. Frames (:func:`centroid_poses`). Measured on the 67 pushes: world = R(yaw + delta) V + (x, y)
   for outline points V, with ``delta = OUTLINE_YAW_OFFSET`` (a quarter turn): with delta = 0
   the probe centre sits tens of mm off (or inside) the butterfly and wide-ellipse outlines
   and 2.5 mm inside the hexagon while it pushes them; with a quarter turn within
   -1.5..+1.7 mm of its radius on every push (benchmarks/real_physics.py, *Frames*). The
   shapes are symmetric under a half turn, so the sign of delta is not identifiable. The
   pose written to the log is that of the outline's area-centroid frame, p = V - c:
   ``theta = yaw + delta``, ``(x, y) + R(theta) c``.
4. Contacts, truth-free (``contacts: force``, the default;
   :mod:`tactile_nlp.data.force_contacts`): contact from the force magnitude and the
   probe's motion, the normal from the force through a friction-cone model, the contact
   point ``probe - r n`` with the nominal radius plus a calibrated offset. The Vicon pose
   gives the ``true_*`` columns and the first pose only. A frozen force stream is refused.
5. The study setting that uses the truth (``contacts: vicon``): the closest outline point to
   the probe centre at the Vicon pose (:func:`contact_geometry`), the outward normal there
   or the force direction (:func:`force_normals`), contact detected by that distance
   (:func:`detect_contact`, settings :class:`ContactDetection`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

import numpy as np

from tactile_nlp.data.contact_log import ContactLog
from tactile_nlp.data.force_contacts import (  # noqa: F401 (NOMINAL_MU_C: public here too)
    NOMINAL_MU_C,
    fill_holes,
)
from tactile_nlp.data.outline import load_npy_outline, simplify_outline
from tactile_nlp.model.geometry import (
    closest_boundary_point,
    points_in_polygon,
    polygon_centroid,
    to_object,
    to_world,
)

DATASETS = ("tip_pose", "object_pose", "ft_wrench")
COLUMNS = {
    "tip_pose": ("t s", "x m", "y m", "yaw rad"),
    "object_pose": ("t s", "x m", "y m", "yaw rad"),
    "ft_wrench": ("t s", "fx N", "fy N", "tz N m"),
}
NOMINAL_PROBE_RADIUS_MM = 4.745  # the dataset's probe database
OUTLINE_YAW_OFFSET = math.pi / 2  # outline frame = Vicon frame turned by this (see docstring)
# the truth-free import refuses an outline whose gap to the probe centre at the first pose
# in contact (beyond the effective radius) passes this, mm: on the 57 pushes with a live
# force the push's own outline gives -0.46..+1.46 mm, another shape's outline in its place
# passes 5 mm in 78 % of 570 swaps (results/outline_first_pose_gap.md)
FIRST_POSE_GAP_LIMIT_MM = 5.0

TimeBase = Literal["samples", "seconds"]
NormalSource = Literal["outline", "force", "force_torque"]
ContactSource = Literal["force", "vicon"]


class MitPushError(ValueError):
    """A push file that cannot be imported; the message names the file, dataset and problem."""


class MissingExtraError(RuntimeError):
    """An optional dependency is not installed; the message names the pip extra."""


@dataclass
class RawPush:
    """The three streams of a push file as read: (n, 4) arrays, rows sorted by time, SI units."""

    path: Path
    tip_pose: np.ndarray
    object_pose: np.ndarray
    ft_wrench: np.ndarray
    notes: list[str] = field(default_factory=list)  # what was repaired (sorted, duplicates)


def _h5py() -> Any:
    try:
        import h5py
    except ImportError as exc:
        raise MissingExtraError(
            "reading MIT pushing h5 files needs h5py, an optional extra: "
            'pip install -e ".[mit]" in the repository (or pip install h5py)'
        ) from exc
    return h5py


def _check_stream(path: Path, name: str, a: Any) -> tuple[np.ndarray, str | None]:
    """The stream as float (n, 4), rows sorted by time, repeated stamps dropped; a note if so."""
    try:
        arr = np.asarray(a, dtype=float)
    except (TypeError, ValueError) as exc:
        raise MitPushError(f"{path}: dataset '{name}': expected float numbers: {exc}") from None
    if arr.ndim != 2 or arr.shape[1] != 4 or arr.shape[0] < 2:
        raise MitPushError(
            f"{path}: dataset '{name}': expected shape (n, 4) with n >= 2 rows "
            f"[{', '.join(COLUMNS[name])}], got {arr.shape}"
        )
    bad = np.argwhere(~np.isfinite(arr))
    if bad.size:
        i, j = int(bad[0, 0]), int(bad[0, 1])
        raise MitPushError(
            f"{path}: dataset '{name}': row {i} of {len(arr)} (from 0), column {j} "
            f"({COLUMNS[name][j]}): non-finite value {float(arr[i, j])!r}"
        )
    order = np.argsort(arr[:, 0], kind="stable")
    unsorted = int(np.sum(order != np.arange(len(arr))))
    arr = arr[order]
    keep = np.r_[True, np.diff(arr[:, 0]) > 0]
    repeated = int(np.sum(~keep))
    arr = arr[keep]
    if len(arr) < 2:
        raise MitPushError(f"{path}: dataset '{name}': fewer than 2 distinct time stamps")
    note = None
    if unsorted or repeated:
        note = (f"{name}: {unsorted} rows out of time order (sorted), "
                f"{repeated} repeated time stamps (dropped)")
    return arr, note


def read_push(path: str | Path) -> RawPush:
    """Read and validate a push file's three streams (needs h5py: the ``mit`` extra)."""
    h5py = _h5py()
    path = Path(path)
    if not path.is_file():
        raise MitPushError(f"{path}: no such file")
    try:
        h5 = h5py.File(path, "r")
    except OSError as exc:
        raise MitPushError(f"{path}: cannot open as an HDF5 file: {exc}") from None
    streams: dict[str, np.ndarray] = {}
    notes: list[str] = []
    with h5:
        for name in DATASETS:
            if name not in h5 or not isinstance(h5[name], h5py.Dataset):
                have = ", ".join(sorted(h5.keys())) or "none"
                raise MitPushError(
                    f"{path}: dataset '{name}' missing (the file has: {have}); expected "
                    f"{', '.join(DATASETS)}, each of shape (n, 4)"
                )
            streams[name], note = _check_stream(path, name, h5[name][()])
            if note:
                notes.append(note)
    return RawPush(path, streams["tip_pose"], streams["object_pose"], streams["ft_wrench"], notes)


@dataclass
class Streams:
    """A push on the probe stream's time base: mm, rad, N (world frame)."""

    t_s: np.ndarray  # (R,) seconds since the first probe sample kept
    sample: np.ndarray  # (R,) row index of each sample in the (sorted) tip_pose stream
    probe: np.ndarray  # (R, 2) probe centre, mm
    vicon_pose: np.ndarray  # (R, 3) the block's Vicon frame [x mm, y mm, yaw rad], yaw unwrapped
    force: np.ndarray  # (R, 2) probe force [fx, fy], N
    torque: np.ndarray | None = None  # (R,) torque about the sensor's z axis, N mm


def resample(raw: RawPush) -> Streams:
    """Object pose and force interpolated onto the probe samples inside all streams' span."""
    tip, obj, ft = raw.tip_pose, raw.object_pose, raw.ft_wrench
    t = tip[:, 0]
    lo = max(obj[0, 0], ft[0, 0])
    hi = min(obj[-1, 0], ft[-1, 0])
    rows = np.flatnonzero((t >= lo) & (t <= hi))
    if len(rows) < 2:
        raise MitPushError(
            f"{raw.path}: the probe stream overlaps the object_pose and ft_wrench streams in "
            f"{len(rows)} samples; expected at least 2 (are the time stamps of one clock?)"
        )
    tk = t[rows]
    yaw = np.unwrap(obj[:, 3])
    pose = np.column_stack([
        1000.0 * np.interp(tk, obj[:, 0], obj[:, 1]),
        1000.0 * np.interp(tk, obj[:, 0], obj[:, 2]),
        np.interp(tk, obj[:, 0], yaw),
    ])
    force = np.column_stack([np.interp(tk, ft[:, 0], ft[:, 1]), np.interp(tk, ft[:, 0], ft[:, 2])])
    torque = 1000.0 * np.interp(tk, ft[:, 0], ft[:, 3])
    return Streams(tk - tk[0], rows, 1000.0 * tip[rows, 1:3], pose, force, torque)


def shift_probe(streams: Streams, shift_mm: tuple[float, float]) -> Streams:
    """The streams with ``shift_mm`` added to every probe sample.

    The probe's positions come from the robot's kinematics, the first pose (and, in a
    study, the reference poses) from a tracker or vision: two frames that a rig's
    extrinsic calibration aligns. On the MIT pushes the probe centre sits about 1 mm off
    along the world x axis against the Vicon (the probe's distance to the outline at the
    Vicon pose runs with the push direction: results/real_contact.md). One constant for a
    rig, so it comes from a profile (``tactile-nlp calibrate``), never from the push's own
    poses."""
    s = np.asarray(shift_mm, dtype=float)
    if not np.any(s):
        return streams
    return replace(streams, probe=streams.probe + s[None, :])


def force_frozen_fraction(ft_wrench: np.ndarray) -> float:
    """Fraction of force samples identical (fx, fy, tz) to their predecessor.

    A live force-torque sensor never repeats all three channels bit for bit (0 % on the
    dataset's live streams); the ``rect1`` streams hold a constant for 98-99 % of samples.
    """
    same = np.all(np.diff(ft_wrench[:, 1:], axis=0) == 0, axis=1)
    return float(np.mean(same)) if len(same) else 0.0


# --------------------------------------------------------------------------------------------
# Frames and contact geometry
# --------------------------------------------------------------------------------------------


def centroid_frame(outline_mm: np.ndarray, simplify_mm: float) -> tuple[np.ndarray, np.ndarray]:
    """The outline (outline frame, CCW, mm) simplified and moved to its area centroid.

    Returns (vertices about the centroid, centroid c in the outline frame). The centroid is
    that of the simplified polygon, the one written to the problem file, so the poses and
    contacts agree exactly with ``ObjectSpec.vertices()``.
    """
    v = simplify_outline(outline_mm, simplify_mm)
    c = np.array(polygon_centroid(v), dtype=float)
    return np.round(v - c, 6), c  # 1e-6 mm: short numbers in the problem file


def centroid_poses(vicon_pose: np.ndarray, centroid: np.ndarray, yaw_offset: float) -> np.ndarray:
    """Poses (R, 3) of the centroid frame from the Vicon poses (R, 3).

    world = R(yaw + yaw_offset) (p + c) + (x, y) = R(theta) p + [(x, y) + R(theta) c].
    """
    theta = vicon_pose[:, 2] + yaw_offset
    ct, st = np.cos(theta), np.sin(theta)
    x = vicon_pose[:, 0] + ct * centroid[0] - st * centroid[1]
    y = vicon_pose[:, 1] + st * centroid[0] + ct * centroid[1]
    return np.column_stack([x, y, theta])


def contact_geometry(
    probe: np.ndarray, vertices: np.ndarray, poses: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per row: closest outline point (world), outward normal there (object -> probe, world),
    probe-centre-to-outline distance (mm) and whether the probe centre is inside the outline.

    Works in each row's object frame with :func:`~tactile_nlp.model.geometry.closest_boundary_point`
    (whose normal is the direction from the closest point to the probe centre: the edge
    normal on an edge, as a round probe sees a vertex at a vertex).
    """
    n = len(probe)
    contact, normal, dist = np.zeros((n, 2)), np.zeros((n, 2)), np.zeros(n)
    inside = np.zeros(n, dtype=bool)
    for k in range(n):
        p_obj = to_object(probe[k : k + 1], poses[k])[0]
        q, nrm, d = closest_boundary_point(p_obj, vertices)
        contact[k] = to_world(q[None, :], poses[k])[0]
        c, s = math.cos(poses[k, 2]), math.sin(poses[k, 2])
        normal[k] = (c * nrm[0] - s * nrm[1], s * nrm[0] + c * nrm[1])
        dist[k] = d
        inside[k] = bool(points_in_polygon(p_obj, vertices)[0])
    return contact, normal, dist, inside


def force_normals(
    force: np.ndarray, frozen_fraction: float, limit: float, source: str
) -> np.ndarray:
    """Unit normals (R, 2) from the force direction: the force the probe measures points from
    the object into the probe (checked on the dataset: it is within 10-15 deg of the outline
    normal on sliding pushes). Refuses a frozen stream and rows without force."""
    if frozen_fraction > limit:
        raise MitPushError(
            f"{source}: ft_wrench: the force stream is frozen ({100 * frozen_fraction:.0f} % of "
            f"samples repeat their predecessor, limit {100 * limit:.0f} %): normals cannot come "
            "from the force here; use the outline normals"
        )
    mag = np.hypot(force[:, 0], force[:, 1])
    if np.any(mag <= 0):
        raise MitPushError(f"{source}: ft_wrench: zero force at a contact row: no direction")
    return force / mag[:, None]


# --------------------------------------------------------------------------------------------
# Contact detection
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ContactDetection:
    """How contact is detected; a row is in contact when all of these hold:

    - the probe centre is outside the outline at the Vicon pose, at a distance within
      ``tolerance_mm`` of the effective radius ``probe_radius_mm + offset``;
    - where the force stream is live (not frozen), |F| >= ``force_threshold_n``; a run of at
      most ``fill_rows`` rows between contact rows that fails only this force test is filled
      (the force flickers below the threshold for a sample while the probe keeps pushing).

    ``offset`` (effective minus nominal radius) is ``probe_offset_mm`` or, when None, the
    median distance-minus-radius over the rows where the object moves (an outline point moves
    more than ``moving_mm`` over +-``moving_window`` samples) and the live force is above the
    threshold (see :func:`_estimate_offset`). When most of those rows lie beyond
    +-``max_offset_mm`` the outline does not fit the Vicon pose (a wrong shape file or yaw
    offset): an error. A stream is frozen when more than ``frozen_limit`` of its samples
    repeat their predecessor exactly (the dataset's ``rect1`` streams: 98-99 %).
    """

    probe_radius_mm: float = NOMINAL_PROBE_RADIUS_MM  # nominal probe radius, mm
    probe_offset_mm: float | None = None  # effective - nominal radius, mm; None: per push
    tolerance_mm: float = 1.0  # half-width of the distance band around the effective radius
    force_threshold_n: float = 0.5  # minimum force magnitude of a contact (live streams), N
    moving_mm: float = 0.5  # outline displacement over the window that counts as moving, mm
    moving_window: int = 10  # half-width of that window, samples
    fill_rows: int = 3  # longest run of force-only dropouts inside contact that is filled
    max_offset_mm: float = 3.0  # |estimated offset| above this: outline does not fit, error
    frozen_limit: float = 0.5  # force stream frozen if more samples repeat their predecessor


@dataclass
class Detection:
    """The result of :func:`detect_contact`, kept per row for the log and the summary."""

    in_contact: np.ndarray  # (R,) bool
    gap_mm: np.ndarray  # (R,) probe-centre-to-outline distance minus the nominal radius
    offset_mm: float  # effective minus nominal radius used
    offset_estimated: bool  # True: the per-push estimate, False: given
    moving: np.ndarray  # (R,) bool, the object moves (offset estimate rows)
    force_live: bool  # False: the force stream is frozen and was not used


def outline_moving(
    poses: np.ndarray, vertices: np.ndarray, window: int, moving_mm: float
) -> np.ndarray:
    """Rows where some outline point moves more than ``moving_mm`` over +-``window`` rows
    (bounded by |d(x, y)| + |d theta| * max vertex radius)."""
    n = len(poses)
    a = np.clip(np.arange(n) - window, 0, n - 1)
    b = np.clip(np.arange(n) + window, 0, n - 1)
    reach = float(np.max(np.hypot(vertices[:, 0], vertices[:, 1])))
    d = np.hypot(*(poses[b, :2] - poses[a, :2]).T) + np.abs(poses[b, 2] - poses[a, 2]) * reach
    return d > moving_mm


def _estimate_offset(
    gap: np.ndarray,
    inside: np.ndarray,
    moving: np.ndarray,
    pushed: np.ndarray | None,
    s: ContactDetection,
    source: str,
) -> float:
    """Median gap over the rows where the object moves (and the live force pushes), most of
    which must lie within ``max_offset_mm + tolerance_mm`` of the nominal radius, or the
    outline does not fit. When the object never moves (a grazing push), the plausible rows
    where the force says contact (the force also sees the probe's own deceleration)."""
    plausible_gap = (np.abs(gap) <= s.max_offset_mm + s.tolerance_mm) & ~inside
    rows = moving & (pushed if pushed is not None else True)
    if np.any(rows):
        plausible = rows & plausible_gap
        if plausible.sum() < 0.5 * rows.sum():
            raise MitPushError(
                f"{source}: while the object moves the probe centre sits a median "
                f"{np.median(gap[rows]):+.2f} mm beyond the nominal radius {s.probe_radius_mm} "
                f"mm (plausible: within +-{s.max_offset_mm} mm): the outline does not fit the "
                "Vicon pose (wrong shape file or outline yaw offset?)"
            )
    else:
        plausible = (pushed if pushed is not None else False) & plausible_gap
    if not np.any(plausible):
        raise MitPushError(
            f"{source}: cannot estimate the probe offset: the object never moves"
            + ("" if pushed is not None else " and the force stream is frozen")
            + " and the force shows no contact near the outline; give it (--probe-offset)"
        )
    return float(np.median(gap[plausible]))


def detect_contact(
    dist: np.ndarray,
    inside: np.ndarray,
    force: np.ndarray,
    force_live: bool,
    moving: np.ndarray,
    settings: ContactDetection,
    source: str,
) -> Detection:
    """Contact per row by distance band and force (see :class:`ContactDetection`)."""
    s = settings
    gap = dist - s.probe_radius_mm
    gap[inside] = -dist[inside] - s.probe_radius_mm  # inside: further than any contact
    pushed = np.hypot(force[:, 0], force[:, 1]) >= s.force_threshold_n if force_live else None
    if s.probe_offset_mm is None:
        offset = _estimate_offset(gap, inside, moving, pushed, s, source)
    else:
        offset = float(s.probe_offset_mm)
    touching = (np.abs(gap - offset) <= s.tolerance_mm) & ~inside
    in_contact = touching
    if pushed is not None:
        in_contact = fill_holes(touching & pushed, touching, s.fill_rows)
    return Detection(in_contact, gap, offset, s.probe_offset_mm is None, moving, force_live)


# --------------------------------------------------------------------------------------------
# The whole import
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ImportOptions:
    """Everything the import of one push can be told (defaults: the study's)."""

    detection: ContactDetection = field(default_factory=ContactDetection)
    outline_yaw_offset: float = OUTLINE_YAW_OFFSET  # rad, see the module docstring
    simplify_mm: float = 0.05  # outline simplification tolerance (Ramer-Douglas-Peucker), mm
    # contacts vicon: outline normals or the force direction; contacts force: the
    # friction-cone model unless force_torque (the friction angle from the sensor's torque)
    normals: NormalSource = "outline"
    time_base: TimeBase = "samples"  # log t: probe-stream sample index, or seconds
    # force: contacts from the probe and the force (truth-free, the default); vicon: the
    # closest outline point at the Vicon pose (a study setting that uses the truth)
    contacts: ContactSource = "force"
    force: Any = None  # ForceContactSettings of the force contacts (None: the defaults)
    # added to every probe sample, mm: the probe frame's offset from the pose reference's
    # world frame (a rig constant of a physics profile; see :func:`shift_probe`)
    probe_shift_mm: tuple[float, float] = (0.0, 0.0)


@dataclass
class ImportedPush:
    """One push, imported: every resampled row with its contact flag."""

    source: Path
    outline_source: Path
    shape: str | None
    push_params: dict[str, float]  # from the file name (v mm/s, i side, s position, t angle rad)
    vertices: np.ndarray  # (n, 2) outline about its area centroid, CCW, mm
    n_outline_raw: int  # vertices of the outline file (cleaned) before simplification
    outline_centroid: np.ndarray  # (2,) centroid in the outline file's frame, mm
    streams: Streams
    poses: np.ndarray  # (R, 3) centroid-frame poses
    contact: np.ndarray  # (R, 2) closest outline point, world, mm
    normal: np.ndarray  # (R, 2) unit normal object -> probe (outline or force)
    detection: Detection
    force_frozen_fraction: float
    options: ImportOptions
    notes: list[str] = field(default_factory=list)
    slip: np.ndarray | None = None  # (R,) force contacts: slip fraction (0 stick, +-1 slide)
    # normals force_torque: the torque's zero (N mm) and the rows without force it was tared
    # from (fewer than ForceContactSettings.torque_zero_rows: not tared, the zero is 0)
    torque_tare: tuple[float, int] | None = None

    @property
    def effective_radius_mm(self) -> float:
        return self.options.detection.probe_radius_mm + self.detection.offset_mm

    def log_t(self) -> np.ndarray:
        """The log's t column: the probe-stream sample index (a dropped row is then a real
        gap for the estimator's contact-loss test) or seconds since the first sample."""
        if self.options.time_base == "seconds":
            return self.streams.t_s
        return self.streams.sample.astype(float)

    def contact_log(self) -> ContactLog:
        """Every row as a ContactLog with the true (Vicon, centroid-frame) poses; rows
        without contact (``in_contact`` False) have NaN contact and normal, written as empty
        cells, so that the time line sees the probe where it does not touch."""
        return ContactLog(
            t=self.log_t(),
            probe=self.streams.probe,
            contact=self.contact,
            normal=self.normal,
            true_pose=self.poses,
            in_contact=self.detection.in_contact,
            force=self.streams.force if self.detection.force_live else None,
        )

    def summary(self) -> dict[str, Any]:
        """Rows, contact rows and segments, push length, object travel and rotation, offset."""
        c = self.detection.in_contact
        rows = np.flatnonzero(c)
        out: dict[str, Any] = {
            "rows": int(len(c)),
            "in_contact": int(c.sum()),
            "contact_segments": int(np.sum(np.diff(np.r_[0, c.astype(int)]) == 1)),
            "force_frozen": not self.detection.force_live,
            "probe_offset_mm": self.detection.offset_mm,
            "probe_offset_estimated": self.detection.offset_estimated,
            "effective_radius_mm": self.effective_radius_mm,
        }
        if len(rows):
            a, b = rows[0], rows[-1]
            p = self.streams.probe[a : b + 1]
            out["push_length_mm"] = float(np.sum(np.hypot(*np.diff(p, axis=0).T)))
            out["object_travel_mm"] = float(np.hypot(*(self.poses[b, :2] - self.poses[a, :2])))
            out["object_rotation_rad"] = float(self.poses[b, 2] - self.poses[a, 2])
            out["first_pose"] = self.poses[a].tolist()
        return out


def first_pose_gap_mm(probe: np.ndarray, vertices: np.ndarray, poses: np.ndarray,
                      in_contact: np.ndarray, radius_mm: float) -> float | None:
    """The probe centre's distance to the outline minus ``radius_mm`` at the first row in
    contact (its pose the first pose the import writes, the one Vicon pose it may use),
    negative with the probe centre inside the outline; None without a row in contact."""
    rows = np.flatnonzero(in_contact)
    if not len(rows):
        return None
    k = int(rows[0])
    _, _, dist, inside = contact_geometry(probe[k : k + 1], vertices, poses[k : k + 1])
    return float(-dist[0] - radius_mm if inside[0] else dist[0] - radius_mm)


def check_first_pose_gap(probe: np.ndarray, vertices: np.ndarray, poses: np.ndarray,
                         det: Detection, radius_mm: float, shape_path: Path) -> None:
    """Refuse an outline that is not the pushed object's (another shape's file under the
    right name): at the first pose in contact the probe centre lies on the outline within
    FIRST_POSE_GAP_LIMIT_MM of the effective radius ``radius_mm + det.offset_mm``."""
    r = radius_mm + det.offset_mm
    gap = first_pose_gap_mm(probe, vertices, poses, det.in_contact, r)
    if gap is not None and abs(gap) > FIRST_POSE_GAP_LIMIT_MM:
        raise MitPushError(
            f"{shape_path}: at the first pose in contact the probe (radius {r:.3f} mm) is "
            f"{gap:+.1f} mm from this outline (negative: overlapping it; on the dataset's own "
            f"outlines -0.5..+1.5 mm, limit +-{FIRST_POSE_GAP_LIMIT_MM:g} mm): this outline is "
            "not the pushed object's; give the pushed shape's outline (--shape-file)")


def parse_file_name(path: str | Path) -> dict[str, str]:
    """The ``key=value`` fields of a dataset file name (motion_surface, shape, a, v, i, s, t):
    each value runs to the last ``_`` before the next ``=``."""
    stem = Path(path).name.removesuffix(".h5")
    parts = stem.split("=")
    fields: dict[str, str] = {}
    key = parts[0]
    for part in parts[1:-1]:
        value, sep, next_key = part.rpartition("_")
        if not sep:
            return fields  # not of the form key=value_key=value...
        fields[key], key = value, next_key
    if len(parts) > 1:
        fields[key] = parts[-1]
    return fields


def _is_hdf5(path: Path) -> bool:
    """Whether the file starts with HDF5's signature."""
    with path.open("rb") as fh:
        return fh.read(8) == b"\x89HDF\r\n\x1a\n"


def default_shape_file(path: str | Path) -> Path:
    """``<file's folder>/../shapes/<shape>_ext.npy`` from the file name's ``shape=`` field."""
    shape = parse_file_name(path).get("shape")
    if not shape and Path(path).is_file() and not _is_hdf5(Path(path)):
        raise MitPushError(f"{path}: not an MIT push file (an HDF5 .h5 file of the dataset); "
                           "a contact log in CSV is solved as data.log of a problem file")
    if not shape:
        raise MitPushError(f"{path}: no 'shape=<name>' field in the file name; give the outline "
                           "file (--shape-file SHAPE_ext.npy)")
    return Path(path).resolve().parent.parent / "shapes" / f"{shape}_ext.npy"


def check_shape_matches(path: Path, shape_path: Path) -> None:
    """Refuse an outline file of the dataset's naming (``<shape>_ext.npy``) that names another
    shape than the push's file name (``shape=<shape>``): the ellipse's outline for a hexagon
    push gives contacts and poses of the wrong object. An outline of another name (a user's
    own) is taken as given."""
    shape = parse_file_name(path).get("shape")
    name = shape_path.name
    if shape and name.endswith("_ext.npy") and name.removesuffix("_ext.npy") != shape:
        raise MitPushError(
            f"{shape_path}: the outline of shape {name.removesuffix('_ext.npy')!r}, but "
            f"{path.name} is a push of shape {shape!r}: give {shape}_ext.npy (--shape-file)")


def import_push(
    path: str | Path, shape_file: str | Path | None = None, options: ImportOptions | None = None
) -> ImportedPush:
    """Read, resample, convert frames, compute contacts and normals, detect contact.

    ``options.contacts == "force"`` (the default): contacts, normals and the contact flag
    from the probe and the force alone (:mod:`tactile_nlp.data.force_contacts`), the
    probe radius the nominal one plus ``detection.probe_offset_mm`` (None: 0); the Vicon
    poses only as the ``true_*`` columns and the first pose. ``"vicon"``: the closest outline
    point at the Vicon pose (a study setting that uses the truth)."""
    opts = options or ImportOptions()
    path = Path(path)
    if not path.is_file():
        raise MitPushError(
            f"{path}: no such push file (the MIT data are not part of this repository: give "
            "the path of an h5 file of the dataset)" if not path.exists() else
            f"{path}: not a file (a push is one .h5 file)")
    if shape_file is None:
        shape_path = default_shape_file(path)
        if not shape_path.is_file():
            raise MitPushError(f"{shape_path}: outline file not found (the dataset's "
                               "shapes/ folder beside h5/; give --shape-file)")
    else:
        shape_path = Path(shape_file)
        if not shape_path.is_file():
            raise MitPushError(f"{shape_path}: no such outline file (--shape-file)")
        check_shape_matches(path, shape_path)
    raw = read_push(path)
    streams = shift_probe(resample(raw), opts.probe_shift_mm)
    outline = load_npy_outline(shape_path)
    vertices, centroid = centroid_frame(outline, opts.simplify_mm)
    poses = centroid_poses(streams.vicon_pose, centroid, opts.outline_yaw_offset)
    frozen = force_frozen_fraction(raw.ft_wrench)
    d = opts.detection
    live = frozen <= d.frozen_limit
    slip = tare = None
    if opts.contacts == "force":
        contact, normal, det, slip, tare = _force_import(streams, frozen, live, opts,
                                                         str(path))
        check_first_pose_gap(streams.probe, vertices, poses, det, d.probe_radius_mm,
                             shape_path)
    else:
        contact, normal, det = _vicon_import(streams, vertices, poses, frozen, live, opts,
                                             str(path))
    fields = parse_file_name(path)
    params = {}
    for k in ("v", "i", "s", "t"):
        try:
            params[k] = float(fields[k])
        except (KeyError, ValueError):
            pass
    return ImportedPush(
        source=path, outline_source=shape_path, shape=fields.get("shape"), push_params=params,
        vertices=vertices, n_outline_raw=len(outline), outline_centroid=centroid,
        streams=streams, poses=poses, contact=contact, normal=normal, detection=det,
        force_frozen_fraction=frozen, options=opts, notes=list(raw.notes), slip=slip,
        torque_tare=tare,
    )


def _force_import(
    streams: Streams, frozen: float, live: bool, opts: ImportOptions, source: str
) -> tuple[np.ndarray, np.ndarray, Detection, np.ndarray, tuple[float, int] | None]:
    """Contacts, normals, detection and slip from the probe and the force (truth-free), and
    with the torque's normals the torque's tare (zero N mm, rows it was tared from)."""
    from tactile_nlp.data.force_contacts import (
        ForceContactSettings,
        force_contacts,
        torque_tare,
    )

    d = opts.detection
    if not live:
        raise MitPushError(
            f"{source}: ft_wrench: the force stream is frozen ({100 * frozen:.0f} % of samples "
            f"repeat their predecessor, limit {100 * d.frozen_limit:.0f} %): the truth-free "
            "import needs a live force for contact detection and normals; only the study "
            "setting --contacts vicon (which uses the Vicon pose, the truth) can import it"
        )
    s = opts.force or ForceContactSettings(force_threshold_n=d.force_threshold_n)
    offset = 0.0 if d.probe_offset_mm is None else float(d.probe_offset_mm)
    # the torque's lever is the probe's own radius (the nominal), not the effective one
    torque = ((streams.torque, d.probe_radius_mm) if opts.normals == "force_torque"
              and streams.torque is not None else None)
    fc = force_contacts(streams.probe, streams.force, d.probe_radius_mm + offset, s, torque)
    n = len(streams.probe)
    det = Detection(fc.in_contact, np.full(n, np.nan), offset, False, np.zeros(n, bool), True)
    tare = None if torque is None else torque_tare(streams.force, torque[0], s)
    return fc.contact, fc.normal, det, fc.slip, tare


def _vicon_import(
    streams: Streams, vertices: np.ndarray, poses: np.ndarray, frozen: float, live: bool,
    opts: ImportOptions, source: str,
) -> tuple[np.ndarray, np.ndarray, Detection]:
    """Contacts at the Vicon pose (the study setting that uses the truth)."""
    d = opts.detection
    if opts.normals == "force_torque":
        raise MitPushError(f"{source}: normals force_torque are the truth-free import's "
                           "(--contacts force); with --contacts vicon use outline or force")
    contact, normal, dist, inside = contact_geometry(streams.probe, vertices, poses)
    moving = outline_moving(poses, vertices, d.moving_window, d.moving_mm)
    det = detect_contact(dist, inside, streams.force, live, moving, d, source)
    if opts.normals == "force":
        normal = normal.copy()
        c = det.in_contact
        normal[c] = force_normals(streams.force[c], frozen, d.frozen_limit, source)
    return contact, normal, det
