"""Which engine runs a real-time loop, and why.

``engine="auto"`` (the default of :func:`~modelfree.realtime.run_loop` and
``modelfree run``) runs the compiled cycle whenever the controller, the backend and the
clock allow it, and says why not otherwise; ``"compiled"`` insists (a ``ValueError``
naming what is missing); ``"python"`` runs the Python loop. The compiled cycle needs

- a controller that is a compiled twin (:func:`modelfree.kernels.fast`; ``modelfree run``
  builds one unless ``--no-compiled``): the cycle steps its kernel array in place;
- an in-process plant with a compiled kernel, a plant server (UDP), or an NI-DAQmx
  device whose driver library exports the per-cycle functions;
- the default clock, a :class:`~modelfree.realtime.MonotonicClock` or a
  :class:`~modelfree.realtime.FakeClock` (for deterministic tests: the cycle keeps its
  virtual time by the same rule and writes it back, without recording the sleeps);
- Linux's C library (the clock and sockets are called from compiled code).

Every reference runs compiled: the supervisor samples it in Python ahead of the cycle.
"""

from __future__ import annotations

from typing import Any

from modelfree.kernels import registry
from modelfree.kernels.fast import FastController
from modelfree.realtime.backends.daq import DAQBackend
from modelfree.realtime.backends.sim import SimBackend
from modelfree.realtime.backends.udp import UDPBackend
from modelfree.realtime.engine.cfuncs import unavailable
from modelfree.realtime.engine.daq import daq_unsupported
from modelfree.realtime.timing import FakeClock, MonotonicClock
from modelfree.response import ENGINES, Engine

__all__ = ["ENGINES", "choose_engine", "compiled_unsupported"]


def _backend_unsupported(controller: Any, backend: Any) -> str:
    if isinstance(backend, SimBackend):
        if registry.plant_kernel(backend.plant) is None:
            return registry.engine(controller, backend.plant).reason
        return ""
    if isinstance(backend, UDPBackend):
        return ""
    if isinstance(backend, DAQBackend):
        return daq_unsupported(backend)
    return f"the backend {type(backend).__name__} has no compiled cycle"


def compiled_unsupported(controller: Any, backend: Any, clock: Any = None) -> str:
    """Why the compiled cycle cannot run this loop, or "" if it can."""
    if not isinstance(controller, FastController):
        return (
            f"the controller {type(controller).__name__} is a Python object, not a compiled "
            "twin (modelfree.kernels.fast)"
        )
    if clock is not None and type(clock) not in (MonotonicClock, FakeClock):
        return f"the clock {type(clock).__name__} is neither a MonotonicClock nor a FakeClock"
    return unavailable() or _backend_unsupported(controller, backend)


def choose_engine(engine: str, controller: Any, backend: Any, clock: Any = None) -> Engine:
    """The engine for ``engine`` (one of :data:`ENGINES`) with this controller and backend:
    ``"compiled"`` or ``"python"``, with why in its ``reason``.

    Raises
    ------
    ValueError
        For an ``engine`` not in :data:`ENGINES`, or ``"compiled"`` when the compiled
        cycle cannot run this loop (the message says why).
    """
    if engine not in ENGINES:
        raise ValueError(f"run_loop: engine={engine!r} must be one of {', '.join(ENGINES)}")
    if engine == "python":
        return Engine("python", "engine 'python' asked for")
    problem = compiled_unsupported(controller, backend, clock)
    if engine == "compiled" and problem:
        raise ValueError(f"run_loop: engine='compiled' cannot run this loop: {problem}")
    if problem:
        return Engine("python", problem)
    asked = "asked for" if engine == "compiled" else "auto"
    return Engine("compiled", f"{asked}: the whole cycle runs in one numba loop")
