"""The one way out of a real-time run: safe output, close, the log's last rows, status.

Every run ends in :meth:`Shutdown.finish`, whatever ended it: the last cycle, a
signal (SIGINT, SIGTERM, SIGHUP), an exception in the controller or the backend, a
lost plant, a non-finite measurement or controller output, an overrun abort. In this
order it

1. sends the safe output, if the backend was opened: ``backend.release(safe_output)``
   (``write`` for a backend without ``release``), recording whether the plant
   confirmed it and how many cycles the plant counted;
2. closes the backend;
3. hands the log the rows not yet written, then closes it with its status, message,
   timing summary and the ``shutdown`` record (JSON: safe output, whether it was sent
   and confirmed, the plant's own cycle count, the signal, the exit code, and the rows
   missing from the log and why, if the plant counted more);
4. builds the :class:`~modelfree.realtime.settings.RunResult`.

Each step runs even if an earlier one failed; a failure is recorded, never raised in
place of the cause. A cause the runner did not diagnose (status "error": a bug, a
backend's own exception) and any ``BaseException`` that is not an ``Exception`` are
raised again afterwards, with the result attached as ``error.run_result``.

Signals become a stop request. :meth:`StopRequest.signals` installs handlers that only
set :attr:`StopRequest.flag` (a one-element int64 array, so compiled code can read it
too); the loop checks it every cycle and ends through :meth:`Shutdown.finish`. A
handler never raises, so a signal arriving during the shutdown cannot interrupt it
half way: it is ignored, the first cause stands. Python runs handlers only in the main
thread; from another thread no handler is installed.

Exit codes (:func:`exit_code`, used by ``modelfree run``): 0 completed; 1 stopped on a
fault (controller fault, bad measurement, plant lost, aborted, error); 128 + the signal
number when stopped by a signal: 130 SIGINT, 143 SIGTERM, 129 SIGHUP.
"""

from __future__ import annotations

import contextlib
import signal
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from modelfree._interrupt import Terminated, handling
from modelfree.realtime.backends import PlantBusyError, PlantLostError
from modelfree.realtime.settings import RunResult
from modelfree.realtime.timing import TimingSummary

__all__ = [
    "BadMeasurementError",
    "ControllerFaultError",
    "OverrunError",
    "RunInterruptedError",
    "Shutdown",
    "StopRequest",
    "exit_code",
]


class OverrunError(RuntimeError):
    """Too many consecutive missed deadlines."""

    @classmethod
    def after(cls, consecutive: int, rate: float, cycle: int, compute: float) -> OverrunError:
        """The error of ``consecutive`` misses at ``rate`` Hz, the last in ``cycle`` after
        ``compute`` seconds of work."""
        return cls(
            f"{consecutive} consecutive missed deadlines at {rate:g} Hz "
            f"(the last in cycle {cycle}, compute {1e6 * compute:.0f} us)"
        )


class BadMeasurementError(RuntimeError):
    """The backend returned a NaN or infinite measurement."""

    @classmethod
    def of(cls, y: float) -> BadMeasurementError:
        """The error of the measurement ``y``."""
        return cls(f"non-finite measurement y={y!r}")


class ControllerFaultError(RuntimeError):
    """The controller raised, or its output was not finite; nothing was sent for that cycle."""

    @classmethod
    def raised(cls, controller: Any, error: Exception) -> ControllerFaultError:
        """The fault of a ``controller.step`` that raised ``error`` (kept as the cause)."""
        fault = cls(f"{type(controller).__name__}.step raised {type(error).__name__}: {error}")
        fault.__cause__ = error
        return fault

    @classmethod
    def not_finite(cls, u: Any) -> ControllerFaultError:
        """The fault of a controller output ``u`` that is not a finite number."""
        return cls(f"the controller output u={u!r} is not a finite number")


class RunInterruptedError(Exception):
    """Raised inside the loop when a :class:`StopRequest` is set; carries the signal."""

    def __init__(self, signum: int) -> None:
        super().__init__(_signal_name(signum))
        self.signum = signum


