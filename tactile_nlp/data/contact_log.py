"""The contact log (probe positions, contact points, normals, optional true poses) and its I/O.

Frames: world = R(theta) @ p_object + (x, y), with the object frame at the area centroid.
Units: mm and radians. Normals are unit vectors pointing from the object into the probe.

A real rig logs the probe at every sample and the contact only when it detects one: a row
without contact keeps t, the probe (and any true pose) and has NaN contact and normal in
memory (``in_contact`` False); in a CSV its four contact cells are empty (or ``nan``), and an
optional ``in_contact`` column (0/1, true/false) may say so explicitly.

CSV files are validated on read so a bad recording fails loudly with the file, data row,
line number and column, rather than producing a silently wrong estimate. The files written
here open with the defaults of ``csv.reader``, ``numpy.genfromtxt(delimiter=",",
names=True)``, ``pandas.read_csv`` and spreadsheets: a header line, then one line per row
(no comment line; units are mm and rad, documented in the README).
"""

from __future__ import annotations

import csv
import io
import re
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from tactile_nlp.base.fileio import NotTextError, TooLargeError, decode_text, read_bounded

NORMAL_TOL = 1e-3  # allowed deviation of |normal| from 1
MAX_COORD_MM = 1.0e4  # |x|, |y| of a probe, contact or true position: 10 m, as a problem
# file's coordinates (settings.MAX_COORD_MM; a test holds them equal)
MAX_LOG_BYTES = 1 << 30  # a CSV log (1 GiB: about 7 million rows); a stream is cut there
# A number in a CSV cell: decimal digits (ASCII), an optional point and exponent, or nan / inf
# (non-finite values are then refused by name); not Python's 1_000, nor other digits.
_NUMBER = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?"
                     r"|[+-]?(?:nan|inf|infinity)", re.IGNORECASE | re.ASCII)
REQUIRED_COLUMNS = ("t", "probe_x", "probe_y", "contact_x", "contact_y", "normal_x", "normal_y")
CONTACT_COLUMNS = ("contact_x", "contact_y", "normal_x", "normal_y")  # empty: no contact
TRUTH_COLUMNS = ("true_x", "true_y", "true_theta")
# optional: the probe force on the object side (N, world frame: it points from the object
# into the probe), where the probe has a force sensor
FORCE_COLUMNS = ("force_x", "force_y")
IN_CONTACT_COLUMN = "in_contact"  # optional: 1 / 0 (or true / false, yes / no)
_FLAG_WORDS = {"1": True, "1.0": True, "true": True, "yes": True,
               "0": False, "0.0": False, "false": False, "no": False}
_EMPTY_CELLS = ("", "nan")  # a contact cell read as "no value" (case-insensitive)

