"""The cycle's clock: ``CLOCK_MONOTONIC``, a virtual time, or the DAQ's sample clock.

The rules are those of the Python engine's clocks (:mod:`modelfree.realtime.timing`,
:class:`~modelfree.realtime.backends.daq.SampleClock`), in seconds as floats:

- monotonic: ``now`` is ``clock_gettime(CLOCK_MONOTONIC)`` (the clock of
  :func:`time.perf_counter`); ``sleep_until`` sleeps with ``clock_nanosleep`` (absolute)
  until ``spin`` seconds before the deadline, then spins on the clock;
- virtual (a :class:`~modelfree.realtime.FakeClock`): ``sleep_until`` jumps to the
  deadline, never backwards, and nothing else moves the time;
- sample clock (hardware-timed single point): ``sleep_until`` calls
  ``DAQmxWaitForNextSampleClock`` until the device time ``ticks * period`` is within
  half a period of the deadline; each wait counts the clocks since the previous one from
  the wall time (:func:`~modelfree.realtime.backends.daq.clocks_passed`), at least 2 when the driver
  says the wait was late. ``now`` is the device time plus the wall time since the last
  wait returned. A cycle whose ``sleep_until`` had no clock to wait for (it woke late)
  waits for the next one before it reads (:func:`next_sample_clock`), so every sample
  read is the sample of a clock counted.
"""

from __future__ import annotations

import math

from numba.extending import register_jitable

from modelfree.kernels._cache import kernel
from modelfree.realtime.backends.daq import clocks_passed
from modelfree.realtime.engine.compiled import ffi
from modelfree.realtime.engine.compiled.state import (
    CALL,
    MONOTONIC,
    SAMPLE_CLOCK,
    STOPS,
    VIRTUAL,
    C,
    F,
    H,
    Z,
)

__all__ = ["monotonic", "next_sample_clock", "now", "pause", "sleep_until"]

register_jitable(clocks_passed)

CLOCK_MONOTONIC = 1
TIMER_ABSTIME = 1


@kernel
def monotonic(fns, scratch) -> float:
    """``clock_gettime(CLOCK_MONOTONIC)`` in seconds."""
    ffi.clock_gettime(fns[F.clock_gettime], CLOCK_MONOTONIC, scratch.ctypes.data)
    return scratch[Z.sec] + 1e-9 * scratch[Z.nsec]


@kernel
def now(s, fns, scratch) -> float:
    """The cycle's time in seconds, by its clock."""
    kind = s[C.clock]
    if kind == VIRTUAL:
        return s[C.now]
    if kind == SAMPLE_CLOCK:
        return s[C.ticks] * s[C.period] + (monotonic(fns, scratch) - s[C.tick_wall])
    return monotonic(fns, scratch)


@kernel
def _sleep(fns, scratch, until: float) -> None:
    """``clock_nanosleep`` to the absolute monotonic time ``until`` (an interrupted sleep
    returns early; the caller spins the rest)."""
    whole = math.floor(until)
    scratch[Z.wake_sec] = int(whole)
    scratch[Z.wake_nsec] = int((until - whole) * 1e9)
    address = scratch.ctypes.data + 8 * Z.wake_sec
    ffi.clock_nanosleep(fns[F.clock_nanosleep], CLOCK_MONOTONIC, TIMER_ABSTIME, address, 0)


@kernel
def pause(fns, scratch, seconds: float) -> None:
    """Sleep about ``seconds`` of real time, whatever the cycle's clock."""
    _sleep(fns, scratch, monotonic(fns, scratch) + seconds)


@kernel
def next_sample_clock(s, fns, handles, scratch) -> int:
    """Wait for the AI task's next sample clock and count the clocks passed; a stop code."""
    scratch[Z.late] = 0
    code = ffi.daqmx_wait_for_next_sample_clock(
        fns[F.daq_wait], handles[H.ai], s[C.io_timeout], scratch.ctypes.data + 8 * Z.late
    )
    if code < 0:
        s[C.error], s[C.call] = code, CALL.wait
        return STOPS.daq_error
    returned = monotonic(fns, scratch)
    passed = clocks_passed(returned - s[C.tick_wall], s[C.period])
    if scratch[Z.late] & 0xFFFFFFFF:  # DAQmx says a clock passed before this wait began
        passed = max(passed, 2)
    s[C.ticks] += passed
    s[C.tick_wall] = returned
    s[C.waited] = 1.0
    return STOPS.completed


@kernel
def sleep_until(s, fns, handles, scratch, deadline: float) -> int:
    """Return at (or as soon as possible after) ``deadline``; a stop code (DAQmx errors)."""
    kind = s[C.clock]
    if kind == VIRTUAL:
        s[C.now] = max(s[C.now], deadline)
        return STOPS.completed
    if kind == SAMPLE_CLOCK:
        period = s[C.period]
        while s[C.ticks] * period < deadline - 0.5 * period:
            stop = next_sample_clock(s, fns, handles, scratch)
            if stop != STOPS.completed:
                return stop
        return STOPS.completed
    if kind == MONOTONIC and deadline - monotonic(fns, scratch) > s[C.spin]:
        _sleep(fns, scratch, deadline - s[C.spin])
    while monotonic(fns, scratch) < deadline:
        pass
    return STOPS.completed
