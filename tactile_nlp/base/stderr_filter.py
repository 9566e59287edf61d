"""Keep CasADi's own lines off the command line's stderr unless ``--verbose`` asks for them.

CasADi writes its warnings (``CasADi - <date> WARNING("KeyboardInterruptException") [...]``
on Ctrl-C, for one) through Python's ``sys.stderr``, in pieces. :class:`LibraryLineFilter`
wraps the stream, joins the pieces into lines and drops the lines that start with
:data:`LIBRARY_PREFIXES`; everything else passes unchanged. The tool says in its own words
what such a line meant (an interrupt, a failed solve), so nothing is lost by default.
"""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Iterator
from typing import Any, TextIO

LIBRARY_PREFIXES = ("CasADi - ",)  # CasADi's warning and error lines


class LibraryLineFilter:
    """A text stream over ``stream`` that drops whole lines starting with ``prefixes``
    (counted in ``dropped``). A partial line waits for its newline (or :meth:`close`)."""

    def __init__(self, stream: TextIO, prefixes: tuple[str, ...] = LIBRARY_PREFIXES) -> None:
        self.stream, self.prefixes = stream, prefixes
        self.pending = ""
        self.dropped: list[str] = []

    def write(self, text: str) -> int:
        self.pending += text
        *lines, self.pending = self.pending.split("\n")
        for line in lines:
            if line.startswith(self.prefixes):
                self.dropped.append(line)
            else:
                self.stream.write(line + "\n")
        if self.pending and not any(p.startswith(self.pending) or self.pending.startswith(p)
                                    for p in self.prefixes):
            self.stream.write(self.pending)  # cannot be a library line: no need to wait
            self.pending = ""
        return len(text)

    def flush(self) -> None:
        self.stream.flush()

    def close(self) -> None:
        """Write out a partial line that is not a library line."""
        if self.pending and not self.pending.startswith(self.prefixes):
            self.stream.write(self.pending)
        self.pending = ""
        self.stream.flush()

    def __getattr__(self, name: str) -> Any:
        return getattr(self.stream, name)


@contextlib.contextmanager
def library_lines_hidden(hide: bool = True) -> Iterator[LibraryLineFilter | None]:
    """``sys.stderr`` filtered for the block (nothing done with ``hide`` False)."""
    if not hide:
        yield None
        return
    original = sys.stderr
    filtered = LibraryLineFilter(original)
    sys.stderr = filtered  # type: ignore[assignment]
    try:
        yield filtered
    finally:
        filtered.close()
        if sys.stderr is filtered:
            sys.stderr = original
