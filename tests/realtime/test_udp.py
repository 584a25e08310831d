"""Plant server and UDP backend: datagrams, sequence numbers, drops, real-time runs."""

from __future__ import annotations

import socket
import subprocess
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from modelfree import CFDL
from modelfree.realtime import PlantServer, RunnerSettings, UDPBackend, protocol, read_log, run_loop
from modelfree.realtime.backends import PlantLostError

from ._plants import FirstOrder, Ticks, helper, replay, sine

CLIENT = ("127.0.0.1", 40000)


def controller() -> CFDL:
    return CFDL(lam=0.3, rho=1.0, eta=0.8, mu=2.0, eps=1e-5, phi0=0.2, output_limits=(0, 120))


@pytest.fixture
def thread_server() -> Iterator:
    """Start a server in a thread; call with kwargs, get it back; stopped afterwards."""
    servers = []

    def start(**kwargs: object) -> PlantServer:
        server = PlantServer(FirstOrder(), **kwargs)
        threading.Thread(target=server.serve_forever, daemon=True).start()
        servers.append(server)
        return server

    yield start
    for server in servers:
        server.close()


@pytest.fixture
def process_server() -> Iterator[tuple[subprocess.Popen, int]]:
    """A plant server (FirstOrder, dt 0.5 ms) in its own process on an ephemeral port."""
    proc = subprocess.Popen(**helper("_serve", "5e-4"), stdout=subprocess.PIPE, text=True)
    port = int(proc.stdout.readline())
    yield proc, port
    proc.kill()
    proc.wait(timeout=10)


def reply(server: PlantServer, kind: int, seq: int, values, token: int, client=CLIENT) -> tuple:
    """Hand one request to the server directly; its decoded reply (ERROR: code and message)."""
    answer = server.handle(protocol.encode(kind, seq, values, token), client)
    if answer is None:
        return None
    kind, seq, token, payload = protocol.decode(answer)
    if kind == protocol.ERROR:
        return (kind, seq, *protocol.decode_error(payload))
    return kind, seq, token, payload


def open_session(server: PlantServer, seed: float = 4.0, client=CLIENT) -> int:
    kind, seq, token, _ = reply(server, protocol.RESET, 0, [seed], 0, client)
    assert (kind, seq) == (protocol.REPLY, 0) and token != 0
    return token


def test_datagram_layout_is_fixed() -> None:
    datagram = protocol.encode(protocol.STEP, 7, [1.5], token=0x0102030405060708)
    assert datagram[:18] == b"MF\x03\x01\x07\x00\x00\x00\x08\x07\x06\x05\x04\x03\x02\x01\x01\x00"
    assert np.frombuffer(datagram[18:], "<f8").tolist() == [1.5]
    hold = protocol.encode(protocol.HOLD, 9, [3.0], token=1)
    assert hold[2:5] == b"\x03\x05\x09" and hold[16:18] == b"\x01\x00"
    kind, seq, token, values = protocol.decode(protocol.encode(protocol.REPLY, 2**32 + 5, [1.0]))
    assert (kind, seq, token, values.tolist()) == (protocol.REPLY, 5, 0, [1.0])
    error = protocol.encode_error(3, protocol.BUSY, "busy: taken", token=9)
    assert error[3] == protocol.ERROR and error[18] == protocol.BUSY
    kind, seq, token, payload = protocol.decode(error)
    assert (seq, token, protocol.decode_error(payload)) == (3, 9, (protocol.BUSY, "busy: taken"))
    with pytest.raises(ValueError, match="shorter than the header"):
        protocol.decode(b"MF")
    with pytest.raises(ValueError, match="version 2; expected b'MF' v3"):
        protocol.decode(b"MF\x02" + datagram[3:])
    with pytest.raises(ValueError, match="says 1 values"):
        protocol.decode(datagram + b"\x00")


def test_reset_opens_a_session_whose_reply_describes_the_plant() -> None:
    server = PlantServer(FirstOrder(dt=5e-4), watchdog_ms=50.0)
    try:
        _, _, token, values = reply(server, protocol.RESET, 0, [4.0], 0)
        plant = FirstOrder()
        assert values.tolist() == [5e-4, 0.05, 2000.0, plant.reset(seed=4)]
        assert server.session.client == CLIENT and server.session.token == token
        again = reply(server, protocol.RESET, 0, [4.0], 0)  # a retransmitted RESET
        assert again[2] == token and server.sessions == 1
    finally:
        server.close()


