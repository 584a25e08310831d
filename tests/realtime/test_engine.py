"""The compiled engine against the Python one: the same logs, the same ways out.

On a :class:`~modelfree.realtime.FakeClock` both engines run the same cycles with the
same plant replies, so their logs must be identical, the timing columns included (both
zero on a virtual clock). UDP replies from a scripted server are in
``test_engine_udp.py``, the NI-DAQmx path in ``test_engine_daq.py``.
"""

from __future__ import annotations

import os
import threading
import time
import warnings
from pathlib import Path

import numpy as np
import pytest

from modelfree import CFDL, PiezoStage
from modelfree.config import build_controller, build_plant, parse_reference
from modelfree.kernels import fast, registry
from modelfree.realtime import (
    FakeClock,
    MonotonicClock,
    RunnerSettings,
    SimBackend,
    StopRequest,
    read_log,
    run_loop,
)
from modelfree.realtime.engine import choose_engine
from modelfree.realtime.engine.cfuncs import libc_table
from modelfree.realtime.engine.compiled import clock
from modelfree.realtime.engine.compiled.cycle import limit
from modelfree.realtime.engine.compiled.state import LAYOUT, C, Z
from modelfree.realtime.engine.sim import NOISE_CHUNK, NoiseSupply
from modelfree.realtime.limiter import OutputLimiter
from modelfree.realtime.log import _hdf5
from modelfree.realtime.telemetry import COLUMN, TelemetryRing

from ._plants import Constant, Recorder, replay

RATE = 10_000.0
SINE = parse_reference("sine:80")


def sim_run(engine: str, case: dict, tmp_path: Path) -> tuple:
    """One run on a FakeClock, logged: the result, the log, the clock's time, the backend
    and the warnings."""
    settings = RunnerSettings(rate=RATE, **case.get("settings", {}))
    backend = SimBackend(build_plant(case["plant"], **case.get("plant_params", {})), seed=7)
    twin = fast(build_controller(case["controller"], **case.get("params", {})))
    fake = FakeClock(start=3.0)
    path = tmp_path / f"{engine}.h5"
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = run_loop(
            twin,
            backend,
            SINE,
            cycles=2500,
            settings=settings,
            clock=fake,
            log=path,
            engine=engine,
        )
    return (
        result,
        read_log(path).reset_index(),
        fake.time,
        backend,
        [str(w.message) for w in caught],
    )


def failing_run(
    backend: SimBackend, path: Path, settings: RunnerSettings, cycles: int, match: str
) -> tuple:
    """A compiled CFDL run on a FakeClock, logged to ``path``, that must raise a
    RuntimeError matching ``match``: its result and its log."""
    with pytest.raises(RuntimeError, match=match) as raised:
        run_loop(
            fast(build_controller("cfdl")),
            backend,
            SINE,
            cycles=cycles,
            settings=settings,
            clock=FakeClock(),
            log=path,
        )
    return raised.value.run_result, read_log(path)


CASES = {
    "MFAPC, noisy stage": {"controller": "mfapc", "plant": "piezo"},
    "CFDL, noisy cubic": {
        "controller": "cfdl",
        "plant": "hou-cubic",
        "plant_params": {"noise_std": 0.01},
    },
    "PFDL, slewed": {
        "controller": "pfdl",
        "plant": "piezo",
        "settings": {"slew_rate": 2e4, "output_limits": (0.0, 60.0)},
        "params": {"output_limits": (0.0, 60.0)},
    },
    "PID": {"controller": "pid", "plant": "piezo", "params": {"Kp": 0.1, "Ki": 40.0, "Kd": 0.0}},
    # the virtual clock outruns the supervisor's visits: the cycle waits for them, 2.5 rings
    "CFDL, ring shorter than the run": {
        "controller": "cfdl",
        "plant": "piezo",
        "settings": {"memory_rows": 1000, "log_block": 250},
    },
}


