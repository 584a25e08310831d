"""``modelfree serve-plant``: run a simulated plant as a UDP server, one session at a time."""

from __future__ import annotations

import argparse
import math
import sys
import textwrap
from typing import Any

from modelfree.cli._options import Option, OptionTable, Resolved
from modelfree.realtime import latency
from modelfree.realtime.latency import DEFAULT_SHAPE, PROFILES, LatencyModel

LATENCY = "reply latency (see 'latency model' below)"
OPTIONS = OptionTable(
    Option("host", str, "127.0.0.1", "address to bind; any but loopback warns", metavar="ADDRESS"),
    Option("port", int, 9000, "UDP port, 0-65535; 0 picks a free one"),
    Option(
        "latency_profile",
        str,
        None,
        "delay the replies as a DAQ of this class would (figures below)",
        shown="none",
        choices=tuple(PROFILES),
        group=LATENCY,
    ),
    Option(
        "latency_us",
        float,
        None,
        "fixed part of each STEP or HOLD reply's delay, us: finite, >= 0, and with "
        "--jitter-us below 1e6 (1 s)",
        shown="the profile's, else 0",
        group=LATENCY,
    ),
    Option(
        "jitter_us",
        float,
        None,
        "median of the delay's random (lognormal) part, us: finite, >= 0; 0 for none",
        shown="the profile's, else 0",
        group=LATENCY,
    ),
    Option(
        "jitter_shape",
        float,
        None,
        "spread of the random part, the standard deviation of its log, in (0, 3]: its "
        "p99 is exp(2.326 x shape) times its median",
        shown=f"the profile's, else {DEFAULT_SHAPE:g}",
        group=LATENCY,
    ),
    Option("drop_rate", float, 0.0, "probability in [0, 1] of not replying to a STEP or HOLD"),
    Option(
        "seed",
        int,
        0,
        "plant noise seed for a RESET without one (the delays use their own stream of the "
        "session's seed), and the drops' seed",
    ),
    Option(
        "plant_params",
        dict,
        {},
        "plant constructor argument, repeatable, e.g. noise_std=0.02",
        flag="--plant-param",
    ),
    Option(
        "watchdog_ms",
        float,
        None,
        "end a session that sends no STEP or HOLD for this long and apply --safe-output; "
        "longer than the plant's sample period",
        shown="100, or ten sample periods if longer",
    ),
    Option("safe_output", float, 0.0, "input the watchdog applies (every input of the plant)"),
    Option(
        "busy_poll",
        bool,
        False,
        "spin on the socket instead of sleeping: a whole CPU busy, so pin it with --cpu",
    ),
    Option("cpu", int, None, "pin the server to this CPU"),
    Option("priority", int, None, "SCHED_FIFO priority 1-99, needs privileges"),
)
"""The options of ``serve-plant``."""

