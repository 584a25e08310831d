"""One run of a study: a scenario with some parameters set, simulated and scored.

:func:`evaluate` is a pure function of its :class:`Run` (a picklable value), so
a run gives the same numbers in this process, in a worker process or on a Dask
worker, and a study's table does not depend on how its runs were distributed.

Engines
-------
``"python"`` uses the plain-Python loop (``simulate(..., compiled=False)``) for
every run. ``"auto"`` (default) and ``"compiled"`` use the compiled kernels of
:mod:`modelfree.kernels` where they cover a run: :func:`evaluate_many` hands the
runs of a chunk that share a scenario, noise seed, sample time and horizon to
one :func:`modelfree.kernels.batch_simulate` call per reference (when every
metric is one it computes and there is no warm-up), and :func:`evaluate` uses
:func:`modelfree.kernels.simulate_compiled`. Where no kernel covers a run,
``"auto"`` falls back to the plain loop and ``"compiled"`` raises. The paths
agree to rounding (the kernels are tested against the plain loop to 1e-12);
which path a run takes depends only on the run itself, so a study's table does
not depend on how it was chunked.

Seeds
-----
Row ``i`` of a study with seed ``s`` takes its randomness from
``numpy.random.SeedSequence([s, i]).spawn(2)``: the first child gives the
plant's noise seed (its first 32-bit word), the second seeds the
``numpy.random.Generator`` that draws the row's random parameter values. A row
therefore does not depend on how many rows the study has or where it runs.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from modelfree.config import parse_reference
from modelfree.response import ENGINES
from modelfree.simulation import Response, simulate
from modelfree.studies.scoring import applies, score
from modelfree.studies.spec import Scenario

__all__ = ["ENGINES", "Run", "evaluate", "evaluate_many", "row_randomness"]


def row_randomness(seed: int, index: int) -> tuple[int, np.random.Generator]:
    """Plant noise seed and parameter generator of row ``index`` of a study with ``seed``."""
    noise, values = np.random.SeedSequence([seed, index]).spawn(2)
    return int(noise.generate_state(1)[0]), np.random.default_rng(values)


@dataclass(frozen=True)
class Run:
    """A scenario with parameter values set, ready to simulate.

    Attributes
    ----------
    index : int
        Row number in the study's table.
    scenario : Scenario
        What to simulate.
    controller_params, plant_params : dict
        Values of the varied parameters (on top of the scenario's fixed ones).
    seed : int or None
        Plant noise seed passed to :func:`modelfree.simulate`.
    engine : str
        One of :data:`ENGINES`.
    """

    index: int
    scenario: Scenario
    controller_params: Mapping[str, Any] = field(default_factory=dict)
    plant_params: Mapping[str, Any] = field(default_factory=dict)
    seed: int | None = None
    engine: str = "auto"


def _python_simulate(*args: Any, **kwargs: Any) -> Response:
    return simulate(*args, compiled=False, **kwargs)


def _simulator(engine: str, controller: Any, plant: Any) -> Any:
    if engine == "python":
        return _python_simulate
    from modelfree.kernels import engine as loop_for
    from modelfree.kernels import simulate_compiled

    chosen = loop_for(controller, plant)
    if chosen == "compiled":
        return simulate_compiled
    if engine == "compiled":
        raise ValueError(f"engine 'compiled' has no compiled loop: {chosen.reason}")
    return _python_simulate


def evaluate(run: Run) -> dict[str, Any]:
    """Simulate ``run`` on each reference of its scenario and score it.

    Returns
    -------
    dict
        The metric columns of :attr:`Scenario.columns` and ``"error"``: empty,
        or the message of a build or simulation that failed (its metrics are
        then NaN).

    Raises
    ------
    ValueError
        If ``run.engine`` is ``"compiled"`` and no kernel covers the pair.
    """
    scenario = run.scenario
    row: dict[str, Any] = {}
    for spec in scenario.references:
        reference = parse_reference(spec)
        try:
            controller = scenario.build_controller(run.controller_params)
            plant = scenario.build_plant(run.plant_params)
        except ValueError as error:
            return _failed(scenario, error)
        sim = _simulator(run.engine, controller, plant)
        try:
            response = sim(controller, plant, reference, scenario.duration, seed=run.seed)
            response = _after_warmup(response, scenario.warmup)
            row |= {
                f"{m}@{spec}": score(m, response, reference)
                for m in scenario.metrics
                if applies(m, reference)
            }
        except (ValueError, ArithmeticError) as error:
            return _failed(scenario, error)
    return {**row, "error": ""}


def _after_warmup(response: Response, warmup: float) -> Response:
    if warmup == 0:
        return response
    keep = response.t >= warmup
    arrays = ("t", "r", "y", "u", "phi", "reset_fired")
    return replace(
        response,
        **{n: getattr(response, n)[keep] for n in arrays if getattr(response, n) is not None},
    )


def _failed(scenario: Scenario, error: Exception) -> dict[str, Any]:
    return {**dict.fromkeys(scenario.columns, math.nan), "error": str(error)}


def _batch_api(run: Run) -> Any:
    """:mod:`modelfree.kernels` if its batch API covers the run's engine and metrics, else None."""
    if run.engine == "python" or run.scenario.warmup != 0:
        return None
    try:
        import modelfree.kernels as kernels

        metrics = set(kernels.METRICS)
    except (ImportError, AttributeError):
        return None
    return kernels if set(run.scenario.metrics) <= metrics else None


def _prepare(run: Run) -> tuple[Any, Any, tuple] | None:
    """Controller, plant and group key of a run the batch kernel covers, else None."""
    kernels = _batch_api(run)
    if kernels is None:
        return None
    try:
        controller = run.scenario.build_controller(run.controller_params)
        plant = run.scenario.build_plant(run.plant_params)
    except ValueError:
        return None
    if not kernels.supports(controller, plant):
        return None
    horizon = int(getattr(controller, "horizon", 1))
    return controller, plant, (repr(run.scenario), run.seed, float(plant.dt), horizon)


def _evaluate_batch(members: list[tuple[Run, Any, Any]]) -> list[dict[str, Any]]:
    from modelfree.kernels import METRICS, batch_simulate

    scenario, seed = members[0][0].scenario, members[0][0].seed
    controllers = [controller for _, controller, _ in members]
    plants = [plant for _, _, plant in members]
    rows: list[dict[str, Any]] = [{} for _ in members]
    for spec in scenario.references:
        reference = parse_reference(spec)
        values = batch_simulate(controllers, plants, reference, scenario.duration, seed=seed)
        for row, line in zip(rows, values, strict=True):
            row |= {f"{m}@{spec}": float(line[METRICS.index(m)]) for m in scenario.metrics}
    return [_batch_row(scenario, row) for row in rows]


def _batch_row(scenario: Scenario, row: dict[str, Any]) -> dict[str, Any]:
    if any(math.isnan(v) for v in row.values()):
        return _failed(scenario, ValueError("simulate: the input became non-finite"))
    return {**row, "error": ""}


def evaluate_many(runs: Sequence[Run]) -> list[dict[str, Any]]:
    """:func:`evaluate` for each run, batching the runs a compiled batch kernel covers.

    Runs sharing a scenario, noise seed, sample time and horizon go to one
    :func:`modelfree.kernels.batch_simulate` call per reference; the rest run
    one by one through :func:`evaluate`.

    Returns
    -------
    list of dict
        One result per run, in order, as :func:`evaluate` returns it.
    """
    results: list[dict[str, Any] | None] = [None] * len(runs)
    groups: dict[tuple, list[tuple[int, Run, Any, Any]]] = {}
    for position, run in enumerate(runs):
        prepared = _prepare(run)
        if prepared is None:
            results[position] = evaluate(run)
        else:
            controller, plant, key = prepared
            groups.setdefault(key, []).append((position, run, controller, plant))
    for members in groups.values():
        batch_results = _evaluate_batch([member[1:] for member in members])
        for (position, *_), result in zip(members, batch_results, strict=True):
            results[position] = result
    return results
