"""Each plotting function writes a readable PNG and leaves no figure open."""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pytest

from tactile_nlp.model.geometry import to_world
from tactile_nlp.output import figures as plotting

PROBE_R = 5.0


@pytest.fixture()
def scene(square: np.ndarray) -> dict[str, np.ndarray]:
    """A 100 mm square drifting and turning, probed at points along its boundary."""
    t_count = 40
    sq = square
    s = np.linspace(0.0, 1.0, t_count)
    poses = np.column_stack([20.0 * s, 10.0 * s, 0.4 * s])
    # contact walks around the boundary: perimeter parameter in the object frame
    u = np.linspace(0.0, 4.0, t_count, endpoint=False)
    edge = u.astype(int) % 4
    frac = u - np.floor(u)
    a, b = sq[edge], sq[(edge + 1) % 4]
    local = a + frac[:, None] * (b - a)
    d = b - a
    n_local = np.column_stack([d[:, 1], -d[:, 0]])
    n_local /= np.linalg.norm(n_local, axis=1, keepdims=True)
    contact = np.vstack([to_world(local[i : i + 1], poses[i])[0] for i in range(t_count)])
    normal = np.vstack(
        [to_world(n_local[i : i + 1], np.r_[0, 0, poses[i, 2]])[0] for i in range(t_count)]
    )
    probe = contact + PROBE_R * normal
    est_shape = sq * 1.05 + 2.0
    est_poses = poses + np.array([1.0, -1.0, 0.02])
    guess_shape = 40.0 * np.column_stack(
        [np.cos(np.linspace(0, 2 * np.pi, 9)[:-1]), np.sin(np.linspace(0, 2 * np.pi, 9)[:-1])]
    )
    guess_poses = np.zeros_like(poses)
    return {
        "sq": sq,
        "poses": poses,
        "contact": contact,
        "normal": normal,
        "probe": probe,
        "est_shape": est_shape,
        "est_poses": est_poses,
        "guess_shape": guess_shape,
        "guess_poses": guess_poses,
    }


def _check(out: Path) -> None:
    assert out.exists()
    assert out.suffix == ".png"
    assert out.stat().st_size > 5_000
    assert len(plt.get_fignums()) == 0


def test_plot_contacts(tmp_path: Path, scene: dict) -> None:
    out = plotting.plot_contacts(
        tmp_path / "contacts.png",
        scene["contact"],
        scene["normal"],
        probe=scene["probe"],
        true_vertices=scene["sq"],
        true_poses=scene["poses"],
        n_outlines=4,
    )
    _check(out)


def test_plot_contacts_without_truth(tmp_path: Path, scene: dict) -> None:
    out = plotting.plot_contacts(
        tmp_path / "c.png", scene["contact"], scene["normal"], normal_every=3
    )
    _check(out)


def test_plot_instant(tmp_path: Path, scene: dict) -> None:
    out = plotting.plot_instant(
        tmp_path / "sub" / "instant.png",
        10,
        scene["contact"],
        scene["probe"],
        PROBE_R,
        scene["est_shape"],
        scene["est_poses"],
        scene["sq"],
        scene["poses"],
        guess_shape=scene["guess_shape"],
        guess_poses=scene["guess_poses"],
        title="estimate at t = 10",
    )
    _check(out)


def test_plot_instant_without_truth(tmp_path: Path, scene: dict) -> None:
    out = plotting.plot_instant(
        tmp_path / "i.png",
        0,
        scene["contact"],
        None,
        PROBE_R,
        scene["est_shape"],
        scene["est_poses"],
        None,
        None,
    )
    _check(out)


def test_instant_arrays_on_other_knots_are_refused(tmp_path: Path, scene: dict) -> None:
    """Guess poses on fewer knots than the contacts (a coarse stage's) name the array."""
    with pytest.raises(ValueError, match="guess_poses has 10 rows, the contacts 40"):
        plotting.plot_instant(
            tmp_path / "i.png", 20, scene["contact"], scene["probe"], PROBE_R,
            scene["est_shape"], scene["est_poses"], scene["sq"], scene["poses"],
            guess_shape=scene["guess_shape"], guess_poses=scene["guess_poses"][:10],
        )
    assert not plt.get_fignums() and not (tmp_path / "i.png").exists()


