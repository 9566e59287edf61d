"""tactile_nlp.output.uncertainty_figures: the band's geometry, its one display scale, the
figures; the solve's figures with the uncertainty (CLI end to end)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tactile_nlp.output import uncertainty_figures as P


def test_band_is_two_sigma_of_the_normal_offset(square):
    """Isotropic 1 mm^2 at every point: the band is the outline offset by +-2 mm; a point
    with 4 mm^2 along one edge's normal widens that edge's band towards it."""
    cov = np.tile(np.eye(2), (4, 1, 1))
    outer, inner = P.outline_band(np.asarray(square), cov)
    # every sample of the bottom edge (y = -50) moves to y = -52 and -48
    bottom = np.abs(outer[:, 1] + 52) < 1e-12
    assert bottom.sum() == P.SAMPLES_PER_EDGE
    np.testing.assert_allclose(inner[bottom, 1], -48.0)
    cov[1] = np.diag([1.0, 4.0])  # point (50, -50): y std 2 mm
    outer, _ = P.outline_band(np.asarray(square), cov)
    first = outer[:P.SAMPLES_PER_EDGE]  # the bottom edge from (-50, -50) to (50, -50)
    half = -50 - first[:, 1]
    np.testing.assert_allclose(half, 2 * (1 + np.linspace(0, 1, P.SAMPLES_PER_EDGE,
                                                          endpoint=False)))


def _legend_texts(monkeypatch) -> dict:  # noqa: ANN001
    """Every saved figure's legend entries and axis labels, by file name."""
    from pathlib import Path

    import matplotlib.figure

    texts: dict = {}
    real = matplotlib.figure.Figure.savefig

    def save(fig, path, *a, **k):  # noqa: ANN001, ANN202
        leg = [t.get_text() for ax in fig.axes if ax.get_legend() is not None
               for t in ax.get_legend().get_texts()]
        leg += [t.get_text() for lg in fig.legends for t in lg.get_texts()]
        texts[Path(path).name] = {"legend": leg, "ylabel": [ax.get_ylabel() for ax in fig.axes],
                                  "lines": [ln.get_ydata() for ax in fig.axes
                                            for ln in ax.get_lines()]}
        return real(fig, path, *a, **k)

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", save)
    return texts


def test_every_figure_draws_its_bands_at_the_one_declared_scale(square, tmp_path,
                                                                monkeypatch):
    """A thin band (2 sigma 0.02 mm) and a wide one (2 mm) in an instants figure, and a pose
    band: all drawn at style.BAND_SCALE (it used to be chosen panel by panel: x50 for the
    thin, x1 for the wide, under one legend; poses.png x1), each legend saying so with its
    widest half-width."""
    from tactile_nlp.output import figures, style

    texts = _legend_texts(monkeypatch)
    assert style.BAND_SCALE == 1.0 and style.band_note() == "true size"
    poses = np.zeros((2, 3))
    cov = {0: np.tile(np.eye(2) * 0.01**2, (4, 1, 1)), 1: np.tile(np.eye(2), (4, 1, 1))}
    contact = np.array([[-50.0, 0.0], [-50.0, 0.0]])
    for i, name in enumerate(("thin.png", "wide.png")):
        figures.plot_instant(tmp_path / name, i, contact, None, 5.0, np.asarray(square),
                             poses, None, None, shape_cov=cov)
    (thin,) = [t for t in texts["thin.png"]["legend"] if "±2σ" in t]
    (wide,) = [t for t in texts["wide.png"]["legend"] if "±2σ" in t]
    assert thin.endswith("(true size, widest ±0.02 mm)"), thin
    assert wide.endswith("(true size, widest ±2 mm)"), wide
    std = np.full((2, 3), 0.1)
    P.plot_pose_bands(tmp_path / "p.png", np.arange(2.0), poses, std)
    assert any(t.endswith("(true size)") for t in texts["p.png"]["legend"])


def test_pose_bands_without_truth_draw_the_estimated_trajectory(tmp_path, monkeypatch):
    """No truth: x, y and theta of the estimate against t with the band about them (it
    used to draw the band about zero alone); with the truth: the trajectory beside the
    truth, and the errors against the band about zero in a second column."""
    texts = _legend_texts(monkeypatch)
    t = np.arange(50.0)
    poses = np.column_stack([t, 2 * t, np.linspace(0, 1, 50)])
    std = np.column_stack([np.full(50, 0.1), np.full(50, 0.2), np.linspace(0, 0.01, 50)])
    out = P.plot_pose_bands(tmp_path / "p.png", t, poses, std, title="x")
    assert out.stat().st_size > 5000
    got = texts["p.png"]
    assert got["ylabel"] == ["estimated x (mm)", "estimated y (mm)", "estimated theta (deg)"]
    lines = got["lines"]
    for k, unit in enumerate((1.0, 1.0, 180 / np.pi)):
        assert any(np.allclose(y, poses[:, k] * unit) for y in lines)
    assert "estimate - truth" not in got["legend"]
    truth = poses + 0.05
    P.plot_pose_bands(tmp_path / "q.png", t, poses, std, errors=poses - truth,
                      true_poses=truth)
    got = texts["q.png"]
    assert got["ylabel"] == ["x (mm)", "x error (mm)", "y (mm)", "y error (mm)",
                             "theta (deg)", "theta error (deg)"]
    assert "truth" in got["legend"] and "estimate - truth" in got["legend"]
    assert any(np.allclose(y, -0.05) for y in got["lines"])