@pytest.mark.parametrize("case", CASES.values(), ids=CASES)
def test_the_engines_log_the_same_run(case: dict, tmp_path: Path) -> None:
    compiled, c_log, c_time, c_backend, c_warned = sim_run("compiled", case, tmp_path)
    python, p_log, p_time, p_backend, p_warned = sim_run("python", case, tmp_path)
    assert (compiled.engine, python.engine) == ("compiled", "python")
    assert compiled.ok and python.ok and len(c_log) == 2500
    for name in c_log.columns:
        np.testing.assert_array_equal(c_log[name], p_log[name])
    for name, column in compiled.columns.items():
        np.testing.assert_array_equal(column, python.columns[name])
    assert compiled.summary == python.summary and compiled.limiter == python.limiter
    assert compiled.shutdown == python.shutdown and c_time == p_time
    assert c_backend.emulator.index == p_backend.emulator.index == 2500
    assert c_backend.emulator.u == p_backend.emulator.u == 0.0  # the safe output, held
    assert c_warned == p_warned
    slewed = "slew_rate" in case.get("settings", {})
    assert len(c_warned) == (1 if slewed else 0)  # the first slewed output
    assert c_log.attrs["engine"] == "compiled" and p_log.attrs["engine"] == "python"


def test_both_engines_feed_the_scope_the_same_rows() -> None:
    rings = {}
    for engine in ("compiled", "python"):
        rings[engine] = TelemetryRing(capacity=4096)
        run_loop(
            fast(build_controller("pfdl")),
            SimBackend(build_plant("piezo"), seed=2),
            SINE,
            cycles=2500,
            clock=FakeClock(),
            telemetry=rings[engine],
            engine=engine,
        )
    assert rings["compiled"].written == rings["python"].written == 2500
    np.testing.assert_array_equal(rings["compiled"].data, rings["python"].data)
    assert np.isfinite(rings["compiled"].data[:2500, COLUMN["phi"]]).all()


def test_a_full_telemetry_ring_drops_its_oldest_rows_and_the_log_keeps_all(tmp_path) -> None:
    ring = TelemetryRing(capacity=64)
    reader = ring.reader()
    result = run_loop(
        fast(build_controller("mfapc")),
        SimBackend(build_plant("piezo"), seed=2),
        SINE,
        cycles=2500,
        clock=FakeClock(),
        telemetry=ring,
        log=tmp_path / "run.h5",
    )
    rows = reader.read()
    frame = read_log(tmp_path / "run.h5").reset_index()
    assert result.engine == "compiled" and ring.written == 2500 and len(frame) == 2500
    assert len(rows) == 63 and reader.dropped == 2500 - 63  # counted, never waited for
    for name in ("k", "t", "r", "y", "u", "lateness"):
        np.testing.assert_array_equal(rows[:, COLUMN[name]], frame[name].to_numpy()[-63:])


def test_the_run_continues_the_twins_state_and_leaves_it_there(tmp_path: Path) -> None:
    """As with the Python engine, the twin is stepped in place: a second run goes on."""
    finals = {}
    for engine in ("compiled", "python"):
        twin = fast(build_controller("cfdl"))
        for _ in range(2):
            backend = SimBackend(build_plant("piezo"), seed=1)
            run_loop(twin, backend, SINE, cycles=300, clock=FakeClock(), engine=engine)
        finals[engine] = (twin.array, twin.phi, twin.k)
    assert finals["compiled"][2] == 600
    np.testing.assert_array_equal(finals["compiled"][0], finals["python"][0])


def test_a_controller_fault_stops_both_engines_alike() -> None:
    results = {}
    for engine in ("compiled", "python"):
        twin = fast(build_controller("mfapc", phi0=1e300))
        backend = SimBackend(build_plant("piezo"), seed=0)
        results[engine] = run_loop(
            twin, backend, SINE, cycles=500, clock=FakeClock(), engine=engine
        )
    compiled, python = results["compiled"], results["python"]
    assert compiled.status == python.status == "controller fault"
    assert compiled.message == python.message
    assert "MFAPC.step: the update at step 0 is not finite" in compiled.message
    assert compiled.shutdown == python.shutdown and compiled.exit_code == 1
    for name, column in compiled.columns.items():
        np.testing.assert_array_equal(column, python.columns[name])


