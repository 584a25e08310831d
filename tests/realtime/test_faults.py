"""Every way out of ``modelfree run``, with real processes: a runner against ``serve-plant``.

Each test sends the real signal (or makes the real fault) and checks what the plant server
says it last applied, the log's rows against the cycles the server counted, the log's
status, the one stderr line and the exit code. Each runs both engines, ``--engine compiled``
and ``--engine python``, side by side (a server each), and asks the same of both. The stage
is sampled at 1 kHz here, so the runner sleeps between cycles and a loaded machine keeps
up; a generous watchdog (2 s) keeps a stalled runner's session open except where the
watchdog is what is tested.
"""

from __future__ import annotations

import os
import re
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from modelfree.config import build_plant
from modelfree.realtime import protocol, read_log

from ._plants import replay

RATE = 1000.0
WAIT = 60.0  # seconds: only catches a hang
ENGINES = ("compiled", "python")


def both(scenario: Callable[[str], Any]) -> dict[str, Any]:
    """``scenario(engine)`` for each engine at once (threads waiting on processes)."""
    with ThreadPoolExecutor(len(ENGINES)) as pool:
        futures = {engine: pool.submit(scenario, engine) for engine in ENGINES}
        return {engine: future.result() for engine, future in futures.items()}


class Server:
    """A ``modelfree serve-plant piezo`` process whose stdout lines are collected."""

    def __init__(self, *options: str, dt: float = 1.0 / RATE) -> None:
        command = [sys.executable, "-m", "modelfree.cli", "serve-plant", "piezo", "--port", "0"]
        self.proc = subprocess.Popen(
            [*command, "--plant-param", f"dt={dt!r}", *options],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        self.lines: list[str] = []
        self.closed = False
        self._changed = threading.Condition()
        threading.Thread(target=self._read, daemon=True).start()
        self.port = int(self.wait(r"serving piezo on udp://127\.0\.0\.1:(\d+)").group(1))

    def _read(self) -> None:
        for line in self.proc.stdout:
            with self._changed:
                self.lines.append(line.rstrip("\n"))
                self._changed.notify_all()
        with self._changed:
            self.closed = True
            self._changed.notify_all()

    def wait(self, pattern: str, after: int = 0, timeout: float = WAIT) -> re.Match:
        """The first line from number ``after`` on matching ``pattern`` (waiting for it)."""
        deadline = time.monotonic() + timeout
        with self._changed:
            while True:
                for line in self.lines[after:]:
                    if match := re.search(pattern, line):
                        return match
                if self.closed or time.monotonic() > deadline:
                    raise AssertionError(f"no line matching {pattern!r} in {self.lines}")
                self._changed.wait(0.5)

    def stop(self) -> None:
        self.proc.terminate()
        self.proc.wait(timeout=WAIT)


@pytest.fixture(scope="module")
def servers() -> Iterator[dict[str, Server]]:
    """A plant server per engine for the tests whose sessions end cleanly."""
    served = both(lambda engine: Server("--watchdog-ms", "2000"))
    yield served
    for server in served.values():
        server.stop()


def start_run(
    port: int, engine: str, *options: str, duration: float = 30.0, rate: float = RATE
) -> subprocess.Popen:
    command = [sys.executable, "-m", "modelfree.cli", "run", "--plant", f"udp://127.0.0.1:{port}"]
    return subprocess.Popen(
        [*command, "--engine", engine, "--rate", str(rate), "--duration", str(duration), *options],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def session_of(server: Server, after: int) -> str:
    """The number of the session opened after line ``after``."""
    return server.wait(r"session (\d+) opened by", after).group(1)


def ended(server: Server, session: str) -> re.Match:
    return server.wait(
        rf"session {session} ended by (.+) after (\d+) cycles; plant input (\S+)(; refused .*)?$"
    )


def finish(proc: subprocess.Popen) -> tuple[int, list[str]]:
    _, err = proc.communicate(timeout=WAIT)
    return proc.returncode, err.strip().splitlines()


@pytest.mark.parametrize(
    ("signum", "code"), [(signal.SIGINT, 130), (signal.SIGTERM, 143), (signal.SIGHUP, 129)]
)
def test_a_signal_stops_the_run_safely(servers, signum: int, code: int, tmp_path: Path):
    def scenario(engine: str) -> tuple:
        server, path = servers[engine], tmp_path / f"{engine}.h5"
        mark = len(server.lines)
        proc = start_run(server.port, engine, "--log", str(path))
        session = session_of(server, mark)
        time.sleep(0.5)  # some hundreds of cycles
        proc.send_signal(signum)
        returncode, err = finish(proc)
        return path, returncode, err, ended(server, session).groups()

    for engine, (path, returncode, err, (cause, cycles, last_input, _)) in both(scenario).items():
        assert returncode == code, engine
        assert len(err) == 1 and err[0].startswith(
            f"modelfree run: stopped: interrupted: {signal.Signals(signum).name} received (after "
        )
        assert (cause, float(last_input)) == ("its client (CLOSE)", 0.0)
        frame = read_log(path)
        assert len(frame) == int(cycles) > 100  # every cycle the plant saw is in the log
        assert frame.attrs["status"] == "interrupted" and frame.attrs["engine"] == engine
        record = frame.attrs["shutdown"]
        assert (record["plant_cycles"], record["exit_code"]) == (int(cycles), code)
        assert f"log {path}: {cycles} rows" in err[0]


def test_a_non_finite_controller_output_never_reaches_the_plant(servers, tmp_path: Path):
    def scenario(engine: str) -> tuple:
        server, path = servers[engine], tmp_path / f"{engine}.csv"
        mark = len(server.lines)
        proc = start_run(server.port, engine, "--param", "phi0=1e300", "--log", str(path))
        session = session_of(server, mark)
        returncode, err = finish(proc)
        return path, returncode, err, ended(server, session).groups()

    for path, returncode, err, (cause, cycles, last_input, refused) in both(scenario).values():
        # the runner's own check refuses the NaN (or, once the controller notices its
        # overflow itself, the controller raises): a controller fault, nothing non-finite sent
        assert returncode == 1 and len(err) == 1 and "stopped: controller fault: " in err[0]
        assert (cause, float(last_input), refused) == ("its client (CLOSE)", 0.0, None)
        frame = read_log(path)
        assert frame.attrs["status"] == "controller fault" and len(frame) == int(cycles)


def test_a_second_runner_is_told_busy_and_the_first_is_undisturbed(servers, tmp_path: Path):
    """Also a hostile local client: its RESET, injected STEPs, replays and far HOLD are refused,
    so replaying the seeded stage with the log's inputs reproduces every measurement."""

    def scenario(engine: str) -> tuple:
        server = servers[engine]
        first_log, second_log = tmp_path / f"{engine}-first.h5", tmp_path / f"{engine}-second.h5"
        mark = len(server.lines)
        # 10 s, so the second runner's start (seconds on a loaded machine) falls inside it
        first = start_run(server.port, engine, "--log", str(first_log), duration=10.0)
        session = session_of(server, mark)
        second = start_run(server.port, engine, "--log", str(second_log), duration=1.0)
        second_run = finish(second)
        answers = hostile_client(server.port)
        first_run = finish(first)
        return first_log, second_log, first_run, second_run, answers, ended(server, session)

    for first_log, second_log, first_run, second_run, answers, end in both(scenario).values():
        (first_code, first_err), (second_code, second_err) = first_run, second_run
        _, cycles, last_input, refused = end.groups()
        assert second_code == 3 and len(second_err) == 1
        assert second_err[0].startswith("modelfree run: cannot start: plant server busy: ")
        assert not second_log.exists()
        assert {code for code, _ in answers} == {protocol.BUSY}
        assert (first_code, first_err, float(last_input)) == (0, [], 0.0)
        assert re.fullmatch(r"; refused while open: busy \d+", refused)
        frame = read_log(first_log)
        assert frame.attrs["status"] == "completed" and len(frame) == int(cycles) == 10_000
        executed = frame["skipped"].to_numpy() == 0
        stage = build_plant("piezo", dt=1.0 / RATE)
        expected = replay(stage, frame["u"].to_numpy(), seed=0)
        np.testing.assert_array_equal(frame["y"].to_numpy()[executed], expected[executed])


def hostile_client(port: int) -> list[tuple[int, str]]:
    """A local process trying to take over the plant; the ERROR codes it gets back."""
    requests = [
        protocol.encode(protocol.RESET, 0, []),
        *(protocol.encode(protocol.STEP, seq, [120.0], token=1) for seq in range(1, 50)),
        protocol.encode(protocol.STEP, 5, [120.0], token=1),  # a replay
        protocol.encode(protocol.HOLD, 2**31, [2.0**31]),  # far ahead
        protocol.encode(protocol.CLOSE, 0, [120.0]),
    ]
    answers = []
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as client:
        client.settimeout(5.0)
        for datagram in requests:
            client.sendto(datagram, ("127.0.0.1", port))
            kind, _, _, payload = protocol.decode(client.recv(65536))
            assert kind == protocol.ERROR
            answers.append(protocol.decode_error(payload))
    return answers


def test_a_lost_plant_stops_the_run_with_its_cycles_logged(tmp_path: Path) -> None:
    def scenario(engine: str) -> tuple:
        served, path = Server("--watchdog-ms", "2000"), tmp_path / f"{engine}.h5"
        proc = start_run(served.port, engine, "--log", str(path))
        served.wait(r"session 1 opened by")
        time.sleep(0.5)
        served.proc.kill()
        served.proc.wait(timeout=WAIT)
        return path, *finish(proc)

    for path, returncode, err in both(scenario).values():
        assert returncode == 1 and len(err) == 1
        assert err[0].startswith("modelfree run: stopped: plant lost: plant server at udp://")
        assert "safe output 0 NOT confirmed" in err[0]
        frame = read_log(path)
        assert frame.attrs["status"] == "plant lost" and len(frame) > 100
        np.testing.assert_array_equal(frame["k"].to_numpy(), np.arange(len(frame)))


def test_an_overrun_abort_ends_through_the_same_path(tmp_path: Path) -> None:
    """An MFAPC of horizon 200 takes about 0.6 ms a step: every cycle at 10 kHz overruns."""

    def scenario(engine: str) -> tuple:
        served, path = Server("--watchdog-ms", "2000", dt=1e-4), tmp_path / f"{engine}.h5"
        options = ("--param", "N=200", "--param", "Nu=200", "--max-misses", "3")
        proc = start_run(served.port, engine, *options, "--log", str(path), rate=1e4)
        try:
            returncode, err = finish(proc)
            _, cycles, last_input, _ = ended(served, "1").groups()
        finally:
            served.stop()
        return path, returncode, err, cycles, last_input

    for path, returncode, err, cycles, last_input in both(scenario).values():
        assert returncode == 1 and "stopped: aborted: 3 consecutive missed deadlines" in err[0]
        frame = read_log(path)
        assert frame.attrs["status"] == "aborted" and len(frame) == int(cycles)
        assert float(last_input) == 0.0


def test_the_watchdog_applies_the_safe_output_when_the_runner_is_killed() -> None:
    def scenario(engine: str) -> tuple:
        served = Server("--watchdog-ms", "200", "--safe-output", "1.5")
        try:
            proc = start_run(served.port, engine)
            served.wait(r"session 1 opened by")
            time.sleep(0.5)
            os.kill(proc.pid, signal.SIGKILL)
            killed = time.monotonic()
            proc.wait(timeout=WAIT)
            pattern = r"session 1 ended by the watchdog \(no STEP or HOLD for ([\d.]+) ms\)"
            line = served.wait(pattern)
            noticed = time.monotonic() - killed
            return float(line.group(1)), noticed, ended(served, "1").groups()
        finally:
            served.stop()

    for silence, noticed, (cause, _, last_input, _) in both(scenario).values():
        assert float(last_input) == 1.5 and cause.startswith("the watchdog")
        assert 200.0 < silence < 200.0 + 500.0  # measured by the server; slack for a loaded host
        assert noticed < 5.0  # only catches a server that never fires
