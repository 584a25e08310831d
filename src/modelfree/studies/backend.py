"""Where a study's runs execute: this process, local worker processes or a Dask cluster.

Every executor has ``map_chunks(fn, items, progress=None, on_chunk=None) -> list``:
it splits ``items`` into chunks (about four per worker, to keep the per-task
overhead small, and at most :data:`MAX_CHUNK` items), applies a picklable ``fn``
(a sequence of items -> a list of results, one per item, e.g.
:func:`modelfree.studies.runs.evaluate_many`) to each chunk and returns the
results in the order of ``items``, whatever order the chunks finished in; ``fn``
must give each item's result independently of the other items in its chunk. As
each chunk finishes, ``on_chunk(start, results)`` is called with the position of
its first item and its results (a study appends them to its output:
:mod:`modelfree.studies.folder`), then ``progress(n)`` with the number of items it
held (e.g. ``tqdm.update``).

If the wait is interrupted (``KeyboardInterrupt``) or a chunk fails, the chunks not
yet finished are cancelled and the local worker processes stopped before the
exception propagates, so an interrupted study ends at once with what finished
recorded. Local workers ignore SIGINT and SIGHUP: a Ctrl-C in the terminal, or the
terminal closing, reaches the whole process group, and only the parent decides what
to do with it. SIGTERM takes its default action in a worker, whatever handler the
parent had when it forked it: the parent stops its workers with SIGTERM.

:func:`open_executor` picks one: a Dask cluster given a scheduler address
(:mod:`modelfree.studies.dask_backend`, needs ``pip install 'modelfree[dask]'``),
else a :class:`concurrent.futures.ProcessPoolExecutor` on all cores (or
``workers``), or, with ``workers=1``, a plain loop in this process.
"""

from __future__ import annotations

import itertools
import math
import os
import signal
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from typing import Any, Protocol

__all__ = [
    "ChunkFunction",
    "Executor",
    "LocalExecutor",
    "OnChunk",
    "chunked",
    "finished",
    "open_executor",
    "starts",
]

Progress = Callable[[int], None]
ChunkFunction = Callable[[Sequence[Any]], list[Any]]
OnChunk = Callable[[int, list[Any]], None]


class Executor(Protocol):
    """What the studies need from an execution backend."""

    def map_chunks(
        self,
        fn: ChunkFunction,
        items: Sequence[Any],
        progress: Progress | None = None,
        on_chunk: OnChunk | None = None,
    ) -> list[Any]:
        """``fn`` over chunks of ``items``, possibly in parallel; one result per item, in order."""
        ...

    def close(self) -> None:
        """Release workers or connections."""
        ...

    def __enter__(self) -> Executor: ...

    def __exit__(self, *exc: object) -> None: ...


MAX_CHUNK = 16
"""Most items in one chunk, so that a study's finished rows reach its folder every few
seconds (a chunk is the unit an interrupted study keeps or loses)."""


def chunked(items: Sequence[Any], parallelism: int) -> list[Sequence[Any]]:
    """Split ``items`` into about four chunks per worker (at most :data:`MAX_CHUNK` items
    each), keeping their order."""
    size = max(1, min(MAX_CHUNK, math.ceil(len(items) / (4 * max(1, parallelism)))))
    return [items[i : i + size] for i in range(0, len(items), size)]


def starts(chunks: Sequence[Sequence[Any]]) -> list[int]:
    """The position of each chunk's first item in the sequence the chunks split."""
    return list(itertools.accumulate((len(chunk) for chunk in chunks), initial=0))[:-1]


def finished(
    start: int, results: list[Any], size: int, progress: Progress | None, on_chunk: OnChunk | None
) -> None:
    """Report a finished chunk: ``on_chunk(start, results)``, then ``progress(size)``."""
    if on_chunk is not None:
        on_chunk(start, results)
    if progress is not None:
        progress(size)


