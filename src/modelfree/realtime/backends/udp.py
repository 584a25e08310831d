"""UDP client backend for a plant server (``modelfree serve-plant``).

Sessions: :meth:`UDPBackend.open` sends a RESET and keeps the session token of the
reply; every later request carries it, from the same socket (the same address), so
the server serves this backend alone until :meth:`UDPBackend.release` ends the
session with a CLOSE carrying the safe output. A server busy with another client
refuses the RESET: :class:`~modelfree.realtime.backends.PlantBusyError`.

Sequence numbers are cycle indices, served by the rule of
:mod:`modelfree.realtime.emulator`: ``write(u)`` in cycle k sends a STEP
numbered k + 1 and ``hold(n)`` a HOLD numbered with the index of the measurement
after the n held cycles (split into several HOLDs if n exceeds the server's bound).
The next ``read()`` spins up to ``reply_timeout`` seconds for the REPLY with the
expected number, discarding stale replies (other numbers, e.g. a late answer to
an earlier request). The server refuses any request that is not the next one
expected, so a request it never received (a full receive buffer) ends the run
with the server's ERROR as :class:`~modelfree.realtime.backends.PlantLostError`.

Reply budget: ``reply_timeout`` defaults to :data:`REPLY_BUDGET` (0.75) period from the start of the
read, so a late reply is still used when it leaves a quarter period for the
control step and the write (MFAPC takes about 10 us). A reply later than that
makes ``read`` return ``None``: the runner then skips the cycle and holds the
input (``hold(1)``), which keeps the plant's time equal to the cycle count; it
never reuses an old measurement. ``lost_after`` consecutive cycles without a
reply raise :class:`~modelfree.realtime.backends.PlantLostError`, so a server
that stops answering is detected within ``lost_after`` periods; a server whose
watchdog ended the session (this client stalled for longer than its timeout)
says so in an ERROR, raised the same way.
"""

from __future__ import annotations

import contextlib
import socket
import time

import numpy as np

from modelfree.realtime import protocol
from modelfree.realtime.backends import PlantBusyError, PlantLostError

__all__ = ["REPLY_BUDGET", "UDPBackend"]

REPLY_BUDGET = 0.75
"""The default ``reply_timeout``, in periods (see the module docstring)."""
RELEASE_ATTEMPTS = 5
"""CLOSE datagrams sent, each waiting ``RELEASE_WAIT`` s for the reply, before giving up."""
RELEASE_WAIT = 0.02
RATE_TOLERANCE = 1e-9
"""Largest relative difference between the loop period and the served plant's dt."""


