"""SIGTERM and SIGHUP end a command as Ctrl-C does; signal handlers installed for a block.

Python turns SIGINT into :class:`KeyboardInterrupt`, which every command already
handles: a study records its finished rows and says "interrupted", the CLI prints one
line. By default SIGTERM (``kill``) and SIGHUP (the terminal closed) would kill the
process on the spot instead, leaving a study folder that says "running". While a
command runs they raise :class:`Terminated`, a ``KeyboardInterrupt``, so they take the
same path; the exit code is 128 plus the signal's number. The first one raises; any
that follow (a closed terminal sends SIGHUP twice: the kernel, then the shell) are
ignored until the block ends, so they cannot cut the clean-up short. Commands with
their own stop request (``run``, ``serve-plant``) install their handlers inside this
and restore these.

:func:`handling` installs handlers for a block and puts the previous ones back with
the signals blocked, so that no signal lands between two restorations; it serves this
module and :meth:`modelfree.realtime.StopRequest.signals`.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Callable, Iterator
from typing import Any, NoReturn

__all__ = ["TERMINATING", "Terminated", "exit_code", "handling", "terminate_as_interrupt"]

TERMINATING = tuple(
    getattr(signal, name) for name in ("SIGTERM", "SIGHUP") if hasattr(signal, name)
)
"""The signals that raise :class:`Terminated` (a study's local workers set their own:
:mod:`modelfree.studies.backend`)."""


class Terminated(KeyboardInterrupt):
    """A SIGTERM or SIGHUP, raised in the main thread as Ctrl-C raises KeyboardInterrupt.

    Parameters
    ----------
    signum : int
        The signal's number.

    Attributes
    ----------
    signum : int
        The signal's number; ``str()`` gives its name.
    """

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = int(signum)

    def __str__(self) -> str:
        return signal.Signals(self.signum).name


def exit_code(interrupt: KeyboardInterrupt) -> int:
    """128 plus the signal's number: 130 for Ctrl-C, 143 for SIGTERM, 129 for SIGHUP."""
    return 128 + (interrupt.signum if isinstance(interrupt, Terminated) else signal.SIGINT)


@contextlib.contextmanager
def handling(signums: tuple[int, ...], handler: Callable[[int, Any], Any]) -> Iterator[None]:
    """Give ``signums`` to ``handler`` while the block runs.

    A signal the process ignores (``nohup`` ignores SIGHUP) stays ignored, and outside
    the main thread, where Python cannot install handlers, nothing is installed. The
    previous handlers come back at the end, with the signals blocked meanwhile (where
    the platform can block them): one arriving then is delivered after, to its previous
    handler.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous: dict[int, Any] = {}
    try:
        for signum in signums:
            old = signal.getsignal(signum)
            if old is signal.SIG_IGN:
                continue
            previous[signum] = signal.SIG_DFL if old is None else old
            signal.signal(signum, handler)
        yield
    finally:
        with _blocked(tuple(previous)):
            for signum, old in previous.items():
                signal.signal(signum, old)


@contextlib.contextmanager
def _blocked(signums: tuple[int, ...]) -> Iterator[None]:
    if not signums or not hasattr(signal, "pthread_sigmask"):
        yield
        return
    signal.pthread_sigmask(signal.SIG_BLOCK, signums)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_UNBLOCK, signums)


def _raise(signum: int, frame: Any) -> NoReturn:
    """The first SIGTERM or SIGHUP: ignore the rest until the block ends, then raise."""
    for terminating in TERMINATING:
        if signal.getsignal(terminating) is _raise:
            signal.signal(terminating, _already_stopping)
    raise Terminated(signum)


def _already_stopping(signum: int, frame: Any) -> None:
    """A SIGTERM or SIGHUP after the first: the command is stopping already."""


@contextlib.contextmanager
def terminate_as_interrupt() -> Iterator[None]:
    """Raise :class:`Terminated` on the first SIGTERM or SIGHUP while the block runs.

    The rules of :func:`handling` apply: an ignored signal stays ignored, nothing is
    installed outside the main thread, and the previous handlers come back at the end.
    """
    with handling(TERMINATING, _raise):
        yield
