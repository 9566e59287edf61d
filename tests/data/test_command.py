"""``tactile-nlp import mit-push``: interrupts, hostile output folders, and every shape of the
real dataset importing to a problem that loads (a non-convex butterfly in mode P
included) when the shared folder is there."""

from __future__ import annotations

import signal
from pathlib import Path

import pytest
from mit_synthetic import shared_dir

from tactile_nlp.cli import main
from tactile_nlp.config.problem import load_problem
from tactile_nlp.model.geometry import reflex_vertices


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


@pytest.mark.skipif(not Path("/proc/self/wchan").exists(), reason="needs Linux /proc")
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_interrupted_import_keeps_the_earlier_import(push, cli_run, full_pipe, tmp_path,
                                                     signum):
    """The signal comes when the import is done reading and about to write (its stderr a
    full pipe: it waits to print what it found, a known point)."""
    out = tmp_path / "imported"
    out.mkdir()
    for name in ("contacts.csv", "problem.yaml"):
        (out / name).write_text(f"{name} of an earlier import\n")
    before = _snapshot(out)
    pipe = full_pipe()
    run = cli_run(["import", "mit-push", push.h5, "--out", out], stderr=pipe.w)
    run.wait_until(lambda: "pipe_write" in run.wchan(), "blocked printing what it found")
    run.signal(signum)
    read = pipe.drain()
    code = run.proc.wait(timeout=60)
    err = read().decode()
    assert code == 128 + signum, err
    assert "Traceback" not in err and f"interrupted by {signal.Signals(signum).name}" in err
    assert _snapshot(out) == before


@pytest.mark.parametrize("where", ["a file", "under a file"])
def test_an_unwritable_out_is_refused_before_the_import(push, tmp_path, capsys, monkeypatch,
                                                        where):
    from tactile_nlp.commands import import_data as command

    monkeypatch.setattr(command, "import_push", lambda *a: pytest.fail("the import ran"))
    f = tmp_path / "taken"
    f.write_text("x")
    out = f if where == "a file" else f / "sub"
    assert main(["import", "mit-push", str(push.h5), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"--out {out}:" in err and "Traceback" not in err


MIT = shared_dir() / "data" / "mit-push"


@pytest.mark.skipif(not (MIT / "h5").is_dir(), reason=f"{MIT} (the shared MIT data) is absent")
def test_one_push_of_every_real_shape_imports_and_loads(tmp_path):
    """The plausibility bounds and the polygon rules refuse none of the real outlines; the
    butterfly is not convex and is accepted as the known shape of its log (mode P)."""
    shapes: dict[str, Path] = {}
    for f in sorted((MIT / "h5").glob("*.h5")):
        shapes.setdefault(f.name.split("shape=")[1].split("_")[0], f)
    assert {"butter", "hex"} <= set(shapes)
    for shape, f in shapes.items():
        out = tmp_path / shape
        contacts = ["--contacts", "vicon"] if shape == "rect1" else []  # frozen force
        assert main(["import", "mit-push", str(f), *contacts, "--out", str(out)]) == 0, shape
        problem = load_problem(out / "problem.yaml")
        concave = len(reflex_vertices(problem.object.raw_vertices())) > 0
        assert concave == (shape == "butter"), shape
    assert main(["solve", str(tmp_path / "hex" / "problem.yaml"), "--out",
                 str(tmp_path / "hex" / "solve"), "--no-plots"]) in (0, 3)


# --------------------------------------------------------------------------------------------
# The importer's checks of its arguments
# --------------------------------------------------------------------------------------------


def test_a_missing_push_file_is_reported_as_missing(tmp_path, capsys):
    """Not as "outline file not found" nor "no 'shape=' field in the file name"."""
    for name in ("motion_surface=abs_shape=hex_a=0_v=10_i=0.000_s=0.500_t=0.000.h5",
                 "nothing.h5"):
        missing = tmp_path / "h5" / name
        assert main(["import", "mit-push", str(missing), "--out", str(tmp_path / "o")]) == 2
        err = capsys.readouterr().err
        assert f"{missing}: no such push file" in err, err
        assert "outline" not in err and "shape=" not in err.replace(str(missing), "")


def test_an_outline_of_another_shape_is_refused(push, tmp_path, capsys):
    import shutil

    other = tmp_path / "shapes" / "ellip1_ext.npy"  # the dataset's name of another shape
    shutil.copy(push.shape, other)
    assert main(["import", "mit-push", str(push.h5), "--shape-file", str(other),
                 "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert (f"{other}: the outline of shape 'ellip1', but {push.h5.name} is a push of shape "
            "'sq': give sq_ext.npy") in err
    assert not (tmp_path / "o").exists()
    mine = tmp_path / "my_outline.npy"  # a user's own file name: taken as given
    shutil.copy(push.shape, mine)
    assert main(["import", "mit-push", str(push.h5), "--shape-file", str(mine),
                 "--out", str(tmp_path / "o")]) == 0
    capsys.readouterr()
    gone = tmp_path / "gone_ext.npy"
    assert main(["import", "mit-push", str(push.h5), "--shape-file", str(gone),
                 "--out", str(tmp_path / "o")]) == 2
    assert f"{gone}: no such outline file (--shape-file)" in capsys.readouterr().err


@pytest.mark.parametrize(("option", "value", "expect"), [
    ("--mu-c", "50", "argument --mu-c: expected a non-negative number <= 2, got '50'"),
    ("--mu-c", "nan", "argument --mu-c: expected a non-negative number <= 2, got 'nan'"),
    ("--outline-yaw-offset-deg", "nan",
     "argument --outline-yaw-offset-deg: expected a finite number, got 'nan'"),
    ("--outline-yaw-offset-deg", "inf",
     "argument --outline-yaw-offset-deg: expected a finite number, got 'inf'"),
])
def test_bad_importer_numbers_are_named_by_their_option(push, tmp_path, capsys, option, value,
                                                        expect):
    """--mu-c 50 was reported as friction.mu_s; a nan yaw offset was accepted."""
    with pytest.raises(SystemExit) as exc:
        main(["import", "mit-push", str(push.h5), f"{option}={value}",
              "--out", str(tmp_path / "o")])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert expect in err and "mu_s" not in err
