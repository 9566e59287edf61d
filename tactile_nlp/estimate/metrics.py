"""Quality metrics of a shape-and-pose estimate against the ground truth.

``G_metric`` is the paper's eq. (10); the pose errors are reported both raw and after
removing the gauge freedom (the estimate's object frame is its own polygon's centroid with
its own theta_0 convention, so it may differ from the true frame by one fixed rigid
transform). Units: mm, rad internally, degrees in the reported rotation errors.
"""

from __future__ import annotations

import numpy as np

from tactile_nlp.estimate.initial_guess import resample_polygon
from tactile_nlp.model.geometry import point_polygon_distance, to_world


def wrap_angle(a: np.ndarray | float) -> np.ndarray:
    """Wrap angles (rad) to (-pi, pi]."""
    a = np.asarray(a, dtype=float)
    w = np.mod(a + np.pi, 2.0 * np.pi) - np.pi
    return np.where(w == -np.pi, np.pi, w)


def _check(shape: np.ndarray, poses: np.ndarray, true_poses: np.ndarray | None = None) -> None:
    if shape.ndim != 2 or shape.shape[1] != 2:
        raise ValueError(f"shape: expected (N, 2), got {shape.shape}")
    if poses.ndim != 2 or poses.shape[1] != 3:
        raise ValueError(f"poses: expected (T, 3), got {poses.shape}")
    if true_poses is not None and true_poses.shape != poses.shape:
        raise ValueError(f"poses {poses.shape} and true_poses {true_poses.shape} differ in shape")


def world_points(shape: np.ndarray, poses: np.ndarray) -> np.ndarray:
    """World positions (T, N, 2) of the object-frame points ``shape`` at every pose."""
    c, s = np.cos(poses[:, 2])[:, None], np.sin(poses[:, 2])[:, None]
    x, y = shape[None, :, 0], shape[None, :, 1]
    return np.stack([c * x - s * y + poses[:, 0:1], s * x + c * y + poses[:, 1:2]], axis=-1)


def to_frames(points: np.ndarray, poses: np.ndarray) -> np.ndarray:
    """World points (T, N, 2) into the object frame of the pose of their row t."""
    c, s = np.cos(poses[:, 2])[:, None], np.sin(poses[:, 2])[:, None]
    dx, dy = points[..., 0] - poses[:, 0:1], points[..., 1] - poses[:, 1:2]
    return np.stack([c * dx + s * dy, -s * dx + c * dy], axis=-1)


def G_metric(  # noqa: N802 (the paper's name)
    shape: np.ndarray, poses: np.ndarray, true_vertices: np.ndarray, true_poses: np.ndarray
) -> float:
    """The paper's eq. (10): RMS distance (mm) of the posed control points to the true boundary.

    sqrt(1/(N T) sum_t sum_i mindist(H^_t(s_i), H_t(dO))^2), evaluated in the true object
    frame of each t (equivalent, and one vectorized distance call).
    """
    shape = np.asarray(shape, dtype=float)
    poses = np.asarray(poses, dtype=float)
    true_poses = np.asarray(true_poses, dtype=float)
    _check(shape, poses, true_poses)
    local = to_frames(world_points(shape, poses), true_poses).reshape(-1, 2)
    d = point_polygon_distance(local, np.asarray(true_vertices, dtype=float))
    return float(np.sqrt(np.mean(d**2)))


def frame_offset(poses: np.ndarray, true_poses: np.ndarray) -> tuple[np.ndarray, float]:
    """Best constant object-frame transform (a, phi) with est composed with it ~ truth.

    Composed pose: (p^_t + R(theta^_t) a, theta^_t + phi). phi is the circular mean of the
    theta differences; a the least-squares translation, mean of R(theta^_t)^T (p_t - p^_t).
    """
    poses = np.asarray(poses, dtype=float)
    true_poses = np.asarray(true_poses, dtype=float)
    d = true_poses[:, 2] - poses[:, 2]
    phi = float(np.arctan2(np.mean(np.sin(d)), np.mean(np.cos(d))))
    dp = (true_poses[:, :2] - poses[:, :2])[:, None, :]
    a = to_frames(dp + poses[:, None, :2], poses)[:, 0, :].mean(axis=0)
    return a, phi


def compose_offset(poses: np.ndarray, a: np.ndarray, phi: float) -> np.ndarray:
    """Poses composed with the constant object-frame transform (a, phi)."""
    poses = np.asarray(poses, dtype=float)
    out = poses.copy()
    out[:, :2] = world_points(np.asarray(a, dtype=float)[None, :], poses)[:, 0, :]
    out[:, 2] = poses[:, 2] + phi
    return out


