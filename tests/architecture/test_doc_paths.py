"""Every module, test and benchmark path the user docs and the problem files name exists (a
user opens it)."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PATH = re.compile(r"(?<![A-Za-z0-9_/])(?:tactile_nlp|tests|benchmarks)/[A-Za-z0-9_/*]+\.py")


def test_the_module_paths_the_docs_name_exist():
    texts = [ROOT / "README.md", ROOT / "ARCHITECTURE.md", *(ROOT / "docs").glob("*.md"),
             *(ROOT / "problems").glob("*.yaml")]
    missing = []
    for f in texts:
        for p in sorted(set(PATH.findall(f.read_text(encoding="utf-8")))):
            if not list(ROOT.glob(p)):
                missing.append(f"{f.relative_to(ROOT)}: {p}")
    assert not missing, missing


def test_the_shipped_logs_match_what_data_md_says_of_comment_lines():
    """docs/data.md: the tool's files have no comment line, the engine logs in
    problems/physics/ (an earlier version's) start with one."""
    text = (ROOT / "docs" / "data.md").read_text(encoding="utf-8")
    assert "problems/physics/" in text and 'comment="#"' in text
    for f in sorted((ROOT / "problems" / "physics").glob("*.csv")):
        assert _first_char(f) == "#", f
    for f in sorted((ROOT / "problems" / "physics_rough").glob("*.csv")):
        assert _first_char(f) != "#", f


def _first_char(f: Path) -> str:
    with f.open(encoding="utf-8") as fh:
        return fh.read(1)