def test_steps_follow_the_seeded_plant_and_holds_keep_the_last_input() -> None:
    server = PlantServer(FirstOrder())
    plant = FirstOrder()
    plant.reset(seed=4)
    expected = [plant.step(10.0) for _ in range(5)]
    try:
        token = open_session(server)
        _, _, code, message = reply(server, protocol.HOLD, 2, [2.0], token)
        assert code == protocol.BAD_REQUEST
        assert message.startswith("bad request: hold to cycle 2 before any input")
        steps = [reply(server, protocol.STEP, s, [10.0], token) for s in (1, 2)]
        assert [(k, s, y.tolist()) for k, s, _, y in steps] == [
            (protocol.REPLY, 1, [expected[0]]),
            (protocol.REPLY, 2, [expected[1]]),
        ]
        kind, seq, _, y = reply(server, protocol.HOLD, 5, [3.0], token)
        assert (kind, seq, y.tolist(), server.emulator.index) == (
            protocol.REPLY,
            5,
            [expected[4]],
            5,
        )
        for bad in ([0.0], [1.5], [], [1.0, 2.0], [float("nan")]):
            _, _, code, message = reply(server, protocol.HOLD, 6, bad, token)
            assert code == protocol.BAD_REQUEST and "integer count n in 1.." in message
    finally:
        server.close()


def test_replays_and_jumps_are_refused_counted_and_never_step_the_plant() -> None:
    server = PlantServer(FirstOrder())
    try:
        token = open_session(server)
        for seq in (1, 2, 3):
            reply(server, protocol.STEP, seq, [10.0], token)
        y, index = server.emulator.y, server.emulator.index
        refused = [
            reply(server, protocol.STEP, 3, [99.0], token),  # a repeat
            reply(server, protocol.STEP, 1, [99.0], token),  # a replay
            reply(server, protocol.STEP, 9, [99.0], token),  # a jump
            reply(server, protocol.HOLD, 9, [1.0], token),  # n says 4, seq says 6
            reply(server, protocol.STEP, 2**31 + 3, [99.0], token),  # half the range back
        ]
        assert [(r[2], r[3].split(":")[0]) for r in refused] == [
            (protocol.OUT_OF_SEQUENCE, "seq 3 is a replay"),
            (protocol.OUT_OF_SEQUENCE, "seq 1 is a replay"),
            (protocol.OUT_OF_SEQUENCE, "seq 9 is a jump ahead"),
            (protocol.OUT_OF_SEQUENCE, "seq 9 is a jump ahead"),
            (protocol.OUT_OF_SEQUENCE, "seq 2147483651 is a replay"),
        ]
        assert all(r[3].endswith("expected 4") for r in refused[:3])
        assert (server.emulator.y, server.emulator.index) == (y, index)
        assert (server.refused["replay"], server.refused["jump"], server.requests) == (3, 2, 3)
        assert reply(server, protocol.STEP, 4, [10.0], token)[0] == protocol.REPLY
    finally:
        server.close()


def test_other_clients_get_busy_and_change_nothing() -> None:
    events: list[str] = []
    server = PlantServer(FirstOrder(), report=events.append)
    stranger = ("127.0.0.1", 40001)
    try:
        token = open_session(server)
        reply(server, protocol.STEP, 1, [10.0], token)
        y = server.emulator.y
        attempts = [
            reply(server, protocol.RESET, 0, [], 0, stranger),
            reply(server, protocol.STEP, 2, [120.0], token, stranger),  # even with the token
            reply(server, protocol.HOLD, 3, [2.0], 0, stranger),
            reply(server, protocol.CLOSE, 2, [120.0], token, stranger),
        ]
        assert all(a[2] == protocol.BUSY and a[3].startswith("busy") for a in attempts)
        wrong = reply(server, protocol.STEP, 2, [120.0], token + 1)
        assert (wrong[2], wrong[3]) == (protocol.NO_SESSION, "wrong token for this session")
        assert (server.emulator.y, server.emulator.index, server.session.token) == (y, 1, token)
        assert server.refused == {"busy": 4, "token": 1}
        assert sum("refused" in line for line in events) == 2  # the first of each kind
        assert reply(server, protocol.STEP, 2, [10.0], token)[0] == protocol.REPLY
    finally:
        server.close()


