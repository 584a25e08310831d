"""``modelfree run``: close a loop in real time against a simulated, served or real plant.

Plants: ``sim:NAME`` (in-process), ``udp://HOST:PORT`` (``modelfree serve-plant``),
``daq://DEVICE`` (NI-DAQmx, ``pip install 'modelfree[daq]'``). Options may also
come from a TOML file (``modelfree run config.toml``), whose keys are the names
in :data:`OPTIONS`: the long option names with underscores, and the tables
``controller_params`` and ``plant_params`` for ``--param`` and ``--plant-param``.
Options given on the command line win; ``--param`` / ``--plant-param`` override
the table's keys one by one. The exit codes are :data:`EXIT_CODES`::

    controller = "mfapc"
    plant = "udp://127.0.0.1:9000"
    reference = "sine:80"
    rate = 10000
    duration = 5
    log = "run.h5"
    [controller_params]
    lam = 0.3
"""

from __future__ import annotations

import argparse
import contextlib
import sys
import warnings
from pathlib import Path
from typing import Any

from modelfree.cli import _run_checks
from modelfree.cli._options import Option, OptionTable, Resolved
from modelfree.cli.scope import DEFAULT_PORT
from modelfree.config import CONTROLLERS
from modelfree.realtime.backends.daq import WATCHDOG_TIMEOUT
from modelfree.response import ENGINES

CANNOT_START = 3
"""Exit code when the plant cannot be opened: nothing was sent, no file written."""
EXIT_CODES = (
    (0, "the run completed"),
    (
        1,
        "the run stopped on a fault (controller fault, bad measurement, plant lost, "
        "aborted after missed deadlines, error); the safe output was sent and the log closed",
    ),
    (2, "bad input: nothing was run and no file written"),
    (
        CANNOT_START,
        "the plant could not be opened (no plant server answers, it is busy with another "
        "client, or the DAQ refused to start): nothing was sent, no file written",
    ),
    (129, "stopped by SIGHUP"),
    (130, "stopped by SIGINT (Ctrl-C)"),
    (143, "stopped by SIGTERM"),
)
"""``modelfree run``'s exit codes; after a signal the run ends like any other stop: the safe
output sent, the rows already run in the log with its status, one line on stderr."""

