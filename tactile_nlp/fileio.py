"""Files that are never half written, and values made JSON-able: one place for both.

``write_text_atomic`` / ``write_json_atomic`` write to a temporary file in the target's own
folder, fsync it and rename it over the target (a rename within one file system is atomic),
so a reader, a crash or a Ctrl-C sees the old file or the new one, never a part. The file
gets ordinary permissions (0666 less the umask), not ``mkstemp``'s 0600.

``jsonable`` turns results and settings into plain JSON data (numpy arrays and scalars to
Python, non-finite floats to null, tuples to lists, dataclasses to dicts, Paths to text);
``normalise`` adds a JSON round trip with sorted keys, so that stored and fresh values
compare equal (what the sweep hashes and compares).
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """A temporary path beside ``path`` to write; renamed over ``path`` when the block ends
    without an exception, removed otherwise. Parents are created."""
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=".tmp")
    try:
        os.fchmod(fd, 0o666 & ~_umask())  # mkstemp makes 0600; a result is an ordinary file
        os.close(fd)
        yield Path(tmp)
        with open(tmp, "rb") as f:  # the data on disk before the name points to it
            os.fsync(f.fileno())
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_text_atomic(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically; returns the path."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(path)


def write_json_atomic(path: str | Path, data: Any, indent: int = 1) -> Path:
    """Write ``jsonable(data)`` as JSON to ``path`` atomically; returns the path."""
    return write_text_atomic(path, json.dumps(jsonable(data), indent=indent))


def jsonable(x: Any, *, finite: bool = True) -> Any:
    """``x`` as plain JSON data: dicts (keys as text), lists, numbers, text, bools, None.

    numpy arrays and scalars become Python lists and numbers, tuples lists, dataclasses
    dicts of their fields, Paths text. Non-finite floats become None (JSON has no inf or
    nan) unless ``finite=False``, which keeps them (a problem's settings may hold ``.inf``).
    """
    if hasattr(x, "__dataclass_fields__") and not isinstance(x, type):
        return {k: jsonable(getattr(x, k), finite=finite) for k in x.__dataclass_fields__}
    if isinstance(x, dict):
        return {str(k): jsonable(v, finite=finite) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v, finite=finite) for v in x]
    if isinstance(x, np.ndarray):
        return jsonable(x.tolist(), finite=finite)
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (float, np.floating)):
        v = float(x)
        return v if math.isfinite(v) or not finite else None
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, Path):
        return str(x)
    return x


def normalise(x: Any) -> Any:
    """``jsonable(x)`` through a JSON round trip with sorted keys: equal values compare equal
    whether fresh or read back from a file."""
    return json.loads(json.dumps(jsonable(x), sort_keys=True))
