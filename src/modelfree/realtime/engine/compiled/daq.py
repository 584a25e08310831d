"""NI-DAQmx in the compiled cycle: the per-cycle driver calls, on task handles.

The tasks are created, configured, started and stopped in Python
(:class:`~modelfree.realtime.backends.daq.DAQBackend`); the cycle calls only

- ``DAQmxReadAnalogScalarF64`` on the AI task (in hardware-timed single point, after
  ``DAQmxWaitForNextSampleClock``: :mod:`.clock`), the sensor volts then scaled
  ``y = volts * um_per_volt + um_offset``;
- ``DAQmxWriteAnalogScalarF64`` on the AO task with ``u / amp_gain``, clamped to the AO
  range (and counted, as the backend's ``clipped``);
- ``DAQmxControlWatchdogTask(..., DAQmx_Val_ResetTimer)`` on the watchdog task, once a
  quarter of its timeout has passed since the last reset, as
  :class:`~modelfree.realtime.backends.daqmx.Watchdog` does.

A negative status (a DAQmx error) stops the cycle with the code and the call; positive
ones (warnings) are ignored. ``seq`` counts as the backend's: one per read, ``n`` per hold.
"""

from __future__ import annotations

from modelfree.kernels._cache import kernel
from modelfree.realtime.engine.compiled import clock, ffi
from modelfree.realtime.engine.compiled.state import CALL, SAMPLE_CLOCK, STOPS, C, F, H, Z

__all__ = ["hold", "read", "write"]

RESET_TIMER = 0
"""``DAQmx_Val_ResetTimer``, the action of ``DAQmxControlWatchdogTask`` that resets it."""


@kernel
def _failed(s, code: int, call: int) -> int:
    s[C.error], s[C.call] = code, call
    return STOPS.daq_error


@kernel
def read(s, fns, handles, scratch):
    """The sensor, scaled: ``(stop, y)``."""
    s[C.seq] += 1.0
    if s[C.clock] == SAMPLE_CLOCK and s[C.waited] == 0.0:
        stop = clock.next_sample_clock(s, fns, handles, scratch)
        if stop != STOPS.completed:
            return stop, 0.0
    s[C.waited] = 0.0
    code = ffi.daqmx_read_scalar(
        fns[F.daq_read], handles[H.ai], s[C.io_timeout], scratch.ctypes.data + 8 * Z.value, 0
    )
    if code < 0:
        return _failed(s, code, CALL.read), 0.0
    volts = ffi.bits_to_float(scratch[Z.value])
    return STOPS.completed, volts * s[C.um_per_volt] + s[C.um_offset]


@kernel
def write(s, fns, handles, scratch, u: float) -> int:
    """Write ``u / amp_gain`` (clamped to the AO range) and pet the watchdog; a stop code."""
    volts = u / s[C.amp_gain]
    if not s[C.ao_lo] <= volts <= s[C.ao_hi]:
        s[C.clipped] += 1.0
        volts = min(max(volts, s[C.ao_lo]), s[C.ao_hi])
    code = ffi.daqmx_write_scalar(fns[F.daq_write], handles[H.ao], 0, s[C.io_timeout], volts, 0)
    if code < 0:
        return _failed(s, code, CALL.write)
    if handles[H.watchdog] != 0:
        wall = clock.monotonic(fns, scratch)
        if wall - s[C.last_pet] >= s[C.pet_interval]:
            code = ffi.daqmx_control_watchdog(fns[F.daq_watchdog], handles[H.watchdog], RESET_TIMER)
            if code < 0:
                return _failed(s, code, CALL.watchdog)
            s[C.last_pet] = wall
    return STOPS.completed


@kernel
def hold(s, n: int) -> None:
    """Skipped cycles: the AO channel holds its last value by itself; count them."""
    s[C.seq] += n
