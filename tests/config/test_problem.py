"""Tests of problem YAML loading, validation and overrides."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from tactile_nlp.config.problem import Problem, apply_overrides, load_problem, problem_from_dict
from tactile_nlp.config.yaml_io import ProblemError
from tactile_nlp.model.geometry import polygon_centroid


def write(tmp_path: Path, text: str, name: str = "p.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def write_dict(tmp_path: Path, d: dict, name: str = "p.yaml") -> Path:
    return write(tmp_path, yaml.safe_dump(d), name)


def test_square_loads_with_paper_values(square_yaml) -> None:
    p = load_problem(square_yaml)
    assert p.name == "square"
    v = p.object.vertices()
    assert v.shape == (4, 2)
    assert np.ptp(v[:, 0]) == 100.0 and np.ptp(v[:, 1]) == 100.0
    assert p.object.ellipse is None
    assert p.probe.radius == 5.0
    assert p.friction.mu_s == 0.25 and p.friction.mu_c == 0.25
    sim = p.data.simulate
    assert sim is not None and p.data.log is None and p.log_path() is None
    assert sim.steps == 10000 and sim.start == "lower-left"
    assert sim.noise.contact_mm == 0.0
    e = p.estimation
    assert e.subsample == 25 and sim.steps // e.subsample == 400
    assert e.control_points == 8
    w = e.weights
    assert (w.D, w.G, w.K, w.L, w.S) == (10.0, 0.5, 1.0, 10.0, 1.0)
    assert e.initial_guess.radius_mm == "auto"  # the paper used 30 mm: radius_mm=30
    assert e.softmin.temperature_mm == 0.3
    assert e.solver.tol == 1e-8
    assert p.estimator_probe_radius() == 5.0 and p.estimator_mu_c() == 0.25
    np.testing.assert_array_equal(sim.start_point(v), [-50.0, -50.0])


def test_square_yaml_equals_defaults(square_yaml) -> None:
    assert load_problem(square_yaml) == problem_from_dict({"name": "square"})


def test_defaults_fill_in(tmp_path: Path) -> None:
    path = write(tmp_path, "estimation:\n  weights: {D: 3}\n", "mini.yaml")
    p = load_problem(path)
    assert p.name == "mini"
    assert p.estimation.weights.D == 3.0 and isinstance(p.estimation.weights.D, float)
    assert p.estimation.weights.G == 0.5
    assert p.estimation.solver.linear_solver == "mumps"
    assert p.estimation.probe_radius is None
    assert p.data.simulate is not None and p.data.simulate.steps == 10000
    assert p.object.polygon is not None and len(p.object.polygon) == 4


def test_to_dict_round_trip(square_yaml) -> None:
    p = load_problem(
        square_yaml,
        ["estimation.solver.ipopt={mu_strategy: adaptive}", "data.simulate.gaps=[[10, 20]]"],
    )
    d = p.to_dict()
    assert json.loads(json.dumps(d)) == d
    assert problem_from_dict(d) == p
    assert d["data"]["simulate"]["gaps"] == [[10, 20]]
    ell = problem_from_dict({"object": {"ellipse": {"a": 60, "b": 40}}, "data": {"log": "x.csv"}})
    assert problem_from_dict(ell.to_dict()) == ell
    assert "polygon" not in ell.to_dict()["object"]


def test_overrides(square_yaml) -> None:
    p = load_problem(
        square_yaml,
        [
            "estimation.motion=soft",
            "data.simulate.noise.contact_mm=0.5",
            "estimation.weights.D=3",
            "estimation.probe_radius=6",
            "data.simulate.start=[10, -20]",
        ],
    )
    assert p.estimation.motion == "soft"
    assert p.data.simulate is not None and p.data.simulate.noise.contact_mm == 0.5
    assert p.estimation.weights.D == 3.0
    assert p.estimator_probe_radius() == 6.0
    assert p.data.simulate.start == (10.0, -20.0)


def test_override_unknown_key_errors(square_yaml) -> None:
    with pytest.raises(ProblemError) as ei:
        load_problem(square_yaml, ["estimation.wieghts.D=1"])
    msg = str(ei.value)
    assert "square.yaml" in msg and "estimation.wieghts" in msg and "override" in msg
    assert "weights" in msg  # lists the allowed keys
    with pytest.raises(ProblemError, match="key.path=value"):
        load_problem(square_yaml, ["estimation.motion"])


def test_override_does_not_mutate_and_switches_exclusive() -> None:
    d = {"data": {"simulate": {"steps": 100}}}
    out = apply_overrides(d, ["data.log=run.csv"], "<test>")
    assert d == {"data": {"simulate": {"steps": 100}}}
    assert out == {"data": {"log": "run.csv"}}


def test_override_value_is_validated(square_yaml) -> None:
    with pytest.raises(ProblemError, match=r"estimation\.motion: expected one of hard \| soft"):
        load_problem(square_yaml, ["estimation.motion=medium"])


@pytest.mark.parametrize(
    ("text", "key", "fragment"),
    [
        ("probe: {radius: 5, colour: red}\n", "probe.colour", "allowed keys: radius"),
        ("bogus: 1\n", "bogus", "allowed keys"),
        ("estimation:\n  weights: {D: ten}\n", "estimation.weights.D", "expected a number >= 0"),
        ("probe: {radius: true}\n", "probe.radius", "expected a number > 0 and <= 500, got True"),
        ("probe: {radius: -1}\n", "probe.radius", "expected a number > 0"),
        ("probe: {radius: .nan}\n", "probe.radius", "expected a number > 0"),
        ("estimation: {subsample: 2.5}\n", "estimation.subsample", "expected an integer >= 1"),
        ("estimation: {subsample: true}\n", "estimation.subsample", "integer"),
        ("estimation: {solver: {print_level: 13}}\n", "estimation.solver.print_level", "<= 12"),
        ("estimation: {solver: {threads: 0}}\n", "estimation.solver.threads", ">= 1"),
        ("estimation: {mode: PQ}\n", "estimation.mode", "expected one of PS | P | S"),
        (
            "data: {simulate: {push_angle_deg: 90}}\n",
            "data.simulate.push_angle_deg",
            "< 90",
        ),
        ("data: {simulate: {outliers: {fraction: 1}}}\n", "data.simulate.outliers.fraction", "<"),
        ("data: {simulate: {gaps: [[5, 3]]}}\n", "data.simulate.gaps[0]", "start < end"),
        ("data: {simulate: {start: middle}}\n", "data.simulate.start", "lower-left"),
        ("data: {simulate: {initial_pose: [0, 0]}}\n", "data.simulate.initial_pose", "3"),
        ("estimation: {c_bounds_scale: [1.5, 0.5]}\n", "estimation.c_bounds_scale", "lo < hi"),
        ("estimation: {probe_radius: 0}\n", "estimation.probe_radius", "null or a number > 0"),
        ("object: {ellipse: {a: 60}}\n", "object.ellipse.b", "missing required"),
        ("object: {ellipse: {a: 60, b: 40, n_vertices: 4}}\n", "object.ellipse.n_vertices", ">="),
        (
            "object: {polygon: [[0, 0], [0, 10], [10, 10], [10, 0]]}\n",
            "object.polygon",
            "list vertices counter-clockwise",
        ),
        ("object: {polygon: [[0, 0], [10, 0]]}\n", "object.polygon", ">= 3 vertices"),
        ("object: {polygon: [[0, 0], [1, 0], [2, 0]]}\n", "object.polygon", "zero area"),
        ("object: {polygon: [[0, 0], [1, 0], [x, 1]]}\n", "object.polygon[2]", "number"),
        (
            "object:\n  polygon: [[0, 0], [1, 0], [0, 1]]\n  ellipse: {a: 1, b: 1}\n",
            "object",
            "exactly one of 'polygon' / 'ellipse'",
        ),
        ("data: {simulate: {steps: 10}, log: a.csv}\n", "data", "exactly one"),
        ("probe: 5\n", "probe", "expected a mapping"),
        ("estimation: {solver: {ipopt: {mu_init: [1]}}}\n", "solver.ipopt.mu_init", "string"),
    ],
)
def test_errors_name_file_and_key(tmp_path: Path, text: str, key: str, fragment: str) -> None:
    path = write(tmp_path, text, "bad_problem.yaml")
    with pytest.raises(ProblemError) as ei:
        load_problem(path)
    msg = str(ei.value)
    assert "bad_problem.yaml" in msg
    assert key in msg
    assert fragment in msg


def test_error_message_format(tmp_path: Path) -> None:
    path = write(tmp_path, "estimation:\n  weights: {D: ten}\n", "x.yaml")
    with pytest.raises(ProblemError) as ei:
        load_problem(path)
    assert str(ei.value) == (
        f"{path}: estimation.weights.D: expected a number >= 0 and <= 1e9, got 'ten'")
    assert ei.value.key == "estimation.weights.D"


def test_malformed_yaml_names_file_and_line(tmp_path: Path) -> None:
    path = write(tmp_path, "name: x\nprobe:\n  radius: [5\nfriction: {}\n", "broken.yaml")
    with pytest.raises(ProblemError) as ei:
        load_problem(path)
    msg = str(ei.value)
    assert "broken.yaml" in msg and "line " in msg


def test_duplicate_key_rejected(tmp_path: Path) -> None:
    path = write(tmp_path, "probe: {radius: 5}\nprobe: {radius: 6}\n", "dup.yaml")
    with pytest.raises(ProblemError, match=r"dup\.yaml: line 2: .*duplicate key 'probe'"):
        load_problem(path)


def test_top_level_must_be_mapping(tmp_path: Path) -> None:
    with pytest.raises(ProblemError, match="top level"):
        load_problem(write(tmp_path, "- 1\n- 2\n", "list.yaml"))


def test_an_empty_problem_file_is_said_to_be_empty(tmp_path: Path) -> None:
    """An empty file (or one of comments only) said 'expected a mapping at the top level,
    got None'."""
    for name, text in (("empty.yaml", ""), ("comments.yaml", "# nothing yet\n\n")):
        with pytest.raises(ProblemError) as ei:
            load_problem(write(tmp_path, text, name))
        msg = str(ei.value)
        assert name in msg and "is empty" in msg and "None" not in msg, msg


