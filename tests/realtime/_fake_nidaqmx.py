"""A fake ``nidaqmx`` package with scripted devices, for the DAQ backend and probe tests.

It mirrors the part of nidaqmx 1.x that :mod:`modelfree.realtime.backends.daqmx` uses:
the same names, signatures, exception classes and constant values
(``test_the_fake_mirrors_the_real_package`` compares them when nidaqmx is installed).
:func:`install` puts it in ``sys.modules`` in place of the real one.

A :class:`FakeDevice` scripts one device as the real driver behaves:

- ``single_point``: the step where the device refuses hardware-timed single point
  ("configure", "verify" or "start"), or "accept". As in DAQmx, ``start`` verifies a task
  that was not verified explicitly, so a "verify" refusal also comes at ``start``.
- ``watchdog``: the step where it refuses a watchdog timer for an analog output
  ("create", "configure", "start"), or "accept".
- ``read_seconds`` / ``write_seconds``: durations each on-demand call busy-waits for
  (cycled), a scripted bus round trip. An on-demand read returns
  ``volts + volts_per_read * reads`` (``reads``: the task's reads before it, through
  this package or the C driver alike), so both engines get the same readings.
- A hardware-timed single-point read returns the sample of the next sample clock of a
  clock started with the task (at once if a clock passed since the last read); its
  value is ``volts + volts_per_tick * tick``, so a test can tell which clock it was.

The :class:`Driver` records every task, every value each output received and every
watchdog reset.

The C driver: :func:`install` with ``library`` (the fake C library of ``fake_nidaqmx.c``,
loaded with :mod:`ctypes`) also gives the package the ``_lib.lib_importer.cdll`` the real
one loads its driver into, and its tasks the raw ``_handle`` the real ones pass to every C
call; each task registers there when it starts (its sample clock from then on, its
readings), so the compiled cycle's per-cycle C calls and this package's Python calls
act on one fake device: the watchdog reset through either is a reset.
"""

from __future__ import annotations

import collections
import ctypes
import enum
import math
import sys
import time
import types
from dataclasses import dataclass, field
from itertools import cycle
from typing import Any

import pytest


class Error(Exception):
    """Base error class of nidaqmx.errors."""


class DaqNotFoundError(Error):
    """The NI-DAQmx driver is not installed (the library cannot be loaded)."""


class DaqNotSupportedError(Error):
    """NI-DAQmx is not supported on this platform."""


class DaqFunctionNotSupportedError(Error):
    """The installed driver lacks a function."""


class DaqError(Error):
    """Error raised by any DAQmx call: message and status code, as nidaqmx.errors.DaqError."""

    def __init__(self, message: str, error_code: int, task_name: str = "") -> None:
        self._error_code = int(error_code)
        if task_name:
            message = f"{message}\n\nTask Name: {task_name}"
        if str(self._error_code) not in message:
            message = f"{message}\n\nStatus Code: {self._error_code}"
        super().__init__(message)

    @property
    def error_code(self) -> int:
        return self._error_code


NOT_FOUND_MESSAGE = (
    "Could not find an installation of NI-DAQmx. Please ensure that NI-DAQmx "
    "is installed on this machine or contact National Instruments for support."
)
HWTSP_REFUSED = (-200077, "Requested value is not a supported value for this property.")
WATCHDOG_NOT_SUPPORTED = (-200662, "Watchdog timer is not supported by this device.")
WATCHDOG_NOT_FOR_AO = (-200170, "Physical channel specified does not exist on this device.")
WRITE_AFTER_EXPIRY = (-200678, "Write failed, because the watchdog timer expired.")


class AcquisitionType(enum.Enum):
    FINITE = 10178
    CONTINUOUS = 10123
    HW_TIMED_SINGLE_POINT = 12522


class SampleTimingType(enum.Enum):
    SAMPLE_CLOCK = 10388
    ON_DEMAND = 10390


class TaskMode(enum.Enum):
    TASK_START = 0
    TASK_STOP = 1
    TASK_VERIFY = 2
    TASK_COMMIT = 3
    TASK_RESERVE = 4
    TASK_UNRESERVE = 5
    TASK_ABORT = 6


class WatchdogAOExpirState(enum.Enum):
    VOLTAGE = 10322
    CURRENT = 10134
    NO_CHANGE = 10160


class Edge(enum.Enum):
    RISING = 10280
    FALLING = 10171


class TerminalConfiguration(enum.Enum):
    DEFAULT = -1


class VoltageUnits(enum.Enum):
    VOLTS = 10348


