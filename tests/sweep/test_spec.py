"""The sweep file: expansion into cases, their ids and settings, and validation errors."""

from __future__ import annotations

import pytest

from tactile_nlp.config.yaml_io import ProblemError
from tactile_nlp.sweep.spec import load_sweep
from tactile_nlp.sweep.store import log_key


def test_expansion_ids_and_settings(tiny_sweep) -> None:
    sw = load_sweep(tiny_sweep("cases:\n  - {name: P, set: {estimation.mode: P}}\n"
                               "  - {name: PS, set: {}}\n"))
    assert len(sw.cases) == 2 * 2 * 2  # cases x motion x seed
    ids = [c.case_id for c in sw.cases]
    assert len(set(ids)) == len(ids)
    c = sw.cases[0]
    assert c.case_id.startswith("P_steps=600") and c.case_id.endswith(c.settings_hash)
    assert c.problem.estimation.mode == "P" and c.problem.data.simulate.steps == 600
    assert {x.problem.estimation.motion for x in sw.cases} == {"hard", "soft"}
    # cases differing only in the estimator share a simulated log; seeds do not
    keys = {(x.problem.data.simulate.seed, log_key(x.problem)) for x in sw.cases}
    assert len({k for _, k in keys}) == 2


def test_range_string(square_yaml, write_file) -> None:
    p = write_file(f"base: {square_yaml}\nmatrix:\n  data.simulate.seed: '0..9'\n")
    assert [c.problem.data.simulate.seed for c in load_sweep(p).cases] == list(range(10))


@pytest.mark.parametrize(
    ("text", "key", "words"),
    [
        ("matrix:\n  estimation.motion: fast\n", "matrix.estimation.motion", "list"),
        ("matrix:\n  estimation.motoin: [hard]\n", "matrix.estimation.motoin", "motoin"),
        ("cases:\n  - {name: a, set: {estimation.weights.X: 1}}\n", "cases[0].set", "'X'"),
        ("cases:\n  - {name: a, set: {estimation.motion: fast}}\n", "cases[0]", "hard | soft"),
        ("cases:\n  - {name: a, sett: {}}\n", "cases[0].sett", "did you mean 'set'?"),
        ("cases:\n  - {name: a}\n  - {name: a}\n", "cases[1].name", "duplicate"),
        ("paper:\n  P: {G: 1}\n", "paper.P.G", "unknown key"),
        ("bogus: 1\n", "bogus", "allowed keys"),
        ("matirx:\n  data.simulate.seed: [0]\n", "matirx", "did you mean 'matrix'?"),
    ],
)
def test_malformed_sweep_names_file_and_key(
    square_yaml, write_file, text: str, key: str, words: str
) -> None:
    p = write_file(f"base: {square_yaml}\n" + text, "sweep.yaml")
    with pytest.raises(ProblemError) as e:
        load_sweep(p)
    assert e.value.source == str(p)
    assert key in e.value.key or key in str(e.value)
    assert words in str(e.value)


def test_bad_base_and_yaml(write_file) -> None:
    p = write_file("base: nowhere.yaml\n", "sweep.yaml")
    with pytest.raises(ProblemError, match="base.*cannot read"):
        load_sweep(p)
    p = write_file("base: [\n", "broken.yaml")
    with pytest.raises(ProblemError, match="broken.yaml: line"):
        load_sweep(p)


def test_threads_are_a_resource_not_part_of_a_case(square_yaml, tiny_sweep, write_file) -> None:
    """More threads give the same numbers: the case ids and settings leave them out, so a
    rerun with a threaded base problem reuses the finished cases."""
    base = square_yaml.read_text().replace("    threads: 1 ", "    threads: 2 ")
    assert "threads: 2" in base
    threaded = write_file(base, "square_threads.yaml")
    one = load_sweep(tiny_sweep())
    two = load_sweep(write_file(tiny_sweep().read_text().replace(str(square_yaml),
                                                                 str(threaded)),
                                "threads.yaml"))
    assert all(c.problem.estimation.solver.threads == 2 for c in two.cases)
    assert [c.case_id for c in two.cases] == [c.case_id for c in one.cases]
    assert "threads" not in one.cases[0].settings["estimation"]["solver"]
