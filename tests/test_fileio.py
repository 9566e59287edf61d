"""fileio: atomic writes (whole files, ordinary permissions) and JSON normalisation."""

from __future__ import annotations

import json
import math
import os
import stat
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from tactile_nlp.fileio import (
    atomic_path,
    jsonable,
    normalise,
    write_json_atomic,
    write_text_atomic,
)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def test_json_written_whole_with_ordinary_permissions(tmp_path: Path) -> None:
    path = tmp_path / "result.json"
    write_json_atomic(path, {"G_mm": 0.04, "shape": [[1.0, 2.0]]})
    assert json.loads(path.read_text()) == {"G_mm": 0.04, "shape": [[1.0, 2.0]]}
    assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~_umask()  # not mkstemp's 0600
    assert list(tmp_path.iterdir()) == [path]  # no temporary file left behind


def test_text_replaces_the_old_file_and_creates_parents(tmp_path: Path) -> None:
    path = tmp_path / "a" / "b" / "table.md"
    write_text_atomic(path, "old\n")
    write_text_atomic(path, "new\n")
    assert path.read_text() == "new\n"
    assert list(path.parent.iterdir()) == [path]


def test_a_failed_write_keeps_the_old_file_and_leaves_no_temporary(tmp_path: Path) -> None:
    path = tmp_path / "result.json"
    write_json_atomic(path, {"G_mm": 1.0})
    with pytest.raises(TypeError):  # not JSON: fails while writing
        write_json_atomic(path, {"G_mm": object()})
    with pytest.raises(KeyboardInterrupt), atomic_path(path) as tmp:  # Ctrl-C half way
        tmp.write_text('{"G_mm": ')
        raise KeyboardInterrupt
    assert json.loads(path.read_text()) == {"G_mm": 1.0}
    assert list(tmp_path.iterdir()) == [path]


def test_jsonable_numpy_nonfinite_tuples_paths_dataclasses() -> None:
    @dataclass
    class Inner:
        where: Path
        pair: tuple[int, int]

    @dataclass
    class Outer:
        inner: Inner
        value: float

    x = {
        1: np.array([[1.5, np.nan], [np.inf, -2.0]]),
        "n": np.int64(7),
        "f": np.float32(0.5),
        "b": np.bool_(True),
        "t": (1, (2.0, float("-inf"))),
        "d": Outer(Inner(Path("a/b.csv"), (3, 4)), math.nan),
        "s": "text",
        "none": None,
    }
    out = jsonable(x)
    assert out == {
        "1": [[1.5, None], [None, -2.0]],
        "n": 7,
        "f": 0.5,
        "b": True,
        "t": [1, [2.0, None]],
        "d": {"inner": {"where": "a/b.csv", "pair": [3, 4]}, "value": None},
        "s": "text",
        "none": None,
    }
    assert type(out["n"]) is int and type(out["f"]) is float and type(out["b"]) is bool
    json.dumps(out, allow_nan=False)  # plain JSON, nothing left that json cannot write
    # finite=False keeps inf and nan (a problem's settings may hold .inf)
    kept = jsonable({"v": (float("inf"), np.float64(-np.inf))}, finite=False)
    assert kept == {"v": [math.inf, -math.inf]}


def test_normalise_sorts_keys_and_compares_equal_after_a_file_round_trip(tmp_path: Path) -> None:
    fresh = {"b": (1, 2), "a": {"z": np.float64(0.1), "y": [np.int32(3)]}}
    n = normalise(fresh)
    assert list(n) == ["a", "b"] and list(n["a"]) == ["y", "z"]
    path = tmp_path / "s.json"
    write_json_atomic(path, fresh)
    assert normalise(json.loads(path.read_text())) == n
