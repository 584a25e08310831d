"""A study's output folder: rows appended as runs finish, interrupted studies resumed.

``sweep``, ``tune`` and ``robustness`` write into their ``--out`` folder::

    study.json        what the folder holds (below)
    runs.csv          the table (``evaluations.csv`` for tune): its header, then one
                      line per finished run, appended as each chunk of runs finishes;
                      sorted by row once every run is in
    summary.md, ...   the study's other files, written when it completes; an
                      interrupted or failed study writes its summary (report) too,
                      starting "interrupted, N of M rows"

``study.json`` records ``kind`` (sweep, tune, robustness), ``fingerprint`` (a digest
of the study's definition: every run's scenario, parameters, seed and engine),
``version`` (of modelfree), ``rows`` (the runs planned, M; for tune the most the
optimiser may ask for), ``done`` (N), ``status`` (running, complete, interrupted,
failed) and ``message``.

Rules
-----
- A new study refuses a folder that already holds study results (``study.json`` or a
  file the study writes; other files are left alone), so earlier results are never
  overwritten, mixed with new rows or left looking current: resume them, remove
  them or choose another folder.
- ``resume=True`` continues the study of the folder, which must have the same kind,
  fingerprint and version. The rows in its table are kept, the other runs run, and
  the finished folder equals that of an uninterrupted run: a row is a pure function
  of its run (:mod:`modelfree.studies.runs`), and every cell is written from its
  value alone (:func:`cell`), never re-read and re-written. The derived files (the
  summary and the like) are removed when a study (re)starts, so that only a
  finished or stopped study has them.
- On ``KeyboardInterrupt`` (SIGINT; under the CLI also SIGTERM and SIGHUP, which
  raise one: :mod:`modelfree._interrupt`) the table keeps every finished row,
  ``study.json`` says "interrupted", the study writes its summary, and the
  interrupt propagates; any other exception is recorded as "failed" likewise. A
  killed process leaves the status "running" and a table that is still
  consistent (a partial last line is dropped on resume).
"""

from __future__ import annotations

import contextlib
import csv
import hashlib
import io
import json
import math
import os
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

if TYPE_CHECKING:
    from modelfree.studies.backend import Executor
    from modelfree.studies.runs import Run

__all__ = ["MANIFEST", "StudyFolder", "cell", "fingerprint"]

MANIFEST = "study.json"
Key = tuple[str, ...]
_EXACT = {"float_precision": "round_trip"} if int(pd.__version__.split(".")[0]) < 3 else {}
"""How ``read_csv`` gives back the floats ``repr`` wrote exactly (pandas 3 always does)."""


def cell(value: Any) -> str:
    """A table cell: floats as ``repr`` (exact round trip, NaN empty), text on one line."""
    if value is None:
        return ""
    if isinstance(value, bool | np.bool_):
        return str(bool(value))
    if isinstance(value, int | np.integer):
        return str(int(value))
    if isinstance(value, float | np.floating):
        number = float(value)
        return "" if math.isnan(number) else repr(number)
    return " ".join(str(value).split())


def fingerprint(*parts: Any) -> str:
    """A digest of the ``repr`` of ``parts`` (a study's definition: its runs, its settings)."""
    text = "\n".join(repr(part) for part in parts)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _version() -> str:
    from modelfree import __version__

    return __version__


