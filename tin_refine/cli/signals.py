"""SIGINT and SIGTERM during a command: unwind, remove the temporaries, exit 130 / 143.

Both handlers raise (SIGINT ``KeyboardInterrupt`` as Python's own does, SIGTERM
:class:`Terminated`), so the signal travels up through every ``with`` that owns a
temporary file or a lock and each removes its own; the engine's long calls run Python's
signal handlers now and then and raise what they raised. Neither is an ``Exception``,
so no ``except Exception`` on the way swallows them.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator


class Terminated(BaseException):
    """SIGTERM arrived (raised by the handler :func:`handled` installs)."""

    signum = signal.SIGTERM


#: Exit codes of a command stopped by a signal (128 + its number, as shells report it).
EXIT_CODES = {signal.SIGINT: 130, signal.SIGTERM: 143}


def _on_sigterm(signum: int, frame: object) -> None:
    raise Terminated()


@contextlib.contextmanager
def handled() -> Iterator[None]:
    """Installs the handlers for the block (main thread only; elsewhere it does nothing)
    and puts the previous ones back after it."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {s: signal.getsignal(s) for s in EXIT_CODES}
    # A SIGINT its parent ignores (nohup, a shell's background job) stays ignored.
    if previous[signal.SIGINT] is not signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        yield
    finally:
        for s, handler in previous.items():
            if handler is not None:
                signal.signal(s, handler)


@contextlib.contextmanager
def held() -> Iterator[None]:
    """SIGINT and SIGTERM wait until the block ends (then they act as usual): for
    bookkeeping that must not be cut in two, such as starting a worker process and
    recording it. Unlike a blocked signal mask, this is not inherited by the worker."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    arrived: list[int] = []
    previous = {s: signal.getsignal(s) for s in EXIT_CODES}
    for s, handler in previous.items():
        if handler is not signal.SIG_IGN:
            signal.signal(s, lambda signum, frame: arrived.append(signum))
    try:
        yield
    finally:
        for s, handler in previous.items():
            if handler is not None:
                signal.signal(s, handler)
        for signum in dict.fromkeys(arrived):
            signal.raise_signal(signum)


def signal_of(exc: BaseException) -> signal.Signals | None:
    """The signal an exception stands for, if it stands for one."""
    if isinstance(exc, KeyboardInterrupt):
        return signal.SIGINT
    if isinstance(exc, Terminated):
        return signal.SIGTERM
    return None
