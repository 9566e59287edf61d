"""Tests of the ContactLog type and its CSV / NPZ I/O."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tactile_nlp.contact_log import (
    ContactLog,
    ContactLogError,
    load_csv,
    load_npz,
    save_csv,
    save_npz,
)

HEADER = "t,probe_x,probe_y,contact_x,contact_y,normal_x,normal_y"


def make_log(n: int = 7, truth: bool = True, seed: int = 1) -> ContactLog:
    rng = np.random.default_rng(seed)
    ang = rng.uniform(-np.pi, np.pi, n)
    return ContactLog(
        t=np.cumsum(rng.uniform(0.1, 1.0, n)),
        probe=rng.normal(0, 50, (n, 2)),
        contact=rng.normal(0, 50, (n, 2)) / 3.0,
        normal=np.column_stack([np.cos(ang), np.sin(ang)]),
        true_pose=rng.normal(0, 1, (n, 3)) / 7.0 if truth else None,
    )


def assert_logs_equal(a: ContactLog, b: ContactLog) -> None:
    for name in ("t", "probe", "contact", "normal"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    if a.true_pose is None:
        assert b.true_pose is None
    else:
        assert b.true_pose is not None
        np.testing.assert_array_equal(a.true_pose, b.true_pose)


@pytest.mark.parametrize("truth", [True, False])
def test_csv_round_trip_exact(tmp_path: Path, truth: bool) -> None:
    log = make_log(truth=truth)
    path = tmp_path / "log.csv"
    save_csv(log, path)
    lines = path.read_text().splitlines()
    assert lines[0].startswith("# tactile_nlp contact log")
    assert lines[1].startswith(HEADER)
    assert_logs_equal(log, load_csv(path))


@pytest.mark.parametrize("truth", [True, False])
def test_npz_round_trip_exact(tmp_path: Path, truth: bool) -> None:
    log = make_log(truth=truth)
    path = tmp_path / "log.npz"
    save_npz(log, path)
    assert path.exists()
    assert_logs_equal(log, load_npz(path))


def test_hand_written_csv_reordered_with_comment_and_extra_column(tmp_path: Path) -> None:
    path = tmp_path / "hand.csv"
    path.write_text(
        "# recorded by hand\n"
        "# second comment\n"
        "normal_y, normal_x, t, contact_x, contact_y, probe_x, probe_y, force\n"
        "1, 0, 0, 1.5, 2.5, 1.5, 8.5, 0.3\n"
        "\n"
        "0.6, 0.8, 1, 2, 3, 6, 6, 0.4\n"
    )
    log = load_csv(path)
    assert len(log) == 2 and log.true_pose is None
    np.testing.assert_array_equal(log.t, [0.0, 1.0])
    np.testing.assert_array_equal(log.normal, [[0.0, 1.0], [0.8, 0.6]])
    np.testing.assert_array_equal(log.contact, [[1.5, 2.5], [2.0, 3.0]])
    np.testing.assert_array_equal(log.probe, [[1.5, 8.5], [6.0, 6.0]])


def test_subsample_keeps_last_row() -> None:
    log = make_log(n=10)
    s = log.subsample(4)
    np.testing.assert_array_equal(s.t, log.t[[0, 4, 8, 9]])
    assert s.true_pose is not None and log.true_pose is not None
    np.testing.assert_array_equal(s.true_pose, log.true_pose[[0, 4, 8, 9]])
    np.testing.assert_array_equal(log.subsample(3).t, log.t[[0, 3, 6, 9]])
    assert len(log.subsample(1)) == 10
    with pytest.raises(ValueError):
        log.subsample(0)


def test_slice() -> None:
    log = make_log(n=10)
    s = log.slice(2, 5)
    assert len(s) == 3
    np.testing.assert_array_equal(s.probe, log.probe[2:5])
    s.probe[0, 0] = 1e9
    assert log.probe[2, 0] != 1e9  # a copy, not a view


def test_constructor_checks_shapes() -> None:
    good = make_log(n=4)
    with pytest.raises(ValueError, match="probe"):
        ContactLog(good.t, good.probe[:3], good.contact, good.normal)
    with pytest.raises(ValueError, match="normal"):
        ContactLog(good.t, good.probe, good.contact, np.ones((4, 3)))
    with pytest.raises(ValueError, match="true_pose"):
        ContactLog(good.t, good.probe, good.contact, good.normal, np.zeros((4, 2)))
    with pytest.raises(ValueError, match=r"ContactLog\.t"):
        ContactLog(np.zeros((4, 1)), good.probe, good.contact, good.normal)


ROW_OK = "0,0,0,0,0,1,0"


@pytest.mark.parametrize(
    ("lines", "row", "line", "column", "fragment"),
    [
        ([HEADER, ROW_OK, "1,0,0,0,abc,1,0"], 2, 4, "contact_y", "cannot parse 'abc'"),
        ([HEADER, ROW_OK, "1,0,nan,0,0,1,0"], 2, 4, "probe_y", "non-finite"),
        ([HEADER, ROW_OK, "1,0,0,0,0,1,inf"], 2, 4, "normal_y", "non-finite"),
        ([HEADER, ROW_OK, "1,0,0,0,0,0.9,0"], 2, 4, "normal_x,normal_y", "unit vector"),
        ([HEADER, ROW_OK, "1,0,0,0,0,1,0", "1,0,0,0,0,1,0"], 3, 5, "t", "strictly increasing"),
        ([HEADER, ROW_OK, "1,0,0,0,0,1"], 2, 4, None, "expected 7 fields"),
    ],
)
def test_csv_row_errors_name_file_row_line_column(
    tmp_path: Path,
    lines: list[str],
    row: int,
    line: int,
    column: str | None,
    fragment: str,
) -> None:
    path = tmp_path / "bad_log.csv"
    path.write_text("# comment\n" + "\n".join(lines) + "\n")
    with pytest.raises(ContactLogError) as ei:
        load_csv(path)
    msg = str(ei.value)
    assert "bad_log.csv" in msg and fragment in msg
    assert f"data row {row} (line {line})" in msg
    assert ei.value.row == row and ei.value.line == line
    if column is not None:
        assert f"column {column}" in msg and ei.value.column == column


def test_csv_missing_columns_listed(tmp_path: Path) -> None:
    path = tmp_path / "missing.csv"
    path.write_text("t,probe_x,probe_y,contact_x\n0,0,0,0\n1,0,0,0\n")
    with pytest.raises(ContactLogError) as ei:
        load_csv(path)
    msg = str(ei.value)
    assert "missing.csv" in msg and "line 1" in msg
    for c in ("contact_y", "normal_x", "normal_y"):
        assert c in msg
    assert "probe_x" not in ei.value.column  # type: ignore[operator]


def test_csv_partial_truth_columns(tmp_path: Path) -> None:
    path = tmp_path / "partial.csv"
    path.write_text(HEADER + ",true_x,true_theta\n" + ROW_OK + ",0,0\n1,0,0,0,0,1,0,0,0\n")
    with pytest.raises(ContactLogError) as ei:
        load_csv(path)
    msg = str(ei.value)
    assert "partial.csv" in msg and "true_y" in msg and "partially" in msg
    assert ei.value.column == "true_y"


def test_csv_too_few_rows(tmp_path: Path) -> None:
    path = tmp_path / "short.csv"
    path.write_text(HEADER + "\n" + ROW_OK + "\n")
    with pytest.raises(ContactLogError, match=r"short\.csv: need at least 2 data rows, got 1"):
        load_csv(path)


def test_csv_empty_file(tmp_path: Path) -> None:
    path = tmp_path / "empty.csv"
    path.write_text("# only a comment\n")
    with pytest.raises(ContactLogError, match="no header"):
        load_csv(path)


def test_npz_validation(tmp_path: Path) -> None:
    log = make_log(n=5)
    log.normal[3] *= 2.0
    path = tmp_path / "bad.npz"
    save_npz(log, path)
    with pytest.raises(ContactLogError) as ei:
        load_npz(path)
    assert "bad.npz" in str(ei.value) and ei.value.row == 4
    np.savez(tmp_path / "partial.npz", t=log.t)
    with pytest.raises(ContactLogError, match="probe, contact, normal"):
        load_npz(tmp_path / "partial.npz")
