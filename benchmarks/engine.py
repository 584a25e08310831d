"""The compiled cycle engine beside the machine's floor and the Python engine, in one run.

Runs, one after another, each for ``--duration`` seconds at ``--rate`` (5 s at 10 kHz,
50 000 deadlines, by default):

1. the floor: a plain C busy-spin loop (``benchmarks/floor.c``, built here with the
   system's C compiler) that only waits for its deadlines, by the runners' rules;
2. ``modelfree run --engine compiled`` and ``--engine python`` on the in-process stage
   (``--plant sim:piezo``, Cao & Tan's MFAPC on the 80 Hz sine);
3. the UDP floor: a plain C loop by the same rules exchanging datagrams of a STEP's size
   with a plain C server that echoes them (``benchmarks/udp_floor.c``), pinned and
   polling as the plant server is: what this machine's scheduling and loopback cost a
   loop over UDP with nothing to compute and a server with nothing to do;
4. ``modelfree run`` with either engine against ``modelfree serve-plant piezo`` over UDP
   (one server for both, warmed up first by an unmeasured 0.5 s session).

Each ``modelfree run`` is a subprocess started as a user starts it, its figures read from
its log's timing summary. With ``--repeat N`` the six loops run N times, one round after
another, and the table gives the median of each figure (on a machine whose load changes
from one 5 s run to the next, so that no loop gets only the quiet or only the busy
moments). Then it checks the targets:

- in-process: missed deadlines of the compiled engine <= 2 x the floor's + 20;
- over UDP: the compiled engine's cycle cost (compute) p50 <= 10 us, and its skipped
  cycles at most a third of the Python engine's. Beside each, the UDP floor's figure;
  a UDP target that the floor itself misses is named as beyond this machine's floor.

The server's watchdog and the runner's lost-plant timeout are set to 2 s, and no run
aborts on missed deadlines, so that a stall of a loaded machine ends no run.

Not a test: the figures depend on the machine and its load (printed at the start and at
the end). Rerun it on a quiet machine, with a CPU for the loop (``--cpu``) and one for
the server (``--server-cpu``, ``--busy-poll``) if the machine has them. On a virtual
machine a sleeping server costs the loop's ``sendto`` its wake-up (about 10 us on the
one this was written on, the C loop's as much as modelfree's); ``--busy-poll`` shows
the cost without it.

Usage::

    python benchmarks/engine.py [--duration 5] [--rate 10000] [--repeat 1] [--busy-poll]
        [--cpu 1 --server-cpu 0] [--priority 50]
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from modelfree.realtime import protocol, read_log
from modelfree.realtime.backends.udp import REPLY_BUDGET

FLOOR_SOURCE = Path(__file__).with_name("floor.c")
UDP_FLOOR_SOURCE = Path(__file__).with_name("udp_floor.c")
RUN = [sys.executable, "-m", "modelfree.cli", "run", "--controller", "mfapc"]
FIGURES = ("missed", "skipped", "unanswered", "p99", "c50")
WARM_UP = 0.5
"""Seconds of an unmeasured session each new plant server answers first: its first
requests are slow (a burst of skipped cycles), and neither engine should meet them."""
PATIENCE = 2.0
"""Seconds the server's watchdog and the runner's lost-plant check wait, so that a stall of
the loaded machine ends no run (neither figure counts in the table)."""


def build(folder: Path, source: Path) -> Path:
    """Compile a benchmark's C program with the system's C compiler (once per folder)."""
    program = folder / source.stem
    if program.exists():
        return program
    compiler = shutil.which("cc") or shutil.which("gcc")
    if compiler is None:
        raise SystemExit("benchmarks/engine.py needs a C compiler (cc or gcc) for the floors")
    subprocess.run([compiler, "-O2", "-o", str(program), str(source)], check=True)
    return program


def placed(cpu: int | None, priority: int | None = None) -> list[str]:
    """The command prefix that pins a C program to ``cpu`` and runs it at SCHED_FIFO
    ``priority``, as ``modelfree run --cpu --priority`` places its loop."""
    prefix = [] if cpu is None else ["taskset", "-c", str(cpu)]
    return prefix + ([] if priority is None else ["chrt", "-f", str(priority)])


def floor(folder: Path, args: argparse.Namespace) -> dict:
    """Build and run the C busy-spin loop; its figures."""
    program = build(folder, FLOOR_SOURCE)
    command = [*placed(args.cpu, args.priority), str(program), f"{args.rate:g}"]
    command.append(f"{args.duration:g}")
    values = _pairs(subprocess.run(command, check=True, capture_output=True, text=True).stdout)
    return {
        "loop": "plain C busy-spin loop (the floor)",
        "missed": int(values["missed"]),
        "skipped": int(values["skipped"]),
        "unanswered": float("nan"),
        "p99": float(values["lateness_p99"]),
        "c50": float("nan"),
    }


def udp_floor(folder: Path, args: argparse.Namespace) -> dict:
    """Build and run the C loop against the C echo server, pinned and polling as the plant
    server is; its figures."""
    program = build(folder, UDP_FLOOR_SOURCE)
    size = str(protocol.HEADER.size + 8)  # a STEP carrying one value
    mode = ["busy"] if args.busy_poll else []
    server = [*placed(args.server_cpu), str(program), "serve", size, *mode]
    proc = subprocess.Popen(server, stdout=subprocess.PIPE, text=True)
    try:
        port = _pairs(proc.stdout.readline())["port"]
        loop = [*placed(args.cpu, args.priority), str(program), "loop", f"{args.rate:g}"]
        loop.append(f"{args.duration:g}")
        loop += [port, size, f"{REPLY_BUDGET!r}"]
        out = subprocess.run(loop, check=True, capture_output=True, text=True)
    finally:
        proc.kill()
        proc.wait()
    values = _pairs(out.stdout)
    return {
        "loop": "plain C loop, plain C echo server over UDP (the UDP floor)",
        "missed": int(values["missed"]),
        "skipped": int(values["skipped"]),
        "unanswered": int(values["unanswered"]),
        "p99": float(values["lateness_p99"]),
        "c50": float(values["cost_p50"]),
    }


def _pairs(line: str) -> dict[str, str]:
    return dict(pair.split("=") for pair in line.split())


def run(label: str, plant: str, engine: str, folder: Path, args: argparse.Namespace) -> dict:
    """One ``modelfree run`` subprocess; its figures from its log."""
    log = folder / f"{engine}-{plant.split(':')[0]}.h5"
    options = ["--plant", plant, "--engine", engine, "--rate", f"{args.rate:g}"]
    options += ["--duration", f"{args.duration:g}", "--log", str(log)]
    options += ["--max-misses", str(cycles_of(args))]  # measure every run to its end
    if args.cpu is not None:
        options += ["--cpu", str(args.cpu)]
    if args.priority is not None:
        options += ["--priority", str(args.priority)]
    if plant.startswith("udp://"):
        options += ["--timeout-periods", str(round(PATIENCE * args.rate))]
    done = subprocess.run([*RUN, *options], capture_output=True, text=True)
    if done.returncode != 0 or not log.exists():
        raise SystemExit(f"{label} failed ({done.returncode}): {done.stderr.strip()}")
    frame = read_log(log)
    if frame.attrs["engine"] != engine:
        raise SystemExit(f"{label}: ran the {frame.attrs['engine']} engine, not {engine}")
    summary = frame.attrs["summary"]
    return {
        "loop": label,
        "missed": summary["missed"],
        "skipped": summary["skipped"],
        "unanswered": summary["unanswered"],
        "p99": 1e6 * summary["lateness_p99"],
        "c50": 1e6 * summary["compute_p50"],
    }


def cycles_of(args: argparse.Namespace) -> int:
    return round(args.rate * args.duration)


def serve(args: argparse.Namespace) -> tuple[subprocess.Popen, int]:
    """``modelfree serve-plant piezo`` sampled at the loop's period, on a free port."""
    options = ["--port", "0", "--plant-param", f"dt={1.0 / args.rate!r}"]
    options += ["--watchdog-ms", str(PATIENCE * 1e3)]
    if args.busy_poll:
        options.append("--busy-poll")
    if args.server_cpu is not None:
        options += ["--cpu", str(args.server_cpu)]
    command = [sys.executable, "-m", "modelfree.cli", "serve-plant", "piezo", *options]
    proc = subprocess.Popen(command, stdout=subprocess.PIPE, text=True)
    match = re.search(r"udp://[\d.]+:(\d+)", proc.stdout.readline())
    if match is None:
        proc.kill()
        raise SystemExit("the plant server did not report its address")
    return proc, int(match.group(1))


