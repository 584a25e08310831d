"""``modelfree tune STUDY.toml``: tune controller parameters by seeded differential evolution.

Writes ``report.md`` (paper vs tuned parameters and metrics, and the
``modelfree simulate`` lines that reproduce the tuned run), ``evaluations.csv``
(appended as the evaluations finish), ``best.json`` and ``convergence.png``. Same
seed, same result, locally or on a Dask cluster (``--scheduler``). An interrupted
tuning (Ctrl-C) leaves its evaluations and the best point so far in ``report.md``
and ``best.json``; the same command with ``--resume`` goes on from there and ends
as an uninterrupted run would. See :mod:`modelfree.studies.tune` for the study file.
"""

from __future__ import annotations

import argparse

from modelfree.cli._options import Option, OptionTable
from modelfree.cli.sweep import EXECUTION, RESUME, run_into_folder

OPTIONS = OptionTable(
    Option(
        "out", str, "results/tune", "output folder (refused if it holds results)", metavar="DIR"
    ),
    RESUME,
    Option("seed", int, None, "optimiser seed", shown="the study's seed"),
    Option("maxiter", int, None, "generations", shown="the study's maxiter"),
    *EXECUTION,
)
"""The options of ``tune``; ``seed`` and ``maxiter`` override the study file's."""

_LEAST = {"seed": 0, "maxiter": 1}
"""The smallest value of each study setting the command line may override."""


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``tune`` subcommand."""
    parser = subparsers.add_parser(
        "tune",
        help="minimise a metric over controller parameters (differential evolution, seeded)",
        description=__doc__.split("\n\n")[0],
    )
    parser.add_argument("study", help="TOML study file (see examples/tune_mfapc.toml)")
    OPTIONS.add_to(parser)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Load the study, tune, write the report files and print the report."""
    import dataclasses

    from modelfree.studies.tune import TuneResult, load_tune, run_tune, tune_files

    options = OPTIONS.resolve(args)
    study = load_tune(args.study)
    overrides = {key: options[key] for key in _LEAST if options[key] is not None}
    for key, value in overrides.items():
        if value < _LEAST[key]:
            raise ValueError(f"{options.where(key)}={value} must be >= {_LEAST[key]}")
    study = dataclasses.replace(study, **overrides)
    return run_into_folder(run_tune, study, options, tune_files, report=TuneResult.report)