_DAQ = "NI-DAQmx (daq://DEVICE)"
_SCOPE = "live scope (pip install 'modelfree[scope]')"
OPTIONS = OptionTable(
    Option(
        "controller",
        str,
        "mfapc",
        f"{', '.join(CONTROLLERS)}, or module:Class / file.py:Class",
        metavar="NAME",
    ),
    Option("controller_params", dict, {}, "controller argument, repeatable", flag="--param"),
    Option(
        "plant",
        str,
        "sim:piezo",
        "sim:NAME (a plant name or import path), udp://HOST:PORT or daq://DEVICE",
        metavar="URL",
    ),
    Option("plant_params", dict, {}, "sim plant argument, repeatable", flag="--plant-param"),
    Option(
        "reference",
        str,
        "sine:80",
        "sine[:f], square[:f], step[:a] or kind:key=value,...",
        metavar="SPEC",
    ),
    Option("rate", float, 10_000.0, "loop rate, Hz"),
    Option("duration", float, 5.0, "seconds"),
    Option(
        "log",
        str,
        None,
        "log to write, by extension: .h5 or .hdf5 (HDF5), .csv, or .parquet (a folder; "
        "needs the parquet extra)",
        metavar="FILE",
    ),
    Option("seed", int, 0, "plant noise seed, also sent to a plant server"),
    Option(
        "output_limits",
        str,
        None,
        "clamp of the output, also given to the controller so it learns the applied input",
        shown="the controller's limits",
        metavar="LO,HI",
        file_types=(str, list),
    ),
    Option(
        "compiled",
        bool,
        True,
        "step the controller with its compiled twin, or with --no-compiled the Python class",
    ),
    Option(
        "engine",
        str,
        "auto",
        "compiled: the whole cycle in one numba loop, Python supervising; python: the cycle "
        "in the interpreter; auto: compiled wherever the controller and the plant allow (the "
        "run says which ran and why)",
        choices=ENGINES,
    ),
    Option("slew_rate", float, None, "largest |du/dt|, input units per second", shown="none"),
    Option("safe_output", float, 0.0, "output sent on every exit"),
    Option("max_misses", int, 100, "abort after this many consecutive missed deadlines"),
    Option(
        "timeout_periods",
        int,
        None,
        "lost plant after this many cycles without a reply",
        shown="100 ms worth",
    ),
    Option("cpu", int, None, "pin the process to this CPU"),
    Option("priority", int, None, "SCHED_FIFO priority 1-99, needs privileges"),
    Option("ao", str, "ao1", "analog output channel, as Cao & Tan wire it", group=_DAQ),
    Option("ai", str, "ai6", "analog input channel, as Cao & Tan wire it", group=_DAQ),
    Option("um_per_volt", float, 300.0, "sensor scale, um/V, of a KEYENCE LK-H020", group=_DAQ),
    Option("um_offset", float, 0.0, "sensor offset, um", group=_DAQ),
    Option("amp_gain", float, 15.0, "amplifier voltage gain", group=_DAQ),
    Option(
        "daq_timing",
        str,
        "auto",
        "hw: hardware-timed single point; on-demand: software-timed; auto: hw where the "
        "device allows it",
        choices=("auto", "hw", "on-demand"),
        group=_DAQ,
    ),
    Option(
        "daq_watchdog",
        float,
        WATCHDOG_TIMEOUT,
        "watchdog timeout, s, where the device offers one: the safe output after it; 0: none",
        group=_DAQ,
    ),
    Option(
        "strict",
        bool,
        False,
        "refuse, rather than warn, when --rate exceeds what on-demand DAQ I/O sustains",
        group=_DAQ,
    ),
    Option(
        "scope",
        bool,
        False,
        "serve a live scope of the loop on 127.0.0.1 and print its URL; if it cannot start, "
        "the loop runs without it",
        group=_SCOPE,
    ),
    Option("scope_port", int, DEFAULT_PORT, "TCP port of the scope; 0: any free", group=_SCOPE),
    Option("scope_window", float, 2.0, "seconds of traces the scope shows", group=_SCOPE),
)
"""The options of ``run``; a config file may set each of them, by name."""


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``run`` subcommand."""
    parser = subparsers.add_parser(
        "run",
        help="run a controller in real time against sim:NAME, udp://HOST:PORT or daq://DEVICE",
        description=__doc__.split("\n\n")[0],
        epilog=_epilog(),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "config", nargs="?", help="TOML file with the options below (command line wins)"
    )
    OPTIONS.add_to(parser)
    parser.set_defaults(func=run)


def _epilog() -> str:
    """The exit codes as ``run --help`` lists them."""
    import textwrap

    lines = ["exit codes:"]
    for code, meaning in EXIT_CODES:
        lines.append(
            textwrap.fill(meaning, 78, initial_indent=f"  {code:<4} ", subsequent_indent=" " * 7)
        )
    return "\n".join(lines)


def resolve_options(args: argparse.Namespace) -> Resolved:
    """Merge command line, TOML file and defaults (in that order of precedence)."""
    from_file = OPTIONS.read_file(args.config, "config file") if args.config else {}
    return OPTIONS.resolve(args, from_file, source=args.config)


def make_backend(options: Resolved) -> Any:
    """Build the backend named by ``options['plant']``."""
    url, rate = str(options["plant"]), float(options["rate"])
    if url.startswith("sim:"):
        from modelfree.config import build_plant
        from modelfree.realtime import SimBackend

        plant = build_plant(url[4:], **options["plant_params"])
        _run_checks.check_plant_rate(url, float(plant.dt), rate)
        return SimBackend(plant, seed=options["seed"])
    if url.startswith("udp://"):
        from modelfree.realtime import UDPBackend

        host, port = _run_checks.udp_address(url, options.where("plant"))
        return UDPBackend(
            host,
            port,
            period=1.0 / rate,
            lost_after=options["timeout_periods"],
            seed=options["seed"],
        )
    if url.startswith("daq://"):
        return _daq_backend(url[6:], options)
    raise ValueError(f"--plant={url!r}: use sim:NAME, udp://HOST:PORT or daq://DEVICE")


def _daq_backend(device: str, options: Resolved) -> Any:
    from modelfree.cli import _checks
    from modelfree.cli.daq import check_run_rate
    from modelfree.realtime.backends.daq import DAQBackend

    if not device:
        raise ValueError("--plant=daq:// needs a device name, e.g. daq://Dev1")
    _checks.number(options.where("daq_watchdog"), options["daq_watchdog"], low=0.0)
    try:
        backend = DAQBackend(
            device,
            options["ao"],
            options["ai"],
            rate=float(options["rate"]),
            um_per_volt=options["um_per_volt"],
            um_offset=options["um_offset"],
            amp_gain=options["amp_gain"],
            timing=options["daq_timing"],
            safe_output=float(options["safe_output"]),
            watchdog=options["daq_watchdog"] or None,
        )
    except ImportError as error:
        from modelfree.cli import CLIError

        raise CLIError(str(error)) from None
    check_run_rate(backend, float(options["rate"]), options["strict"], options.where("rate"))
    return backend


def _settings(options: Resolved, controller: Any) -> Any:
    from modelfree.realtime import RunnerSettings

    limits = _run_checks.limits(options)
    if limits is None:
        params = getattr(controller, "params", None)
        limits = getattr(params, "output_limits", (None, None))
    return RunnerSettings(
        rate=float(options["rate"]),
        output_limits=limits,
        slew_rate=options["slew_rate"],
        safe_output=float(options["safe_output"]),
        max_consecutive_misses=options["max_misses"],
        cpu=options["cpu"],
        priority=options["priority"],
    )


def _compiled_twin(controller: Any) -> Any:
    """The controller's compiled per-call twin (same results, a fraction of the time).

    Compiled (or loaded from numba's cache) here, before the loop starts, by one
    throw-away step; controllers without a compiled step are returned as they are.
    """
    from modelfree import kernels

    try:
        twin = kernels.fast(controller)
    except ValueError:
        return controller
    with contextlib.suppress(ValueError):  # compiled either way; the loop meets the error
        twin.step(0.0, 0.0)
    twin.reset()
    return twin


def run(args: argparse.Namespace) -> int:
    """Build everything, run the loop, print the metrics, the timing and how it ended.

    SIGINT, SIGTERM and SIGHUP become a stop request from here on: one arriving while
    the controller compiles stops the run before the plant is opened.
    """
    from modelfree.realtime import StopRequest

    stop = StopRequest()
    with stop.signals():
        return _run(args, stop)


def _run(args: argparse.Namespace, stop: Any) -> int:
    from modelfree.config import build_controller, check_sampling, parse_reference
    from modelfree.realtime import PlantBusyError, PlantLostError, run_loop
    from modelfree.realtime.backends.daqmx import DAQUnavailableError

    options = resolve_options(args)
    _run_checks.check_options(options)
    if options["scope"]:
        _check_scope(options)
    cycles = _run_checks.cycles(options)
    controller_params = dict(options["controller_params"])
    if str(options["controller"]).lower() in ("pid", "expert-pid"):
        controller_params.setdefault("dt", 1.0 / float(options["rate"]))
    limits = _run_checks.limits(options)
    if limits is not None:  # the controller clamps too, so it stores the input applied
        controller_params.setdefault("output_limits", limits)
    controller = build_controller(options["controller"], **controller_params)
    if options["compiled"]:
        controller = _compiled_twin(controller)
    reference = parse_reference(options["reference"])
    check_sampling(options["reference"], reference, 1.0 / float(options["rate"]))
    settings = _settings(options, controller)
    _run_checks.check_safe_output(settings)
    backend = make_backend(options)
    _check_engine(options, controller, backend)
    extra = {"options": dict(options)}
    scope = _start_scope(options, controller) if options["scope"] else None
    try:
        result = run_loop(
            controller,
            backend,
            reference,
            cycles=cycles,
            settings=settings,
            log=options["log"],
            extra=extra,
            stop=stop,
            telemetry=scope.ring if scope is not None else None,
            engine=options["engine"],
        )
    except (PlantBusyError, PlantLostError, DAQUnavailableError) as error:  # open: nothing ran
        print(f"modelfree run: cannot start: {error}", file=sys.stderr)
        return CANNOT_START
    except Exception as error:
        result = getattr(error, "run_result", None)
        if result is None:
            raise
    finally:
        if scope is not None:
            scope.stop()
    report(result, options)
    if not result.ok:
        print(stopped_line(result), file=sys.stderr)
    return result.exit_code


def _check_engine(options: Resolved, controller: Any, backend: Any) -> None:
    """Refuse ``--engine compiled`` for a loop the compiled engine cannot run, saying why."""
    from modelfree.realtime.engine import compiled_unsupported

    problem = options["engine"] == "compiled" and compiled_unsupported(controller, backend)
    if problem:
        raise ValueError(f"{options.where('engine')}=compiled cannot run this loop: {problem}")


def _check_scope(options: Resolved) -> None:
    """Refuse a bad scope port or window, or a scope without Bokeh, before anything runs."""
    from modelfree.cli import CLIError, _checks
    from modelfree.cli.scope import check_port
    from modelfree.scope import ScopeError
    from modelfree.scope.server import require_bokeh

    check_port(options["scope_port"], options.where("scope_port"))
    _checks.number(options.where("scope_window"), options["scope_window"], positive=True)
    try:
        require_bokeh()
    except ScopeError as error:
        raise CLIError(f"{options.where('scope')}: {error}") from None


def _start_scope(options: Resolved, controller: Any) -> Any:
    """Start the live scope and print its URL; warn and return ``None`` if it cannot start."""
    from modelfree.realtime.telemetry import TelemetryRing
    from modelfree.scope import ScopeConfig, ScopeError, ScopeProcess

    rate = float(options["rate"])
    title = f"{options['controller']} on {options['plant']}, {options['reference']}, {rate:g} Hz"
    config = ScopeConfig(
        title, rate=rate, window=options["scope_window"], has_phi=hasattr(controller, "phi")
    )
    ring = TelemetryRing(shared=True)
    scope = ScopeProcess(ring, config, options["scope_port"], avoid_cpu=options["cpu"])
    try:
        print(f"scope: {scope.start()}", flush=True)
    except ScopeError as error:
        warnings.warn(
            f"scope not started: {error}; the loop runs without it", RuntimeWarning, stacklevel=2
        )
        return None
    finally:
        ring.unlink()  # the server has mapped it, or is gone
    return scope


def stopped_line(result: Any) -> str:
    """The one line saying how a run stopped: why, the safe output, the log."""
    record = result.shutdown
    safe = f"safe output {record['safe_output']:g}"
    if not record["opened"]:
        safe = "nothing was sent to the plant"
    elif record["confirmed"]:
        counted = record["plant_cycles"]
        safe += " applied" + ("" if counted is None else f" (the plant counted {counted} cycles)")
    elif record["sent"]:
        safe += " sent"
    else:
        safe += f" NOT confirmed: {record['problem']}"
    log = "" if result.log_path is None else f"; log {result.log_path}: {record['log_rows']} rows"
    missing = f" ({record['missing_reason']})" if record["missing_rows"] else ""
    return f"modelfree run: stopped: {result.status}: {result.message}; {safe}{log}{missing}"


SKIPPED_WARNING = 0.1
"""Fraction of the cycles skipped above which ``modelfree run`` warns that the rate was not kept."""


def skipped_warning(summary: Any, rate: float) -> str | None:
    """The warning line of a run that skipped more than :data:`SKIPPED_WARNING` of its cycles.

    A run can complete while holding the input through most of its cycles (a USB-like
    round trip at 10 kHz answers a cycle in a few hundred); its tracking figures then
    score only the few cycles that ran, so the run says so rather than pass in silence.
    """
    total = summary.cycles + summary.skipped
    if total == 0 or summary.skipped <= SKIPPED_WARNING * total:
        return None
    cause = (
        f"{summary.unanswered} got no measurement in time"
        if summary.unanswered
        else "their deadlines passed during overruns"
    )
    return (
        f"modelfree run: warning: {summary.skipped} of {total} cycles "
        f"({summary.skipped / total:.0%}) were skipped, the input held ({cause}): the loop did "
        f"not keep {rate:g} Hz; a lower --rate, or a faster link to the plant"
    )


def report(result: Any, options: Resolved) -> None:
    """Print tracking metrics (executed cycles) and the timing summary of a run."""
    from modelfree import metrics

    print(
        f"{options['controller']} on {options['plant']}, reference {options['reference']}, "
        f"{options['rate']:g} Hz: {result.status}"
    )
    print(f"engine: {result.engine} ({result.engine.reason})")
    executed = result.skipped == 0
    if executed.any():
        r, y = result.r[executed], result.y[executed]
        shown = len(result.k)
        span = "" if result.k[0] == 0 else f" (the last {shown} cycles; the log has them all)"
        print(
            f"tracking: RMSE {metrics.rmse(r, y):.4f}  ME {metrics.me(r, y):.4f}  "
            f"RRMSE {metrics.rrmse(r, y):.3f} %{span}"
        )
    if len(result.k):
        print(result.summary.format())
    warning = skipped_warning(result.summary, float(options["rate"]))
    if result.ok and warning is not None:  # a stopped run's own line says why it stopped
        print(warning, file=sys.stderr)
    if any(result.limiter.values()):
        print(f"limited by the runner: {result.limiter}")
    if result.log_path is not None:
        print(f"log: {Path(result.log_path)}")