# field name -> CSV columns holding it
_FIELD_COLUMNS: dict[str, tuple[str, ...]] = {
    "t": ("t",),
    "probe": ("probe_x", "probe_y"),
    "contact": ("contact_x", "contact_y"),
    "normal": ("normal_x", "normal_y"),
    "true_pose": TRUTH_COLUMNS,
    "force": FORCE_COLUMNS,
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
        self.row = row  # data row counted from 0, the sample (None: not row-specific)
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
    # (T,) bool, True where a contact was detected (None: every row); contact and normal are
    # NaN in the other rows (set so here, whatever was passed)
    in_contact: np.ndarray | None = None
    force: np.ndarray | None = None  # (T, 2) probe force, N, world (None: no force sensor)

    def __post_init__(self) -> None:
        self.t = np.asarray(self.t, dtype=float)
        if self.t.ndim != 1:
            raise ValueError(f"ContactLog.t: expected shape (T,), got {self.t.shape}")
        n = self.t.shape[0]
        for name, cols in (("probe", 2), ("contact", 2), ("normal", 2), ("true_pose", 3),
                           ("force", 2)):
            v = getattr(self, name)
            if v is None:
                if name in ("true_pose", "force"):
                    continue
                raise ValueError(f"ContactLog.{name}: expected an array of shape ({n}, {cols})")
            arr = np.asarray(v, dtype=float)
            if arr.shape != (n, cols):
                raise ValueError(
                    f"ContactLog.{name}: expected shape ({n}, {cols}) to match t, got {arr.shape}"
                )
            setattr(self, name, arr)
        if self.in_contact is None:
            self.in_contact = np.ones(n, dtype=bool)
        else:
            mask = np.asarray(self.in_contact)
            if mask.shape != (n,) or not (
                mask.dtype == bool or np.all((mask == 0) | (mask == 1))
            ):
                raise ValueError(
                    f"ContactLog.in_contact: expected a boolean array of shape ({n},) to "
                    f"match t, got shape {mask.shape}, dtype {mask.dtype}"
                )
            self.in_contact = mask.astype(bool)
        off = ~self.in_contact
        if off.any():  # never write into the caller's arrays
            self.contact, self.normal = self.contact.copy(), self.normal.copy()
            self.contact[off] = np.nan
            self.normal[off] = np.nan

    @property
    def all_in_contact(self) -> bool:
        """True when every row has a contact (the log of a simulator, or an older log)."""
        assert self.in_contact is not None
        return bool(self.in_contact.all())

    def in_contact_rows(self) -> ContactLog:
        """The rows with a contact, as a copy (rows without contact leave a jump in t)."""
        assert self.in_contact is not None
        return self._take(np.flatnonzero(self.in_contact))

    def __len__(self) -> int:
        return int(self.t.shape[0])

    def _take(self, idx: np.ndarray | slice) -> ContactLog:
        tp = None if self.true_pose is None else self.true_pose[idx].copy()
        assert self.in_contact is not None
        return ContactLog(
            t=self.t[idx].copy(),
            probe=self.probe[idx].copy(),
            contact=self.contact[idx].copy(),
            normal=self.normal[idx].copy(),
            true_pose=tp,
            in_contact=self.in_contact[idx].copy(),
            force=None if self.force is None else self.force[idx].copy(),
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
    """Check finiteness (contact and normal in the rows in contact), unit normals, increasing
    t, >= 2 rows and >= 2 of them in contact; raise ContactLogError."""

    def line(i: int) -> int | None:
        return lines[i] if lines is not None else None

    n = len(log)
    if n < 2:
        raise ContactLogError(path, f"need at least 2 data rows, got {n}")
    assert log.in_contact is not None
    on = log.in_contact
    for name, cols in _FIELD_COLUMNS.items():
        arr = getattr(log, name)
        if arr is None:
            continue
        a2 = arr.reshape(n, -1)
        bad = ~np.isfinite(a2)
        if name in ("contact", "normal"):
            bad &= on[:, None]
        hits = np.argwhere(bad)
        if hits.size:
            i, j = int(hits[0, 0]), int(hits[0, 1])
            raise ContactLogError(
                path,
                f"non-finite value {float(a2[i, j])!r}"
                + (" in a row in contact" if name in ("contact", "normal") else ""),
                row=i,
                line=line(i),
                column=cols[j],
            )
    _check_coordinates(log, path, line)
    norms = np.hypot(log.normal[:, 0], log.normal[:, 1])
    bad_n = np.flatnonzero(on & (np.abs(norms - 1.0) > NORMAL_TOL))
    if bad_n.size:
        i = int(bad_n[0])
        raise ContactLogError(
            path,
            f"normal has length {norms[i]:.6g}, expected a unit vector (1 ± {NORMAL_TOL:g})",
            row=i,
            line=line(i),
            column="normal_x,normal_y",
        )
    bad_t = np.flatnonzero(np.diff(log.t) <= 0)
    if bad_t.size:
        i = int(bad_t[0]) + 1
        raise ContactLogError(
            path,
            f"t must be strictly increasing: t={float(log.t[i])!r} after "
            f"t={float(log.t[i - 1])!r}",
            row=i,
            line=line(i),
            column="t",
        )
    if on.sum() < 2:
        raise ContactLogError(
            path,
            f"need at least 2 rows in contact, got {int(on.sum())} of {n} rows (a row without "
            f"contact has empty {', '.join(CONTACT_COLUMNS)} cells or {IN_CONTACT_COLUMN} = 0)",
        )


def _check_coordinates(log: ContactLog, path: str | Path, line: Any) -> None:
    """Positions within MAX_COORD_MM (10 m) of the origin, as a problem file's: a value
    beyond is a unit or column mistake (metres as micrometres, a time stamp as x)."""
    assert log.in_contact is not None
    fields = [("probe", log.probe, None), ("contact", log.contact, log.in_contact)]
    if log.true_pose is not None:
        fields.append(("true_pose", log.true_pose[:, :2], None))
    for name, arr, rows in fields:
        big = np.abs(arr) > MAX_COORD_MM
        if rows is not None:
            big &= rows[:, None]
        hits = np.argwhere(big)
        if hits.size:
            i, j = int(hits[0, 0]), int(hits[0, 1])
            raise ContactLogError(
                path, f"{float(arr[i, j])!r} mm is beyond the bound of a coordinate, "
                f"|x|, |y| <= {MAX_COORD_MM:g} mm (10 m): are the units mm?",
                row=i, line=line(i), column=_FIELD_COLUMNS[name][j])


def _number(s: str) -> float:
    """A CSV cell as a number, strictly (:data:`_NUMBER`): ValueError otherwise."""
    if not _NUMBER.fullmatch(s):
        raise ValueError(s)
    return float(s)


# --------------------------------------------------------------------------------------------
# CSV
# --------------------------------------------------------------------------------------------


def _format_column(values: np.ndarray, decimals: int | None) -> list[str]:
    """Cells of one column: repr-exact floats, or at most ``decimals`` decimals with trailing
    zeros dropped; NaN (no contact) as an empty cell."""
    out = []
    for x in values.tolist():
        if x != x:  # NaN
            out.append("")
        elif decimals is None:
            out.append(repr(float(x)))
        else:
            s = f"{x:.{decimals}f}"
            if "." in s:
                s = s.rstrip("0").rstrip(".")
            out.append("0" if s == "-0" else s)
    return out


def save_csv(log: ContactLog, path: str | Path, *, decimals: int | None = None) -> None:
    """Write ``log`` as CSV: a header line and one line per row, no comment line.

    Floats are repr-exact (lossless round trip) unless ``decimals`` is given (at most that
    many decimals, e.g. 6 for 1e-6 mm: smaller files). Rows without contact have empty
    contact and normal cells, and the file then gets an ``in_contact`` column (0/1); a log
    with every row in contact is written with the columns it always had.
    """
    _validate(log, path)
    assert log.in_contact is not None
    cols = list(REQUIRED_COLUMNS) + (list(TRUTH_COLUMNS) if log.true_pose is not None else [])
    parts = [log.t[:, None], log.probe, log.contact, log.normal]
    if log.true_pose is not None:
        parts.append(log.true_pose)
    if log.force is not None:
        cols += list(FORCE_COLUMNS)
        parts.append(log.force)
    table = np.hstack(parts)
    cells = [_format_column(table[:, j], decimals) for j in range(table.shape[1])]
    if not log.all_in_contact:
        cols.append(IN_CONTACT_COLUMN)
        cells.append(["1" if f else "0" for f in log.in_contact.tolist()])
    with open(path, "w", encoding="utf-8", newline="") as f:
        f.write(",".join(cols) + "\n")
        f.writelines(",".join(row) + "\n" for row in zip(*cells))


def _read_text(path: str | Path) -> str:
    """The file as text: UTF-8, with or without a byte-order mark; anything else is refused
    with an error naming the file and where it stopped being text."""
    try:
        return decode_text(read_bounded(path, MAX_LOG_BYTES, "a contact log"))
    except OSError as exc:
        raise ContactLogError(path, f"cannot read file: {exc.strerror or exc}") from exc
    except TooLargeError as exc:
        raise ContactLogError(path, str(exc)) from None
    except NotTextError as exc:
        raise ContactLogError(path, str(exc).replace("not a text file", "not a CSV text file"),
                              line=exc.line) from None


def _split_lines(
    path: str | Path, text: str
) -> tuple[list[str], int, list[list[str]], list[int]]:
    """(header, its line number, data rows as stripped fields, their line numbers)."""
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
                row=len(rows),
                line=lineno,
            )
        rows.append(fields)
        lines.append(lineno)
    if header is None:
        raise ContactLogError(path, "no header line found (file is empty or all comments)")
    return header, header_line, rows, lines


def _check_header(path: str | Path, header: list[str], header_line: int) -> list[str]:
    """The columns to read (required, truth if present, in_contact if present)."""
    dup = sorted({h for h in header if header.count(h) > 1})
    if dup:
        raise ContactLogError(
            path, f"duplicate column(s) in header: {', '.join(dup)}", line=header_line
        )
    missing = [c for c in REQUIRED_COLUMNS if c not in header]
    if missing:
        joined = "".join(header)
        other = next((d for d in (";", "\t", "|") if d in joined), None)
        hint = "" if other is None else (
            f": the header is split by {'a tab' if other == chr(9) else repr(other)}, not by "
            "commas; the log must be comma-separated (a decimal point, not a comma)")
        raise ContactLogError(
            path,
            f"missing required column(s): {', '.join(missing)} (the header has: "
            f"{', '.join(header[:20])}{', ...' if len(header) > 20 else ''}; the columns are "
            f"named, in any order: {', '.join(REQUIRED_COLUMNS)}){hint}",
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
    have_force = [c for c in FORCE_COLUMNS if c in header]
    if have_force and len(have_force) != len(FORCE_COLUMNS):
        lacking = [c for c in FORCE_COLUMNS if c not in header]
        raise ContactLogError(
            path, f"force columns partially present: have {', '.join(have_force)}, missing "
            f"{', '.join(lacking)} (give both of {', '.join(FORCE_COLUMNS)} or none)",
            line=header_line, column=",".join(lacking))
    wanted += list(FORCE_COLUMNS) if have_force else []
    return wanted + ([IN_CONTACT_COLUMN] if IN_CONTACT_COLUMN in header else [])


def _parse_rows(
    path: str | Path, header: list[str], wanted: list[str], rows: list[list[str]],
    lines: list[int],
) -> tuple[np.ndarray, np.ndarray]:
    """(numbers of the wanted numeric columns, in-contact flags), checking every cell."""
    numeric = [c for c in wanted if c != IN_CONTACT_COLUMN]
    index = {c: header.index(c) for c in wanted}
    flag_col = index.get(IN_CONTACT_COLUMN)
    data = np.empty((len(rows), len(numeric)))
    on = np.ones(len(rows), dtype=bool)
    for r, fields in enumerate(rows):
        flag = None
        if flag_col is not None:
            word = fields[flag_col].lower()
            if word not in _FLAG_WORDS:
                raise ContactLogError(
                    path, f"cannot read {fields[flag_col]!r} as 0/1 or true/false",
                    row=r, line=lines[r], column=IN_CONTACT_COLUMN,
                )
            flag = _FLAG_WORDS[word]
        empty = []
        for j, c in enumerate(numeric):
            s = fields[index[c]]
            if c in CONTACT_COLUMNS and s.lower() in _EMPTY_CELLS:
                empty.append(c)
                data[r, j] = np.nan
                continue
            try:
                data[r, j] = _number(s)
            except ValueError:
                raise ContactLogError(
                    path, f"cannot parse {s!r} as a number (decimal digits with an optional "
                    "point and exponent, e.g. -12.5 or 1e-3)", row=r, line=lines[r],
                    column=c) from None
        on[r] = _row_in_contact(path, flag, empty, r, lines[r])
    return data, on


def _row_in_contact(
    path: str | Path, flag: bool | None, empty: list[str], r: int, line: int
) -> bool:
    """Whether data row ``r`` (0-based) is in contact, given its in_contact flag (None: no
    such column) and its empty contact cells; a half-empty contact is an error."""
    if flag is False:
        return False  # its contact cells, numbers or empty, are not used
    if flag is True and empty:
        raise ContactLogError(
            path,
            f"{IN_CONTACT_COLUMN} is 1 but {', '.join(empty)} empty: a row in contact needs "
            f"all of {', '.join(CONTACT_COLUMNS)}",
            row=r, line=line, column=",".join(empty),
        )
    if empty and len(empty) < len(CONTACT_COLUMNS):
        given = [c for c in CONTACT_COLUMNS if c not in empty]
        raise ContactLogError(
            path,
            f"{', '.join(empty)} empty but {', '.join(given)} given: a row without contact "
            f"leaves all of {', '.join(CONTACT_COLUMNS)} empty (or nan)",
            row=r, line=line, column=",".join(empty),
        )
    return not empty


def load_csv(path: str | Path) -> ContactLog:
    """Read and validate a contact-log CSV (columns by header name, any order).

    UTF-8 with or without a byte-order mark; lines starting with ``#`` and blank lines are
    skipped; unknown extra columns are ignored. A row without contact has its four contact
    cells empty (or ``nan``), or ``in_contact`` = 0 where that column is present.
    """
    text = _read_text(path)
    fast = _load_numeric(path, text)
    if fast is not None:
        return fast
    header, header_line, rows, lines = _split_lines(path, text)
    wanted = _check_header(path, header, header_line)
    data, on = _parse_rows(path, header, wanted, rows, lines)
    if len(rows) < 2:
        raise ContactLogError(path, f"need at least 2 data rows, got {len(rows)}")
    col = {c: data[:, j] for j, c in enumerate(c for c in wanted if c != IN_CONTACT_COLUMN)}
    have_truth = TRUTH_COLUMNS[0] in col
    log = ContactLog(
        t=col["t"],
        probe=np.column_stack([col["probe_x"], col["probe_y"]]),
        contact=np.column_stack([col["contact_x"], col["contact_y"]]),
        normal=np.column_stack([col["normal_x"], col["normal_y"]]),
        true_pose=np.column_stack([col[c] for c in TRUTH_COLUMNS]) if have_truth else None,
        in_contact=on,
        force=(np.column_stack([col[c] for c in FORCE_COLUMNS])
               if FORCE_COLUMNS[0] in col else None),
    )
    _validate(log, path, lines)
    return log


def _load_numeric(path: str | Path, text: str) -> ContactLog | None:
    """The log, read by numpy's C parser, when every column is a number and comments are
    whole lines (a 1,000,000-row log: about 10 times faster and leaner than the checking
    reader); None otherwise, and wherever anything is wrong, so that :func:`load_csv`'s
    checking reader names the line."""
    if "#" in text and re.search(r"^[ \t]*[^#\s][^\n]*#", text, re.M):
        return None  # a comment after data on a line: the checking reader refuses it
    lines = io.StringIO(text[:100_000])
    first, line = next(((i, ln) for i, ln in enumerate(lines, start=1)
                        if ln.strip() and not ln.lstrip().startswith("#")), (0, ""))
    if not first:
        return None
    header = [h.strip() for h in next(csv.reader([line]))]
    try:
        wanted = _check_header(path, header, first)
        if IN_CONTACT_COLUMN in wanted:
            return None  # words (true/false): the checking reader
        with warnings.catch_warnings():  # "input contained no data": the checking reader says
            warnings.simplefilter("ignore")
            data = np.loadtxt(io.StringIO(text), delimiter=",", skiprows=first,
                              comments="#", ndmin=2, dtype=float)
    except (ContactLogError, ValueError):
        return None
    if data.shape[0] < 2 or data.shape[1] != len(header):
        return None
    col = {c: data[:, header.index(c)] for c in wanted}
    contact = np.isnan(np.column_stack([col[c] for c in CONTACT_COLUMNS]))
    if (contact.any(axis=1) & ~contact.all(axis=1)).any():
        return None  # half a contact: the checking reader names the row
    log = ContactLog(
        t=col["t"],
        probe=np.column_stack([col["probe_x"], col["probe_y"]]),
        contact=np.column_stack([col["contact_x"], col["contact_y"]]),
        normal=np.column_stack([col["normal_x"], col["normal_y"]]),
        true_pose=(np.column_stack([col[c] for c in TRUTH_COLUMNS])
                   if TRUTH_COLUMNS[0] in col else None),
        in_contact=~contact.all(axis=1),
        force=(np.column_stack([col[c] for c in FORCE_COLUMNS])
               if FORCE_COLUMNS[0] in col else None),
    )
    try:
        _validate(log, path)
    except ContactLogError:
        return None
    return log


# --------------------------------------------------------------------------------------------
# NPZ
# --------------------------------------------------------------------------------------------


def save_npz(log: ContactLog, path: str | Path) -> None:
    """Write ``log`` as an uncompressed .npz with arrays t, probe, contact, normal,
    in_contact[, true_pose, force]."""
    arrays = {
        "t": log.t, "probe": log.probe, "contact": log.contact, "normal": log.normal,
        "in_contact": log.in_contact,
    }
    if log.true_pose is not None:
        arrays["true_pose"] = log.true_pose
    if log.force is not None:
        arrays["force"] = log.force
    with open(path, "wb") as f:  # a file object: numpy must not append ".npz" to the name
        np.savez(f, **arrays)


def load_npz(path: str | Path) -> ContactLog:
    """Read and validate a contact log written by :func:`save_npz` (files without
    ``in_contact``, from earlier versions, have every row in contact)."""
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
            in_contact=arrays.get("in_contact"),
            force=arrays.get("force"),
        )
    except ValueError as exc:
        raise ContactLogError(path, str(exc)) from exc
    _validate(log, path)
    return log
