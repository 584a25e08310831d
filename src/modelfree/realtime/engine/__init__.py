"""The compiled cycle engine: the whole real-time cycle in one numba loop, Python supervising.

The Python engine (:mod:`modelfree.realtime.runner`) runs each cycle through the
interpreter. This engine runs the same cycle, rule for rule, as one compiled loop
(:mod:`.compiled.cycle`) in a worker thread that holds no GIL: it waits for the
deadline on ``clock_gettime(CLOCK_MONOTONIC)``, reads the plant, steps the controller's
kernel, refuses a non-finite output, slew-limits and clamps it, writes it and records the
row, calling the C library's clock and sockets and NI-DAQmx's C functions through their
addresses (:mod:`.compiled.ffi`), and pushes the live scope's telemetry rows into its
shared ring itself (:func:`modelfree.realtime.telemetry.push`). Python opens the backend
and the log, starts the loop, drains its ring of rows into the log and turns signals into
the stop flag the loop reads every cycle (:mod:`.supervisor`); every run ends through
the one shutdown path (:class:`~modelfree.realtime.shutdown.Shutdown`).

Backends: the in-process emulated plant (its compiled kernel, holds included), the plant
server over UDP (the same protocol, the same bytes) and NI-DAQmx (on-demand and
hardware-timed single point). Which engine runs, and why, is
:func:`choose_engine`'s answer (:mod:`.select`), an :class:`~modelfree.response.Engine` as
:func:`modelfree.simulate` gives, recorded in the result and the log.
"""

from modelfree.realtime.engine.select import ENGINES, choose_engine, compiled_unsupported

__all__ = ["ENGINES", "choose_engine", "compiled_unsupported"]
