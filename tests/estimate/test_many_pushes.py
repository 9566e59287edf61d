"""One outline from several partial pushes (data.logs, mode PS): simulated pushes, each under
one revolution, recover the outline; the outline is one, shared (one log's data move it)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from tactile_nlp.bench.partial_pushes import simulate_pushes
from tactile_nlp.cli import main
from tactile_nlp.config.problem import load_problem
from tactile_nlp.data.contact_log import load_csv, save_csv
from tactile_nlp.estimate.many_pushes import solve_many
from tactile_nlp.estimate.outcome import PipelineError
from tactile_nlp.estimate.partial_logs import is_partial
from tactile_nlp.estimate.pipeline import load_data

NOISE = {"contact_mm": 0.1, "normal_deg": 0.5}


@pytest.fixture(scope="module")
def square(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[float]]:
    return simulate_pushes(tmp_path_factory.mktemp("sq"), "square", 3, 1500, NOISE)


def test_partial_square_pushes_recover_the_square(square: tuple[Path, list[float]],
                                                  tmp_path: Path) -> None:
    path, revs = square
    assert all(r < 1.0 for r in revs), revs  # each push under one revolution
    out = tmp_path / "out"
    assert main(["solve", str(path), "--out", str(out)]) == 0
    r = json.loads((out / "result.json").read_text())
    assert r["success"] and len(r["logs"]) == 3
    o = r["outline_near_contacts"]
    assert o["touched_fraction"] > 0.9  # together the pushes touch the whole square
    # so the size prior's warning speaks of each log alone, not of "the logs" (it said "the
    # logs are partial" right after the outline's line said they touched all of it)
    assert any(w.startswith("3 of 3 logs alone see only part of the outline, so the size "
                            "prior (R,") for w in r["warnings"]), r["warnings"]
    assert not any("the logs are partial" in w for w in r["warnings"])
    assert o["touched_rms_mm"] < 0.3, o
    for log in r["logs"]:
        assert log["metrics"]["translation_rmse_mm"] < 0.5, log["metrics"]
        assert log["metrics"]["rotation_rmse_deg"] < 0.5, log["metrics"]
        assert log["first_pose_held"] is not None
    assert (out / "shape.png").stat().st_size > 0 and (out / "poses" / "log2.csv").exists()


def test_each_push_alone_sees_part_of_the_square(square: tuple[Path, list[float]]) -> None:
    problem = load_problem(square[0])
    for p in problem.log_paths():
        log = load_csv(p)
        assert is_partial(log.normal[log.in_contact])


def test_the_outline_is_one_shared_by_the_logs(square: tuple[Path, list[float]],
                                               tmp_path: Path) -> None:
    """Moving one log's contacts 1 mm outwards moves the one outline (the other logs, which
    touch the same faces, disagree with it: that may make the estimate implausible)."""
    path, _ = square
    base = solve_many(load_problem(path))
    folder = tmp_path / "moved"
    folder.mkdir()
    for f in path.parent.iterdir():
        (folder / f.name).write_bytes(f.read_bytes())
    log = load_csv(folder / "push1.csv")
    rows = log.in_contact
    log.contact[rows] = log.contact[rows] + 1.0 * log.normal[rows]
    save_csv(log, folder / "push1.csv")
    moved = solve_many(load_problem(folder / "problem.yaml"))
    assert base.success
    change = np.abs(moved.shape - base.shape).max()
    assert change > 0.3, change  # one log's data changed the shared outline
    # the other logs' poses follow the one outline
    assert np.abs(moved.poses[0] - base.poses[0]).max() > 0.05


def test_unknown_first_poses_of_partial_pushes_exit_3(tmp_path: Path) -> None:
    path, _ = simulate_pushes(tmp_path, "square", 3, 1500, first_poses="unknown")
    out = tmp_path / "out"
    assert main(["solve", str(path), "--out", str(out)]) == 3
    r = json.loads((out / "result.json").read_text())
    assert not r["success"]
    assert any("data.first_poses: recorded" in w for w in r["warnings"])


def test_a_log_without_its_first_pose(tmp_path: Path) -> None:
    path, _ = simulate_pushes(tmp_path, "square", 2, 600)
    log = load_csv(tmp_path / "push1.csv")
    log.true_pose = None
    save_csv(log, tmp_path / "push1.csv")
    with pytest.raises(PipelineError, match=r"data.logs\[1\].*no true_x"):
        solve_many(load_problem(path))
    with pytest.raises(PipelineError, match="data.logs"):
        load_data(load_problem(path))  # a single-log reader refuses several logs


def test_logs_that_together_touch_one_face_are_refused(tmp_path: Path) -> None:
    """Each log may touch one face (a known-outline check for it alone); together they must
    touch more, or the outline is not determined."""
    from tactile_nlp.estimate.data_checks import DataError

    # 30 mm along the middle of the same face each, from other initial poses
    path, _ = simulate_pushes(tmp_path, "square", 2, 150, starts=([-30.0, -50.0],))
    with pytest.raises(DataError, match=r"data.logs: the normals of all 2 logs together"):
        solve_many(load_problem(path))


@pytest.mark.parametrize("log_physics", ["shared", "own"])
def test_estimated_physics_shared_or_each_logs_own(tmp_path: Path, log_physics: str) -> None:
    free = {"physics": {"c": "free", "mu_c": "free"}}
    path, _ = simulate_pushes(tmp_path, "square", 2, 800, NOISE, estimation=free)
    r = solve_many(load_problem(path, [f"data.log_physics={log_physics}"]))
    assert r.success
    a, b = r.physics
    assert set(a) == {"c", "mu"}
    same = a["c"] == b["c"] and a["mu"] == b["mu"]
    assert same == (log_physics == "shared"), (a, b)


def engine_pieces(tmp_path: Path, shape: str) -> Path:
    """A problem of three pieces (under one revolution each) of the MuJoCo logs of
    ``shape``, clean and rough, as three logs of one object."""
    import dataclasses

    import yaml

    root = Path(__file__).resolve().parents[2] / "problems"
    names = []
    for i, (src, a, b) in enumerate([(f"physics/{shape}.csv", 0, 1500),
                                     (f"physics_rough/{shape}.csv", 0, 1500),
                                     (f"physics/{shape}.csv", 4000, 5500)]):
        log = load_csv(root / src)
        piece = dataclasses.replace(log, **{
            f.name: getattr(log, f.name)[a:b] for f in dataclasses.fields(log)
            if isinstance(getattr(log, f.name), np.ndarray)})
        save_csv(piece, tmp_path / f"e{i}.csv")
        names.append(f"e{i}.csv")
    polygon = yaml.safe_load((root / f"physics_{shape}.yaml").read_text())["object"]["polygon"]
    d = {"object": {"polygon": polygon}, "data": {"logs": names},
         "estimation": {"mode": "PS"}}
    (tmp_path / "problem.yaml").write_text(yaml.safe_dump(d))
    return tmp_path / "problem.yaml"


def test_partial_pieces_of_physics_engine_logs(tmp_path: Path) -> None:
    """Logs not from this model: pieces of the MuJoCo square logs as three logs."""
    r = solve_many(load_problem(engine_pieces(tmp_path, "square")))
    assert r.success, r.warnings
    assert r.outline["touched_fraction"] > 0.9
    assert r.outline["touched_rms_mm"] < 1.0, r.outline["touched_rms_mm"]  # measured 0.42


@pytest.mark.slow
@pytest.mark.parametrize("shape", ["hexagon", "triangle"])
def test_partial_pieces_of_other_engine_logs(tmp_path: Path, shape: str) -> None:
    """The same on the engine's hexagon and triangle (measured 0.71 and 0.34 mm RMS; the
    hexagon's third piece exits 3 on the fit check, 0.336 mm against 0.3)."""
    r = solve_many(load_problem(engine_pieces(tmp_path, shape)))
    assert r.outline["touched_fraction"] > 0.9
    assert r.outline["touched_rms_mm"] < 1.0, r.outline["touched_rms_mm"]


