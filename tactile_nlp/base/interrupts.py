"""Interrupts (SIGINT, SIGTERM) that stop a job at any stage, inside IPOPT included, and are
never mistaken for a result.

Why this is needed: CasADi checks for Python signals while IPOPT runs and turns a
KeyboardInterrupt into the IPOPT status ``NonIpopt_Exception_Thrown``, returning normally
with a junk iterate (cost nan, a garbage iteration count); a staged job then went on to its
next stage, and the CLI wrote the junk over a finished result with exit code 3. Here the
handler records which signal arrived and raises :class:`Interrupted` (a KeyboardInterrupt,
which makes CasADi stop IPOPT promptly); :func:`check`, called after every solve (also when
the solve raised), raises it again, so nothing after an interrupt is reported or written.
Exit code: 128 + the signal number (130 for SIGINT, 143 for SIGTERM).

:func:`deferred` holds the signals back for a short block that must not be cut in two (moving
a run's finished files into place); :func:`raise_interrupt` is the handler's action, for
handlers of their own (a sweep's worker processes).
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from types import FrameType

CLI_SIGNALS = (signal.SIGINT, signal.SIGTERM)  # what the command line turns into an exit
_received: int | None = None  # the first signal that arrived while a handler was installed
_spent = False  # _received has left the block that installed the handler, as an exception


class Interrupted(KeyboardInterrupt):
    """The job was interrupted by a signal; ``exit_code`` is 128 + its number."""

    def __init__(self, signum: int) -> None:
        self.signum = signum
        self.exit_code = 128 + signum
        super().__init__(f"interrupted by {signal.Signals(signum).name}")


def raise_interrupt(signum: int) -> None:
    """Record ``signum`` for :func:`check` and raise :class:`Interrupted`."""
    global _received
    if _received is None:
        _received = signum
    raise Interrupted(signum)


def _handler(signum: int, frame: FrameType | None) -> None:
    raise_interrupt(signum)


def received() -> int | None:
    """The signal that interrupted the job (None: none)."""
    return _received


def reset() -> None:
    """Forget an earlier interrupt (tests; a program that handled it and goes on)."""
    global _received, _spent
    _received, _spent = None, False


def check() -> None:
    """Raise :class:`Interrupted` if a signal arrived while a handler was installed."""
    if _received is not None:
        raise Interrupted(_received)


def cause(exc: BaseException) -> Interrupted | None:
    """The interrupt behind ``exc``, if a signal arrived: an exception raised after it is
    its consequence, whatever its type (a signal handler that raises inside a C extension
    can surface as a SystemError or a RuntimeError there, e.g. inside a CasADi call)."""
    if isinstance(exc, Interrupted):
        return exc
    return None if _received is None else Interrupted(_received)


@contextmanager
def handling(signals: tuple[int, ...] = (signal.SIGINT,)) -> Iterator[None]:
    """Within the block, ``signals`` raise :class:`Interrupted` and are remembered for
    :func:`check`. Outside the main thread (where Python delivers no signals) and where a
    handler of this module is installed already, it does nothing.

    A block that installs the handler starts a new job: an interrupt that already left
    such a block as its exception is forgotten (the caller had it; after one Ctrl-C in a
    Python session every later solve raised at once). One that has not (its exception
    swallowed on the way) still stops the new block at its :func:`check`."""
    global _spent
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {s: signal.getsignal(s) for s in signals}
    mine = [s for s, h in previous.items() if h is not _handler]
    if mine and _spent:
        reset()
    for s in mine:
        signal.signal(s, _handler)
    try:
        yield
    except BaseException:
        if mine and _received is not None:
            _spent = True
        raise
    finally:
        for s in mine:
            signal.signal(s, previous[s])


@contextmanager
def deferred(signals: tuple[int, ...] = CLI_SIGNALS) -> Iterator[None]:
    """Within the block, ``signals`` are held back: one that arrives is only noted, and acted
    on as the handler it found would have when the block ends (an :class:`Interrupted`, a
    KeyboardInterrupt, or the default action). Outside the main thread it does nothing.
    (Python-level, not a thread's signal mask: a signal to the process may be delivered to
    any of its threads, but Python runs handlers in the main thread.)"""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    held: list[int] = []
    previous = {s: signal.getsignal(s) for s in signals}
    for s in signals:
        signal.signal(s, lambda signum, frame: held.append(signum))
    try:
        yield
    finally:
        for s in signals:
            signal.signal(s, previous[s])
        if held:
            signum = held[0]
            action = previous[signum]
            if callable(action):
                action(signum, None)
            elif action == signal.SIG_DFL:
                signal.raise_signal(signum)
