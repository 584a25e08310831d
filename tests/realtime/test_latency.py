"""The plant server's latency model against its own settings.

The delays' distribution (exact seeded values, quantiles against the analytic ones
within sampling error), the order of replies, a server that keeps serving while a
long latency holds its replies, and, through a real client, replies that never
arrive before their due time.
"""

from __future__ import annotations

import math
import re
import selectors
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from modelfree import CFDL
from modelfree.cli import build_parser, main, serve_plant
from modelfree.cli._options import Resolved
from modelfree.realtime import PlantServer, RunnerSettings, UDPBackend, protocol, run_loop
from modelfree.realtime.latency import PROFILES, LatencyModel, Outbox
from modelfree.realtime.server import BUSY_MESSAGE

from ._plants import FirstOrder, Ticks, sine

CLIENT = ("127.0.0.1", 40000)
STRANGER = ("127.0.0.1", 40001)


def reference_delays(latency: float, jitter: float, shape: float, seed: int, n: int) -> list:
    """The module docstring's formula, written out: its own stream of ``seed``, capped at 1 s."""
    normals = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(1,)))
    return [min(latency + jitter * math.exp(shape * z), 1e6) for z in normals.standard_normal(n)]


def test_seeded_delays_are_the_documented_formula() -> None:
    model = LatencyModel(250.0, 250.0, 0.8)
    delays = model.delays(7, 3000)
    assert delays.tolist() == reference_delays(250.0, 250.0, 0.8, 7, 3000)
    draw = model.sampler(7)
    assert [draw() for _ in range(3000)] == delays.tolist()
    assert not np.array_equal(model.delays(8, 3000), delays)
    plant_stream = 250.0 + 250.0 * np.exp(0.8 * np.random.default_rng(7).standard_normal(3000))
    assert not np.allclose(plant_stream, delays)  # never the plant's own draws
    assert LatencyModel(40.0).delays(7, 5).tolist() == [40.0] * 5


@pytest.mark.parametrize(
    ("latency", "jitter", "shape"), [(250.0, 250.0, 0.8), (5.0, 5.0, 0.69), (0.0, 100.0, 2.0)]
)
def test_quantiles_are_the_shifted_lognormal(latency: float, jitter: float, shape: float) -> None:
    model = LatencyModel(latency, jitter, shape)
    lognormal = stats.lognorm(s=shape, loc=latency, scale=jitter)
    for q in (0.001, 0.01, 0.1, 0.5, 0.9, 0.99, 0.999):
        assert model.quantile(q) == pytest.approx(lognormal.ppf(q), rel=1e-12)
    assert model.quantile(0.5) == pytest.approx(latency + jitter, rel=1e-15)


@pytest.mark.parametrize("profile", list(PROFILES))
def test_sampled_delays_follow_the_analytic_quantiles(profile: str) -> None:
    """Each fraction of draws below a quantile q is q within 5 binomial standard errors."""
    model = PROFILES[profile].model
    n = 100_000
    delays = model.delays(11, n)
    for q in (0.01, 0.1, 0.25, 0.5, 0.75, 0.9, 0.99, 0.999):
        below = np.mean(delays <= model.quantile(q))
        assert abs(below - q) <= 5.0 * math.sqrt(q * (1.0 - q) / n), (q, below)
    assert delays.min() >= model.latency_us
    lognormal = stats.lognorm(s=model.shape, loc=model.latency_us, scale=model.jitter_us)
    assert stats.kstest(delays, lognormal.cdf).pvalue > 1e-3


def test_every_delay_is_capped_at_one_second() -> None:
    model = LatencyModel(0.0, 2e5, 3.0)
    n = 20_000
    delays = model.delays(3, n)
    capped = np.mean(delays == 1e6)
    tail = stats.norm.sf(math.log(1e6 / 2e5) / 3.0)  # P(2e5 * exp(3 z) >= 1e6)
    assert abs(capped - tail) <= 5.0 * math.sqrt(tail * (1.0 - tail) / n)
    assert delays.max() == 1e6 and model.quantile(0.9) == 1e6