def _with_force(folder: Path, source: Path, turn_deg: dict[int, float]) -> Path:
    """The square's logs copied to ``folder`` with a force stream: the force on the object
    along each row's true centroid motion (the pushing model's), the logged probe force its
    opposite, log i's turned by ``turn_deg[i]`` (a sensor that disagrees with the motion)."""
    folder.mkdir()
    for f in source.parent.iterdir():
        (folder / f.name).write_bytes(f.read_bytes())
    for i, p in enumerate(load_problem(folder / "problem.yaml").log_paths()):
        log = load_csv(p)
        d = np.gradient(log.true_pose[:, :2], axis=0)
        d /= np.maximum(np.hypot(*d.T), 1e-12)[:, None]
        a = np.radians(turn_deg.get(i, 0.0))
        on_object = np.column_stack([np.cos(a) * d[:, 0] - np.sin(a) * d[:, 1],
                                     np.sin(a) * d[:, 0] + np.cos(a) * d[:, 1]])
        log.force = -2.0 * on_object
        save_csv(log, p)
    return folder / "problem.yaml"


def test_each_log_is_checked_against_its_force_stream(square: tuple[Path, list[float]],
                                                      tmp_path: Path) -> None:
    """The force check (estimation.force_check_deg) runs per log: a log whose force stream
    points 60 deg off the motion makes the joint solve exit 3, naming that log; the same
    logs with streams along the motion pass it."""
    along = solve_many(load_problem(_with_force(tmp_path / "along", square[0], {})))
    assert along.success, along.failures
    off = solve_many(load_problem(_with_force(tmp_path / "off", square[0], {1: 60.0})))
    assert not off.success
    flagged = [f for f in off.failures if "off the measured force" in f]
    assert len(flagged) == 1 and flagged[0].startswith("data.logs[1]"), off.failures