def test_yaml12_float_and_int_for_float(tmp_path: Path) -> None:
    p = load_problem(write(tmp_path, "estimation: {solver: {tol: 1e-6}}\nprobe: {radius: 4}\n"))
    assert p.estimation.solver.tol == 1e-6
    assert p.probe.radius == 4.0 and isinstance(p.probe.radius, float)


def test_relative_log_path(tmp_path: Path) -> None:
    sub = tmp_path / "runs"
    sub.mkdir()
    path = write_dict(sub, {"data": {"log": "data/contacts.csv"}}, "real.yaml")
    p = load_problem(path)
    assert p.data.simulate is None
    assert p.data.log == "data/contacts.csv"
    assert p.log_path() == sub / "data" / "contacts.csv"
    absolute = str(tmp_path / "abs.csv")
    q = load_problem(path, [f"data.log={absolute}"])
    assert q.log_path() == Path(absolute)


def test_override_log_replaces_simulate(square_yaml) -> None:
    p = load_problem(square_yaml, ["data.log=contacts.csv"])
    assert p.data.simulate is None
    assert p.log_path() == square_yaml.parent / "contacts.csv"


def test_ellipse_vertices_ccw_and_centred() -> None:
    p = problem_from_dict({"object": {"ellipse": {"a": 60, "b": 40}}})
    assert p.object.polygon is None and p.object.ellipse is not None
    v = p.object.vertices()
    assert v.shape == (64, 2)
    np.testing.assert_allclose(v[0], [60.0, 0.0], atol=1e-9)
    x, y = v[:, 0], v[:, 1]
    area = 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)
    assert area > 0
    np.testing.assert_allclose(polygon_centroid(v), [0.0, 0.0], atol=1e-9)
    assert problem_from_dict(
        {"object": {"ellipse": {"a": 6, "b": 4, "n_vertices": 8}}}
    ).object.vertices().shape == (8, 2)