def test_profiles_have_the_figures_they_are_declared_by() -> None:
    for profile in PROFILES.values():
        model = profile.model
        assert model.latency_us == profile.floor_us
        assert model.quantile(0.5) == pytest.approx(profile.p50_us, rel=1e-12)
        assert model.quantile(0.99) == pytest.approx(profile.p99_us, rel=1e-12)
    pcie, usb = PROFILES["pcie"].model, PROFILES["usb"].model
    assert pcie.quantile(0.99) < 100.0 < usb.latency_us  # PCIe fits a 10 kHz period, USB not


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"latency_us": float("inf")}, "latency_us=inf must be finite, >= 0 and below 1e6 us"),
        ({"latency_us": float("nan")}, "latency_us=nan"),
        ({"latency_us": -1.0}, "latency_us=-1.0"),
        ({"jitter_us": -1.0}, "jitter_us=-1.0 must be finite, >= 0"),
        ({"jitter_us": 1e6}, "jitter_us=1000000.0"),
        ({"latency_us": 6e5, "jitter_us": 4e5}, r"\(the median delay\) must be below 1e6 us"),
        ({"shape": 0.0}, "shape=0.0 must be > 0 and at most 3"),
        ({"shape": 3.5}, "shape=3.5"),
        ({"shape": float("nan")}, "shape=nan"),
        ({"latency_us": True}, "latency_us=True"),
    ],
)
def test_bad_parameters_name_the_field_and_the_range(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        LatencyModel(**kwargs)


def test_from_quantiles_needs_increasing_figures() -> None:
    with pytest.raises(ValueError, match=r"needs 0 <= floor < p50 < p99, got floor 5\.0, p50 5\.0"):
        LatencyModel.from_quantiles(5.0, 5.0, 30.0)


def test_the_outbox_keeps_request_order() -> None:
    outbox = Outbox()
    assert [outbox.put(due, bytes([i]), CLIENT) for i, due in enumerate((3.0, 1.0, 5.0))] == [
        3.0,
        3.0,  # would overtake the first: leaves right after it
        5.0,
    ]
    assert outbox.take_due(2.9) == [] and outbox.next_due == 3.0
    assert outbox.take_due(3.5) == [(b"\x00", CLIENT), (b"\x01", CLIENT)]
    assert (len(outbox), outbox.released, outbox.late_total, outbox.late_max) == (1, 2, 1.0, 0.5)


def request(kind: int, seq: int, values: list, token: int) -> bytes:
    return protocol.encode(kind, seq, values, token)


def decoded(reply: bytes) -> tuple:
    """(kind, seq, values); an ERROR's values are its code and message."""
    kind, seq, _, values = protocol.decode(reply)
    if kind == protocol.ERROR:
        return kind, seq, protocol.decode_error(values)
    return kind, seq, values.tolist()


def released(server: PlantServer, times: list[float]) -> dict[int, tuple[float, list]]:
    """Step ``take_due`` through ``times``: {seq: (when it first came out, its values)}."""
    out: dict[int, tuple[float, list]] = {}
    for now in times:
        for reply, client in server.outbox.take_due(now):
            kind, seq, values = decoded(reply)
            assert (client, kind) == (CLIENT, protocol.REPLY)
            out[seq] = (now, values)
    return out


def open_session(server: PlantServer, now: float, seed: float = 4.0) -> int:
    answer = server.receive(request(protocol.RESET, 0, [seed], 0), CLIENT, now)
    assert answer is not None  # a RESET reply is not delayed
    return protocol.decode(answer)[2]


def send_steps(server: PlantServer, token: int, arrivals: list[float]) -> None:
    for seq, now in enumerate(arrivals, start=1):
        assert server.receive(request(protocol.STEP, seq, [10.0], token), CLIENT, now) is None


def seeded_outputs(n: int, seed: int = 4) -> list[list[float]]:
    """The replies' values of a session with ``seed`` stepped with 10 V: the plant replayed."""
    plant = FirstOrder()
    plant.reset(seed=seed)
    return [[plant.step(10.0)] for _ in range(n)]


def test_replies_leave_at_their_due_times_in_request_order() -> None:
    model = LatencyModel(300.0, 200.0, 1.0)
    server = PlantServer(FirstOrder(), latency=model)
    try:
        token = open_session(server, 0.0)
        arrivals = [1e-4 * seq for seq in range(1, 41)]
        send_steps(server, token, arrivals)
        assert server.emulator.index == 40 and len(server.outbox) == 40  # served at once
        due = np.array(arrivals) + 1e-6 * model.delays(4, 40)
        release = np.maximum.accumulate(due)
        assert np.any(np.diff(due) < 0)  # some would overtake the reply before them
        out = released(server, sorted({*release, *(release - 1e-9)}))
        assert list(out) == list(range(1, 41))
        assert [out[seq][0] for seq in out] == release.tolist()
        assert [out[seq][1] for seq in out] == seeded_outputs(40)
    finally:
        server.close()


def test_a_dropped_reply_uses_its_delay_and_session_replies_are_not_delayed() -> None:
    model = LatencyModel(100.0, 100.0, 0.3)  # at most about 0.5 ms: no reply waits for another
    server = PlantServer(FirstOrder(), latency=model, drop_rate=0.5, seed=0)
    try:
        token = open_session(server, 0.0)
        arrivals = [1e-3 * seq for seq in range(1, 31)]
        send_steps(server, token, arrivals)
        busy = server.receive(request(protocol.RESET, 0, [], 0), STRANGER, 0.0305)
        assert decoded(busy)[2] == (protocol.BUSY, BUSY_MESSAGE)  # at once, replies waiting
        due = np.array(arrivals) + 1e-6 * model.delays(4, 30)
        out = released(server, sorted(due))
        assert 0 < len(out) == 30 - server.dropped < 30
        assert all(out[seq][0] == due[seq - 1] for seq in out)
        close = server.receive(request(protocol.CLOSE, 31, [0.0], token), CLIENT, 0.031)
        assert decoded(close) == (protocol.REPLY, 31, [30.0])
    finally:
        server.close()


def test_each_session_starts_the_delays_of_its_seed_again() -> None:
    model = LatencyModel(50.0, 400.0, 1.5)
    server = PlantServer(FirstOrder(), latency=model)
    try:
        for start, seed in ((0.0, 4), (1.0, 9), (2.0, 4)):
            token = open_session(server, start, seed=float(seed))
            send_steps(server, token, [start + 0.01 * seq for seq in range(1, 11)])
            due = start + 0.01 * np.arange(1, 11) + 1e-6 * model.delays(seed, 10)
            release = np.maximum.accumulate(due)
            out = released(server, sorted(release))
            assert [out[seq][0] for seq in range(1, 11)] == release.tolist()
            assert [out[seq][1] for seq in range(1, 11)] == seeded_outputs(10, seed)
    finally:
        server.close()


def test_the_watchdog_watches_requests_not_the_replies_waiting() -> None:
    """Replies held 0.5 s, five times the watchdog time, do not trip it; silence does."""
    ticks, events = Ticks(), []
    server = PlantServer(
        FirstOrder(),
        latency=LatencyModel(5e5),
        watchdog_ms=100.0,
        safe_output=-2.0,
        clock=ticks,
        report=events.append,
    )
    try:
        token = open_session(server, 0.0)
        for seq in range(1, 21):  # a request every 90 ms, none of their replies out yet
            ticks.now += 0.09
            assert not server.check_watchdog()
            server.receive(request(protocol.STEP, seq, [10.0], token), CLIENT, 0.09 * seq)
        assert len(server.outbox) == 20 and server.session is not None
        ticks.now += 0.1001
        assert server.check_watchdog() and server.emulator.u == -2.0
        assert events[-1].startswith(
            "session 1 ended by the watchdog (no STEP or HOLD for 100.1 ms)"
        )
        assert len(server.outbox) == 20  # the replies in flight still leave, late
    finally:
        server.close()


@pytest.fixture
def thread_server() -> Iterator:
    """Start a server in a thread; call with kwargs, get it back; stopped afterwards."""
    servers = []

    def start(plant: FirstOrder | None = None, **kwargs: object) -> PlantServer:
        server = PlantServer(plant or FirstOrder(), **kwargs)
        threading.Thread(target=server.serve_forever, daemon=True).start()
        servers.append(server)
        return server

    yield start
    for server in servers:
        server.close()


def test_a_long_latency_does_not_stall_the_server(thread_server) -> None:
    """Five STEPs wait 0.9 s each for their replies; a stranger is told "busy" meanwhile.

    A server that held each reply before reading the next request (a busy-wait) would
    answer the stranger only after all five replies, 4.5 s later.
    """
    server = thread_server(latency=LatencyModel(9e5), watchdog_ms=5000.0)
    address = server.address
    with (
        socket.socket(type=socket.SOCK_DGRAM) as client,
        socket.socket(type=socket.SOCK_DGRAM) as other,
    ):
        client.settimeout(5.0)
        client.sendto(request(protocol.RESET, 0, [4.0], 0), address)
        token = protocol.decode(client.recv(100))[2]
        sent = []
        for seq in range(1, 6):
            sent.append(time.perf_counter())
            client.sendto(request(protocol.STEP, seq, [10.0], token), address)
        other.sendto(request(protocol.RESET, 0, [], 0), address)
        arrivals = _arrivals({client: 5, other: 1}, timeout=10.0)
    busy_at, busy = arrivals[other][0]
    assert decoded(busy)[2] == (protocol.BUSY, BUSY_MESSAGE)
    replies = arrivals[client]
    assert [decoded(reply)[1] for _, reply in replies] == [1, 2, 3, 4, 5]
    assert busy_at < replies[0][0]
    assert all(at - start >= 0.9 for (at, _), start in zip(replies, sent, strict=True))


def _arrivals(expected: dict, timeout: float) -> dict:
    """Read ``expected[sock]`` datagrams from each socket: {sock: [(arrival time, datagram)]}."""
    got: dict = {sock: [] for sock in expected}
    with selectors.DefaultSelector() as selector:
        for sock in expected:
            selector.register(sock, selectors.EVENT_READ)
        deadline = time.monotonic() + timeout
        while any(len(got[s]) < n for s, n in expected.items()) and time.monotonic() < deadline:
            for key, _ in selector.select(0.1):
                got[key.fileobj].append((time.perf_counter(), key.fileobj.recv(1000)))
    return got


def test_through_a_real_client_no_reply_arrives_before_its_due_time(thread_server) -> None:
    model = LatencyModel(2000.0, 1000.0, 0.5)
    server = thread_server(latency=model, watchdog_ms=5000.0)
    backend = UDPBackend("127.0.0.1", server.address[1], period=1e-3, reply_timeout=2.0, seed=3)
    plant = FirstOrder()
    expected_y0 = plant.reset(seed=3)
    delays = model.delays(3, 30)
    try:
        assert backend.open() == expected_y0 and backend.read() == expected_y0
        for delay in delays:
            start = time.perf_counter()
            backend.write(5.0)
            y = backend.read()
            elapsed = 1e6 * (time.perf_counter() - start)
            assert y == plant.step(5.0)
            assert elapsed >= delay, (elapsed, delay)
        assert backend.release(0.0) == 30
    finally:
        backend.close()


def test_a_latency_beyond_the_reply_budget_skips_every_cycle_without_tripping_the_watchdog(
    thread_server,
) -> None:
    events: list[str] = []
    # 0.5 s: only a runner waking that late would find its reply waiting (5 ms has been seen)
    server = thread_server(latency=LatencyModel(5e5), watchdog_ms=2000.0, report=events.append)
    backend = UDPBackend("127.0.0.1", server.address[1], period=1e-3, lost_after=20)
    controller = CFDL(lam=0.3, rho=1.0, eta=0.8, mu=2.0, eps=1e-5, phi0=0.2, output_limits=(0, 120))
    result = run_loop(controller, backend, sine, cycles=1000, settings=RunnerSettings(rate=1000.0))
    assert result.status == "plant lost"
    assert "did not answer for 20 consecutive cycles" in result.message
    assert result.seq[0] == 0 and np.all(result.seq[1:] == -1)  # every reply came too late
    assert server.requests >= 20  # the requests kept coming, each one served
    deadline = time.monotonic() + 5.0
    while server.session is not None and time.monotonic() < deadline:
        time.sleep(0.01)
    assert any("ended by its client (CLOSE)" in line for line in events), events
    assert not any("watchdog" in line for line in events)


def resolve(*argv: str) -> Resolved:
    args = build_parser().parse_args(["serve-plant", "piezo", *argv])
    return serve_plant.OPTIONS.resolve(args)


def test_a_profile_sets_the_model_and_explicit_options_override_it() -> None:
    usb = PROFILES["usb"].model
    assert serve_plant.latency_model(resolve()) == LatencyModel()
    assert serve_plant.latency_model(resolve("--latency-profile", "usb")) == usb
    overridden = serve_plant.latency_model(
        resolve("--latency-profile", "usb", "--latency-us", "80")
    )
    assert overridden == LatencyModel(80.0, usb.jitter_us, usb.shape)
    assert serve_plant.latency_model(resolve("--jitter-us", "50")) == LatencyModel(0.0, 50.0)


def test_help_states_each_profile_and_its_parameters(capsys, monkeypatch) -> None:
    monkeypatch.setenv("COLUMNS", "100")
    with pytest.raises(SystemExit):
        main(["serve-plant", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    for profile in PROFILES.values():
        model = profile.model
        assert (
            f"{profile.name}: floor {profile.floor_us:g} us, p50 {profile.p50_us:g} us, p99 "
            f"{profile.p99_us:g} us (--latency-us {model.latency_us:g} --jitter-us "
            f"{model.jitter_us:g} --jitter-shape {model.shape:.4g})"
        ) in text
    assert "The watchdog watches requests, not replies: latency never trips it" in text


def test_serve_plant_delays_its_replies_and_says_so() -> None:
    command = [sys.executable, "-m", "modelfree.cli", "serve-plant", "piezo", "--port", "0"]
    options = ["--plant-param", "dt=0.001", "--latency-us", "3000"]
    proc = subprocess.Popen([*command, *options], stdout=subprocess.PIPE, text=True)
    try:
        port = int(re.search(r"udp://127\.0\.0\.1:(\d+)", proc.stdout.readline()).group(1))
        assert proc.stdout.readline() == "replies to STEP and HOLD delayed by fixed 3000 us\n"
        backend = UDPBackend("127.0.0.1", port, period=1e-3, reply_timeout=2.0, seed=0)
        backend.open()
        backend.read()
        for _ in range(5):
            start = time.perf_counter()
            backend.write(1.0)
            assert backend.read() is not None and time.perf_counter() - start >= 3e-3
        assert backend.release(0.0) == 5
        backend.close()
        proc.send_signal(signal.SIGTERM)
        lines = proc.communicate(timeout=30)[0].splitlines()
    finally:
        proc.kill()
        proc.wait()
    assert re.search(
        r"; delayed 5 replies, sent \d+ us on average \(at most \d+ us\) after their due times$",
        lines[-1],
    )


def test_the_readme_states_each_profile_as_declared() -> None:
    readme = (Path(__file__).resolve().parents[2] / "README.md").read_text(encoding="utf-8")
    for profile in PROFILES.values():
        row = (
            f"| `{profile.name}` | {profile.floor_us:g} µs | {profile.p50_us:g} µs | "
            f"{profile.p99_us:g} µs |"
        )
        assert row in readme, row
