"""results/README.md indexes every file in results/ with the command that makes it, and each
results page's first lines give its command (a reader reruns what the docs quote)."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
RESULTS = ROOT / "results"
COMMAND = re.compile(r"python |tactile-nlp |\bsh |\.ci/")
HEAD_LINES = 15  # a results page gives its command within its first lines


def _rows() -> list[str]:
    text = (RESULTS / "README.md").read_text(encoding="utf-8")
    return [line for line in text.splitlines()
            if line.startswith("| [") or line.startswith("| `")]


def _cells(row: str) -> list[str]:
    return [c.strip() for c in row.strip().strip("|").split("|")]


def test_every_results_file_has_a_row_with_its_command() -> None:
    rows = _rows()
    missing = sorted(p.name for p in RESULTS.iterdir() if p.name != "README.md" and not any(
        re.search(rf"(?<![\w.-]){re.escape(p.name)}(?![\w-])", r) for r in rows))
    assert not missing, f"results/README.md has no row for {missing}"
    linked = {t.split("/")[0] for r in rows for t in re.findall(r"\]\(([^)#]+)\)", r)
              if not t.startswith("..")}
    dangling = sorted(n for n in linked if not (RESULTS / n).exists())
    assert not dangling, f"results/README.md links files that do not exist: {dangling}"
    no_command = [_cells(r)[0] for r in rows
                  if not any(COMMAND.search(c) for c in re.findall(r"`([^`]+)`", _cells(r)[1]))]
    assert not no_command, f"rows without a command in backticks: {no_command}"


def test_every_results_page_starts_with_its_command() -> None:
    missing = []
    for page in sorted(RESULTS.glob("*.md")):
        if page.name == "README.md":
            continue
        head = page.read_text(encoding="utf-8").splitlines()[:HEAD_LINES]
        quoted = [c for line in head for c in re.findall(r"`([^`]+)`", line)]
        block = [line for line in head if line.startswith("    ") or line.startswith("\t")]
        fenced = "```" in "\n".join(head)
        if not any(COMMAND.search(c) for c in quoted + block) and not (
                fenced and any(COMMAND.search(line) for line in head)):
            missing.append(page.name)
    assert not missing, f"results pages without their command in the first lines: {missing}"
