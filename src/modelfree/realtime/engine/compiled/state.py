"""The arrays the compiled cycle shares with its supervisor, declared once.

- :data:`LAYOUT`: the cycle's ``float64`` array ``s``: its settings (written by the
  supervisor before the start), its state, and why it stopped. Integers (counts,
  cycle numbers) are stored exactly, as every integer below 2**53 is.
- :data:`F`: slots of the ``int64`` table of C function addresses
  (:mod:`modelfree.realtime.engine.cfuncs`).
- :data:`H`: slots of the ``int64`` table of handles: the UDP socket and session token,
  the DAQmx task handles.
- :data:`SYNC`: slots of the ``int64`` counters the cycle and the supervisor publish to
  each other (read and written atomically: :mod:`.ffi`).
- The codes: the backend (:data:`SIM`, :data:`UDP`, :data:`DAQ`), the clock
  (:data:`MONOTONIC`, :data:`VIRTUAL`, :data:`SAMPLE_CLOCK`) and why the cycle stopped
  (:data:`STOPS`).
"""

from __future__ import annotations

from collections import namedtuple

from modelfree._layout import Layout, field

__all__ = [
    "CALL",
    "DAQ",
    "DAQ_CALLS",
    "LAYOUT",
    "MONOTONIC",
    "SAMPLE_CLOCK",
    "SIM",
    "STOPS",
    "SYNC",
    "UDP",
    "VIRTUAL",
    "C",
    "F",
    "H",
    "Z",
]


def _slots(name: str, *names: str) -> tuple[int, ...]:
    return namedtuple(name, names)(*range(len(names)))


SIM, UDP, DAQ = 0, 1, 2
"""Backends: the in-process emulated plant, the plant server over UDP, NI-DAQmx."""
MONOTONIC, VIRTUAL, SAMPLE_CLOCK = 0, 1, 2
"""Clocks: ``CLOCK_MONOTONIC`` (sleep, then spin), a :class:`~modelfree.realtime.FakeClock`'s
virtual time, the DAQ's hardware sample clock."""

F = _slots(
    "Functions",
    "clock_gettime",
    "clock_nanosleep",
    "sendto",
    "recv",
    "errno",
    "daq_read",
    "daq_write",
    "daq_wait",
    "daq_watchdog",
)
H = _slots("Handles", "fd", "token", "ai", "ao", "watchdog")
Z = _slots("Scratch", "sec", "nsec", "wake_sec", "wake_nsec", "late", "value")
"""Slots of the cycle's ``int64`` scratch, whose addresses it passes to C: a timespec
read, a timespec to sleep to, a DAQmx ``bool32`` and ``float64`` answer (its bits)."""
SYNC = _slots("Sync", "rows", "freed", "supplied", "abort")
"""``rows``: rows complete (published by the cycle); ``freed``: rows the supervisor has
logged, whose ring slots the cycle may reuse; ``supplied``: reference (and noise) samples
the supervisor has put in the input ring; ``abort``: set by the supervisor to stop the
cycle (its own failure)."""

STOPS = _slots(
    "Stops",
    "completed",
    "requested",
    "aborted",
    "overrun",
    "bad_measurement",
    "bad_output",
    "log_behind",
    "inputs_behind",
    "plant_lost",
    "refused",
    "protocol",
    "os_error",
    "daq_error",
)
"""Why the cycle returned: the last cycle ran, a stop was requested (``signal`` holds
the flag), the supervisor aborted, too many missed deadlines (``value`` holds the
compute time, ``at`` the cycle), a non-finite measurement or controller output
(``value``), the log or input ring fell behind, the plant server stopped answering or
sent an ERROR or a datagram of another protocol (kept in the datagram buffer, its
length in ``datagram``), a socket error (``error``: errno), a DAQmx error (``error``:
its code, ``call``: which)."""
DAQ_CALLS = (
    "DAQmxReadAnalogScalarF64",
    "DAQmxWriteAnalogScalarF64",
    "DAQmxWaitForNextSampleClock",
    "DAQmxControlWatchdogTask",
)
"""The DAQmx functions the cycle calls, by the number it stores in ``call``."""
CALL = _slots("Calls", "read", "write", "wait", "watchdog")
"""The numbers of :data:`DAQ_CALLS`, by name."""

LAYOUT = Layout(
    "Cycle",
    # settings
    field("backend"),
    field("clock"),
    field("period"),
    field("cycles"),
    field("horizon"),
    field("max_misses"),
    field("lo"),
    field("hi"),
    field("slew"),
    field("spin"),
    field("ring"),
    field("inputs"),
    field("phi_at"),
    field("telemetry"),
    field("reply_timeout"),
    field("lost_after"),
    field("max_hold"),
    field("amp_gain"),
    field("um_per_volt"),
    field("um_offset"),
    field("ao_lo"),
    field("ao_hi"),
    field("io_timeout"),
    field("pet_interval"),
    # clock state (the rest starts at zero)
    field("now", scratch=True),
    field("ticks", scratch=True),
    field("tick_wall", scratch=True),
    field("waited", scratch=True),
    # the cycle's counts
    field("rows", scratch=True),
    field("skipped", scratch=True),
    field("unanswered", scratch=True),
    field("missed", scratch=True),
    field("longest", scratch=True),
    field("consecutive", scratch=True),
    # the output stage
    field("last_u", scratch=True),
    field("clamped", scratch=True),
    field("slewed", scratch=True),
    field("slew_wanted", scratch=True),
    field("slew_applied", scratch=True),
    field("clamp_wanted", scratch=True),
    field("clamp_applied", scratch=True),
    # the backends
    field("seq", scratch=True),
    field("index", scratch=True),
    field("y", scratch=True),
    field("has_input", scratch=True),
    field("expected", scratch=True),
    field("fresh", scratch=True),
    field("silent", scratch=True),
    field("missing", scratch=True),
    field("datagram", scratch=True),
    field("clipped", scratch=True),
    field("last_pet", scratch=True),
    # why it stopped
    field("status", scratch=True),
    field("signal", scratch=True),
    field("value", scratch=True),
    field("measured", scratch=True),
    field("at", scratch=True),
    field("error", scratch=True),
    field("call", scratch=True),
)
"""The cycle's array ``s``: settings, then state (zero unless given), then the stop."""
C = LAYOUT.index
