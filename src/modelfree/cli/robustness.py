"""``modelfree robustness``: the paper's MFAC and MFAPC over a Monte-Carlo population of stages.

Writes ``runs.csv`` (every run, appended as the runs finish), ``summary.md`` (RMSE
distribution per frequency) and ``robustness.png`` (box plots per frequency and
controller); after an interruption the same command with ``--resume`` runs the
rest. See :mod:`modelfree.studies.robustness` and :mod:`modelfree.studies.folder`.
"""

from __future__ import annotations

import argparse
import dataclasses
from typing import Any

from modelfree.cli._options import Option, OptionTable, Resolved
from modelfree.cli.sweep import EXECUTION, RESUME, run_into_folder
from modelfree.studies.robustness import RobustnessStudy

_STUDY: dict[str, Any] = {
    field.name: field.default_factory() if field.default is dataclasses.MISSING else field.default
    for field in dataclasses.fields(RobustnessStudy)
}
"""RobustnessStudy's defaults by field: the command line takes its defaults from here."""


def _csv(values: tuple[Any, ...]) -> str:
    return ",".join(f"{value:g}" if isinstance(value, float) else str(value) for value in values)


OPTIONS = OptionTable(
    Option("samples", int, _STUDY["samples"], "sampled plants"),
    Option(
        "frequencies", str, _csv(_STUDY["frequencies"]), "sine frequencies, Hz, comma-separated"
    ),
    Option(
        "controllers",
        str,
        _csv(_STUDY["controllers"]),
        "controller names or import paths (module:Class), comma-separated",
    ),
    Option(
        "plant", str, _STUDY["plant"], "plant name or import path (module:Class, file.py:Class)"
    ),
    Option(
        "spread",
        float,
        None,
        "relative spread of every varied parameter",
        shown="each --vary fraction",
    ),
    Option(
        "vary",
        dict,
        _STUDY["spread"],
        "varied plant parameter and its relative spread, repeatable",
        metavar="NAME=FRACTION",
    ),
    Option("duration", float, _STUDY["duration"], "seconds per simulation"),
    Option(
        "warmup",
        float,
        None,
        "seconds left out of the RMSE",
        shown=f"{_STUDY['warmup']:g}, or a third of --duration if shorter",
    ),
    Option("seed", int, _STUDY["seed"], "study seed"),
    Option(
        "out",
        str,
        "results/robustness",
        "output folder (refused if it holds results)",
        metavar="DIR",
    ),
    RESUME,
    *EXECUTION,
)
"""The options of ``robustness``; the study's defaults are :class:`RobustnessStudy`'s."""


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``robustness`` subcommand."""
    parser = subparsers.add_parser(
        "robustness",
        help="RMSE distribution of the paper's MFAC and MFAPC over sampled plant variations",
        description=__doc__.split("\n\n")[0],
    )
    OPTIONS.add_to(parser)
    parser.set_defaults(func=run)


def _spread(options: Resolved) -> dict[str, float]:
    spread = options["vary"]
    if options["spread"] is not None:
        spread = dict.fromkeys(spread, options["spread"])
    return spread


def _list(option: str, text: str, kind: type, allowed: str) -> tuple:
    items = [item.strip() for item in text.split(",")]
    if not all(items):
        raise ValueError(
            f"{option}={text!r} has an empty item; give a comma-separated list of {allowed}"
        )
    try:
        values = tuple(kind(item) for item in items)
    except ValueError:
        raise ValueError(f"{option}={text!r} must be a comma-separated list of {allowed}") from None
    if len(set(values)) != len(values):
        raise ValueError(f"{option}={text!r} lists a value twice")
    return values


def _samples(options: Resolved, controllers: int) -> int:
    """``--samples``: sampled plants, as many as :data:`~modelfree.studies.spec.MAX_ROWS` allows."""
    from modelfree.studies.spec import MAX_ROWS

    samples, most = options["samples"], MAX_ROWS // controllers - 1
    if isinstance(samples, bool) or not isinstance(samples, int) or not 1 <= samples <= most:
        raise ValueError(
            f"--samples={samples!r} must be an integer in 1..{most} (at most {MAX_ROWS} runs "
            f"with {controllers} controllers)"
        )
    return samples


def _warmup(options: Resolved) -> float:
    """``--warmup``, checked against ``--duration``; default: the study's, or a third of the run."""
    from modelfree.cli import _checks
    from modelfree.config import build_plant

    duration, warmup = options["duration"], options["warmup"]
    _checks.duration("--duration", duration, float(build_plant(options["plant"]).dt))
    if warmup is None:
        return min(_STUDY["warmup"], duration / 3)
    _checks.number("--warmup", warmup, low=0.0)
    if not warmup < duration:
        raise ValueError(f"--warmup {warmup:g} must be less than --duration {duration:g}")
    return warmup


def run(args: argparse.Namespace) -> int:
    """Build the study, run it, write the files and print the summary."""
    from modelfree.cli import _checks
    from modelfree.config import CONTROLLERS
    from modelfree.studies.robustness import robustness_files, run_robustness

    options = OPTIONS.resolve(args)
    _checks.seed(options["seed"])
    controllers = _list("--controllers", options["controllers"], str, ", ".join(CONTROLLERS))
    study = RobustnessStudy(
        controllers=controllers,
        frequencies=_list("--frequencies", options["frequencies"], float, "frequencies in Hz"),
        samples=_samples(options, len(controllers)),
        spread=_spread(options),
        duration=options["duration"],
        warmup=_warmup(options),
        seed=options["seed"],
        plant=options["plant"],
    )
    return run_into_folder(run_robustness, study, options, robustness_files)
