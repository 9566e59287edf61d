"""Foreign logs: a hand-written CSV in the documented format, and a pipeline run without truth."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tactile_nlp.cli import main
from tactile_nlp.commands.common import EXIT_OK
from tactile_nlp.data.contact_log import ContactLog, load_csv, save_csv

# The documented format: optional '#' comment lines, a header naming the columns (any order;
# true_x, true_y, true_theta optional), one row per sample; mm, rad; normal object -> probe.
HAND_WRITTEN = """\
# recorded by a robot; units mm, rad
t,probe_x,probe_y,contact_x,contact_y,normal_x,normal_y
0.0,-55.0,-20.0,-50.0,-20.0,-1.0,0.0
0.5,-55.0,-20.4,-50.0,-20.4,-1.0,0.0
1.0,-54.9,-20.8,-49.9,-20.8,-1.0,0.0

2.0,-54.8,-21.6,-49.8,-21.6,-0.6,-0.8
"""


def test_hand_written_log_loads(tmp_path):
    path = tmp_path / "robot.csv"
    path.write_text(HAND_WRITTEN)
    log = load_csv(path)
    assert len(log) == 4 and log.true_pose is None
    np.testing.assert_allclose(log.t, [0.0, 0.5, 1.0, 2.0])
    np.testing.assert_allclose(log.contact[2], [-49.9, -20.8])
    np.testing.assert_allclose(log.normal[3], [-0.6, -0.8])


def test_hand_written_log_with_truth_columns_in_another_order(tmp_path):
    path = tmp_path / "robot.csv"
    path.write_text(
        "true_theta,t,probe_x,probe_y,contact_x,contact_y,normal_x,normal_y,true_x,true_y\n"
        "0.1,0,-55,0,-50,0,-1,0,1.5,2.5\n"
        "0.2,1,-55,1,-50,1,-1,0,1.6,2.6\n"
    )
    log = load_csv(path)
    np.testing.assert_allclose(log.true_pose, [[1.5, 2.5, 0.1], [1.6, 2.6, 0.2]])


def traced_square_log(half: float = 40.0, radius: float = 5.0, step: float = 0.5) -> ContactLog:
    """A foreign log not from our simulator: the probe glides round a fixed square.

    The probe follows the square's offset curve (edges and quarter circles at the corners),
    counter-clockwise for 1.5 turns; contact = probe - r * normal. Tangential motion pushes
    nothing, so this is consistent with a static object.
    """
    pts, nrm = [], []
    corners = [(-half, -half), (half, -half), (half, half), (-half, half)]
    edge_n = [(0.0, -1.0), (1.0, 0.0), (0.0, 1.0), (-1.0, 0.0)]
    for i in range(4):
        a, b = np.array(corners[i]), np.array(corners[(i + 1) % 4])
        n = np.array(edge_n[i])
        for s in np.arange(0.0, 2 * half, step):
            pts.append(a + (b - a) * s / (2 * half))
            nrm.append(n)
        phi0 = np.arctan2(n[1], n[0])
        arc = np.arange(0.0, np.pi / 2, step / radius)
        for p in arc:
            pts.append(b)
            nrm.append([np.cos(phi0 + p), np.sin(phi0 + p)])
    one = np.array(pts), np.array(nrm)
    k = int(1.5 * len(one[0]))
    idx = np.arange(k) % len(one[0])
    contact, normal = one[0][idx], one[1][idx]
    return ContactLog(
        t=np.arange(k, dtype=float),
        probe=contact + radius * normal,
        contact=contact,
        normal=normal,
    )


@pytest.fixture
def foreign_problem(tmp_path):
    save_csv(traced_square_log(), tmp_path / "robot.csv")
    problem = tmp_path / "robot.yaml"
    problem.write_text(
        "name: robot\nobject:\n  polygon: [[-40, -40], [40, -40], [40, 40], [-40, 40]]\n"
        "data:\n  log: robot.csv\nestimation:\n  subsample: 10\n  solver: {max_iter: 200}\n"
    )
    return problem


def test_pipeline_on_foreign_log_without_truth(tmp_path, foreign_problem):
    out = tmp_path / "out"
    code = main(["solve", str(foreign_problem), "--out", str(out), "--no-plots"])
    r = json.loads((out / "result.json").read_text())
    assert code == EXIT_OK, r["warnings"]
    assert r["G_mm"] is None and r["G_initial_mm"] is None and r["metrics"] == {}
    shape = np.array(r["shape"])
    assert shape.shape == (8, 2) and np.all(np.isfinite(shape))
    # the fixed 80 mm square: the estimate's extent is about right (a loose sanity bound)
    extent = shape.max(axis=0) - shape.min(axis=0)
    assert np.all(np.abs(extent - 80.0) < 10.0), extent
