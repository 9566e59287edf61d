"""Files that are never half written, and values made JSON-able: one place for both.

``write_text_atomic`` / ``write_json_atomic`` write to a temporary file in the target's own
folder, fsync it and rename it over the target (a rename within one file system is atomic),
so a reader, a crash or a Ctrl-C sees the old file or the new one, never a part. The file
gets ordinary permissions (0666 less the umask), not ``mkstemp``'s 0600.

``staged_outputs`` does the same for all the files of one run (a solve's result.json,
poses.csv and figures; an export's folder): they are written into a staging folder inside
the output folder and moved into place only when the run completes, with SIGINT and SIGTERM
held back for that short commit; the previous run's files that this run does not produce
are removed, if the folder's record of what the tool wrote there (``WRITTEN``) lists them
as they are (a user's file of the same name is never removed). An interrupted or failed run
leaves the output folder as it was (a run killed outright may leave a ``.partial-*`` folder,
which the next run into it removes).
:func:`check_output_dir` finds, before any work, an ``--out`` that cannot be written, and
:func:`exclusive_lock` keeps two runs out of one folder.

``decode_text`` reads input files as UTF-8 (a byte-order mark is fine) and says where a file
stops being text. ``jsonable`` turns results and settings into plain JSON data (numpy arrays
and scalars to Python, non-finite floats to null, tuples to lists, dataclasses to dicts,
Paths to text); ``normalise`` adds a JSON round trip with sorted keys, so that stored and
fresh values compare equal (what the sweep hashes and compares).
"""

from __future__ import annotations

import errno
import json
import math
import os
import shutil
import tempfile
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from tactile_nlp.base import interrupts

PARTIAL_PREFIX = ".partial-"  # staging folders inside an output folder: <prefix><pid>-<random>


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextmanager
def atomic_path(path: str | Path, suffix: str = ".tmp") -> Iterator[Path]:
    """A temporary path beside ``path`` to write; renamed over ``path`` when the block ends
    without an exception, removed otherwise. Parents are created. ``suffix``: the temporary
    name's ending (a writer that reads its format from it, as matplotlib does, needs the
    target's)."""
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=suffix)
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


# --------------------------------------------------------------------------------------------
# Input text
# --------------------------------------------------------------------------------------------


class NotTextError(ValueError):
    """Bytes that are not UTF-8 text; ``line`` (1-based) and ``offset`` say where."""

    def __init__(self, message: str, offset: int, line: int) -> None:
        self.offset, self.line = offset, line
        super().__init__(message)


def decode_text(data: bytes) -> str:
    """``data`` as UTF-8 text (a leading byte-order mark dropped). Raises
    :class:`NotTextError` saying why it is not text (a NUL byte: binary or UTF-16; an invalid
    byte: another 8-bit encoding such as Latin-1) and where."""
    nul = data.find(b"\x00")
    if nul >= 0:
        raise NotTextError(
            f"not a text file: NUL byte at offset {nul} (a binary file, or UTF-16 text; save "
            "it as UTF-8)", nul, data[:nul].count(b"\n") + 1,
        )
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise NotTextError(
            f"not UTF-8 text: byte 0x{data[exc.start]:02x} at offset {exc.start} is not valid "
            "UTF-8 (is it Latin-1 or another 8-bit encoding? save the file as UTF-8)",
            exc.start, data[: exc.start].count(b"\n") + 1,
        ) from None


class TooLargeError(ValueError):
    """An input larger than its bound (a file, or a stream such as ``/dev/zero``)."""


CHUNK_BYTES = 1 << 20  # read_bounded reads this much at a time


def read_bounded(path: str | Path, limit: int, what: str = "file") -> bytes:
    """The bytes of ``path``, read in chunks and refused (:class:`TooLargeError`) past
    ``limit`` bytes, so that an endless stream (``/dev/zero``, a pipe) is never read whole.
    A NUL byte (binary data) is refused as soon as its chunk is read (:class:`NotTextError`):
    a text reader gets no further. Raises OSError where the file cannot be read."""
    parts: list[bytes] = []
    size = 0
    with open(path, "rb") as f:
        while True:
            chunk = f.read(CHUNK_BYTES)
            if not chunk:
                break
            nul = chunk.find(b"\x00")
            if nul >= 0:
                head = b"".join(parts) + chunk[:nul]
                raise NotTextError(
                    f"not a text file: NUL byte at offset {size + nul} (a binary file, or "
                    "UTF-16 text; save it as UTF-8)", size + nul, head.count(b"\n") + 1)
            size += len(chunk)
            if size > limit:
                raise TooLargeError(f"{what} larger than {limit / 1e6:g} MB (the bound of "
                                    f"such a file): is it the right file?")
            parts.append(chunk)
    return b"".join(parts)


