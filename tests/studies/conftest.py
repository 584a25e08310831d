"""Small study files shared by the study tests (short runs: 0.02 s at 10 kHz), and a helper
that interrupts a real ``modelfree`` process with SIGINT."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

SWEEP = """
[study]
seed = 3
mode = "{mode}"
samples = 6
objective = "rmse@sine:80"
top = 3

[scenario]
controller = "mfapc"
plant = "piezo"
references = ["sine:80", "square:100"]
duration = 0.02
metrics = ["rmse", "me", "overshoot"]

[parameters.controller]
lam = [0.1, 0.3]
eta = {{ low = 0.4, high = 0.8, num = 2 }}

[parameters.plant]
resonance = {{ relative = 0.2, num = 2 }}
"""

TUNE = """
[study]
seed = 1
objective = {{ "rmse@sine:80" = 1.0, "rmse@sine:20" = 0.5 }}
maxiter = {maxiter}
popsize = 3

[scenario]
controller = "mfapc"
plant = "piezo"
references = ["sine:20", "sine:80"]
duration = 0.02

[parameters.controller]
lam = {{ low = 0.05, high = 2.0, log = true }}
mu = {{ low = 0.5, high = 5.0 }}
N = {{ low = 3, high = 7 }}
"""


def write(tmp_path: Path, name: str, text: str) -> Path:
    """Write ``text`` to ``tmp_path / name`` and return the path."""
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


@pytest.fixture
def grid_file(tmp_path: Path) -> Path:
    """A 2 x 2 x 2 grid sweep over MFAPC weights and the stage resonance."""
    return write(tmp_path, "grid.toml", SWEEP.format(mode="grid"))


@pytest.fixture
def random_file(tmp_path: Path) -> Path:
    """The same dimensions, 6 seeded random samples."""
    return write(tmp_path, "random.toml", SWEEP.format(mode="random"))


@pytest.fixture
def tune_file(tmp_path: Path) -> Path:
    """A two-generation tuning study of MFAPC (lam, mu, N)."""
    return write(tmp_path, "tune.toml", TUNE.format(maxiter=2))


STREAMED = """
[study]
seed = 2
mode = "random"
samples = {samples}
objective = "rmse@sine:80"

[scenario]
controller = "mfapc"
plant = "piezo"
references = ["sine:80"]
duration = 0.06

[parameters.controller]
lam = {{ low = 0.05, high = 2.0, log = true }}
eta = {{ low = 0.2, high = 1.0 }}
"""
"""A random sweep whose rows take a while in the Python loop (``--engine python``)."""


def _default_signals() -> None:
    """In the child: the stop signals take their default action even if this test run
    ignores them (as under ``nohup``), so the command's own handling is what is tested."""
    for signum in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(signum, signal.SIG_DFL)


def interrupt(
    argv: list[str], table: Path, timeout: float = 120.0, signum: int = signal.SIGINT
) -> subprocess.CompletedProcess:
    """Run ``modelfree *argv``; send it ``signum`` once ``table`` holds a row; wait for it."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "modelfree.cli", *argv],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=_default_signals,
    )
    deadline = time.monotonic() + timeout
    while proc.poll() is None and time.monotonic() < deadline:
        if table.exists() and len(table.read_text(encoding="utf-8").splitlines()) > 1:
            proc.send_signal(signum)
            break
        time.sleep(0.02)
    out, err = proc.communicate(timeout=timeout)
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)


def files(folder: Path) -> dict[str, bytes]:
    """Every file of a study folder but the figures (their bytes)."""
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.suffix != ".png"}


@pytest.fixture
def streamed_file(tmp_path: Path) -> Path:
    """A 64-row random sweep of MFAPC on the piezo stage, slow enough to interrupt."""
    return write(tmp_path, "streamed.toml", STREAMED.format(samples=64))


@pytest.fixture
def interrupted():
    """:func:`interrupt`: run a ``modelfree`` command and signal it once its table has a row."""
    return interrupt


@pytest.fixture
def folder_files():
    """:func:`files`: a study folder's files (but figures) by name."""
    return files