class BusType(enum.Enum):
    PCI = 12582
    PCIE = 13612
    PXI = 12583
    PXIE = 14706
    USB = 12586
    COMPACT_DAQ = 14637


AOExpirationState = collections.namedtuple(
    "AOExpirationState", ["physical_channel", "expiration_state", "output_type"]
)


class _Unset:
    """The real package's sentinels for arguments left out."""


NUM_SAMPLES_UNSET = _Unset()
AUTO_START_UNSET = _Unset()


def spin(seconds: float) -> None:
    """Busy-wait ``seconds`` (a scripted driver call)."""
    end = time.perf_counter() + seconds
    while time.perf_counter() < end:
        pass


@dataclass
class FakeDevice:
    """One scripted device (see the module docstring)."""

    name: str = "Dev1"
    product_type: str = "USB-6218"
    bus: str = "USB"
    ao: tuple[str, ...] = ("ao0", "ao1")
    ai: tuple[str, ...] = tuple(f"ai{i}" for i in range(16))
    single_point: str = "verify"
    watchdog: str = "create"
    read_seconds: tuple[float, ...] = (0.0,)
    write_seconds: tuple[float, ...] = (0.0,)
    volts: float = 0.05
    volts_per_tick: float = 0.0
    volts_per_read: float = 0.0
    simulated: bool = False
    armed: WatchdogTask | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        self._reads = cycle(self.read_seconds)
        self._writes = cycle(self.write_seconds)

    def read_time(self) -> float:
        return next(self._reads)

    def write_time(self) -> float:
        return next(self._writes)


def usb_6218(name: str = "Dev1", **script: Any) -> FakeDevice:
    """A USB M Series device: no hardware-timed single point (refused at verify), no watchdog."""
    script.setdefault("single_point", "verify")
    script.setdefault("watchdog", "create")
    return FakeDevice(name, "USB-6218", "USB", **script)


def pcie_6363(name: str = "Dev1", **script: Any) -> FakeDevice:
    """A PCIe X Series device: hardware-timed single point; a watchdog for digital lines only."""
    script.setdefault("single_point", "accept")
    script.setdefault("watchdog", "configure")
    script.setdefault("ao", ("ao0", "ao1", "ao2", "ao3"))
    return FakeDevice(name, "PCIe-6363", "PCIE", **script)


def ao_watchdog(name: str = "Dev1", **script: Any) -> FakeDevice:
    """A device whose watchdog timer drives analog outputs, with hardware-timed single point."""
    script.setdefault("single_point", "accept")
    script.setdefault("watchdog", "accept")
    return FakeDevice(name, "AO-watchdog device", "PXIE", **script)


class Driver:
    """The fake driver's state: devices, whether it is installed, and what happened."""

    def __init__(
        self, devices: list[FakeDevice], installed: bool = True, library: Any = None
    ) -> None:
        self.devices = {device.name: device for device in devices}
        self.installed = installed
        self.library = library
        self.handles = 0x1000
        self.tasks: list[Task] = []
        self.watchdogs: list[WatchdogTask] = []
        self.outputs: dict[str, list[float]] = collections.defaultdict(list)

    def check_installed(self) -> None:
        if not self.installed:
            raise DaqNotFoundError(NOT_FOUND_MESSAGE)

    def new_handle(self) -> ctypes.c_void_p:
        """A fresh raw task handle, as DAQmxCreateTask gives one."""
        self.handles += 1
        return ctypes.c_void_p(self.handles)

    def device(self, physical_channel: str) -> FakeDevice:
        name, _, channel = physical_channel.partition("/")
        if name not in self.devices:
            raise DaqError(f"Device identifier is invalid.\nDevice Specified: {name}", -200220)
        device = self.devices[name]
        if channel not in device.ao + device.ai:
            raise DaqError("Physical channel specified does not exist on this device.", -200170)
        return device


DRIVER: Driver = Driver([])


class _Channels:
    def __init__(self, task: Task) -> None:
        self._task = task


class AIChannelCollection(_Channels):
    def add_ai_voltage_chan(
        self,
        physical_channel: str,
        name_to_assign_to_channel: str = "",
        terminal_config: TerminalConfiguration = TerminalConfiguration.DEFAULT,
        min_val: float = -5.0,
        max_val: float = 5.0,
        units: VoltageUnits = VoltageUnits.VOLTS,
        custom_scale_name: str = "",
    ) -> None:
        self._task.add_channel("ai", physical_channel, (min_val, max_val))


