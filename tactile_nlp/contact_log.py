"""The contact log (probe positions, contact points, normals, optional true poses) and its I/O.

Frames: world = R(theta) @ p_object + (x, y), with the object frame at the area centroid.
Units: mm and radians. Normals are unit vectors pointing from the object into the probe.

CSV files are validated on read so a bad recording fails loudly with the file, data row,
line number and column, rather than producing a silently wrong estimate.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np

NORMAL_TOL = 1e-3  # allowed deviation of |normal| from 1
REQUIRED_COLUMNS = ("t", "probe_x", "probe_y", "contact_x", "contact_y", "normal_x", "normal_y")
TRUTH_COLUMNS = ("true_x", "true_y", "true_theta")
CSV_COMMENT = "# tactile_nlp contact log; units mm, rad; normal points from object into probe"

# field name -> CSV columns holding it
_FIELD_COLUMNS: dict[str, tuple[str, ...]] = {
    "t": ("t",),
    "probe": ("probe_x", "probe_y"),
    "contact": ("contact_x", "contact_y"),
    "normal": ("normal_x", "normal_y"),
    "true_pose": TRUTH_COLUMNS,
}


class ContactLogError(ValueError):
    """Invalid contact-log file; names the file and, where relevant, row, line and column."""

    def __init__(
        self,
        path: str | Path,
        message: str,
        *,
        row: int | None = None,
        line: int | None = None,
        column: str | None = None,
    ) -> None:
        self.path = str(path)  # file the error is in
        self.row = row  # 1-based data row (None: not row-specific)
        self.line = line  # 1-based line number in the file (None: not applicable)
        self.column = column  # offending column name(s), comma-separated (None: none)
        where = [self.path]
        if row is not None:
            where.append(f"data row {row}" + (f" (line {line})" if line is not None else ""))
        elif line is not None:
            where.append(f"line {line}")
        if column is not None:
            where.append(f"column {column}")
        super().__init__(", ".join(where) + ": " + message)


@dataclass
class ContactLog:
    """A time series of probe/object contacts, world frame, mm."""

    t: np.ndarray  # (T,) sample time/index, strictly increasing
    probe: np.ndarray  # (T, 2) probe centre, world frame, mm
    contact: np.ndarray  # (T, 2) contact point, world frame, mm
    normal: np.ndarray  # (T, 2) unit outward object normal at the contact (object -> probe)
    true_pose: np.ndarray | None = None  # (T, 3) true [x, y, theta] of the centroid frame

    def __post_init__(self) -> None:
        self.t = np.asarray(self.t, dtype=float)
        if self.t.ndim != 1:
            raise ValueError(f"ContactLog.t: expected shape (T,), got {self.t.shape}")
        n = self.t.shape[0]
        for name, cols in (("probe", 2), ("contact", 2), ("normal", 2), ("true_pose", 3)):
            v = getattr(self, name)
            if v is None:
                if name == "true_pose":
                    continue
                raise ValueError(f"ContactLog.{name}: expected an array of shape ({n}, {cols})")
            arr = np.asarray(v, dtype=float)
            if arr.shape != (n, cols):
                raise ValueError(
                    f"ContactLog.{name}: expected shape ({n}, {cols}) to match t, got {arr.shape}"
                )
            setattr(self, name, arr)

    def __len__(self) -> int:
        return int(self.t.shape[0])

    def _take(self, idx: np.ndarray | slice) -> ContactLog:
        tp = None if self.true_pose is None else self.true_pose[idx].copy()
        return ContactLog(
            t=self.t[idx].copy(),
            probe=self.probe[idx].copy(),
            contact=self.contact[idx].copy(),
            normal=self.normal[idx].copy(),
            true_pose=tp,
        )

    def subsample(self, every: int) -> ContactLog:
        """Rows 0, every, 2*every, ... plus always the last row (so the push end is kept)."""
        if isinstance(every, bool) or not isinstance(every, (int, np.integer)) or every < 1:
            raise ValueError(f"subsample: expected an integer >= 1, got {every!r}")
        n = len(self)
        idx = np.arange(0, n, int(every))
        if n and idx[-1] != n - 1:
            idx = np.append(idx, n - 1)
        return self._take(idx)

    def slice(self, start: int | None, stop: int | None) -> ContactLog:
        """Rows ``start:stop`` (Python slice semantics), as a copy."""
        return self._take(slice(start, stop))


# --------------------------------------------------------------------------------------------
# Validation shared by CSV and NPZ readers
# --------------------------------------------------------------------------------------------


def _validate(log: ContactLog, path: str | Path, lines: list[int] | None = None) -> None:
    """Check finiteness, unit normals, increasing t and >= 2 rows; raise ContactLogError."""

    def line(i: int) -> int | None:
        return lines[i] if lines is not None else None

    n = len(log)
    if n < 2:
        raise ContactLogError(path, f"need at least 2 data rows, got {n}")
    for name, cols in _FIELD_COLUMNS.items():
        arr = getattr(log, name)
        if arr is None:
            continue
        a2 = arr.reshape(n, -1)
        bad = np.argwhere(~np.isfinite(a2))
        if bad.size:
            i, j = int(bad[0, 0]), int(bad[0, 1])
            raise ContactLogError(
                path,
                f"non-finite value {a2[i, j]!r}",
                row=i + 1,
                line=line(i),
                column=cols[j],
            )
    norms = np.hypot(log.normal[:, 0], log.normal[:, 1])
    bad_n = np.flatnonzero(np.abs(norms - 1.0) > NORMAL_TOL)
    if bad_n.size:
        i = int(bad_n[0])
        raise ContactLogError(
            path,
            f"normal has length {norms[i]:.6g}, expected a unit vector (1 ± {NORMAL_TOL:g})",
            row=i + 1,
            line=line(i),
            column="normal_x,normal_y",
        )
    bad_t = np.flatnonzero(np.diff(log.t) <= 0)
    if bad_t.size:
        i = int(bad_t[0]) + 1
        raise ContactLogError(
            path,
            f"t must be strictly increasing: t={log.t[i]!r} after t={log.t[i - 1]!r}",
            row=i + 1,
            line=line(i),
            column="t",
        )


# --------------------------------------------------------------------------------------------
# CSV
# --------------------------------------------------------------------------------------------


def save_csv(log: ContactLog, path: str | Path) -> None:
    """Write ``log`` as CSV with a comment line and repr-exact floats (lossless round trip)."""
    _validate(log, path)
    cols = list(REQUIRED_COLUMNS) + (list(TRUTH_COLUMNS) if log.true_pose is not None else [])
    parts = [log.t[:, None], log.probe, log.contact, log.normal]
    if log.true_pose is not None:
        parts.append(log.true_pose)
    table = np.hstack(parts)
    with open(path, "w", encoding="utf-8", newline="") as f:
        f.write(CSV_COMMENT + "\n")
        f.write(",".join(cols) + "\n")
        for row in table:
            f.write(",".join(repr(float(x)) for x in row) + "\n")


def load_csv(path: str | Path) -> ContactLog:
    """Read and validate a contact-log CSV (columns by header name, any order).

    Lines starting with ``#`` and blank lines are skipped; unknown extra columns are ignored.
    """
    try:
        with open(path, encoding="utf-8", newline="") as f:
            text = f.read()
    except OSError as exc:
        raise ContactLogError(path, f"cannot read file: {exc.strerror or exc}") from exc
    header: list[str] | None = None
    header_line = 0
    rows: list[list[str]] = []
    lines: list[int] = []
    for lineno, raw in enumerate(text.splitlines(), start=1):
        if not raw.strip() or raw.lstrip().startswith("#"):
            continue
        fields = [s.strip() for s in next(csv.reader([raw]))]
        if header is None:
            header, header_line = fields, lineno
            continue
        if len(fields) != len(header):
            raise ContactLogError(
                path,
                f"expected {len(header)} fields (as in the header), got {len(fields)}",
                row=len(rows) + 1,
                line=lineno,
            )
        rows.append(fields)
        lines.append(lineno)
    if header is None:
        raise ContactLogError(path, "no header line found (file is empty or all comments)")
    dup = sorted({h for h in header if header.count(h) > 1})
    if dup:
        raise ContactLogError(
            path, f"duplicate column(s) in header: {', '.join(dup)}", line=header_line
        )
    missing = [c for c in REQUIRED_COLUMNS if c not in header]
    if missing:
        raise ContactLogError(
            path,
            f"missing required column(s): {', '.join(missing)}",
            line=header_line,
            column=",".join(missing),
        )
    have_truth = [c for c in TRUTH_COLUMNS if c in header]
    if have_truth and len(have_truth) != len(TRUTH_COLUMNS):
        lacking = [c for c in TRUTH_COLUMNS if c not in header]
        raise ContactLogError(
            path,
            f"true pose columns partially present: have {', '.join(have_truth)}, "
            f"missing {', '.join(lacking)} (give all of {', '.join(TRUTH_COLUMNS)} or none)",
            line=header_line,
            column=",".join(lacking),
        )
    wanted = list(REQUIRED_COLUMNS) + (list(TRUTH_COLUMNS) if have_truth else [])
    index = {c: header.index(c) for c in wanted}
    data = np.empty((len(rows), len(wanted)))
    for r, fields in enumerate(rows):
        for j, c in enumerate(wanted):
            s = fields[index[c]]
            try:
                data[r, j] = float(s)
            except ValueError:
                raise ContactLogError(
                    path,
                    f"cannot parse {s!r} as a number",
                    row=r + 1,
                    line=lines[r],
                    column=c,
                ) from None
    if len(rows) < 2:
        raise ContactLogError(path, f"need at least 2 data rows, got {len(rows)}")
    col = {c: data[:, j] for j, c in enumerate(wanted)}
    log = ContactLog(
        t=col["t"],
        probe=np.column_stack([col["probe_x"], col["probe_y"]]),
        contact=np.column_stack([col["contact_x"], col["contact_y"]]),
        normal=np.column_stack([col["normal_x"], col["normal_y"]]),
        true_pose=np.column_stack([col[c] for c in TRUTH_COLUMNS]) if have_truth else None,
    )
    _validate(log, path, lines)
    return log


# --------------------------------------------------------------------------------------------
# NPZ
# --------------------------------------------------------------------------------------------


def save_npz(log: ContactLog, path: str | Path) -> None:
    """Write ``log`` as an uncompressed .npz with arrays t, probe, contact, normal[, true_pose]."""
    arrays = {"t": log.t, "probe": log.probe, "contact": log.contact, "normal": log.normal}
    if log.true_pose is not None:
        arrays["true_pose"] = log.true_pose
    with open(path, "wb") as f:  # a file object: numpy must not append ".npz" to the name
        np.savez(f, **arrays)


def load_npz(path: str | Path) -> ContactLog:
    """Read and validate a contact log written by :func:`save_npz`."""
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except (OSError, ValueError) as exc:
        raise ContactLogError(path, f"cannot read npz: {exc}") from exc
    missing = [k for k in ("t", "probe", "contact", "normal") if k not in arrays]
    if missing:
        raise ContactLogError(path, f"missing array(s): {', '.join(missing)}")
    try:
        log = ContactLog(
            t=arrays["t"],
            probe=arrays["probe"],
            contact=arrays["contact"],
            normal=arrays["normal"],
            true_pose=arrays.get("true_pose"),
        )
    except ValueError as exc:
        raise ContactLogError(path, str(exc)) from exc
    _validate(log, path)
    return log
