"""NI-DAQmx backend (``pip install 'modelfree[daq]'`` and NI's driver), e.g. Cao & Tan's USB-6218.

Signal chain of Cao & Tan (2025): DAQ analog out -> x``amp_gain`` amplifier -> piezo stage
(0-120 V) -> laser sensor -> DAQ analog in. The runner speaks stage volts and
micrometres; this backend converts:

- out: ``daq_volts = u / amp_gain``, clamped to the AO range (default +-10 V);
- in: ``y_um = sensor_volts * um_per_volt + um_offset``.

Timing. ``timing="hw"``: the AI task runs as hardware-timed single point at the loop
rate and paces the loop (:class:`SampleClock`): each AI read returns the sample of the
next sample clock, so deadlines fall on sample clocks. The AO task stays on-demand, so
u(k) reaches the plant as soon as it is computed, within the period, and y(k+1), sampled
at the next clock, answers it; this is NI's "hardware-timed input, software-timed
output" control scheme. (Updating AO on the AI sample clock as well would delay u(k) to
the very clock edge that samples y(k+1): one more period of dead time. Its lateness
check, DAQmx Wait For Next Sample Clock, is not part of the ``nidaqmx`` Python API.)
``"on-demand"``: both tasks software-timed, paced by the runner's clock; each read and
each write is a driver call and, on USB, a bus round trip. ``"auto"``: hardware timing
where the device accepts it, on-demand with one warning line where it refuses. The
refusal is caught at configuration, at an explicit verify and at start
(:func:`~modelfree.realtime.backends.daqmx.start_single_point`), since DAQmx checks most
timing settings only when the task is verified or started. USB M Series devices such as
the USB-6218 refuse: NI's USB-621x manual says hardware-timed non-buffered operation is
not supported on USB M Series.

Watchdog. With ``watchdog`` seconds, :meth:`DAQBackend.open` first starts a watchdog
timer task whose expiration state is the safe output at the AO channel, and each write
resets its timer (:class:`~modelfree.realtime.backends.daqmx.Watchdog`): if the process
dies or stalls for longer, the device itself sets the safe output. Devices without one
(most: M Series; X Series time out digital lines only) get one warning line at start
saying so. An expired watchdog ends the run as a lost plant.

Before any task is created, the driver, the device and both channels are checked; what
is missing is raised as one
:class:`~modelfree.realtime.backends.daqmx.DAQUnavailableError` line.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable
from typing import Any

from modelfree.realtime.backends import PlantLostError
from modelfree.realtime.backends.daqmx import (
    DaqChannels,
    DAQUnavailableError,
    DeviceInfo,
    Watchdog,
    arm_watchdog,
    check_device,
    close_task,
    create_tasks,
    import_nidaqmx,
    start_on_demand,
    start_single_point,
)

__all__ = ["DAQBackend", "SampleClock"]

TIMINGS = ("auto", "hw", "on-demand")
# KEYENCE LK-H020 on an LK-G5000 controller: +-10 V analog out over the +-3 mm
# measuring range -> 300 um/V. The controller's analog scaling is user-set;
# check it and pass um_per_volt accordingly.
LK_H020_UM_PER_VOLT = 300.0
WATCHDOG_TIMEOUT = 0.1
"""Default watchdog timeout in seconds (a thousand periods at 10 kHz)."""


def clocks_passed(elapsed: float, period: float) -> int:
    """Sample clocks counted for a wait that returned ``elapsed`` seconds after the previous
    one: ``max(1, floor(elapsed / period + 1/4))`` (:class:`SampleClock`; the compiled
    cycle compiles the same function)."""
    return max(1, int(elapsed / period + 0.25))


class SampleClock:
    """Clock paced by a hardware-timed single-point AI task.

    In hardware-timed single point a read returns the sample of the next sample clock
    (at once, if a clock has passed since the last read). :meth:`sleep_until` reads until
    the device time ``ticks * period`` reaches the deadline and keeps the last sample for
    the backend's :meth:`DAQBackend.read` (:meth:`take`; a loop timed by another clock
    gets the next clock's sample there instead). ``now()`` is the device time plus the
    wall time since the last read returned.

    A read that returns after more than one period brings the sample of the latest
    clock; the clocks it passed over are counted from the wall time since the previous
    read returned: ``n = max(1, floor(elapsed / period + 1/4))`` (``late_ticks`` counts the
    passed-over ones). The quarter period absorbs the jitter of when reads return; a read
    returning more than three quarters of a period after a clock it was late for is
    counted one clock short.

    Parameters
    ----------
    task : nidaqmx.Task
        The started AI task.
    period : float
        Sample clock period in seconds.
    timeout : float
        Longest wait for one sample, seconds.
    now : callable
        Wall clock in seconds (:func:`time.perf_counter`; a fake one in tests).
    """

    def __init__(
        self,
        task: Any,
        period: float,
        timeout: float = 1.0,
        now: Callable[[], float] = time.perf_counter,
    ) -> None:
        self.task, self.period, self.timeout, self.wall = task, period, timeout, now
        self.ticks = self.late_ticks = 0
        self.sample = float("nan")
        self._fresh = False
        self._tick_wall = now()

    def first(self) -> float:
        """Read the sample of the first clock (tick 0) and start the device time there."""
        self.sample = float(self.task.read(timeout=self.timeout))
        self._tick_wall = self.wall()
        self._fresh = True
        return self.sample

    def take(self) -> float:
        """The sample :meth:`sleep_until` read, once; without one, read the next clock's."""
        if not self._fresh:
            self._read()
        self._fresh = False
        return self.sample

    def now(self) -> float:
        """Device time in seconds."""
        return self.ticks * self.period + (self.wall() - self._tick_wall)

    def sleep_until(self, deadline: float) -> None:
        """Read samples until the device time reaches ``deadline`` (within half a period)."""
        while self.ticks * self.period < deadline - 0.5 * self.period:
            self._read()
        self._fresh = True

    def _read(self) -> None:
        sample = float(self.task.read(timeout=self.timeout))
        self.count_ticks(self.wall())
        self.sample = sample

    def count_ticks(self, returned: float) -> int:
        """Advance by the clocks since the previous read, which returned at ``returned``."""
        n = clocks_passed(returned - self._tick_wall, self.period)
        self.ticks += n
        self.late_ticks += n - 1
        self._tick_wall = returned
        return n


