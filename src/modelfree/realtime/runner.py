"""The fixed-rate loop runner: read y, compute u, limit it, write it, log, at 10 kHz.

Timing: the deadline of cycle k is ``t0 + k / rate`` (absolute, so errors never
accumulate); the clock sleeps and then spins up to it. Time zero ``t0`` is the
end of cycle 0, when the first output is applied: cycle 0 runs at once and its
first calls into the controller and the backend (often slower than a 10 kHz
period) set no deadline. Per cycle the runner
records the wake-up lateness, the compute time (wake-up to the end of the
write) and whether the cycle ended after the next deadline (a miss);
``max_consecutive_misses`` misses in a row abort the run.

Skipped cycles: after a miss, the cycles whose deadlines have already passed
are skipped; so is a cycle whose measurement did not arrive within the
backend's reply budget (``read`` returned ``None``). In a skipped cycle nothing
is written and a DAC keeps its last output, so the runner calls the backend's
``hold(n)``, which lets an emulated plant step n times with the input held (the
rule of :mod:`modelfree.realtime.emulator`) and is a no-op on hardware: plant
time, reference time and the wall-clock cycle count stay equal. Every
skipped cycle gets a log row flagged ``skipped`` carrying the held input, so the
log has one row per cycle and replaying the plant with its ``u`` column
reproduces its measurements (layout in :mod:`modelfree.realtime.log`).

Safety: a controller output that is NaN or infinite is never written: the run stops
with status "controller fault" (so does an exception from the controller). The
output is clamped to ``output_limits`` and, if ``slew_rate`` is set, limited to
``slew_rate / rate`` per cycle (:mod:`modelfree.realtime.limiter`). Every exit goes
through one shutdown path, :class:`~modelfree.realtime.shutdown.Shutdown`: the last
cycle, a signal (SIGINT, SIGTERM and SIGHUP become a stop request the loop checks
every cycle), an exception in the controller or backend, a lost plant, a non-finite
measurement or output, an overrun abort. It sends ``safe_output``, closes the
backend, writes the rows already run, and sets the log's status, message, timing
summary and shutdown record. The log is created only once the backend is open, so a
plant that cannot be opened (a busy or absent plant server) leaves no file.

The controller must learn from the input the plant saw: one whose own output
limits are looser than the runner's is refused (``ValueError``: build it with the
runner's limits), and the first time the runner's slew limit or clamp changes an
output it warns (:class:`RuntimeWarning`); the counts go to :attr:`RunResult.limiter`
and the log's ``limiter`` attribute (see :mod:`modelfree.realtime.limiter`).

Telemetry (the live scope's, :mod:`modelfree.scope`): given a
:class:`~modelfree.realtime.telemetry.TelemetryRing`, each executed cycle writes one
row into it after the output is written; the ring drops its oldest row when full, so
the loop never waits for its reader.

Memory is bounded whatever the duration (at most
:data:`~modelfree.realtime.settings.MAX_CYCLES` cycles, and what the ring and the
statistics need is checked against the free memory before anything is allocated): the
rows live in a ring of
``memory_rows`` rows (whole log blocks, 66 bytes a row) that feeds the log and
:attr:`RunResult.columns`, and the timing summary keeps 16 bytes per cycle only
up to :data:`~modelfree.realtime.timing.EXACT_CYCLES` cycles (a fixed
histogram beyond). Garbage collection is disabled inside the loop and every
buffer is allocated before the first cycle; the reference is checked up front and
then sampled one log block at a time (:mod:`modelfree.realtime.reference`).
"""

from __future__ import annotations

import contextlib
import dataclasses
import gc
import math
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from modelfree.realtime.backends import Backend
from modelfree.realtime.engine import choose_engine
from modelfree.realtime.limiter import OutputLimiter, check_controller_limits
from modelfree.realtime.log import COLUMNS, log_format, open_log
from modelfree.realtime.reference import ReferenceWindow
from modelfree.realtime.settings import MAX_CYCLES, RunnerSettings, RunResult
from modelfree.realtime.shutdown import (
    BadMeasurementError,
    ControllerFaultError,
    OverrunError,
    RunInterruptedError,
    Shutdown,
    StopRequest,
)
from modelfree.realtime.timing import (
    EXACT_CYCLES,
    Clock,
    MonotonicClock,
    TimingStats,
    TimingSummary,
    configure_process,
)
from modelfree.response import Engine