def pose_errors(poses: np.ndarray, true_poses: np.ndarray) -> dict[str, float]:
    """Translation RMSE (mm) and rotation RMSE (deg), raw and after the best frame offset."""
    poses = np.asarray(poses, dtype=float)
    true_poses = np.asarray(true_poses, dtype=float)
    if poses.shape != true_poses.shape or poses.ndim != 2 or poses.shape[1] != 3:
        raise ValueError(f"poses {poses.shape} and true_poses {true_poses.shape}: need (T, 3)")

    def rmse(p: np.ndarray) -> tuple[float, float]:
        tr = float(np.sqrt(np.mean(np.sum((p[:, :2] - true_poses[:, :2]) ** 2, axis=1))))
        rot = float(np.rad2deg(np.sqrt(np.mean(wrap_angle(p[:, 2] - true_poses[:, 2]) ** 2))))
        return tr, rot

    tr, rot = rmse(poses)
    a, phi = frame_offset(poses, true_poses)
    tr_a, rot_a = rmse(compose_offset(poses, a, phi))
    return {
        "translation_rmse_mm": tr,
        "rotation_rmse_deg": rot,
        "aligned_translation_rmse_mm": tr_a,
        "aligned_rotation_rmse_deg": rot_a,
    }


def _outline_distances(
    shape: np.ndarray,
    poses: np.ndarray,
    true_vertices: np.ndarray,
    true_poses: np.ndarray,
    at: int,
    samples: int,
) -> tuple[np.ndarray, np.ndarray]:
    """Both outlines posed in the world at knot ``at``, each sampled at ``samples`` points:
    the distances (mm) of the estimate's samples to the true outline and of the truth's
    samples to the estimated outline."""
    est = to_world(np.asarray(shape, dtype=float), np.asarray(poses, dtype=float)[at])
    tru = to_world(np.asarray(true_vertices, dtype=float), np.asarray(true_poses, dtype=float)[at])
    d_est = point_polygon_distance(resample_polygon(est, samples), tru)
    d_tru = point_polygon_distance(resample_polygon(tru, samples), est)
    return d_est, d_tru


def shape_error(
    shape: np.ndarray,
    poses: np.ndarray,
    true_vertices: np.ndarray,
    true_poses: np.ndarray,
    at: int = 0,
    samples: int = 500,
) -> float:
    """Symmetric mean boundary distance (mm) of the two outlines posed at knot ``at``."""
    d_est, d_tru = _outline_distances(shape, poses, true_vertices, true_poses, at, samples)
    return float(0.5 * (d_est.mean() + d_tru.mean()))


def hausdorff(
    shape: np.ndarray,
    poses: np.ndarray,
    true_vertices: np.ndarray,
    true_poses: np.ndarray,
    at: int = 0,
    samples: int = 500,
) -> float:
    """Hausdorff distance (mm) between the two outlines posed at knot ``at``."""
    d_est, d_tru = _outline_distances(shape, poses, true_vertices, true_poses, at, samples)
    return float(max(d_est.max(), d_tru.max()))


def truth_in_degrees_warning(theta: np.ndarray, true_theta: np.ndarray) -> str | None:
    """A warning when the truth's rotation over the log is many times the estimate's and
    more than a turn, as a ``true_theta`` column in degrees gives (about 57 x): the
    evaluation would be meaningless. None otherwise. Both in radians as read."""
    turn_true = float(np.ptp(np.unwrap(np.asarray(true_theta, dtype=float))))
    turn_est = float(np.ptp(np.unwrap(np.asarray(theta, dtype=float))))
    if turn_true > 2.0 * np.pi and turn_true > 20.0 * max(turn_est, 0.05):
        return (f"evaluation: the truth turns {turn_true:.3g} rad over the log, the estimate "
                f"{turn_est:.3g} rad: is true_theta in degrees? (every true_* column is in mm "
                "or radians; the errors against the truth are not meaningful as they are)")
    return None


def guess_closer_note(g_mm: float | None, g_initial_mm: float | None) -> str | None:
    """A note of the result (evaluation only) where the solve ended further from the truth
    than its initial guess: G above the guess's by more than 10 % and 0.05 mm. None
    otherwise."""
    if g_mm is None or g_initial_mm is None:
        return None
    if g_mm <= 1.1 * g_initial_mm or g_mm - g_initial_mm <= 0.05:
        return None
    return (f"the estimate is further from the truth than its initial guess (G "
            f"{g_mm:.3g} mm against {g_initial_mm:.3g} mm): the cost's minimum is not the "
            "truth here (the data's noise or physics the model lacks; the truth is used only "
            "for this evaluation)")


