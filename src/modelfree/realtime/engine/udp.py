"""The UDP backend in the compiled cycle: the session stays the backend's, the cycles move.

:class:`~modelfree.realtime.UDPBackend` opens the session in Python (its RESET, the
token, the server's dt, watchdog and HOLD bound) and closes it (the CLOSE with the safe
output, in the shutdown). In between the cycle sends and receives on the same socket,
whose file descriptor it is given, with the same numbers and bytes
(:mod:`.compiled.udp`). After the run :meth:`UDPSession.sync` gives the backend the
cycle's sequence numbers and counts, so its CLOSE is numbered as the Python engine's
would be; a stop the backend would have raised is raised with the backend's message.
"""

from __future__ import annotations

import os

import numpy as np

from modelfree.realtime import protocol
from modelfree.realtime.backends import PlantLostError
from modelfree.realtime.backends.udp import UDPBackend
from modelfree.realtime.engine.compiled.state import STOPS, UDP, C, H
from modelfree.realtime.engine.plant import CyclePlant

__all__ = ["UDPSession"]


class UDPSession(CyclePlant):
    """An opened :class:`~modelfree.realtime.UDPBackend` as the compiled cycle's plant."""

    kind = UDP

    def __init__(self, backend: UDPBackend) -> None:
        self.backend = backend

    def settings(self) -> dict[str, float]:
        """The session's fields: y(0) from the RESET still to read, the reply budget."""
        backend = self.backend
        return {
            "y": backend._y,
            "fresh": 1.0,
            "expected": backend._expected,
            "reply_timeout": backend.reply_timeout,
            "lost_after": backend.lost_after,
            "max_hold": backend.max_hold or 0,
        }

    def handles(self, table: np.ndarray) -> None:
        """The socket and the session token (its 64 bits as an ``int64``)."""
        table[H.fd] = self.backend._socket.fileno()
        table[H.token] = np.array(self.backend.token, dtype=np.uint64).view(np.int64)

    def sync(self, s: np.ndarray) -> None:
        """Give the backend the cycle's sequence number, counts and state."""
        backend = self.backend
        backend._expected = int(s[C.expected])
        backend._consecutive = int(s[C.silent])
        backend.missing = int(s[C.missing])
        backend.seq = int(s[C.seq])
        if not s[C.fresh]:
            backend._y = None

    def cause(self, status: int, s: np.ndarray, inbox: np.ndarray) -> BaseException | None:
        """The exception the Python backend raises for this stop, if it is the backend's."""
        backend = self.backend
        if status == STOPS.plant_lost:
            return backend.unanswered(int(s[C.silent]))
        if status == STOPS.os_error:
            code = int(s[C.error])
            return OSError(code, os.strerror(code))
        if status not in (STOPS.refused, STOPS.protocol):
            return None
        datagram = bytes(inbox[: int(s[C.datagram])])
        try:
            kind, _, _, payload = protocol.decode(datagram)
        except ValueError as error:
            return backend.foreign(str(error))
        if kind != protocol.ERROR:
            return backend.foreign("a REPLY without a value")
        try:
            backend._refused(payload)
        except (PlantLostError, RuntimeError) as error:
            return error
        return None
