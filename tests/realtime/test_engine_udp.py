"""The compiled cycle over UDP: the protocol's bytes, and the same logs as the Python engine.

A scripted server (``_scripted_server.py``, a process of its own) answers both engines with
the same recorded replies, silent at some cycles; on a FakeClock both engines must then
send the same datagrams, byte for byte, and write the same log. ERRORs, NaNs and foreign
datagrams must end both runs with the same status and message.
"""

from __future__ import annotations

import json
import re
import subprocess
from pathlib import Path

import numpy as np
import pytest
from numba import njit

from modelfree.config import build_controller, parse_reference
from modelfree.kernels import fast
from modelfree.realtime import FakeClock, RunnerSettings, UDPBackend, protocol, read_log, run_loop
from modelfree.realtime.backends import udp as udp_backend
from modelfree.realtime.engine.compiled import udp as codec

from ._plants import helper

PERIOD = 1e-3
CYCLES = 600
TOKEN = 0xFEDC_BA98_7654_3210  # the top bit set: an int64 of the cycle is negative


def script(**changes: object) -> dict:
    """Recorded replies of a stage around 10 um, silent at a few cycles."""
    y = 10.0 + 5.0 * np.sin(np.arange(CYCLES + 2) / 17.0)
    base = {"dt": PERIOD, "y": y.tolist(), "silent": [40, 41, 300], "max_hold": 1000}
    return base | {"token": TOKEN} | changes


@pytest.fixture(autouse=True)
def patient_close(monkeypatch: pytest.MonkeyPatch) -> None:
    """Wait longer for the CLOSE's reply: a loaded machine can stall the server 100 ms."""
    monkeypatch.setattr(udp_backend, "RELEASE_WAIT", 0.5)


