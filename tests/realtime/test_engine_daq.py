"""The compiled cycle on NI-DAQmx, against a fake C driver built here with the C compiler.

``fake_nidaqmx.c`` exports the driver functions the cycle calls; the fake ``nidaqmx``
package (``_fake_nidaqmx.py``) creates and starts its tasks there, as the real package
does in ``libnidaqmx.so``. Every C call is recorded, so the tests check which calls the
cycle made, on which task, with which values, and what it did when the driver refused
a call or took too long, and that on the same readings both engines log the same
on-demand run. Skipped, saying so, where no C compiler exists.
"""

from __future__ import annotations

import importlib
import shutil
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from modelfree.config import build_controller, parse_reference
from modelfree.kernels import fast
from modelfree.realtime import (
    DAQBackend,
    FakeClock,
    PlantLostError,
    RunnerSettings,
    read_log,
    run_loop,
)
from modelfree.realtime.engine import choose_engine

from . import _fake_nidaqmx as fake

RATE = 1000.0
SOURCE = Path(__file__).with_name("fake_nidaqmx.c")


@pytest.fixture(scope="module")
def c_driver(tmp_path_factory: pytest.TempPathFactory):
    """The fake C driver, compiled with the system's C compiler."""
    compiler = shutil.which("cc") or shutil.which("gcc")
    if compiler is None:
        pytest.skip("no C compiler (cc or gcc) on this machine to build the fake NI-DAQmx driver")
    library = tmp_path_factory.mktemp("driver") / "libfake_nidaqmx.so"
    command = [compiler, "-O2", "-shared", "-fPIC", "-o", str(library), str(SOURCE)]
    subprocess.run(command, check=True, capture_output=True)
    return fake.load_library(str(library))


@pytest.fixture
def driver(c_driver, monkeypatch: pytest.MonkeyPatch):
    """Install the fake package over the C driver, fresh; call with the devices."""
    c_driver.fake_reset()

    def install(*devices: fake.FakeDevice) -> fake.Driver:
        return fake.install(monkeypatch, *devices, library=c_driver)

    return install


