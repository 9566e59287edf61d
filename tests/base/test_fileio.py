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

from tactile_nlp.base.fileio import (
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


# --------------------------------------------------------------------------------------------
# Staged outputs, output folders, the lock, input text
# --------------------------------------------------------------------------------------------


def test_staged_outputs_move_in_together_and_remove_what_the_run_did_not_make(tmp_path):
    from tactile_nlp.base.fileio import WRITTEN, staged_outputs

    out = tmp_path / "out"
    managed = ["result.json", "a.png", "b.png", "sub"]
    with staged_outputs(out, managed) as st:  # an earlier run: its b.png is recorded
        for name in ("result.json", "a.png", "b.png"):
            (st / name).write_text(f"old {name}")
    (out / "other.txt").write_text("old other.txt")
    order: list[str] = []
    real_replace = os.replace

    def spy(src, dst):  # noqa: ANN001, ANN202
        order.append(Path(dst).name)
        real_replace(src, dst)

    os.replace = spy
    try:
        with staged_outputs(out, managed, last="result.json") as st:
            (st / "result.json").write_text("new")
            (st / "a.png").write_text("new a")
            (st / "sub").mkdir()
            (st / "sub" / "x.txt").write_text("new x")
            assert st.parent == out and st.name.startswith(".partial-")
    finally:
        os.replace = real_replace
    assert [n for n in order if n != WRITTEN][-1] == "result.json"  # the done mark last
    assert {p.name: p.read_text() for p in out.iterdir() if p.is_file() and p.name != WRITTEN
            } == {"result.json": "new", "a.png": "new a", "other.txt": "old other.txt"}
    assert (out / "sub" / "x.txt").read_text() == "new x"
    assert not list(out.glob(".partial-*"))
    assert sorted(json.loads((out / WRITTEN).read_text())["files"]) == [
        "a.png", "result.json", "sub/x.txt"]


def test_staged_outputs_never_remove_a_file_the_tool_did_not_write(tmp_path):
    """A run that writes fewer files (--no-plots) removes the figures an earlier run wrote,
    never a user's file of the same name, nor one the user changed since."""
    from tactile_nlp.base.fileio import staged_outputs

    out = tmp_path / "out"
    out.mkdir()
    (out / "estimate.png").write_bytes(b"the user's own figure")
    managed = ["result.json", "estimate.png", "instants.png", "sub"]
    (out / "sub").mkdir()
    (out / "sub" / "notes.txt").write_text("the user's")
    with staged_outputs(out, managed) as st:
        (st / "result.json").write_text("new")
    assert (out / "estimate.png").read_bytes() == b"the user's own figure"
    assert (out / "sub" / "notes.txt").read_text() == "the user's"
    with staged_outputs(out, managed) as st:  # the tool's instants.png, then edited by hand
        (st / "instants.png").write_text("the tool's")
    (out / "instants.png").write_text("edited by the user")
    with staged_outputs(out, managed) as st:
        (st / "result.json").write_text("newer")
    assert (out / "instants.png").read_text() == "edited by the user"


def test_staged_outputs_change_nothing_when_the_run_fails(tmp_path):
    from tactile_nlp.base.fileio import staged_outputs

    out = tmp_path / "out"
    out.mkdir()
    (out / "result.json").write_text("old")
    for exc in (KeyboardInterrupt, ValueError):
        with pytest.raises(exc), staged_outputs(out, ["result.json", "a.png"]) as st:
            (st / "result.json").write_text("new")
            raise exc
    assert [p.name for p in out.iterdir()] == ["result.json"]
    assert (out / "result.json").read_text() == "old"


def test_a_killed_runs_staging_folder_is_removed_by_the_next_run(tmp_path):
    from tactile_nlp.base.fileio import staged_outputs

    out = tmp_path / "out"
    dead = out / ".partial-999999999-abc"  # no such process
    dead.mkdir(parents=True)
    (dead / "result.json").write_text("half")
    alive = out / f".partial-{os.getpid()}-def"  # this process: still running
    alive.mkdir()
    with staged_outputs(out) as st:
        (st / "x").write_text("x")
    assert not dead.exists() and alive.exists()


def test_the_commit_holds_signals_back(tmp_path):
    """A SIGINT during the moves is delivered after them: the run's files are all in."""
    import signal

    from tactile_nlp.base import interrupts
    from tactile_nlp.base.fileio import staged_outputs

    out = tmp_path / "out"
    real_replace = os.replace
    moved: list[str] = []

    def signal_during(src, dst):  # noqa: ANN001, ANN202
        if not moved:
            os.kill(os.getpid(), signal.SIGINT)
        real_replace(src, dst)
        moved.append(Path(dst).name)

    interrupts.reset()
    os.replace = signal_during
    try:
        with pytest.raises(interrupts.Interrupted), interrupts.handling():
            with staged_outputs(out, last="result.json") as st:
                for name in ("a", "b", "result.json"):
                    (st / name).write_text(name)
    finally:
        os.replace = real_replace
        interrupts.reset()
    from tactile_nlp.base.fileio import WRITTEN

    assert sorted(moved) == sorted(["a", "b", "result.json", WRITTEN])


def test_check_output_dir_names_what_is_wrong_and_creates_nothing(tmp_path, monkeypatch):
    import errno

    from tactile_nlp.base import fileio
    from tactile_nlp.base.fileio import OutputError, check_output_dir

    f = tmp_path / "f"
    f.write_text("x")
    assert check_output_dir(tmp_path / "new" / "deep") == tmp_path / "new" / "deep"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f"]  # nothing created
    with pytest.raises(OutputError, match=r"--out .*/f: is a file, not a folder"):
        check_output_dir(f)
    with pytest.raises(OutputError, match=r"cannot create it: .*/f is a file"):
        check_output_dir(f / "sub" / "deeper")
    for code, why in ((errno.EACCES, "permission denied"),
                      (errno.EROFS, "read-only file system"),
                      (errno.ENOSPC, "no space left")):
        def fail(folder, code=code):  # noqa: ANN001, ANN202
            raise OSError(code, "x")

        monkeypatch.setattr(fileio, "_create_probe_file", fail)
        with pytest.raises(OutputError, match=why):
            check_output_dir(tmp_path / "o", what="OUT")


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write into a read-only folder")
def test_check_output_dir_finds_a_folder_without_write_permission(tmp_path):
    from tactile_nlp.base.fileio import OutputError, check_output_dir

    ro = tmp_path / "ro"
    ro.mkdir(mode=0o555)
    try:
        with pytest.raises(OutputError, match="permission denied"):
            check_output_dir(ro / "out")
    finally:
        ro.chmod(0o755)


def test_exclusive_lock_refuses_a_second_holder_and_goes_with_it(tmp_path):
    import subprocess
    import sys

    from tactile_nlp.base.fileio import OutputError, exclusive_lock

    lock = tmp_path / ".logs" / "sweep.lock"
    holder = subprocess.Popen(
        [sys.executable, "-c",
         "import sys, time; from tactile_nlp.base.fileio import exclusive_lock\n"
         f"with exclusive_lock({str(lock)!r}):\n print('held', flush=True); time.sleep(60)"],
        stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline() == "held\n"
        with pytest.raises(OutputError, match=rf"another process \(pid {holder.pid}\)"):
            with exclusive_lock(lock, "a sweep", folder=tmp_path):
                pass
    finally:
        holder.kill()
        holder.wait()
    with exclusive_lock(lock):  # released when its holder died, however it died
        pass


def test_decode_text_accepts_a_bom_and_says_where_text_stops() -> None:
    from tactile_nlp.base.fileio import NotTextError, decode_text

    assert decode_text(b"\xef\xbb\xbfname: x\n") == "name: x\n"
    with pytest.raises(NotTextError, match="NUL byte at offset 8") as e:
        decode_text(b"a: 1\nb: \x00")
    assert e.value.line == 2
    with pytest.raises(NotTextError, match="byte 0xe9 at offset 11 .*Latin-1") as e:
        decode_text("a: 1\nb: caf\xe9".encode("latin-1"))
    assert e.value.line == 2