STOP_STATUS: tuple[tuple[type[BaseException], str], ...] = (
    (RunInterruptedError, "interrupted"),
    (KeyboardInterrupt, "interrupted"),
    (OverrunError, "aborted"),
    (PlantLostError, "plant lost"),
    (PlantBusyError, "plant lost"),
    (BadMeasurementError, "bad measurement"),
    (ControllerFaultError, "controller fault"),
)
"""The status of a run stopped by each kind of cause; any other cause is "error"."""
FAULT_EXIT = 1
REQUESTED = -1
""":attr:`StopRequest.flag` value of a stop asked for by code, not by a signal."""


def exit_code(status: str, signum: int | None = None) -> int:
    """The process exit code for a run that ended with ``status`` (see the module docstring)."""
    if status == "completed":
        return 0
    if status == "interrupted":
        return 128 + (signum if signum and signum > 0 else signal.SIGINT)
    return FAULT_EXIT


def _signal_name(signum: int) -> str:
    if signum == REQUESTED:
        return "stop requested"
    with contextlib.suppress(ValueError):
        return signal.Signals(signum).name
    return f"signal {signum}"


HANDLED = tuple(
    getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, name)
)
"""The signals :meth:`StopRequest.signals` turns into a stop request."""


class StopRequest:
    """A request to stop a run, made from outside the cycle and checked every cycle.

    Attributes
    ----------
    flag : numpy.ndarray
        One int64: 0 while no stop is requested, else the signal number (or
        :data:`REQUESTED` for :meth:`request` without one). The first request wins.
    """

    def __init__(self) -> None:
        self.flag = np.zeros(1, dtype=np.int64)

    @property
    def requested(self) -> bool:
        """Whether a stop was requested."""
        return bool(self.flag[0])

    @property
    def signum(self) -> int | None:
        """The signal that asked for the stop (``None`` if none did)."""
        value = int(self.flag[0])
        return value if value > 0 else None

    @property
    def name(self) -> str:
        """What asked for the stop: a signal's name, "stop requested", or "" if nothing did."""
        return _signal_name(int(self.flag[0])) if self.flag[0] else ""

    def request(self, signum: int = REQUESTED) -> None:
        """Ask the run to stop (from any thread, or a signal handler); later calls are ignored."""
        if not self.flag[0]:
            self.flag[0] = signum

    def clear(self) -> None:
        """Withdraw the request (before a new run)."""
        self.flag[0] = 0

    def _handler(self, signum: int, frame: Any) -> None:
        self.request(signum)

    @contextlib.contextmanager
    def signals(self) -> Iterator[StopRequest]:
        """Turn SIGINT, SIGTERM and SIGHUP into this request while the block runs.

        Signals the process ignores (``nohup`` ignores SIGHUP) stay ignored. The
        previous handlers come back at the end. Outside the main thread, where
        Python cannot install handlers, nothing is installed
        (:func:`modelfree._interrupt.handling`).
        """
        with handling(HANDLED, self._handler):
            yield self


class RunState(Protocol):
    """What a cycle engine shows the shutdown: its rows, its log and its statistics."""

    rows: int
    """Complete rows: the cycles run, executed or skipped."""
    limiter: dict[str, int]

    def log_remaining(self) -> None:
        """Hand the log writer every row not yet handed to it."""

    def summary(self) -> TimingSummary:
        """The timing summary of the rows so far."""

    def columns(self) -> dict[str, np.ndarray]:
        """The rows kept in memory."""


