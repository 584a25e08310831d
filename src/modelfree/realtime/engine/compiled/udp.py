"""The plant-server protocol in the compiled cycle: STEP and HOLD out, REPLY and ERROR in.

The byte layout is :mod:`modelfree.realtime.protocol`'s, read from its ``HEADER``
struct (the offset and size of each field are computed from its format when this module
is imported, so the two cannot drift apart); the tests check the bytes against
:func:`~modelfree.realtime.protocol.encode` and :func:`~modelfree.realtime.protocol.decode`.
The rules are :class:`~modelfree.realtime.backends.udp.UDPBackend`'s, per cycle (the
session is opened and closed by that backend, in Python):

- ``write(u)`` in cycle k sends STEP number k + 1 with u; ``hold(n)`` sends HOLDs
  numbered with the index after the held cycles, each at most ``max_hold`` long;
- ``read`` returns y(0) from the RESET first, then spins on the non-blocking socket up to
  ``reply_timeout`` for the REPLY with the expected number and the session's token,
  discarding any other; none in time is a missing reply, and ``lost_after`` in a row
  lose the plant. An ERROR, or a datagram of another protocol, stops the cycle with the
  datagram kept for the supervisor, which raises what the Python backend raises.
"""

from __future__ import annotations

import errno as errnos
import re
import struct

from modelfree.kernels._cache import kernel
from modelfree.realtime import protocol
from modelfree.realtime.engine.compiled import clock, ffi
from modelfree.realtime.engine.compiled.state import STOPS, C, F, H

__all__ = ["SLOTS", "decode_header", "encode", "hold", "read", "write"]


def _slots(header: struct.Struct) -> dict[str, tuple[int, int]]:
    """``{field: (offset, size)}`` of the header, from its format (one code per field)."""
    order, codes = header.format[0], re.findall(r"\d*[a-zA-Z]", header.format[1:])
    names = ("magic", "version", "kind", "seq", "token", "n")
    if order != "<" or len(codes) != len(names):
        raise ImportError(f"protocol.HEADER {header.format!r} is not the layout this codec reads")
    return {
        name: (struct.calcsize(order + "".join(codes[:i])), struct.calcsize(order + code))
        for i, (name, code) in enumerate(zip(names, codes, strict=True))
    }


SLOTS = _slots(protocol.HEADER)
"""Offset and size of each header field, from :data:`modelfree.realtime.protocol.HEADER`."""
MAGIC_AT, MAGIC_SIZE = SLOTS["magic"]
VERSION_AT, _ = SLOTS["version"]
KIND_AT, _ = SLOTS["kind"]
SEQ_AT, SEQ_SIZE = SLOTS["seq"]
TOKEN_AT, TOKEN_SIZE = SLOTS["token"]
N_AT, N_SIZE = SLOTS["n"]
SIZE = protocol.HEADER.size
MAGIC0, MAGIC1 = protocol.MAGIC
VERSION = protocol.VERSION
STEP, HOLD, REPLY, ERROR = protocol.STEP, protocol.HOLD, protocol.REPLY, protocol.ERROR
SEQ_MASK = protocol.SEQ_MODULO - 1
VALUE = 8
"""Bytes of one float64 value."""
RECEIVE = 65536
"""Largest datagram read, as the Python backend's ``recv(65536)``."""
AGAIN = (errnos.EAGAIN, errnos.EWOULDBLOCK, errnos.EINTR)
REFUSED = errnos.ECONNREFUSED


@kernel
def _put(buffer, at: int, size: int, value: int) -> None:
    """``size`` bytes of ``value`` at ``buffer[at:]``, little-endian."""
    for i in range(size):
        buffer[at + i] = (value >> (8 * i)) & 0xFF


@kernel
def _get(buffer, at: int, size: int) -> int:
    """The little-endian integer of ``size`` bytes at ``buffer[at:]`` (8 bytes wrap to int64)."""
    value = 0
    for i in range(size):
        value |= int(buffer[at + i]) << (8 * i)
    return value


@kernel
def encode(buffer, kind: int, seq: int, token: int, value: float) -> int:
    """One datagram of ``kind`` carrying one value, as ``protocol.encode``; its length."""
    buffer[MAGIC_AT] = MAGIC0
    buffer[MAGIC_AT + 1] = MAGIC1
    buffer[VERSION_AT] = VERSION
    buffer[KIND_AT] = kind
    _put(buffer, SEQ_AT, SEQ_SIZE, seq & SEQ_MASK)
    _put(buffer, TOKEN_AT, TOKEN_SIZE, token)
    _put(buffer, N_AT, N_SIZE, 1)
    _put(buffer, SIZE, VALUE, ffi.float_to_bits(value))
    return SIZE + VALUE