def test_plot_instants(tmp_path: Path, scene: dict) -> None:
    out = plotting.plot_instants(
        tmp_path / "instants.png",
        [0, 5, 10, 15, 20, 25, 30, 39],
        scene["contact"],
        scene["probe"],
        PROBE_R,
        scene["est_shape"],
        scene["est_poses"],
        scene["sq"],
        scene["poses"],
        title="Fig. 7 style",
    )
    _check(out)


def test_plot_convergence(tmp_path: Path) -> None:
    hist = {"cost": list(1e3 * 0.7 ** np.arange(30)), "inf_pr": list(1e-1 * 0.5 ** np.arange(30))}
    _check(plotting.plot_convergence(tmp_path / "conv.png", hist))


def test_plot_noise_sensitivity(tmp_path: Path) -> None:
    x = [0.0, 0.5, 1.0, 2.0]
    panels = [
        {
            "xlabel": "observation noise std (mm)",
            "title": "Observation noise",
            "series": [
                {
                    "label": "hard",
                    "x": x,
                    "mean": [0.5, 1.0, 1.8, 3.5],
                    "std": [0.1, 0.2, 0.4, 0.7],
                    "n": [5, 5, 5, 5],
                },
                {
                    "label": "soft",
                    "x": x,
                    "mean": [0.6, 0.9, 1.5, 3.0],
                    "std": [0.1, 0.3, 0.3, 0.6],
                    "n": [5, 5, 5, 5],
                },
            ],
        },
        {
            "xlabel": "motion noise (%)",
            "title": "Motion noise",
            "series": [
                {
                    "label": "hard",
                    "x": [0, 5, 10],
                    "mean": [0.5, 1.2, 2.4],
                    "std": [0.1, 0.3, 0.5],
                    "n": [5, 5, 5],
                }
            ],
        },
    ]
    _check(plotting.plot_noise_sensitivity(tmp_path / "noise.png", panels))


@pytest.mark.parametrize("span", [10.0, 1e4])
def test_plot_bars(tmp_path: Path, span: float) -> None:
    rows = [
        {"exp": "square", "form": "hard", "G": 1.2, "paper_G": 1.0},
        {"exp": "square", "form": "soft", "G": 1.5, "paper_G": 1.0},
        {"exp": "ellipse", "form": "hard", "G": 2.0 * span},
        {"exp": "ellipse", "form": "soft", "G": 3.0},
        {"exp": "triangle", "form": "hard", "G": 0.8, "paper_G": 0.9},
    ]
    out = plotting.plot_bars(
        tmp_path / f"bars_{int(span)}.png", rows, value="G", label="exp", group="form"
    )
    _check(out)


def test_a_collapsed_estimate_is_drawn_about_its_points(tmp_path: Path, scene: dict) -> None:
    """A shape of zero area (an estimate that collapsed onto a line) has no area centroid:
    the view is centred on its points instead of failing on a division by zero."""
    flat = np.column_stack([np.linspace(-40.0, 40.0, 8), np.zeros(8)])
    with np.errstate(all="raise"):  # the area centroid of a line would divide by zero
        out = plotting.plot_instant(tmp_path / "flat.png", 0, scene["contact"], None, PROBE_R,
                                    flat, scene["est_poses"], None, None)
    _check(out)


def _legend_labels(monkeypatch: pytest.MonkeyPatch) -> list[list[str]]:
    """The legend texts of every figure the plotting module saves (recorded on save)."""
    seen: list[list[str]] = []
    save = plotting.save_figure

    def record(fig: plt.Figure, path: Path) -> Path:
        legends = [lg for ax in fig.axes if (lg := ax.get_legend()) is not None] + fig.legends
        seen.append([t.get_text() for lg in legends for t in lg.get_texts()])
        return save(fig, path)

    monkeypatch.setattr(plotting, "save_figure", record)
    return seen


