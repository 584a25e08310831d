"""A plant server that answers from a script of recorded replies, in a process of its own.

``python -m tests.realtime._scripted_server SCRIPT.json RECORD.json`` prints its port,
answers one session by protocol v3 with the script's measurement ``y[seq]`` for each STEP
and HOLD numbered ``seq`` (and none for the seqs in ``silent``; an ERROR, a NaN, a REPLY
without a value or a datagram of another protocol at the seqs the script names), then
writes every datagram it received (hex) to RECORD.json when the session's CLOSE comes.
Both engines talking to it see the same plant replies whatever they send, so their logs
can be compared.
"""

import json
import socket
import sys

from modelfree.realtime import protocol


def reply(script: dict, kind: int, seq: int, values) -> bytes | None:
    token = script["token"]
    if kind == protocol.RESET:
        return protocol.encode(
            protocol.REPLY, 0, [script["dt"], 2.0, script["max_hold"], script["y"][0]], token
        )
    if kind == protocol.CLOSE:
        return protocol.encode(protocol.REPLY, seq, [float(script["stepped"])], token)
    script["stepped"] = seq
    if seq in script["silent"]:
        return None
    if seq == script.get("error_at"):
        return protocol.encode_error(seq, script["error_code"], script["error_message"], token)
    if seq == script.get("garbage_at"):
        return b"MF\x02" + bytes(20)
    if seq == script.get("empty_at"):
        return protocol.encode(protocol.REPLY, seq, [], token)
    y = float("nan") if seq == script.get("nan_at") else script["y"][seq]
    return protocol.encode(protocol.REPLY, seq, [y], token)


def serve(script: dict, record_path: str) -> None:
    script["silent"] = set(script["silent"])
    script["stepped"] = 0
    received = []
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as server:
        server.bind(("127.0.0.1", 0))
        server.settimeout(60.0)
        print(server.getsockname()[1], flush=True)
        while True:
            datagram, client = server.recvfrom(65536)
            received.append(datagram.hex())
            kind, seq, _, values = protocol.decode(datagram)
            answer = reply(script, kind, seq, values)
            if answer is not None:
                server.sendto(answer, client)
            if kind == protocol.CLOSE:
                break
    with open(record_path, "w", encoding="utf-8") as record:
        json.dump(received, record)


if __name__ == "__main__":
    with open(sys.argv[1], encoding="utf-8") as file:
        serve(json.load(file), sys.argv[2])
