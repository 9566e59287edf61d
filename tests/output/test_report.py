"""report: what a solve writes, and that it imports matplotlib only to draw."""

from __future__ import annotations


def test_nothing_imports_matplotlib_until_a_figure_is_drawn(tmp_path):
    """Importing the modules and a whole solve with --no-plots, in a fresh interpreter,
    leave matplotlib unimported (it costs a solve, sweep worker or bench ~0.5 s)."""
    import subprocess
    import sys
    from pathlib import Path

    square = Path(__file__).resolve().parents[2] / "problems" / "square.yaml"
    code = f"""
import sys
import tactile_nlp.output.report, tactile_nlp.estimate.pipeline, tactile_nlp.sweep
import tactile_nlp.bench.runner
from tactile_nlp.cli import main
assert "matplotlib" not in sys.modules, "on import"
rc = main(["solve", {str(square)!r}, "--out", {str(tmp_path / "s")!r}, "--no-plots",
           "--set", "data.simulate.steps=300", "--set", "estimation.subsample=10"])
assert rc in (0, 3), rc
assert "matplotlib" not in sys.modules, "by the solve"
"""
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert (tmp_path / "s" / "result.json").exists()
    assert not (tmp_path / "s" / "estimate.png").exists()


def test_guess_poses_follow_the_estimate_knots():
    """A coarse stage's guess (on its own knots) is interpolated onto the estimate's knots;
    a guess on the estimate's knots is used as it is."""
    from types import SimpleNamespace

    import numpy as np

    from tactile_nlp.estimate.initial_guess import GuessResult
    from tactile_nlp.output.report import guess_poses_at_knots

    coarse = np.array([0, 10, 20])
    poses = np.array([[0.0, 0.0, 0.0], [10.0, -5.0, 0.5], [20.0, -10.0, 1.0]])
    guess = GuessResult(shape=np.zeros((4, 2)), poses=poses, knots=coarse)
    fine = SimpleNamespace(guess=guess, knots=np.arange(0, 21, 5))
    np.testing.assert_allclose(
        guess_poses_at_knots(fine),
        [[0, 0, 0], [5, -2.5, 0.25], [10, -5, 0.5], [15, -7.5, 0.75], [20, -10, 1.0]],
    )
    same = SimpleNamespace(guess=guess, knots=coarse)
    assert guess_poses_at_knots(same) is poses


def _tiny_estimate():
    from tactile_nlp.config.problem import load_problem
    from tactile_nlp.estimate.pipeline import estimate, load_data, summary

    square = __import__("pathlib").Path(__file__).resolve().parents[2] / "problems" / "square.yaml"
    problem = load_problem(square, ["data.simulate.steps=600", "estimation.subsample=10",
                                    "estimation.mode=P"])
    log, truth, _ = load_data(problem)
    result = estimate(problem, log, truth)
    return summary(problem, result, 1.0), result, log, truth


def _files(folder):
    """The folder's files, without the record of what the tool wrote (fileio.WRITTEN)."""
    from tactile_nlp.base.fileio import WRITTEN

    return {p.name: p.read_bytes() for p in folder.iterdir() if p.name != WRITTEN}