def test_the_supervisor_gives_its_thread_back_the_cpus_it_had() -> None:
    """During the run it keeps off the cycle's CPU; afterwards it has every CPU it had."""
    before = os.sched_getaffinity(0)
    result = run_loop(
        fast(build_controller("cfdl")),
        SimBackend(build_plant("piezo"), seed=0),
        SINE,
        cycles=3000,
        settings=RunnerSettings(rate=RATE, memory_rows=2000, log_block=250),
    )
    assert result.ok and result.engine == "compiled"
    assert os.sched_getaffinity(0) == before


def test_a_stop_request_ends_a_compiled_run_within_a_cycle(tmp_path: Path) -> None:
    stop = StopRequest()
    threading.Timer(0.5, stop.request).start()
    backend = SimBackend(build_plant("piezo"), seed=0)
    result = run_loop(
        fast(build_controller("mfapc")),
        backend,
        SINE,
        cycles=int(60 * RATE),
        settings=RunnerSettings(rate=RATE, output_limits=(0.0, 120.0)),
        log=tmp_path / "stopped.h5",
        stop=stop,
    )
    frame = read_log(tmp_path / "stopped.h5")
    assert result.engine == "compiled" and result.status == "interrupted"
    assert result.message.startswith("stop requested (after ") and result.exit_code == 130
    assert len(frame) == result.shutdown["plant_cycles"] == backend.emulator.index > 1000
    np.testing.assert_array_equal(frame["k"], np.arange(len(frame)))
    assert frame.attrs["status"] == "interrupted"


def test_the_log_ring_wraps_many_times_and_the_log_is_whole(tmp_path: Path) -> None:
    """Real time: 2 s at 10 kHz through a ring of 0.8 s; the log replays on the stage."""
    settings = RunnerSettings(rate=RATE, output_limits=(0.0, 120.0), memory_rows=8000)
    backend = SimBackend(build_plant("piezo"), seed=3)
    result = run_loop(
        fast(build_controller("mfapc")),
        backend,
        SINE,
        cycles=int(2 * RATE),
        settings=settings,
        log=tmp_path / "long.csv",
    )
    frame = read_log(tmp_path / "long.csv").reset_index()
    assert result.ok and result.engine == "compiled" and len(result.k) == 8000
    np.testing.assert_array_equal(frame["k"], np.arange(20_000))
    np.testing.assert_array_equal(result.k, frame["k"].to_numpy()[-8000:])
    executed = frame["skipped"].to_numpy() == 0
    expected = replay(build_plant("piezo"), frame["u"].to_numpy(), seed=3)
    np.testing.assert_allclose(frame["y"].to_numpy()[executed], expected[executed], rtol=1e-12)
    assert result.summary.cycles == executed.sum() and result.summary.skipped == (~executed).sum()