def test_a_reset_from_the_client_after_stepping_opens_a_new_session() -> None:
    server = PlantServer(FirstOrder())
    try:
        first = open_session(server)
        reply(server, protocol.STEP, 1, [10.0], first)
        second = open_session(server, seed=5.0)
        assert second != first and server.sessions == 2 and server.emulator.index == 0
        old = reply(server, protocol.STEP, 1, [10.0], first)
        assert (old[2], old[3]) == (
            protocol.SESSION_ENDED,
            "session ended by a new RESET from its client",
        )
    finally:
        server.close()


def test_close_applies_the_safe_output_and_reports_the_cycles() -> None:
    events: list[str] = []
    server = PlantServer(FirstOrder(), report=events.append)
    try:
        token = open_session(server)
        for seq in (1, 2, 3):
            reply(server, protocol.STEP, seq, [10.0], token)
        kind, seq, _, values = reply(server, protocol.CLOSE, 4, [0.5], token)
        assert (kind, seq, values.tolist(), server.session) == (protocol.REPLY, 4, [3.0], None)
        assert server.emulator.u == 0.5 and server.emulator.index == 3
        assert reply(server, protocol.CLOSE, 4, [0.5], token)[3].tolist() == [3.0]  # repeated
        late = reply(server, protocol.STEP, 4, [10.0], token)
        assert (late[2], late[3]) == (protocol.SESSION_ENDED, "session ended by its client (CLOSE)")
        assert "session 1 ended by its client (CLOSE) after 3 cycles; plant input 0.5" in events
        open_session(server, client=("127.0.0.1", 40001))  # idle again: anyone may open
    finally:
        server.close()


def test_the_watchdog_applies_the_safe_output_after_silence() -> None:
    ticks, events = Ticks(), []
    server = PlantServer(
        FirstOrder(), watchdog_ms=100.0, safe_output=-2.0, clock=ticks, report=events.append
    )
    try:
        token = open_session(server)
        for seq in range(1, 30):  # requests every 90 ms keep the session alive
            ticks.now += 0.09
            assert not server.check_watchdog()
            reply(server, protocol.STEP, seq, [10.0], token)
        ticks.now += 0.1
        assert not server.check_watchdog()  # exactly the timeout: not yet
        ticks.now += 0.0001
        assert server.check_watchdog() and server.session is None
        assert server.emulator.u == -2.0 and server.emulator.index == 29
        assert events[-1] == (
            "session 1 ended by the watchdog (no STEP or HOLD for 100.1 ms) after 29 cycles; "
            "plant input -2.0"
        )
        late = reply(server, protocol.STEP, 30, [10.0], token)
        assert late[2] == protocol.SESSION_ENDED and "watchdog" in late[3]
        assert server.emulator.u == -2.0
    finally:
        server.close()


def test_the_watchdog_and_hold_bound_follow_the_sample_period() -> None:
    for dt, watchdog, max_hold in ((1e-4, 0.1, 10_000), (2e-3, 0.1, 500), (1.0, 10.0, 10)):
        server = PlantServer(FirstOrder(dt=dt))
        assert (server.watchdog, server.max_hold) == pytest.approx((watchdog, max_hold))
        server.close()
    with pytest.raises(ValueError, match=r"watchdog_ms=1\.0 must be finite and longer than"):
        PlantServer(FirstOrder(dt=2e-3), watchdog_ms=1.0)


def test_a_server_off_loopback_warns() -> None:
    with pytest.warns(RuntimeWarning, match="listens on 0.0.0.0, not loopback"):
        server = PlantServer(FirstOrder(), host="0.0.0.0")
    server.close()


