"""The tracker as C (tactile_nlp.export.tracker): the C program's updates equal the Python
tracker's, the compiled library serves the Python tracker, other structures and contact
gaps are refused."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from tactile_nlp.cli import main
from tactile_nlp.config.problem import load_problem
from tactile_nlp.estimate.pipeline import load_data
from tactile_nlp.export.codegen import CodegenError
from tactile_nlp.export.tracker import compiled_functions, interval_steps_function, run_driver
from tactile_nlp.nlp.formulation import prepare_data
from tactile_nlp.online.replay import final_metrics, replay
from tactile_nlp.online.tracker import Tracker

SMALL = ["data.simulate.steps=2500", "data.simulate.step_mm=0.4", "estimation.subsample=10",
         "online.window_knots=10"]


def _table(path: Path) -> np.ndarray:
    return np.genfromtxt(path, delimiter=",", names=True)


@pytest.fixture(scope="module")
def exported(square_yaml, tmp_path_factory) -> Path:
    if not any(shutil.which(c) for c in ("cc", "gcc", "clang")):
        pytest.skip("no C compiler")
    out = tmp_path_factory.mktemp("tracker")
    # -O0: the same C code compiled in a third of the time of the default -O1 (no fast-math
    # at either: the same arithmetic)
    args = ["export-tracker", str(square_yaml), "--out", str(out), "--opt=-O0"]
    for s in SMALL:
        args += ["--set", s]
    assert main(args) == 0
    return out


def test_the_c_tracker_gives_the_python_trackers_estimates(exported: Path, tmp_path: Path):
    manifest = json.loads((exported / "manifest.json").read_text())
    assert manifest["kind"] == "tracker" and manifest["structure"]["n_knots"] == 10
    assert manifest["opt"] == "-O0"
    c = _table(run_driver(exported, tmp_path / "out"))
    py = _table(exported / "reference" / "track.csv")
    assert len(c) == len(py) == manifest["start"]["samples_after"] // 10 > 50
    np.testing.assert_array_equal(c["knot"], py["knot"])
    np.testing.assert_array_equal(c["iterations"], py["iterations"])
    cols = ["x", "y", "theta", "c"] + [f"s{i}_{a}" for i in range(8) for a in "xy"]
    diff = max(np.max(np.abs(c[k] - py[k])) for k in cols)
    assert diff < 1e-6  # mm, rad (measured: 0: the same functions, the same loop)


@pytest.mark.slow  # 7-13 s: the default suite keeps the cheaper tests of this path
def test_the_compiled_library_serves_the_python_tracker(exported: Path, square_yaml):
    problem = load_problem(square_yaml, SMALL)
    log, truth, _ = load_data(problem)
    plain, fast = Tracker(problem), Tracker(problem, compiled=compiled_functions(exported))
    replay(plain, log)
    replay(fast, log)
    np.testing.assert_allclose(fast.knot_poses(), plain.knot_poses(), atol=1e-6)
    g = [final_metrics(t, truth.vertices, truth.poses[t.knot_rows()])["G_mm"]
         for t in (plain, fast)]
    assert g[1] == pytest.approx(g[0], abs=1e-6)


def test_another_structure_or_a_batch_export_is_refused(exported: Path, square_yaml,
                                                        tmp_path: Path):
    other = load_problem(square_yaml, SMALL + ["online.window_knots=12"])
    with pytest.raises(CodegenError, match="n_knots"):
        Tracker(other, compiled=compiled_functions(exported))
    batch = json.loads((exported / "manifest.json").read_text())
    batch.pop("kind")  # a whole, valid manifest, but of the batch NLP's export
    (tmp_path / "manifest.json").write_text(json.dumps(batch))
    with pytest.raises(CodegenError, match="not of the tracker"):
        compiled_functions(tmp_path)


def test_the_c_tracker_stops_at_a_contact_gap(exported: Path, tmp_path: Path):
    lines = (exported / "samples.csv").read_text().splitlines()
    head, rows = lines[0], lines[1:]
    cells = rows[30].split(",")
    cells[0] = repr(float(cells[0]) + 50.0)  # t jumps: a contact gap
    gap = [head] + rows[:30] + [",".join(cells)]
    (tmp_path / "samples.csv").write_text("\n".join(gap) + "\n")
    proc = subprocess.run([str(exported / "tactile_track"), str(exported / "start"),
                           str(tmp_path / "samples.csv"), str(tmp_path / "out")],
                          capture_output=True, text=True)
    assert proc.returncode == 2 and "contact gap" in proc.stderr and "line 32" in proc.stderr
    # no partial result: the updates before the gap are not left as out/track.csv, and an
    # earlier run's track.csv stays as it was
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == []
    (tmp_path / "out" / "track.csv").write_text("earlier\n")
    subprocess.run([str(exported / "tactile_track"), str(exported / "start"),
                    str(tmp_path / "samples.csv"), str(tmp_path / "out")], capture_output=True)
    assert (tmp_path / "out" / "track.csv").read_text() == "earlier\n"
    assert not (tmp_path / "out" / "track.csv.partial").exists()


def test_the_export_says_where_the_c_tracker_will_stop(exported: Path):
    """The export's own samples: where the C program refuses one (a gap), the manifest and
    the export's warning say so (the new user's hexagon log: line 65, 20 samples missing);
    the square's samples have none."""
    from types import SimpleNamespace

    from tactile_nlp.export.tracker import c_refusal

    assert json.loads((exported / "manifest.json").read_text())["c_stops_at"] is None
    rows = [SimpleNamespace(t=0.004 * k) for k in range(1, 100) if not 60 <= k < 80]
    stop = c_refusal(rows, 0.0, 0.004, 5)
    assert stop["line"] == 61 and "20 samples missing" in stop["why"]
    assert stop["t"] == pytest.approx(0.32) and stop["after"] == pytest.approx(0.236)
    assert c_refusal(rows[:59], 0.0, 0.004, 5) is None
    jitter = [SimpleNamespace(t=t) for t in (1.0, 2.0, 3.5, 4.5)]
    assert "a spacing of 1.5 periods" in c_refusal(jitter, 0.0, 1.0, 5)["why"]


