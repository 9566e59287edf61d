"""Object outlines from foreign files: units, orientation, duplicate points, simplification.

An outline is an (n, 2) array of polygon vertices in mm, counter-clockwise, listed once
(not closed), as :mod:`tactile_nlp.model.geometry` and ``object.polygon`` of a problem file expect.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from tactile_nlp.model.geometry import polygon_area


class OutlineError(ValueError):
    """An outline file that cannot be used; the message names the file and what was expected."""


def clean_outline(points: np.ndarray, source: str = "<array>") -> np.ndarray:
    """Vertices (n, 2) without repeated consecutive points (nor a closing copy of the first),
    counter-clockwise. Raises OutlineError for fewer than 3 distinct points or zero area."""
    v = np.asarray(points, dtype=float)
    if v.ndim != 2 or v.shape[1] != 2:
        raise OutlineError(f"{source}: expected an array of shape (n, 2), got {v.shape}")
    if not np.all(np.isfinite(v)):
        raise OutlineError(f"{source}: non-finite outline coordinates")
    keep = np.ones(len(v), dtype=bool)
    keep[1:] = np.any(v[1:] != v[:-1], axis=1)
    v = v[keep]
    if len(v) > 1 and np.array_equal(v[0], v[-1]):
        v = v[:-1]
    if len(v) < 3:
        raise OutlineError(f"{source}: expected at least 3 distinct vertices, got {len(v)}")
    area = float(polygon_area(v))
    if abs(area) < 1e-9:
        raise OutlineError(f"{source}: the outline has zero area")
    return v if area > 0 else v[::-1].copy()


def _rdp_open(points: np.ndarray, tol: float) -> np.ndarray:
    """Indices kept by Ramer-Douglas-Peucker on an open chain (both ends kept)."""
    keep = np.zeros(len(points), dtype=bool)
    keep[0] = keep[-1] = True
    stack = [(0, len(points) - 1)]
    while stack:
        a, b = stack.pop()
        if b - a < 2:
            continue
        seg = points[b] - points[a]
        rel = points[a + 1 : b] - points[a]
        length = float(np.hypot(*seg))
        if length > 0:
            dist = np.abs(seg[0] * rel[:, 1] - seg[1] * rel[:, 0]) / length
        else:
            dist = np.hypot(rel[:, 0], rel[:, 1])
        i = int(np.argmax(dist))
        if dist[i] > tol:
            keep[a + 1 + i] = True
            stack += [(a, a + 1 + i), (a + 1 + i, b)]
    return np.flatnonzero(keep)


def simplify_outline(vertices: np.ndarray, tol_mm: float) -> np.ndarray:
    """The closed polygon simplified by Ramer-Douglas-Peucker: every removed vertex lies within
    ``tol_mm`` of the simplified outline. Vertex order and orientation are kept; a polygon
    always keeps at least 3 vertices. ``tol_mm = 0`` drops only exactly collinear vertices."""
    v = np.asarray(vertices, dtype=float)
    if tol_mm < 0:
        raise ValueError(f"simplify_outline: expected tol_mm >= 0, got {tol_mm}")
    far = int(np.argmax(np.hypot(*(v - v[0]).T)))  # split the loop at vertex 0 and its opposite
    first = _rdp_open(v[: far + 1], tol_mm)
    second = _rdp_open(np.vstack([v[far:], v[:1]]), tol_mm)[1:-1] + far
    kept = v[np.concatenate([first, second])]
    if len(kept) < 3:  # a degenerate loop: keep the farthest third point
        return simplify_outline(v, tol_mm / 2) if tol_mm > 1e-12 else v
    return kept


NPY_MAGIC = b"\x93NUMPY"  # the first bytes of every .npy file (numpy.lib.format)


def load_npy_outline(path: str | Path, scale: float = 1000.0) -> np.ndarray:
    """An outline stored as an (n, 2) ``.npy`` array (the MIT dataset's ``<shape>_ext.npy``,
    metres): multiplied by ``scale`` (default m -> mm), cleaned, counter-clockwise."""
    unit = ("metres, as the dataset's <shape>_ext.npy" if scale == 1000.0
            else f"times {scale:g} in mm")
    expected = f"expected an (n, 2) array of floats, {unit}"
    try:
        with open(path, "rb") as f:
            head = f.read(len(NPY_MAGIC))
    except OSError as exc:
        raise OutlineError(f"{path}: cannot read the outline: {exc.strerror or exc}") from None
    if head != NPY_MAGIC:  # never handed to np.load: a text file, an .stl, a .npz
        raise OutlineError(f"{path}: not a .npy array file ({expected})")
    try:
        arr = np.load(path, allow_pickle=False)
    except (OSError, ValueError, EOFError) as exc:
        what = ("a .npy file of Python objects, not of numbers" if "pickle" in str(exc)
                else f"a damaged .npy file ({exc})")
        raise OutlineError(f"{path}: {what} ({expected})") from None
    try:
        raw = np.asarray(arr, dtype=float)
    except (ValueError, TypeError):
        raise OutlineError(f"{path}: a .npy array of {arr.dtype}, not of numbers "
                           f"({expected})") from None
    return clean_outline(raw * scale, str(path))