def test_backend_numbers_requests_with_cycle_indices() -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as fake:
        fake.bind(("127.0.0.1", 0))
        fake.settimeout(2.0)
        backend = UDPBackend("127.0.0.1", fake.getsockname()[1], period=1e-3, lost_after=2)
        threading.Thread(target=lambda: _answer_reset(fake, token=77), daemon=True).start()
        assert backend.open() == 0.5 and backend.read() == 0.5 and backend.seq == 0
        assert (backend.token, backend.watchdog, backend.max_hold) == (77, 0.1, 3)
        backend.write(1.0)
        backend.hold(7)  # more than the server's bound of 3: three HOLDs
        sent = [protocol.decode(fake.recvfrom(100)[0]) for _ in range(4)]
        assert [(k, s, t, v.tolist()) for k, s, t, v in sent] == [
            (protocol.STEP, 1, 77, [1.0]),
            (protocol.HOLD, 4, 77, [3.0]),
            (protocol.HOLD, 7, 77, [3.0]),
            (protocol.HOLD, 8, 77, [1.0]),
        ]
        assert backend.read() is None and backend.seq == -1  # 0.75 ms without a reply
        with pytest.raises(PlantLostError, match="did not answer for 2 consecutive cycles"):
            backend.read()
        backend.close()


def _answer_reset(fake: socket.socket, token: int, dt: float = 1e-3, max_hold: int = 3) -> None:
    _, client = fake.recvfrom(100)
    fake.sendto(protocol.encode(protocol.REPLY, 0, [dt, 0.1, max_hold, 0.5], token), client)