def test_the_initial_guess_figure_names_the_guess_as_the_estimate_figure_does(
        tmp_path: Path, scene: dict, monkeypatch: pytest.MonkeyPatch) -> None:
    """initial_guess.png draws the guess under the name (and in the style) estimate.png gives
    it, "initial guess", not as an "estimate"; both call the truth "truth", as instants.png's
    title and track.png do."""
    seen = _legend_labels(monkeypatch)
    args = (10, scene["contact"], scene["probe"], PROBE_R)
    truth = dict(true_vertices=scene["sq"], true_poses=scene["poses"])
    plotting.plot_instant(tmp_path / "g.png", *args, scene["guess_shape"], scene["guess_poses"],
                          subject="guess", **truth)
    plotting.plot_instant(tmp_path / "e.png", *args, scene["est_shape"], scene["est_poses"],
                          guess_shape=scene["guess_shape"], guess_poses=scene["guess_poses"],
                          **truth)
    guess, estimate = seen
    assert "initial guess" in guess and "estimate" not in guess
    assert {"initial guess", "estimate", "truth"} <= set(estimate)
    assert "truth" in guess and not any("ground" in s for s in guess + estimate)
    with pytest.raises(ValueError, match="subject must be one of"):
        plotting.plot_instant(tmp_path / "x.png", *args, scene["est_shape"], scene["est_poses"],
                              subject="guesss", **truth)


def test_the_band_is_named_as_a_shapes_or_as_a_poses_uncertainty(
        tmp_path: Path, scene: dict, monkeypatch: pytest.MonkeyPatch) -> None:
    """An estimated outline's band names the shape; a known outline's (mode P) names the
    poses' uncertainty carried to it, not an uncertain shape."""
    seen = _legend_labels(monkeypatch)
    args = (10, scene["contact"], scene["probe"], PROBE_R, scene["est_shape"], scene["est_poses"],
            scene["sq"], scene["poses"])
    n = len(scene["est_shape"])
    cov = {10: np.tile(np.diag([0.04, 0.01]), (n, 1, 1))}  # 0.2 / 0.1 mm standard deviations
    plotting.plot_instant(tmp_path / "s.png", *args, shape_cov=cov)
    plotting.plot_instant(tmp_path / "p.png", *args, shape_cov=cov, band="pose")
    shape, pose = seen
    assert any(s.startswith("estimate ±2σ, identified directions") for s in shape)
    assert any(s.startswith("outline ±2σ from the pose's uncertainty") for s in pose)
    assert not any("identified directions" in s for s in pose)


def test_a_long_failure_reason_keeps_its_advice_on_the_figure() -> None:
    """The figure's red line: a long reason keeps its head and its last clause (what to do)
    and points to the whole reason; a short one stands as it is."""
    from tactile_nlp.output.style import ADVICE_CHARS, FAILURE_CHARS, failure_text

    assert failure_text("implausible estimate: it turned") == "implausible estimate: it turned"
    long = ("hard-motion check: poses that follow the pushing model " + "fit the contacts " * 20
            + "; solve with estimation.motion: hard, or log more of the object")
    text = failure_text(long)
    assert text.startswith("hard-motion check: poses that follow") and " ... " in text
    assert "solve with estimation.motion: hard, or log more of the object" in text
    assert text.endswith("(the whole reason: result.json, failure)")
    assert failure_text(long, "rig.yaml, checks").endswith("(the whole reason: rig.yaml, checks)")
    assert len(text) <= FAILURE_CHARS + ADVICE_CHARS + 1


def test_nearby_contacts_are_moved_to_the_drawn_knot() -> None:
    """estimate.png's neighbouring contacts: each through its own knot's pose into the
    object frame and out by the drawn knot's, so contacts that fit the outline lie on it
    (the raw world points do not, as the object moves between knots)."""
    from tactile_nlp.model.geometry import to_world
    from tactile_nlp.output.figures import _moved_to_knot

    body = np.array([[50.0, 0.0], [50.0, 10.0], [0.0, 50.0], [-50.0, 5.0]])  # object frame
    poses = np.array([[0.0, 0.0, 0.0], [3.0, 1.0, 0.1], [6.0, 2.5, 0.25], [9.0, 4.0, 0.4]])
    world = np.vstack([to_world(body[k : k + 1], poses[k]) for k in range(4)])
    moved = _moved_to_knot(world, poses, 0, 4, 2)
    assert np.allclose(moved, to_world(body, poses[2]))
    assert not np.allclose(world, to_world(body, poses[2]))  # unmoved, they are off it