class AOChannelCollection(_Channels):
    def add_ao_voltage_chan(
        self,
        physical_channel: str,
        name_to_assign_to_channel: str = "",
        min_val: float = -10.0,
        max_val: float = 10.0,
        units: VoltageUnits = VoltageUnits.VOLTS,
        custom_scale_name: str = "",
    ) -> None:
        self._task.add_channel("ao", physical_channel, (min_val, max_val))


class Timing:
    def __init__(self, task: Task) -> None:
        self._task = task
        self._samp_timing_type = SampleTimingType.ON_DEMAND
        self.sample_mode: AcquisitionType | None = None
        self.rate: float | None = None

    def cfg_samp_clk_timing(
        self,
        rate: float,
        source: str = "",
        active_edge: Edge = Edge.RISING,
        sample_mode: AcquisitionType = AcquisitionType.FINITE,
        samps_per_chan: int = 1000,
    ) -> None:
        self._task.calls.append(("cfg_samp_clk_timing", rate, sample_mode))
        self._task.verified = False
        self._samp_timing_type = SampleTimingType.SAMPLE_CLOCK
        self.sample_mode, self.rate = sample_mode, rate
        self._task.refuse_single_point_at("configure")

    @property
    def samp_timing_type(self) -> SampleTimingType:
        return self._samp_timing_type

    @samp_timing_type.setter
    def samp_timing_type(self, val: SampleTimingType) -> None:
        self._task.calls.append(("samp_timing_type", val))
        self._task.verified = False
        self._samp_timing_type = val
        if val is SampleTimingType.ON_DEMAND:
            self.sample_mode = self.rate = None


class Task:
    """A DAQmx task with one voltage channel; records its calls."""

    def __init__(self, new_task_name: str = "", *, grpc_options: Any = None) -> None:
        DRIVER.check_installed()
        self.name = new_task_name or f"_unnamedTask<{len(DRIVER.tasks)}>"
        self._handle = DRIVER.new_handle()
        self.calls: list[tuple] = []
        self.kind: str | None = None
        self.channel = ""
        self.device: FakeDevice | None = None
        self.running = self.verified = self.closed = False
        self.start_wall = 0.0
        self.last_tick = -1
        self.reads = 0
        self._ai_channels = AIChannelCollection(self)
        self._ao_channels = AOChannelCollection(self)
        self._timing = Timing(self)
        DRIVER.tasks.append(self)

    @property
    def ai_channels(self) -> AIChannelCollection:
        return self._ai_channels

    @property
    def ao_channels(self) -> AOChannelCollection:
        return self._ao_channels

    @property
    def timing(self) -> Timing:
        return self._timing

    def add_channel(self, kind: str, physical_channel: str, limits: tuple[float, float]) -> None:
        self.calls.append((f"add_{kind}_voltage_chan", physical_channel, limits))
        self.device = DRIVER.device(physical_channel)
        self.kind, self.channel = kind, physical_channel

    @property
    def single_point(self) -> bool:
        return self._timing.sample_mode is AcquisitionType.HW_TIMED_SINGLE_POINT

    def refuse_single_point_at(self, step: str) -> None:
        if self.single_point and self.device is not None and self.device.single_point == step:
            code, message = HWTSP_REFUSED
            raise DaqError(f"{message}\nProperty: DAQmx_SampTimingType", code, self.name)

    def control(self, action: TaskMode) -> None:
        self.calls.append(("control", action))
        if action in (TaskMode.TASK_VERIFY, TaskMode.TASK_COMMIT):
            self._verify()

    def _verify(self) -> None:
        if not self.verified:
            self.refuse_single_point_at("verify")
            self.verified = True

    def start(self) -> None:
        self.calls.append(("start",))
        self._verify()
        self.refuse_single_point_at("start")
        self.running = True
        self.start_wall = time.perf_counter()
        self.last_tick = -1
        self.reads = 0
        if DRIVER.library is not None and self.device is not None:
            period = 1.0 / self._timing.rate if self.single_point else 0.0
            device = self.device
            DRIVER.library.fake_task(
                self._handle.value,
                period,
                device.volts,
                device.volts_per_tick,
                device.volts_per_read,
            )

    def stop(self) -> None:
        self.calls.append(("stop",))
        self.running = False

    def close(self) -> None:
        self.calls.append(("close",))
        self.running, self.closed = False, True

    def __enter__(self) -> Task:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def read(
        self, number_of_samples_per_channel: Any = NUM_SAMPLES_UNSET, timeout: float = 10.0
    ) -> float:
        assert self.kind == "ai" and self.running and self.device is not None
        self.calls.append(("read",))
        if not self.single_point:
            spin(self.device.read_time())
            if DRIVER.library is not None:  # one device: the C driver counts every read
                return DRIVER.library.fake_package_read(self._handle.value)
            self.reads += 1
            return self.device.volts + self.device.volts_per_read * (self.reads - 1)
        period = 1.0 / self._timing.rate
        tick = math.floor((time.perf_counter() - self.start_wall) / period)
        if tick <= self.last_tick:
            tick = self.last_tick + 1
            spin(self.start_wall + tick * period - time.perf_counter())
        self.last_tick = tick
        return self.device.volts + self.device.volts_per_tick * tick

    def write(self, data: float, auto_start: Any = AUTO_START_UNSET, timeout: float = 10.0) -> int:
        assert self.kind == "ao" and self.running and self.device is not None
        self.calls.append(("write", data))
        armed = self.device.armed
        if armed is not None and armed.expired:
            code, message = WRITE_AFTER_EXPIRY
            raise DaqError(message, code, self.name)
        spin(self.device.write_time())
        DRIVER.outputs[self.channel].append(float(data))
        return 1

    def writes(self) -> list[float]:
        return [call[1] for call in self.calls if call[0] == "write"]