def test_a_backend_at_the_wrong_rate_is_refused_and_its_session_closed(thread_server) -> None:
    server = thread_server()
    backend = UDPBackend("127.0.0.1", server.address[1], period=5e-4)
    with pytest.raises(ValueError, match=r"dt=0\.001 s per request, so run the loop at 1000 Hz"):
        backend.open()
    deadline = time.monotonic() + 5.0
    while server.session is not None and time.monotonic() < deadline:
        time.sleep(0.01)
    assert server.session is None and server.sessions == 1


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"port": 99999}, "port=99999 must be an integer in 1..65535"),
        ({"port": 0}, "port=0 must be"),
        ({"seed": 2**53 + 1}, "seed=9007199254740993 must be an integer in 0..2\\*\\*53"),
        ({"seed": -1}, "seed=-1"),
    ],
)
def test_bad_backend_arguments(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        UDPBackend("127.0.0.1", **{"port": 9000, "period": 1e-3, **kwargs})


def test_a_second_backend_is_told_the_server_is_busy(thread_server) -> None:
    from modelfree.realtime import PlantBusyError

    server = thread_server()
    first = UDPBackend("127.0.0.1", server.address[1], period=1e-3, reply_timeout=1.0)
    first.open()
    second = UDPBackend("127.0.0.1", server.address[1], period=1e-3)
    with pytest.raises(PlantBusyError, match=r"plant server busy: udp://127\.0\.0\.1:"):
        second.open()
    second.close()
    assert first.read() == 0.0
    first.write(2.0)
    assert first.read() == pytest.approx(0.02 * 2.0, abs=5e-3)
    assert first.release(0.0) == 1
    first.close()


def test_server_carries_vectors_for_the_helicopter() -> None:
    from modelfree import Helicopter3DOF

    server = PlantServer(Helicopter3DOF())
    try:
        kind, _, token, values = reply(server, protocol.RESET, 0, [1.0], 0)
        assert kind == protocol.REPLY and values.shape == (3 + 6,)
        kind, seq, _, y1 = reply(server, protocol.STEP, 1, [2.0, 2.0], token)
        assert (kind, seq, y1.shape) == (protocol.REPLY, 1, (6,))
        reply(server, protocol.CLOSE, 2, [0.0], token)
        np.testing.assert_array_equal(server.emulator.u, [0.0, 0.0])
    finally:
        server.close()


def test_stale_replies_are_discarded() -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as fake:
        fake.bind(("127.0.0.1", 0))

        def serve() -> None:
            _, client = fake.recvfrom(100)
            fake.sendto(protocol.encode(protocol.REPLY, 0, [1e-3, 0.1, 10, 0.5], 5), client)
            fake.recvfrom(100)  # STEP seq 1
            fake.sendto(protocol.encode(protocol.REPLY, 0, [99.0], 5), client)  # stale seq
            fake.sendto(protocol.encode(protocol.REPLY, 1, [98.0], 6), client)  # other token
            fake.sendto(protocol.encode(protocol.REPLY, 1, [5.0], 5), client)

        threading.Thread(target=serve, daemon=True).start()
        backend = UDPBackend("127.0.0.1", fake.getsockname()[1], period=1e-3, reply_timeout=1.0)
        assert backend.open() == 0.5
        assert (backend.read(), backend.seq) == (0.5, 0)
        backend.write(1.0)
        assert (backend.read(), backend.seq) == (5.0, 1)
        backend.close()


def test_dropped_replies_are_detected_within_the_configured_periods(thread_server) -> None:
    port = thread_server(drop_rate=1.0).address[1]
    backend = UDPBackend("127.0.0.1", port, period=1e-3, lost_after=5)
    start = time.perf_counter()
    result = run_loop(
        controller(), backend, sine, cycles=1000, settings=RunnerSettings(rate=1000.0)
    )
    elapsed = time.perf_counter() - start
    assert result.status == "plant lost"
    assert "did not answer for 5 consecutive cycles" in result.message
    # y(0) came with the reset, then four reads went unanswered (their cycles skipped, the
    # input held); the fifth raised before its row. A loaded machine may also skip cycles
    # whose deadlines passed meanwhile: more rows, still one per cycle.
    assert result.k.tolist() == list(range(len(result.k))) and len(result.k) >= 5
    assert result.seq[0] == 0 and np.all(result.seq[1:] == -1)
    assert np.all(result.skipped[1:] == 1) and result.summary.unanswered == 4
    # the plant was stepped through every row (replies dropped, not requests) and released
    assert result.shutdown["plant_cycles"] == len(result.k) and result.shutdown["confirmed"]
    assert elapsed < 5.0  # only catches a hang; detection itself is counted in periods above


def test_real_time_run_is_gap_free_and_replays_exactly(process_server, tmp_path: Path) -> None:
    _, port = process_server
    backend = UDPBackend("127.0.0.1", port, period=5e-4, seed=0)
    path = tmp_path / "udp.h5"
    result = run_loop(
        controller(), backend, sine, cycles=400, settings=RunnerSettings(rate=2000.0), log=path
    )
    assert result.ok, result.message
    frame = read_log(path)
    k, seq, skipped = (frame[name].to_numpy() for name in ("k", "seq", "skipped"))
    np.testing.assert_array_equal(k, np.arange(400))
    np.testing.assert_array_equal(seq, np.where(skipped == 1, -1, k))
    assert skipped.sum() == result.summary.skipped  # zero on an idle machine, any is fine
    # the server stepped the same seeded plant with the logged inputs, held ones included
    executed = skipped == 0
    expected = replay(FirstOrder(dt=5e-4), frame["u"].to_numpy())
    np.testing.assert_array_equal(frame["y"].to_numpy()[executed], expected[executed])
    assert "UDPBackend" in frame.attrs["backend"]
    assert frame.attrs["shutdown"]["plant_cycles"] == 400


def test_killed_server_stops_the_run_with_the_log_kept(process_server, tmp_path: Path) -> None:
    proc, port = process_server
    backend = UDPBackend("127.0.0.1", port, period=5e-4, lost_after=20, seed=0)
    killed = []
    threading.Timer(0.15, lambda: (proc.kill(), killed.append(time.perf_counter()))).start()
    path = tmp_path / "lost.h5"
    result = run_loop(
        controller(), backend, sine, cycles=4000, settings=RunnerSettings(rate=2000.0), log=path
    )
    stopped = time.perf_counter()
    assert result.status == "plant lost"
    # Detection counts unanswered periods (checked below); the wall-clock bound only catches
    # a runner that hangs, with slack for a loaded CI machine.
    assert stopped - killed[0] < 2.0
    frame = read_log(path)
    assert frame.attrs["status"] == "plant lost" and len(frame) == len(result.k) > 100
    np.testing.assert_array_equal(frame["k"].to_numpy(), np.arange(len(frame)))
    # 19 unanswered cycles logged as skipped; the 20th raised before its row
    assert np.all(frame["skipped"].to_numpy()[-19:] == 1)
    assert np.all(frame["seq"].to_numpy()[-19:] == -1)
    assert backend.missing >= 20
    # nobody confirmed the safe output: the log says so
    assert not frame.attrs["shutdown"]["confirmed"]
    assert "did not confirm the safe output" in frame.attrs["shutdown"]["problem"]


def test_no_server_gives_a_clear_message() -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as unused:
        unused.bind(("127.0.0.1", 0))
        port = unused.getsockname()[1]
    backend = UDPBackend("127.0.0.1", port, period=1e-3, open_timeout=0.3)
    with pytest.raises(PlantLostError, match="no plant server answers"):
        backend.open()
