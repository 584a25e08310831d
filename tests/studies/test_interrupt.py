"""A real SIGINT, SIGTERM or SIGHUP to a real ``modelfree sweep`` / ``tune``, then ``--resume``.

The interrupted folder must be consistent (finished rows kept, ``study.json`` and the
summary saying "interrupted, N of M"), and the resumed folder must equal, byte for byte,
that of an uninterrupted run (local workers here; a Dask cluster in ``test_dask.py``).
"""

from __future__ import annotations

import json
import signal
from concurrent.futures import ProcessPoolExecutor

import pytest

from modelfree._interrupt import terminate_as_interrupt
from modelfree.cli import main
from modelfree.studies import backend

SWEEP = ["--no-progress", "--engine", "python"]


def _rows(table):
    return len(table.read_text(encoding="utf-8").splitlines()) - 1


@pytest.mark.parametrize(
    ("signum", "line"),
    [
        (signal.SIGINT, "modelfree sweep: interrupted"),
        (signal.SIGTERM, "modelfree sweep: interrupted by SIGTERM"),
    ],
)
def test_an_interrupted_sweep_resumes_to_the_uninterrupted_result(
    streamed_file, tmp_path, interrupted, folder_files, capsys, signum, line
):
    expected, out = tmp_path / "expected", tmp_path / "out"
    assert (
        main(["sweep", str(streamed_file), "--out", str(expected), *SWEEP, "--workers", "1"]) == 0
    )
    argv = ["sweep", str(streamed_file), "--out", str(out), *SWEEP, "--workers", "2"]
    stopped = interrupted(argv, out / "runs.csv", signum=signum)
    assert stopped.returncode == 128 + signum, stopped.stderr
    assert stopped.stderr.strip() == line
    manifest = json.loads((out / "study.json").read_text())
    done = _rows(out / "runs.csv")
    assert manifest["status"] == "interrupted" and 0 < manifest["done"] == done < 64
    summary = (out / "summary.md").read_text()
    assert f"**interrupted, {done} of 64 rows; `--resume`" in summary
    assert not (out / "runs.parquet").exists()
    capsys.readouterr()
    assert main([*argv, "--resume"]) == 0
    assert "interrupted" not in capsys.readouterr().out
    assert folder_files(out) == folder_files(expected)


def test_a_hung_up_tuning_keeps_its_best_point_and_resumes(
    tune_file, tmp_path, interrupted, folder_files
):
    tune = tune_file.read_text().replace("maxiter = 2", "maxiter = 3")
    tune_file.write_text(tune)
    expected, out = tmp_path / "expected", tmp_path / "out"
    options = ["--no-progress", "--engine", "python"]
    assert main(["tune", str(tune_file), "--out", str(expected), *options, "--workers", "1"]) == 0
    argv = ["tune", str(tune_file), "--out", str(out), *options, "--workers", "2"]
    stopped = interrupted(argv, out / "evaluations.csv", signum=signal.SIGHUP)
    assert stopped.returncode == 129, stopped.stderr
    assert stopped.stderr.strip() == "modelfree tune: interrupted by SIGHUP"
    done = _rows(out / "evaluations.csv")
    best = json.loads((out / "best.json").read_text())
    assert best["evaluations"] == done and set(best["best"]) == {"lam", "mu", "N"}
    assert best["status"].startswith(f"interrupted, {done} of up to 36 evaluations")
    assert not (out / "convergence.png").exists()
    assert main([*argv, "--resume"]) == 0
    assert folder_files(out) == folder_files(expected)
    assert (out / "convergence.png").exists()


def test_local_workers_leave_sigint_and_sighup_to_the_parent_and_die_on_sigterm() -> None:
    with (
        terminate_as_interrupt(),  # as under the CLI: the parent's handlers are its own
        ProcessPoolExecutor(max_workers=1, initializer=backend._worker_signals) as pool,
    ):
        handlers = pool.submit(_handlers).result()
    assert handlers == {
        "SIGINT": signal.SIG_IGN,
        "SIGHUP": signal.SIG_IGN,
        "SIGTERM": signal.SIG_DFL,
    }


def _handlers() -> dict:
    return {
        name: signal.getsignal(getattr(signal, name)) for name in ("SIGINT", "SIGHUP", "SIGTERM")
    }
