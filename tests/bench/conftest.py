"""Fixtures of the bench tests: the peers' soft test problem on the tiny square."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from tactile_nlp.config.problem import load_problem
from tactile_nlp.estimate.pipeline import load_data

# the tiny log goes a third of the way around: the paper's guess, as in test_trf.py.
# F = 0: with F on, LM (the factors' cost and gradient are the NLP's: test_factors.py) goes
# to another local minimum from this guess, of lower cost and G 29 of 39 mm
SOFT_PEER = ["estimation.motion=soft", "estimation.initial_guess.partial_logs=false",
             "estimation.weights.F=0"]


@pytest.fixture(scope="session")
def soft_peer_problem(square_yaml: Path, half_turn_overrides: list[str]
                      ) -> Callable[..., tuple[Any, Any, Any]]:
    """``make(*extra)``: the tiny square, soft motion, from the paper's guess, F off, with the
    ``--set`` overrides ``extra``: (problem, log, truth), as the peers' tests solve it."""
    def make(*extra: str) -> tuple[Any, Any, Any]:
        problem = load_problem(square_yaml, [*half_turn_overrides, *SOFT_PEER, *extra])
        log, truth, _ = load_data(problem)
        return problem, log, truth
    return make