OWN_OFFSETS = (1.1, -0.1)  # each log's probe offset, mm: mean 0.5, the believed one


def _pushes_moved_out(folder: Path, probe_too: bool) -> Path:
    """Two partial square pushes with each log's contacts (and with ``probe_too`` its probe
    centres) moved OWN_OFFSETS[i] out along the normals; the problem file."""
    path, _ = simulate_pushes(folder, "square", 2, 800, NOISE)
    for i, off in enumerate(OWN_OFFSETS):
        log = load_csv(folder / f"push{i}.csv")
        on = log.in_contact
        log.contact[on] = log.contact[on] + off * log.normal[on]
        if probe_too:
            log.probe[on] = log.probe[on] + off * log.normal[on]
        save_csv(log, folder / f"push{i}.csv")
    return path


@pytest.fixture(scope="module")
def offset_pushes(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Two partial square pushes whose contacts sit each its own probe offset out along
    their normals (a probe whose gap beyond its radius differs between pushes)."""
    return _pushes_moved_out(tmp_path_factory.mktemp("offsets"), probe_too=False)


FREE_OFFSET = ["estimation.physics.probe_offset=free", "estimation.physics.probe_offset_mm=0.5"]


def test_each_logs_own_probe_offset_with_their_mean_held(offset_pushes: Path) -> None:
    """Each log its own free offset, their mean held at the believed 0.5 mm: the shape and
    each offset come back (as the same pushes without offsets: 0.20 mm RMS; offsets 1.05
    and -0.05 against 1.1 and -0.1). The same pushes on their priors alone are the slow
    test below."""
    held = solve_many(load_problem(offset_pushes, FREE_OFFSET))
    assert held.success, held.failures
    got = [p["probe_offset"] for p in held.physics]
    assert np.allclose(got, OWN_OFFSETS, atol=0.1), got
    assert held.outline["touched_rms_mm"] < 0.25, held.outline
    assert abs(np.mean(got) - 0.5) < 1e-6  # the constraint holds the mean


@pytest.mark.slow
def test_each_logs_own_probe_offset_on_their_priors_alone_shrinks_the_outline(
        offset_pushes: Path) -> None:
    """What held mends: on their priors alone (the legacy data.log_offset_mean: prior) the
    size prior shrinks the outline with the offsets (0.51 mm RMS, offsets 0.65 and -0.53,
    against 0.20 held; both logs at the believed 0.5 mm: 0.57 mm). Slow: a second joint
    solve of the pushes (the held one is the default test above)."""
    prior = solve_many(load_problem(offset_pushes,
                                    FREE_OFFSET + ["data.log_offset_mean=prior"]))
    assert prior.outline["touched_rms_mm"] > 0.4, prior.outline
    off = [p["probe_offset"] for p in prior.physics]
    assert np.max(np.abs(np.subtract(off, OWN_OFFSETS))) > 0.3, off


@pytest.mark.slow
def test_a_wrong_belief_held_costs_about_what_the_priors_alone_do(offset_pushes: Path) -> None:
    """held's worst case: the believed radius 0.5 mm too small (0.0 against the pushes'
    mean 0.5). Held imposes the belief on the offsets' mean, so the outline dilates by the
    error (0.55 mm RMS where touched, against 0.20 with the belief right), about what the
    priors alone (legacy prior) give on the same belief (0.52 mm): within 0.05 mm. Slow: two
    joint solves (about 4 s)."""
    wrong = ["estimation.physics.probe_offset=free", "estimation.physics.probe_offset_mm=0.0"]
    held = solve_many(load_problem(offset_pushes, wrong))
    prior = solve_many(load_problem(offset_pushes, wrong + ["data.log_offset_mean=prior"]))
    assert held.success and prior.success, (held.failures, prior.failures)
    got = [p["probe_offset"] for p in held.physics]
    assert abs(np.mean(got)) < 1e-6, got  # the mean held at the (wrong) belief
    h, p = held.outline["touched_rms_mm"], prior.outline["touched_rms_mm"]
    assert h > 0.4, held.outline  # the belief's error shows in the outline
    assert h < p + 0.05, (h, p)


def test_the_offset_mean_is_held_only_for_each_logs_own_free_offset(offset_pushes: Path
                                                                    ) -> None:
    """data.log_offset_mean: held adds its one constraint only where every log has its own
    free offset; prior (the legacy value), a known or a shared offset: the NLP as before."""
    from tactile_nlp.estimate.many_pushes import (
        build_logs,
        joint_maps,
        offset_mean_constraint,
        read_logs,
    )

    def constraint(overrides: list[str]):
        problem = load_problem(offset_pushes, overrides)
        logs = read_logs(problem)
        build_logs(problem, logs)
        maps, n = joint_maps(logs, problem.data.log_physics == "shared")
        return offset_mean_constraint(problem, logs, maps, n), logs, maps

    (a, b), logs, maps = constraint(FREE_OFFSET)
    assert a.shape[0] == 1 and a.nnz == 2 and np.allclose(a.data, 0.5) and b[0] == 0.5
    for item, m in zip(logs, maps):  # the columns of the logs' offsets, which start there
        row = item.nlp.layout.global_index("probe_offset")
        assert m[row].indices[0] in a.indices and item.x0[row] == 0.5
    for overrides in (FREE_OFFSET + ["data.log_offset_mean=prior"],
                      FREE_OFFSET + ["data.log_physics=shared"],
                      ["estimation.physics.probe_offset_mm=0.5"]):
        got, logs, _ = constraint(overrides)
        assert got is None, overrides
        if "data.log_offset_mean=prior" in overrides:  # the legacy start: offset 0
            assert all(item.x0[item.nlp.layout.global_index("probe_offset")] == 0.0
                       for item in logs)



PROBE = ["estimation.contacts=probe", "estimation.cone_direction=normal",
         "estimation.cone_mu_c=0"]


@pytest.fixture(scope="module")
def gap_pushes(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Two partial square pushes whose probe sits each its own gap beyond its radius (1.1
    and -0.1 mm out along the normals: a probe whose skin differs between pushes), the
    logged contacts with it (probe - r n, as an import makes them)."""
    return _pushes_moved_out(tmp_path_factory.mktemp("gaps"), probe_too=True)