if TYPE_CHECKING:
    from modelfree.realtime.telemetry import TelemetryRing

__all__ = ["run_loop"]

ROW_BYTES = sum(np.dtype(dtype).itemsize for dtype, _, _ in COLUMNS.values())
"""Bytes one row takes in the ring (66)."""


def _allocate(rows: int) -> dict[str, np.ndarray]:
    return {name: np.zeros(rows, dtype=dtype) for name, (dtype, _, _) in COLUMNS.items()}


def _ring_rows(cycles: int, settings: RunnerSettings) -> int:
    """Ring length: whole blocks, at least two, no more than the run needs."""
    block = settings.log_block
    blocks = max(2, -(-settings.memory_rows // block))
    return block * min(blocks, max(1, -(-cycles // block)))


def _check_cycles(cycles: Any) -> None:
    if isinstance(cycles, bool) or not isinstance(cycles, int) or not 1 <= cycles <= MAX_CYCLES:
        raise ValueError(
            f"run_loop: cycles={cycles!r} must be an integer in 1..{MAX_CYCLES:.0e} (MAX_CYCLES)"
        )


def _check_memory(ring: int, cycles: int) -> None:
    """Refuse a run whose ring and timing statistics would not fit in the free memory."""
    needed = ring * ROW_BYTES + 16 * min(cycles, EXACT_CYCLES)
    free = _free_memory()
    if free is not None and needed > free:
        raise ValueError(
            f"run_loop: a run of {cycles} cycles needs {needed / 1e6:.0f} MB for its ring of "
            f"{ring} rows and its timing statistics, but only {free / 1e6:.0f} MB are free; "
            "lower RunnerSettings.memory_rows"
        )


def _free_memory() -> int | None:
    """Bytes of memory available to a new allocation (Linux ``MemAvailable``), if known."""
    try:
        with open("/proc/meminfo", encoding="ascii") as meminfo:
            for line in meminfo:
                if line.startswith("MemAvailable:"):
                    return 1024 * int(line.split()[1])
    except OSError:
        return None
    return None


def _metadata(controller: Any, backend: Any, reference: Any, settings: RunnerSettings) -> dict:
    params = getattr(controller, "params", None)
    if dataclasses.is_dataclass(params):
        params = dataclasses.asdict(params)
    return {
        "controller": repr(controller),
        "controller_params": params,
        "backend": repr(backend),
        "reference": repr(reference),
        "rate_hz": settings.rate,
        "dt": settings.period,
        "settings": dataclasses.asdict(settings),
    }


def run_loop(
    controller: Any,
    backend: Backend,
    reference: Callable[[np.ndarray], Any],
    *,
    cycles: int,
    settings: RunnerSettings | None = None,
    clock: Clock | None = None,
    log: str | Path | None = None,
    extra: dict[str, Any] | None = None,
    stop: StopRequest | None = None,
    telemetry: TelemetryRing | None = None,
    engine: str = "auto",
) -> RunResult:
    """Run ``controller`` against ``backend`` for ``cycles`` cycles at a fixed rate.

    Two engines run the same cycle by the same rules (this module's docstring): the
    compiled one (:mod:`modelfree.realtime.engine`: one numba loop in a worker thread,
    Python supervising) and the Python one (this module's loop). They give the same
    log on the same plant replies; :attr:`RunResult.engine` says which ran and why
    (its ``reason``).

    Parameters
    ----------
    controller : object
        Any controller with ``step(y, r)``; ``r`` is y*(k+1), or the window
        ``[y*(k+1), ..., y*(k+N)]`` if it has ``horizon`` N > 1.
    backend : Backend
        The I/O backend (opened and closed here).
    reference : callable
        ``reference(t)`` on an array of times in seconds, e.g. a
        :mod:`modelfree.signals` reference; checked for finite values up front,
        then sampled one log block at a time.
    cycles : int
        Number of cycles (duration times rate), 1 to
        :data:`~modelfree.realtime.settings.MAX_CYCLES`.
    settings : RunnerSettings, optional
        Rate, limits, safety and timing options.
    clock : Clock, optional
        Defaults to the backend's own clock once it is open, if it has one (a
        hardware-timed DAQ), else :class:`~modelfree.realtime.timing.MonotonicClock`.
    log : str or Path, optional
        Log to write, in the format its extension names: ``.h5``/``.hdf5``, ``.csv``
        or ``.parquet`` (see :mod:`modelfree.realtime.log`).
    extra : dict, optional
        JSON-serialisable metadata stored in the log's ``extra`` attribute.
    stop : StopRequest, optional
        Checked every cycle; setting it (from another thread, say) ends the run
        through the shutdown path with status "interrupted". Whichever is used, in
        the main thread SIGINT, SIGTERM and SIGHUP set it while the run lasts.
    telemetry : TelemetryRing, optional
        Every executed cycle pushes one row into it (the layout of
        :data:`~modelfree.realtime.telemetry.FIELDS`) after its output is written,
        e.g. for the live scope; the ring drops its oldest row rather than wait
        (:mod:`modelfree.realtime.telemetry`).
    engine : {"auto", "compiled", "python"}
        "auto" runs the compiled engine wherever the controller (a
        :func:`modelfree.kernels.fast` twin), the backend and the clock allow it
        (:mod:`modelfree.realtime.engine.select`), else the Python one; "compiled"
        refuses a loop it cannot run.

    Returns
    -------
    RunResult
        Status "completed", or "interrupted" / "aborted" / "plant lost" /
        "bad measurement" / "controller fault" with a message when the run stopped
        early; :attr:`RunResult.exit_code` is the code ``modelfree run`` exits with.

    Raises
    ------
    ValueError
        Bad ``cycles``, a log whose extension is no format, a run that would not
        fit in memory, a reference that is not finite, a controller whose
        ``output_limits`` are looser than the runner's (see the module docstring),
        or an ``engine`` that is none of the three or cannot run this loop.
    ImportError
        A Parquet log without pyarrow.
    PlantLostError, PlantBusyError, Exception
        From ``backend.open()``: the run never started, nothing was sent, no log
        written.
    Exception
        Any other error (status "error"), re-raised after the shutdown path; the
        :class:`RunResult` is attached as ``error.run_result``.
    """
    settings = settings or RunnerSettings()
    _check_cycles(cycles)
    choice = choose_engine(engine, controller, backend, clock)
    check_controller_limits(controller, settings)
    if log is not None:
        log_format(log, "run_loop: log")
    horizon = int(getattr(controller, "horizon", 1))
    ring = _ring_rows(cycles, settings)
    _check_memory(ring, cycles)
    ref = ReferenceWindow(reference, cycles, horizon, settings.period, settings.log_block)
    metadata = {**_metadata(controller, backend, reference, settings), "extra": extra or {}}
    metadata |= {"engine": str(choice), "engine_reason": choice.reason}
    stop = stop or StopRequest()
    loop = _engine(choice)(
        controller, backend, ref, horizon, settings, _allocate(ring), cycles, stop
    )
    loop.telemetry = telemetry
    with stop.signals():
        try:
            return _tagged(loop.run(clock, log, metadata), choice)
        except BaseException as error:
            if hasattr(error, "run_result"):
                _tagged(error.run_result, choice)
            raise


def _engine(choice: Engine) -> type:
    """The loop class of the chosen engine (the compiled one imports this module)."""
    if choice == "python":
        return _Loop
    from modelfree.realtime.engine.supervisor import CompiledLoop

    return CompiledLoop


def _tagged(result: RunResult, choice: Engine) -> RunResult:
    result.engine = choice
    return result


def _backend_clock(backend: Any) -> Clock | None:
    provider = getattr(backend, "clock", None)
    return provider() if callable(provider) else None


class _Loop:
    """One run of the Python cycle engine: the state its cycles and the shutdown share.

    ``rows`` counts the complete rows (one per cycle, so it is also the next
    cycle index); row k lives at ``k % ring`` of :attr:`buffers`. ``logged``
    rows have been handed to the writer and ``folded`` rows added to the timing
    statistics, both a whole block at a time. It is the
    :class:`~modelfree.realtime.shutdown.RunState` its :class:`Shutdown` reads.
    """

    def __init__(self, controller, backend, ref, horizon, settings, buffers, cycles, stop) -> None:
        self.controller, self.backend, self.ref, self.horizon = controller, backend, ref, horizon
        self.settings, self.buffers, self.cycles, self.stop = settings, buffers, cycles, stop
        self.ring = len(buffers["k"])
        self.stats = TimingStats(cycles)
        self.limit = OutputLimiter(settings)
        self.shutdown = Shutdown(backend, settings.safe_output, settings.period)
        self.writer: Any = None
        self.clock: Clock | None = None
        self.rows = self.logged = self.folded = 0
        self.skipped = self.unanswered = self.missed = self.longest = 0
        self.telemetry: TelemetryRing | None = None

    def run(self, clock: Clock | None, log: str | Path | None, metadata: dict) -> RunResult:
        """Open, run the cycles, and end through the shutdown path whatever happens."""
        try:
            self._open()
        except RunInterruptedError as stop:  # a signal came before the plant was opened
            return self.shutdown.finish(stop, self)
        cause: BaseException | None = None
        gc_was_enabled = gc.isenabled()
        try:
            if log is not None:
                self.writer = self.shutdown.writer = open_log(
                    log, metadata, self.settings.log_block
                )
            self.clock = clock or _backend_clock(self.backend) or MonotonicClock()
            if self.settings.gc_off:
                gc.disable()
            self._cycles()
        except BaseException as error:
            cause = error
        try:
            return self.shutdown.finish(cause, self)
        finally:
            if gc_was_enabled:
                gc.enable()

    def _open(self) -> None:
        """Open the backend; if it fails, nothing ran: close it and raise (no log, no result)."""
        self._check_stop()
        self._configure()
        try:
            self.backend.open()
        except BaseException:
            with contextlib.suppress(Exception):  # the open's own error is the one to raise
                self.backend.close()
            raise
        self.shutdown.opened = True

    def _configure(self) -> None:
        """Give the process the CPU and real-time priority asked for."""
        configure_process(self.settings.cpu, self.settings.priority)

    def _check_stop(self) -> None:
        if self.stop.flag[0]:
            raise RunInterruptedError(int(self.stop.flag[0]))

    def _cycles(self) -> None:
        b = self.buffers
        k_buf, t_buf, r_buf, y_buf, u_buf = b["k"], b["t"], b["r"], b["y"], b["u"]
        late_buf, comp_buf, miss_buf, seq_buf = b["lateness"], b["compute"], b["missed"], b["seq"]
        skip_buf = b["skipped"]
        backend, controller, clock, limit = self.backend, self.controller, self.clock, self.limit
        period, horizon, cycles, ring = self.settings.period, self.horizon, self.cycles, self.ring
        max_misses, block, writer = (
            self.settings.max_consecutive_misses,
            self.settings.log_block,
            self.writer,
        )
        flag, step = self.stop.flag, controller.step
        telemetry = self.telemetry is not None
        if telemetry:  # imported here: compiling push costs the runs without telemetry nothing
            from modelfree.realtime.telemetry import phi_reader, push

            data, head, phi = self.telemetry.data, self.telemetry.head, phi_reader(controller)
        ref, base = self.ref.at(0, horizon + 1)
        t0 = clock.now()
        k = consecutive = 0
        while k < cycles:
            if flag[0]:
                raise RunInterruptedError(int(flag[0]))
            deadline = t0 + k * period
            clock.sleep_until(deadline)
            wake = clock.now()
            y = backend.read()
            if y is None:  # no measurement within the reply budget: skip k, hold the input
                self.unanswered += 1
                first, end = k, clock.now()
                late = end > deadline + period
            else:
                if not math.isfinite(y):
                    raise BadMeasurementError.of(y)
                if k + horizon + 1 > base + len(ref):
                    ref, base = self.ref.at(k, horizon + 1)
                j = k - base
                target = ref[j + 1] if horizon == 1 else ref[j + 1 : j + 1 + horizon]
                try:
                    u = step(y, target)
                except Exception as error:
                    raise ControllerFaultError.raised(controller, error) from error
                u = limit(u)
                backend.write(u)
                end = clock.now()
                missed = end > deadline + period
                if k == 0:  # time zero is the first output (the first calls are slow)
                    t0, missed = end, False
                i = k % ring
                k_buf[i], t_buf[i], r_buf[i], y_buf[i], u_buf[i] = k, k * period, ref[j], y, u
                late_buf[i], comp_buf[i], miss_buf[i] = wake - deadline, end - wake, missed
                seq_buf[i], skip_buf[i] = backend.seq, 0
                self.rows = first = k + 1
                consecutive = consecutive + 1 if missed else 0
                if missed:
                    self._count_miss(consecutive, max_misses, k, end - wake)
                if telemetry:  # after the write, like the log's work; it never waits
                    row = k, k * period, ref[j], y, u, wake - deadline, phi()
                    push(data, head, *row, self.skipped, self.missed)
                late = missed
            if writer is not None and writer.busy:
                writer.work()
            if self.rows - self.logged >= block:
                self._block_done()
            k = int((end - t0) / period) + 1 if late else k + 1
            if min(k, cycles) > first:
                self._skip(first, min(k, cycles) - first)

    def _count_miss(self, consecutive: int, max_misses: int, k: int, compute: float) -> None:
        self.missed += 1
        self.longest = max(self.longest, consecutive)
        if consecutive >= max_misses:
            raise OverrunError.after(consecutive, self.settings.rate, k, compute)

    def _skip(self, first: int, n: int) -> None:
        """Hold the input over cycles ``first .. first + n - 1`` and log them as skipped."""
        self.backend.hold(n)
        self.skipped += n
        b, ring, block, stop = self.buffers, self.ring, self.settings.log_block, first + n
        while first < stop:
            i = first % ring
            take = min(stop - first, block - first % block)
            ref, base = self.ref.at(first, take)
            rows = slice(i, i + take)
            b["k"][rows] = np.arange(first, first + take)
            b["t"][rows] = b["k"][rows] * self.settings.period
            b["r"][rows] = ref[first - base : first - base + take]
            b["u"][rows] = self.limit.last
            b["y"][rows] = b["lateness"][rows] = b["compute"][rows] = np.nan
            b["missed"][rows], b["seq"][rows], b["skipped"][rows] = 0, -1, 1
            first += take
            self.rows = first
            if self.rows - self.logged >= block:
                self._block_done()

    def _block_done(self, running: bool = True) -> None:
        """Fold the block just completed into the statistics and hand it to the writer
        (waiting for it, while the cycles still run, if the next block would overwrite
        rows not yet written)."""
        start, stop = self.logged, self.logged + self.settings.log_block
        self._fold(start, stop)
        if self.writer is not None:
            self.writer.schedule(self.buffers, start, stop)
            if running and stop - self.writer.rows > self.ring - self.settings.log_block:
                self.writer.drain()
        self.logged = stop

    def _fold(self, start: int, stop: int) -> None:
        """Add the executed rows ``start:stop`` (within one block) to the timing statistics."""
        i = start % self.ring
        rows = slice(i, i + stop - start)
        executed = self.buffers["skipped"][rows] == 0
        self.stats.add(
            self.buffers["lateness"][rows][executed], self.buffers["compute"][rows][executed]
        )
        self.folded = stop

    @property
    def limiter(self) -> dict[str, int]:
        """How often the runner's slew limit and clamp changed the output."""
        return self.limit.counts

    def log_remaining(self) -> None:
        """Hand the writer the rows not yet logged (the last, partial block)."""
        self.writer.append(self.buffers, self.logged, self.rows)
        self.logged = self.rows

    def summary(self) -> TimingSummary:
        """The timing summary of every row run."""
        self._fold(self.folded, self.rows)
        return self.stats.summary(
            skipped=self.skipped,
            unanswered=self.unanswered,
            missed=self.missed,
            longest_miss_run=self.longest,
        )

    def columns(self) -> dict[str, np.ndarray]:
        """The rows still in the ring, oldest first."""
        first = max(0, self.rows - self.ring)
        order = np.arange(first, self.rows) % self.ring
        return {name: values[order] for name, values in self.buffers.items()}
