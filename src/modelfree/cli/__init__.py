"""The ``modelfree`` command line.

Each subcommand lives in its own module with a ``register(subparsers)`` function
that adds its parser and sets ``func``. User errors (bad arguments, bad files,
bad parameter values) print one line on stderr and exit with code 2; no
traceback. SIGTERM and SIGHUP stop any command as Ctrl-C does
(:mod:`modelfree._interrupt`): where the command does not handle them itself (``run``,
``serve-plant`` and ``scope`` do), one line and 128 plus the signal's number.
"""

from __future__ import annotations

import argparse
import contextlib
import sys
import warnings
from collections.abc import Callable, Sequence
from typing import Any, NoReturn

from modelfree._interrupt import Terminated, exit_code, terminate_as_interrupt
from modelfree.cli import (
    bench,
    daq,
    demo,
    reproduce,
    robustness,
    run,
    scope,
    serve_plant,
    simulate,
    suggest,
    sweep,
    tune,
)

SUBCOMMANDS = (
    reproduce,
    demo,
    run,
    scope,
    serve_plant,
    daq,
    sweep,
    tune,
    robustness,
    simulate,
    suggest,
    bench,
)
USER_ERRORS = (
    ValueError,
    TypeError,
    KeyError,
    OSError,
)


class CLIError(Exception):
    """A user error with a message meant to be printed as it is."""


class OneLineParser(argparse.ArgumentParser):
    """Argument parser whose errors, unknown options included, are one stderr line."""

    def error(self, message: str) -> NoReturn:
        """Print ``<prog>: error: <message>`` and exit with code 2."""
        self.exit(2, f"{self.prog}: error: {message}\n")

    def parse_known_args(
        self, args: Any = None, namespace: argparse.Namespace | None = None
    ) -> tuple[argparse.Namespace, list[str]]:
        """Parse, rejecting unrecognised arguments in the parser that owns them."""
        parsed, extras = super().parse_known_args(args, namespace)
        if extras:
            self.error(f"unrecognized arguments: {' '.join(extras)}")
        return parsed, extras


def user_message(error: BaseException) -> str:
    """One line describing a user error; file errors name the file and the reason."""
    if isinstance(error, OSError):
        reason = error.strerror or str(error)
        return reason if error.filename is None else f"{error.filename}: {reason}"
    if isinstance(error, KeyError) and error.args:
        return f"unknown key {error.args[0]!r}"
    return str(error.args[0]) if error.args else str(error)


def build_parser() -> argparse.ArgumentParser:
    """Build the top-level parser with every registered subcommand."""
    from modelfree import __version__

    parser = OneLineParser(
        prog="modelfree",
        description=(
            "Model-free adaptive control: simulate, reproduce the papers, run loops in real time."
        ),
    )
    parser.add_argument("--version", action="version", version=f"modelfree {__version__}")
    subparsers = parser.add_subparsers(
        dest="command", metavar="COMMAND", parser_class=OneLineParser
    )
    for module in SUBCOMMANDS:
        module.register(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``modelfree`` console script; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    format_warning = warnings.formatwarning
    warnings.formatwarning = _one_line_warning(args.command)
    try:
        with terminate_as_interrupt():
            return int(args.func(args) or 0)
    except (CLIError, *USER_ERRORS) as error:
        print(f"modelfree {args.command}: error: {user_message(error)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as interrupt:
        by = f" by {interrupt}" if isinstance(interrupt, Terminated) else ""
        with contextlib.suppress(OSError):  # after a hangup the terminal may be gone
            print(f"modelfree {args.command}: interrupted{by}", file=sys.stderr)
        return exit_code(interrupt)
    finally:
        warnings.formatwarning = format_warning


def _one_line_warning(command: str) -> Callable[..., str]:
    """A :func:`warnings.formatwarning` printing ``modelfree <command>: warning: <message>``."""

    def format_warning(message: Warning | str, *_: Any, **__: Any) -> str:
        return f"modelfree {command}: warning: {' '.join(str(message).split())}\n"

    return format_warning


if __name__ == "__main__":
    sys.exit(main())
