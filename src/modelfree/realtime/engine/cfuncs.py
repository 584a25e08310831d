"""The C functions the compiled cycle calls, looked up with :mod:`ctypes`.

:func:`libc_table` fills the table of addresses the cycle reads (the indices in
:mod:`modelfree.realtime.engine.compiled.state`): ``clock_gettime`` and
``clock_nanosleep`` on ``CLOCK_MONOTONIC``, ``sendto`` and ``recv`` on the UDP
backend's socket, and ``__errno_location`` for the thread's ``errno``. NI-DAQmx's are
added from the library the ``nidaqmx`` package loaded
(:func:`modelfree.realtime.engine.daq.driver_functions`).
"""

from __future__ import annotations

import ctypes
import sys

import numpy as np

from modelfree.realtime.engine.compiled.state import F

__all__ = ["LIBC_FUNCTIONS", "address", "function_table", "libc_table", "unavailable"]

LIBC_FUNCTIONS = {
    F.clock_gettime: "clock_gettime",
    F.clock_nanosleep: "clock_nanosleep",
    F.sendto: "sendto",
    F.recv: "recv",
    F.errno: "__errno_location",
}
"""The C library's functions the cycle calls, by their slot in the table."""


def address(function: ctypes._CFuncPtr) -> int:
    """The address of a function a :class:`ctypes.CDLL` exports."""
    return int(ctypes.cast(function, ctypes.c_void_p).value)


def unavailable() -> str:
    """Why the C library's clock and sockets cannot be called here, or "" if they can."""
    if not sys.platform.startswith("linux"):
        return f"the compiled cycle calls Linux's C library; this is {sys.platform}"
    libc = ctypes.CDLL(None)
    missing = [name for name in LIBC_FUNCTIONS.values() if not hasattr(libc, name)]
    return f"the C library lacks {', '.join(missing)}" if missing else ""


def function_table() -> np.ndarray:
    """An empty table of C function addresses (one ``int64`` per slot)."""
    return np.zeros(len(F), dtype=np.int64)


def libc_table() -> np.ndarray:
    """The table with the C library's functions filled in."""
    libc = ctypes.CDLL(None)
    table = function_table()
    for slot, name in LIBC_FUNCTIONS.items():
        table[slot] = address(getattr(libc, name))
    return table
