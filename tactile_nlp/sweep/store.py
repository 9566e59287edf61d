"""What a sweep keeps on disk, and how a rerun finds what is already done.

Layout of ``OUT``: ``cases/<case_id>/result.json`` (the done mark, written last and
atomically), ``cases/<case_id>/failed.json`` (a case that raised; retried on the next run),
the case's figures with ``--plots``, and ``.logs/<hash>.npz``, the simulated-log cache
(simulated logs are deterministic in ``data`` + ``object`` + ``probe`` + ``friction``, so
each distinct log is simulated once).

A case's id is a readable label plus a short hash of its settings (``problem.to_dict()``,
JSON-normalised, machine resources left out). A stored result counts as this case's when
its settings are this case's read with today's schema (:func:`settings_match`), and a
folder whose id changed only because a new option's default joined the hash is adopted
under the new id.
"""

from __future__ import annotations

import json
import os
import re
import shutil
from pathlib import Path
from typing import TYPE_CHECKING, Any

from tactile_nlp.base.fileio import normalise, write_json_atomic
from tactile_nlp.config.problem import Problem, problem_from_dict
from tactile_nlp.config.schema import fill_legacy_keys
from tactile_nlp.config.yaml_io import ProblemError
from tactile_nlp.sweep.case_identity import case_settings, settings_hash

if TYPE_CHECKING:
    from tactile_nlp.sweep.spec import Case

LOG_SECTIONS = ("data", "object", "probe", "friction")  # what a simulated log depends on
CASE_FIGURES = ("initial_guess.png", "estimate.png", "instants.png")  # --plots, per case



# --------------------------------------------------------------------------------------------
# Identity (a case's own: :mod:`.case_identity`)
# --------------------------------------------------------------------------------------------


def log_key(problem: Problem) -> str | None:
    """Cache key of a simulated log (None: the problem reads a log file, nothing to cache)."""
    if problem.data.simulate is None:
        return None
    d = problem.to_dict()
    return settings_hash(normalise({k: d[k] for k in LOG_SECTIONS}), 16)


def case_meta(case: Case) -> dict[str, Any]:
    """The ``sweep`` entry of a case's result.json and failed.json."""
    return {
        "case_id": case.case_id,
        "experiment": case.experiment,
        "label": case.label,
        "matrix": case.matrix,
        "overrides": case.overrides,
        "settings_hash": case.settings_hash,
    }


# --------------------------------------------------------------------------------------------
# Matching stored settings
# --------------------------------------------------------------------------------------------


def settings_match(stored: Any, case: Case) -> bool:
    """The stored settings are this case's, read with today's schema.

    A result written before a key existed lacks it; read again through
    :func:`problem_from_dict`, the key gets its default, which does what the old version
    did unless the key declares otherwise in the schema: then it counts as the value the
    old version behaved as, where this case computes the same
    (``legacy`` metadata, :func:`tactile_nlp.config.schema.fill_legacy_keys`).
    """
    if not isinstance(stored, dict):
        return False
    if stored == case.settings:
        return True
    filled = fill_legacy_keys(stored, case.problem)
    if filled is None:
        return False
    try:
        upgraded = problem_from_dict(filled, case.problem.source, base_dir=case.problem.base_dir)
    except ProblemError:
        return False
    return case_settings(upgraded) == case.settings


def read_json(path: Path) -> dict | None:
    """A JSON file's content, or None if it is missing or unreadable."""
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


# --------------------------------------------------------------------------------------------
# The output folder
# --------------------------------------------------------------------------------------------


class SweepStore:
    """The files of one sweep's output folder ``out``."""

    def __init__(self, out: Path) -> None:
        self.out = Path(out)
        self.logs_dir = self.out / ".logs"

    def prepare(self) -> None:
        """Create the folder and the log cache (ignored by git)."""
        self.out.mkdir(parents=True, exist_ok=True)
        self.logs_dir.mkdir(exist_ok=True)
        (self.logs_dir / ".gitignore").write_text("*\n")

    def case_dir(self, case: Case) -> Path:
        return self.out / "cases" / case.case_id

    def log_file(self, key: str) -> Path:
        """The cached simulated log of :func:`log_key` ``key``."""
        return self.logs_dir / f"{key}.npz"

    def log_path(self, problem: Problem) -> Path | None:
        """Where the problem's simulated log is cached (None: it reads a log file)."""
        k = log_key(problem)
        return None if k is None else self.log_file(k)

    def result(self, case: Case) -> dict | None:
        """The case's result.json if it holds this case's settings."""
        res = read_json(self.case_dir(case) / "result.json")
        return res if res is not None and settings_match(res.get("settings"), case) else None

    def failure(self, case: Case) -> dict | None:
        """The case's failed.json if it holds this case's settings."""
        fail = read_json(self.case_dir(case) / "failed.json")
        return fail if fail is not None and settings_match(fail.get("settings"), case) else None

    def is_done(self, case: Case, plots: bool = False) -> bool:
        """result.json exists and holds this case's settings (and, with ``plots``, the case's
        figures exist too: a case finished without them is solved again to draw them)."""
        d = self.case_dir(case)
        try:
            stored = json.loads((d / "result.json").read_text())
        except (OSError, ValueError):
            return False
        if plots and not all((d / f).exists() for f in CASE_FIGURES):
            return False
        return settings_match(stored.get("settings"), case)

    def write_result(self, case: Case, summary: dict[str, Any]) -> None:
        """result.json (the done mark); an earlier failure record is removed."""
        d = self.case_dir(case)
        write_json_atomic(d / "result.json", summary)
        (d / "failed.json").unlink(missing_ok=True)

    def write_failure(self, case: Case, error: str, tb: str = "") -> None:
        """failed.json; a result of earlier settings (a forced rerun that failed) goes."""
        d = self.case_dir(case)
        write_json_atomic(
            d / "failed.json",
            {"error": error, "traceback": tb, "sweep": case_meta(case), "settings": case.settings},
        )
        (d / "result.json").unlink(missing_ok=True)

    def adopt_moved_results(self, cases: list[Case]) -> int:
        """Rename case folders whose id changed (the id hashes the settings, so a new option's
        default changes it) but whose result matches: found by the same label prefix."""
        cases_dir = self.out / "cases"
        if not cases_dir.is_dir():
            return 0
        moved = 0
        for c in cases:
            target = self.case_dir(c)
            if (target / "result.json").exists():
                continue
            prefix = c.case_id.rsplit("-", 1)[0] + "-"
            for d in sorted(cases_dir.glob(prefix + "*")):
                rest = d.name[len(prefix):]
                if d == target or not re.fullmatch(r"[0-9a-f]+", rest) or not d.is_dir():
                    continue
                stored = read_json(d / "result.json")
                if stored is not None and settings_match(stored.get("settings"), c):
                    if target.exists():
                        shutil.rmtree(target)
                    os.replace(d, target)
                    moved += 1
                    break
        return moved
