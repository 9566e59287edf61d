"""Tests of the problem-file schema (tactile_nlp.config.estimation_settings): problems/square.yaml
documents
exactly its keys, every key has its doc, and the keys added for later work are inert."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import pytest
import yaml

from tactile_nlp.config.problem import Problem, load_problem, problem_from_dict
from tactile_nlp.config.schema import fill_legacy_keys, identity_omissions, key_docs, leaf_paths
from tactile_nlp.config.yaml_io import ProblemError

SQUARE = Path(__file__).resolve().parents[2] / "problems" / "square.yaml"

_KEY_LINE = re.compile(r"^(?P<indent> *)(?P<key>[A-Za-z_]\w*):")
_COMMENTED_KEY = re.compile(r"^(?P<indent> *)# (?P<body>[a-z_]\w*: .*)$")


def _flatten(d: Any, prefix: tuple[str, ...], sections: set[str]) -> set[str]:
    out: set[str] = set()
    for k, v in d.items():
        path = prefix + (str(k),)
        if ".".join(path) in sections and isinstance(v, dict):
            out |= _flatten(v, path, sections)
        else:
            out.add(".".join(path))
    return out


def documented_keys(text: str) -> tuple[set[str], set[str]]:
    """(keys given, keys on commented-out key lines such as ``# log: x.csv``) of a YAML file;
    a commented key belongs to the section its indentation puts it in."""
    sections = {k.path for k in key_docs(Problem) if k.section}
    given = _flatten(yaml.safe_load(text), (), sections)
    commented: set[str] = set()
    stack: list[str] = []
    for line in text.splitlines():
        if m := _KEY_LINE.match(line):
            stack = stack[: len(m["indent"]) // 2] + [m["key"]]
        elif m := _COMMENTED_KEY.match(line):
            fragment = yaml.safe_load(m["body"])
            commented |= _flatten(fragment, tuple(stack[: len(m["indent"]) // 2]), sections)
    return given, commented


def test_square_yaml_documents_exactly_the_schema_keys() -> None:
    given, commented = documented_keys(SQUARE.read_text())
    leaves = set(leaf_paths(Problem))
    assert given <= leaves, f"unknown keys in square.yaml: {sorted(given - leaves)}"
    assert commented <= leaves, f"unknown commented keys: {sorted(commented - leaves)}"
    assert leaves - given - commented == set(), "keys missing from square.yaml"
    alternatives = {k.path for k in key_docs(Problem) if k.alternative_to}
    for path in commented:  # only the alternative of an exclusive pair is commented out
        assert any(path == a or path.startswith(a + ".") for a in alternatives), path
    assert {"object.ellipse.a", "data.log"} <= commented


def test_the_scanner_sees_a_missing_and_an_unknown_key() -> None:
    text = SQUARE.read_text().replace("    seed: 0                 # random seed of the sim",
                                      "    sead: 0                 # random seed of the sim")
    given, _ = documented_keys(text)
    assert "data.simulate.sead" in given and "data.simulate.seed" not in given
    _, commented = documented_keys(text.replace("  # log: contacts.csv", "  # lag: x.csv"))
    assert "data.lag" in commented and "data.log" not in commented


def test_every_key_has_a_doc_and_known_units() -> None:
    for k in key_docs(Problem):
        assert k.doc and k.doc == k.doc.strip() and "\n" not in k.doc, k.path
        assert k.unit in (None, "mm", "deg", "rad", "%", "steps", "s"), k.path
        name = k.path.rsplit(".", 1)[-1]
        if name.endswith("_mm"):
            assert k.unit == "mm", k.path
        if name.endswith("_deg"):
            assert k.unit == "deg", k.path
        if name.endswith("_pct"):
            assert k.unit == "%", k.path
        if name.endswith("_unit_s"):
            assert k.unit == "s", k.path


def test_initial_guess_pose() -> None:
    assert load_problem(SQUARE).estimation.initial_guess.pose is None
    p = load_problem(SQUARE, ["estimation.initial_guess.pose=[1, -2, 0.5]"])
    assert p.estimation.initial_guess.pose == (1.0, -2.0, 0.5)
    assert p.to_dict()["estimation"]["initial_guess"]["pose"] == [1.0, -2.0, 0.5]
    assert problem_from_dict(p.to_dict()) == p
    with pytest.raises(ProblemError, match=r"initial_guess\.pose: expected null or a list of 3 "
                       r"numbers \[x mm, y mm, theta rad\] \(\|x\|, \|y\| <= 100000, "
                       r"\|theta\| <= 1000\), got \[1, 2\]"):
        load_problem(SQUARE, ["estimation.initial_guess.pose=[1, 2]"])


def test_pose_is_inert_for_results_and_case_identity() -> None:
    """A result stored before the key existed matches; a null pose is not in a case's id."""
    p = load_problem(SQUARE)
    stored = p.to_dict()
    del stored["estimation"]["initial_guess"]["pose"]
    assert problem_from_dict(fill_legacy_keys(stored, p)) == p
    assert ("estimation", "initial_guess", "pose") in identity_omissions(p)
    given = load_problem(SQUARE, ["estimation.initial_guess.pose=[0, 0, 0]"])
    assert fill_legacy_keys(stored, given) is None
    assert ("estimation", "initial_guess", "pose") not in identity_omissions(given)


def test_the_online_section_is_inert_for_batch_results_and_case_identity() -> None:
    """The batch never reads the tracker's settings: a result stored before the section
    existed matches, and at its defaults a case's id leaves it out; changed, it counts."""
    p = load_problem(SQUARE)
    stored = p.to_dict()
    del stored["online"]
    assert problem_from_dict(fill_legacy_keys(stored, p)) == p
    assert ("online",) in identity_omissions(p)
    changed = load_problem(SQUARE, ["online.window_knots=40"])
    assert fill_legacy_keys(stored, changed) is None
    assert ("online",) not in identity_omissions(changed)


def test_threads_is_a_resource() -> None:
    omitted = identity_omissions(load_problem(SQUARE))
    assert ("estimation", "solver", "threads") in omitted


def test_every_committed_problem_and_sweep_loads_within_the_bounds() -> None:
    """The upper bounds refuse none of problems/ (the sweeps' every case included)."""
    from tactile_nlp.sweep.spec import load_sweep

    folder = SQUARE.parent
    sweeps = {"table1.yaml": 18, "fig8.yaml": 90}
    for path in sorted(folder.glob("*.yaml")):
        if path.name in sweeps:
            assert len(load_sweep(path).cases) == sweeps[path.name]
        else:
            load_problem(path)


L_SHAPE = "[[0, 0], [100, 0], [100, 40], [40, 40], [40, 100], [0, 100]]"


def test_a_non_convex_outline_only_as_the_known_shape_of_a_log(tmp_path) -> None:
    with pytest.raises(ProblemError, match=r"object\.polygon: not convex: .* vertex \[3\] "
                                           r"\[40\.0, 40\.0\]; data\.simulate needs"):
        load_problem(SQUARE, [f"object.polygon={L_SHAPE}"])
    (tmp_path / "log.csv").write_text("")  # not read when the problem is loaded
    with pytest.raises(ProblemError, match="estimation.mode PS needs a convex object"):
        load_problem(SQUARE, [f"object.polygon={L_SHAPE}", "data.log=log.csv"])
    p = load_problem(SQUARE, [f"object.polygon={L_SHAPE}", "data.log=log.csv",
                              "estimation.mode=P"])
    assert len(p.object.vertices()) == 6


def test_the_keys_listing_shows_the_bounds(capsys) -> None:
    from tactile_nlp.config.problem import render_keys

    text = render_keys("friction")
    assert "friction.mu_c = 0.25\n    probe-object friction  [a number >= 0 and <= 2]" in text
    assert "[an integer >= 2 and <= 1000000]" in render_keys("data.simulate.steps")


# --- unknown physics and the time line -------------------------------------------------


def _log_problem(*overrides: str) -> Problem:
    return load_problem(SQUARE, ["data.log=contacts.csv", *overrides])


def test_physics_is_known_for_a_simulation_and_estimated_for_a_log() -> None:
    from tactile_nlp.config.estimation_settings import physics_modes

    assert physics_modes(load_problem(SQUARE)) == {
        "c": "known", "mu_c": "known", "probe_offset": "known"}
    # on a log: solved with the prior physics first, then estimated (tactile_nlp.estimate.stages)
    assert physics_modes(_log_problem()) == {"c": "staged", "mu_c": "staged",
                                             "probe_offset": "known"}
    assert physics_modes(_log_problem("estimation.physics.c=known"))["c"] == "known"
    staged = load_problem(SQUARE, ["estimation.physics.mu_c=staged"])
    assert physics_modes(staged)["mu_c"] == "staged"
    # the older key frees c whatever physics.c says
    assert physics_modes(load_problem(SQUARE, ["estimation.limit_surface=staged"]))["c"] == "staged"
    assert physics_modes(_log_problem("estimation.physics.c=known",
                                      "estimation.limit_surface=free"))["c"] == "free"


def test_new_physics_and_time_line_keys_keep_simulated_results_and_redo_logged_ones() -> None:
    """A simulated problem's result stored before the keys existed matches (auto means known
    there, the priors' terms are absent, a simulated log has no glitches or short gaps); a
    recorded log's does not (its physics is now estimated, its time line read)."""
    new = [("estimation", "physics"), ("estimation", "time_line")] + [
        ("estimation", "weights", k) for k in ("c_prior", "mu_prior", "offset_prior", "gap")]

    def older(p: Problem) -> dict:
        d = p.to_dict()
        for path in new:
            node = d
            for k in path[:-1]:
                node = node[k]
            del node[path[-1]]
        return d

    sim = load_problem(SQUARE)
    assert problem_from_dict(fill_legacy_keys(older(sim), sim)) == sim
    assert set(new) <= set(identity_omissions(sim))  # the case ids do not change
    log = _log_problem()
    assert fill_legacy_keys(older(log), log) is None
    estimated = load_problem(SQUARE, ["estimation.physics.c=free"])
    assert fill_legacy_keys(older(estimated), estimated) is None
    assert ("estimation", "weights", "c_prior") not in identity_omissions(estimated)
    gaps = load_problem(SQUARE, ["data.simulate.gaps=[[100, 103]]"])  # a 3-step gap: bridged
    assert fill_legacy_keys(older(gaps), gaps) is None
    long_gap = load_problem(SQUARE, ["data.simulate.gaps=[[100, 300]]",
                                     "estimation.weights.gap=0"])
    assert problem_from_dict(fill_legacy_keys(older(long_gap), long_gap)) == long_gap


def test_physics_bounds_are_checked() -> None:
    with pytest.raises(ProblemError, match=r"mu_c_bounds: expected \[lo, hi\] with 0 < lo < hi"):
        load_problem(SQUARE, ["estimation.physics.mu_c_bounds=[0.5, 0.1]"])
    with pytest.raises(ProblemError, match=r"probe_offset_bounds_mm: expected \[lo, hi\] with "
                       "lo < hi"):
        load_problem(SQUARE, ["estimation.physics.probe_offset_bounds_mm=[1, -1]"])
    with pytest.raises(ProblemError, match="max_normal_jump_deg"):
        load_problem(SQUARE, ["estimation.time_line.max_normal_jump_deg=200"])
