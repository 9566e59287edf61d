"""Figures and files of the shape from several logs (``data.logs``): result.json, each
log's poses and the outline with every log's contacts in the object frame."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from tactile_nlp.base.fileio import staged_outputs, write_json_atomic
from tactile_nlp.output.report import RESULT_FILES


def _closed(v: np.ndarray) -> np.ndarray:
    return np.vstack([v, v[:1]])


def plot_shape_with_contacts(path: Path, shape: np.ndarray, contacts: list[np.ndarray],
                             labels: list[str], true_shape: np.ndarray | None = None,
                             guess_shape: np.ndarray | None = None, title: str = "") -> Path:
    """The estimated outline (object frame) with each log's contacts mapped into it by that
    log's estimated poses, one colour a log; the truth dashed where known."""
    from tactile_nlp.output.style import (
        EST_COLOR,
        GUESS_COLOR,
        TRUE_COLOR,
        plt,
        save_figure,
        wrap_title,
    )

    fig, ax = plt.subplots(figsize=(6.4, 6.0))
    if guess_shape is not None:
        g = _closed(guess_shape)
        ax.plot(g[:, 0], g[:, 1], ":", color=GUESS_COLOR, lw=1, label="start")
    if true_shape is not None:
        t = _closed(true_shape)
        ax.plot(t[:, 0], t[:, 1], "--", color=TRUE_COLOR, lw=1.2, label="dataset outline")
    e = _closed(shape)
    ax.plot(e[:, 0], e[:, 1], "-", color=EST_COLOR, lw=2, label="estimate")
    colours = plt.get_cmap("tab10")
    many = len(contacts) > 6  # one legend entry for all logs' contacts
    for i, (c, name) in enumerate(zip(contacts, labels)):
        step = max(1, len(c) // 400)
        label = (f"contacts of {len(contacts)} logs, a colour each" if i == 0 else None) \
            if many else f"contacts: {name}"
        ax.plot(c[::step, 0], c[::step, 1], ".", ms=3, color=colours((i + 1) % 10),
                label=label)
    ax.set_aspect("equal")
    ax.set_xlabel("x (mm, object frame)")
    ax.set_ylabel("y (mm)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="best")
    ax.set_title(wrap_title(title), fontsize=9)
    return save_figure(fig, path)


def write_many(out: Path, info: dict[str, Any], result: Any, plots: bool = True) -> list[Path]:
    """result.json, poses/log<i>.csv and shape.png, moved into ``out`` together."""
    from tactile_nlp.estimate.metrics import to_frames

    names = []
    with staged_outputs(out, RESULT_FILES, last="result.json") as stage:
        (stage / "poses").mkdir()
        for i, (item, q) in enumerate(zip(result.logs, result.poses)):
            knots = item.data.knots
            rows = np.column_stack([np.arange(len(knots)), item.log.t[knots], q, knots])
            name = f"poses/log{i}.csv"
            np.savetxt(stage / name, rows, delimiter=",", header="knot,t,x,y,theta,sample",
                       comments="", fmt="%.17g")
            names.append(name)
        if plots:
            contacts = [to_frames(item.data.contact[:, None, :], q)[:, 0]
                        for item, q in zip(result.logs, result.poses)]
            truth, shape, guess = None, result.shape, result.guess_shape
            if result.outline is not None:  # in the dataset's frame (see outline_against_truth)
                from tactile_nlp.estimate.many_pushes import to_true_frame

                truth = result.logs[0].truth.vertices
                shape = to_true_frame(result, shape)
                guess = to_true_frame(result, guess, result.guess_poses[0][0])
                contacts = [to_true_frame(result, c) for c in contacts]
            o = result.outline
            err = "" if o is None else (f"; outline near contacts {o['touched_rms_mm']:.2f} mm "
                                        f"RMS ({100 * o['touched_fraction']:.0f} % touched)")
            plot_shape_with_contacts(
                stage / "shape.png", shape, contacts,
                [str(n) for n in result.problem.data.logs], truth, guess,
                title=f"{result.problem.name}: one outline from {len(result.logs)} logs "
                      f"({result.status}){err}")
            names.insert(0, "shape.png")
        write_json_atomic(stage / "result.json", info)
    return [out / "result.json"] + [out / n for n in names]