def output_path(text: str) -> Path:
    """argparse type of ``--out``: a folder path; an empty one is refused (``Path('')`` is
    the current folder, where a run would write among, and remove, the user's files)."""
    import argparse

    if not text.strip():
        raise argparse.ArgumentTypeError(
            f"expected a folder, got {text!r} (the current folder is '.')")
    return Path(text)


# --------------------------------------------------------------------------------------------
# Output folders
# --------------------------------------------------------------------------------------------


class OutputError(ValueError):
    """An output folder that cannot be written (a file, under a file, no permission, a
    read-only file system) or that another run is writing."""


def _why(exc: OSError) -> str:
    if exc.errno == errno.EROFS:
        return "it is on a read-only file system"
    if exc.errno in (errno.EACCES, errno.EPERM):
        return "permission denied"
    if exc.errno == errno.ENOSPC:
        return "no space left on the device"
    return exc.strerror or str(exc)


def _create_probe_file(folder: Path) -> None:
    """Create and remove a file in ``folder`` (raises OSError where that is not possible)."""
    fd, name = tempfile.mkstemp(dir=folder, prefix=".write-test-")
    os.close(fd)
    os.unlink(name)


def check_output_dir(path: str | Path, what: str = "--out") -> Path:
    """Raise :class:`OutputError` (naming ``what`` and ``path``) unless ``path`` is a folder, or
    can be created as one, in which a file can be written. Nothing is left behind: a missing
    folder is not created here (the test file goes into its nearest existing parent)."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise OutputError(f"{what} {path}: is a file, not a folder")
    existing = path
    while not existing.exists():
        if existing.is_symlink():  # a dangling link
            raise OutputError(f"{what} {path}: {existing} is a broken symbolic link")
        existing = existing.parent
    if not existing.is_dir():
        raise OutputError(f"{what} {path}: cannot create it: {existing} is a file, not a folder")
    try:
        _create_probe_file(existing)
    except OSError as exc:
        where = "" if existing == path else f" in {existing}"
        raise OutputError(f"{what} {path}: cannot write{where}: {_why(exc)}") from None
    return path


def check_output_file(path: str | Path, what: str = "--out") -> Path:
    """Raise :class:`OutputError` (naming ``what`` and ``path``) unless ``path`` can be written
    as a file: not a folder, and its folder writable (checked as :func:`check_output_dir`
    does, nothing left behind). Called before the work, so a long run is not lost on it."""
    path = Path(path)
    if path.is_dir():
        raise OutputError(f"{what} {path}: is a folder; expected a file name (e.g. "
                          f"{path / 'profile.yaml'})")
    check_output_dir(path.parent, what=f"{what} {path}: its folder")
    return path


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _remove_stale_staging(out: Path) -> None:
    """Staging folders of runs into ``out`` that were killed outright (their process is gone)."""
    for d in out.glob(PARTIAL_PREFIX + "*"):
        pid = d.name[len(PARTIAL_PREFIX):].split("-", 1)[0]
        if d.is_dir() and pid.isdigit() and not _pid_alive(int(pid)):
            shutil.rmtree(d, ignore_errors=True)


def _files_below(folder: Path) -> list[Path]:
    return sorted(p.relative_to(folder) for p in folder.rglob("*") if not p.is_dir())


@contextmanager
def staged_outputs(
    out: str | Path, managed: Iterable[str] = (), last: str | None = None
) -> Iterator[Path]:
    """A staging folder for the outputs of one run into ``out``; when the block completes,
    every file written below it is moved to the same place in ``out`` (``last``, e.g.
    ``result.json``, after all others) and each path in ``managed`` (this kind of run's
    outputs, relative to ``out``) that the run did not produce is removed, if the folder's
    record (:data:`WRITTEN`) says a run of the tool wrote it as it is (a file of the user's
    of that name stays), with SIGINT and SIGTERM held back meanwhile. On an exception (an
    interrupt included) nothing in ``out`` changes and the staging folder is removed."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    _remove_stale_staging(out)
    stage = Path(tempfile.mkdtemp(dir=out, prefix=f"{PARTIAL_PREFIX}{os.getpid()}-"))
    try:
        yield stage
        produced = _files_below(stage)
        made = {q for p in produced for q in (p, *p.parents)}  # files and their folders
        final = [p for p in produced if str(p) == last]
        ours = read_written(out)
        gone = [n for n in managed if Path(n) not in made and _ours(out, n, ours)]
        records = {str(rel): file_digest(stage / rel) for rel in produced}
        with interrupts.deferred():
            for rel in produced:
                if rel not in final:
                    _move(stage / rel, out / rel)
            for name in gone:
                _remove(out / name)
                for k in [k for k in ours if k == name or k.startswith(name + "/")]:
                    del ours[k]
            for rel in final:
                _move(stage / rel, out / rel)
            _write_written(out, {**ours, **records})
    finally:
        shutil.rmtree(stage, ignore_errors=True)