def test_a_log_writer_that_falls_behind_stops_the_run_and_loses_no_row(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    slow_pieces = _hdf5.HDF5LogWriter._pieces

    def slow(self, columns, start, stop):
        time.sleep(0.5)
        yield from slow_pieces(self, columns, start, stop)

    monkeypatch.setattr(_hdf5.HDF5LogWriter, "_pieces", slow)
    settings = RunnerSettings(rate=RATE, log_block=500, memory_rows=1000)
    backend = SimBackend(build_plant("piezo"), seed=0)
    path = tmp_path / "slow.h5"
    result = run_loop(
        fast(build_controller("cfdl")),
        backend,
        SINE,
        cycles=50_000,
        settings=settings,
        clock=MonotonicClock(),
        log=path,
    )
    frame = read_log(path)
    assert result.status == "aborted" and result.exit_code == 1
    assert "the log writer fell 1000 rows behind the loop" in result.message
    assert "stopped before overwriting a row not yet logged" in result.message
    assert len(frame) == result.shutdown["plant_cycles"] == backend.emulator.index
    assert result.shutdown["missing_rows"] == 0 and frame.attrs["status"] == "aborted"
    np.testing.assert_array_equal(frame["k"], np.arange(len(frame)))


def test_a_supervisor_that_fails_ends_the_run_safely_with_every_row_logged(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The supervisor's own failure (here its second visit) stops the cycle, and the one
    shutdown sends the safe output and logs every row the plant saw."""
    from modelfree.realtime.engine.supervisor import CompiledLoop

    visits = []
    service = CompiledLoop._service

    def failing(self) -> None:
        visits.append(1)
        if len(visits) == 2:
            raise RuntimeError("the supervisor failed")
        service(self)

    monkeypatch.setattr(CompiledLoop, "_service", failing)
    backend = SimBackend(build_plant("piezo"), seed=0)
    path = tmp_path / "failed.h5"
    settings = RunnerSettings(rate=RATE, safe_output=1.5, log_block=250, memory_rows=1000)
    result, frame = failing_run(backend, path, settings, 50_000, "the supervisor failed")
    assert result.engine == "compiled" and result.exit_code == 1
    assert "the supervisor failed" in result.message and frame.attrs["status"] == result.status
    assert 1000 <= len(frame) == result.shutdown["plant_cycles"] == backend.emulator.index < 50_000
    np.testing.assert_array_equal(frame["k"], np.arange(len(frame)))
    assert result.shutdown["missing_rows"] == 0 and backend.emulator.u == 1.5
    assert result.summary.cycles + result.summary.skipped == len(frame)


@pytest.mark.parametrize(
    ("engine", "make", "clock", "chosen", "why"),
    [
        ("auto", "twin", None, "compiled", "auto: the whole cycle"),
        ("compiled", "twin", FakeClock(), "compiled", "asked for"),
        ("python", "twin", None, "python", "engine 'python' asked for"),
        ("auto", "class", None, "python", "the controller CFDL is a Python object"),
        ("auto", "twin", "own", "python", "the clock Own is neither"),
        ("auto", "recorder", None, "python", "the backend Recorder has no compiled cycle"),
        ("auto", "own plant", None, "python", "plant Wobbly overrides PiezoStage's step"),
        ("auto", "unseeded", None, "compiled", "auto: the whole cycle"),
    ],
)
def test_the_engine_choice_says_why(engine, make, clock, chosen, why) -> None:
    class Own(MonotonicClock):
        pass

    class Wobbly(PiezoStage):
        def step(self, u: float) -> float:
            return super().step(u) + 0.1

    controller = CFDL(lam=0.3, rho=1.0, eta=0.8, mu=2.0, eps=1e-5, phi0=0.2)
    backend = SimBackend(build_plant("piezo"), seed=None if make == "unseeded" else 0)
    if make == "recorder":
        backend = Recorder()
    if make == "own plant":
        backend = SimBackend(Wobbly(), seed=0)
    choice = choose_engine(
        engine,
        controller if make == "class" else fast(controller),
        backend,
        Own() if clock == "own" else clock,
    )
    assert choice == chosen and why in choice.reason


def test_the_compiled_engine_refuses_what_it_cannot_run() -> None:
    backend = SimBackend(build_plant("piezo"), seed=0)
    controller = build_controller("cfdl")
    with pytest.raises(ValueError, match="engine='compiled' cannot run this loop: the controller"):
        run_loop(controller, backend, SINE, cycles=10, engine="compiled")
    with pytest.raises(ValueError, match="engine='turbo' must be one of auto, compiled, python"):
        run_loop(fast(controller), backend, SINE, cycles=10, engine="turbo")
    assert backend.seq == -1  # never opened


def test_the_compiled_output_stage_is_the_runners() -> None:
    rng = np.random.default_rng(5)
    settings = RunnerSettings(rate=1000.0, output_limits=(-2.0, 3.0), slew_rate=800.0)
    reference = OutputLimiter(settings)
    s = LAYOUT.pack(dict.fromkeys(LAYOUT.index._fields[: C.now], 0.0))
    s[C.lo], s[C.hi], s[C.slew], s[C.last_u] = -2.0, 3.0, 0.8, 0.0
    with pytest.warns(RuntimeWarning):
        for u in rng.normal(0.0, 3.0, 400):
            assert limit(s, u) == reference(u)
    assert (s[C.clamped], s[C.slewed]) == (reference.counts["clamped"], reference.counts["slewed"])
    assert s[C.clamped] > 10 and s[C.slewed] > 10


@pytest.mark.parametrize("name", ["piezo", "hou-cubic"])
def test_the_noise_in_chunks_is_the_plants_noise(name: str) -> None:
    plant, twin = (
        build_plant(name, **({"noise_std": 0.1} if name == "hou-cubic" else {})) for _ in range(2)
    )
    plant.reset(seed=11)
    kernel = registry.plant_kernel(plant)
    supply = NoiseSupply(kernel, plant)
    n = 3 * NOISE_CHUNK + 17
    ring, got, j = np.zeros(5003), np.zeros(n), 0
    for step in (1, 4999, 3, NOISE_CHUNK, 2 * NOISE_CHUNK):  # odd pieces, wrapping the ring
        stop = min(n, j + min(step, len(ring)))
        supply.fill(ring, j, stop)
        got[j:stop] = ring[np.arange(j, stop) % len(ring)]
        j = stop
    while j < n:
        stop = min(n, j + 4000)
        supply.fill(ring, j, stop)
        got[j:stop] = ring[np.arange(j, stop) % len(ring)]
        j = stop
    twin.reset(seed=11)
    assert got[0] == 0.0  # y(0): measured by the reset
    np.testing.assert_array_equal(got[1:], kernel.noise(twin, n - 1))
    assert np.std(got[1:]) > 0.9


def test_the_cycles_clock_is_perf_counters() -> None:
    functions, scratch = libc_table(), np.zeros(len(Z), dtype=np.int64)
    before = time.perf_counter()
    now = clock.monotonic(functions, scratch)
    after = time.perf_counter()
    assert before <= now <= after  # CLOCK_MONOTONIC, read through ctypes' address


def test_a_constant_controller_has_no_compiled_cycle() -> None:
    choice = choose_engine("auto", Constant(), SimBackend(build_plant("piezo"), seed=0))
    assert choice == "python" and "Constant is a Python object" in choice.reason


def test_a_cycle_that_raises_in_its_thread_ends_the_run_through_the_shutdown(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """An exception in the worker thread (here the cycle itself, once compiled) reaches the
    supervisor, which ends the run as the Python engine ends a bug: safe output, the log
    closed with status "error", the exception raised with the run's result."""
    from modelfree.realtime.engine import supervisor

    compiled_cycle, calls = supervisor.cycle, []

    def broken(*arrays):
        calls.append(1)
        if len(calls) > 1:  # the first call only compiles
            raise RuntimeError("the cycle broke")
        return compiled_cycle(*arrays)

    monkeypatch.setattr(supervisor, "cycle", broken)
    backend = SimBackend(build_plant("piezo"), seed=0)
    path = tmp_path / "broken.h5"
    settings = RunnerSettings(rate=RATE, safe_output=2.5)
    result, frame = failing_run(backend, path, settings, 100, "the cycle broke")
    assert result.engine == "compiled" and (result.status, result.exit_code) == ("error", 1)
    assert frame.attrs["status"] == "error" and "the cycle broke" in frame.attrs["message"]
    assert len(frame) == 0 and backend.emulator.u == 2.5


def test_a_cycle_that_fails_to_compile_opens_nothing_and_writes_nothing(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Compiling comes before the plant is opened: its failure raises as it is, with no
    plant touched and no log created (as a plant that cannot be opened)."""
    from modelfree.realtime.engine import supervisor

    def uncompilable(*_):
        raise TypeError("no cycle for these kernels")

    monkeypatch.setattr(supervisor, "_compile", uncompilable)
    backend = SimBackend(build_plant("piezo"), seed=0)
    path = tmp_path / "never.h5"
    with pytest.raises(TypeError, match="no cycle for these kernels"):
        run_loop(
            fast(build_controller("cfdl")),
            backend,
            SINE,
            cycles=100,
            settings=RunnerSettings(rate=RATE),
            clock=FakeClock(),
            log=path,
        )
    assert not path.exists() and backend.seq == -1  # open() sets it to 0
