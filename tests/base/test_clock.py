"""The clock of the build and solve times: wall by default, this process's CPU time with
TACTILE_NLP_CLOCK=cpu (``tactile-nlp bench --clock cpu``)."""

from __future__ import annotations

import time

from tactile_nlp.base import clock


def test_wall_by_default_and_cpu_on_request(monkeypatch):
    monkeypatch.delenv(clock.CLOCK_ENV, raising=False)
    assert clock.kind() == "wall"
    t0 = clock.now()
    time.sleep(0.05)
    assert clock.now() - t0 >= 0.04  # wall time runs while the process sleeps
    monkeypatch.setenv(clock.CLOCK_ENV, "cpu")
    assert clock.kind() == "cpu"
    t0 = clock.now()
    time.sleep(0.05)
    assert clock.now() - t0 < 0.04  # CPU time does not
    monkeypatch.setenv(clock.CLOCK_ENV, "sundial")
    assert clock.kind() == "wall"
