"""SIGTERM and SIGHUP end a command as Ctrl-C does.

Python turns SIGINT into :class:`KeyboardInterrupt`, which every command already
handles: a study records its finished rows and says "interrupted", the CLI prints one
line. By default SIGTERM (``kill``) and SIGHUP (the terminal closed) would kill the
process on the spot instead, leaving a study folder that says "running". While a
command runs they raise :class:`Terminated`, a ``KeyboardInterrupt``, so they take the
same path; the exit code is 128 plus the signal's number. Commands with their own stop
request (``run``, ``serve-plant``) install their handlers inside this and restore these.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator
from typing import Any

__all__ = ["TERMINATING", "Terminated", "exit_code", "terminate_as_interrupt"]

TERMINATING = tuple(
    getattr(signal, name) for name in ("SIGTERM", "SIGHUP") if hasattr(signal, name)
)
"""The signals that raise :class:`Terminated` (a study's local workers set their own:
:mod:`modelfree.studies.backend`)."""


class Terminated(KeyboardInterrupt):
    """A SIGTERM or SIGHUP, raised in the main thread as Ctrl-C raises KeyboardInterrupt."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def _raise(signum: int, frame: Any) -> None:
    raise Terminated(signum)


def exit_code(interrupt: KeyboardInterrupt) -> int:
    """128 plus the signal's number: 130 for Ctrl-C, 143 for SIGTERM, 129 for SIGHUP."""
    return 128 + (interrupt.signum if isinstance(interrupt, Terminated) else signal.SIGINT)


@contextlib.contextmanager
def terminate_as_interrupt() -> Iterator[None]:
    """Raise :class:`Terminated` on SIGTERM and SIGHUP while the block runs.

    A signal the process ignores (``nohup`` ignores SIGHUP) stays ignored, and outside
    the main thread, where Python cannot install handlers, nothing is installed. The
    previous handlers come back at the end.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous: dict[int, Any] = {}
    try:
        for signum in TERMINATING:
            old = signal.getsignal(signum)
            if old is signal.SIG_IGN:
                continue
            signal.signal(signum, _raise)
            previous[signum] = signal.SIG_DFL if old is None else old
        yield
    finally:
        for signum, old in previous.items():
            signal.signal(signum, old)