class WatchdogTask:
    """A watchdog timer task: expires ``timeout`` seconds after its last reset while running."""

    def __init__(
        self, device_name: str, task_name: str = "", timeout: float = 10, grpc_options: Any = None
    ) -> None:
        DRIVER.check_installed()
        if device_name not in DRIVER.devices:
            raise DaqError("Device identifier is invalid.", -200220)
        self.device = DRIVER.devices[device_name]
        self._handle = DRIVER.new_handle()
        self.timeout = timeout
        self.states: list[AOExpirationState] = []
        self.resets: list[float] = []
        self.running = self.closed = self._expired = False
        self._last = 0.0
        self._refuse("create")
        DRIVER.watchdogs.append(self)

    def _refuse(self, step: str) -> None:
        if self.device.watchdog == step:
            code, message = WATCHDOG_NOT_SUPPORTED if step == "create" else WATCHDOG_NOT_FOR_AO
            raise DaqError(message, code)

    def cfg_watchdog_ao_expir_states(self, expiration_states: list[AOExpirationState]) -> list:
        for state in expiration_states:
            assert isinstance(state.output_type, WatchdogAOExpirState)
            DRIVER.device(state.physical_channel)
        self._refuse("configure")
        self.states = list(expiration_states)
        return []

    def start(self) -> None:
        self._refuse("start")
        self.running, self._last = True, time.perf_counter()
        self.device.armed = self
        if DRIVER.library is not None:
            DRIVER.library.fake_watchdog(self._handle.value, self.timeout)

    def reset_timer(self) -> None:
        if self.expired:
            raise DaqError("Watchdog timer expired; it cannot be reset.", -200650)
        self._last = time.perf_counter()
        self.resets.append(self._last)
        if DRIVER.library is not None:
            DRIVER.library.fake_watchdog_reset(self._handle.value)

    @property
    def expired(self) -> bool:
        if self.running and not self._expired and self._timed_out():
            self._expired = True
            for state in self.states:
                DRIVER.outputs[state.physical_channel].append(state.expiration_state)
        return self._expired

    def _timed_out(self) -> bool:
        if DRIVER.library is not None:  # reset through either path: the C library knows
            return bool(DRIVER.library.fake_watchdog_expired(self._handle.value))
        return time.perf_counter() - self._last > self.timeout

    def stop(self) -> None:
        self.running = False
        if self.device.armed is self:
            self.device.armed = None

    def close(self) -> None:
        self.stop()
        self.closed = True


class _DeviceCollection:
    @property
    def device_names(self) -> list[str]:
        DRIVER.check_installed()
        return list(DRIVER.devices)


class _PhysicalChannels:
    def __init__(self, names: list[str]) -> None:
        self._names = names

    @property
    def channel_names(self) -> list[str]:
        return list(self._names)


class System:
    @staticmethod
    def local() -> System:
        return System()

    @property
    def devices(self) -> _DeviceCollection:
        return _DeviceCollection()


