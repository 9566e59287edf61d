"""Tests of the ContactLog type and its CSV / NPZ I/O."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tactile_nlp.data.contact_log import (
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
    for name in ("t", "probe", "contact", "normal", "in_contact"):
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
    assert lines[0] == HEADER + (",true_x,true_y,true_theta" if truth else "")  # no comment
    assert len(lines) == len(log) + 1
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
        ([HEADER, ROW_OK, "1,0,0,0,abc,1,0"], 1, 4, "contact_y", "cannot parse 'abc'"),
        ([HEADER, ROW_OK, "1,0,nan,0,0,1,0"], 1, 4, "probe_y", "non-finite"),
        ([HEADER, ROW_OK, "1,0,0,0,0,1,inf"], 1, 4, "normal_y", "non-finite"),
        ([HEADER, ROW_OK, "1,0,0,0,0,0.9,0"], 1, 4, "normal_x,normal_y", "unit vector"),
        ([HEADER, ROW_OK, "1,0,0,0,0,1,0", "1,0,0,0,0,1,0"], 2, 5, "t", "strictly increasing"),
        ([HEADER, ROW_OK, "1,0,0,0,0,1"], 1, 4, None, "expected 7 fields"),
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


def test_csv_missing_columns_name_the_columns_found(tmp_path: Path) -> None:
    # a log with its own column names: the message shows what the header has beside
    # what it needs, so a renaming is one look away
    path = tmp_path / "renamed.csv"
    path.write_text("t,px,py,cx,cy,nx,ny\n0,0,0,0,0,0,1\n1,0,0,0,0,0,1\n")
    with pytest.raises(ContactLogError) as ei:
        load_csv(path)
    msg = str(ei.value)
    assert "the header has: t, px, py, cx, cy, nx, ny" in msg
    assert "probe_x, probe_y, contact_x, contact_y, normal_x, normal_y" in msg


def test_a_semicolon_or_tab_separated_log_is_told_to_use_commas(tmp_path: Path) -> None:
    cols = ["t", "probe_x", "probe_y", "contact_x", "contact_y", "normal_x", "normal_y"]
    for sep, said in ((";", "';'"), ("\t", "a tab")):
        path = tmp_path / "semi.csv"
        path.write_text(sep.join(cols) + "\n" + sep.join(["0"] * 6 + ["1"]) + "\n")
        with pytest.raises(ContactLogError) as ei:
            load_csv(path)
        msg = str(ei.value)
        assert f"split by {said}, not by commas" in msg and "comma-separated" in msg, msg
    path.write_text("t,px,py,cx,cy,nx,ny\n0,0,0,0,0,0,1\n")  # renamed, comma-separated
    with pytest.raises(ContactLogError) as ei:
        load_csv(path)
    assert "not by commas" not in str(ei.value)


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
    assert "bad.npz" in str(ei.value) and ei.value.row == 3
    np.savez(tmp_path / "partial.npz", t=log.t)
    with pytest.raises(ContactLogError, match="probe, contact, normal"):
        load_npz(tmp_path / "partial.npz")


# --------------------------------------------------------------------------------------------
# Rows without contact, encodings, what other readers see
# --------------------------------------------------------------------------------------------


def make_flicker_log(n: int = 9) -> ContactLog:
    """make_log with rows 2, 3 and 6 without contact."""
    log = make_log(n=n)
    on = np.ones(n, dtype=bool)
    on[[2, 3, 6]] = False
    return ContactLog(log.t, log.probe, log.contact, log.normal, log.true_pose, in_contact=on)


def test_in_contact_defaults_to_every_row_and_blanks_the_others() -> None:
    log = make_log(n=5)
    assert log.in_contact is not None and log.in_contact.dtype == bool
    assert log.in_contact.all() and log.all_in_contact
    contact = log.contact.copy()
    off = ContactLog(log.t, log.probe, contact, log.normal, in_contact=[1, 0, 1, 1, 0])
    assert not off.all_in_contact
    assert np.isnan(off.contact[[1, 4]]).all() and np.isnan(off.normal[[1, 4]]).all()
    np.testing.assert_array_equal(off.contact[[0, 2, 3]], contact[[0, 2, 3]])
    np.testing.assert_array_equal(contact, log.contact)  # the caller's array is untouched
    with pytest.raises(ValueError, match=r"ContactLog\.in_contact"):
        ContactLog(log.t, log.probe, log.contact, log.normal, in_contact=np.ones(4, bool))
    with pytest.raises(ValueError, match=r"ContactLog\.in_contact"):
        ContactLog(log.t, log.probe, log.contact, log.normal, in_contact=[0, 1, 2, 1, 1])


def test_in_contact_rows_and_slicing_carry_the_mask() -> None:
    log = make_flicker_log()
    on = log.in_contact_rows()
    assert len(on) == 6 and on.all_in_contact
    np.testing.assert_array_equal(on.t, log.t[[0, 1, 4, 5, 7, 8]])
    assert on.true_pose is not None and log.true_pose is not None
    np.testing.assert_array_equal(on.true_pose, log.true_pose[[0, 1, 4, 5, 7, 8]])
    np.testing.assert_array_equal(log.slice(1, 5).in_contact, [True, False, False, True])
    np.testing.assert_array_equal(log.subsample(3).in_contact, [True, False, False, True])


@pytest.mark.parametrize("decimals", [None, 6])
def test_csv_round_trip_with_rows_without_contact(tmp_path: Path, decimals: int | None) -> None:
    log = make_flicker_log()
    path = tmp_path / "flicker.csv"
    save_csv(log, path, decimals=decimals)
    lines = path.read_text().splitlines()
    assert lines[0] == HEADER + ",true_x,true_y,true_theta,in_contact"
    row3 = lines[3].split(",")  # data row 3 = log row 2, without contact
    assert row3[3:7] == ["", "", "", ""] and row3[-1] == "0" and lines[1].endswith(",1")
    back = load_csv(path)
    if decimals is None:
        assert_logs_equal(log, back)
    else:
        np.testing.assert_array_equal(back.in_contact, log.in_contact)
        np.testing.assert_allclose(back.probe, log.probe, rtol=0, atol=5e-7)
        np.testing.assert_allclose(back.contact, log.contact, rtol=0, atol=5e-7)
        assert max(len(c.split(".")[-1]) for c in lines[1].split(",") if "." in c) <= 6


def test_decimals_drop_trailing_zeros_and_negative_zero(tmp_path: Path) -> None:
    log = ContactLog(
        t=[0.0, 0.5], probe=[[1.25, -1e-9], [2.0, 3.0]], contact=[[0.0, 0.0], [1.0, 1.0]],
        normal=[[1.0, 0.0], [0.0, 1.0]],
    )
    path = tmp_path / "short.csv"
    save_csv(log, path, decimals=6)
    assert path.read_text().splitlines()[1:] == ["0,1.25,0,0,0,1,0", "0.5,2,3,1,1,0,1"]


def test_npz_round_trip_with_rows_without_contact_and_old_files(tmp_path: Path) -> None:
    log = make_flicker_log()
    save_npz(log, tmp_path / "flicker.npz")
    assert_logs_equal(log, load_npz(tmp_path / "flicker.npz"))
    old = make_log(n=5)  # an npz of an earlier version: no in_contact array
    np.savez(tmp_path / "old.npz", t=old.t, probe=old.probe, contact=old.contact,
             normal=old.normal)
    back = load_npz(tmp_path / "old.npz")
    assert back.all_in_contact and len(back) == 5


def test_written_log_opens_with_csv_reader_and_genfromtxt_defaults(tmp_path: Path) -> None:
    import csv

    log = make_flicker_log()
    path = tmp_path / "plain.csv"
    save_csv(log, path)
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    assert rows[0][:7] == HEADER.split(",") and len(rows) == len(log) + 1
    assert all(len(r) == len(rows[0]) for r in rows)
    table = np.genfromtxt(path, delimiter=",", names=True)
    assert table.dtype.names is not None and table.dtype.names[0] == "t"
    np.testing.assert_array_equal(table["t"], log.t)
    np.testing.assert_array_equal(table["contact_x"], log.contact[:, 0])  # NaN where empty
    np.testing.assert_array_equal(table["in_contact"], log.in_contact.astype(float))


def test_written_log_opens_with_pandas_defaults(tmp_path: Path) -> None:
    pd = pytest.importorskip("pandas")
    log = make_flicker_log()
    save_csv(log, tmp_path / "pd.csv")
    df = pd.read_csv(tmp_path / "pd.csv")
    assert list(df.columns[:7]) == HEADER.split(",") and len(df) == len(log)
    np.testing.assert_array_equal(df["contact_y"].to_numpy(), log.contact[:, 1])


def test_hand_written_rows_without_contact_empty_or_nan(tmp_path: Path) -> None:
    path = tmp_path / "rig.csv"
    path.write_text(
        HEADER + "\n"
        "0,0,5,0,0,0,1\n"
        "1,1,5,,,,\n"
        "2,2,5,NaN,nan,NAN,nan\n"
        "3,3,5,3,0,0,1\n"
    )
    log = load_csv(path)
    np.testing.assert_array_equal(log.in_contact, [True, False, False, True])
    np.testing.assert_array_equal(log.probe[:, 0], [0, 1, 2, 3])
    assert np.isnan(log.contact[1:3]).all() and np.isnan(log.normal[1:3]).all()


def test_in_contact_column_words_and_ignored_cells(tmp_path: Path) -> None:
    path = tmp_path / "flags.csv"
    path.write_text(
        HEADER + ",in_contact\n"
        "0,0,5,0,0,0,1,TRUE\n"
        "1,1,5,1,0,0,1,false\n"  # a logger repeating the last contact: the flag rules
        "2,2,5,,,,,0\n"
        "3,3,5,3,0,0,1,1\n"
    )
    log = load_csv(path)
    np.testing.assert_array_equal(log.in_contact, [True, False, False, True])
    assert np.isnan(log.contact[1]).all()


@pytest.mark.parametrize(
    ("row", "header_extra", "column", "fragment"),
    [
        ("1,1,5,1,,0,1", "", "contact_y", "contact_y empty but contact_x, normal_x, normal_y"),
        ("1,1,5,,,0,", "", "contact_x,contact_y,normal_y", "leaves all of"),
        ("1,1,5,1,0,,1,1", ",in_contact", "normal_x", "in_contact is 1 but normal_x empty"),
        ("1,1,5,1,0,0,1,maybe", ",in_contact", "in_contact", "cannot read 'maybe'"),
        ("1,1,5,1,0,0,1,", ",in_contact", "in_contact", "cannot read ''"),
        ("1,,5,,,,", "", "probe_x", "cannot parse ''"),
        ("1,1,nan,,,,", "", "probe_y", "non-finite"),
    ],
)
def test_rows_without_contact_stay_strict(
    tmp_path: Path, row: str, header_extra: str, column: str, fragment: str
) -> None:
    ok = "0,0,5,0,0,0,1" + (",1" if header_extra else "")
    path = tmp_path / "strict.csv"
    path.write_text(f"{HEADER}{header_extra}\n{ok}\n{row}\n{ok.replace('0,0,5', '2,0,5', 1)}\n")
    with pytest.raises(ContactLogError) as ei:
        load_csv(path)
    msg = str(ei.value)
    assert "strict.csv" in msg and fragment in msg and "data row 1 (line 3)" in msg
    assert ei.value.column == column


def test_all_rows_without_contact_is_an_error(tmp_path: Path) -> None:
    path = tmp_path / "none.csv"
    path.write_text(HEADER + "\n0,0,5,,,,\n1,1,5,,,,\n2,2,5,0,0,0,1\n")
    with pytest.raises(ContactLogError, match=r"none\.csv: need at least 2 rows in contact, got 1"):
        load_csv(path)


def test_byte_order_mark_and_comment_line_accepted(tmp_path: Path) -> None:
    body = HEADER + "\n0,0,5,0,0,0,1\n1,1,5,1,0,0,1\n"
    path = tmp_path / "bom.csv"
    path.write_bytes(b"\xef\xbb\xbf" + body.encode())
    assert len(load_csv(path)) == 2
    path.write_bytes(b"\xef\xbb\xbf# old tactile_nlp comment line\n" + body.encode())
    assert len(load_csv(path)) == 2


def test_latin1_and_binary_files_get_a_clear_error(tmp_path: Path) -> None:
    path = tmp_path / "latin1.csv"
    path.write_bytes(("# Messung Stoß\n" + HEADER + "\n0,0,5,0,0,0,1\n").encode("latin-1"))
    with pytest.raises(ContactLogError) as ei:
        load_csv(path)
    assert "latin1.csv" in str(ei.value) and "not UTF-8" in str(ei.value)
    assert ei.value.line == 1
    path = tmp_path / "log.npz"
    save_npz(make_log(), path)
    with pytest.raises(ContactLogError) as ei:
        load_csv(path)
    assert "log.npz" in str(ei.value) and "not a CSV text file" in str(ei.value)
    path = tmp_path / "utf16.csv"
    path.write_bytes((HEADER + "\n").encode("utf-16"))
    with pytest.raises(ContactLogError, match="UTF-16"):
        load_csv(path)


@pytest.mark.parametrize("truth", [True, False])
def test_the_numeric_reader_and_the_checking_reader_agree(tmp_path: Path, monkeypatch,
                                                          truth: bool) -> None:
    """A log of numbers only is read by numpy's parser (fast); it gives what the checking
    reader gives, comment lines, blank lines, a BOM and an extra column included."""
    from tactile_nlp.data import contact_log

    log = make_log(500, truth=truth)
    save_csv(log, tmp_path / "a.csv")
    lines = (tmp_path / "a.csv").read_text().splitlines()
    text = "# a comment\n\n" + lines[0] + ",extra\n" + "\n".join(
        ln + f",{i}" + ("\n# midway\n" if i == 100 else "") for i, ln in enumerate(lines[1:]))
    (tmp_path / "b.csv").write_bytes(b"\xef\xbb\xbf" + text.encode())
    fast = load_csv(tmp_path / "b.csv")
    assert contact_log._load_numeric(tmp_path / "b.csv", text) is not None  # the fast path
    monkeypatch.setattr(contact_log, "_load_numeric", lambda path, text: None)
    assert_logs_equal(fast, load_csv(tmp_path / "b.csv"))
    assert_logs_equal(fast, log)


def test_errors_in_a_numeric_log_still_name_the_line(tmp_path: Path) -> None:
    log = make_log(50)
    save_csv(log, tmp_path / "a.csv")
    lines = (tmp_path / "a.csv").read_text().splitlines()
    cells = lines[20].split(",")
    cells[5] = "3.0"  # a normal of length 3: numpy reads it, the checks refuse it
    lines[20] = ",".join(cells)
    (tmp_path / "b.csv").write_text("# comment\n" + "\n".join(lines) + "\n")
    with pytest.raises(ContactLogError) as e:
        load_csv(tmp_path / "b.csv")
    assert (e.value.row, e.value.line) == (19, 22) and "unit vector" in str(e.value)
    lines[30] += " # inline"  # a comment after data: refused, as always
    (tmp_path / "c.csv").write_text("\n".join(lines) + "\n")
    with pytest.raises(ContactLogError, match="cannot parse"):
        load_csv(tmp_path / "c.csv")


def test_non_finite_values_are_shown_as_numbers(tmp_path: Path) -> None:
    """The issue: messages showed np.float64(nan)."""
    save_csv(make_log(10), tmp_path / "a.csv")
    lines = (tmp_path / "a.csv").read_text().splitlines()
    lines[3] = "nan," + lines[3].split(",", 1)[1]
    (tmp_path / "b.csv").write_text("\n".join(lines) + "\n")
    with pytest.raises(ContactLogError) as e:
        load_csv(tmp_path / "b.csv")
    assert "non-finite value nan" in str(e.value) and "np.float64" not in str(e.value)


@pytest.mark.parametrize("fmt", ["csv", "npz"])
def test_force_columns_round_trip(tmp_path: Path, fmt: str) -> None:
    log = make_log()
    log.force = np.random.default_rng(3).normal(0, 2, (len(log), 2))
    log.in_contact = np.array([True, False] * 3 + [True])
    log = ContactLog(log.t, log.probe, log.contact, log.normal, log.true_pose, log.in_contact,
                     force=log.force)
    path = tmp_path / f"log.{fmt}"
    (save_csv if fmt == "csv" else save_npz)(log, path)
    back = (load_csv if fmt == "csv" else load_npz)(path)
    assert_logs_equal(log, back)
    assert back.force is not None
    np.testing.assert_array_equal(back.force, log.force)  # also in rows without contact
    if fmt == "csv":
        assert "force_x,force_y" in path.read_text().splitlines()[0]
    plain = tmp_path / f"plain.{fmt}"
    (save_csv if fmt == "csv" else save_npz)(make_log(), plain)
    assert (load_csv if fmt == "csv" else load_npz)(plain).force is None


def test_csv_partial_force_columns(tmp_path: Path) -> None:
    path = tmp_path / "partial.csv"
    path.write_text(HEADER + ",force_x\n" + ROW_OK + ",0\n1,0,0,0,0,1,0,0\n")
    with pytest.raises(ContactLogError) as ei:
        load_csv(path)
    assert "force_y" in str(ei.value) and ei.value.column == "force_y"
