"""The C floors of ``benchmarks/engine.py`` keep the runners' accounting (no timing asserted)."""

import shutil
import socket
import subprocess
from pathlib import Path

import pytest

from modelfree.realtime import protocol
from modelfree.realtime.backends.udp import REPLY_BUDGET

BENCHMARKS = Path(__file__).parents[2] / "benchmarks"
COMPILER = shutil.which("cc") or shutil.which("gcc")
STEP_SIZE = str(protocol.HEADER.size + 8)
BUDGET = repr(REPLY_BUDGET)

pytestmark = pytest.mark.skipif(COMPILER is None, reason="no C compiler (cc or gcc) to build")


def _build(tmp_path: Path, name: str) -> str:
    program = tmp_path / name
    source = BENCHMARKS / f"{name}.c"
    subprocess.run([COMPILER, "-O2", "-o", str(program), str(source)], check=True)
    return str(program)


def _pairs(line: str) -> dict[str, float]:
    return {key: float(value) for key, value in (pair.split("=") for pair in line.split())}


def _free_port() -> int:
    """A loopback UDP port nothing listens on (bound, read, released)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def test_every_deadline_is_run_or_skipped(tmp_path: Path) -> None:
    floor = _build(tmp_path, "floor")
    values = _pairs(subprocess.run([floor, "1000", "0.2"], capture_output=True, text=True).stdout)
    assert values["cycles"] + values["skipped"] == 200
    assert values["skipped"] >= values["missed"] - 1  # a miss skips one at least, but the last


def test_udp_floor_answered_by_its_echo_server(tmp_path: Path) -> None:
    program = _build(tmp_path, "udp_floor")
    server = subprocess.Popen([program, "serve", STEP_SIZE], stdout=subprocess.PIPE, text=True)
    try:
        port = str(int(_pairs(server.stdout.readline())["port"]))
        done = subprocess.run(
            [program, "loop", "200", "0.5", port, STEP_SIZE, BUDGET], capture_output=True, text=True
        )
    finally:
        server.kill()
        server.wait()
    values = _pairs(done.stdout)
    assert values["cycles"] + values["skipped"] == 100
    assert values["unanswered"] <= values["skipped"]
    assert values["cycles"] >= 2  # replies came back (cycle 0 needs none)


def test_udp_floor_without_a_server_skips_every_cycle_after_the_first(tmp_path: Path) -> None:
    program = _build(tmp_path, "udp_floor")
    done = subprocess.run(
        [program, "loop", "1000", "0.1", str(_free_port()), STEP_SIZE, BUDGET],
        capture_output=True,
        text=True,
    )
    values = _pairs(done.stdout)
    assert values["cycles"] == 1 and values["skipped"] == 99
    assert 1 <= values["unanswered"] <= 99  # a wait that ran past a deadline skips more


@pytest.mark.parametrize("size", ["7", "65508"])
def test_udp_floor_refuses_a_datagram_size_it_cannot_send(tmp_path: Path, size: str) -> None:
    program = _build(tmp_path, "udp_floor")
    done = subprocess.run(
        [program, "loop", "1000", "0.1", "9", size], capture_output=True, text=True
    )
    assert done.returncode == 2 and "SIZE: 8 to 65507 bytes" in done.stderr
