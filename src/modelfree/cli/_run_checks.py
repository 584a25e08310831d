"""The checks of ``modelfree run``'s options, made before anything is built or opened.

Each raises one ``ValueError`` line naming the option (or the config file's key), its
value and what is allowed, so a bad input leaves no file and touches no plant.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from modelfree.cli._options import Resolved


def limits(options: Resolved) -> tuple[float, float] | None:
    """``output_limits`` (``"LO,HI"`` or a TOML array) as a pair of floats, or ``None``."""
    text = options["output_limits"]
    if text is None:
        return None
    parts = str(text).strip("()[] ").split(",") if not isinstance(text, list) else text
    try:
        lo, hi = (float(part) for part in parts)
    except (TypeError, ValueError):
        where = options.where("output_limits")
        raise ValueError(f"{where}={text!r} must be LO,HI, e.g. 0,120") from None
    return lo, hi


def udp_address(url: str, where: str) -> tuple[str, int]:
    """``udp://HOST:PORT`` as ``(host, port)``; the port 1-65535, the host an IPv4 one."""
    import socket

    host, _, port = url[len("udp://") :].rpartition(":")
    if not host or not port.isdigit():
        raise ValueError(f"{where}={url!r} must look like udp://HOST:PORT")
    if not 1 <= int(port) <= 65535:
        raise ValueError(f"{where}={url!r}: port {int(port)} must lie in 1..65535")
    try:
        socket.getaddrinfo(host, int(port), socket.AF_INET, socket.SOCK_DGRAM)
    except (OSError, UnicodeError):
        raise ValueError(f"{where}={url!r}: {host!r} is not an IPv4 host name or address") from None
    return host, int(port)


def check_plant_rate(url: str, dt: float, rate: float) -> None:
    """Refuse a simulated plant whose sample time is not the loop period.

    An emulated plant advances one ``dt`` per cycle, so at another rate its time
    and the reference's would drift apart.
    """
    if abs(rate * dt - 1.0) > 1e-9:
        raise ValueError(
            f"--rate={rate:g} Hz does not match the plant {url}: it advances dt={dt:g} s per "
            f"cycle, so run it at --rate {1.0 / dt:g} (or set its dt with --plant-param dt=...)"
        )


def cycles(options: Resolved) -> int:
    """The run's cycle count, refused beyond :data:`~modelfree.realtime.settings.MAX_CYCLES`."""
    from modelfree.realtime import MAX_CYCLES

    duration, rate = float(options["duration"]), float(options["rate"])
    if not 0 < duration < math.inf or not 0 < rate < math.inf:
        raise ValueError(
            f"{options.where('duration')}={duration!r} and {options.where('rate')}={rate!r} "
            "must both be > 0 and finite"
        )
    cycles = duration * rate
    if cycles > MAX_CYCLES:
        raise ValueError(
            f"{options.where('duration')}={duration:g} s at {options.where('rate')}={rate:g} Hz "
            f"is {cycles:.3g} cycles; a run has at most {MAX_CYCLES:.0e} "
            f"({MAX_CYCLES / rate:.4g} s at this rate)"
        )
    return max(1, round(cycles))


def check_options(options: Resolved) -> None:
    """Refuse bad values before anything is built or opened; messages name their source."""
    from modelfree.cli import _checks

    where = options.where
    _checks.seed(options["seed"], where("seed"))
    _checks.cpu(options["cpu"], where("cpu"))
    _checks.priority(options["priority"], where("priority"))
    if options["timeout_periods"] is not None and options["timeout_periods"] < 1:
        raise ValueError(
            f"{where('timeout_periods')}={options['timeout_periods']!r} must be an integer >= 1"
        )
    if options["engine"] == "compiled" and not options["compiled"]:
        off = "--no-compiled" if where("compiled") == "--compiled" else where("compiled")
        raise ValueError(
            f"{where('engine')}=compiled needs the controller's compiled twin, which {off} "
            "turns off"
        )
    if options["max_misses"] < 1:
        raise ValueError(f"{where('max_misses')}={options['max_misses']!r} must be an integer >= 1")
    if options["um_per_volt"] == 0:
        raise ValueError(f"{where('um_per_volt')}=0 must be a non-zero sensor scale (um per V)")
    _checks.number(where("amp_gain"), options["amp_gain"], positive=True)
    if not math.isfinite(options["safe_output"]):
        raise ValueError(f"{where('safe_output')}={options['safe_output']!r} must be finite")
    if options["output_limits"] is not None:
        _check_limits(options)
    if options["slew_rate"] is not None:
        _checks.number(where("slew_rate"), options["slew_rate"], positive=True)
    if str(options["plant"]).startswith("udp://"):
        from modelfree.realtime.protocol import MAX_EXACT_SEED

        udp_address(str(options["plant"]), where("plant"))
        if options["seed"] > MAX_EXACT_SEED:
            raise ValueError(
                f"{where('seed')}={options['seed']!r} must be at most 2**53 with a plant server, "
                "which receives it as a float64"
            )
    if options["log"] is not None:
        _check_log(str(options["log"]), where("log"), cycles(options))


def _check_limits(options: Resolved) -> None:
    lo, hi = limits(options)
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise ValueError(
            f"{options.where('output_limits')}={options['output_limits']!r} must be two finite "
            "numbers LO < HI, e.g. 0,120"
        )


def _check_log(path: str, where: str, cycles: int) -> None:
    """Refuse a log of no known format, one that cannot be written, or one that replaces data.

    An existing log is only replaced if modelfree wrote it (its metadata says so), so
    a typo cannot overwrite other data. The disk must have room for the whole run.
    """
    from modelfree.cli import _checks
    from modelfree.realtime.log import is_log, log_format

    try:
        kind = log_format(path, where)
    except ImportError as error:
        from modelfree.cli import CLIError

        raise CLIError(f"{where} {path!r}: {error}") from None
    if kind != "parquet" or not Path(path).is_dir():
        _checks.out_file(path, where)
    if Path(path).exists() and not is_log(path):
        raise ValueError(
            f"{where} {path!r} exists and is not a modelfree run log; not overwriting it"
        )
    _check_disk_room(path, where, cycles * LOG_BYTES_PER_ROW[kind])


def _check_disk_room(path: str, where: str, needed: int) -> None:
    """Refuse a log the disk has no room for, before the run starts."""
    import shutil

    folder = Path(path).absolute().parent
    free = shutil.disk_usage(folder).free
    if needed > free:
        raise ValueError(
            f"{where} {path!r}: the run writes about {needed / 1e9:.3g} GB of log, but "
            f"{folder} has {free / 1e9:.3g} GB free; shorten --duration or log elsewhere"
        )


LOG_BYTES_PER_ROW = {"hdf5": 66, "csv": 160, "parquet": 70}
"""About how many bytes a row takes in each log format (checked against the free disk)."""


def check_safe_output(settings: Any) -> None:
    lo, hi = settings.output_limits
    safe = settings.safe_output
    if (lo is not None and safe < lo) or (hi is not None and safe > hi):
        raise ValueError(
            f"--safe-output={safe:g}, sent to the plant on exit, must lie within the output "
            f"limits [{lo}, {hi}]"
        )