@pytest.mark.slow
def test_the_probe_fit_check_passes_the_truth_and_refuses_a_wrong_outline(gap_pushes: Path
                                                                          ) -> None:
    """The per-log fit check with contacts from the probe, read at the truth (the simulated
    square at the true poses, each log's offset its gap): no log flagged, though the logged
    contacts sit 1.1 and -0.1 mm off the outline; the same poses with the square 2 %
    larger (its edges 1 mm out) or the offsets known at the believed 0.5 mm: every log
    flagged by the fit check. Slow (about 10 s: the pushes simulated, the NLPs built)."""
    from tactile_nlp.estimate.initial_guess import resample_polygon
    from tactile_nlp.estimate.many_pushes import ManyPushes, build_logs, check_logs, read_logs

    problem = load_problem(gap_pushes, FREE_OFFSET + PROBE)
    logs = read_logs(problem)
    build_logs(problem, logs)
    square = resample_polygon(np.asarray(logs[0].truth.vertices, dtype=float), 8)

    def flagged(shape: np.ndarray, offsets: list[float]) -> list[str]:
        r = ManyPushes(problem, logs, shape, square, [i.truth.poses[i.data.knots] for i in logs],
                       [], [{"c": 38.26, "probe_offset": o} for o in offsets], True,
                       "Solve_Succeeded", 1, 0.0, 0.0, 0.0, 0.0)
        check_logs(r)
        return [f for f in r.failures if "contacts sit" in f]

    assert flagged(square, list(OWN_OFFSETS)) == []
    assert len(flagged(1.02 * square, list(OWN_OFFSETS))) == 2
    assert len(flagged(square, [0.5, 0.5])) == 2


@pytest.mark.slow
def test_contacts_from_the_probe_recover_the_square_from_partial_pushes(
        gap_pushes: Path) -> None:
    """Contacts from the probe in mode PS (estimation.contacts: probe over data.logs): the
    joint solve with the logs' own contacts, then the probe's from it, each log's own
    offset free (their mean held at the believed 0.5 mm): the outline comes back (measured
    0.26 mm RMS where touched, the first solve's 0.33), the offsets apart as the gaps are
    (0.88 and 0.12 mm against 1.1 and -0.1), and the fit check, which reads the probe's
    gap, passes. Slow: two joint solves, the second with the outline inside the motion
    model."""
    r = solve_many(load_problem(gap_pushes, FREE_OFFSET + PROBE))
    assert r.fixed_start is not None  # the first solve, with the logs' own contacts
    assert set(r.logs[0].nlp.residual_blocks) >= {"D_probe", "cone"}
    assert "D" not in r.logs[0].nlp.residual_blocks
    assert r.success, r.failures
    assert r.outline["touched_rms_mm"] < 0.3, r.outline
    assert r.outline["touched_rms_mm"] < r.fixed_start.outline["touched_rms_mm"]
    got = [p["probe_offset"] for p in r.physics]
    assert got[0] - got[1] > 0.6 and abs(np.mean(got) - 0.5) < 1e-6, got
