"""Real-time loop runner and its I/O backends.

- :func:`run_loop` runs any controller against a :class:`Backend` at a fixed rate
  (default 10 kHz) with absolute deadlines, overrun accounting and one shutdown path
  (:class:`Shutdown`: safe output, log complete, status, exit code) for every way
  out, signals included (:class:`StopRequest`). Two engines run the cycle by the same
  rules: the compiled one (:mod:`modelfree.realtime.engine`, one numba loop in a worker
  thread, the default wherever it can run) and the Python one.
- Backends: :class:`SimBackend` (in-process plant), :class:`UDPBackend` (a
  :class:`PlantServer` in another process, ``modelfree serve-plant``, one client
  session at a time, with a watchdog) and :class:`DAQBackend` (NI-DAQmx,
  ``pip install 'modelfree[daq]'``).
- :class:`EmulatedPlant`: the one plant emulator behind both ``SimBackend`` and
  ``PlantServer`` (seq is the cycle index; a skipped cycle is a HOLD).
- Logs: HDF5, CSV or Parquet by extension, see :mod:`modelfree.realtime.log`;
  :func:`read_log` opens any of them as a DataFrame indexed by ``t``.
"""

from modelfree.realtime.backends import Backend, PlantBusyError, PlantLostError
from modelfree.realtime.backends.daq import DAQBackend
from modelfree.realtime.backends.sim import SimBackend
from modelfree.realtime.backends.udp import UDPBackend
from modelfree.realtime.emulator import EmulatedPlant
from modelfree.realtime.log import open_log, read_log
from modelfree.realtime.runner import run_loop
from modelfree.realtime.server import PlantServer
from modelfree.realtime.settings import MAX_CYCLES, RunnerSettings, RunResult
from modelfree.realtime.shutdown import (
    BadMeasurementError,
    ControllerFaultError,
    OverrunError,
    Shutdown,
    StopRequest,
    exit_code,
)
from modelfree.realtime.timing import (
    Clock,
    FakeClock,
    MonotonicClock,
    TimingSummary,
    configure_process,
)

__all__ = [
    "MAX_CYCLES",
    "Backend",
    "BadMeasurementError",
    "Clock",
    "ControllerFaultError",
    "DAQBackend",
    "EmulatedPlant",
    "FakeClock",
    "MonotonicClock",
    "OverrunError",
    "PlantBusyError",
    "PlantLostError",
    "PlantServer",
    "RunResult",
    "RunnerSettings",
    "Shutdown",
    "SimBackend",
    "StopRequest",
    "TimingSummary",
    "UDPBackend",
    "configure_process",
    "exit_code",
    "open_log",
    "read_log",
    "run_loop",
]