class DAQBackend:
    """Analog out / analog in on an NI-DAQmx device.

    Parameters
    ----------
    device : str
        Device name, e.g. ``"Dev1"``.
    ao, ai : str
        Channels on the device (Cao & Tan: analog out 1 and analog in 6).
    rate : float
        Loop rate in Hz (the sample clock when hardware timed).
    um_per_volt, um_offset : float
        Sensor scaling: ``y_um = volts * um_per_volt + um_offset``. The default is
        the LK-H020's +-3 mm over +-10 V; set it to your controller's setting.
    amp_gain : float
        Voltage gain of the amplifier between the DAQ and the stage (Cao & Tan: 15).
    ao_range, ai_range : tuple of float
        DAQ voltage ranges; AO writes are clamped to ``ao_range``.
    timing : {"auto", "hw", "on-demand"}
        See the module docstring.
    safe_output : float
        Stage volts the watchdog sets on expiry (the runner's safe output); at the DAQ
        ``safe_output / amp_gain``, which must lie in ``ao_range``.
    watchdog : float or None
        Watchdog timeout in seconds where the device offers one; ``None`` for none.
    """

    def __init__(
        self,
        device: str = "Dev1",
        ao: str = "ao1",
        ai: str = "ai6",
        *,
        rate: float = 10_000.0,
        um_per_volt: float = LK_H020_UM_PER_VOLT,
        um_offset: float = 0.0,
        amp_gain: float = 15.0,
        ao_range: tuple[float, float] = (-10.0, 10.0),
        ai_range: tuple[float, float] = (-10.0, 10.0),
        timing: str = "auto",
        safe_output: float = 0.0,
        watchdog: float | None = WATCHDOG_TIMEOUT,
    ) -> None:
        if timing not in TIMINGS:
            raise ValueError(f"DAQBackend.timing={timing!r} must be one of {', '.join(TIMINGS)}")
        if not 0.0 < rate < float("inf"):
            raise ValueError(f"DAQBackend.rate={rate!r} must be a finite rate > 0 Hz")
        if not amp_gain > 0.0:
            raise ValueError(f"DAQBackend.amp_gain={amp_gain!r} must be > 0")
        if not um_per_volt != 0.0:
            raise ValueError(f"DAQBackend.um_per_volt={um_per_volt!r} must be nonzero")
        if watchdog is not None and not 0.0 < watchdog < float("inf"):
            raise ValueError(f"DAQBackend.watchdog={watchdog!r} must be a finite timeout > 0 s")
        self.channels = DaqChannels(device, ao, ai, tuple(ao_range), tuple(ai_range))
        safe_volts = safe_output / amp_gain
        if not ao_range[0] <= safe_volts <= ao_range[1]:
            raise ValueError(
                f"DAQBackend.safe_output={safe_output!r} is {safe_volts:g} V at the DAQ, "
                f"outside ao_range={tuple(ao_range)!r}"
            )
        self.nidaqmx = import_nidaqmx()
        self.device, self.ao, self.ai = device, ao, ai
        self.rate = float(rate)
        self.um_per_volt, self.um_offset = float(um_per_volt), float(um_offset)
        self.amp_gain = float(amp_gain)
        self.ao_range, self.ai_range = self.channels.ao_range, self.channels.ai_range
        self.timing = timing
        self.safe_volts = safe_volts
        self.watchdog_timeout = watchdog
        self.info: DeviceInfo | None = None
        self.hardware_timed = False
        self.clipped = 0
        self.seq = -1
        self._ai_task: Any = None
        self._ao_task: Any = None
        self._clock: SampleClock | None = None
        self._watchdog: Watchdog | None = None

    def clock(self) -> SampleClock | None:
        """The device's sample clock when hardware timed, else ``None``."""
        return self._clock

    @property
    def watchdog(self) -> Watchdog | None:
        """The armed watchdog timer task, ``None`` if the device offers none (or none asked)."""
        return self._watchdog

    def open(self) -> float:
        """Check the device, arm the watchdog, start the AI and AO tasks; return y(0)."""
        self.info = check_device(self.nidaqmx, self.channels)
        try:
            if self.watchdog_timeout is not None:
                self._arm_watchdog()
            self._ai_task, self._ao_task = create_tasks(self.nidaqmx, self.channels)
            start_on_demand(self.nidaqmx, self._ao_task)
            self._start_input()
            self.seq = 0
            volts = self._clock.first() if self._clock is not None else self._ai_task.read()
            self._check_watchdog_survived_start()
        except BaseException:
            self.close()
            raise
        return self._to_um(volts)

    def _check_watchdog_survived_start(self) -> None:
        """Reset the watchdog for the loop, or refuse if starting the tasks outlasted it."""
        if self._watchdog is None:
            return
        if self._watchdog.expired:
            raise DAQUnavailableError(
                f"{self.info}'s watchdog expired while the I/O tasks started (timeout "
                f"{self.watchdog_timeout:g} s): give it a longer timeout"
            )
        self._watchdog.reset()

    def _arm_watchdog(self) -> None:
        armed = arm_watchdog(self.nidaqmx, self.channels, self.safe_volts, self.watchdog_timeout)
        if isinstance(armed, Watchdog):
            self._watchdog = armed
            return
        warnings.warn(
            f"{self.info} offers no watchdog timer for {self.channels.ao_channel} (refused "
            f"{armed}): if this process dies, the output holds its last value",
            RuntimeWarning,
            stacklevel=3,
        )

    def _start_input(self) -> None:
        if self.timing != "on-demand":
            refusal = start_single_point(self.nidaqmx, self._ai_task, self.rate)
            if refusal is None:
                self.hardware_timed = True
                self._clock = SampleClock(self._ai_task, 1.0 / self.rate)
                return
            if self.timing == "hw":
                raise DAQUnavailableError(
                    f"{self.info} refused hardware-timed single point at {self.rate:g} Hz "
                    f"{refusal}; use timing 'auto' or 'on-demand'"
                )
            warnings.warn(
                f"{self.info} refused hardware-timed single point {refusal}; using on-demand I/O",
                RuntimeWarning,
                stacklevel=3,
            )
        start_on_demand(self.nidaqmx, self._ai_task)

    def read(self) -> float:
        """Read the sensor, micrometres (when hardware timed, the sample of the last clock)."""
        self.seq += 1
        volts = self._clock.take() if self._clock is not None else self._ai_task.read()
        return self._to_um(volts)

    def _to_um(self, volts: float) -> float:
        return float(volts) * self.um_per_volt + self.um_offset

    def hold(self, n: int) -> None:
        """Skipped cycles: a no-op, the AO channel holds its last value by itself; count them."""
        self.seq += n

    def write(self, u: float) -> None:
        """Write stage volts ``u`` (over ``amp_gain``, clamped to the AO range); pet the watchdog.

        Raises
        ------
        PlantLostError
            The watchdog expired (the loop stalled for longer than its timeout), so the
            device holds the safe output and refuses writes.
        """
        volts = u / self.amp_gain
        lo, hi = self.ao_range
        if not lo <= volts <= hi:
            self.clipped += 1
            volts = min(max(volts, lo), hi)
        try:
            self._ao_task.write(volts)
        except self.nidaqmx.errors.DaqError:
            if self._watchdog is not None and self._watchdog.expired:
                raise self.watchdog_expired() from None
            raise

    def watchdog_expired(self) -> PlantLostError:
        """The error of a write the expired watchdog refused (the device holds the safe
        output)."""
        return PlantLostError(
            f"{self.device}'s watchdog expired (no write for {self.watchdog_timeout:g} s): "
            f"{self.channels.ao_channel} is at the safe output"
        )
        if self._watchdog is not None:
            self._watchdog.pet()

    def close(self) -> None:
        """Stop and close both tasks, then disarm the watchdog (each once; errors suppressed)."""
        for task in (self._ai_task, self._ao_task):
            close_task(task)
        if self._watchdog is not None:
            self._watchdog.close()
        self._ai_task = self._ao_task = self._watchdog = None

    def __repr__(self) -> str:
        return (
            f"DAQBackend(device={self.device!r}, ao={self.ao!r}, ai={self.ai!r}, "
            f"rate={self.rate!r}, "
            f"um_per_volt={self.um_per_volt!r}, um_offset={self.um_offset!r}, "
            f"amp_gain={self.amp_gain!r}, timing={self.timing!r}, "
            f"watchdog={self.watchdog_timeout!r})"
        )