def targets(rows: dict) -> list[tuple[str, bool]]:
    """Each target, stated with its figures (and, over UDP, the UDP floor's), and whether
    it is met."""
    floor_missed = rows["floor"]["missed"]
    sim = rows["compiled sim"]["missed"]
    cost, floor_cost = rows["compiled udp"]["c50"], rows["udp floor"]["c50"]
    skipped, python_skipped = rows["compiled udp"]["skipped"], rows["python udp"]["skipped"]
    floor_skipped = rows["udp floor"]["skipped"]
    return [
        (
            f"in-process: compiled missed {sim:.0f} <= 2 x floor {floor_missed:.0f} + 20 "
            f"= {2 * floor_missed + 20:.0f}",
            sim <= 2 * floor_missed + 20,
        ),
        (
            f"UDP: compiled cycle cost p50 {cost:.1f} us <= 10 us "
            f"(the UDP floor's: {floor_cost:.1f} us)",
            cost <= 10.0,
        ),
        (
            f"UDP: compiled skipped {skipped:.0f} <= Python skipped {python_skipped:.0f} / 3 "
            f"= {python_skipped / 3:.0f} (the UDP floor's: {floor_skipped:.0f})",
            skipped <= python_skipped / 3,
        ),
    ]


def beyond_the_floor(rows: dict) -> list[str]:
    """The UDP targets that the UDP floor itself misses on this machine, in words."""
    floor_row, python_skipped = rows["udp floor"], rows["python udp"]["skipped"]
    notes = []
    if floor_row["c50"] > 10.0:
        notes.append(f"the UDP floor's cycle cost p50 ({floor_row['c50']:.1f} us) is over 10 us")
    if floor_row["skipped"] > python_skipped / 3:
        notes.append(
            f"the UDP floor skips {floor_row['skipped']:.0f} cycles, more than a third of the "
            f"Python engine's ({python_skipped / 3:.0f})"
        )
    return notes