def evaluate(
    shape: np.ndarray, poses: np.ndarray, true_vertices: np.ndarray, true_poses: np.ndarray
) -> dict[str, float]:
    """All metrics of an estimate: G_mm, the pose errors, shape_error_mm and hausdorff_mm."""
    out = {"G_mm": G_metric(shape, poses, true_vertices, true_poses)}
    out.update(pose_errors(poses, true_poses))
    out["shape_error_mm"] = shape_error(shape, poses, true_vertices, true_poses)
    out["hausdorff_mm"] = hausdorff(shape, poses, true_vertices, true_poses)
    return out


def touched_outline(true_vertices: np.ndarray, contacts_local: np.ndarray,
                    reach_mm: float = 3.0, spacing_mm: float = 0.5) -> np.ndarray:
    """The stretch of the true outline the contacts touched: the true outline sampled every
    ``spacing_mm``, the samples within ``reach_mm`` of a contact point (both in the true
    object frame; the contacts put there by the true poses, for evaluation only). (M, 2)."""
    v = np.asarray(true_vertices, dtype=float)
    perimeter = float(np.linalg.norm(np.roll(v, -1, axis=0) - v, axis=1).sum())
    outline = resample_polygon(v, max(int(np.ceil(perimeter / spacing_mm)), 8))
    return outline[_nearest_contact(outline, contacts_local) <= reach_mm]


def _nearest_contact(points: np.ndarray, contacts: np.ndarray) -> np.ndarray:
    """Distance from each of ``points`` (M, 2) to its nearest contact point, in chunks of
    contacts so that a long log does not need an M x T matrix."""
    c = np.asarray(contacts, dtype=float).reshape(-1, 2)
    near = np.full(len(points), np.inf)
    for a in range(0, len(c), 4000):
        d = np.hypot(points[:, None, 0] - c[None, a:a + 4000, 0],
                     points[:, None, 1] - c[None, a:a + 4000, 1])
        near = np.minimum(near, d.min(axis=1))
    return near


def touched_outline_error(shape: np.ndarray, true_vertices: np.ndarray, contacts: np.ndarray,
                          within_mm: float, samples: int = 2000) -> dict[str, float]:
    """The outline where contacts touched it: the true outline sampled at ``samples`` points
    (object frame), those within ``within_mm`` of a contact point (``contacts``, the object
    frame) kept, and their distance to the estimated outline ``shape`` (same frame): RMS,
    median and max (mm), and the fraction of the true outline touched. The whole outline's
    symmetric mean distance beside it (the parts no contact saw included)."""
    tru = resample_polygon(np.asarray(true_vertices, dtype=float), samples)
    est = np.asarray(shape, dtype=float)
    touched = _nearest_contact(tru, contacts) <= within_mm
    d_all = point_polygon_distance(tru, est)
    d_est = point_polygon_distance(resample_polygon(est, samples), tru)
    d = d_all[touched]
    return {
        "touched_fraction": float(touched.mean()),
        "touched_rms_mm": float(np.sqrt(np.mean(d ** 2))) if len(d) else float("nan"),
        "touched_median_mm": float(np.median(d)) if len(d) else float("nan"),
        "touched_max_mm": float(d.max()) if len(d) else float("nan"),
        "whole_outline_mean_mm": float(0.5 * (d_all.mean() + d_est.mean())),
    }


def touched_error(shape: np.ndarray, pose: np.ndarray, touched_local: np.ndarray,
                  true_pose: np.ndarray) -> float:
    """Largest distance (mm) from the touched stretch of the true outline
    (:func:`touched_outline`, posed at ``true_pose``) to the estimated outline (``shape``
    posed at ``pose``): how far the published outline is from the truth where the contacts
    have been. NaN when nothing was touched."""
    if not len(touched_local):
        return float("nan")
    world = to_world(np.asarray(touched_local, dtype=float), np.asarray(true_pose, dtype=float))
    est = to_world(np.asarray(shape, dtype=float), np.asarray(pose, dtype=float))
    return float(point_polygon_distance(world, est).max())


def revolutions(contacts_local: np.ndarray) -> np.ndarray:
    """Revolutions of the probe around the object up to each row: the angle of the contact
    point about the object frame's origin (the centroid), unwrapped from the first row, over
    2 pi. ``contacts_local``: (T, 2) contact points in the true object frame (put there by
    the true poses: evaluation only)."""
    c = np.asarray(contacts_local, dtype=float)
    a = np.unwrap(np.arctan2(c[:, 1], c[:, 0]))
    return np.abs(a - a[0]) / (2 * np.pi)
