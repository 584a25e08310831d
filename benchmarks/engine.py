"""The compiled cycle engine beside the machine's floor and the Python engine, in one run.

Runs, one after another, each for ``--duration`` seconds at ``--rate`` (5 s at 10 kHz,
50 000 deadlines, by default):

1. the floor: a plain C busy-spin loop (``benchmarks/floor.c``, built here with the
   system's C compiler) that only waits for its deadlines, by the runners' rules;
2. ``modelfree run --engine compiled`` and ``--engine python`` on the in-process stage
   (``--plant sim:piezo``, Cao & Tan's MFAPC on the 80 Hz sine);
3. the same two against ``modelfree serve-plant piezo`` over UDP (one server for both).

Each ``modelfree run`` is a subprocess started as a user starts it, its figures read from
its log's timing summary. With ``--repeat N`` the five loops run N times, one round after
another, and the table gives the median of each figure (on a machine whose load changes
from one 5 s run to the next, so that no loop gets only the quiet or only the busy
moments). Then it checks the targets:

- in-process: missed deadlines of the compiled engine <= 2 x the floor's + 20;
- over UDP: the compiled engine's cycle cost (compute) p50 <= 10 us, and its skipped
  cycles at most a third of the Python engine's.

The server's watchdog and the runner's lost-plant timeout are set to 2 s, and no run
aborts on missed deadlines, so that a stall of a loaded machine ends no run.

Not a test: the figures depend on the machine and its load (printed at the start and at
the end). Rerun it on a quiet machine, with a CPU for the loop (``--cpu``) and one for
the server (``--server-cpu``, ``--busy-poll``) if the machine has them. On a virtual
machine a sleeping server costs the loop's ``sendto`` its wake-up (about 10 us on the
one this was written on); ``--busy-poll`` shows the cost without it.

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

from modelfree.realtime import read_log

FLOOR_SOURCE = Path(__file__).with_name("floor.c")
RUN = [sys.executable, "-m", "modelfree.cli", "run", "--controller", "mfapc"]
FIGURES = ("missed", "skipped", "unanswered", "p99", "c50")
PATIENCE = 2.0
"""Seconds the server's watchdog and the runner's lost-plant check wait, so that a stall of
the loaded machine ends no run (neither figure counts in the table)."""


def floor(folder: Path, rate: float, duration: float, cpu: int | None) -> dict:
    """Build and run the C busy-spin loop; its figures."""
    compiler = shutil.which("cc") or shutil.which("gcc")
    if compiler is None:
        raise SystemExit("benchmarks/engine.py needs a C compiler (cc or gcc) for the floor")
    program = folder / "floor"
    subprocess.run([compiler, "-O2", "-o", str(program), str(FLOOR_SOURCE)], check=True)
    pinned = [] if cpu is None else ["taskset", "-c", str(cpu)]
    out = subprocess.run(
        [*pinned, str(program), f"{rate:g}", f"{duration:g}"],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    values = dict(pair.split("=") for pair in out.split())
    return {
        "loop": "plain C busy-spin loop (the floor)",
        "missed": int(values["missed"]),
        "skipped": int(values["skipped"]),
        "unanswered": float("nan"),
        "p99": float(values["lateness_p99"]),
        "c50": float("nan"),
    }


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
    """Each target, stated with its figures, and whether it is met."""
    floor_missed = rows["floor"]["missed"]
    sim = rows["compiled sim"]["missed"]
    cost = rows["compiled udp"]["c50"]
    skipped, python_skipped = rows["compiled udp"]["skipped"], rows["python udp"]["skipped"]
    return [
        (
            f"in-process: compiled missed {sim:.0f} <= 2 x floor {floor_missed:.0f} + 20 "
            f"= {2 * floor_missed + 20:.0f}",
            sim <= 2 * floor_missed + 20,
        ),
        (f"UDP: compiled cycle cost p50 {cost:.1f} us <= 10 us", cost <= 10.0),
        (
            f"UDP: compiled skipped {skipped:.0f} <= Python skipped {python_skipped:.0f} / 3 "
            f"= {python_skipped / 3:.0f}",
            skipped <= python_skipped / 3,
        ),
    ]


def round_of_runs(folder: Path, args: argparse.Namespace) -> dict[str, dict]:
    """The five loops once: the floor, then each engine in-process and over UDP."""
    rows = {"floor": floor(folder, args.rate, args.duration, args.cpu)}
    for engine in ("compiled", "python"):
        label = f"modelfree run --engine {engine}, in-process sim:piezo"
        rows[f"{engine} sim"] = run(label, "sim:piezo", engine, folder, args)
    proc, port = serve(args)
    try:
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
    parser.add_argument("--repeat", type=int, default=1, help="rounds of the five loops")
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


def _figure(value: float, spec: str) -> str:
    return "-" if value != value else format(value, spec)


def _load() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


if __name__ == "__main__":
    main()
