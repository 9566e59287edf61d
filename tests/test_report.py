"""report: atomic JSON writes."""

from __future__ import annotations

import json
import os
import stat

from tactile_nlp.report import write_json_atomic


def test_json_written_whole_with_ordinary_permissions(tmp_path):
    path = tmp_path / "result.json"
    write_json_atomic(path, {"G_mm": 0.04, "shape": [[1.0, 2.0]]})
    assert json.loads(path.read_text()) == {"G_mm": 0.04, "shape": [[1.0, 2.0]]}
    mask = os.umask(0)
    os.umask(mask)
    assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~mask  # not mkstemp's 0600
    assert list(tmp_path.iterdir()) == [path]  # no temporary file left behind