EPILOG = """\
security model:
  The server serves one client session at a time. A RESET opens the session,
  bound to the client's address and a random token that every later request
  must carry; requests from anyone else are refused ("busy") and change
  nothing, replayed or out-of-sequence requests are refused and counted, and
  one HOLD spans at most one second of samples. What it does not protect
  against: UDP is unauthenticated and the token is no secret from root or
  from the client's own user; it proves only that a request comes from the
  client that saw the RESET reply. Any process that can reach the port can
  RESET an idle server and drive the plant. It binds loopback (127.0.0.1) by
  default and warns when bound to any other address, which exposes the plant
  to every host that can reach it.

watchdog:
  Like a hardware watchdog timer: a session that sends no STEP or HOLD for
  --watchdog-ms ends, and the plant's input is set to --safe-output, so a
  client killed mid-run leaves the plant at a safe input.

latency model:
  Each STEP or HOLD reply is released d = latency + jitter * exp(shape * z)
  microseconds after the request was read (z standard normal, from the
  session's seed; d capped at 1 s), and never before the reply to an earlier
  request. The request is served at once, so a reply later than the client's
  budget (0.75 period) makes it skip the cycle and hold the input, as with a
  slow DAQ. RESET, CLOSE and ERROR replies are not delayed. The watchdog
  watches requests, not replies: latency never trips it, and a silent client
  is caught after --watchdog-ms whatever the latency.
{profiles}

exit codes:
  0    stopped by SIGINT (Ctrl-C), SIGTERM or SIGHUP, an open session ended
       at --safe-output
  2    bad input: nothing served
"""


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``serve-plant`` subcommand."""
    parser = subparsers.add_parser(
        "serve-plant",
        help="serve a simulated plant over UDP for `modelfree run --plant udp://...`",
        description=textwrap.fill(
            "Emulate a library plant over UDP: one step per STEP request, the last input "
            "held over the cycles a HOLD skips (datagram layout: modelfree.realtime.protocol). "
            "Prints the bound address and one line per session event, then serves until "
            "Ctrl-C or SIGTERM.",
            78,
        ),
        epilog=EPILOG.format(profiles=_profiles_help()),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "plant",
        help="plant name (piezo, helicopter, hou-cubic, ...) or module:Class, file.py:Class",
    )
    OPTIONS.add_to(parser)
    parser.set_defaults(func=serve)


def _profiles_help() -> str:
    """The ``--latency-profile`` choices with their figures and basis, for the epilog."""
    lines = [
        "  --latency-profile (the model's assumptions; measure your device with",
        "  `modelfree daq probe` and pass its figures instead):",
    ]
    for profile in PROFILES.values():
        model = profile.model
        head = (
            f"{profile.name}: floor {profile.floor_us:g} us, p50 {profile.p50_us:g} us, p99 "
            f"{profile.p99_us:g} us (--latency-us {model.latency_us:g} --jitter-us "
            f"{model.jitter_us:g} --jitter-shape {model.shape:.4g}). {profile.basis}"
        )
        lines.append(textwrap.fill(head, 78, initial_indent="  ", subsequent_indent="    "))
    return "\n".join(lines)


def latency_model(options: Resolved) -> LatencyModel:
    """The :class:`~modelfree.realtime.latency.LatencyModel` the options describe.

    ``--latency-profile`` sets the three parameters; ``--latency-us``, ``--jitter-us``
    and ``--jitter-shape`` given explicitly override its values.

    Raises
    ------
    ValueError
        One line naming the option (and the profile a value came from).
    """
    name = options["latency_profile"]
    base = PROFILES[name].model if name is not None else LatencyModel()
    fields = {"latency_us": "latency_us", "jitter_us": "jitter_us", "jitter_shape": "shape"}
    values, labels = {}, {}
    for option, field in fields.items():
        given = options[option]
        labels[option] = options.where(option)
        if given is None:
            values[field] = getattr(base, field)
            labels[option] += f" (from --latency-profile {name})" if name else " (default)"
        elif field == "shape":
            values[field] = latency.check_shape(given, labels[option])
        else:
            values[field] = latency.check_delay_us(given, labels[option])
    if values["latency_us"] + values["jitter_us"] >= latency.MAX_DELAY_US:
        raise ValueError(
            f"{labels['latency_us']}={values['latency_us']:g} + {labels['jitter_us']}="
            f"{values['jitter_us']:g} (the median delay) must be below 1e6 us (1 s)"
        )
    return LatencyModel(**values)


def _check_options(options: Resolved, dt: float) -> None:
    """Refuse bad values, naming the option and what is allowed, before binding."""
    from modelfree.cli import _checks
    from modelfree.realtime.protocol import MAX_EXACT_SEED
    from modelfree.realtime.server import check_watchdog

    where = options.where
    if not 0 <= options["port"] <= 65535:
        raise ValueError(f"{where('port')}={options['port']} must lie in 0..65535")
    _checks.seed(options["seed"], where("seed"))
    if options["seed"] > MAX_EXACT_SEED:
        raise ValueError(f"{where('seed')}={options['seed']} must be at most 2**53")
    _checks.cpu(options["cpu"], where("cpu"))
    _checks.priority(options["priority"], where("priority"))
    latency_model(options)
    if not 0 <= options["drop_rate"] <= 1:
        raise ValueError(f"{where('drop_rate')}={options['drop_rate']!r} must lie in [0, 1]")
    check_watchdog(options["watchdog_ms"], dt, where("watchdog_ms"))
    if not math.isfinite(options["safe_output"]):
        raise ValueError(f"{where('safe_output')}={options['safe_output']!r} must be finite")


def serve(args: argparse.Namespace) -> int:
    """Build the plant and serve it until a signal stops the server."""
    from modelfree.config import build_plant
    from modelfree.realtime import StopRequest
    from modelfree.realtime.timing import configure_process

    options = OPTIONS.resolve(args)
    plant = build_plant(args.plant, **options["plant_params"])
    _check_options(options, float(plant.dt))
    stop = StopRequest()
    with stop.signals():  # from the bind on: a signal then still closes the socket
        server = _bind(plant, options)
        try:
            configure_process(options["cpu"], options["priority"])
            bound_host, bound_port = server.address
            _print(
                f"serving {args.plant} on udp://{bound_host}:{bound_port} (seed "
                f"{options['seed']}, one dt = {plant.dt:g} s per request: run the loop at "
                f"{1.0 / plant.dt:g} Hz; watchdog {server.watchdog * 1e3:g} ms, safe output "
                f"{server.safe_output:g}); Ctrl-C stops"
            )
            if not server.latency.is_zero:
                _print(f"replies to STEP and HOLD delayed by {server.latency.describe()}")
            server.serve_forever(stop)
        finally:
            server.close()
    _print(_summary(server, stop))


def _bind(plant: Any, options: dict[str, Any]) -> Any:
    """The plant server bound to ``--host`` and ``--port`` (a refused bind is bad input)."""
    from modelfree.realtime.server import PlantServer

    host, port = options["host"], options["port"]
    try:
        return PlantServer(
            plant,
            host,
            port,
            latency=latency_model(options),
            drop_rate=options["drop_rate"],
            seed=options["seed"],
            busy_poll=options["busy_poll"],
            watchdog_ms=options["watchdog_ms"],
            safe_output=options["safe_output"],
            report=_print,
        )
    except OSError as error:
        raise ValueError(f"cannot bind udp://{host}:{port}: {error.strerror or error}") from None
    return 0


def _summary(server: Any, stop: Any) -> str:
    why = f"stopped by {stop.name}" if stop.requested else "stopped"
    refused = ", ".join(f"{reason} {n}" for reason, n in sorted(server.refused.items()))
    return (
        f"{why}: served {server.requests} requests in {server.sessions} sessions, dropped "
        f"{server.dropped} replies, refused {sum(server.refused.values())} requests"
        + (f" ({refused})" if refused else "")
        + _delayed(server)
    )


def _delayed(server: Any) -> str:
    """What the latency model did, for the summary line ("" without one)."""
    if server.latency.is_zero:
        return ""
    outbox = server.outbox
    mean = outbox.late_total / outbox.released if outbox.released else 0.0
    return (
        f"; delayed {outbox.released} replies, sent {mean * 1e6:.0f} us on average (at most "
        f"{outbox.late_max * 1e6:.0f} us) after their due times"
    )


def _print(line: str) -> None:
    print(line, flush=True, file=sys.stdout)
