"""Outlines from foreign files: cleaning, orientation, simplification (tolerance kept)."""

from __future__ import annotations

import numpy as np
import pytest

from tactile_nlp.data.outline import OutlineError, clean_outline, load_npy_outline, simplify_outline
from tactile_nlp.model.geometry import ellipse_polygon, point_polygon_distance, polygon_area

SQUARE = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]])


def test_clean_outline_orients_and_drops_repeats():
    cw_closed = np.vstack([SQUARE[::-1], SQUARE[::-1][:1]])  # clockwise, first point repeated
    doubled = np.repeat(cw_closed, 2, axis=0)
    v = clean_outline(doubled)
    assert len(v) == 4 and polygon_area(v) == pytest.approx(100.0)


@pytest.mark.parametrize("bad, message", [
    (np.zeros((4, 3)), "shape \\(n, 2\\)"),
    (np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 0.0]]), "at least 3 distinct"),
    (np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]]), "zero area"),
    (np.array([[0.0, 0.0], [np.nan, 0.0], [0.0, 1.0]]), "non-finite"),
])
def test_clean_outline_errors(bad, message):
    with pytest.raises(OutlineError, match=message):
        clean_outline(bad, "x.npy")


def test_simplify_drops_collinear_points_only_at_zero_tolerance():
    edge_points = np.array([[0.0, 0.0], [5.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]])
    v = simplify_outline(edge_points, 0.0)
    assert sorted(map(tuple, v)) == sorted(map(tuple, SQUARE))


@pytest.mark.parametrize("tol", [0.01, 0.1, 1.0])
def test_simplify_keeps_every_point_within_the_tolerance(tol):
    dense = ellipse_polygon(60.0, 40.0, 400)
    v = simplify_outline(dense, tol)
    assert 3 <= len(v) < len(dense)
    assert point_polygon_distance(dense, v).max() <= tol + 1e-12
    assert polygon_area(v) > 0  # orientation kept
    fewer = simplify_outline(dense, 2 * tol)
    assert len(fewer) <= len(v)


def test_load_npy_outline_metres_to_mm(tmp_path):
    p = tmp_path / "sq_ext.npy"
    np.save(p, SQUARE[::-1] / 1000.0)
    v = load_npy_outline(p)
    assert polygon_area(v) == pytest.approx(100.0)
    (tmp_path / "bad.npy").write_text("no")
    with pytest.raises(OutlineError, match="bad.npy: not a .npy array file"):
        load_npy_outline(tmp_path / "bad.npy")


@pytest.mark.parametrize("kind", ["text", "stl", "npz", "objects", "strings", "truncated"])
def test_an_outline_that_is_no_npy_array_of_floats_says_so(tmp_path, kind):
    """A text file or the dataset's .stl gave numpy's "pickled (object) data ... allow_pickle"
    message, an invitation to load the file unsafely: the error says what the file is not,
    and pickle is never allowed."""
    p = tmp_path / "x_ext.npy"
    if kind == "text":
        p.write_text("0.0, 0.0\n0.05, 0.0\n0.0, 0.05\n")
    elif kind == "stl":
        p.write_bytes(b"solid hex\n facet normal 0 0 1\n" + bytes(range(200)))
    elif kind == "npz":
        with open(p, "wb") as f:
            np.savez(f, a=SQUARE / 1000.0)
    elif kind == "objects":
        np.save(p, np.array([{"x": 1}, None], dtype=object), allow_pickle=True)
    elif kind == "strings":
        np.save(p, np.array([["a", "b"], ["c", "d"], ["e", "f"]]))
    else:
        np.save(p, SQUARE / 1000.0)
        p.write_bytes(p.read_bytes()[:90])
    with pytest.raises(OutlineError) as e:
        load_npy_outline(p)
    msg = str(e.value)
    assert msg.startswith(f"{p}: ") and "expected an (n, 2) array of floats, metres" in msg
    assert "allow_pickle" not in msg
    if kind in ("text", "stl", "npz"):
        assert "not a .npy array file" in msg