class UDPBackend:
    """Talk to a plant server over UDP, in a session of its own.

    Parameters
    ----------
    host, port : str, int
        Address of the plant server; port 1-65535.
    period : float
        Loop period in seconds; sets the default ``reply_timeout``, the message of a
        lost plant, and must equal the served plant's sample time (checked at
        :meth:`open`).
    reply_timeout : float, optional
        Longest wait in ``read`` for the expected reply (default :data:`REPLY_BUDGET`
        period).
    lost_after : int, optional
        Consecutive cycles without a reply after which the plant counts as lost
        (>= 1); default: 100 ms worth of periods (1000 at 10 kHz), at least 5. A
        loaded virtual machine can stall the server for 60 ms without losing it.
    seed : int, optional
        Seed sent with the RESET (0 to 2**53, which a float64 carries exactly), so
        the server's plant noise matches an in-process run with the same seed;
        ``None`` uses the server's own.
    open_timeout : float
        Seconds to wait for the RESET reply in :meth:`open`.

    Attributes
    ----------
    token : int
        The session's token (0 when no session is open).
    watchdog, max_hold : float, int
        The server's watchdog timeout (s) and HOLD bound (cycles), from the RESET reply.
    """

    def __init__(
        self,
        host: str,
        port: int,
        *,
        period: float,
        reply_timeout: float | None = None,
        lost_after: int | None = None,
        seed: int | None = None,
        open_timeout: float = 1.0,
    ) -> None:
        if not period > 0.0:
            raise ValueError(f"UDPBackend.period={period!r} must be > 0 seconds")
        if lost_after is None:
            lost_after = max(5, round(0.1 / period))
        if isinstance(lost_after, bool) or not isinstance(lost_after, int) or lost_after < 1:
            raise ValueError(f"UDPBackend.lost_after={lost_after!r} must be an integer >= 1")
        if isinstance(port, bool) or not isinstance(port, int) or not 1 <= port <= 65535:
            raise ValueError(f"UDPBackend.port={port!r} must be an integer in 1..65535")
        if seed is not None and not (
            isinstance(seed, int) and 0 <= seed <= protocol.MAX_EXACT_SEED
        ):
            raise ValueError(
                f"UDPBackend.seed={seed!r} must be an integer in 0..2**53 (a RESET carries "
                "it as a float64, exact only up to 2**53)"
            )
        self.host, self.port = host, port
        self.period = float(period)
        default = REPLY_BUDGET * self.period
        self.reply_timeout = default if reply_timeout is None else float(reply_timeout)
        self.lost_after = lost_after
        self.seed = seed
        self.open_timeout = float(open_timeout)
        self.seq = -1
        self.missing = 0
        self.token = 0
        self.watchdog = self.max_hold = None
        self._consecutive = 0
        self._expected = 0
        self._y: float | None = None
        self._socket: socket.socket | None = None

    @property
    def url(self) -> str:
        """``udp://host:port``."""
        return f"udp://{self.host}:{self.port}"

    def open(self) -> float:
        """Open a session with a RESET and return y(0) from the reply.

        Raises
        ------
        PlantBusyError
            If the server is in a session with another client.
        PlantLostError
            If no server answers within ``open_timeout``.
        ValueError
            If the served plant's sample time is not the loop period, or it has more
            than one output (the session is closed again).
        """
        self._socket = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self._socket.connect((self.host, self.port))
        except OSError as error:
            self.close()
            raise PlantLostError(f"cannot reach {self.url}: {error.strerror or error}") from None
        self._socket.setblocking(False)
        values = [] if self.seed is None else [float(self.seed)]
        deadline = time.perf_counter() + self.open_timeout
        while time.perf_counter() < deadline:
            self._send(protocol.RESET, 0, values)
            reply = self._receive(0, min(0.2, deadline - time.perf_counter()), reset=True)
            if reply is not None:
                return self._start(reply)
        raise PlantLostError(
            f"no plant server answers at {self.url} within {self.open_timeout:g} s; "
            f"start one with: modelfree serve-plant piezo --port {self.port}"
        )

    def _start(self, reply: np.ndarray) -> float:
        """Check the session's plant against this loop; keep y(0)."""
        dt, watchdog, max_hold, y0 = reply[0], reply[1], int(reply[2]), reply[3:]
        problem = ""
        if abs(dt / self.period - 1.0) > RATE_TOLERANCE:
            problem = (
                f"the plant server at {self.url} steps its plant by dt={dt:g} s per request, "
                f"so run the loop at {1.0 / dt:g} Hz, not {1.0 / self.period:g} Hz"
            )
        elif len(y0) != 1:
            problem = (
                f"plant server at {self.url} has {len(y0)} outputs; "
                "the real-time runner is single-input single-output"
            )
        if problem:
            self._send(protocol.CLOSE, 1, [])
            self.close()
            raise ValueError(problem)
        self.watchdog, self.max_hold = float(watchdog), max_hold
        self._y, self.seq, self._expected = float(y0[0]), 0, 0
        return self._y

    def read(self) -> float | None:
        """Return y(k) from the reply to the last request, or ``None`` if it is late."""
        if self._y is not None:  # y(0) from the RESET
            y, self._y, self.seq = self._y, None, 0
            return y
        reply = self._receive(self._expected, self.reply_timeout)
        if reply is None:
            self._on_missing()
            return None
        self._consecutive = 0
        self.seq = self._expected
        return float(reply[0])

    def write(self, u: float) -> None:
        """Send u(k) in a STEP datagram numbered k + 1."""
        self._expected += 1
        self._send(protocol.STEP, self._expected, (u,))

    def hold(self, n: int) -> None:
        """Send HOLDs: the server steps its plant ``n`` times with the last input."""
        while n > 0:
            take = min(n, self.max_hold or n)
            self._expected += take
            self._send(protocol.HOLD, self._expected, (float(take),))
            n -= take

    def release(self, safe_output: float) -> int:
        """End the session with a CLOSE carrying ``safe_output``; return the plant's cycles.

        The CLOSE is numbered one past the last request, so a late reply to that
        request cannot be taken for its answer. It is sent up to
        :data:`RELEASE_ATTEMPTS` times.

        Raises
        ------
        PlantLostError
            If the server never confirms, or says the session had already ended (its
            watchdog then applied the server's own safe output).
        """
        seq = self._expected + 1
        for _ in range(RELEASE_ATTEMPTS):
            self._send(protocol.CLOSE, seq, (safe_output,))
            reply = self._receive(seq, RELEASE_WAIT)
            if reply is not None:
                self.token = 0
                return int(reply[0])
        raise PlantLostError(
            f"plant server at {self.url} did not confirm the safe output "
            f"({RELEASE_ATTEMPTS} CLOSE datagrams, {RELEASE_ATTEMPTS * RELEASE_WAIT * 1e3:g} ms)"
        )

    def close(self) -> None:
        """Close the socket (the server keeps running); safe to call twice."""
        if self._socket is not None:
            self._socket.close()
            self._socket = None

    def _send(self, kind: int, seq: int, values: object) -> None:
        with contextlib.suppress(ConnectionRefusedError):  # server gone: no reply will come
            self._socket.send(protocol.encode(kind, seq, values, self.token))

    def _receive(self, seq: int, timeout: float, reset: bool = False) -> np.ndarray | None:
        """Spin on the non-blocking socket for the REPLY numbered ``seq``.

        Busy-waiting, like the runner's clock, avoids the wake-up latency of a
        blocking receive (tens to hundreds of microseconds on a virtual machine).
        Returns ``None`` on timeout or when the server is gone. The reply to a RESET
        (``reset``) brings the session's token; any other must carry it.
        """
        end = time.perf_counter() + timeout
        recv = self._socket.recv
        while True:
            try:
                datagram = recv(65536)
            except BlockingIOError:
                if time.perf_counter() >= end:
                    return None
                continue
            except ConnectionRefusedError:
                return None
            try:
                kind, got, token, values = protocol.decode(datagram)
            except ValueError as error:
                raise self.foreign(str(error)) from None
            if kind == protocol.ERROR:
                self._refused(values)
            if got != seq % protocol.SEQ_MODULO or (kind != protocol.REPLY):
                continue
            if reset:
                self.token = token
                return values
            if token == self.token:
                if not len(values):
                    raise self.foreign("a REPLY without a value")
                return values

    def _refused(self, payload: bytes) -> None:
        code, message = protocol.decode_error(payload)
        if code == protocol.BUSY:
            raise PlantBusyError(f"plant server busy: {self.url} answered: {message}")
        raise PlantLostError(f"plant server at {self.url} answered: {message}")

    def _on_missing(self) -> None:
        self.missing += 1
        self._consecutive += 1
        self.seq = -1
        if self._consecutive >= self.lost_after:
            raise self.unanswered(self._consecutive)

    def unanswered(self, cycles: int) -> PlantLostError:
        """The error of a server that left ``cycles`` consecutive cycles unanswered."""
        return PlantLostError(
            f"plant server at {self.url} did not answer for {cycles} consecutive "
            f"cycles ({cycles * self.period * 1e3:.3g} ms at {1.0 / self.period:g} Hz)"
        )

    def foreign(self, detail: str) -> PlantLostError:
        """The error of a datagram that is not this protocol's, ``detail`` saying why."""
        return PlantLostError(f"{self.url} speaks another protocol: {detail}")

    def __repr__(self) -> str:
        return (
            f"UDPBackend(url={self.url!r}, period={self.period!r}, "
            f"reply_timeout={self.reply_timeout!r}, lost_after={self.lost_after!r}, "
            f"seed={self.seed!r})"
        )