def test_interval_steps_are_prepare_datas(square_log):
    log, _ = square_log(300)
    data = prepare_data(log, 25)
    f = interval_steps_function(25)
    for j in (0, 5, 10):
        a, b = 25 * j, 25 * (j + 1)
        steps = np.asarray(f(log.contact[a:b], log.normal[a:b + 1], log.probe[a:b + 1])).ravel()
        np.testing.assert_allclose(steps, data.steps[j].ravel(), rtol=1e-14, atol=1e-14)


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


def test_a_changed_tracker_library_is_refused_before_it_is_loaded(exported: Path,
                                                                   tmp_path: Path):
    from tactile_nlp.export.tracker import LIBRARY

    manifest = json.loads((exported / "manifest.json").read_text())
    lib = (exported / LIBRARY).read_bytes()
    assert manifest["files"][LIBRARY]["bytes"] == len(lib)
    copy = tmp_path / "copy"
    shutil.copytree(exported, copy)
    flipped = bytearray(lib)
    flipped[len(lib) // 2] ^= 0x01  # one bit: the ELF structure is whole, the code is not
    (copy / LIBRARY).write_bytes(bytes(flipped))
    with pytest.raises(CodegenError, match="differs from the library the export compiled"):
        compiled_functions(copy)
    (copy / LIBRARY).write_bytes(lib[:4096])
    with pytest.raises(CodegenError, match="damaged"):
        compiled_functions(copy)


def test_an_interrupted_export_tracker_leaves_the_earlier_export(exported: Path, square_yaml,
                                                                 tmp_path: Path, monkeypatch,
                                                                 capsys):
    """It wrote into --out as it went: a SIGINT left start/ of a new run beside an old
    samples.csv ("start/x.txt: expected 76 numbers, found 46")."""
    from tactile_nlp.base import interrupts
    from tactile_nlp.export import tracker as track_export

    out = tmp_path / "out"
    shutil.copytree(exported, out)
    before = _snapshot(out)

    def interrupted(*args, **kw):  # noqa: ANN002, ANN003, ANN202
        interrupts.raise_interrupt(2)  # SIGINT, as the handler raises it

    monkeypatch.setattr(track_export, "reference_rows", interrupted)
    args = ["export-tracker", str(square_yaml), "--out", str(out), "--inputs-only"]
    for s in SMALL + ["online.window_knots=12"]:  # another export's files
        args += ["--set", s]
    with pytest.raises(interrupts.Interrupted) as e:  # in-process: the caller is interrupted
        main(args)
    assert e.value.exit_code == 130
    assert "interrupted by SIGINT" in capsys.readouterr().err
    assert _snapshot(out) == before and not list(out.glob(".partial-*"))


def test_the_c_tracker_reads_dropouts_and_losses_as_python(exported: Path, square_yaml,
                                                          tmp_path: Path):
    """A log with absent rows, rows without contact and a loss after the start-up: the C
    program bridges and holds them as the Python tracker does (the same estimates). The
    log's export generates the same C sources as the module's export (the same structure),
    so the module's compiled library and program are that export's. Its c is known at
    c_scale 0.7, not 1 (a parameter, so the same sources): the C program ties c to 0.7 x
    c(shape) of its shape as Python does (one that left c_scale out would tie it to 1 x
    c(shape) and move every pose)."""
    from tactile_nlp.data.contact_log import ContactLog, save_csv
    from tactile_nlp.export.tracker import DRIVER, GENERATED, LIBRARY
    from tactile_nlp.model.mechanics import limit_surface_c

    log, _, _ = load_data(load_problem(square_yaml, SMALL))
    n = len(log)
    on = np.ones(n, dtype=bool)
    on[[2105, 2106, 2300]] = False  # dropouts of rows present without contact
    on[2200:2212] = False  # a loss: the probe backs off 3 mm
    probe = log.probe.copy()
    probe[2200:2212] += 3.0 * log.normal[2199]
    contact, normal = log.contact.copy(), log.normal.copy()
    contact[~on] = normal[~on] = np.nan
    keep = np.ones(n, dtype=bool)
    keep[[1950, 2010, 2011, 2012, 2400]] = False  # absent rows: single and a burst
    doctored = ContactLog(log.t[keep], probe[keep], contact[keep], normal[keep],
                          log.true_pose[keep], in_contact=on[keep])
    save_csv(doctored, tmp_path / "log.csv")
    (tmp_path / "p.yaml").write_text(
        "object: {polygon: [[-50, -50], [50, -50], [50, 50], [-50, 50]]}\n"
        "probe: {radius: 5.0}\ndata: {log: log.csv}\n"
        "estimation: {subsample: 10, physics: {c: known, c_scale: 0.7, mu_c: known}}\n"
        "online: {window_knots: 10}\n")
    out = tmp_path / "export"
    assert main(["export-tracker", str(tmp_path / "p.yaml"), "--out", str(out),
                 "--inputs-only"]) == 0
    for name in (f"{GENERATED}.c", f"{GENERATED}.h", "tactile_track.h", f"{DRIVER}.c"):
        assert (out / name).read_bytes() == (exported / name).read_bytes(), name
    for name in (LIBRARY, DRIVER):
        shutil.copy2(exported / name, out / name)
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["start"]["sample"] < 1900  # the faults come after the start-up
    c = _table(run_driver(out, tmp_path / "out"))
    py = _table(out / "reference" / "track.csv")
    assert len(c) == len(py) > 50
    np.testing.assert_array_equal(c["knot"], py["knot"])
    cols = ["x", "y", "theta", "c"] + [f"s{i}_{a}" for i in range(8) for a in "xy"]
    assert max(np.max(np.abs(c[k] - py[k])) for k in cols) < 1e-6  # mm, rad
    for row in c[:: max(1, len(c) // 5)]:  # c = the believed c_scale x c(shape)
        shape = np.array([[row[f"s{i}_x"], row[f"s{i}_y"]] for i in range(8)])
        assert abs(row["c"] - 0.7 * float(limit_surface_c(shape))) < 1e-3 * row["c"], row["c"]


def test_a_log_whose_stamps_jitter_is_refused_before_the_start_up_solve(
        square_yaml, tmp_path: Path, monkeypatch) -> None:
    """A rough engine log (stamps jittered by up to 0.45 period): the export refused it,
    exit 2, but only after the start-up batch's solve (49 s); the stream's counting had
    switched to the lattice at row 44. Now refused before any solve, with the same reason."""
    from tactile_nlp.data.contact_log import save_csv
    from tactile_nlp.export.tracker import export_tracker

    log, _, _ = load_data(load_problem(square_yaml, SMALL))
    jittered = log.t + 0.48 * np.median(np.diff(log.t)) * (np.arange(len(log)) % 2)
    save_csv(type(log)(**{**vars(log), "t": jittered}), tmp_path / "jitter.csv")
    problem = load_problem(square_yaml, [*SMALL, "data.simulate=null",
                                         f"data.log={tmp_path / 'jitter.csv'}"])

    def no_solve(self, *a, **k):  # noqa: ANN001, ANN002, ANN003, ANN202
        raise AssertionError("solved before refusing")

    monkeypatch.setattr(Tracker, "solve", no_solve)
    with pytest.raises(CodegenError, match="stamps jitter by more than 0.45 period"):
        export_tracker(problem, tmp_path / "x", compile_code=False)


def test_mode_p_is_refused_with_its_reason(square_yaml, tmp_path: Path) -> None:
    """Mode P (a real push's import) has no start-up to hand over and holds the outline and
    the first pose, which the C program's arrival cost and bounds do not: exit 2 with the
    reason (it raised an IndexError: exit 1)."""
    args = ["export-tracker", str(square_yaml), "--out", str(tmp_path / "x"), "--opt=-O0",
            "--set", "estimation.mode=P", "--set", "estimation.initial_guess.pose=[0, 0, 0]"]
    for s in SMALL:
        args += ["--set", s]
    assert main(args) == 2
    problem = load_problem(square_yaml, [*SMALL, "estimation.mode=P"])
    with pytest.raises(CodegenError, match="mode PS only .*mode is P.*track"):
        from tactile_nlp.export.tracker import export_tracker

        export_tracker(problem, tmp_path / "y")
