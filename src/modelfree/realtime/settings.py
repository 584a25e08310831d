"""Settings and result types of the real-time runner (:func:`~modelfree.realtime.run_loop`)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from modelfree._validation import Limits, require_limits
from modelfree.realtime.timing import TimingSummary
from modelfree.response import PYTHON, Engine

__all__ = ["MAX_CYCLES", "RunResult", "RunnerSettings"]

MAX_CYCLES = 10**9
"""Most cycles one run may have (27.8 h at 10 kHz). Every reference sample is checked
before the first cycle (about 10 s for 10**9 samples), and a longer log outgrows most
disks (66 GB of HDF5)."""


@dataclass(frozen=True)
class RunnerSettings:
    """Settings of :func:`run_loop`, validated on construction.

    Parameters
    ----------
    rate : float
        Loop rate in Hz (default 10 kHz, Cao & Tan's platform).
    output_limits : tuple
        ``(lo, hi)`` clamp applied after the controller; ``None`` = open.
    slew_rate : float, optional
        Largest allowed ``|du/dt|`` in input units per second.
    safe_output : float
        Output sent on every exit path (0 V by default).
    max_consecutive_misses : int
        Abort after this many consecutive missed deadlines (>= 1).
    gc_off : bool
        Disable the garbage collector inside the loop.
    cpu : int, optional
        Pin the process to this CPU (skipped with a warning where not allowed).
    priority : int, optional
        SCHED_FIFO priority 1-99 (skipped with a warning where not allowed).
    log_block : int
        Cycles per incremental log write.
    memory_rows : int
        Rows kept in memory (rounded up to whole log blocks, at least two): the
        ring that feeds the log and :attr:`RunResult.columns` (default 2**18,
        26 s at 10 kHz, 17 MB). A longer run keeps only its last rows in memory;
        the log has them all.
    """

    rate: float = 10_000.0
    output_limits: Limits = field(default=(None, None))
    slew_rate: float | None = None
    safe_output: float = 0.0
    max_consecutive_misses: int = 100
    gc_off: bool = True
    cpu: int | None = None
    priority: int | None = None
    log_block: int = 1000
    memory_rows: int = 2**18

    def __post_init__(self) -> None:
        if not (isinstance(self.rate, int | float) and math.isfinite(self.rate) and self.rate > 0):
            raise ValueError(f"RunnerSettings.rate={self.rate!r} must be a finite rate > 0 Hz")
        limits = require_limits("RunnerSettings", self.output_limits)
        object.__setattr__(self, "output_limits", limits)
        if self.slew_rate is not None and not self.slew_rate > 0:
            raise ValueError(
                f"RunnerSettings.slew_rate={self.slew_rate!r} must be > 0 (units per s) or None"
            )
        if not math.isfinite(self.safe_output):
            raise ValueError(f"RunnerSettings.safe_output={self.safe_output!r} must be finite")
        for name in ("max_consecutive_misses", "log_block", "memory_rows"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"RunnerSettings.{name}={value!r} must be an integer >= 1")
        if self.priority is not None and not 1 <= self.priority <= 99:
            raise ValueError(f"RunnerSettings.priority={self.priority!r} must lie in 1..99")

    @property
    def period(self) -> float:
        """Loop period in seconds."""
        return 1.0 / self.rate


@dataclass
class RunResult:
    """What a run did.

    Attributes
    ----------
    columns : dict of numpy.ndarray
        The logged columns (see :mod:`modelfree.realtime.log`), one row per cycle,
        executed or skipped: the whole run, or its last
        :attr:`RunnerSettings.memory_rows` rows for a longer one.
    summary : TimingSummary
        Lateness, compute time, miss and skip statistics of the whole run.
    status : str
        "completed", "interrupted" (a signal), "aborted" (overrun),
        "plant lost", "bad measurement", "controller fault" or "error".
    message : str
        Why the run stopped early, with the cycle ("" when completed).
    log_path : Path or None
        The log, if one was written.
    limiter : dict
        Cycles in which the runner's clamp (``"clamped"``) and slew limit
        (``"slewed"``) changed the controller's output.
    exit_code : int
        The process exit code for this end (see :mod:`modelfree.realtime.shutdown`).
    shutdown : dict
        The shutdown record, as in the log: ``safe_output``, whether the backend was
        ``opened``, whether the safe output was ``sent`` and ``confirmed``,
        ``plant_cycles`` (the plant's own count, where it has one), ``log_rows``,
        ``missing_rows`` and ``missing_reason``, ``signal``, ``exit_code``, ``problem``.
    cause : BaseException or None
        What stopped the run early (with its traceback), if anything did.
    engine : Engine
        The engine that ran the cycles, "compiled" or "python", and why (its ``reason``;
        :mod:`modelfree.realtime.engine`).
    """

    columns: dict[str, np.ndarray]
    summary: TimingSummary
    status: str
    message: str
    log_path: Path | None = None
    limiter: dict[str, int] = field(default_factory=dict)
    exit_code: int = 0
    shutdown: dict[str, Any] = field(default_factory=dict)
    cause: BaseException | None = None
    engine: Engine = PYTHON

    @property
    def ok(self) -> bool:
        """Whether the run completed."""
        return self.status == "completed"

    def __getattr__(self, name: str) -> np.ndarray:
        columns = self.__dict__.get("columns", {})
        if name in columns:
            return columns[name]
        raise AttributeError(f"RunResult has no attribute {name!r}")

    def to_pandas(self) -> Any:
        """The columns as a pandas DataFrame indexed by the cycle's nominal time ``t``."""
        import pandas as pd

        columns = {name: values for name, values in self.columns.items() if name != "t"}
        index = pd.Index(self.columns["t"], name="t") if "t" in self.columns else None
        return pd.DataFrame(columns, index=index)

    def _figures(self) -> list[tuple[str, str]]:
        from modelfree._repr import microseconds as us

        s = self.summary
        lateness = (s.lateness_p50, s.lateness_p99, s.lateness_max)
        rows = [
            ("status", self.status + (f": {self.message}" if self.message else "")),
            ("cycles", f"{s.cycles} executed, {s.skipped} skipped, {s.missed} missed"),
            ("lateness p50 / p99 / max", " / ".join(us(v) for v in lateness)),
            ("compute p99 / max", f"{us(s.compute_p99)} / {us(s.compute_max)}"),
        ]
        if self.limiter:
            rows.append(("limiter", ", ".join(f"{k} {v}" for k, v in self.limiter.items())))
        rows.append(("log", str(self.log_path) if self.log_path else "none"))
        return rows

    def __repr__(self) -> str:
        """One line: status, cycles, lateness p99, log; no arrays."""
        from modelfree._repr import microseconds

        s = self.summary
        log = f", log {self.log_path}" if self.log_path else ""
        return (
            f"RunResult({self.status}, {s.cycles} cycles, {s.skipped} skipped, {s.missed} "
            f"missed, lateness p99 {microseconds(s.lateness_p99)}{log})"
        )

    def _repr_html_(self) -> str:
        from modelfree._repr import html_table

        rows = len(next(iter(self.columns.values()), ()))
        caption = f"RunResult: {rows} rows of {', '.join(self.columns)}"
        return html_table(caption, self._figures())
