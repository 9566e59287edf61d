"""``tactile-nlp explore`` end to end on a short budget: the files, a log that `solve`
reads, one exploration row per decision."""

from __future__ import annotations

import csv
import json

import numpy as np

from tactile_nlp.cli import main
from tactile_nlp.commands.common import EXIT_BAD_INPUT
from tactile_nlp.data.contact_log import load_csv
from tactile_nlp.estimate import loose_outline
from tactile_nlp.output.explore_figures import animation_writer


def test_explore_writes_the_log_the_record_and_one_row_per_decision(square_yaml, tmp_path,
                                                                     monkeypatch, capsys):
    from tactile_nlp.estimate import pipeline

    solve = pipeline.estimate

    def noted(*args, **kw):  # noqa: ANN002, ANN003, ANN202 (the batch solve, with a note)
        result = solve(*args, **kw)
        result.notes.append("the batch solve's note")
        return result

    monkeypatch.setattr(pipeline, "estimate", noted)
    # the loose-outline check of `solve` with its limit at 0: any posterior sd is loose, so
    # its warning must reach result.json and stderr (the check itself: test_loose_outline)
    monkeypatch.setattr(loose_outline, "OUTLINE_SD_LIMIT_MM", 0.0)
    out = tmp_path / "explore"
    code = main(["explore", str(square_yaml), "--policy", "contour", "--budget-mm", "35",
                 "--follow-mm", "20", "--out", str(out),
                 "--set", "estimation.solver.max_iter=30"])
    assert code in (0, 3)  # a 40 mm log may leave IPOPT at its iteration limit
    for name in ("contacts.csv", "result.json", "poses.csv", "exploration.csv",
                 "exploration.png", "path.png"):
        assert (out / name).stat().st_size > 0, name
    found = animation_writer()
    if found is not None:  # pillow: a GIF; ffmpeg: an MP4 (neither: none, and it says so)
        movie = out / f"animation{found[1]}"
        assert movie.stat().st_size > 0
        if found[1] == ".gif":
            from PIL import Image

            with Image.open(movie) as im:
                assert im.n_frames > 10  # the probe moves through the frames
    log = load_csv(out / "contacts.csv")
    rows = list(csv.DictReader(open(out / "exploration.csv")))
    assert [r["action"] for r in rows] == ["follow 20.0 sense +1"] * 2
    assert float(rows[-1]["travel_mm"]) >= 35
    assert sum(int(r["rows"]) for r in rows) + 1 == len(log)  # + the start row
    assert log.true_pose is not None and log.in_contact.all()
    rec = json.loads((out / "result.json").read_text())
    assert rec["exploration"]["policy"] == "contour" and rec["exploration"]["decisions"] == 2
    # the batch solve's notes are said as solve says them, and kept in result.json
    err = capsys.readouterr().err
    assert "note: batch solve: the batch solve's note" in err.splitlines()
    assert rec["notes"][-1] == "the batch solve's note"
    # and so is the loose-outline warning (solve's key: result.json warnings)
    assert loose_outline.warned(rec["warnings"])
    assert f"WARNING: batch solve: {loose_outline.REASON_START}" in err
    # the probe really followed: it travelled about its budget around the object
    assert np.sum(np.hypot(*np.diff(log.probe, axis=0).T)) > 35


def test_explore_refuses_a_problem_without_a_true_world(tmp_path, write_file, capsys):
    problem = write_file("object:\n  polygon: [[0, 0], [10, 0], [0, 10]]\n"
                         "data:\n  log: contacts.csv\n", "p.yaml")
    (tmp_path / "contacts.csv").write_text(
        "t,probe_x,probe_y,contact_x,contact_y,normal_x,normal_y\n0,1,1,1,1,1,0\n")
    code = main(["explore", str(problem), "--budget-mm", "10", "--out", str(tmp_path / "o")])
    assert code == EXIT_BAD_INPUT
    assert "data.simulate" in capsys.readouterr().err