def run(backend: DAQBackend, cycles: int, **settings: object):
    """A compiled CFDL run at 1 kHz on the real clock, warnings of the device silenced."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return run_loop(
            fast(build_controller("cfdl")),
            backend,
            parse_reference("sine:5"),
            cycles=cycles,
            settings=RunnerSettings(rate=RATE, output_limits=(0.0, 120.0), **settings),
            engine="compiled",
        )


def calls_of(library, function: str) -> list[tuple]:
    return [call for call in fake.recorded_calls(library) if call[0] == function]


def test_on_demand_cycles_call_the_driver_once_each(driver, c_driver) -> None:
    installed = driver(fake.usb_6218(volts=0.02, volts_per_read=1e-4))
    backend = DAQBackend("Dev1", rate=RATE, um_per_volt=300.0, um_offset=2.0, amp_gain=15.0)
    result = run(backend, 400)
    ai, ao = installed.tasks[-2:]
    executed = result.skipped == 0
    reads, writes = calls_of(c_driver, "read"), calls_of(c_driver, "write")
    assert result.ok and result.engine == "compiled" and not backend.hardware_timed
    assert len(reads) == len(writes) == executed.sum()
    assert [name for name, *_ in fake.recorded_calls(c_driver)] == ["read", "write"] * len(reads)
    assert {task for _, _, task, _, _ in reads} == {ai._handle.value}
    assert {task for _, _, task, _, _ in writes} == {ao._handle.value}
    # the fake's reading, one step per read; y(0), the first, was read by the package
    volts = 0.02 + 1e-4 * np.arange(1, len(reads) + 1)
    np.testing.assert_allclose([value for *_, value, _ in reads], volts, rtol=1e-15)
    np.testing.assert_allclose(result.y[executed], volts * 300.0 + 2.0, rtol=1e-13)
    np.testing.assert_allclose([value for *_, value, _ in writes], result.u[executed] / 15.0)
    assert installed.outputs["Dev1/ao1"][-1] == 0.0  # the safe output, by the shutdown
    assert result.shutdown["sent"] and backend.seq == 400
    # as the Python engine logs the DAQ backend's count: one per read, from 1
    np.testing.assert_array_equal(result.seq[executed], result.k[executed] + 1)


def test_both_engines_log_the_same_on_demand_run(driver, c_driver, tmp_path: Path) -> None:
    """On a virtual clock, given the same readings (an on-demand read of either fake steps
    by ``volts_per_read``), the two engines log the same run and write the same outputs:
    the Python engine through the ``nidaqmx`` package, the compiled one through the C
    driver (and the shutdown's safe output through the package)."""
    logs, outputs = {}, {}
    for engine in ("python", "compiled"):
        c_driver.fake_reset()
        installed = driver(fake.usb_6218(volts=0.02, volts_per_read=1e-4))
        backend = DAQBackend("Dev1", rate=RATE, um_per_volt=300.0, um_offset=2.0, amp_gain=15.0)
        path = tmp_path / f"{engine}.h5"
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            result = run_loop(
                fast(build_controller("cfdl")),
                backend,
                parse_reference("sine:5"),
                cycles=400,
                settings=RunnerSettings(rate=RATE, output_limits=(0.0, 120.0), safe_output=1.5),
                clock=FakeClock(),
                log=path,
                engine=engine,
            )
        assert result.ok and result.engine == engine
        logs[engine] = read_log(path).reset_index()
        through_c = [value for *_, value, _ in calls_of(c_driver, "write")]
        outputs[engine] = through_c + installed.outputs["Dev1/ao1"]
    assert len(logs["python"]) == 400 and (logs["python"]["skipped"] == 0).all()
    assert logs["python"]["y"].nunique() == 400  # every cycle read a new value
    assert logs["compiled"].equals(logs["python"])
    assert outputs["compiled"] == outputs["python"] and outputs["python"][-1] == 0.1


def test_hardware_timed_cycles_are_paced_by_the_sample_clock(driver, c_driver) -> None:
    driver(fake.pcie_6363(volts=0.0, volts_per_tick=1e-3))
    backend = DAQBackend("Dev1", rate=RATE, um_per_volt=1000.0, watchdog=None)
    result = run(backend, 600)
    assert result.ok and backend.hardware_timed
    names = [name for name, *_ in fake.recorded_calls(c_driver)]
    assert names[:6] == ["wait", "read", "write"] * 2
    executed = result.skipped == 0
    assert len(calls_of(c_driver, "read")) == executed.sum()
    # y is the number of the clock read (1 mV a clock, 1000 um/V). A cycle that woke on
    # its clock (lateness under half a period) read the clock after its predecessor's; on
    # a loaded machine the rest woke late, on a clock counted from the time passed
    ticks, k = np.rint(result.y[executed]).astype(int), result.k[executed]
    on_time = (np.diff(k) == 1) & (result.lateness[executed][1:] < 0.5 / RATE)
    assert on_time.mean() > 0.5
    np.testing.assert_array_equal(np.diff(ticks)[on_time], 1)


def test_a_refused_call_stops_the_run_at_the_safe_output(driver, c_driver) -> None:
    installed = driver(fake.usb_6218())
    c_driver.fake_refuse(1, 50, -200279)  # the 51st write
    backend = DAQBackend("Dev1", rate=RATE)
    with pytest.raises(fake.DaqError) as caught:
        run(backend, 400)
    result = caught.value.run_result
    assert caught.value.error_code == -200279 and result.status == "error"
    assert "DAQmxWriteAnalogScalarF64: fake refusal of call 50 (code -200279)" in result.message
    assert (result.skipped == 0).sum() == 50  # the refused cycle is not a row
    assert len(result.k) == result.shutdown["log_rows"]
    assert calls_of(c_driver, "write")[-1][1] == -200279
    assert installed.outputs["Dev1/ao1"][-1] == 0.0 and result.shutdown["sent"]


def test_a_slow_call_misses_its_deadline_and_the_passed_cycles_are_skipped(
    driver, c_driver
) -> None:
    driver(fake.usb_6218())
    c_driver.fake_slow(0, 100, 101, 3.5 / RATE)  # the 101st read takes 3.5 periods
    backend = DAQBackend("Dev1", rate=RATE)
    result = run(backend, 300)
    k = np.flatnonzero(result.skipped == 0)[100]  # the cycle of that read
    assert result.ok and result.missed[k] == 1 and result.compute[k] >= 3.5 / RATE
    assert result.skipped[k + 1 : k + 4].all()  # their deadlines passed: the input held


def test_slow_calls_in_a_row_abort_the_run(driver, c_driver) -> None:
    driver(fake.usb_6218())
    c_driver.fake_slow(1, 20, 40, 1.6 / RATE)
    result = run(DAQBackend("Dev1", rate=RATE), 300, max_consecutive_misses=3)
    assert result.status == "aborted" and "3 consecutive missed deadlines" in result.message


def test_the_cycle_resets_the_watchdog_a_quarter_timeout_apart(driver, c_driver) -> None:
    installed = driver(fake.ao_watchdog())
    backend = DAQBackend("Dev1", rate=RATE, watchdog=0.2, timing="on-demand")
    result = run(backend, 1000)
    (watchdog,) = installed.watchdogs
    resets = calls_of(c_driver, "watchdog")
    times = np.array([time for *_, time in resets])
    assert result.ok and {task for _, _, task, _, _ in resets} == {watchdog._handle.value}
    assert {value for *_, value, _ in resets} == {0.0}  # DAQmx_Val_ResetTimer
    assert len(resets) >= 10 and np.all(np.diff(times) >= 0.05 - 1e-6)


def test_an_expired_watchdog_ends_the_run_as_a_lost_plant(driver, c_driver) -> None:
    installed = driver(fake.ao_watchdog())
    c_driver.fake_slow(1, 60, 61, 0.5)  # one write stalls for longer than the timeout
    result = run(DAQBackend("Dev1", rate=RATE, watchdog=0.2, timing="on-demand"), 400)
    assert isinstance(result.cause, PlantLostError) and result.status == "plant lost"
    assert (result.skipped == 0).sum() == 60
    assert "watchdog expired (no write for 0.2 s): Dev1/ao1 is at the safe output" in result.message
    assert installed.outputs["Dev1/ao1"][0] == 0.0  # the device's expiration state


def test_the_driver_is_found_where_the_nidaqmx_package_keeps_it(monkeypatch) -> None:
    real = pytest.importorskip("nidaqmx")
    assert "_handle" in real.Task.__slots__  # the raw TaskHandle the engine passes to C
    importer = importlib.import_module("nidaqmx._lib").lib_importer
    assert isinstance(type(importer).cdll, property)
    monkeypatch.delitem(sys.modules, "nidaqmx._lib")
    fake.install(monkeypatch, fake.usb_6218())  # a package without its C library
    choice = choose_engine("auto", fast(build_controller("cfdl")), DAQBackend("Dev1"))
    assert choice == "python" and "the NI-DAQmx C library is not usable" in choice.reason