def test_polygon_recentred() -> None:
    p = problem_from_dict({"object": {"polygon": [[0, 0], [30, 0], [0, 30]]}})
    assert p.object.polygon == ((0.0, 0.0), (30.0, 0.0), (0.0, 30.0))
    np.testing.assert_allclose(p.object.centroid(), [10.0, 10.0])
    np.testing.assert_allclose(p.object.vertices()[0], [-10.0, -10.0])
    np.testing.assert_allclose(polygon_centroid(p.object.vertices()), [0.0, 0.0], atol=1e-12)


def test_problem_is_dataclass_instance() -> None:
    p = problem_from_dict({}, "somewhere/else.yaml")
    assert isinstance(p, Problem) and p.name == "else"


def test_initial_radius_auto_or_number(square_yaml, tmp_path):
    p = load_problem(square_yaml, ["estimation.initial_guess.radius_mm=30"])
    assert p.estimation.initial_guess.radius_mm == 30.0
    with pytest.raises(ProblemError, match=r"estimation\.initial_guess\.radius_mm"):
        load_problem(square_yaml, ["estimation.initial_guess.radius_mm=-1"])
    with pytest.raises(ProblemError,
                       match=r"radius_mm: expected a number > 0 and <= 10000 or 'auto'"):
        load_problem(square_yaml, ["estimation.initial_guess.radius_mm=big"])