def _worker_signals() -> None:
    """Worker initializer: SIGINT and SIGHUP are the parent's to handle, SIGTERM ends the
    worker (see the module docstring)."""
    for name in ("SIGINT", "SIGHUP"):
        if hasattr(signal, name):
            signal.signal(getattr(signal, name), signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


class LocalExecutor:
    """Runs on this machine: in-process for one worker, else a process pool.

    The pool is started on the first :meth:`map` and reused until :meth:`close`
    (a tuning run maps once per generation).

    Parameters
    ----------
    workers : int, optional
        Worker processes; default ``os.cpu_count()``. ``1`` runs in this process.
    """

    def __init__(self, workers: int | None = None) -> None:
        if workers is not None and (not isinstance(workers, int) or workers < 1):
            raise ValueError(f"workers={workers!r} must be an integer >= 1")
        self.workers = workers or os.cpu_count() or 1
        self._pool: ProcessPoolExecutor | None = None

    def map_chunks(
        self,
        fn: ChunkFunction,
        items: Sequence[Any],
        progress: Progress | None = None,
        on_chunk: OnChunk | None = None,
    ) -> list[Any]:
        """Apply ``fn`` to chunks of ``items``; one result per item, in item order."""
        chunks = chunked(items, self.workers)
        if self.workers == 1:
            results: list[Any] = []
            for start, chunk in zip(starts(chunks), chunks, strict=True):
                done = fn(chunk)
                finished(start, done, len(chunk), progress, on_chunk)
                results += done
            return results
        if self._pool is None:
            self._pool = ProcessPoolExecutor(max_workers=self.workers, initializer=_worker_signals)
        futures = [self._pool.submit(fn, chunk) for chunk in chunks]
        try:
            _report(futures, chunks, progress, on_chunk)
        except BaseException:
            self._stop()
            raise
        return [result for future in futures for result in future.result()]

    def _stop(self) -> None:
        """Cancel what is queued and end the workers now (an interrupt or a failed chunk)."""
        pool, self._pool = self._pool, None
        if pool is None:
            return
        terminate = getattr(pool, "terminate_workers", None)  # Python >= 3.14
        if terminate is not None:
            terminate()
        else:  # the pool's own processes, the only way to end them before 3.14
            for process in list(getattr(pool, "_processes", {}).values()):
                process.terminate()
        pool.shutdown(wait=False, cancel_futures=True)

    def close(self) -> None:
        """Shut the process pool down."""
        if self._pool is not None:
            self._pool.shutdown()
            self._pool = None

    def __enter__(self) -> LocalExecutor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"LocalExecutor(workers={self.workers})"


def _report(
    futures: list[Future],
    chunks: list[Sequence[Any]],
    progress: Progress | None,
    on_chunk: OnChunk | None,
) -> None:
    """Wait for every chunk, reporting each as it finishes (a failed chunk raises here)."""
    spans = {
        id(future): (start, len(chunk))
        for future, chunk, start in zip(futures, chunks, starts(chunks), strict=True)
    }
    for future in as_completed(futures):
        start, size = spans[id(future)]
        finished(start, future.result(), size, progress, on_chunk)


def open_executor(scheduler: str | None = None, workers: int | None = None) -> Executor:
    """The executor for a scheduler address (Dask) or for this machine.

    Parameters
    ----------
    scheduler : str, optional
        Dask scheduler address, e.g. ``"tcp://host:8786"``; None runs locally.
    workers : int, optional
        Local worker processes (ignored with a scheduler); see :class:`LocalExecutor`.

    Raises
    ------
    ImportError
        A scheduler was given but ``dask.distributed`` is not installed (the
        message says how to install it).
    ValueError
        Bad ``workers``, or the scheduler cannot be reached.
    """
    if scheduler:
        from modelfree.studies.dask_backend import DaskExecutor

        return DaskExecutor(scheduler)
    return LocalExecutor(workers)
