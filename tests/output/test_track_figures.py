"""track.png's outline panels are framed on the outlines, not on a start-up band that can
be hundreds of mm wide (which the panel's title then states)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from tactile_nlp.output import track_figures  # noqa: E402
from tactile_nlp.output.track_figures import Instant, plot_track  # noqa: E402

SQUARE = np.array([[-50.0, -50.0], [50.0, -50.0], [50.0, 50.0], [-50.0, 50.0]])


def test_the_view_frames_the_outlines_with_a_margin():
    fig, ax = plt.subplots()
    half = track_figures._view(ax, SQUARE)
    plt.close(fig)
    assert 50 < half < 80
    assert ax.get_xlim() == (-half, half) and ax.get_ylim() == (-half, half)


def test_a_band_wider_than_the_view_is_said_in_the_title(tmp_path, monkeypatch):
    titles: list[list[str]] = []
    circles: list[list[int]] = []

    def keep(fig, path):  # noqa: ANN001, ANN202
        titles.append([a.get_title() for a in fig.axes])
        circles.append([len(a.patches) for a in fig.axes[3:]])
        lims = [a.get_xlim() for a in fig.axes[3:]]
        assert all(hi - lo < 300 for lo, hi in lims), lims  # not +-1500 mm
        plt.close(fig)
        return path

    monkeypatch.setattr("tactile_nlp.output.style.save_figure", keep)
    wide = [Instant(0.1 * i, 5.0, "start-up", SQUARE, np.zeros(3), 78.0, np.zeros(3),
                    np.full(4, 300.0)) for i in range(9)]
    narrow = [Instant(1 + 0.1 * i, 5.0, "tracking", SQUARE, np.zeros(3), 0.2, np.zeros(3),
                      np.full(4, 0.5)) for i in range(9)]
    plot_track(tmp_path / "track.png", wide + narrow, SQUARE, n_shapes=4)
    panels = [t.replace("\n", " ") for t in titles[0][3:]]
    assert len(panels) == 4 and "start-up" in panels[0] and "tracking" in panels[-1], panels
    assert "2 sd up to 600 mm" in panels[0] and "2 sd up to" not in panels[-1]
    # said, not drawn: circles wider than the view would paint the panel over
    assert circles[0][0] == 0 and circles[0][-1] == 4, circles


def test_the_top_panel_is_titled_by_what_it_draws(tmp_path, monkeypatch):
    """Without a true outline there is no G: the panel draws the band only and says so,
    not "G ... and the band"; with one it keeps the G title. The time axis names its clock."""
    seen: list[tuple[str, str]] = []

    def keep(fig, path):  # noqa: ANN001, ANN202
        seen.append((fig.axes[0].get_title().replace("\n", " "), fig.axes[0].get_xlabel()))
        plt.close(fig)
        return path

    monkeypatch.setattr("tactile_nlp.output.style.save_figure", keep)
    run = [Instant(0.1 * i, 5.0, "tracking", SQUARE, np.zeros(3), None, None,
                   np.full(4, 0.5)) for i in range(9)]
    plot_track(tmp_path / "a.png", run, None, n_shapes=4)
    with_g = [Instant(0.1 * i, 5.0, "tracking", SQUARE, np.zeros(3), 0.3, np.zeros(3),
                      np.full(4, 0.5)) for i in range(9)]
    plot_track(tmp_path / "b.png", with_g, SQUARE, n_shapes=4)
    (none_title, clock), (g_title, _) = seen
    assert not none_title.startswith("G") and "no G" in none_title, none_title
    assert g_title.startswith("G (the shape now") and g_title.endswith("and the band")
    assert "replay's clock" in clock and "online.time_unit_s" in clock
    # G without a band (mode P: no shape band): the title names no band
    no_band = [Instant(0.1 * i, 5.0, "tracking", SQUARE, np.zeros(3), 0.3, np.zeros(3),
                       None) for i in range(9)]
    plot_track(tmp_path / "c.png", no_band, SQUARE, n_shapes=4)
    assert seen[-1][0].startswith("G (the shape now") and "band" not in seen[-1][0]


def test_a_pose_band_is_drawn_where_no_shape_band_is_published(tmp_path, monkeypatch):
    """Mode P publishes only the newest pose's band (track.csv x_sd, y_sd, theta_sd): the
    top panel draws its position and turn sd over time, each outline panel the ellipse of
    its position about the centroid and the outline turned by its turn sd, and its title
    gives both; an instant without one draws none."""
    from matplotlib.patches import Ellipse

    seen: list[list] = []

    def keep(fig, path):  # noqa: ANN001, ANN202
        seen.append([a for a in fig.axes])
        return path

    monkeypatch.setattr("tactile_nlp.output.style.save_figure", keep)
    pose = np.array([100.0, 50.0, 0.2])
    run = [Instant(0.1 * i, 5.0, "tracking", SQUARE, pose, 0.3, pose, None,
                   None if i == 0 else np.array([0.5, 0.25, np.radians(1.0)]))
           for i in range(9)]
    plot_track(tmp_path / "p.png", run, SQUARE, n_shapes=4)
    top, _, _, *panels = seen[0]
    labels = [ln.get_label() for ln in top.get_lines()]
    assert "pose band: position sd (mm, the larger of x, y)" in labels
    assert "pose band: turn sd (deg)" in labels
    assert top.get_title().replace("\n", " ").endswith("and the pose band")
    first, *rest = panels
    assert not [p for p in first.patches if isinstance(p, Ellipse)]  # no band published
    for ax in rest:
        (e,) = [p for p in ax.patches if isinstance(p, Ellipse)]
        assert e.center == (100.0, 50.0) and e.width == pytest.approx(2.0)  # +-2 sd of 0.5
        assert e.height == pytest.approx(1.0)
        assert "pose ±2σ 1 mm / 2 deg" in ax.get_title().replace("\n", " ")
        assert len(ax.get_lines()) == 4  # estimate, truth, the outline turned -2 sd, +2 sd
    plt.close("all")


def test_the_turn_panel_shows_the_drift_the_check_flags(tmp_path, monkeypatch):
    """`track` can fail on a theta drift, and no panel showed theta: the turn panel draws
    the newest knot's turn as published, each knot's as last estimated and the truth, and
    its title gives the drift check's finding (red where it flagged the track)."""
    seen: list = []

    def keep(fig, path):  # noqa: ANN001, ANN202
        seen.append(fig.axes[2])
        return path

    monkeypatch.setattr("tactile_nlp.output.style.save_figure", keep)
    turn = np.radians(np.linspace(0.0, 40.0, 20))
    run = [Instant(0.5 * i, 5.0, "start-up" if i < 5 else "tracking", SQUARE,
                   np.array([0.0, 0.0, turn[i] * 1.3]), 0.3,
                   np.array([0.0, 0.0, turn[i]]), np.full(4, 0.5)) for i in range(20)]
    drift = {"checked": True, "ok": False, "theta_max_deg": 12.58, "limit_deg": 5.0}
    knots = (0.5 * np.arange(20), turn * 1.25)
    plot_track(tmp_path / "t.png", run, SQUARE, n_shapes=4, knot_turns=knots, drift=drift)
    ax = seen[0]
    assert ax.get_ylabel() == "theta (deg)"
    assert "drift check: up to 12.58 deg from the batch (limit 5 deg): drifting" in \
        ax.get_title().replace("\n", " ")
    assert ax.title.get_color() == "tab:red"
    lines = {ln.get_label(): ln for ln in ax.get_lines()}
    assert {"start-up (newest knot)", "tracking (newest knot, as published)",
            "each knot as last estimated", "truth"} <= set(lines)
    np.testing.assert_allclose(lines["truth"].get_ydata(), np.degrees(turn))
    np.testing.assert_allclose(lines["each knot as last estimated"].get_ydata(),
                               np.degrees(turn * 1.25))
    plot_track(tmp_path / "u.png", run, None, n_shapes=4,
               drift={**drift, "ok": True, "theta_max_deg": 1.2})
    assert seen[-1].title.get_color() == "black" and "drifting" not in seen[-1].get_title()
