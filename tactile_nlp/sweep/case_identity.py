"""A sweep case's identity: the settings a case stores and compares, and the folder name
made from them. Shared by the sweep file's reader (:mod:`.spec`, which names each case) and
the store (:mod:`.store`, which finds what is done), so that neither imports the other for
it."""

from __future__ import annotations

import hashlib
import json
import re
from typing import Any

from tactile_nlp.base.fileio import normalise
from tactile_nlp.config.schema import identity_omissions

__all__ = ["case_id_for", "case_settings", "settings_hash"]


def case_settings(problem: Any) -> dict[str, Any]:
    """A problem's settings as a case stores and compares them: without the keys its
    identity leaves out (machine resources such as threads, and keys at their legacy value:
    :func:`tactile_nlp.config.schema.identity_omissions`), so that a run with more threads, or a
    version that only added keys, reuses the results."""
    d = normalise(problem.to_dict())
    for path in identity_omissions(problem):
        node = d
        for key in path[:-1]:
            node = node.get(key, {}) if isinstance(node, dict) else {}
        if isinstance(node, dict):
            node.pop(path[-1], None)
    return d


def settings_hash(x: Any, n: int = 8) -> str:
    """First ``n`` hex digits of the SHA-1 of ``x`` as sorted-key JSON."""
    return hashlib.sha1(json.dumps(x, sort_keys=True).encode()).hexdigest()[:n]


def case_id_for(label: str, settings_hash: str) -> str:
    """Folder name of a case: its label made file-name safe, then its settings hash."""
    slug = re.sub(r"[^A-Za-z0-9.+=-]+", "_", label).strip("_")[:60] or "case"
    return f"{slug}-{settings_hash}"