class Shutdown:
    """The one way out of a run (see the module docstring).

    Parameters
    ----------
    backend : Backend
        The run's backend; :attr:`opened` says whether it was opened.
    safe_output : float
        Sent to the plant on the way out.
    period : float
        Loop period in seconds (for the time in messages).

    Attributes
    ----------
    opened : bool
        Set by the engine once ``backend.open()`` returned.
    writer : object or None
        The run's log writer, set by the engine once the log is created.
    """

    def __init__(self, backend: Any, safe_output: float, period: float) -> None:
        self.backend, self.safe_output, self.period = backend, safe_output, period
        self.opened = False
        self.writer: Any = None
        self.finished = False

    def finish(self, cause: BaseException | None, state: RunState) -> RunResult:
        """End the run (once): safe output, close, last rows, status; return the result.

        Raises
        ------
        BaseException
            ``cause`` again, with ``cause.run_result``, if it is not a diagnosed stop.
        """
        if self.finished:
            raise RuntimeError("Shutdown.finish called twice")
        self.finished = True
        status, message, signum = _classify(cause)
        if cause is not None and not self.opened:
            message = f"{message} before the plant was opened"
        elif cause is not None:
            message = f"{message} (after {state.rows} cycles, t = {state.rows * self.period:.6g} s)"
        record = self._release()
        _quietly(self.backend.close)
        record["signal"] = _signal_name(signum) if signum else ""
        record["exit_code"] = exit_code(status, signum)
        _missing_rows(record, state.rows, message)
        summary = state.summary()
        log_path, log_problem = self._close_log(state, status, message, summary, record)
        if log_problem:
            message = f"{message}; {log_problem}" if message else log_problem
        result = RunResult(
            state.columns(),
            summary,
            status,
            message,
            log_path,
            dict(state.limiter),
            exit_code=record["exit_code"],
            shutdown=record,
            cause=cause,
        )
        if cause is not None and (status == "error" or not isinstance(cause, Exception)):
            cause.run_result = result
            raise cause
        return result

    def _release(self) -> dict[str, Any]:
        """Send the safe output; say whether it went, was confirmed, and the plant's count."""
        record: dict[str, Any] = {
            "safe_output": self.safe_output,
            "opened": self.opened,
            "sent": False,
            "confirmed": False,
            "plant_cycles": None,
            "problem": "",
        }
        if not self.opened:
            record["problem"] = "the backend was never opened: nothing sent"
            return record
        release: Callable[[float], Any] | None = getattr(self.backend, "release", None)
        try:
            if release is None:
                self.backend.write(self.safe_output)
            else:
                record["plant_cycles"] = release(self.safe_output)
        except Exception as error:
            record["problem"] = f"safe output not confirmed: {type(error).__name__}: {error}"
            return record
        record["sent"] = True
        record["confirmed"] = release is not None
        return record

    def _close_log(
        self,
        state: RunState,
        status: str,
        message: str,
        summary: TimingSummary,
        record: dict[str, Any],
    ) -> tuple[Path | None, str]:
        """Write the last rows and the final attributes; return the path and any problem."""
        writer = self.writer
        if writer is None:
            return None, ""
        final = {
            "status": status,
            "message": message,
            "summary": summary.as_dict(),
            "limiter": dict(state.limiter),
            "shutdown": record,
        }
        try:
            state.log_remaining()
            writer.close(final)
        except Exception as error:
            _quietly(writer.abandon)
            return writer.path, (
                f"log {writer.path} incomplete ({writer.rows} of {state.rows} rows written): "
                f"{type(error).__name__}: {error}"
            )
        return writer.path, ""


def _classify(cause: BaseException | None) -> tuple[str, str, int | None]:
    """Status, message and signal number of a run ended by ``cause`` (``None``: completed)."""
    if cause is None:
        return "completed", "", None
    status = next((status for kind, status in STOP_STATUS if isinstance(cause, kind)), None)
    if status is None:
        return "error", f"{type(cause).__name__}: {cause}", None
    if isinstance(cause, RunInterruptedError) and cause.signum == REQUESTED:
        return status, "stop requested", None
    if isinstance(cause, RunInterruptedError):
        return status, f"{cause} received", cause.signum
    if isinstance(cause, Terminated):
        return status, f"{cause} received", cause.signum
    if isinstance(cause, KeyboardInterrupt):
        return status, "KeyboardInterrupt", int(signal.SIGINT)
    return status, str(cause), None


def _missing_rows(record: dict[str, Any], rows: int, message: str) -> None:
    """Record rows the plant counted but the log lacks (a write that raised part way)."""
    counted = record["plant_cycles"]
    record["log_rows"] = rows
    record["missing_rows"] = 0 if counted is None else max(0, counted - rows)
    record["missing_reason"] = (
        f"the plant was stepped in {record['missing_rows']} cycle(s) the runner could not "
        f"complete: {message}"
        if record["missing_rows"]
        else ""
    )


def _quietly(action: Callable[..., Any], *args: Any) -> None:
    """Run a cleanup step; a failing one must not stop the others."""
    with contextlib.suppress(Exception):
        action(*args)
