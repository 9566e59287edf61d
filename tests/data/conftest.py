"""Fixtures of the importer tests: synthetic push files (see mit_synthetic.py)."""

from __future__ import annotations

from pathlib import Path

import pytest
from mit_synthetic import SyntheticPush, build_push


@pytest.fixture
def push(tmp_path: Path) -> SyntheticPush:
    return build_push(tmp_path)


@pytest.fixture
def frozen_push(tmp_path: Path) -> SyntheticPush:
    return build_push(tmp_path, frozen=True)