def test_solve_writes_the_uncertainty_and_its_figures(square_yaml, short_overrides, tmp_path):
    """tactile-nlp solve on the short noisy square: result.json's uncertainty, poses.png, and
    the band drawn into estimate.png (it differs from the same figure without it)."""
    from tactile_nlp.cli import main

    args = ["solve", str(square_yaml), "--set", "data.simulate.noise.contact_mm=0.5"]
    for o in short_overrides:
        args += ["--set", o]
    assert main(args + ["--out", str(tmp_path / "on")]) == 0
    rec = json.loads((tmp_path / "on" / "result.json").read_text())
    assert rec["uncertainty"]["method"] == "nullspace"
    assert len(rec["uncertainty"]["poses_std"]) == rec["n_timesteps"]
    assert (tmp_path / "on" / "poses.png").stat().st_size > 5000
    assert main(args + ["--set", "estimation.uncertainty.enabled=false",
                        "--out", str(tmp_path / "off")]) == 0
    assert "uncertainty" not in json.loads((tmp_path / "off" / "result.json").read_text())
    assert not (tmp_path / "off" / "poses.png").exists()
    on = (tmp_path / "on" / "estimate.png").read_bytes()
    assert on != (tmp_path / "off" / "estimate.png").read_bytes()


@pytest.mark.parametrize("scale", [1.0, 20.0])
def test_draw_shape_uncertainty_labels_its_magnification(square, scale):
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    try:
        P.draw_shape_uncertainty(ax, np.asarray(square), np.tile(np.eye(2), (4, 1, 1)),
                                 label="estimate ±2σ", scale=scale)
        labels = [p.get_label() for p in ax.patches]
        assert labels[0] == ("estimate ±2σ (true size, widest ±2 mm)" if scale == 1
                             else "estimate ±2σ (drawn x20, widest ±2 mm)")
        assert len(ax.patches) == 1 + 4  # the band and one ellipse a point
        w = ax.patches[1].width
        assert w == pytest.approx(4.0 * scale)  # 2 sigma each way, 1 mm std
    finally:
        plt.close(fig)


def test_a_point_on_a_straight_edge_draws_its_normal_offset_only():
    """A triangle with a control point mid-edge whose along-edge std is 8 mm (not
    identified) and normal std 0.1 mm: no ellipse there, a bar along the normal of 2 sigma
    each way; the corners keep their ellipses; nothing drawn beyond ``max_extent``."""
    import matplotlib.pyplot as plt

    pts = np.array([[0.0, 0.0], [60.0, 0.0], [120.0, 0.0], [60.0, 100.0]])
    cov = np.tile(np.eye(2) * 0.01, (4, 1, 1))
    cov[1] = np.diag([64.0, 0.01])  # along the edge (x): 8 mm; normal (y): 0.1 mm
    fig, ax = plt.subplots()
    try:
        P.draw_shape_uncertainty(ax, pts, cov, label="b", scale=10.0, max_extent=5.0)
        ellipses = [p for p in ax.patches if p.__class__.__name__ == "Ellipse"]
        assert len(ellipses) == 3  # the corners only
        assert max(e.width for e in ellipses) <= 2 * 5.0 + 1e-9
        (bar,) = ax.lines
        xy = bar.get_xydata()
        np.testing.assert_allclose(xy[:, 0], 60.0)  # along the normal (y), at the point
        np.testing.assert_allclose(np.sort(xy[:, 1]), [-2.0, 2.0])  # 2 sigma x10 = 2 mm
        band = ax.patches[0].get_xy()
        assert np.abs(band[:, 1]).min() >= 0 and band[:, 1].min() >= -5.0 - 1e-9
    finally:
        plt.close(fig)


def test_an_unidentified_corner_is_capped(square):
    """A corner whose ellipse would be wider than ``max_extent`` is drawn as its normal bar,
    clipped to ``max_extent``."""
    import matplotlib.pyplot as plt

    cov = np.tile(np.eye(2) * 400.0, (4, 1, 1))  # 20 mm std: 2 sigma 40 mm
    fig, ax = plt.subplots()
    try:
        P.draw_shape_uncertainty(ax, np.asarray(square), cov, max_extent=10.0)
        assert not [p for p in ax.patches if p.__class__.__name__ == "Ellipse"]
        for line in ax.lines:
            xy = line.get_xydata()
            assert np.linalg.norm(xy[1] - xy[0]) <= 20.0 + 1e-9
    finally:
        plt.close(fig)


