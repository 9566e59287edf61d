"""``tactile-nlp import mit-push``: interrupts, hostile output folders, and every shape of the
real dataset importing to a problem that loads (a non-convex butterfly in mode P
included) when the shared folder is there."""

from __future__ import annotations

import signal
from pathlib import Path

import pytest
from mit_synthetic import shared_dir

from tactile_nlp.cli import main
from tactile_nlp.geometry import reflex_vertices
from tactile_nlp.problem import load_problem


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
    from tactile_nlp.importers import command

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