class Device:
    def __init__(self, name: str, *, grpc_options: Any = None) -> None:
        DRIVER.check_installed()
        self._name = name

    @property
    def _device(self) -> FakeDevice:
        if self._name not in DRIVER.devices:
            raise DaqError("Device identifier is invalid.", -200220)
        return DRIVER.devices[self._name]

    @property
    def product_type(self) -> str:
        return self._device.product_type

    @property
    def bus_type(self) -> BusType:
        return BusType[self._device.bus]

    @property
    def is_simulated(self) -> bool:
        return self._device.simulated

    @property
    def ao_physical_chans(self) -> _PhysicalChannels:
        return _PhysicalChannels([f"{self._name}/{c}" for c in self._device.ao])

    @property
    def ai_physical_chans(self) -> _PhysicalChannels:
        return _PhysicalChannels([f"{self._name}/{c}" for c in self._device.ai])


class Call(ctypes.Structure):
    """One call the fake C driver recorded."""

    _fields_ = (
        ("function", ctypes.c_int32),
        ("code", ctypes.c_int32),
        ("task", ctypes.c_int64),
        ("value", ctypes.c_double),
        ("time", ctypes.c_double),
    )


C_FUNCTIONS = ("read", "write", "wait", "watchdog")
"""The C driver's per-cycle functions, by the number its records and scripts use."""


def load_library(path: str) -> ctypes.CDLL:
    """Load the fake C driver built from ``fake_nidaqmx.c`` and declare its script API."""
    library = ctypes.CDLL(path)
    i64, f64, i32, long = ctypes.c_int64, ctypes.c_double, ctypes.c_int32, ctypes.c_long
    declared = {
        "fake_task": (None, [i64, f64, f64, f64, f64]),
        "fake_watchdog": (None, [i64, f64]),
        "fake_watchdog_reset": (None, [i64]),
        "fake_watchdog_expired": (ctypes.c_int, [i64]),
        "fake_refuse": (None, [ctypes.c_int, long, i32]),
        "fake_slow": (None, [ctypes.c_int, long, long, f64]),
        "fake_calls": (long, [ctypes.POINTER(Call), long]),
        "fake_package_read": (f64, [i64]),
        "fake_reset": (None, []),
    }
    for name, (restype, argtypes) in declared.items():
        function = getattr(library, name)
        function.restype, function.argtypes = restype, argtypes
    library.fake_reset()
    return library


def recorded_calls(library: ctypes.CDLL) -> list[tuple[str, int, int, float, float]]:
    """Every call the C driver recorded: (function, status code, task, value, time)."""
    buffer = (Call * 2_000_000)()
    n = library.fake_calls(buffer, len(buffer))
    return [(C_FUNCTIONS[c.function], c.code, c.task, c.value, c.time) for c in buffer[:n]]


def _module(name: str, **attributes: Any) -> types.ModuleType:
    module = types.ModuleType(name)
    for key, value in attributes.items():
        setattr(module, key, value)
    return module


def install(
    monkeypatch: pytest.MonkeyPatch,
    *devices: FakeDevice,
    installed: bool = True,
    library: Any = None,
) -> Driver:
    """Put this fake in ``sys.modules`` as ``nidaqmx`` with these devices; return its driver.

    With ``library`` (the fake C driver), ``nidaqmx._lib.lib_importer.cdll`` is that library.
    """
    global DRIVER
    DRIVER = Driver(list(devices), installed, library)
    constants = _module(
        "nidaqmx.constants",
        AcquisitionType=AcquisitionType,
        SampleTimingType=SampleTimingType,
        TaskMode=TaskMode,
        WatchdogAOExpirState=WatchdogAOExpirState,
        Edge=Edge,
        TerminalConfiguration=TerminalConfiguration,
        VoltageUnits=VoltageUnits,
        BusType=BusType,
    )
    errors = _module(
        "nidaqmx.errors",
        Error=Error,
        DaqError=DaqError,
        DaqNotFoundError=DaqNotFoundError,
        DaqNotSupportedError=DaqNotSupportedError,
        DaqFunctionNotSupportedError=DaqFunctionNotSupportedError,
    )
    system = _module("nidaqmx.system", System=System, Device=Device, WatchdogTask=WatchdogTask)
    fake_types = _module("nidaqmx.types", AOExpirationState=AOExpirationState)
    package = _module(
        "nidaqmx", Task=Task, constants=constants, errors=errors, system=system, types=fake_types
    )
    modules = [package, constants, errors, system, fake_types]
    if library is not None:
        importer = types.SimpleNamespace(cdll=library, windll=library)
        modules.append(_module("nidaqmx._lib", lib_importer=importer))
    for module in modules:
        monkeypatch.setitem(sys.modules, module.__name__, module)
    return DRIVER