def test_the_band_caption_says_what_the_band_holds_in_plain_words():
    """poses.png's caption: 2 standard deviations, how errors count, and which motion-model
    error the bands include, each named in words (no bare "x/y/theta %" list)."""
    from types import SimpleNamespace

    from tactile_nlp.output.uncertainty_figures import band_caption

    robust = SimpleNamespace(estimator="sandwich", block_knots=19,
                             motion_drift_pct=[-7.8, -7.6, -2.6],
                             propagated_noise={"motion_pct": 0.6}, motion_pct_source="data")
    text = band_caption(robust)
    assert text.startswith("band: 2 standard deviations, counting errors that persist over "
                           "19 knots; it includes a motion-model bias fitted to the data")
    assert "-7.8/-7.6/-2.6 %" in text and "0.6 % a step (estimated from the residuals)" in text
    plain = SimpleNamespace(estimator="plain", block_knots=1, motion_drift_pct=None,
                            propagated_noise={}, motion_pct_source="none")
    assert band_caption(plain) == ("band: 2 standard deviations for white sensor noise; the "
                                   "motion model taken as exact")


def test_the_caption_names_a_rig_level_and_the_bias_not_held():
    from types import SimpleNamespace

    from tactile_nlp.output.uncertainty_figures import band_caption

    unc = SimpleNamespace(estimator="long-run + rig model error", block_knots=7,
                          motion_drift_pct=None, propagated_noise={"motion_pct": 0.0},
                          motion_pct_source="none", model_error={"scale": {"x": 2.0}},
                          not_covered=["a bias, not in the bands: corner points ..."])
    text = band_caption(unc)
    assert text.startswith("band: 2 standard deviations, counting errors that persist over "
                           "7 knots (the residuals' long-run variance); it includes a "
                           "model-error level calibrated against reference poses")
    assert text.endswith("\nnot in the band: the corners' bias under contact noise and the "
                         "rotation bias it carries (result.json: uncertainty.not_covered)")
    unc.not_covered = ["a bias, small beside the bands: corner points ..."]  # noiseless job
    assert "not in the band" not in band_caption(unc)
    unc.not_covered = ["an error the same at every visit ..."]  # no corners (an ellipse)
    assert "not in the band" not in band_caption(unc)


def test_the_caption_names_the_long_run_variance():
    """Soft motion's robust bands (the residuals' long-run variance) say so in the caption."""
    from types import SimpleNamespace

    from tactile_nlp.output.uncertainty_figures import band_caption

    unc = SimpleNamespace(estimator="long-run", block_knots=7, motion_drift_pct=None,
                          propagated_noise={"motion_pct": 0.0}, motion_pct_source="none")
    assert band_caption(unc) == ("band: 2 standard deviations, counting errors that persist "
                                 "over 7 knots (the residuals' long-run variance)")


def test_the_pose_figure_states_its_caveat_and_which_applied():
    """poses.png's caption repeats the bands' main caveat (the data's noise, not the model's
    error) and says which case applied: a rig's level, a simulated log, the level switched
    off, or a recorded log with none."""
    from types import SimpleNamespace

    recorded = {"data": {"log": "robot.csv"}, "estimation": {"uncertainty": {
        "model_error": "profile"}}}
    plain = SimpleNamespace(model_error=None)
    text = P.band_caveat(plain, recorded)
    assert text.startswith("caveat: the band counts the data's noise, not the model's error:")
    assert "no model-error level widened it" in text and "too narrow" in text
    assert "simulated log" in P.band_caveat(plain, {"data": {"simulate": {"steps": 10}}})
    off = {"data": {"log": "x.csv"}, "estimation": {"uncertainty": {"model_error": "none"}}}
    assert P.band_caveat(plain, off).endswith("(estimation.uncertainty.model_error: none)")
    level = P.band_caveat(SimpleNamespace(model_error={"source": "p.yaml"}), recorded)
    assert "model-error level" in level and "widened it" in level and "not the" not in level


def test_the_time_axis_names_the_logs_unit_where_the_problem_gives_it():
    from tactile_nlp.config.online_settings import OnlineSpec

    log = {"data": {"log": "x.csv"}}
    assert P.time_axis_label({**log, "online": {"time_unit_s": 1.0}}) == "t (s)"
    assert P.time_axis_label({**log, "online": {"time_unit_s": 0.001}}) == "t (ms)"
    assert "0.01 s each" in P.time_axis_label({**log, "online": {"time_unit_s": 0.01}})
    default = {**log, "online": {"time_unit_s": OnlineSpec().time_unit_s}}
    assert P.time_axis_label(default).startswith("t (the log's t, its unit not given")
    assert P.time_axis_label(None).startswith("t (the log's t")
    assert P.time_axis_label({"data": {"simulate": {}}}) == "t (samples of the simulated push)"