class StudyFolder:
    """The output folder of one study; see the module docstring.

    Open it with :meth:`start`; then :meth:`run` the study's runs (or :meth:`append`
    rows as they finish, inside :meth:`recording`, and :meth:`finish` once all are in).
    """

    def __init__(
        self,
        path: Path,
        manifest: dict[str, Any],
        columns: Sequence[str],
        keys: Sequence[str],
        lines: dict[Key, str],
    ) -> None:
        self.path, self.manifest = path, manifest
        self.columns, self.keys = tuple(columns), tuple(keys)
        self.lines = lines

    @classmethod
    def start(
        cls,
        path: str | Path,
        *,
        kind: str,
        digest: str,
        rows: int,
        columns: Sequence[str],
        keys: Sequence[str],
        table: str,
        outputs: Sequence[str],
        resume: bool = False,
        where: str = "out",
        noun: str = "rows",
    ) -> StudyFolder:
        """Open ``path`` for a new study, or to resume the one it holds.

        Parameters
        ----------
        path : str or Path
            The folder; created if missing (its parents too).
        kind, digest : str
            The study's kind and :func:`fingerprint`.
        rows : int
            Runs planned.
        columns, keys : sequence of str
            The table's header, and the columns that identify a row.
        table : str
            The table's file name.
        outputs : sequence of str
            The other files the study writes (removed when it starts).
        resume : bool
            Continue the study in ``path`` instead of starting one.
        where : str
            How messages name the folder (``"--out"`` on the command line).
        noun : str
            What the table's rows are, in :meth:`status_line`.

        Raises
        ------
        ValueError
            A new study in a folder holding study results, a folder to resume that
            holds none or another study, a path that is not a folder.
        """
        path = Path(path)
        if path.exists() and not path.is_dir():
            raise ValueError(f"{where} {str(path)!r} exists and is not a folder")
        manifest = {"kind": kind, "fingerprint": digest, "version": _version(), "rows": rows}
        manifest["noun"] = noun
        if resume:
            lines = cls._resumed(path, manifest, columns, keys, table, where)
        else:
            cls._refuse_results(path, (MANIFEST, table, *outputs), where)
            lines = {}
        try:
            path.mkdir(parents=True, exist_ok=True)
        except OSError as error:
            reason = error.strerror or error
            raise ValueError(f"cannot create {where} {str(path)!r}: {reason}") from None
        try:
            for name in outputs:
                (path / name).unlink(missing_ok=True)
            folder = cls(path, manifest | {"table": table}, columns, keys, lines)
            if not resume:
                (path / table).write_text(folder._line(dict(zip(columns, columns, strict=True))))
            folder._save("running")
        except OSError as error:
            raise ValueError(
                f"cannot write {where} {str(path)!r}: {error.strerror or error}"
            ) from None
        return folder

    @staticmethod
    def _refuse_results(path: Path, names: Sequence[str], where: str) -> None:
        found = [name for name in names if (path / name).exists()]
        if found:
            raise ValueError(
                f"{where} {str(path)!r} holds the results of an earlier study "
                f"({', '.join(found)}): resume it (--resume), remove them or choose another folder"
            )

    @classmethod
    def _resumed(
        cls,
        path: Path,
        manifest: dict[str, Any],
        columns: Sequence[str],
        keys: Sequence[str],
        table: str,
        where: str,
    ) -> dict[Key, str]:
        """The rows of the study to resume in ``path``, checked to be this study's."""
        try:
            found = json.loads((path / MANIFEST).read_text(encoding="utf-8"))
        except (OSError, ValueError):
            raise ValueError(
                f"{where} {str(path)!r} holds no study to resume ({MANIFEST})"
            ) from None
        if not isinstance(found, dict) or found.get("kind") != manifest["kind"]:
            raise ValueError(f"{where} {str(path)!r} holds no {manifest['kind']} study to resume")
        if found.get("version") != manifest["version"]:
            raise ValueError(
                f"{where} {str(path)!r} was written by modelfree {found.get('version')}, this is "
                f"{manifest['version']}: its rows may differ; start the study in another folder"
            )
        if found.get("fingerprint") != manifest["fingerprint"]:
            raise ValueError(
                f"{where} {str(path)!r} holds a different {manifest['kind']} study (another "
                "study file, seed, option or engine): --resume needs the same study"
            )
        return cls._read_lines(path / table, columns, keys, where)

    @staticmethod
    def _read_lines(path: Path, columns: Sequence[str], keys: Sequence[str], where: str):
        """The complete lines of a table by key; a partial last line is cut off the file."""
        try:
            text = path.read_text(encoding="utf-8")
        except OSError as error:
            raise ValueError(f"{where}: cannot read {str(path)!r}: {error.strerror}") from None
        complete = text[: text.rfind("\n") + 1]
        if len(complete) != len(text):
            with open(path, "r+", encoding="utf-8") as file:
                file.truncate(len(complete.encode()))
        header, *lines = complete.splitlines(keepends=True)
        if next(csv.reader([header])) != list(columns):
            raise ValueError(f"{where}: {str(path)!r} has other columns than this study's table")
        at = [columns.index(k) for k in keys]
        found: dict[Key, str] = {}
        for line in lines:
            values = next(csv.reader([line]))
            if len(values) != len(columns):
                raise ValueError(f"{where}: {str(path)!r} has a malformed line: {line.strip()!r}")
            found[tuple(values[i] for i in at)] = line
        return found

    @property
    def table_path(self) -> Path:
        """The table's file."""
        return self.path / self.manifest["table"]

    def key(self, row: Mapping[str, Any]) -> Key:
        """The key of a row (its key columns, as the table writes them)."""
        return tuple(cell(row[k]) for k in self.keys)

    def has(self, row: Mapping[str, Any]) -> bool:
        """Whether the table holds a row with the key of ``row``."""
        return self.key(row) in self.lines

    def records(self) -> list[dict[str, str]]:
        """The rows in the table, as the text of their cells."""
        return [
            dict(zip(self.columns, next(csv.reader([line])), strict=True))
            for line in self.lines.values()
        ]

    def _line(self, row: Mapping[str, Any]) -> str:
        buffer = io.StringIO()
        csv.writer(buffer, lineterminator="\n").writerow([cell(row[c]) for c in self.columns])
        return buffer.getvalue()

    def append(self, rows: Iterable[Mapping[str, Any]]) -> None:
        """Append finished rows to the table (one write)."""
        lines = {self.key(row): self._line(row) for row in rows}
        with open(self.table_path, "a", encoding="utf-8") as file:
            file.write("".join(lines.values()))
        self.lines |= lines

    def table(self, order: Sequence[Mapping[str, Any]] | None = None) -> pd.DataFrame:
        """The rows in the table as a DataFrame, in the order of ``order``'s keys if given."""
        lines = self.lines.values()
        if order is not None:
            keys = [self.key(row) for row in order]
            lines = [self.lines[k] for k in keys if k in self.lines]
        text = self._line(dict(zip(self.columns, self.columns, strict=True))) + "".join(lines)
        table = pd.read_csv(io.StringIO(text), keep_default_na=False, na_values=[""], **_EXACT)
        if "error" in table:
            table["error"] = [v if isinstance(v, str) else "" for v in table["error"]]
        return table

    def finish(self, order: Sequence[Mapping[str, Any]]) -> pd.DataFrame:
        """Rewrite the table sorted as ``order`` (every row in), mark it complete, return it."""
        keys = [self.key(row) for row in order]
        header = self._line(dict(zip(self.columns, self.columns, strict=True)))
        temporary = self.table_path.with_suffix(".tmp")
        temporary.write_text(header + "".join(self.lines[k] for k in keys), encoding="utf-8")
        os.replace(temporary, self.table_path)
        self._save("complete")
        return self.table(order)

    def status_line(self) -> str:
        """``"<status>, N of M rows"`` and how to go on, for a summary's first line."""
        status, done, rows = self.manifest["status"], len(self.lines), self.manifest["rows"]
        noun = self.manifest["noun"]
        line = f"{status}, {done} of {'up to ' if noun != 'rows' else ''}{rows} {noun}"
        if self.manifest.get("message"):
            line += f" ({self.manifest['message']})"
        return line + "; `--resume` (same command) runs the rest"

    @contextlib.contextmanager
    def recording(self, stopped: Callable[[StudyFolder], None]) -> Iterator[StudyFolder]:
        """Run the study's body; on an interrupt or a failure record it and call ``stopped``.

        ``stopped(folder)`` writes the study's summary of the rows so far (its first
        line :meth:`status_line`); the exception then propagates.
        """
        try:
            yield self
        except KeyboardInterrupt:
            self._reread()
            self._save("interrupted")
            stopped(self)
            raise
        except Exception as error:
            self._reread()
            self._save("failed", " ".join(str(error).split()) or type(error).__name__)
            stopped(self)
            raise

    def _reread(self) -> None:
        """The rows from the table itself: an interrupt may fall between a write and its record."""
        self.lines = self._read_lines(self.table_path, self.columns, self.keys, "table")

    def run(
        self,
        executor: Executor,
        runs: Sequence[Run],
        key: Callable[[Run], Mapping[str, Any]],
        row: Callable[[Run, dict[str, Any]], Mapping[str, Any]],
        summarise: Callable[[pd.DataFrame, str | None], None],
        *,
        desc: str,
        progress: bool,
    ) -> pd.DataFrame:
        """Run the ``runs`` missing from the table, appending their rows as chunks finish.

        ``key(run)`` gives a run's key columns, ``row(run, result)`` its table row
        (``result`` from :func:`~modelfree.studies.runs.evaluate_many`).
        ``summarise(table, status)`` writes the study's other files: with ``status``
        None for the complete table, else for the rows of a stopped study.

        Returns
        -------
        pandas.DataFrame
            The complete table, in the order of ``runs``.
        """
        from tqdm import tqdm

        from modelfree.studies.runs import evaluate_many

        order = [key(run) for run in runs]
        todo = [run for run, k in zip(runs, order, strict=True) if not self.has(k)]

        def record(start: int, results: list[dict[str, Any]]) -> None:
            ran = todo[start : start + len(results)]
            self.append(row(run, result) for run, result in zip(ran, results, strict=True))

        with self.recording(lambda folder: summarise(folder.table(order), folder.status_line())):
            initial = len(runs) - len(todo)
            bar = tqdm(
                total=len(runs), initial=initial, desc=desc, unit="run", disable=not progress
            )
            with bar:
                executor.map_chunks(evaluate_many, todo, progress=bar.update, on_chunk=record)
            table = self.finish(order)
            summarise(table, None)
        return table

    def _save(self, status: str, message: str = "") -> None:
        self.manifest |= {"done": len(self.lines), "status": status, "message": message}
        temporary = self.path / f"{MANIFEST}.tmp"
        temporary.write_text(json.dumps(self.manifest, indent=2) + "\n", encoding="utf-8")
        os.replace(temporary, self.path / MANIFEST)