WRITTEN = ".tactile_nlp_written.json"  # an output folder's record of the files runs wrote


def file_digest(path: Path) -> dict[str, Any]:
    """Size and SHA-256 of a file, as an output folder's record keeps them."""
    import hashlib

    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(CHUNK_BYTES), b""):
            h.update(chunk)
    return {"bytes": path.stat().st_size, "sha256": h.hexdigest()}


def read_written(out: Path) -> dict[str, Any]:
    """The record of the files earlier runs wrote into ``out`` (path -> size and SHA-256);
    empty when there is none or it is not readable."""
    try:
        d = json.loads(read_bounded(Path(out) / WRITTEN, 16 << 20).decode("utf-8"))
    except (OSError, ValueError):
        return {}
    return d.get("files", {}) if isinstance(d, dict) and isinstance(d.get("files"), dict) else {}


def _ours(out: Path, name: str, ours: dict[str, Any]) -> bool:
    """Whether ``out/name`` (a file, or a folder of files) is what runs of the tool wrote
    there, as the folder's record says (each file's size and SHA-256): only then is it
    removed, never a file of the user's."""
    path = out / name
    if path.is_symlink() or not path.exists():
        return False
    files = sorted(p for p in path.rglob("*") if not p.is_dir()) if path.is_dir() else [path]
    try:
        return all(not p.is_symlink() and ours.get(str(p.relative_to(out))) == file_digest(p)
                   for p in files)
    except OSError:
        return False


def _write_written(out: Path, files: dict[str, Any]) -> None:
    """Write the record of the files in ``out`` that runs of the tool wrote."""
    files = {k: v for k, v in sorted(files.items()) if (out / k).exists()}
    write_json_atomic(out / WRITTEN, {"files": files})


def _move(src: Path, target: Path) -> None:
    with open(src, "rb") as f:  # the data on disk before the name points to it
        os.fsync(f.fileno())
    target.parent.mkdir(parents=True, exist_ok=True)
    os.replace(src, target)


def _remove(path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path)
    else:
        path.unlink(missing_ok=True)


@contextmanager
def exclusive_lock(
    path: str | Path, what: str = "a run", folder: str | Path | None = None
) -> Iterator[None]:
    """Hold the lock file ``path`` (an advisory ``flock``, released when the process ends,
    however it ends) for the block; :class:`OutputError` when another process holds it,
    naming that process and ``folder`` (default: the lock file's)."""
    import fcntl

    path = Path(path)
    folder = path.parent if folder is None else folder
    path.parent.mkdir(parents=True, exist_ok=True)
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 64, 0).decode(errors="replace").strip() or "?"
            raise OutputError(
                f"{folder}: another process (pid {holder}) is running {what} into this "
                "folder; wait for it to finish, or use another --out"
            ) from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        yield
    finally:
        os.close(fd)  # releases the lock