def round_of_runs(folder: Path, args: argparse.Namespace) -> dict[str, dict]:
    """The six loops once: the floor, each engine in-process, the UDP floor, each engine
    over UDP."""
    rows = {"floor": floor(folder, args)}
    for engine in ("compiled", "python"):
        label = f"modelfree run --engine {engine}, in-process sim:piezo"
        rows[f"{engine} sim"] = run(label, "sim:piezo", engine, folder, args)
    rows["udp floor"] = udp_floor(folder, args)
    proc, port = serve(args)
    try:
        warm = argparse.Namespace(**{**vars(args), "duration": WARM_UP})
        run("warm-up", f"udp://127.0.0.1:{port}", "python", folder, warm)
        for engine in ("compiled", "python"):
            label = f"modelfree run --engine {engine}, UDP plant server"
            rows[f"{engine} udp"] = run(label, f"udp://127.0.0.1:{port}", engine, folder, args)
    finally:
        proc.kill()
        proc.wait()
    return rows


def medians(rounds: list[dict[str, dict]]) -> dict[str, dict]:
    """Each loop's figures, the median over the rounds."""
    return {
        name: {
            "loop": row["loop"],
            **{key: float(np.median([r[name][key] for r in rounds])) for key in FIGURES},
        }
        for name, row in rounds[0].items()
    }


def main() -> None:
    """Parse the options, run the rounds, print the table and the targets."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--duration", type=float, default=5.0, help="seconds per loop")
    parser.add_argument("--rate", type=float, default=10_000.0, help="loop rate, Hz")
    parser.add_argument("--repeat", type=int, default=1, help="rounds of the six loops")
    parser.add_argument("--cpu", type=int, default=None, help="pin the loops to this CPU")
    parser.add_argument("--server-cpu", type=int, default=None, help="pin the server to this CPU")
    parser.add_argument("--priority", type=int, default=None, help="SCHED_FIFO for the runs")
    parser.add_argument("--busy-poll", action="store_true", help="the server spins on its socket")
    args = parser.parse_args()
    print(f"load average before: {_load()}, {os.cpu_count()} CPUs")
    with tempfile.TemporaryDirectory() as name:
        rounds = [round_of_runs(Path(name), args) for _ in range(args.repeat)]
    print(f"load average after: {_load()}")
    rows = medians(rounds)
    cycles = cycles_of(args)
    each = "" if args.repeat == 1 else f", the median of {args.repeat} rounds"
    print(f"\n{args.duration:g} s at {args.rate:g} Hz ({cycles} deadlines) each{each}\n")
    print(
        "| loop | missed deadlines | skipped | of which unanswered | lateness p99 (us) "
        "| cycle cost p50 (us) |"
    )
    print("|---|---|---|---|---|---|")
    for row in rows.values():
        unanswered, cost = _figure(row["unanswered"], ".0f"), _figure(row["c50"], ".1f")
        print(
            f"| {row['loop']} | {row['missed']:.0f} | {row['skipped']:.0f} | {unanswered} "
            f"| {row['p99']:.1f} | {cost} |"
        )
    print()
    for text, met in targets(rows):
        print(f"{'met   ' if met else 'MISSED'} {text}")
    for note in beyond_the_floor(rows):
        print(f"beyond this machine's floor: {note}")


def _figure(value: float, spec: str) -> str:
    return "-" if value != value else format(value, spec)


def _load() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


if __name__ == "__main__":
    main()
