"""``modelfree sweep STUDY.toml``: run a parameter sweep and write its table and summary.

Runs locally on all cores (``--workers N``, 1 = in this process) or on a Dask
cluster (``--scheduler tcp://host:8786``, needs ``pip install 'modelfree[dask]'``);
the table is the same either way. Rows are appended to ``--out``/runs.csv as they
finish; after an interruption (Ctrl-C) the same command with ``--resume`` runs the
rest. A folder holding an earlier study's results is refused. See
:mod:`modelfree.studies.sweep` for the study file and :mod:`modelfree.studies.folder`
for the folder.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from modelfree.cli._options import Option, OptionTable, Resolved
from modelfree.studies.backend import Executor, open_executor
from modelfree.studies.runs import ENGINES

EXECUTION = (
    Option(
        "scheduler",
        str,
        None,
        "Dask scheduler, e.g. tcp://host:8786",
        shown="this machine",
        metavar="ADDRESS",
    ),
    Option("workers", int, None, "local worker processes", shown="all cores", metavar="N"),
    Option(
        "engine",
        str,
        "auto",
        "simulation loop: compiled kernels where available (auto), compiled, python",
        choices=ENGINES,
    ),
    Option("progress", bool, True, "progress bar"),
)
"""Where and how the runs of a study execute: the options ``sweep``, ``tune`` and
``robustness`` share."""

RESUME = Option(
    "resume",
    bool,
    False,
    "continue the interrupted study in --out: run only what it lacks (same study and options)",
)
"""The option of ``sweep``, ``tune`` and ``robustness`` that resumes a study folder."""

OPTIONS = OptionTable(
    Option(
        "out", str, "results/sweep", "output folder (refused if it holds results)", metavar="DIR"
    ),
    RESUME,
    *EXECUTION,
)
"""The options of ``sweep``."""


def open_from_args(options: Resolved) -> Executor:
    """The executor the :data:`EXECUTION` options ask for; a missing Dask is a ``CLIError``."""
    from modelfree.cli import CLIError, _checks

    if options["workers"] is not None:
        _checks.workers(options["workers"], options.where("workers"))
    if options["scheduler"]:
        _checks.scheduler(options["scheduler"], options.where("scheduler"))
    try:
        return open_executor(options["scheduler"], options["workers"])
    except ImportError as error:
        raise CLIError(str(error)) from None


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``sweep`` subcommand."""
    parser = subparsers.add_parser(
        "sweep",
        help="sweep controller and plant parameters (grid or seeded random) and tabulate metrics",
        description=__doc__.split("\n\n")[0],
    )
    parser.add_argument("study", help="TOML study file (see examples/sweep_mfapc.toml)")
    OPTIONS.add_to(parser)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Load the study, run it, write ``runs.csv`` and ``summary.md``, print the summary."""
    from modelfree.studies.sweep import load_sweep, run_sweep, sweep_files

    options = OPTIONS.resolve(args)
    return run_into_folder(run_sweep, load_sweep(args.study), options, sweep_files)


def run_into_folder(
    run_study: Callable[..., Any],
    study: Any,
    options: Resolved,
    files: Callable[[Path], list[Path]],
    report: Callable[[Any], str] | None = None,
) -> int:
    """Run a study into ``--out`` on the executor the options ask for, then print its
    report (``report(result)``, by default the folder's ``summary.md``) and the files
    written (``files(out)``); the exit code."""
    out = Path(options["out"])
    with open_from_args(options) as executor:
        result = run_study(
            study,
            executor,
            progress=options["progress"],
            engine=options["engine"],
            out=out,
            resume=options["resume"],
            where=options.where("out"),
        )
    print(report(result) if report else (out / "summary.md").read_text(encoding="utf-8"))
    print("wrote " + ", ".join(str(p) for p in files(out)), file=sys.stderr)
    return 0