def test_an_interrupt_while_drawing_keeps_the_earlier_result_whole(tmp_path, monkeypatch):
    """The issue: result.json was written first, then the figures; an interrupt or error
    while drawing left a new result.json beside the old PNGs."""
    import pytest

    from tactile_nlp.output import figures as plotting
    from tactile_nlp.output.report import write_estimate

    info, result, log, truth = _tiny_estimate()
    out = tmp_path / "out"
    write_estimate(out, info, result, log, truth, 5.0, plots=True)
    before = _files(out)
    assert sorted(before) == ["estimate.png", "initial_guess.png", "instants.png", "poses.csv",
                              "poses.png", "result.json"]  # poses.png: the 2-sigma bands

    def stop(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(plotting, "plot_instants", stop)  # a figure after result.json
    changed = {**info, "cost": 123.0}
    with pytest.raises(KeyboardInterrupt):
        write_estimate(out, changed, result, log, truth, 5.0, plots=True)
    assert _files(out) == before and not list(out.glob(".partial-*"))


def test_a_run_without_figures_removes_the_earlier_figures(tmp_path):
    from tactile_nlp.output.report import write_estimate

    info, result, log, truth = _tiny_estimate()
    out = tmp_path / "out"
    write_estimate(out, info, result, log, truth, 5.0, plots=True)
    (out / "notes.txt").write_text("mine")  # not a solve's file: left alone
    files = write_estimate(out, info, result, log, truth, 5.0, plots=False)
    assert [f.name for f in files] == ["result.json", "poses.csv"]
    assert sorted(_files(out)) == ["notes.txt", "poses.csv", "result.json"]


def test_the_figures_of_a_failed_solve_say_so(tmp_path, monkeypatch):
    """A failed solve's (exit 3) figures carry a red top line with the reason; a successful
    solve's none (someone who opens only the PNGs of a failed solve would trust them)."""
    import matplotlib.pyplot as plt

    from tactile_nlp.output import style
    from tactile_nlp.output.report import write_estimate

    marked = {}
    save = style.save_figure

    def spy(fig, path):  # noqa: ANN001, ANN202
        out = save(fig, path)
        marked[out.name] = [t.get_text() for t in fig.texts if t.get_color() == "red"]
        return out

    monkeypatch.setattr(style, "save_figure", spy)
    for mod in ("figures", "uncertainty_figures"):
        monkeypatch.setattr(f"tactile_nlp.output.{mod}.save_figure", spy, raising=False)
    info, result, log, truth = _tiny_estimate()
    write_estimate(tmp_path / "ok", {**info, "failure": None}, result, log, truth, 5.0,
                   plots=True)
    assert sorted(marked) == ["estimate.png", "initial_guess.png", "instants.png", "poses.png"]
    assert all(v == [] for v in marked.values()), marked
    marked.clear()
    failed = {**info, "failure": "implausible estimate: by knot 21 the estimate has turned"}
    write_estimate(tmp_path / "bad", failed, result, log, truth, 5.0, plots=True)
    assert len(marked) == 4 and all(
        len(v) == 1 and v[0].startswith("NO SUCCESS (exit 3): implausible estimate")
        for v in marked.values())
    assert not plt.get_fignums()


def test_poses_csv_numbers_read_back_in_their_shortest_form(tmp_path):
    """t stamped 0.004 s a sample reads 0.04, not 0.040000000000000001; every number reads
    back exactly; knot 0..K-1, the log row last."""
    from types import SimpleNamespace

    import numpy as np

    from tactile_nlp.output.report import write_poses_csv

    t = 0.004 * np.arange(20)
    poses = np.column_stack([np.linspace(0, 1, 4) / 3, np.ones(4), [0.0, 0.1, -0.2, 1e-20]])
    result = SimpleNamespace(knots=np.array([0, 5, 10, 15]), poses=poses)
    write_poses_csv(tmp_path / "poses.csv", result, SimpleNamespace(t=t))
    lines = (tmp_path / "poses.csv").read_text().splitlines()
    assert lines[0] == "knot,t,x,y,theta,sample"
    assert lines[2].startswith("1,0.02,0.1111111111111111,1,0.1,5")
    back = np.loadtxt(tmp_path / "poses.csv", delimiter=",", skiprows=1)
    assert np.array_equal(back[:, 1], t[result.knots]) and np.array_equal(back[:, 2:5], poses)
    assert np.array_equal(back[:, 0], np.arange(4)) and np.array_equal(back[:, 5], result.knots)


def test_poses_png_draws_the_log_truth_without_an_outline(tmp_path, monkeypatch):
    """A log with true_* columns and a problem without the outline: no G, but the pose
    errors against the bands need the true poses only, so poses.png draws them."""
    import numpy as np

    from tactile_nlp.output import uncertainty_figures as UF
    from tactile_nlp.output.report import write_estimate

    seen = {}
    real = UF.plot_pose_bands

    def spy(path, t, poses, std, errors=None, true_poses=None, **kw):  # noqa: ANN001, ANN202
        seen.update(errors=errors, true=true_poses, title=kw.get("title", ""))
        return real(path, t, poses, std, errors, true_poses, **kw)

    monkeypatch.setattr(UF, "plot_pose_bands", spy)
    info, result, log, truth = _tiny_estimate()
    assert log.true_pose is not None
    write_estimate(tmp_path / "o", {**info, "failure": None}, result, log, None, 5.0,
                   plots=True)
    assert seen["errors"] is not None and "their errors" in seen["title"]
    # the title gives the figures a reader judges the push by (result.json's metrics)
    m = info["metrics"]
    assert (f"(pose RMSE {m['translation_rmse_mm']:.2f} mm / {m['rotation_rmse_deg']:.2f} deg)"
            in seen["title"])
    np.testing.assert_allclose(seen["errors"], result.poses - seen["true"])
    assert np.max(np.abs(seen["errors"][:, :2])) < 5.0  # the truth, in the estimate's gauge
