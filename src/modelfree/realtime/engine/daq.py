"""The NI-DAQmx backend in the compiled cycle: Python sets the tasks up, C calls run them.

:class:`~modelfree.realtime.DAQBackend` checks the device, arms the watchdog, and
creates, configures and starts the AI and AO tasks with the ``nidaqmx`` package, as in
the Python engine (:mod:`modelfree.realtime.backends.daqmx`); it writes the safe output
and closes the tasks in the shutdown. The cycle calls the driver's C functions on the
tasks' raw handles (:mod:`.compiled.daq`), from the library the ``nidaqmx`` package
itself loaded (``nidaqmx._lib.lib_importer.cdll``, ``libnidaqmx.so``), so the handles
belong to that library.

The raw handle of a task: nidaqmx 1.x keeps the ``TaskHandle`` it got from
``DAQmxCreateTask`` (``void *``) in each ``Task``'s (and ``WatchdogTask``'s) ``_handle``
attribute, a :class:`ctypes.c_void_p` that it passes to every C call on the task;
:func:`task_handle` reads its value.

Hardware-timed single point: the cycle's clock is the sample clock, through
``DAQmxWaitForNextSampleClock`` (which the ``nidaqmx`` package does not expose), from
the device time the backend's :class:`~modelfree.realtime.backends.daq.SampleClock`
reached when the AI task started.
"""

from __future__ import annotations

import ctypes
import importlib
from typing import Any

import numpy as np

from modelfree.realtime.backends.daq import DAQBackend, SampleClock
from modelfree.realtime.backends.daqmx import daq_message
from modelfree.realtime.engine.cfuncs import address
from modelfree.realtime.engine.compiled.state import (
    CALL,
    DAQ,
    DAQ_CALLS,
    SAMPLE_CLOCK,
    STOPS,
    C,
    F,
    H,
)
from modelfree.realtime.engine.plant import CyclePlant

__all__ = [
    "DRIVER_FUNCTIONS",
    "DAQTasks",
    "daq_unsupported",
    "driver_functions",
    "task_handle",
]

DRIVER_FUNCTIONS = {
    F.daq_read: DAQ_CALLS[CALL.read],
    F.daq_write: DAQ_CALLS[CALL.write],
    F.daq_wait: DAQ_CALLS[CALL.wait],
    F.daq_watchdog: DAQ_CALLS[CALL.watchdog],
}
"""The driver functions the cycle calls, by their slot in the function table."""
IO_TIMEOUT = 10.0
"""Seconds an on-demand read or write may take (the ``nidaqmx`` package's default)."""
ERROR_INFO = 2048


def driver_library(nidaqmx: Any) -> Any:
    """The NI-DAQmx C library the ``nidaqmx`` package loaded (its ``lib_importer.cdll``)."""
    return importlib.import_module(f"{nidaqmx.__name__}._lib").lib_importer.cdll


def driver_functions(nidaqmx: Any) -> dict[int, int] | str:
    """The addresses of :data:`DRIVER_FUNCTIONS`, or why they cannot be had."""
    try:
        library = driver_library(nidaqmx)
        return {slot: address(getattr(library, name)) for slot, name in DRIVER_FUNCTIONS.items()}
    except Exception as error:  # no driver, no such function, another package layout
        return f"the NI-DAQmx C library is not usable here ({daq_message(error)})"


def daq_unsupported(backend: DAQBackend) -> str:
    """Why this DAQ backend cannot run compiled, or "" if it can."""
    functions = driver_functions(backend.nidaqmx)
    return functions if isinstance(functions, str) else ""


def task_handle(task: Any) -> int:
    """The raw ``TaskHandle`` of an ``nidaqmx`` task (see the module docstring)."""
    handle = task._handle
    value = handle.value if isinstance(handle, ctypes.c_void_p) else handle
    if not value:
        raise ValueError(f"{task!r} has no task handle (closed?)")
    return int(value)


class DAQTasks(CyclePlant):
    """An opened :class:`~modelfree.realtime.DAQBackend` as the compiled cycle's plant."""

    kind = DAQ

    def __init__(self, backend: DAQBackend) -> None:
        self.backend = backend
        functions = driver_functions(backend.nidaqmx)
        if isinstance(functions, str):
            raise RuntimeError(functions)
        self.functions = functions

    def settings(self) -> dict[str, float]:
        """Scaling, AO range, timeouts and the watchdog's reset interval."""
        backend, watchdog = self.backend, self.backend.watchdog
        return {
            "seq": backend.seq,
            "amp_gain": backend.amp_gain,
            "um_per_volt": backend.um_per_volt,
            "um_offset": backend.um_offset,
            "ao_lo": backend.ao_range[0],
            "ao_hi": backend.ao_range[1],
            "io_timeout": IO_TIMEOUT,
            "pet_interval": np.nan if watchdog is None else watchdog.interval,
        }

    def clock(self, clock: Any) -> dict[str, float] | None:
        """The sample clock's fields when the run is paced by it, else ``None``."""
        if not isinstance(clock, SampleClock):
            return None
        return {
            "clock": SAMPLE_CLOCK,
            "ticks": clock.ticks,
            "tick_wall": clock._tick_wall,
            "io_timeout": clock.timeout,
        }

    def handles(self, table: np.ndarray) -> None:
        """The AI, AO and watchdog task handles."""
        backend = self.backend
        table[H.ai] = task_handle(backend._ai_task)
        table[H.ao] = task_handle(backend._ao_task)
        if backend.watchdog is not None:
            table[H.watchdog] = task_handle(backend.watchdog.task)

    def functions_into(self, table: np.ndarray) -> None:
        """Fill the driver's slots of the function table."""
        for slot, where in self.functions.items():
            table[slot] = where

    def sync(self, s: np.ndarray) -> None:
        """Give the backend the cycle's sequence count and clipped writes."""
        self.backend.seq = int(s[C.seq])
        self.backend.clipped += int(s[C.clipped])

    def cause(self, status: int, s: np.ndarray, inbox: np.ndarray) -> BaseException | None:
        """The exception the Python backend raises for a DAQmx error, if this stop is one."""
        if status != STOPS.daq_error:
            return None
        backend, code, call = self.backend, int(s[C.error]), int(s[C.call])
        watchdog = backend.watchdog
        if call == CALL.write and watchdog is not None and watchdog.expired:
            return backend.watchdog_expired()
        message = f"{DAQ_CALLS[call]}: {self._error_info()}"
        return backend.nidaqmx.errors.DaqError(message, code)

    def _error_info(self) -> str:
        """DAQmx's description of the last error (``DAQmxGetExtendedErrorInfo``)."""
        buffer = ctypes.create_string_buffer(ERROR_INFO)
        try:
            driver_library(self.backend.nidaqmx).DAQmxGetExtendedErrorInfo(buffer, ERROR_INFO)
        except Exception as error:  # the driver's own failure is reported, not raised
            return f"no description ({type(error).__name__}: {error})"
        return buffer.value.decode("utf-8", "replace")