@kernel
def decode_header(buffer, length: int):
    """``(valid, kind, seq, token, n)`` of a datagram, valid by ``protocol.decode``'s checks."""
    if length < SIZE:
        return False, 0, 0, 0, 0
    if buffer[MAGIC_AT] != MAGIC0 or buffer[MAGIC_AT + 1] != MAGIC1:
        return False, 0, 0, 0, 0
    kind = int(buffer[KIND_AT])
    n = _get(buffer, N_AT, N_SIZE)
    if buffer[VERSION_AT] != VERSION:
        valid = False
    elif kind == ERROR:
        valid = length - SIZE == n and n >= 1
    else:
        valid = length - SIZE == VALUE * n
    return valid, kind, _get(buffer, SEQ_AT, SEQ_SIZE), _get(buffer, TOKEN_AT, TOKEN_SIZE), n


@kernel
def _send(s, fns, handles, out, kind: int, seq: int, value: float) -> int:
    """Send one datagram; a stop code (a refused connection is ignored: no reply will come)."""
    length = encode(out, kind, seq, handles[H.token], value)
    while ffi.sendto(fns[F.sendto], handles[H.fd], out.ctypes.data, length, 0, 0, 0) < 0:
        error = ffi.errno(fns[F.errno])
        if error == REFUSED:
            break
        if error != errnos.EINTR:  # interrupted: send again, as Python's socket does
            s[C.error] = error
            return STOPS.os_error
    return STOPS.completed


@kernel
def _receive(s, fns, handles, scratch, buffer, seq: int, timeout: float):
    """Spin up to ``timeout`` s for the REPLY numbered ``seq``: ``(stop, got, y)``."""
    end = clock.monotonic(fns, scratch) + timeout
    while True:
        length = ffi.recv(fns[F.recv], handles[H.fd], buffer.ctypes.data, RECEIVE, 0)
        if length < 0:
            error = ffi.errno(fns[F.errno])
            if error == REFUSED:
                return STOPS.completed, False, 0.0
            if error not in AGAIN:
                s[C.error] = error
                return STOPS.os_error, False, 0.0
            if clock.monotonic(fns, scratch) >= end:
                return STOPS.completed, False, 0.0
            continue
        valid, kind, got, token, n = decode_header(buffer, length)
        if not valid:
            s[C.datagram] = length
            return STOPS.protocol, False, 0.0
        if kind == ERROR:
            s[C.datagram] = length
            return STOPS.refused, False, 0.0
        if kind != REPLY or got != seq & SEQ_MASK or token != handles[H.token]:
            continue
        if n == 0:  # the awaited reply, but without its measurement
            s[C.datagram] = length
            return STOPS.protocol, False, 0.0
        return STOPS.completed, True, ffi.bits_to_float(_get(buffer, SIZE, VALUE))


@kernel
def read(s, fns, handles, scratch, buffer):
    """y(k): ``(stop, got, y)``; ``seq`` is k, or -1 when no reply came in time."""
    if s[C.fresh] != 0.0:  # y(0), from the RESET reply
        s[C.fresh], s[C.seq] = 0.0, 0.0
        return STOPS.completed, True, s[C.y]
    stop, got, y = _receive(
        s, fns, handles, scratch, buffer, int(s[C.expected]), s[C.reply_timeout]
    )
    if stop != STOPS.completed:
        return stop, False, 0.0
    if not got:
        s[C.missing] += 1.0
        s[C.silent] += 1.0
        s[C.seq] = -1.0
        if s[C.silent] >= s[C.lost_after]:
            return STOPS.plant_lost, False, 0.0
        return STOPS.completed, False, 0.0
    s[C.silent] = 0.0
    s[C.seq] = s[C.expected]
    return STOPS.completed, True, y


@kernel
def write(s, fns, handles, out, u: float) -> int:
    """Send u(k) in STEP number k + 1; a stop code."""
    s[C.expected] += 1.0
    return _send(s, fns, handles, out, STEP, int(s[C.expected]), u)


@kernel
def hold(s, fns, handles, out, n: int) -> int:
    """HOLDs over ``n`` skipped cycles, each at most ``max_hold`` long; a stop code."""
    bound = int(s[C.max_hold]) if s[C.max_hold] > 0 else n
    while n > 0:
        take = min(n, bound)
        s[C.expected] += take
        stop = _send(s, fns, handles, out, HOLD, int(s[C.expected]), float(take))
        if stop != STOPS.completed:
            return stop
        n -= take
    return STOPS.completed