def run_against(engine: str, replies: dict, tmp_path: Path) -> tuple:
    """One run against a fresh scripted server: the result, the log and the datagrams."""
    (tmp_path / "script.json").write_text(json.dumps(replies))
    record = tmp_path / f"{engine}-record.json"
    proc = subprocess.Popen(
        **helper("_scripted_server", str(tmp_path / "script.json"), str(record)),
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        port = int(proc.stdout.readline())
        backend = UDPBackend("127.0.0.1", port, period=PERIOD, reply_timeout=0.05, seed=4)
        log = tmp_path / f"{engine}.h5"
        result = run_loop(
            fast(build_controller("mfapc")),
            backend,
            parse_reference("sine:20"),
            cycles=CYCLES,
            settings=RunnerSettings(rate=1.0 / PERIOD, output_limits=(0.0, 120.0)),
            clock=FakeClock(),
            log=log,
            engine=engine,
        )
        proc.wait(timeout=30)
    finally:
        proc.kill()
    return (
        result,
        read_log(log).reset_index(),
        [bytes.fromhex(d) for d in json.loads(record.read_text())],
    )


def test_both_engines_send_the_same_bytes_and_log_the_same_run(tmp_path: Path) -> None:
    compiled, c_log, c_sent = run_against("compiled", script(), tmp_path)
    python, p_log, p_sent = run_against("python", script(), tmp_path)
    assert compiled.engine == "compiled" and python.engine == "python"
    assert compiled.ok and python.ok
    assert c_sent == p_sent and len(c_sent) == 1 + CYCLES + 1  # RESET, a request a cycle, CLOSE
    kinds = [protocol.decode(d)[0] for d in c_sent]
    assert kinds.count(protocol.HOLD) == 3 and kinds[-1] == protocol.CLOSE
    for name in c_log.columns:
        np.testing.assert_array_equal(c_log[name], p_log[name])
    assert c_log["skipped"].to_numpy().nonzero()[0].tolist() == [40, 41, 300]
    assert compiled.summary == python.summary and compiled.shutdown == python.shutdown
    assert compiled.summary.unanswered == 3


@pytest.mark.parametrize(
    ("changes", "status", "message"),
    [
        ({"nan_at": 77}, "bad measurement", "non-finite measurement y=nan (after 77 cycles"),
        (
            {"error_at": 120, "error_code": protocol.NO_SESSION, "error_message": "no session"},
            "plant lost",
            "answered: no session (after 120 cycles",
        ),
        (
            {"error_at": 50, "error_code": protocol.BUSY, "error_message": "busy: another"},
            "plant lost",
            "plant server busy: udp://127.0.0.1",
        ),
        ({"garbage_at": 9}, "plant lost", "speaks another protocol: datagram has magic b'MF'"),
        ({"empty_at": 31}, "plant lost", "speaks another protocol: a REPLY without a value"),
        ({"silent": list(range(200, 600))}, "plant lost", "did not answer for 5 consecutive"),
    ],
)
def test_a_bad_reply_ends_both_engines_alike(changes, status, message, tmp_path: Path) -> None:
    replies = script(**changes)
    results = {}
    for engine in ("compiled", "python"):
        backend_changes = {"lost_after": 5} if "silent" in changes else {}
        results[engine] = _bad_run(engine, replies, backend_changes, tmp_path)
    compiled, python = results["compiled"], results["python"]
    assert compiled.status == python.status == status
    assert _portless(compiled.message) == _portless(python.message)
    assert message in compiled.message
    assert len(compiled.k) == len(python.k) and compiled.shutdown == python.shutdown


def _portless(message: str) -> str:
    return re.sub(r"127\.0\.0\.1:\d+", "127.0.0.1:PORT", message)


def _bad_run(engine: str, replies: dict, backend_changes: dict, tmp_path: Path):
    (tmp_path / "script.json").write_text(json.dumps(replies))
    proc = subprocess.Popen(
        **helper("_scripted_server", str(tmp_path / "script.json"), str(tmp_path / "r.json")),
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        port = int(proc.stdout.readline())
        # a generous wait for every reply, so a loaded machine cannot make one look lost
        backend = UDPBackend(
            "127.0.0.1", port, period=PERIOD, reply_timeout=0.05, **backend_changes
        )
        return run_loop(
            fast(build_controller("cfdl")),
            backend,
            parse_reference("step:10"),
            cycles=CYCLES,
            settings=RunnerSettings(rate=1.0 / PERIOD),
            clock=FakeClock(),
            engine=engine,
        )
    finally:
        proc.kill()
        proc.wait(timeout=30)


@njit
def _encode(kind: int, seq: int, token: int, value: float) -> np.ndarray:
    buffer = np.zeros(codec.SIZE + codec.VALUE, dtype=np.uint8)
    codec.encode(buffer, kind, seq, token, value)
    return buffer


@njit
def _decode(datagram: np.ndarray):
    return codec.decode_header(datagram, datagram.shape[0])


def test_the_compiled_codec_is_the_protocols_layout() -> None:
    rng = np.random.default_rng(2)
    for _ in range(200):
        kind = int(rng.choice([protocol.STEP, protocol.HOLD]))
        seq, token = int(rng.integers(0, 2**40)), int(rng.integers(0, 2**64, dtype=np.uint64))
        value = float(rng.normal(0.0, 1e3))
        signed = int(np.array(token, dtype=np.uint64).view(np.int64))
        expected = protocol.encode(kind, seq, [value], token)
        assert _encode(kind, seq, signed, value).tobytes() == expected
        valid, got_kind, got_seq, got_token, n = _decode(np.frombuffer(expected, np.uint8))
        assert (valid, got_kind, got_seq, got_token, n) == (True, kind, seq % 2**32, signed, 1)
    assert codec.SLOTS == {
        "magic": (0, 2),
        "version": (2, 1),
        "kind": (3, 1),
        "seq": (4, 4),
        "token": (8, 8),
        "n": (16, 2),
    }  # the byte table of modelfree.realtime.protocol


@pytest.mark.parametrize(
    "datagram",
    [
        b"MF",
        b"XF" + bytes(16),
        protocol.encode(protocol.REPLY, 3, [1.0, 2.0])[:-1],
        protocol.encode_error(3, protocol.BUSY, "busy")[:-1],
        protocol.encode(protocol.REPLY, 3, [1.0]).replace(b"MF\x03", b"MF\x02", 1),
    ],
)
def test_the_compiled_codec_refuses_what_decode_refuses(datagram: bytes) -> None:
    with pytest.raises(ValueError):
        protocol.decode(datagram)
    assert not _decode(np.frombuffer(datagram, np.uint8))[0]
