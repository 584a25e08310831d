"""The compiled engine's Python half: start the cycle in a worker thread and supervise it.

:class:`CompiledLoop` is the Python engine's run (:class:`~modelfree.realtime.runner._Loop`:
open the backend, create the log, the one shutdown path) with its cycles replaced: it
packs the cycle's arrays, fills the input rings, starts :func:`.compiled.cycle.run` in a
worker thread (which releases the GIL) and, until the cycle returns,

- folds each complete block of rows into the timing statistics and hands it to the log
  writer, then tells the cycle which ring slots it may reuse;
- fills the reference (and the sim plant's noise) ahead of the cycle;
- warns, as the Python engine's output stage does, the first time the runner's slew limit
  or clamp changes an output.

The live scope needs no visit: the cycle pushes its telemetry rows into the scope's ring
itself, and the scope reads them from its own process.

Signals set :attr:`StopRequest.flag <modelfree.realtime.StopRequest.flag>` in the main
thread (the worker thread blocks SIGINT, SIGTERM and SIGHUP, so no system call of the
cycle is interrupted by them), which the cycle reads every cycle; a failure of the
supervisor itself (say the disk fills up) sets ``sync[abort]``. Either way the cycle
returns at the top of its next cycle, and the run ends through
:class:`~modelfree.realtime.shutdown.Shutdown` with the exception the Python engine would
have raised. The log never loses a row: if the writer falls a whole ring behind, the
cycle stops before it would overwrite a row not yet written (status "aborted",
:class:`SupervisorBehindError`).

CPU affinity and real-time priority (``RunnerSettings.cpu`` / ``priority``) are given to
the worker thread alone: the supervisor keeps normal priority, since at the cycle's
SCHED_FIFO priority it would never run on the CPU the cycle spins on. At each visit the
supervisor keeps itself off the CPU the cycle is on (where the machine has another): a
visit woken there would preempt the spinning cycle and make it miss its deadline.
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading
import warnings
from typing import Any

import numpy as np

from modelfree.kernels import registry
from modelfree.realtime.backends.daq import DAQBackend
from modelfree.realtime.backends.sim import SimBackend
from modelfree.realtime.backends.udp import UDPBackend
from modelfree.realtime.engine.cfuncs import libc_table
from modelfree.realtime.engine.compiled import ffi
from modelfree.realtime.engine.compiled import udp as codec
from modelfree.realtime.engine.compiled.cycle import run as cycle
from modelfree.realtime.engine.compiled.state import (
    LAYOUT,
    MONOTONIC,
    STOPS,
    SYNC,
    VIRTUAL,
    C,
    F,
    H,
    Z,
)
from modelfree.realtime.engine.daq import DAQTasks
from modelfree.realtime.engine.plant import CyclePlant
from modelfree.realtime.engine.sim import SimPlant
from modelfree.realtime.engine.udp import UDPSession
from modelfree.realtime.limiter import OutputLimiter, changed_message
from modelfree.realtime.log import COLUMNS
from modelfree.realtime.runner import _Loop
from modelfree.realtime.shutdown import (
    HANDLED,
    BadMeasurementError,
    ControllerFaultError,
    OverrunError,
    RunInterruptedError,
)
from modelfree.realtime.telemetry import WIDTH
from modelfree.realtime.timing import FakeClock, MonotonicClock, configure_process

__all__ = ["SERVICE_PERIOD", "CompiledLoop", "SupervisorBehindError", "cycle_plant"]

SERVICE_PERIOD = 0.25
"""Longest time between the supervisor's visits to the rings, seconds (shorter for a ring
of less than 2 s: an eighth of it). Each visit takes CPU time from whatever shares the
supervisor's CPU, a plant server say: on two CPUs each visit delays the server's
replies, which shows in a log as a burst of skipped cycles per visit, so it comes
rarely. The log on disk lags the loop by at most this long."""


def _cpu_of(thread: int) -> int | None:
    """The CPU a thread of this process last ran on (Linux), or None if unknown."""
    try:
        with open(f"/proc/self/task/{thread}/stat", encoding="ascii") as stat:
            fields = stat.read().rpartition(")")[2].split()
    except OSError:
        return None
    return int(fields[36]) if len(fields) > 36 else None  # field 39, "processor"


class SupervisorBehindError(OverrunError):
    """The log writer (or the reference supply) fell a whole ring behind the cycle."""


def cycle_plant(backend: Any) -> CyclePlant:
    """The adapter of an opened backend (see :mod:`.plant`)."""
    if isinstance(backend, SimBackend):
        return SimPlant(backend)
    if isinstance(backend, UDPBackend):
        return UDPSession(backend)
    if isinstance(backend, DAQBackend):
        return DAQTasks(backend)
    raise TypeError(f"no compiled cycle for {type(backend).__name__}")


def _compile(compiled: registry.Core, plant_step: Any, c: np.ndarray) -> None:
    """Compile (or load from numba's cache) the cycle with these kernels: a call that runs
    no cycle, on a virtual clock (so no C function is called)."""
    s = np.zeros(LAYOUT.size())
    s[C.clock], s[C.horizon] = VIRTUAL, 1
    ints = np.zeros(max(len(F), len(H), len(SYNC), len(Z)), dtype=np.int64)
    floats, octets = np.zeros(1), np.zeros(1, dtype=np.uint8)
    columns = [np.zeros(1, dtype=dtype) for dtype, _, _ in COLUMNS.values()]
    step, w = compiled.kernel.step, compiled.w
    state = (step, c.copy(), w, plant_step, np.zeros(1), s)
    shared = (ints, ints, ints, np.zeros(1, dtype=np.int64), ints)
    rings = (floats, floats, floats, floats, octets, octets)
    cycle(*state, *shared, *rings, *columns, np.zeros((2, WIDTH)), ints[:1].copy())
    ffi.release(ints, 0, ffi.acquire(ints, 0))  # the supervisor's own counter operations


class CompiledLoop(_Loop):
    """One run of the compiled engine (see the module docstring); the shutdown's RunState.

    Parameters
    ----------
    *args
        As the Python engine's loop: controller (a :func:`modelfree.kernels.fast` twin,
        whose state the cycle steps in place), backend, reference window, horizon,
        settings, the ring of rows, cycles and the stop request. Its ``telemetry`` (a
        :class:`~modelfree.realtime.telemetry.TelemetryRing`, set by ``run_loop``) is fed
        by the cycle itself.
    """

    def __init__(self, *args: Any) -> None:
        super().__init__(*args)
        self.s = np.zeros(LAYOUT.size())  # the cycle's array, once it is built
        self.sync = np.zeros(len(SYNC), dtype=np.int64)
        self.inputs = min(self.ref.total, self.ring + self.horizon + 1)
        self.reference = np.zeros(self.inputs)
        self.noise = np.zeros(self.inputs)
        self.window = np.zeros(self.horizon)  # the reference window of the cycle running
        self.inbox = np.zeros(codec.RECEIVE, dtype=np.uint8)  # the last datagram received
        self.status: int | None = None
        self.failure: BaseException | None = None
        self.plant: CyclePlant | None = None
        self._warned: set[str] = set()
        self._done = threading.Event()
        self._started = threading.Event()
        self._worker: int | None = None  # the worker thread's id, once it runs
        self._cpus: set[int] = set()  # the CPUs this thread may run on
        self._avoided: int | None = None  # the CPU it keeps off
        self._pinned = False  # the worker is pinned to its CPU: it never moves

    def _configure(self) -> None:
        """Nothing for the process: the worker thread takes the CPU and priority."""

    def _open(self) -> None:
        """Compile (or load) the cycle for this controller and plant, then open the backend.

        Compiling can take seconds, longer than a plant server's watchdog waits for a
        session's first request, so it happens before the session opens.
        """
        compiled = registry.core(self.controller)
        plant = registry.plant_kernel(getattr(self.backend, "plant", None))
        sim = isinstance(self.backend, SimBackend)
        _compile(compiled, plant.step if sim else CyclePlant.step, self.controller._c)
        super()._open()

    @property
    def limiter(self) -> dict[str, int]:
        """How often the runner's slew limit and clamp changed the output."""
        return {"clamped": int(self.s[C.clamped]), "slewed": int(self.s[C.slewed])}

    def _cycles(self) -> None:
        """Run the compiled cycle and supervise it; raise why it stopped, if it did early."""
        self.plant = cycle_plant(self.backend)
        arrays = self._arrays()
        self._supply()
        worker = threading.Thread(target=self._work, args=(arrays,), name="modelfree-cycle")
        self._cpus = os.sched_getaffinity(0) if hasattr(os, "sched_setaffinity") else set()
        worker.start()
        try:
            self._started.wait()
            self._keep_off_the_cycle()
            period = min(SERVICE_PERIOD, self.ring * self.settings.period / 8)
            while not self._done.wait(period):
                self._service()
            self._take_blocks(running=False)  # the log waits for the safe output
        except BaseException:
            ffi.release(self.sync, SYNC.abort, 1)
            self._done.wait()
            with contextlib.suppress(Exception):  # the shutdown then logs one partial block
                self._take_blocks(running=False)
            raise
        finally:
            worker.join()
            if self._avoided is not None:  # give this thread back the CPUs it had
                os.sched_setaffinity(0, self._cpus)
            self._settle()
        cause = self._cause()
        if cause is not None:
            raise cause

    def _work(self, arrays: tuple) -> None:
        """The worker thread: block the stop signals (the main thread takes them and sets
        the flag), take the CPU and priority asked for, run the cycle."""
        try:
            self._worker = threading.get_native_id()
            signal.pthread_sigmask(signal.SIG_BLOCK, HANDLED)
            applied = configure_process(self.settings.cpu, self.settings.priority)
            self._pinned = any(what.startswith("affinity") for what in applied)
            self._started.set()
            self.status = cycle(*arrays)
        except BaseException as error:  # handed to the supervisor, which ends the run
            self.failure = error
        finally:
            self._started.set()
            self._done.set()

    def _arrays(self) -> tuple:
        """Every argument of the cycle, in its order (:data:`.compiled.cycle.CYCLE`)."""
        compiled = registry.core(self.controller)
        kernel, plant = compiled.kernel, self.plant
        self.s = LAYOUT.pack(self._settings(kernel))
        functions, handles = libc_table(), np.zeros(len(H), dtype=np.int64)
        plant.functions_into(functions)
        plant.handles(handles)
        scratch = np.zeros(len(Z), dtype=np.int64)
        wrapped = np.zeros(self.horizon)
        out = np.zeros(codec.SIZE + codec.VALUE, dtype=np.uint8)
        columns = tuple(self.buffers[name] for name in COLUMNS)
        for column in columns:  # fault their pages in now, not one by one in the cycle
            column.fill(0)
        ring = self.telemetry
        data = np.zeros((2, WIDTH)) if ring is None else ring.data
        head = np.zeros(1, dtype=np.int64) if ring is None else ring.head
        state = (self.controller._c, compiled.w, plant.step, plant.q, self.s)
        shared = (functions, handles, self.sync, self.stop.flag, scratch)
        rings = (self.reference, self.noise, self.window, wrapped, out, self.inbox)
        return (kernel.step, *state, *shared, *rings, *columns, data, head)

    def _settings(self, kernel: registry.ControllerKernel) -> dict[str, float]:
        settings, clock = self.settings, self.clock
        stage = OutputLimiter(settings)
        phi_at, n_phi = kernel.phi_span(self.controller._c)
        values = {
            "backend": self.plant.kind,
            "clock": MONOTONIC,
            "period": settings.period,
            "cycles": self.cycles,
            "horizon": self.horizon,
            "max_misses": settings.max_consecutive_misses,
            "lo": stage.lo,
            "hi": stage.hi,
            "slew": stage.step,
            "spin": clock.spin if isinstance(clock, MonotonicClock) else 0.0,
            "ring": self.ring,
            "inputs": self.inputs,
            "phi_at": phi_at if n_phi else -1,
            "telemetry": self.telemetry is not None,
            "reply_timeout": 0.0,
            "lost_after": 0,
            "max_hold": 0,
            "amp_gain": 1.0,
            "um_per_volt": 1.0,
            "um_offset": 0.0,
            "ao_lo": -np.inf,
            "ao_hi": np.inf,
            "io_timeout": 0.0,
            "pet_interval": np.nan,
            "last_u": settings.safe_output,
        }
        values |= self.plant.settings()
        if isinstance(clock, FakeClock):
            values |= {"clock": VIRTUAL, "now": clock.time}
        values |= self.plant.clock(clock) or {}
        return values

    def _supply(self) -> None:
        """Put the reference (and noise) samples the cycle may need next into the input rings."""
        start = int(self.sync[SYNC.supplied])
        stop = min(self.ref.total, ffi.acquire(self.sync, SYNC.rows) + self.inputs)
        j = start
        while j < stop:
            take = min(stop - j, self.ref.size, self.inputs - j % self.inputs)
            values, base = self.ref.at(j, take)
            slot = j % self.inputs
            self.reference[slot : slot + take] = values[j - base : j - base + take]
            j += take
        if self.plant.noise is not None:
            self.plant.noise.fill(self.noise, start, stop)
        ffi.release(self.sync, SYNC.supplied, stop)

    def _service(self) -> None:
        """Log the complete blocks, free their slots, supply inputs, warn of limited outputs."""
        self._keep_off_the_cycle()
        self._take_blocks(running=True)
        if self.writer is not None:
            self.writer.drain()
        ffi.release(self.sync, SYNC.freed, self.logged if self.writer is None else self.writer.rows)
        self._supply()

    def _take_blocks(self, running: bool) -> None:
        """Fold the complete blocks and hand them to the writer; warn of limited outputs.

        Once the cycle has stopped (``running`` false) nothing waits for the writer: the
        shutdown sends the safe output first and writes the log after it.
        """
        self.rows = ffi.acquire(self.sync, SYNC.rows)
        while self.rows - self.logged >= self.settings.log_block:
            self._block_done(running)
        self._warn_limited()

    def _keep_off_the_cycle(self) -> None:
        """Run this thread on the CPUs other than the one the cycle is on, if there are any
        (once for a pinned cycle; an unpinned one may move, so it is looked up each visit)."""
        if self._pinned and self._avoided is not None:
            return
        cpu = None if self._worker is None else _cpu_of(self._worker)
        others = self._cpus - {cpu}
        if cpu is None or cpu == self._avoided or not others:
            return
        with contextlib.suppress(OSError):  # not allowed: visit from anywhere
            os.sched_setaffinity(0, others)
            self._avoided = cpu

    def _warn_limited(self) -> None:
        """The first slewed and the first clamped output, as the Python output stage warns."""
        s = self.s
        for how, count, wanted, applied in (
            ("slewed", C.slewed, C.slew_wanted, C.slew_applied),
            ("clamped", C.clamped, C.clamp_wanted, C.clamp_applied),
        ):
            first = (float(s[wanted]), float(s[applied]))
            if how in self._warned or not s[count] or first[0] == first[1]:
                continue  # equal: the cycle has counted it but not yet stored the values
            self._warned.add(how)
            warnings.warn(changed_message(how, *first), RuntimeWarning, stacklevel=2)

    def _settle(self) -> None:
        """After the cycle: its counts into the run's, its state into the backend."""
        s = self.s
        self.rows = int(self.sync[SYNC.rows])
        self.skipped, self.unanswered = int(s[C.skipped]), int(s[C.unanswered])
        self.missed, self.longest = int(s[C.missed]), int(s[C.longest])
        if isinstance(self.clock, FakeClock):
            self.clock.time = float(s[C.now])
        self.plant.sync(s)

    def _controller_fault(self) -> ControllerFaultError:
        """The error of the step whose output was not finite, as the Python engine has it.

        The kernel left its array as it was, so the twin's own ``step`` on the same
        measurement and reference meets the same overflow and raises the controller
        class's error (its step number included), which the Python engine reports.
        """
        controller = self.controller
        try:
            u = controller.step(float(self.s[C.measured]), self.window.copy())
        except Exception as error:
            return ControllerFaultError.raised(controller, error)
        return ControllerFaultError.not_finite(u)

    def _cause(self) -> BaseException | None:
        """The exception the Python engine would have raised for this stop (None: completed)."""
        if self.failure is not None:
            return self.failure
        s, status, stops = self.s, self.status, STOPS
        if status == stops.completed:
            return None
        if status == stops.requested:
            return RunInterruptedError(int(s[C.signal]))
        if status == stops.overrun:
            return OverrunError.after(
                int(s[C.consecutive]), self.settings.rate, int(s[C.at]), float(s[C.value])
            )
        if status == stops.bad_measurement:
            return BadMeasurementError.of(float(s[C.value]))
        if status == stops.bad_output:
            return self._controller_fault()
        if status == stops.log_behind:
            return SupervisorBehindError(
                f"the log writer fell {self.ring} rows behind the loop (its whole ring, "
                f"{self.ring * self.settings.period:.3g} s): stopped before overwriting a row "
                "not yet logged"
            )
        if status == stops.inputs_behind:
            return SupervisorBehindError(
                f"the reference supply fell {self.inputs} samples behind the loop (its whole "
                "ring): stopped before reading a sample not yet supplied"
            )
        cause = self.plant.cause(status, s, self.inbox)
        return cause or RuntimeError(f"the compiled cycle stopped with code {status}")