def test_a_missing_log_is_named_as_resolved_from_the_problem_file(tmp_path, monkeypatch):
    from tactile_nlp.config.problem import load_problem
    from tactile_nlp.config.yaml_io import ProblemError

    sub = tmp_path / "runs"
    sub.mkdir()
    (sub / "p.yaml").write_text("data: {log: nosuchfile.csv}\n")
    monkeypatch.chdir(sub)  # run from the problem's folder: the path given is relative
    problem = load_problem("p.yaml")
    with pytest.raises(ProblemError) as ei:
        problem.checked_log_path()
    msg = str(ei.value)
    assert "data.log" in msg and str((sub / "nosuchfile.csv").resolve()) in msg, msg
    assert "relative to the problem file's folder" in msg and str(sub.resolve()) in msg
    (sub / "nosuchfile.csv").mkdir()
    with pytest.raises(ProblemError, match="is a folder, not a contact log"):
        problem.checked_log_path()


def test_a_text_parsed_before_gives_each_caller_its_own_values(square_yaml):
    """yaml_load parses a small text once per process: a caller that changes what it got
    changes nothing of what the next one gets (nor the next load of the problem)."""
    from tactile_nlp.config.yaml_io import yaml_load

    text = "a: {b: [1, 2]}\nc: &x [3]\nd: *x\n"
    first = yaml_load(text)
    first["a"]["b"].append(99)
    first["c"].append(4)
    again = yaml_load(text)
    assert again == {"a": {"b": [1, 2]}, "c": [3], "d": [3]}
    assert again["c"] is again["d"]  # an alias is the same value, as in a fresh parse
    p1 = load_problem(square_yaml, ["estimation.control_points=5"])
    p2 = load_problem(square_yaml)
    assert (p1.estimation.control_points, p2.estimation.control_points) == (5, 8)
